"""The MAVLink loop with real processes on free loopback UDP ports."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from test_sim import flown

from offboard.missions import get_mission, with_landing
from plant_sitl.true_vehicle import load_vehicle_model
from quadlink.mav import mavutil
from tools.demo import check_flown_reference, fly_loopback, plant_links, read_csv, score_run
from tools.netutil import START_UP_WAIT_S
from tools.simulation import get_case

mavlink = mavutil.mavlink
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
HOVER = {"altitude_m": 0.6, "hold_s": 3.0, "t_takeoff_s": 0.5, "climb_s": 2.0}


def test_offboard_exits_with_clear_error_when_no_vehicle_answers(ports):
    proc = subprocess.run(
        [sys.executable, "-m", "offboard", f"--connect=udpin:127.0.0.1:{ports[0]}",
         "--heartbeat-timeout", "1"],
        capture_output=True, text=True, timeout=180,  # a failure bound (slow start-up)
    )  # fmt: skip
    assert proc.returncode == 1
    assert "no vehicle heartbeat" in proc.stderr and "within 1 s" in proc.stderr


def test_offboard_rejects_unknown_mission_parameter():
    proc = subprocess.run(
        [sys.executable, "-m", "offboard", "--mission", "hover", "--param", "altitude=3"],
        capture_output=True, text=True, timeout=180,  # a failure bound (slow start-up)
    )  # fmt: skip
    assert proc.returncode == 2 and "no parameter(s) altitude" in proc.stderr


def test_offboard_offers_the_estimators_but_not_truth():
    proc = subprocess.run(
        [sys.executable, "-m", "offboard", "--estimator", "truth"],
        capture_output=True, text=True, timeout=180,  # a failure bound (slow start-up)
    )  # fmt: skip
    assert proc.returncode == 2 and "invalid choice: 'truth'" in proc.stderr
    assert "ekf" in proc.stderr and "px4" in proc.stderr and "fd" in proc.stderr


@pytest.mark.slow
def test_paper_scenario_in_lockstep_tracks_like_in_process(tmp_path):
    run = fly_loopback(tmp_path, "paper", plant_args=["--lockstep"], timeout_s=600)
    assert run.offboard_rc == 0, run.output()
    assert run.plant_rc == 0, run.output()
    mission = get_mission("paper")
    case = get_case("nominal")
    loop = score_run(run, mission, case, load_vehicle_model().motor_thrust_max_n)
    ref = flown("nominal")  # in-process, the same estimator as the offboard's default (EKF)
    # lockstep flights repeat exactly (test_lockstep_flights_repeat_exactly_in_mission_time), so
    # `quad-demo`'s figure is held like the in-process ones: today's value plus 5 %
    assert loop.metrics.rmse_m <= 4.8e-3, loop.metrics  # today 4.560 mm
    # and it flies as the in-process loop does: today 4.560 against 4.559 mm (0.02 %)
    assert abs(loop.metrics.rmse_m - ref.metrics.rmse_m) <= 0.01 * ref.metrics.rmse_m
    truth = read_csv(run.truth_log)
    assert truth["armed"][-1] == 0 and abs(truth["z_m"][-1]) < 0.01  # landed and disarmed
    kinds = {"in": set(), "out": set()}
    tlog = mavutil.mavlink_connection(str(run.tlog))
    while (msg := tlog.recv_match()) is not None:
        kinds["out" if msg.get_srcComponent() == 191 else "in"].add(msg.get_type())
    tlog.close()
    assert {"HIGHRES_IMU", "HEARTBEAT", "COMMAND_ACK"} <= kinds["in"]
    assert {"SET_ACTUATOR_CONTROL_TARGET", "COMMAND_LONG"} <= kinds["out"]


def test_short_real_time_hover_holds_within_5_cm(tmp_path):
    run = fly_loopback(tmp_path, "hover", HOVER, plant_args=["--speed", "1"], timeout_s=300)
    assert run.offboard_rc == 0, run.output()
    truth, flown = read_csv(run.truth_log), read_csv(run.flight_log)
    mission = get_mission("hover", **HOVER)
    # it is scored against the reference it logged: that is the mission asked for, landing
    # included, to the log's 9 digits (and the check tells a mission 1 mm higher apart)
    assert check_flown_reference(flown, with_landing(mission), math.inf) == flown["t_s"].size
    higher = get_mission("hover", **{**HOVER, "altitude_m": HOVER["altitude_m"] + 1e-3})
    with pytest.raises(ValueError, match=r"ref_v?z_m"):
        check_flown_reference(flown, with_landing(higher), math.inf)
    hold = (flown["t_mission_s"] >= mission.t_track_s) & (flown["t_mission_s"] <= mission.t_end_s)
    stamps = np.round(flown["t_s"][hold] * 1e6)
    idx = np.searchsorted(np.round(truth["t_s"] * 1e6), stamps)
    p_true = np.column_stack([truth[c][idx] for c in ("x_m", "y_m", "z_m")])
    p_ref = np.column_stack([flown[c][hold] for c in ("ref_x_m", "ref_y_m", "ref_z_m")])
    assert hold.sum() > 200
    assert np.max(np.linalg.norm(p_true - p_ref, axis=1)) < 0.05


def _watch(gcs, until, timeout_s):
    """Read the ground-station link until ``until(msg)`` is true; returns that message.
    ``timeout_s`` (wall) bounds a failure only: a loaded or slow host takes its time."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = gcs.recv_match(blocking=True, timeout=0.2)
        if msg is not None and until(msg):
            return msg
    pytest.fail("the vehicle did not get there in time")


def _start_pair(spawn, ports, tmp_path, mission_args, plant_extra=()):
    links = [arg for url in plant_links(ports) for arg in ("--mavlink", url)]
    plant_args = [*links, "--truth-log", str(tmp_path / "truth.csv"), *plant_extra]
    plant = spawn("plant_sitl", plant_args, "plant")
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports[3]}", source_system=255)
    offboard = spawn(
        "offboard",
        [
            f"--connect=udpin:127.0.0.1:{ports[1]}",
            f"--heartbeat-timeout={START_UP_WAIT_S:g}",
            *mission_args,
        ],
        "offboard",
    )
    return plant, offboard, gcs


@pytest.mark.parametrize("failsafe", ["land", "kill"])
def test_killing_the_offboard_mid_flight_triggers_the_failsafe(failsafe, spawn, ports, tmp_path):
    hover = ["--mission=hover", "--param=altitude_m=1.0", "--param=t_takeoff_s=0.5",
             "--param=climb_s=1.5"]  # fmt: skip
    plant, offboard, gcs = _start_pair(
        spawn, ports, tmp_path, hover,
        ["--lockstep", "--lockstep-wait", "0.2", "--failsafe", failsafe],
    )  # fmt: skip
    try:
        _watch(gcs, lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.z < -0.8, START_UP_WAIT_S)
        offboard.send_signal(signal.SIGKILL)
        offboard.wait(timeout=5)
        text = _watch(gcs, lambda m: m.get_type() == "STATUSTEXT" and "Failsafe" in m.text, 60)
        assert failsafe in text.text
        if failsafe == "land":
            land = 4 << 16 | 6 << 24
            _watch(gcs, lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == land, 60)
        _watch(gcs, lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & ARMED, 60)
        if failsafe == "kill":  # motors off in the air: it falls
            _watch(gcs, lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.z > -0.01, 60)
        pos = _watch(gcs, lambda m: m.get_type() == "LOCAL_POSITION_NED", 60)
        assert abs(pos.z) < 0.02
    finally:
        gcs.close()
    assert plant.poll() is None  # the vehicle keeps running


def test_ctrl_c_before_take_off_disarms_and_exits_cleanly(spawn, ports, tmp_path):
    _, offboard, gcs = _start_pair(
        spawn, ports, tmp_path, ["--mission=hover", "--param=t_takeoff_s=30"], ["--speed", "1"]
    )
    try:
        _watch(gcs, lambda m: m.get_type() == "HEARTBEAT" and m.base_mode & ARMED, START_UP_WAIT_S)
        offboard.send_signal(signal.SIGINT)
        assert offboard.wait(timeout=60) == 0, offboard.out_path.read_text()
        _watch(gcs, lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & ARMED, 60)
    finally:
        gcs.close()
    assert "interrupted: disarming" in offboard.out_path.read_text()


def test_ctrl_c_in_flight_lands_then_disarms(tmp_path, spawn, ports):
    _, offboard, gcs = _start_pair(
        spawn, ports, tmp_path, ["--mission=hover", "--param=t_takeoff_s=0.5",
                                 "--param=climb_s=1.5", "--param=altitude_m=0.5"],
        ["--lockstep"],
    )  # fmt: skip
    try:
        _watch(gcs, lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.z < -0.45, START_UP_WAIT_S)
        offboard.send_signal(signal.SIGINT)
        assert offboard.wait(timeout=120) == 0, offboard.out_path.read_text()
    finally:
        gcs.close()
    out = offboard.out_path.read_text()
    assert "interrupted: landing" in out and "landed and disarmed" in out


def test_bad_link_url_is_a_clear_error():
    proc = subprocess.run(
        [sys.executable, "-m", "plant_sitl", "--mavlink", "udpin:127.0.0.1:99999"],
        capture_output=True, text=True, timeout=180,  # a failure bound (slow start-up)
    )  # fmt: skip
    assert proc.returncode == 2 and "cannot open MAVLink link" in proc.stderr


def test_offboard_reaches_a_vehicle_that_only_answers(spawn, ports, tmp_path):
    spawn("plant_sitl", ["--lockstep", "--mavlink", f"udpin:127.0.0.1:{ports[0]}"], "plant")
    proc = subprocess.run(
        [sys.executable, "-m", "offboard", f"--connect=udpout:127.0.0.1:{ports[0]}",
         "--mission=hover", "--param=hold_s=0.5", "--param=climb_s=1", "--param=altitude_m=0.3",
         "--param=t_takeoff_s=0.2"],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "landed and disarmed" in proc.stderr


def test_lockstep_flights_repeat_exactly_in_mission_time(tmp_path):
    params = {"altitude_m": 0.5, "hold_s": 1.0, "t_takeoff_s": 0.2, "climb_s": 1.0}
    flown = []
    for k in range(2):
        run = fly_loopback(tmp_path / str(k), "hover", params, ["--lockstep"], timeout_s=300)
        assert run.offboard_rc == 0, run.output()
        flown.append(read_csv(run.flight_log))
        check_flown_reference(flown[-1], with_landing(get_mission("hover", **params)), math.inf)
    for name in ("t_mission_s", "thrust_n", "tau_x_nm", "tau_y_nm", "tau_z_nm", "est_z_m"):
        np.testing.assert_array_equal(flown[0][name], flown[1][name], err_msg=name)
    # the latency probe runs on a settled loop: its 20 requests leave from 0.2 s of streaming
    # on (offboard.runner.PROBE_SETTLE_S; a process's first calls answer late on a loaded host)
    tlog = mavutil.mavlink_connection(str(run.tlog))
    first_target_us, probes = None, []
    try:
        while (
            msg := tlog.recv_match(type=["SET_ACTUATOR_CONTROL_TARGET", "TIMESYNC"])
        ) is not None:
            if msg.get_srcComponent() != 191:
                continue
            if msg.get_type() == "TIMESYNC":
                probes.append(msg.ts1 // 1000)
            elif first_target_us is None:
                first_target_us = msg.time_usec
    finally:
        tlog.close()
    assert len(probes) == 20 and min(probes) - first_target_us >= 200_000, probes  # 0.2 s
