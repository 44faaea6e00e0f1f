"""Metrics on hand-built flight logs with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tools.metrics import (
    attitude_error_rad,
    duration_s,
    flight_metrics,
    position_error_m,
    rms,
    settle_time_s,
    tilt_rad,
)


def test_position_error_and_rms():
    p = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0]])
    assert position_error_m(p, np.zeros((2, 3))).tolist() == [0.0, 5.0]
    assert rms(np.array([3.0, -3.0])) == 3.0
    assert math.isnan(rms(np.array([])))


def test_settle_time():
    t = np.arange(0.0, 10.0, 0.5)
    err = np.where(t < 4.0, 1.0, 0.01)
    err[t == 6.0] = 0.2  # a late excursion resets the settle time
    assert settle_time_s(t, err, 2.0, 0.1) == pytest.approx(4.5)
    assert settle_time_s(t, np.full_like(t, 0.01), 2.0, 0.1) == 0.0
    assert settle_time_s(t, np.where(t > 9.0, 1.0, 0.0), 2.0, 0.1) is None
    with pytest.raises(ValueError, match="before tracking starts"):
        settle_time_s(t, err, 20.0, 0.1)


def test_duration_counts_each_sample_until_next():
    t = np.array([0.0, 0.1, 0.2, 0.4, 0.5])
    assert duration_s(t, [False, True, True, False, True]) == pytest.approx(0.3)
    assert duration_s(t[:1], [True]) == 0.0


def test_attitude_error_and_tilt():
    half = math.radians(20.0) / 2
    q_roll = np.array([[math.sin(half), 0.0, 0.0, math.cos(half)]])
    ident = np.array([[0.0, 0.0, 0.0, 1.0]])
    assert attitude_error_rad(q_roll, ident)[0] == pytest.approx(math.radians(20.0))
    assert attitude_error_rad(-q_roll, q_roll)[0] == pytest.approx(0.0, abs=1e-7)
    assert tilt_rad(q_roll)[0] == pytest.approx(math.radians(20.0))
    q_yaw = np.array([[0.0, 0.0, math.sin(1.0), math.cos(1.0)]])
    assert tilt_rad(q_yaw)[0] == pytest.approx(0.0, abs=1e-7)


def _log(n=1001, rate=100.0):
    t = np.arange(n) / rate
    p_ref = np.zeros((n, 3))
    p = np.zeros((n, 3))
    p[:, 0] = np.where(t < 3.0, 0.5, 0.002)  # 0.5 m until 3 s, 2 mm after
    q = np.tile([0.0, 0.0, 0.0, 1.0], (n, 1))
    thrust = np.full(n, 4.9)
    thrust[200] = 7.0
    torque = np.zeros((n, 3))
    torque[300] = [0.1, -0.2, 0.01]
    active = t >= 1.0
    motor_sat = np.zeros(n, dtype=bool)
    motor_sat[100:150] = True
    return t, p, p_ref, q, q, thrust, torque, active, motor_sat, np.zeros(n, dtype=bool)


def test_flight_metrics_known_log():
    m = flight_metrics(*_log(), t_track_s=2.0, transient_s=3.0)
    assert m.rmse_m == pytest.approx(0.002)
    assert m.rmse_x_m == pytest.approx(0.002)
    assert m.rmse_y_m == 0.0
    assert m.max_err_m == pytest.approx(0.002)
    assert m.max_err_track_m == pytest.approx(0.5)
    assert m.settle_s == pytest.approx(1.0)
    assert m.steady_err_m == pytest.approx(0.002)
    assert m.att_err_rmse_deg == pytest.approx(0.0)
    assert m.peak_thrust_n == 7.0
    assert (m.peak_torque_x_nm, m.peak_torque_y_nm, m.peak_torque_z_nm) == (0.1, 0.2, 0.01)
    assert m.motor_sat_s == pytest.approx(0.5)
    assert m.ctrl_sat_s == 0.0
    d = m.to_dict()
    assert d["rmse_m"] == m.rmse_m and "settle_s" in d


def test_attitude_error_counts_only_while_flying():
    t, p, p_ref, q, q_d, thrust, torque, active, motor_sat, ctrl_sat = _log()
    q_d = q_d.copy()
    q_d[t >= 9.0] = [0.0, 0.0, 1.0, 0.0]  # 180 deg off, but the motors are off from 9 s
    active = active & (t < 9.0)
    m = flight_metrics(t, p, p_ref, q, q_d, thrust, torque, active, motor_sat, ctrl_sat, 2.0)
    assert m.att_err_rmse_deg == pytest.approx(0.0)
    m_on = flight_metrics(t, p, p_ref, q, q_d, thrust, torque, t >= 1.0, motor_sat, ctrl_sat, 2.0)
    assert m_on.att_err_rmse_deg > 10.0


def test_flight_metrics_window_after_end_is_an_error():
    with pytest.raises(ValueError, match="fly longer"):
        flight_metrics(*_log(), t_track_s=9.0, transient_s=3.0)
