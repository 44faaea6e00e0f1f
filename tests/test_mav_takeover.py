"""The offboard takes over a vehicle that is already flying, and hands it back.

A ground station (pymavlink, on the vehicle's GCS link) arms the vehicle and takes off with the
vehicle's own AUTO.TAKEOFF (every parameter NaN, as MAVSDK sends it); it then hovers in
AUTO.LOITER at the default 2.5 m. ``offboard`` started then flies its mission from there, with
no arming and no take-off of its own (a smooth move from where the vehicle hovers to the
mission's start), and at the end hands the vehicle back in AUTO.LOITER, still flying."""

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
    truth = read_csv(tmp_path / "truth.csv")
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
