"""Estimators on synthetic data: a rigid body spun by known torques, gyro noise added."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import signal
from scipy.spatial.transform import Rotation

from estimators.actuators import Mixer, MixerGeometry, MotorLag
from estimators.baselines import LowPass2p
from estimators.common import SampleClock, all_finite
from estimators.ekf import (
    EkfEstimator,
    EkfTuning,
    angular_acceleration_jacobian,
    angular_acceleration_model,
    jacobian_basis,
)
from estimators.kinematics import (
    cross3,
    gravity_body,
    rotation_matrix,
    skew,
    v_body_from_ned,
    v_dot_body_from_imu,
)
from estimators.registry import ESTIMATOR_NAMES, EstimatorSetup, make_estimator
from estimators.synthetic import SpinRecord, manoeuvre_torque_law, spin_rigid_body

J = np.diag([0.0027, 0.0029, 0.0053])
RATE_HZ = 100.0
GYRO_SIGMA = 0.007
ACCEL_SIGMA = 0.04
TAU_M = 0.01
LEVEL = np.array([0.0, 0.0, 0.0, 1.0])
AT_REST_F = np.array([0.0, 0.0, -9.81])
K_FAULT = 200  # sample index of the injected fault (t = 2 s)


def _setup() -> EstimatorSetup:
    return EstimatorSetup(J, 0.5, RATE_HZ, GYRO_SIGMA, ACCEL_SIGMA, TAU_M)


@pytest.fixture(scope="module")
def spin() -> tuple[SpinRecord, np.ndarray]:
    """4 s of manoeuvres of a body whose inertia is 10 % above nominal, and a noisy gyro."""
    rng = np.random.default_rng(3)
    rec = spin_rigid_body(
        1.1 * J, manoeuvre_torque_law(J, rng, 2e-4), 4.0, RATE_HZ, motor_time_constant_s=TAU_M
    )
    return rec, rec.w_body + rng.normal(0.0, GYRO_SIGMA, rec.w_body.shape)


def _feed(name: str, rec: SpinRecord, gyro: np.ndarray, order=None):
    """Run estimator ``name``; returns sample indices, w_dot estimates, w estimates, counters."""
    est = make_estimator(name, _setup())
    out = {}
    for k in range(len(rec.t_s)) if order is None else order:
        e = est.update(rec.t_s[k], gyro[k], AT_REST_F, LEVEL, np.zeros(3), rec.torque_nm[k], 0.0)
        assert np.isfinite(e.w_body).all() and np.isfinite(e.w_dot_body).all()
        out[k] = (e.w_dot_body, e.w_body)
    ks = np.array(sorted(out))
    return ks, np.array([out[k][0] for k in ks]), np.array([out[k][1] for k in ks]), est.counters


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))


# --- kinematics and models ------------------------------------------------------------------


def test_cross_skew_gravity_match_their_definitions():
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(cross3(a, b), np.cross(a, b), atol=1e-15)
        np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)
        q = Rotation.random(random_state=rng.integers(1 << 30)).as_quat() * 1.7
        R = rotation_matrix(q)
        np.testing.assert_allclose(gravity_body(q), R.T @ [0.0, 0.0, 9.81], atol=1e-12)
        np.testing.assert_allclose(
            v_dot_body_from_imu(a, b, a + b, q), a - np.cross(b, a + b) + R.T @ [0, 0, 9.81]
        )
        np.testing.assert_allclose(v_body_from_ned(q, 3.0 * a), R.T @ (3.0 * a), atol=1e-14)


def test_jacobian_is_the_derivative_of_eq4():
    rng = np.random.default_rng(1)
    Jg = np.array([[0.003, 1e-4, 0.0], [1e-4, 0.004, 2e-4], [0.0, 2e-4, 0.006]])
    Ji = np.linalg.inv(Jg)
    basis = jacobian_basis(Jg, Ji)
    for _ in range(10):
        w, tau = rng.normal(size=3) * 3, rng.normal(size=3) * 0.01
        numeric = np.empty((3, 3))
        for i in range(3):
            dw = np.zeros(3)
            dw[i] = 1e-6
            numeric[:, i] = (
                angular_acceleration_model(w + dw, tau, Jg, Ji)
                - angular_acceleration_model(w - dw, tau, Jg, Ji)
            ) / 2e-6
        analytic = angular_acceleration_jacobian(w, Jg, Ji)
        np.testing.assert_allclose(analytic, numeric, rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(basis @ w, analytic, atol=1e-12)


def test_ekf_transition_jacobian_matches_finite_differences():
    est = EkfEstimator(J, 0.5, RATE_HZ, EkfTuning(GYRO_SIGMA, ACCEL_SIGMA), TAU_M)
    tau = np.array([0.01, -0.02, 0.005])
    est.update(0.0, [1.0, -2.0, 0.5], AT_REST_F, LEVEL, np.zeros(3), tau, 4.9)
    x0 = np.concatenate([[1.0, -2.0, 0.5], [0.3, -0.1, 0.2], [0.1, -0.2, 0.05]])
    ekf = est._ekf
    u_act = est._u_act.copy()

    def step(x):
        ekf.x, est._u_act = x.copy(), u_act.copy()
        est._predict_gyro(0.01, np.array([4.9, *tau]))
        return ekf.x.copy(), est._F.copy()

    _, F = step(x0)
    numeric = np.empty((9, 9))
    for i in range(9):
        dx = np.zeros(9)
        dx[i] = 1e-6
        numeric[:, i] = (step(x0 + dx)[0] - step(x0 - dx)[0]) / 2e-6
    np.testing.assert_allclose(F, numeric, atol=1e-7)


def test_motor_lag_is_exact_for_a_held_command():
    lag = MotorLag(0.02)
    u0, cmd, h = np.array([1.0, -0.5]), np.array([3.0, 0.5]), 0.01
    mean, end = lag.step(u0, cmd, h)
    n = 100000
    t = (np.arange(n) + 0.5) * h / n
    path = cmd + (u0 - cmd) * np.exp(-t[:, None] / 0.02)
    np.testing.assert_allclose(mean, path.mean(axis=0), rtol=1e-8)
    np.testing.assert_allclose(end, cmd + (u0 - cmd) * np.exp(-h / 0.02))
    assert MotorLag(0.0).step(u0, cmd, h) == (cmd, cmd)
    with pytest.raises(ValueError, match="motor_time_constant_s"):
        MotorLag(-1.0)


def test_mixer_clips_each_motor_to_its_limits():
    geo = MixerGeometry(0.127, 0.0033, 3.0)
    mixer = Mixer(geo)
    inside = np.array([4.9, 0.01, -0.02, 0.001])
    np.testing.assert_array_equal(mixer.applied(inside), inside)
    outside = np.array([4.9, 0.5, -0.3, 0.0])
    motors = np.linalg.solve(geo.mix_matrix, mixer.applied(outside))
    assert motors.min() >= -1e-12 and motors.max() <= 3.0 + 1e-12
    raw = np.linalg.solve(geo.mix_matrix, outside)
    np.testing.assert_allclose(motors, np.clip(raw, 0.0, 3.0), atol=1e-12)
    np.testing.assert_array_equal(Mixer(None).applied(outside), outside)


def test_lowpass_is_the_butterworth_of_scipy_with_unit_dc_gain():
    lp = LowPass2p(100.0, 20.0, n=1)
    b, a = signal.butter(2, 20.0, fs=100.0)
    np.testing.assert_allclose([lp.b0, lp.b1, lp.b2], b, rtol=1e-12)
    np.testing.assert_allclose([1.0, lp.a1, lp.a2], a, rtol=1e-12)
    lp.reset(np.array([2.0]))
    np.testing.assert_allclose(lp.apply(np.array([2.0])), [2.0])
    assert not LowPass2p(100.0, 60.0).enabled


def test_sample_clock_counts_gaps_and_out_of_order():
    clock = SampleClock(100.0)
    assert clock.step(1.0) == 0.0
    assert clock.step(1.01) == pytest.approx(0.01)
    assert clock.step(1.005) is None and clock.step(1.01) is None
    assert clock.step(1.2) == pytest.approx(0.19)
    assert clock.step(float("nan")) is None
    assert (clock.gaps, clock.out_of_order) == (1, 3)


# --- accuracy -------------------------------------------------------------------------------


def test_ekf_beats_the_baselines_on_a_spinning_body(spin):
    rec, gyro = spin
    scores = {}
    for name in ESTIMATOR_NAMES:
        ks, w_dot, w, counters = _feed(name, rec, gyro)
        keep = ks >= 100
        scores[name] = _rmse(w_dot[keep], rec.w_dot_body[ks][keep])
        if name == "ekf":
            assert counters.rejected_gyro == 0, "gate false alarm on clean data"
            # the model-based prediction also smooths the rates below the gyro's noise
            assert _rmse(w[keep], rec.w_body[ks][keep]) < 0.8 * np.sqrt(3) * GYRO_SIGMA
    assert scores["ekf"] <= 0.5 * scores["px4"], scores
    assert scores["px4"] <= scores["fd"], scores


def test_irregular_stamps_cost_the_ekf_little():
    rng = np.random.default_rng(8)
    rec = spin_rigid_body(1.1 * J, manoeuvre_torque_law(J, rng, 2e-4), 4.0, RATE_HZ,
                          motor_time_constant_s=TAU_M, jitter=0.4, rng=rng)  # fmt: skip
    gyro = rec.w_body + rng.normal(0.0, GYRO_SIGMA, rec.w_body.shape)
    scores = {}
    for name in ("ekf", "px4"):
        ks, w_dot, _, counters = _feed(name, rec, gyro)
        keep = ks >= 100
        scores[name] = _rmse(w_dot[keep], rec.w_dot_body[ks][keep])
        assert counters.rejected_gyro == 0 and counters.out_of_order == 0
    # steps of 6 to 14 ms: the EKF integrates each one; the fixed-rate PX4 filters do not
    assert scores["ekf"] <= 0.3 * scores["px4"], scores


def test_a_stream_slower_than_configured_is_counted_but_still_filtered():
    rng = np.random.default_rng(9)
    rec = spin_rigid_body(1.1 * J, manoeuvre_torque_law(J, rng, 2e-4), 4.0, RATE_HZ / 2,
                          motor_time_constant_s=TAU_M)  # fmt: skip
    gyro = rec.w_body + rng.normal(0.0, GYRO_SIGMA, rec.w_body.shape)
    ks, w_dot, _, counters = _feed("ekf", rec, gyro)  # configured for RATE_HZ
    assert counters.gaps == len(rec.t_s) - 1
    keep = ks >= 50
    _, px4, _, _ = _feed("px4", rec, gyro)
    truth = rec.w_dot_body[ks][keep]
    assert _rmse(w_dot[keep], truth) <= 0.5 * _rmse(px4[keep], truth)


def test_ekf_learns_the_inertia_error(spin):
    rec, gyro = spin
    est = make_estimator("ekf", _setup())
    for k in range(len(rec.t_s)):
        est.update(rec.t_s[k], gyro[k], AT_REST_F, LEVEL, np.zeros(3), rec.torque_nm[k], 0.0)
    k_est = est.state[6:]
    # true inertia 1.1 J: 1 + k = 1 / 1.1 on every axis; each axis is within a few percent
    assert abs(k_est.mean() - (1.0 / 1.1 - 1.0)) < 0.03, k_est
    assert np.all(k_est < 0.0), k_est


def test_body_acceleration_follows_thrust_and_filters_the_accelerometer():
    rng = np.random.default_rng(4)
    est = make_estimator("ekf", _setup())
    n = 300
    thrust = 4.0 + 2.0 * np.sin(np.arange(n) * 0.05)
    f_true = np.zeros((n, 3))
    f_true[:, 2] = -thrust / 0.5
    w, v = np.array([0.1, -0.2, 0.05]), np.array([1.0, 0.5, -0.2])
    errs = []
    u_act = 0.0
    for k in range(n):
        t = k / RATE_HZ
        if k:
            u_act = thrust[k - 1] + (u_act - thrust[k - 1]) * np.exp(-0.01 / TAU_M)
        f = np.array([0.0, 0.0, -u_act / 0.5])
        e = est.update(t, w, f + rng.normal(0, ACCEL_SIGMA, 3), LEVEL, v, np.zeros(3),
                       thrust[k - 1] if k else 0.0)  # fmt: skip
        if k > 50:
            errs.append(e.v_dot_body - v_dot_body_from_imu(f, w, v, LEVEL))
    rmse_axis = np.sqrt(np.mean(np.array(errs) ** 2, axis=0))
    assert np.all(rmse_axis < 0.5 * ACCEL_SIGMA), rmse_axis


# --- robustness -----------------------------------------------------------------------------


def _faults(gyro: np.ndarray, n: int) -> dict[str, tuple[list[int], np.ndarray]]:
    nan = gyro.copy()
    nan[K_FAULT, 1] = np.nan
    spike = gyro.copy()
    spike[K_FAULT, 0] += 10.0
    swapped = list(range(n))
    swapped[K_FAULT], swapped[K_FAULT + 1] = swapped[K_FAULT + 1], swapped[K_FAULT]
    gap = [k for k in range(n) if not K_FAULT <= k < K_FAULT + 10]  # 100 ms without samples
    return {
        "nan": (list(range(n)), nan),
        "spike": (list(range(n)), spike),
        "gap": (gap, gyro),
        "out_of_order": (swapped, gyro),
    }


@pytest.mark.parametrize("name", ESTIMATOR_NAMES)
@pytest.mark.parametrize("fault", ["nan", "spike", "gap", "out_of_order"])
def test_faults_leave_the_estimate_finite_recovering_and_counted(spin, name, fault):
    rec, gyro = spin
    n = len(rec.t_s)
    ks0, clean, _, _ = _feed(name, rec, gyro)
    clean_rmse = _rmse(clean[ks0 >= 100], rec.w_dot_body[ks0][ks0 >= 100])
    order, g = _faults(gyro, n)[fault]
    ks, w_dot, _, counters = _feed(name, rec, g, order)  # asserts finiteness at every sample
    after = rec.t_s[ks] >= rec.t_s[K_FAULT] + 0.2
    diff = np.abs(w_dot[after] - clean[np.searchsorted(ks0, ks[after])]).max()
    assert diff <= 0.5 * clean_rmse, f"{name}/{fault}: {diff:.3f} vs rmse {clean_rmse:.3f}"
    expected = {
        "nan": counters.rejected_gyro == 1,
        "spike": counters.rejected_gyro == 1 if name == "ekf" else counters.rejected_gyro == 0,
        "gap": counters.gaps == 1,
        "out_of_order": counters.out_of_order == 1,
    }
    assert expected[fault], counters


def test_a_real_jump_is_followed_after_one_gated_sample():
    est = make_estimator("ekf", _setup())
    for k in range(50):
        est.update(k / RATE_HZ, np.zeros(3), AT_REST_F, LEVEL, np.zeros(3), np.zeros(3), 0.0)
    jump = np.array([2.0, 0.0, 0.0])
    e1 = est.update(0.50, jump, AT_REST_F, LEVEL, np.zeros(3), np.zeros(3), 0.0)
    e2 = est.update(0.51, jump, AT_REST_F, LEVEL, np.zeros(3), np.zeros(3), 0.0)
    assert np.linalg.norm(e1.w_body) < 0.1
    np.testing.assert_allclose(e2.w_body, jump, atol=5 * GYRO_SIGMA)
    assert est.counters.rejected_gyro == 2 and est.counters.resets == 1


def test_bad_attitude_keeps_the_last_good_one():
    est = make_estimator("ekf", _setup())
    v = np.array([1.0, 0.0, 0.0])
    a = est.update(0.0, np.zeros(3), AT_REST_F, LEVEL, v, np.zeros(3), 0.0)
    b = est.update(0.01, np.zeros(3), AT_REST_F, [np.nan, 0, 0, 1], v * np.nan, np.zeros(3), 0.0)
    assert np.isfinite(b.v_dot_body).all() and est.counters.bad_attitude == 1
    np.testing.assert_allclose(a.v_dot_body, b.v_dot_body, atol=0.1)


def test_filterpy_runs_without_warnings(spin):
    rec, gyro = spin
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _feed("ekf", rec, gyro)


# --- bad input ------------------------------------------------------------------------------


def test_bad_input_is_refused_with_a_clear_message():
    with pytest.raises(ValueError, match="unknown estimator 'kalman': choose one of ekf, px4, fd"):
        make_estimator("kalman", _setup())
    with pytest.raises(ValueError, match="gyro_noise_rad_s must be finite and > 0"):
        EstimatorSetup(J, 0.5, RATE_HZ, 0.0, ACCEL_SIGMA)
    with pytest.raises(ValueError, match="symmetric positive definite"):
        EkfEstimator(-J, 0.5, RATE_HZ, EkfTuning(GYRO_SIGMA, ACCEL_SIGMA))
    with pytest.raises(ValueError, match="3x3"):
        EkfEstimator(np.eye(2), 0.5, RATE_HZ, EkfTuning(GYRO_SIGMA, ACCEL_SIGMA))
    with pytest.raises(ValueError, match="gate_false_alarm"):
        EkfTuning(GYRO_SIGMA, ACCEL_SIGMA, gate_false_alarm=1.5)
    with pytest.raises(ValueError, match="reset_after_samples"):
        EkfTuning(GYRO_SIGMA, ACCEL_SIGMA, reset_after_samples=0)
    with pytest.raises(ValueError, match="imu_rate_hz"):
        SampleClock(float("nan"))
    est = make_estimator("ekf", _setup())
    with pytest.raises(ValueError, match="check the controller output"):
        est.update(0.0, np.zeros(3), AT_REST_F, LEVEL, np.zeros(3), [np.nan, 0, 0], 0.0)
    with pytest.raises(ValueError, match="expected 3 elements"):
        est.update(0.0, np.zeros(4), AT_REST_F, LEVEL, np.zeros(3), np.zeros(3), 0.0)


# --- regression against the first implementation -------------------------------------------

J_TILTED = np.array(
    [[0.0027, 0.0001, -0.00005], [0.0001, 0.0029, 0.00002], [-0.00005, 0.00002, 0.0053]]
)

# Recorded with the first (unoptimised) EkfEstimator: w_body, w_dot_body, v_dot_body after
# samples 100, 161 and 300 of _recorded_sequence_run, then the final state and diag(P).
# fmt: off
_RECORDED_EKF = [
    [
        0.9597575052698684, -0.24371806130017148, 0.12933207775339567,
        0.3712447429354437, -0.9504090764983638, 0.13025067190925557,
        -0.888186363934302, 1.5380191443759847, 1.5258660369237909,
    ],
    [
        0.8349791176565319, -0.4718167465780576, 0.18493736729447172,
        -0.6348130742114124, 0.33943013155921475, 0.07536913947172387,
        -0.8084703719512847, 1.786565103925409, -0.20664910657350077,
    ],
    [
        -0.7346097519016285, 0.49939790592482863, 0.16770364748601047,
        -0.9363889829376777, -0.010563405424989906, -0.10618288643748931,
        -1.3583120963634643, -0.5218380558980364, 1.870476548739818,
    ],
    [
        -0.7346097519016285, 0.49939790592482863, 0.16770364748601047,
        -0.9367704553329033, 0.007826501406435874, -0.11349141614332349,
        -1.004608073366089, -0.8491250069322509, -0.05344217228350549,
    ],
    [
        1.546680741802825e-05, 1.546930686158335e-05, 1.5463994253675116e-05,
        0.012277501945771103, 0.012495867664957026, 0.012076475108034208,
        0.029998536560952634, 0.032579327359886355, 0.13700887524317637,
    ],
]
# fmt: on
_RECORDED_EKF_COUNTERS = (300, 2, 0, 1, 0)  # samples, rejected gyro / accel, gaps, resets


def _recorded_sequence_run():
    """A non-diagonal inertia, clipped thrust, irregular stamps, a gap, an outlier, a NaN."""
    est = EkfEstimator(
        J_TILTED, 0.5, 100.0, EkfTuning(0.007, 0.04), 0.01, MixerGeometry(0.08, 0.016, 2.0)
    )
    out = []
    for k in range(300):
        t = 0.01 * k + (0.06 if k >= 150 else 0.0) + 1e-4 * math.sin(7.0 * k)
        w = np.array([math.sin(1.3 * t), 0.5 * math.cos(2.1 * t), 0.2 * math.sin(0.7 * t)])
        gyro = w + 0.004 * np.array([math.sin(91.0 * k), math.cos(53.0 * k), math.sin(37.0 * k)])
        if k == 200:
            gyro = gyro + 5.0  # one outlier, gated
        if k == 220:
            gyro = np.array([math.nan, 0.0, 0.0])
        accel = np.array([0.1 * math.sin(t), -0.05, -9.0 - math.cos(3.0 * t)])
        q = np.array([0.1 * math.sin(t), 0.05, 0.02 * math.cos(t), 1.0])
        v_body = np.array([1.0 + math.sin(t), -0.5, 0.2 * t])
        torque = np.array([0.01 * math.sin(4.0 * t), 0.008 * math.cos(3.0 * t), 0.001])
        thrust = 5.0 + 4.0 * math.sin(0.5 * t)  # clipped by the motor limits near its peak
        e = est.update(t, gyro, accel, q, v_body, torque, thrust)
        if k in (99, 160, 299):
            out.append([*e.w_body, *e.w_dot_body, *e.v_dot_body])
    out.append(list(est.state))
    out.append(list(np.diag(est.covariance)))
    c = est.counters
    return out, (c.samples, c.rejected_gyro, c.rejected_accel, c.gaps, c.resets)


def test_ekf_matches_the_recorded_run():
    """Speed-ups of the filter must not change its output beyond rounding."""
    rows, counters = _recorded_sequence_run()
    assert counters == _RECORDED_EKF_COUNTERS
    np.testing.assert_allclose(np.array(rows), np.array(_RECORDED_EKF), rtol=1e-12, atol=1e-12)


def test_absurd_inputs_never_leave_non_finite_and_the_filter_recovers():
    """Numerical safety (issue 5): huge accelerometer and torque values and a stamp far in the
    future leave the estimate finite; the filter restarts and tracks again."""
    est = make_estimator("ekf", _setup())
    zero = np.zeros(3)
    q = np.array([0.0, 0.0, 0.0, 1.0])
    t = 0.0
    for k in range(50):
        t = 0.01 * k
        est.update(t, np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.0, -9.81]), q, zero, zero, 4.9)
    for bad in (
        dict(accel=np.array([1e300, -1e300, 1e300])),
        dict(torque=np.array([1e300, 1e300, -1e300])),
        dict(t=t + 1e9),
    ):
        out = est.update(bad.get("t", t + 0.01), np.array([0.1, 0.0, 0.0]),
                         bad.get("accel", np.array([0.0, 0.0, -9.81])), q, zero,
                         bad.get("torque", zero), 4.9)  # fmt: skip
        t = max(t + 0.01, bad.get("t", 0.0))
        for v in (out.w_body, out.w_dot_body, out.v_dot_body):
            assert np.all(np.isfinite(v))
    for k in range(1, 40):
        out = est.update(t + 0.01 * k, np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.0, -9.81]),
                         q, zero, zero, 4.9)  # fmt: skip
    assert abs(out.w_body[0] - 0.1) < 0.02 and np.all(np.isfinite(out.w_dot_body))


@pytest.mark.parametrize("name", ESTIMATOR_NAMES)
def test_readings_beyond_any_imu_range_are_refused_like_nan(name):
    """A gyro reading of 1e6 rad/s or an accelerometer reading of 1e6 m/s² is no measurement:
    counted and dropped before it reaches the filter (where it used to make filterpy's
    innovation covariance ill-conditioned)."""
    est = make_estimator(name, _setup())
    zero, q, f = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, 0.0, -9.81])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for k in range(20):
            est.update(0.01 * k, np.array([0.1, 0.0, 0.0]), f, q, zero, zero, 4.9)
        before = est.counters
        out = est.update(0.20, np.array([1e6, 0.0, 0.0]), np.array([0.0, 1e6, 0.0]), q, zero,
                         zero, 4.9)  # fmt: skip
        after = est.counters
        last = est.update(0.21, np.array([0.1, 0.0, 0.0]), f, q, zero, zero, 4.9)
    assert after.rejected_gyro == before.rejected_gyro + 1
    assert after.rejected_accel == before.rejected_accel + 1
    assert abs(out.w_body[0] - 0.1) < 0.05 and abs(last.w_body[0] - 0.1) < 0.05


@pytest.mark.parametrize(
    ("arrays", "expected"),
    [
        ((np.zeros(3), np.eye(9)), True),
        ((np.array([1e300, -1e300, 5.0]),), True),
        ((np.array([0.0, np.nan, 1.0]),), False),
        ((np.array([np.inf, 0.0]),), False),
        ((np.array([np.inf]), np.array([-np.inf])), False),  # inf - inf: NaN, still caught
        ((np.array([1.0]), np.array([-np.inf])), False),
    ],
)
def test_all_finite_catches_any_nan_or_inf(arrays, expected):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and says nothing about it
        assert all_finite(*arrays) is expected
