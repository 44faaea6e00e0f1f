"""Signing across links and restarts, and the defaults that let no one in by accident, with real
processes and sockets: a signed frame heard on one link of the vehicle is a replay on every
other; a restarted offboard with the same key is accepted at once while its previous run's
frames are refused; the vehicle listens on loopback unless told otherwise; the offboard locks
onto the vehicle it was told to expect and no other."""

from __future__ import annotations

import os
import socket
import subprocess
import time
from pathlib import Path

import pytest

from quadlink.mav import mavlink, mavutil
from quadlink.signing import TimestampStore, frame_timestamp
from tools.demo import plant_links, read_csv
from tools.keygen import write_key
from tools.netutil import free_udp_ports, python_module_command, stop_process

HOVER = ["--mission=hover", "--param=altitude_m=0.5", "--param=hold_s=1.0",
         "--param=t_takeoff_s=0.3", "--param=climb_s=1.0"]  # fmt: skip
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
WAIT_S = 60.0  # for what takes well under a second here: a machine five times slower, loaded


def _summary_part(plant_out: Path, link: int) -> dict[str, int]:
    """What link ``link`` dropped, by reason, from the plant's exit summary."""
    text = plant_out.read_text()
    lines = [ln for ln in text.splitlines() if ln.startswith("plant-sitl: stopped: ")]
    assert len(lines) == 1, text
    part = lines[0].split("; ")[1 + 2 * link + 1]
    assert part.startswith("dropped "), part
    pairs = (p.rsplit(" ", 1) for p in part[len("dropped ") :].split(", "))
    return {name: int(value) for name, value in pairs}


def _until(conn, want, what: str, timeout_s: float = WAIT_S):
    """The first message on ``conn`` for which ``want(msg)`` holds."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(blocking=True, timeout=0.2)
        if msg is not None and want(msg):
            return msg
    pytest.fail(f"no {what} within {timeout_s:g} s")


def _vehicle_heartbeat(msg) -> bool:
    return msg.get_type() == "HEARTBEAT" and msg.get_srcComponent() == 1


def _armed(state: bool):
    return lambda m: _vehicle_heartbeat(m) and bool(m.base_mode & ARMED) == state


def _ground_station(port: int, key: bytes, link_id: int):
    """A signed ground station as MAVProxy's ``signing setup`` makes one: plain pymavlink."""
    conn = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=255, source_component=190
    )
    conn.setup_signing(key, sign_outgoing=True, link_id=link_id)
    return conn


def _send_arm(conn, arm: bool) -> bytes:
    """A signed COMMAND_LONG ARM/DISARM to vehicle 1/1; returns the frame as sent."""
    msg = conn.mav.command_long_encode(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1.0 if arm else 0.0, 0, 0, 0, 0, 0, 0
    )
    conn.mav.send(msg)
    return bytes(msg.get_msgbuf())


def _hello(conn) -> None:
    """Heartbeats until the vehicle answers (it answers whoever talks to it)."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        if conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is not None:
            return
    pytest.fail("the vehicle never answered")


def test_a_signed_arm_replayed_on_the_other_link_is_refused_and_counted(tmp_path, spawn, ports):
    key_path = tmp_path / "key"
    key = write_key(key_path)
    plant = spawn("plant_sitl", [
        "--mavlink", f"udpin:127.0.0.1:{ports[0]}", "--mavlink", f"udpin:127.0.0.1:{ports[2]}",
        "--signing-key", str(key_path)], "plant")  # fmt: skip
    api, gcs = _ground_station(ports[0], key, 0), _ground_station(ports[2], key, 1)
    try:
        _hello(api)
        _hello(gcs)
        arm = _send_arm(api, True)
        _until(api, _armed(True), "armed heartbeat after the signed ARM")
        _send_arm(api, False)
        _until(api, _armed(False), "disarmed heartbeat after the signed DISARM")
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
            attacker.sendto(arm, ("127.0.0.1", ports[2]))  # the captured ARM, on the GCS link
        # then a fresh signed ARM on the GCS link: the link itself works, so the vehicle read
        # (and refused) the replay before it
        _send_arm(gcs, True)
        first_armed = _until(api, _armed(True), "armed heartbeat after the GCS's own ARM")
        assert first_armed.base_mode & ARMED
        _send_arm(gcs, False)
        _until(api, _armed(False), "disarmed heartbeat after the GCS's DISARM")
    finally:
        api.close()
        gcs.close()
    stop_process(plant)
    api_dropped, gcs_dropped = _summary_part(plant.out_path, 0), _summary_part(plant.out_path, 1)
    assert gcs_dropped["replayed"] == 1, gcs_dropped
    assert api_dropped["replayed"] == 0 and gcs_dropped["forged"] == 0, (api_dropped, gcs_dropped)
    out = plant.out_path.read_text()
    assert out.count("Armed: ") == 2, out  # the ARM of each link, not the replay


def _offboard_frames(tlog: Path) -> tuple[list[bytes], int]:
    """The signed frames the offboard sent (component 191) recorded in its tlog, and how many
    of them are ARM commands."""
    conn = mavutil.mavlink_connection(str(tlog))
    frames, arms = [], 0
    try:
        while (msg := conn.recv_match()) is not None:
            frame = bytes(msg.get_msgbuf())
            if msg.get_srcComponent() == 191 and frame[2] & mavlink.MAVLINK_IFLAG_SIGNED:
                frames.append(frame)
                arms += msg.get_type() == "COMMAND_LONG" and (
                    msg.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and msg.param1 == 1.0
                )
    finally:
        conn.close()
    return frames, arms


def test_a_restarted_offboard_flies_at_once_and_its_previous_frames_are_refused(
    tmp_path, spawn, ports
):
    """Two flights in a row against one running vehicle, the same key file: the second is
    accepted from its first frame (the vehicle drops nothing of it), and then every signed
    frame of the first flight, ARM included, sent to the vehicle again, is refused."""
    key_path = tmp_path / "key"
    write_key(key_path)
    plant = spawn("plant_sitl", [
        *(arg for url in plant_links(ports) for arg in ("--mavlink", url)),
        "--signing-key", str(key_path), "--truth-log", str(tmp_path / "truth.csv")],
        "plant")  # fmt: skip
    outs = []
    for run in (1, 2):
        cmd = python_module_command("offboard", [
            f"--connect=udpin:127.0.0.1:{ports[1]}", "--signing-key", str(key_path), *HOVER,
            "--heartbeat-timeout", "60", "--telemetry-timeout", "10",
            "--tlog", str(tmp_path / f"run{run}.tlog")])  # fmt: skip
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
        outs.append(done.stderr)
        assert done.returncode == 0 and "landed and disarmed" in done.stderr, (
            done.stderr + plant.out_path.read_text()
        )
    first, arms = _offboard_frames(tmp_path / "run1.tlog")
    second, _ = _offboard_frames(tmp_path / "run2.tlog")
    assert len(first) > 100 and len(second) > 100
    last_first = max(frame_timestamp(f)[1] for f in first)
    assert min(frame_timestamp(f)[1] for f in second) > last_first
    assert TimestampStore.beside_key(key_path).load() >= last_first  # kept beside the key
    assert arms >= 1, "the first flight's ARM is among the frames replayed"
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
        for frame in first:
            attacker.sendto(frame, ("127.0.0.1", ports[0]))
            time.sleep(0.0005)  # one datagram per tick at most: none lost to a full queue
    time.sleep(1.0)
    stop_process(plant)
    dropped = _summary_part(plant.out_path, 0)
    assert dropped["replayed"] == len(first) and dropped["forged"] == 0, dropped
    assert dropped["unsigned"] == 0 and dropped["queue full"] == 0, dropped
    truth = read_csv(tmp_path / "truth.csv")
    assert truth["armed"][-1] == 0  # the replayed ARM did nothing
    assert plant.out_path.read_text().count("Armed: ") == 2


def _bound_udp(pid: int) -> set[tuple[str, int]]:
    """The (IPv4 address, port) every UDP socket of process ``pid`` is bound to, from /proc."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:[") : -1])
    bound = set()
    for line in Path("/proc/net/udp").read_text().splitlines()[1:]:
        fields = line.split()
        if fields[9] in inodes:
            hex_ip, hex_port = fields[1].split(":")
            ip = socket.inet_ntoa(bytes.fromhex(hex_ip)[::-1])
            bound.add((ip, int(hex_port, 16)))
    return bound


def _free_instance() -> int:
    """A PX4-style instance number whose default ports (14580+i, 18570+i) are free now."""
    for instance in range(10, 200):
        try:
            for port in (14580 + instance, 18570 + instance):
                with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                    s.bind(("0.0.0.0", port))
        except OSError:
            continue
        return instance
    pytest.fail("no free instance ports")


def _wait_bound(proc, count: int) -> set[tuple[str, int]]:
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        if "listening on" in proc.out_path.read_text():
            bound = _bound_udp(proc.pid)
            if len(bound) >= count:
                return bound
        assert proc.poll() is None, proc.out_path.read_text()
        time.sleep(0.05)
    pytest.fail(f"plant never bound its sockets:\n{proc.out_path.read_text()}")


@pytest.mark.skipif(not Path("/proc/net/udp").exists(), reason="reads Linux's /proc")
def test_the_vehicle_listens_on_loopback_by_default_and_where_it_is_told(spawn):
    i = _free_instance()
    plant = spawn("plant_sitl", ["--instance", str(i)], "defaults")
    assert _wait_bound(plant, 2) == {("127.0.0.1", 14580 + i), ("127.0.0.1", 18570 + i)}
    stop_process(plant)
    out = plant.out_path.read_text()
    assert f"listening on 127.0.0.1:{14580 + i}, loopback only" in out, out
    assert f"system {i + 1}," in out
    i = _free_instance()
    everywhere = spawn("plant_sitl", ["--instance", str(i), "--listen-address", "0.0.0.0"], "all")
    assert _wait_bound(everywhere, 2) == {("0.0.0.0", 14580 + i), ("0.0.0.0", 18570 + i)}
    stop_process(everywhere)
    assert "EVERY interface: anyone on the network" in everywhere.out_path.read_text()
    port = free_udp_ports(1, "127.0.0.2")[0]
    given = spawn("plant_sitl", ["--mavlink", f"udpin:127.0.0.2:{port}"], "given")
    assert _wait_bound(given, 1) == {("127.0.0.2", port)}
    stop_process(given)


def _offboard(args: list[str]) -> subprocess.CompletedProcess:
    cmd = python_module_command("offboard", args)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def test_the_offboard_refuses_a_vehicle_it_was_not_told_to_expect(spawn, ports):
    plant = spawn("plant_sitl", [
        *(arg for url in plant_links(ports) for arg in ("--mavlink", url)),
        "--system-id", "7"], "plant")  # fmt: skip
    connect = f"--connect=udpin:127.0.0.1:{ports[1]}"
    wrong_id = _offboard([connect, "--vehicle-sysid", "1", "--heartbeat-timeout", "3"])
    assert wrong_id.returncode == 1, wrong_id.stderr
    assert (
        f"refused vehicle system 7 at 127.0.0.1:{ports[0]} (expected system 1)" in wrong_id.stderr
    )
    assert "no heartbeat of the expected vehicle (system 1)" in wrong_id.stderr
    wrong_port = _offboard(
        [connect, "--vehicle-address", "127.0.0.1:9", "--heartbeat-timeout", "3"]
    )
    assert wrong_port.returncode == 1, wrong_port.stderr
    assert "(expected address 127.0.0.1:9)" in wrong_port.stderr
    stop_process(plant)
    out = plant.out_path.read_text()
    assert "Armed: " not in out and "targets applied 0" in out, out  # it commanded nothing
    right = subprocess.Popen(
        python_module_command("offboard", [connect, "--vehicle-sysid", "7",
                                           "--vehicle-address", f"localhost:{ports[0]}"]),
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    plant = spawn("plant_sitl", [
        *(arg for url in plant_links(ports) for arg in ("--mavlink", url)),
        "--system-id", "7"], "plant2")  # fmt: skip
    try:
        found = ""
        deadline = time.monotonic() + WAIT_S
        while time.monotonic() < deadline and "found" not in found:
            found = right.stderr.readline()
            assert found or right.poll() is None, "offboard exited before finding its vehicle"
        assert f"vehicle 7/1 found at 127.0.0.1:{ports[0]}" in found, found
    finally:
        stop_process(right)
        right.stderr.close()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--vehicle-sysid", "0"], "system id 1-255"),
        (["--vehicle-sysid", "x"], "system id 1-255"),
        (["--vehicle-address", "127.0.0.1:70000"], "port 1-65535"),
        (["--vehicle-address", "no.such.host.invalid"], "cannot resolve"),
        (["--connect", "tcpin:127.0.0.1:0", "--vehicle-address", "127.0.0.1"], "needs a UDP link"),
    ],
)
def test_bad_vehicle_expectations_are_explained(args, message):
    done = _offboard([*args, "--heartbeat-timeout", "1"])
    assert done.returncode == 2 and message in done.stderr, done.stderr
