"""Reliability of the two-process loop with real processes and sockets: signing under attack,
hostile floods, a lossy link, a total outage, and logs after kills."""

from __future__ import annotations

import re
import signal
import socket
import threading
import time

import numpy as np
import pytest

from offboard.missions import get_mission
from plant_sitl.true_vehicle import load_vehicle_model
from quadlink.mav import mavlink, mavutil
from tools.demo import read_csv, score_run
from tools.faultrun import Flight, fly_with_faults
from tools.hostile import FrameFactory, flood
from tools.keygen import write_key
from tools.linkproxy import LinkFaults
from tools.netutil import START_UP_WAIT_S
from tools.simulation import get_case

HOVER = {"altitude_m": 0.6, "hold_s": 3.0, "t_takeoff_s": 0.5, "climb_s": 2.0}


def _dropped(plant_out, link: int = 0) -> dict[str, int]:
    """The plant's exit summary of what link ``link`` dropped, by reason."""
    text = plant_out.read_text()
    summary = re.search(r"stopped: (.*)", text)
    assert summary, text
    part = summary.group(1).split("; ")[1 + 2 * link + 1]
    assert part.startswith("dropped "), part
    return {k: int(v) for v, k in ((p.split(" ")[-1], " ".join(p.split(" ")[:-1]))
                                   for p in part[len("dropped "):].split(", "))}  # fmt: skip


def _hold_error_m(run, params) -> float:
    truth, flown = read_csv(run.truth_log), read_csv(run.flight_log)
    mission = get_mission("hover", **params)
    hold = (flown["t_mission_s"] >= mission.t_track_s) & (flown["t_mission_s"] <= mission.t_end_s)
    idx = np.searchsorted(np.round(truth["t_s"] * 1e6), np.round(flown["t_s"][hold] * 1e6))
    p_true = np.column_stack([truth[c][idx] for c in ("x_m", "y_m", "z_m")])
    p_ref = np.column_stack([flown[c][hold] for c in ("ref_x_m", "ref_y_m", "ref_z_m")])
    assert hold.sum() > 100
    return float(np.max(np.linalg.norm(p_true - p_ref, axis=1)))


def _signed_frames(tlog_path, kind: str, count: int) -> list[bytes]:
    """Raw signed frames of type ``kind`` the offboard recorded (for replaying)."""
    tlog = mavutil.mavlink_connection(str(tlog_path))
    frames = []
    try:
        while len(frames) < count and (msg := tlog.recv_match(type=kind)) is not None:
            if msg.get_srcComponent() == 191:
                frames.append(bytes(msg.get_msgbuf()))
    finally:
        tlog.close()
    return frames


def _offboard_dropped(offboard_out) -> dict[str, int]:
    """The offboard's exit line of what it refused, by reason."""
    found = re.findall(r"^offboard: dropped (.*)$", offboard_out.read_text(), re.MULTILINE)
    assert len(found) == 1, offboard_out.read_text()
    return {k: int(v) for k, v in (p.rsplit(" ", 1) for p in found[0].split(", "))}


def _udp_no_ports() -> int | None:
    """Linux's count of UDP datagrams no socket would take (None where it is not readable)."""
    try:
        with open("/proc/net/snmp") as f:
            rows = [ln.split() for ln in f if ln.startswith("Udp:")]
        return int(dict(zip(rows[0][1:], rows[1][1:], strict=True))["NoPorts"])
    except (OSError, IndexError, KeyError, ValueError):
        return None


def test_signed_flight_ignores_forgeries_replays_unsigned_commands_and_a_flood(tmp_path):
    key = tmp_path / "key"
    write_key(key)
    sent: dict[str, int] = {}

    def attack(f: Flight) -> None:
        assert f.wait_airborne(0.3, 120)
        plant, off = ("127.0.0.1", f.ports.plant), ("127.0.0.1", f.ports.offboard)
        as_offboard = FrameFactory(seed=1, source_system=1, source_component=191)
        as_plant = FrameFactory(seed=2, source_system=1, source_component=1)
        disarm = mavlink.MAVLink(None, srcSystem=1, srcComponent=191).command_long_encode(
            1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0
        )
        unsigned_disarm = disarm.pack(mavlink.MAVLink(None, srcSystem=1, srcComponent=191))
        replays = _signed_frames(f.workdir / "flight.tlog", "SET_ACTUATOR_CONTROL_TARGET", 20)
        sent["no_ports_before"] = _udp_no_ports()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            for _ in range(20):
                sock.sendto(as_offboard.bad_signature(), plant)  # far-future forgeries
                sock.sendto(as_plant.bad_signature(), off)
                sock.sendto(unsigned_disarm, plant)
                time.sleep(0.02)
            for frame in replays:
                sock.sendto(frame, plant)
        sent["replays"] = len(replays)
        sent["flood_plant"] = sum(flood(plant, rate_pps=3000, duration_s=1.0, seed=3).values())
        sent["flood_offboard"] = sum(flood(off, rate_pps=3000, duration_s=1.0, seed=4).values())
        sent["no_ports_after"] = _udp_no_ports()

    run = fly_with_faults(tmp_path, "hover", HOVER, plant_args=["--signing-key", str(key)],
                          offboard_args=["--signing-key", str(key)], during=attack,
                          timeout_s=300)  # fmt: skip
    out = run.offboard_out.read_text() + run.plant_out.read_text()
    assert run.offboard_rc == 0, out
    dropped = _dropped(run.plant_out)
    assert dropped["forged"] >= 20 and dropped["unsigned"] >= 20, dropped
    assert dropped["replayed"] >= sent["replays"] > 0, dropped
    assert sent["flood_plant"] > 1500 and sent["flood_offboard"] > 1500, sent  # they happened
    # each datagram sent to the plant was refused and counted by it, or dropped by the kernel
    # on its full receive queue ("queue full"): more, when junk holds several frames
    assert sum(dropped.values()) >= sent["flood_plant"] + 40 + sent["replays"], (dropped, sent)
    # the offboard's socket is connected to the vehicle: the kernel dropped its 20 forgeries
    # and its flood (no socket takes them) before its parser or guard saw any
    refused = _offboard_dropped(run.offboard_out)
    assert [refused[k] for k in ("bad", "unsigned", "forged", "replayed")] == [0] * 4, refused
    if sent["no_ports_before"] is not None:  # system-wide: others' traffic only adds to it
        no_ports = sent["no_ports_after"] - sent["no_ports_before"]
        assert no_ports >= 20 + sent["flood_offboard"], (no_ports, sent)
    assert "Link 0 dropped" in run.plant_out.read_text()  # the rate-limited STATUSTEXT
    assert _hold_error_m(run, HOVER) < 0.05
    truth = read_csv(run.truth_log)
    assert truth["armed"][-1] == 0 and abs(truth["z_m"][-1]) < 0.02


def test_plant_keeps_physics_and_telemetry_on_time_under_a_junk_flood(tmp_path, spawn, ports):
    plant = spawn("plant_sitl", [
        "--mavlink", f"udpin:127.0.0.1:{ports[0]}@127.0.0.1:{ports[1]}",
        "--mavlink", f"udpin:127.0.0.1:{ports[2]}@127.0.0.1:{ports[3]}",
        "--rate", "HIGHRES_IMU=100"], "plant")  # fmt: skip
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports[3]}", source_system=255)
    try:
        assert gcs.wait_heartbeat(timeout=START_UP_WAIT_S) is not None, "no HEARTBEAT"
        stamps: list[int] = []
        sent = {}
        junk = threading.Thread(target=lambda: sent.update(
            flood(("127.0.0.1", ports[0]), rate_pps=5000, duration_s=1.5, seed=5)))  # fmt: skip
        junk.start()
        while junk.is_alive():
            msg = gcs.recv_match(type="HIGHRES_IMU", blocking=True, timeout=0.5)
            if msg is not None:
                stamps.append(msg.time_usec)
        junk.join()
        assert plant.poll() is None, plant.out_path.read_text()
        assert len(stamps) > 50
        assert set(np.diff(stamps)) == {10_000}  # every sample, 10 ms apart in vehicle time
        version = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        gcs.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, version, 0, 0, 0, 0,
                                  0, 0)  # fmt: skip
        ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=3)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert sum(sent.values()) > 3000
    finally:
        gcs.close()


FIG8 = {"t_takeoff_s": 0.5, "t_figure8_s": 6.0, "laps": 0.4, "extra_s": 0.5}


def test_figure8_over_a_lossy_delayed_link_still_tracks(tmp_path):
    """5 % loss each way and 10 ms ± 2.5 ms each way, seeded, flown as a user would: with the
    default latency compensation (--latency-ms auto). The sample-to-actuation delay is the
    link's 20 ms plus the offboard's computing and the vehicle's tick (3-6 ms here, more on a
    slow machine), which puts the paper's gains alone on their cliff (20 ms tracks, 30 ms does
    not: `quad-sim --delay-ms`); the offboard measures the delay before arming and predicts
    over it, so the claim holds whatever the machine adds."""
    faults = LinkFaults(loss=0.05, delay_s=0.010, jitter_s=0.0025)
    run = fly_with_faults(tmp_path, "figure8", FIG8, to_offboard=faults, to_vehicle=faults,
                          seed=11, timeout_s=300)  # fmt: skip
    assert run.offboard_rc == 0, run.output()
    said = re.search(r"sample-to-actuation delay ([\d.]+) ms .*predicting (\d+) ms ahead",
                     run.offboard_out.read_text())  # fmt: skip
    assert said, run.offboard_out.read_text()
    # in vehicle time: the link's 20 ms wall plus computing, or less when the host is so loaded
    # that the plant's schedule slips (vehicle time then runs slower than the wall)
    assert 8.0 <= float(said.group(1)) <= 45.0, said.group(0)
    result = score_run(run, get_mission("figure8", **FIG8), get_case("nominal"),
                       load_vehicle_model().motor_thrust_max_n)  # fmt: skip
    proxy = (tmp_path / "proxy.txt").read_text()
    lost = [int(x) for x in re.findall(r"lost (\d+)", proxy)]
    assert min(lost) > 20, proxy
    # today 7.3-8.4 mm over the flights measured (quiet and with both cores busy); real-time
    # flights vary with the host's scheduling, hence more margin than the in-process bounds' 5 %
    # (without compensation: 1.03 m, `quad-bench --only reliability_lossy_link`)
    assert result.metrics.rmse_m < 0.020, result.metrics


def test_figure8_over_20_ms_each_way_tracks_with_latency_compensation(tmp_path):
    """5 % loss and 20 ms ± 5 ms each way (about 41 ms from sample to actuation, where the
    paper's gains alone go unstable): the offboard measures the delay with TIMESYNC before
    arming (the default, --latency-ms auto), predicts the state that far ahead
    (offboard.predictor) and tracks."""
    faults = LinkFaults(loss=0.05, delay_s=0.020, jitter_s=0.005)
    run = fly_with_faults(tmp_path, "figure8", FIG8, to_offboard=faults, to_vehicle=faults,
                          seed=11, timeout_s=300)  # fmt: skip
    assert run.offboard_rc == 0, run.output()
    said = re.search(r"sample-to-actuation delay ([\d.]+) ms .*predicting (\d+) ms ahead",
                     run.offboard_out.read_text())  # fmt: skip
    assert said, run.offboard_out.read_text()
    # vehicle time, as above: 40 ms and more, or less on a host loaded enough to slip
    assert 20.0 <= float(said.group(1)) <= 60.0 and int(said.group(2)) >= 20, said.group(0)
    result = score_run(run, get_mission("figure8", **FIG8), get_case("nominal"),
                       load_vehicle_model().motor_thrust_max_n)  # fmt: skip
    # today 7.3-8.4 mm over the flights measured (quiet and with both cores busy); real-time
    # flights vary with the host's scheduling, hence more margin than the in-process bounds' 5 %
    # (without compensation: 1.03 m, `quad-bench --only reliability_lossy_link`)
    assert result.metrics.rmse_m < 0.020, result.metrics
    assert result.metrics.max_tilt_deg < 30.0, result.metrics


def test_total_outage_engages_the_failsafe_and_the_offboard_reports_it(tmp_path):
    def cut(f: Flight) -> None:
        assert f.wait_airborne(0.4, 120)
        f.proxy.set_outage(True)
        time.sleep(2.0)
        f.proxy.set_outage(False)
        # the failsafe lands in vehicle time, which runs slower than the wall on a loaded
        # host (the plant's schedule slips): wait for the landing, not for a wall-clock guess
        assert f.wait_disarmed(120)

    run = fly_with_faults(tmp_path, "hover", HOVER, to_offboard=LinkFaults(),
                          to_vehicle=LinkFaults(), during=cut, timeout_s=300)  # fmt: skip
    assert run.offboard_rc == 1
    assert "no telemetry from the vehicle" in run.offboard_out.read_text()
    plant_text = run.plant_out.read_text()
    assert "Failsafe: no offboard target" in plant_text and "Disarmed: landed" in plant_text
    truth, flown = read_csv(run.truth_log), read_csv(run.flight_log)
    assert truth["armed"][-1] == 0 and abs(truth["z_m"][-1]) < 0.02
    assert flown["t_s"].size > 100 and np.all(np.isfinite(flown["thrust_n"]))


@pytest.mark.parametrize("victim", ["plant", "offboard"])
def test_logs_are_whole_after_the_other_process_is_killed(tmp_path, victim):
    killed_at: dict[str, float] = {}

    def kill(f: Flight) -> None:
        assert f.wait_airborne(0.4, 120)
        proc = f.plant if victim == "plant" else f.offboard
        proc.kill()  # SIGKILL: no chance to flush anything
        killed_at["t"] = time.monotonic()
        if victim == "offboard":
            assert f.wait_disarmed(120)  # the failsafe lands the vehicle

    run = fly_with_faults(tmp_path, "hover", HOVER, during=kill, timeout_s=300)
    assert killed_at
    assert (run.plant_rc if victim == "plant" else run.offboard_rc) == -signal.SIGKILL, victim
    truth, flown = read_csv(run.truth_log), read_csv(run.flight_log)
    for path in (run.truth_log, run.flight_log):
        lines = path.read_text().splitlines()
        width = len(lines[0].split(","))
        assert all(len(ln.split(",")) == width for ln in lines[1:-1])  # only the last may be cut
    tlog = mavutil.mavlink_connection(str(run.tlog))
    kinds = set()
    while (msg := tlog.recv_match()) is not None:
        kinds.add(msg.get_type())
    tlog.close()
    assert {"HIGHRES_IMU", "SET_ACTUATOR_CONTROL_TARGET"} <= kinds
    if victim == "plant":
        assert run.offboard_rc == 1 and "no telemetry" in run.offboard_out.read_text()
        # the killed plant's truth log reaches to within a fraction of a second (vehicle time)
        # of the last sample the offboard got
        assert flown["t_s"][-1] - truth["t_s"][-1] < 0.25
    else:
        assert "Failsafe: no offboard target" in run.plant_out.read_text()
        assert truth["armed"][-1] == 0 and abs(truth["z_m"][-1]) < 0.02
        assert truth["t_s"][-1] - flown["t_s"][-1] > 0.5  # the plant flew on and landed
