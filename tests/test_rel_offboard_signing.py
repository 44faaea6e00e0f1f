"""The offboard's signing guard under hostile traffic over real sockets, read from the counters
of its exit line ("offboard: dropped bad N, unsigned N, forged N, replayed N, ...").

Once the offboard has locked onto the vehicle's heartbeat its UDP socket is connected to the
vehicle's address and the kernel drops everyone else's datagrams, so the guard only ever sees
hostile frames (1) before lock-on, from any address, and (2) after lock-on, from the vehicle's
own address and port. Each test covers one of the two, with exact counts: every hostile frame
is sent before a genuine one that the offboard is seen to act on, and frames of one socket
reach the other in order, so by then the offboard has read (and counted) all of them."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import time

import numpy as np
import pytest

from quadlink.mav import mavlink
from tools.demo import plant_links, read_csv
from tools.keygen import write_key
from tools.netutil import stop_process

FAR_FUTURE = 2**47  # signing timestamp (10 µs units): centuries ahead of any clock
SIGNING_EPOCH_S = 1420070400  # MAVLink signing timestamps count from 2015-01-01
HOVER = ["--mission=hover", "--param=altitude_m=0.5", "--param=hold_s=1.0",
         "--param=t_takeoff_s=0.3", "--param=climb_s=1.0"]  # fmt: skip
QUADROTOR_HEARTBEAT = (mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0,
                       mavlink.MAV_STATE_STANDBY, 3)  # fmt: skip


def _signing_now() -> int:
    """MAVLink's signing clock now (10 µs since 2015), as a genuine sender starts it."""
    return int((time.time() - SIGNING_EPOCH_S) * 1e5)


class _Sender:
    """Encodes frames as system/component (1, 1), the vehicle, optionally signed with ``key``
    on ``link_id`` starting at signing timestamp ``timestamp`` (default: now)."""

    def __init__(self, key: bytes | None = None, link_id: int = 0, timestamp: int | None = None):
        self.frames: list[bytes] = []
        self.mav = mavlink.MAVLink(self, srcSystem=1, srcComponent=1)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = _signing_now() if timestamp is None else timestamp

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))

    def frame(self, msg) -> bytes:
        self.mav.send(msg)
        return self.frames[-1]

    def heartbeat(self, base_mode: int = 0) -> bytes:
        hb = list(QUADROTOR_HEARTBEAT)
        hb[2] = base_mode
        return self.frame(mavlink.MAVLink_heartbeat_message(*hb))

    def imu(self, stamp_us: int) -> bytes:
        """A HIGHRES_IMU at rest on level ground: the sample the offboard answers."""
        return self.frame(mavlink.MAVLink_highres_imu_message(
            stamp_us, 0.0, 0.0, -9.81, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1013.0, 0.0, 0.0, 20.0,
            0x3F, 0))  # fmt: skip


def _dropped(out_text: str) -> dict[str, int]:
    """The counters of the offboard's exit line, by name."""
    found = re.findall(r"^offboard: dropped (.*)$", out_text, re.MULTILINE)
    assert len(found) == 1, out_text
    counts = {}
    for part in found[0].split(", "):
        name, value = part.rsplit(" ", 1)
        counts[name] = int(value)
    assert {"bad", "unsigned", "forged", "replayed"} <= set(counts), found[0]
    return counts


def _wait_for_text(proc, text: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if text in proc.out_path.read_text():
            return
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    pytest.fail(f"no {text!r} from {proc.args[2]}:\n{proc.out_path.read_text()}")


def _nothing_waiting(sock: socket.socket) -> bool:
    sock.setblocking(False)
    try:
        sock.recvfrom(65535)
    except BlockingIOError:
        return True
    return False


def test_offboard_waiting_for_its_vehicle_refuses_forged_unsigned_and_stale_heartbeats(
    tmp_path, spawn, ports
):
    """Before lock-on, from another socket: vehicle heartbeats signed with another key and
    stamped far in the future on the real vehicle's own stream (link 0, system 1, component 1:
    under pymavlink's own check they would lock the vehicle out), unsigned ones, and ones
    signed with the right key but recorded over a minute ago (replays). Then the real signed
    vehicle comes and the flight goes as usual; 20 more of each after lock-on never reach the
    guard (the kernel drops them) and the forger never hears from the offboard."""
    key_path = tmp_path / "key"
    key = write_key(key_path)
    offboard = spawn("offboard", [
        f"--connect=udpin:127.0.0.1:{ports[1]}", "--signing-key", str(key_path), *HOVER,
        "--heartbeat-timeout", "90", "--telemetry-timeout", "10",
        "--log", str(tmp_path / "flown.csv")], "offboard")  # fmt: skip
    _wait_for_text(offboard, "waiting for a vehicle heartbeat", 60)  # its socket is bound
    off = ("127.0.0.1", ports[1])
    forger = _Sender(os.urandom(32), link_id=0, timestamp=FAR_FUTURE)
    unsigned = _Sender()
    stale = _Sender(key, link_id=0, timestamp=_signing_now() - 120 * 100_000)  # 2 min old
    n = 20
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
        attacker.bind(("127.0.0.1", 0))
        for _ in range(n):
            for sender in (forger, unsigned, stale):
                attacker.sendto(sender.heartbeat(), off)
        # all queued ahead of the vehicle's first frame: read and counted before lock-on
        plant = spawn("plant_sitl", [
            *(arg for url in plant_links(ports) for arg in ("--mavlink", url)), "--lockstep",
            "--signing-key", str(key_path), "--truth-log", str(tmp_path / "truth.csv")],
            "plant")  # fmt: skip
        _wait_for_text(offboard, "vehicle 1/1 found", 90)
        for _ in range(n):
            for sender in (forger, unsigned, stale):
                attacker.sendto(sender.heartbeat(), off)
        try:
            rc = offboard.wait(timeout=180)
        except subprocess.TimeoutExpired:
            rc = stop_process(offboard)
        out = offboard.out_path.read_text()
        assert rc == 0 and "landed and disarmed" in out, out + plant.out_path.read_text()
        assert _nothing_waiting(attacker)  # never answered, let alone locked onto
    dropped = _dropped(out)
    assert (dropped["forged"], dropped["unsigned"], dropped["replayed"]) == (n, n, n), dropped
    assert dropped["bad"] == 0, dropped
    stop_process(plant)
    truth = read_csv(tmp_path / "truth.csv")
    assert np.max(-truth["z_m"]) > 0.4 and truth["armed"][-1] == 0  # it flew, landed, disarmed


class _FakeVehicle:
    """A vehicle played by the test over one UDP socket: signed heartbeats, samples (position,
    attitude, IMU) at rest stamped 10 ms apart, COMMAND_ACKs for the stream settings, and
    whatever else the test sends from the same socket."""

    def __init__(self, key: bytes, offboard: tuple[str, int]) -> None:
        self.offboard = offboard
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.genuine = _Sender(key, link_id=0)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.stamp_us = 1_000_000
        self.answered: list[int] = []  # time_usec of every actuator target received
        self.commands: list[int] = []

    def close(self) -> None:
        self.sock.close()

    def send(self, frame: bytes) -> None:
        self.sock.sendto(frame, self.offboard)

    def _read(self, timeout_s: float) -> bool:
        """Handle the next datagram from the offboard within ``timeout_s`` (False: none)."""
        self.sock.settimeout(timeout_s)
        try:
            data, _ = self.sock.recvfrom(65535)
        except TimeoutError:
            return False
        for msg in self.parser.parse_buffer(data) or []:
            kind = msg.get_type()
            if kind == "SET_ACTUATOR_CONTROL_TARGET":
                self.answered.append(msg.time_usec)
            elif kind == "COMMAND_LONG":
                self.commands.append(msg.command)
                if msg.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                    self.send(self.genuine.frame(mavlink.MAVLink_command_ack_message(
                        msg.command, mavlink.MAV_RESULT_ACCEPTED, 0, 0, 1, 191)))  # fmt: skip
        return True

    def lock_on(self, timeout_s: float) -> None:
        """Heartbeats until the offboard answers (it only answers a valid sender)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.send(self.genuine.heartbeat())
            if self._read(0.5):
                return
        pytest.fail("the offboard never answered the fake vehicle's heartbeat")

    def sample(self, timeout_s: float) -> bool:
        """Send the next genuine sample; True once the target answering it has come."""
        self.stamp_us += 10_000
        g = self.genuine
        self.send(g.frame(mavlink.MAVLink_local_position_ned_message(
            self.stamp_us // 1000, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)))  # fmt: skip
        self.send(g.frame(mavlink.MAVLink_attitude_quaternion_message(
            self.stamp_us // 1000, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, [0.0] * 4)))  # fmt: skip
        self.send(g.imu(self.stamp_us))
        deadline = time.monotonic() + timeout_s
        while self.stamp_us not in self.answered and time.monotonic() < deadline:
            self._read(min(0.2, max(deadline - time.monotonic(), 0.01)))
        return self.stamp_us in self.answered


def test_offboard_locked_on_refuses_forgeries_from_the_vehicles_own_address(tmp_path, spawn, ports):
    """After lock-on, from the vehicle's own socket (the one address the kernel lets through):
    IMU samples and heartbeats signed with another key and stamped far in the future on the
    vehicle's stream, unsigned ones, and exact replays of frames the offboard already accepted.
    None is acted on (no actuator target ever echoes a hostile sample's stamp), each is counted
    once by its kind, and every genuine sample after them is still answered: the far-future
    forgeries did not lock the vehicle out."""
    key_path = tmp_path / "key"
    key = write_key(key_path)
    offboard = spawn("offboard", [
        f"--connect=udpin:127.0.0.1:{ports[1]}", "--signing-key", str(key_path), *HOVER,
        "--heartbeat-timeout", "90", "--telemetry-timeout", "90"], "offboard")  # fmt: skip
    _wait_for_text(offboard, "waiting for a vehicle heartbeat", 60)
    vehicle = _FakeVehicle(key, ("127.0.0.1", ports[1]))
    forger = _Sender(os.urandom(32), link_id=0, timestamp=FAR_FUTURE)
    unsigned = _Sender()
    n = 10
    hostile_stamps: list[int] = []
    replays: list[bytes] = []
    try:
        vehicle.lock_on(60)
        for _ in range(5):
            assert vehicle.sample(30), offboard.out_path.read_text()
        replays = vehicle.genuine.frames[-2 * n :]  # all sent and accepted already
        for i in range(n):
            for sender, offset in ((forger, 3_000), (unsigned, 6_000)):
                hostile_stamps.append(vehicle.stamp_us + offset + i)  # newer than the last
                vehicle.send(sender.imu(hostile_stamps[-1]))
                vehicle.send(sender.heartbeat(base_mode=mavlink.MAV_MODE_FLAG_SAFETY_ARMED))
        for frame in replays:
            vehicle.send(frame)
        for k in range(20):  # every genuine sample after them is still answered
            assert vehicle.sample(30), f"sample {k}: {offboard.out_path.read_text()}"
        assert not set(hostile_stamps) & set(vehicle.answered), vehicle.answered
        assert mavlink.MAV_CMD_SET_MESSAGE_INTERVAL in vehicle.commands
    finally:
        vehicle.close()
    offboard.send_signal(signal.SIGTERM)
    try:
        offboard.wait(timeout=30)
    except subprocess.TimeoutExpired:
        stop_process(offboard)
    out = offboard.out_path.read_text()
    assert "vehicle 1/1 found" in out, out
    dropped = _dropped(out)
    counts = (dropped["forged"], dropped["unsigned"], dropped["replayed"])
    assert counts == (2 * n, 2 * n, len(replays)) and len(replays) > 10, dropped
    assert dropped["bad"] == 0 and dropped["stamp jumps"] == 0, dropped
