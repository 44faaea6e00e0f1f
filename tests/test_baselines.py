"""The baseline controllers (``offboard.baselines``): their math, and each tracks the paper's
figure-8 in the nominal case within 2 cm RMSE after the transient (the issue's bound)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from offboard.baselines.indi import INDIController
from offboard.baselines.px4 import PX4Controller
from offboard.baselines.se3 import (
    SE3Controller,
    SE3Gains,
    desired_rotation,
    q_from_rotation,
    rotation_from_q,
)
from offboard.control.types import Reference, State
from offboard.nominal_vehicle import PAPER_VEHICLE
from tools.compare import main as compare_main
from tools.simulation import get_case, run_case

M, G = PAPER_VEHICLE.mass_kg, 9.81


@pytest.mark.parametrize("seed", range(5))
def test_quaternion_and_rotation_round_trip(seed):
    q = np.random.default_rng(seed).normal(size=4)
    q /= np.linalg.norm(q)
    R = rotation_from_q(q)
    assert np.allclose(R @ R.T, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    back = q_from_rotation(R)
    assert np.allclose(back, q) or np.allclose(back, -q)


def test_desired_rotation_points_the_thrust_and_keeps_the_heading():
    A = np.array([1.0, -0.5, -M * G])  # the thrust vector asked for, NED
    R_d = desired_rotation(A, 0.7)
    assert np.allclose(R_d[:, 2], -A / np.linalg.norm(A))  # b3 = -A/|A|
    heading = math.atan2(R_d[1, 0], R_d[0, 0])
    assert heading == pytest.approx(0.7, abs=0.05)  # b1 about the yaw (tilted)
    assert np.allclose(R_d.T @ R_d, np.eye(3))


def test_hover_on_the_reference_needs_the_weight_and_no_torque():
    ctrl = SE3Controller(PAPER_VEHICLE)
    level = np.array([0.0, 0.0, 0.0, 1.0])
    state = State(np.array([0.0, 0.0, -1.0]), np.zeros(3), level, np.zeros(3))
    cmd = ctrl.update(0.0, state, Reference(np.array([0.0, 0.0, -1.0])))
    assert cmd.thrust_n == pytest.approx(M * G) and np.allclose(cmd.torque_nm, 0.0, atol=1e-12)
    low = State(np.array([0.0, 0.0, -0.9]), np.zeros(3), level, np.zeros(3))  # 10 cm low
    cmd = ctrl.update(0.0, low, Reference(np.array([0.0, 0.0, -1.0])))
    assert cmd.thrust_n == pytest.approx(M * G + M * 9.0 * 0.1)  # k_x = m omega_x^2
    north = State(np.array([0.1, 0.0, -1.0]), np.zeros(3), level, np.zeros(3))  # 10 cm north
    cmd = ctrl.update(0.0, north, Reference(np.array([0.0, 0.0, -1.0])))
    assert cmd.torque_nm[1] > 0.0  # nose up (FRD: positive y torque): the thrust tilts south


def test_gains_place_the_poles_they_say():
    ctrl = SE3Controller(PAPER_VEHICLE, gains=SE3Gains(2.0, 0.5, 10.0, 1.0))
    assert ctrl.k_x == pytest.approx(M * 4.0) and ctrl.k_v == pytest.approx(M * 2.0)
    J = np.asarray(PAPER_VEHICLE.inertia_kg_m2)
    assert np.allclose(ctrl.k_R, J * 100.0) and np.allclose(ctrl.k_W, J * 20.0)
    lee = SE3Gains.lee_2010()
    assert lee.omega_x_rad_s == pytest.approx(4.0) and lee.zeta_x == pytest.approx(0.7)


@pytest.mark.slow
@pytest.mark.parametrize(
    "make", [SE3Controller, INDIController, PX4Controller], ids=["se3", "indi", "px4"]
)
def test_each_baseline_tracks_the_paper_figure8_nominal_within_2_cm(make):
    result = run_case(get_case("nominal"), controller=make(PAPER_VEHICLE))
    assert result.metrics.rmse_m < 0.02, result.metrics


@pytest.mark.slow
def test_indi_takes_up_a_load_picked_up_at_take_off():
    """What the model lacks is in the measured acceleration: the 50 g load the paper's
    integrator needs a lap for (45 mm) is taken up at once."""
    result = run_case(get_case("slung50_takeoff"), controller=INDIController(PAPER_VEHICLE))
    assert result.metrics.rmse_m < 0.015, result.metrics  # the pick-up bound


def test_indi_without_acceleration_estimates_is_the_se3_law():
    level = np.array([0.0, 0.0, 0.0, 1.0])
    state = State(np.array([0.1, -0.2, -0.9]), np.array([0.1, 0.0, 0.0]), level, np.zeros(3))
    ref = Reference(np.array([0.0, 0.0, -1.0]), a=np.array([0.2, 0.0, 0.0]))
    se3 = SE3Controller(PAPER_VEHICLE).update(0.0, state, ref)
    indi = INDIController(PAPER_VEHICLE).update(0.0, state, ref)
    assert indi.thrust_n == se3.thrust_n and np.array_equal(indi.torque_nm, se3.torque_nm)


def test_indi_adds_to_what_acts_what_the_measurement_says_is_missing():
    """On the reference, level, the last command the weight: a measured 1 m/s^2 sag (a load the
    model lacks) asks for m x 1 N more thrust at once."""
    level = np.array([0.0, 0.0, 0.0, 1.0])
    ref = Reference(np.array([0.0, 0.0, -1.0]))
    ctrl = INDIController(PAPER_VEHICLE)
    sag = State(ref.p, np.zeros(3), level, np.zeros(3), v_dot_body=np.array([0.0, 0.0, 1.0]),
                w_dot_body=np.zeros(3))  # fmt: skip
    assert ctrl.update(0.0, sag, ref).thrust_n == pytest.approx(M * G + M * 1.0)


def test_quad_compare_writes_the_table_the_json_and_the_plots(tmp_path, capsys):
    out, plots = tmp_path / "compare.json", tmp_path / "plots"
    assert compare_main(["--controllers", "px4,paper-law", "--cases", "nominal", "--json",
                         str(out), "--out", str(plots)]) == 0  # fmt: skip
    rows = json.loads(out.read_text())["rows"]
    assert [(r["controller"], r["case"]) for r in rows] == [("px4", "nominal"),
                                                            ("paper-law", "nominal")]  # fmt: skip
    for r in rows:
        assert set(r) >= {"controller", "case", "rmse_m", "max_err_m", "settle_s",
                          "update_us_median", "motor_sat_s", "torque_rms_nm"}  # fmt: skip
        assert 0.0 < r["rmse_m"] < 0.02 and r["update_us_median"] > 0.0
    assert (plots / "nominal.png").stat().st_size > 0
    printed = capsys.readouterr().out
    assert "px4" in printed and "paper-law" in printed


def test_quad_compare_refuses_what_it_does_not_know(capsys):
    assert compare_main(["--controllers", "pid"]) == 2
    assert "unknown pid" in capsys.readouterr().err
