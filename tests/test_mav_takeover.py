"""The vehicle's own loops and modes around the offboard, with real processes: a take-over of a
vehicle a ground station took off (pymavlink, every parameter NaN as MAVSDK sends them), flown
from where it hovers with no arming and no take-off of its own and handed back in AUTO.LOITER,
still flying; and PX4's OFFBOARD rules for position setpoints, their loss failing safe."""

from __future__ import annotations

import math
import subprocess
import time

import numpy as np
import pytest

from quadlink.mav import mavlink, mavutil
from tools.demo import plant_links, read_csv
from tools.netutil import python_module_command

WAIT_S = 60.0
HOVER = ["--mission=hover", "--param=altitude_m=1.5", "--param=hold_s=3.0"]


def _take_off(gcs) -> None:
    """Arm and AUTO.TAKEOFF from the ground station; returns once the vehicle loiters."""
    deadline = time.monotonic() + WAIT_S
    while gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is None:
        gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        assert time.monotonic() < deadline, "the vehicle never answered"
    nan = [math.nan] * 6
    for command, first in ((mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0),
                           (mavlink.MAV_CMD_NAV_TAKEOFF, math.nan)):  # fmt: skip
        gcs.mav.command_long_send(1, 1, command, 0, first, *nan)
        ack = gcs.recv_match(type="COMMAND_ACK", blocking=True, timeout=WAIT_S,
                             condition=f"COMMAND_ACK.command=={command}")  # fmt: skip
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED, ack
    loiter = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4 << 16 | 3 << 24)
    while time.monotonic() < deadline:
        hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
        if hb is not None and hb.custom_mode == loiter[1]:
            return
    pytest.fail("the vehicle never reached AUTO.LOITER after its take-off")


def test_offboard_takes_over_a_hovering_vehicle_and_hands_it_back(tmp_path, spawn, ports):
    plant = spawn("plant_sitl", [
        *(arg for url in plant_links(ports) for arg in ("--mavlink", url)),
        "--truth-log", str(tmp_path / "truth.csv")], "plant")  # fmt: skip
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports[3]}", source_system=255)
    try:
        _take_off(gcs)
    finally:
        gcs.close()
    flown = tmp_path / "flown.csv"
    cmd = python_module_command("offboard", [
        f"--connect=udpin:127.0.0.1:{ports[1]}", *HOVER, "--log", str(flown),
        "--heartbeat-timeout", "60", "--telemetry-timeout", "10"])  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    out = done.stderr
    assert done.returncode == 0, out + plant.out_path.read_text()
    assert "taking it over where it flies" in out and "handed back in AUTO.LOITER" in out, out
    log = plant.out_path.read_text()
    assert log.count("Armed: ") == 1, log  # the ground station's: the offboard armed nothing
    assert "Mode OFFBOARD: by 1/191" in log and "Mode AUTO.LOITER: by 1/191" in log, log
    flight = read_csv(flown)
    truth = _truth_until(tmp_path / "truth.csv", flight["t_s"][-1])
    first = np.searchsorted(truth["t_s"], flight["t_s"][0])
    assert -truth["z_m"][first] == pytest.approx(2.5, abs=0.15)  # taken over at 2.5 m
    assert np.min(-truth["z_m"][first:]) > 1.0  # never near the ground: no take-off, no landing
    hold = flight["t_mission_s"] >= flight["t_mission_s"][-1] - 2.0
    idx = np.searchsorted(truth["t_s"], flight["t_s"][hold])
    err = np.hypot(truth["x_m"][idx], truth["y_m"][idx]) + np.abs(truth["z_m"][idx] + 1.5)
    assert np.max(err) < 0.05, np.max(err)  # the mission's hold at 1.5 m, flown by the offboard
    time.sleep(1.0)
    assert plant.poll() is None
    tail = read_csv(tmp_path / "truth.csv")
    assert tail["armed"][-1] == 1 and -tail["z_m"][-1] > 1.3  # still flying, the vehicle's own


def _truth_until(path, t_s: float) -> dict:
    """The truth log once it holds the row of vehicle time ``t_s``: the running plant writes
    it out every 0.1 s of wall time, so its last rows may still be on their way."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        truth = read_csv(path)
        if len(truth["t_s"]) and truth["t_s"][-1] >= t_s:
            return truth
        time.sleep(0.1)
    pytest.fail(f"the truth log never reached t = {t_s} s")


def _position_target(conn, z_m: float) -> None:
    conn.mav.set_position_target_local_ned_send(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 2552, 0.0, 0.0, z_m, 0, 0, 0, 0, 0, 0, 0.0, 0.0
    )


def _command_while_streaming(conn, command: int, *params: float, z_m: float = -1.0) -> int:
    """Send a COMMAND_LONG while streaming position targets at 20 Hz; the ACK's result."""
    p = list(params) + [math.nan] * (7 - len(params))
    conn.mav.command_long_send(1, 1, command, 0, *p)
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        _position_target(conn, z_m)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.05)
        if ack is not None and ack.command == command:
            return ack.result
    pytest.fail(f"no COMMAND_ACK for {command}")


def test_position_setpoints_follow_px4s_offboard_rules_and_their_loss_fails_safe(spawn, ports):
    """OFFBOARD is refused before setpoints stream; with SET_POSITION_TARGET_LOCAL_NED streaming
    it is accepted, the vehicle arms and its own loops fly it to the setpoint; when the stream
    stops, the offboard-loss failsafe lands it, as for actuator targets."""
    plant = spawn("plant_sitl", [arg for url in plant_links(ports) for arg in ("--mavlink", url)],
                  "plant")  # fmt: skip
    api = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports[1]}", source_system=255)
    offboard = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
    try:
        assert api.wait_heartbeat(timeout=WAIT_S) is not None
        api.mav.command_long_send(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, *offboard, 0, 0, 0, 0)
        ack = api.recv_match(type="COMMAND_ACK", blocking=True, timeout=WAIT_S)
        assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # nothing streams yet
        for _ in range(10):
            _position_target(api, -1.0)
            time.sleep(0.05)
        assert _command_while_streaming(api, mavlink.MAV_CMD_DO_SET_MODE, *offboard) == 0
        assert _command_while_streaming(api, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == 0
        deadline = time.monotonic() + WAIT_S
        z = 0.0
        while time.monotonic() < deadline and abs(z + 1.0) > 0.05:
            _position_target(api, -1.0)
            pos = api.recv_match(type="LOCAL_POSITION_NED", blocking=True, timeout=0.05)
            z = pos.z if pos is not None else z
        assert abs(z + 1.0) <= 0.05, z  # flown there by the vehicle's loops
        texts = []
        while time.monotonic() < deadline and not any("Disarmed: landed" in t for t in texts):
            msg = api.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)  # no stream
            if msg is not None:
                texts.append(msg.text)
        assert any("Failsafe: no offboard target" in t for t in texts), texts
        assert any("Disarmed: landed" in t for t in texts), texts
    finally:
        api.close()
    assert "Mode AUTO.LAND: offboard lost" in plant.out_path.read_text()
