"""Tests for mutants of ``estimators/ekf.py`` that survived the mutation run of issue 9 (README
"Mutation testing"): the innovation gates at their boundary (a NIS equal to the gate is used),
the inertia taken in double precision, and the promise that no numpy warning and no exception
leaves ``update`` on a numerical failure, even on the first sample or with numpy-scalar
tuning."""

from __future__ import annotations

import math
import warnings

import numpy as np

import estimators.ekf as ekf_module
from estimators.ekf import EkfEstimator, EkfTuning, _inertia

J_TILTED = np.array(
    [[0.0027, 0.0001, -0.00005], [0.0001, 0.0029, 0.00002], [-0.00005, 0.00002, 0.0053]]
)
MASS = 0.5
TUNING = EkfTuning(0.007, 0.04)
Q_LEVEL = np.array([0.0, 0.0, 0.0, 1.0])
ZERO3 = np.zeros(3)


def _sample(est, t, gyro=(0.1, -0.2, 0.05), accel=(0.0, 0.0, -9.75), torque=ZERO3, thrust=0.0):
    return est.update(t, np.array(gyro), np.array(accel), Q_LEVEL, ZERO3, torque, thrust)


# --- the inertia ---------------------------------------------------------------------------------


def test_inertia_is_taken_in_double_precision():
    """A float32 inertia is converted before it is inverted: J and J^-1 are float64, and the
    filter gives exactly what it gives for the same values passed as float64."""
    J32 = J_TILTED.astype(np.float32)
    J, J_inv = _inertia(J32)
    assert J.dtype == np.float64 and J_inv.dtype == np.float64
    np.testing.assert_array_equal(J_inv, np.linalg.inv(J32.astype(np.float64)))
    a = EkfEstimator(J32, MASS, 100.0, TUNING)
    b = EkfEstimator(J32.astype(np.float64), MASS, 100.0, TUNING)
    torque = np.array([0.01, -0.02, 0.005])
    for k in range(4):
        ea, eb = _sample(a, 0.01 * k, torque=torque), _sample(b, 0.01 * k, torque=torque)
        np.testing.assert_array_equal(ea.w_dot_body, eb.w_dot_body)
        np.testing.assert_array_equal(ea.w_body, eb.w_body)


# --- the innovation gates: "the largest NIS a sample may have" -----------------------------------


def test_gyro_sample_with_nis_exactly_at_the_gate_is_used(monkeypatch):
    for nis, rejected in ((TUNING.gate_nis, 0), (math.nextafter(TUNING.gate_nis, math.inf), 1)):
        est = EkfEstimator(J_TILTED, MASS, 100.0, TUNING)
        _sample(est, 0.0)  # initialises from the gyro (no gate)
        monkeypatch.setattr(ekf_module, "_nis3", lambda y, S, nis=nis: nis)
        _sample(est, 0.01)
        monkeypatch.undo()
        assert est.counters.rejected_gyro == rejected
        assert est.counters.samples == 2


def test_accel_sample_with_nis_exactly_at_the_gate_is_used():
    """Numbers chosen exact in binary: R = 0.25, q_b = 1, dt = 0.25, so S = P_b + R = 0.75 at the
    second sample, and the innovation is (0.5, 0, 0) with no thrust (f_model = 0)."""
    tuning = EkfTuning(0.007, 0.5, force_error_m_s2=0.5, force_error_time_s=0.5)
    assert tuning.q_b == 1.0
    y0, y1, y2, S = 0.5, 0.0, 0.0, (0.25 + 1.0 * 0.25) + 0.25
    nis = (y0 * y0 + y1 * y1 + y2 * y2) / S
    for gate, rejected in ((nis, 0), (math.nextafter(nis, 0.0), 1)):
        est = EkfEstimator(J_TILTED, MASS, 4.0, tuning)
        _sample(est, 0.0, accel=(0.0, 0.0, -9.75))
        est._gate_nis = gate  # the gyro re-anchors after this 0.25 s step: no gyro gate
        _sample(est, 0.25, accel=(0.5, 0.0, -9.75))
        assert est.counters.rejected_accel == rejected
        assert est.counters.rejected_gyro == 0


# --- numerical failures: no warning, no exception ----------------------------------------------


def test_zero_innovation_variance_from_numpy_scalar_tuning_makes_no_warning():
    """Noise so small that its square underflows to a numpy 0.0: the accelerometer innovation is
    divided by a zero numpy scalar, which must stay silent (inf is gated, not warned about)."""
    tiny = np.float64(1e-200)
    tuning = EkfTuning(0.007, tiny, force_error_m_s2=tiny)
    est = EkfEstimator(J_TILTED, MASS, 100.0, tuning)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for k in range(4):
            e = _sample(est, 0.01 * k, accel=(0.1 * k, 0.0, -9.75))
            assert np.all(np.isfinite(e.v_dot_body))
    assert est.counters.rejected_accel >= 1


def test_a_first_sample_that_cannot_be_processed_is_a_counted_reset():
    """A stamp float() cannot take (OverflowError) on the very first sample: the last estimate
    (the initial zeros) comes back, a reset is counted, and the next sample starts the filter."""
    est = EkfEstimator(J_TILTED, MASS, 100.0, TUNING, motor_time_constant_s=0.02)
    e = _sample(est, 10**400)
    assert est.counters.resets == 1 and est.counters.samples == 0
    np.testing.assert_array_equal(e.w_body, 0.0)
    e = _sample(est, 0.0, gyro=(0.1, -0.2, 0.05))
    np.testing.assert_array_equal(e.w_body, [0.1, -0.2, 0.05])
    assert est.counters.resets == 1
