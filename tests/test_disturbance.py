"""The external-acceleration estimate (``estimators.disturbance``) and its feed-forward in the
paper's controller (``LyapunovController(disturbance_feedforward=...)``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimators.disturbance import DisturbanceObserver, DisturbanceTuning
from offboard.control import LyapunovController
from offboard.control.controller import Limits, bounded_disturbance
from offboard.control.types import Reference, State
from offboard.nominal_vehicle import PAPER_VEHICLE

G = 9.81
M = PAPER_VEHICLE.mass_kg
LEVEL = np.array([0.0, 0.0, 0.0, 1.0])
GATE = 30.0


def _fly_point_mass(push_ned, bias_body, seconds, seed=0, dt=0.01):
    """A vehicle holding a thrust against gravity and an unknown push; the observer fed its
    noisy velocity and accelerometer. Returns the observer and its mean estimate of d over the
    last second."""
    rng = np.random.default_rng(seed)
    R = np.eye(3)  # level
    tuning = DisturbanceTuning(velocity_noise_m_s=0.008, accel_noise_m_s2=0.04)
    dob = DisturbanceObserver(M, tuning, GATE)
    v = np.zeros(3)
    thrust = M * G
    n = round(seconds / dt)
    d_sum = np.zeros(3)
    for k in range(n):
        a = np.array([0.0, 0.0, G]) - thrust / M * R[:, 2] + push_ned
        v = v + a * dt
        f_body = R.T @ (a - np.array([0.0, 0.0, G])) + bias_body  # the accelerometer
        dob.update(dt, v + rng.normal(0, 0.008, 3), f_body + rng.normal(0, 0.04, 3), R, thrust)
        if k >= n - round(1.0 / dt):
            d_sum += dob.d_ned()
    return dob, d_sum / min(n, round(1.0 / dt))


def test_a_steady_push_is_found_and_the_accelerometer_bias_is_not_taken_for_one():
    push, bias = np.array([0.4, -0.3, 1.2]), np.array([0.03, -0.02, 0.04])
    dob, d_mean = _fly_point_mass(push, bias, 20.0)
    assert np.allclose(d_mean, push, atol=0.01), d_mean
    assert np.allclose(dob.b_body(), bias, atol=0.01)
    _, still = _fly_point_mass(np.zeros(3), bias, 20.0)  # a bias alone moves nothing
    assert np.linalg.norm(still) < 0.01, still


def test_a_push_is_seen_within_a_fraction_of_a_second():
    push = np.array([0.0, 0.0, 1.2])  # a 50 g load on the paper's vehicle
    dob, _ = _fly_point_mass(push, np.zeros(3), 0.3)
    assert dob.d_ned()[2] > 0.8 * 1.2


def test_on_the_ground_the_reaction_is_a_push_of_minus_g():
    tuning = DisturbanceTuning(0.008, 0.04)
    dob = DisturbanceObserver(M, tuning, GATE)
    for _ in range(100):  # at rest, motors off: the accelerometer reads 1 g up
        dob.update(0.01, np.zeros(3), np.array([0.0, 0.0, -G]), np.eye(3), 0.0)
    assert dob.d_ned() == pytest.approx([0.0, 0.0, -G], abs=0.05)


def test_a_velocity_glitch_is_refused_and_a_lasting_jump_restarts_the_filter():
    tuning = DisturbanceTuning(0.008, 0.04)
    dob = DisturbanceObserver(M, tuning, GATE)
    hover = np.array([0.0, 0.0, 0.0])
    for _ in range(50):
        dob.update(0.01, hover, np.array([0.0, 0.0, -G]), np.eye(3), M * G)
    dob.update(0.01, np.array([5.0, 0.0, 0.0]), None, np.eye(3), M * G)  # one wild sample
    assert dob.rejected_velocity == 1 and np.linalg.norm(dob.d_ned()) < 0.05
    dob.update(0.01, np.array([5.01, 0.0, 0.0]), None, np.eye(3), M * G)  # it lasts: believed
    assert dob.rejected_velocity == 2 and dob.started


def test_tuning_refuses_what_is_not_a_noise():
    with pytest.raises(ValueError, match="velocity_noise_m_s"):
        DisturbanceTuning(0.0, 0.04)
    with pytest.raises(ValueError, match="push_time_s"):
        DisturbanceTuning(0.01, 0.04, push_time_s=math.nan)


def test_the_feed_forward_is_bounded_up_shrunk_by_its_band_and_bounded_in_all():
    lim = Limits()
    up, _ = bounded_disturbance((0.0, 0.3, -G), lim, True)  # on the ground, a side push
    shrink = 1.0 - lim.d_deadband_m_s2 / math.hypot(0.3, lim.d_up_max_m_s2)
    assert up[2] == pytest.approx(-lim.d_up_max_m_s2 * shrink)  # the ground's reaction: bounded
    x, on = bounded_disturbance((1.0, 0.0, 0.0), lim, False)
    assert on and x == pytest.approx((1.0 - lim.d_deadband_m_s2, 0.0, 0.0))
    big, _ = bounded_disturbance((30.0, 40.0, 0.0), lim, False)
    assert math.hypot(*big) == pytest.approx(lim.d_max_m_s2)
    assert big[0] / big[1] == pytest.approx(0.75)  # the direction kept


def test_the_feed_forward_engages_above_its_threshold_and_lets_go_within_the_band():
    """Hysteresis: noise-sized estimates are never fed; a push is, until it is gone."""
    lim = Limits()
    between = (0.5 * (lim.d_deadband_m_s2 + lim.d_engage_m_s2), 0.0, 0.0)
    assert bounded_disturbance(between, lim, False) == ((0.0, 0.0, 0.0), False)
    fed, on = bounded_disturbance(between, lim, True)  # already engaged: it stays
    assert on and fed[0] == pytest.approx(between[0] - lim.d_deadband_m_s2)
    inside = (0.9 * lim.d_deadband_m_s2, 0.0, 0.0)
    assert bounded_disturbance(inside, lim, True) == ((0.0, 0.0, 0.0), False)
    assert bounded_disturbance((0.0, 0.0, -G), lim, False) == ((0.0, 0.0, 0.0), False)
    rng = np.random.default_rng(2)
    engaged = False
    for _ in range(30_000):  # five minutes of the estimate's noise at 100 Hz (0.02 per axis)
        fed, engaged = bounded_disturbance(tuple(rng.normal(0.0, 0.02, 3)), lim, engaged)
        assert fed == (0.0, 0.0, 0.0)


def test_the_controller_keeps_its_feed_engaged_from_one_update_to_the_next():
    ctrl = LyapunovController(PAPER_VEHICLE)
    p = np.array([0.0, 0.0, -1.0])
    half = 0.5 * (Limits().d_deadband_m_s2 + Limits().d_engage_m_s2)
    thrusts = []
    for k, push in enumerate((half, 1.0, half, 0.0, half)):
        state = State(p, np.zeros(3), LEVEL, np.zeros(3), a_ext_ned=np.array([0.0, 0.0, push]))
        thrusts.append(ctrl.update(0.01 * k, state, Reference(p)).thrust_n)
        if k in (0, 3, 4):
            assert tuple(ctrl.diagnostics().d_ned) == (0.0, 0.0, 0.0), k
        else:
            assert ctrl.diagnostics().d_ned[2] > 0.0, k
    ctrl.reset()
    state = State(p, np.zeros(3), LEVEL, np.zeros(3), a_ext_ned=np.array([0.0, 0.0, half]))
    ctrl.update(0.0, state, Reference(p))
    assert tuple(ctrl.diagnostics().d_ned) == (0.0, 0.0, 0.0)  # reset lets go too


def _hover_command(ff: bool, a_ext):
    ctrl = LyapunovController(PAPER_VEHICLE, disturbance_feedforward=ff)
    p = np.array([0.0, 0.0, -1.0])
    state = State(p, np.zeros(3), LEVEL, np.zeros(3), a_ext_ned=a_ext)
    return ctrl.update(0.0, state, Reference(p))


def test_a_push_down_is_answered_with_more_thrust_at_once():
    """On the reference, level: a load pulling 1 m/s^2 down asks for m (g + 1 - band) N."""
    push = np.array([0.0, 0.0, 1.0])
    cmd = _hover_command(True, push)
    assert cmd.thrust_n == pytest.approx(M * (G + 1.0 - Limits().d_deadband_m_s2))
    sideways = _hover_command(True, np.array([1.0, 0.0, 0.0]))  # a wind blowing north
    assert sideways.torque_nm[1] > 0.0  # FRD: nose up, the thrust tilts south against it


def test_without_the_feed_forward_the_command_is_the_papers_law_exactly():
    paper = _hover_command(False, None)
    for a_ext in (None, np.array([0.3, -0.2, 1.0])):
        cmd = _hover_command(False, a_ext)
        assert cmd.thrust_n == paper.thrust_n and np.array_equal(cmd.torque_nm, paper.torque_nm)
    assert _hover_command(True, None).thrust_n == paper.thrust_n  # nothing to feed forward


def test_a_non_finite_estimate_is_rejected_like_any_input():
    ctrl = LyapunovController(PAPER_VEHICLE)
    p = np.array([0.0, 0.0, -1.0])
    good = State(p, np.zeros(3), LEVEL, np.zeros(3))
    first = ctrl.update(0.0, good, Reference(p))
    bad = dataclasses.replace(good, a_ext_ned=np.array([math.nan, 0.0, 0.0]))
    assert ctrl.update(0.01, bad, Reference(p)) is first
    assert ctrl.rejected_inputs == 1 and ctrl.numerical_faults == 0


def test_the_written_out_steps_are_filterpys_kalman_filter():
    """The observer's predict and updates against filterpy's general KalmanFilter on the same
    model, sample by sample: a tilted, turning vehicle, a push, noise."""
    from filterpy.kalman import KalmanFilter
    from scipy.spatial.transform import Rotation

    tuning = DisturbanceTuning(0.008, 0.04)
    dob = DisturbanceObserver(M, tuning, 1e9)  # no gate: every sample taken by both
    rng = np.random.default_rng(3)
    v0 = np.array([0.1, -0.2, 0.05])
    dob.update(0.01, v0, None, np.eye(3), M * G)
    kf = KalmanFilter(dim_x=9, dim_z=3)
    kf.x, kf.P = dob.x.copy(), dob.P.copy()
    q_d = 2 * tuning.push_m_s2**2 / tuning.push_time_s
    q_b = 2 * tuning.bias_m_s2**2 / tuning.bias_time_s
    q = np.array([tuning.velocity_process_m_s2**2] * 3 + [q_d] * 3 + [q_b] * 3)
    for k in range(200):
        dt, T = 0.01, M * G * (1.0 + 0.1 * math.sin(k / 10))
        R = Rotation.from_rotvec([0.1 * math.sin(k / 7), -0.05, 0.02 * k]).as_matrix()
        v = v0 + rng.normal(0, 0.01, 3)  # never the same twice: each one taken
        accel = rng.normal(0, 0.05, 3) + np.array([0.0, 0.0, -T / M])
        dob.update(dt, v, accel, R, T)
        F = np.eye(9)
        F[0, 3] = F[1, 4] = F[2, 5] = dt
        u = (np.array([0.0, 0.0, G]) - T / M * R[:, 2]) * dt
        kf.predict(u=np.concatenate([u, np.zeros(6)]), B=np.eye(9), F=F, Q=np.diag(q * dt))
        kf.update(v, R=np.eye(3) * 0.008**2, H=np.hstack([np.eye(3), np.zeros((3, 6))]))
        H_a = np.hstack([np.zeros((3, 3)), R.T, np.eye(3)])
        kf.update(accel + np.array([0.0, 0.0, T / M]), R=np.eye(3) * 0.04**2, H=H_a)
        np.testing.assert_allclose(dob.x, kf.x, rtol=1e-7, atol=1e-10)
        np.testing.assert_allclose(dob.P, kf.P, rtol=1e-6, atol=1e-12)


def test_without_the_external_force_the_ekf_gives_the_same_estimates_and_no_push():
    """``EstimatorSetup.external_force=False`` leaves the disturbance filter out: the rest of
    the EKF's estimate is the same sample for sample, and ``a_ext_ned`` is None."""
    from estimators.registry import EstimatorSetup, make_estimator

    J = np.diag(PAPER_VEHICLE.inertia_kg_m2)
    with_push, without = (
        make_estimator("ekf", EstimatorSetup(J, M, 100.0, 0.007, 0.04, external_force=on))
        for on in (True, False)
    )
    rng = np.random.default_rng(5)
    for k in range(300):
        t = 0.01 * k
        gyro = np.array([0.3 * math.sin(t), -0.2, 0.1 * math.cos(2 * t)]) + rng.normal(0, 0.007, 3)
        accel = np.array([0.0, 0.0, -G]) + rng.normal(0, 0.04, 3)
        v_body = np.array([0.5 * math.sin(t), 0.1, 0.0])
        torque, thrust = np.array([1e-3 * math.sin(3 * t), 0.0, 0.0]), M * G * 1.1
        a = with_push.update(t, gyro, accel, LEVEL, v_body, torque, thrust)
        b = without.update(t, gyro, accel, LEVEL, v_body, torque, thrust)
        assert b.a_ext_ned is None
        assert (a.a_ext_ned is None) == (k == 0)  # d unknown to g at the start: not given
        for name in ("w_body", "w_dot_body", "v_dot_body"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert np.linalg.norm(a.a_ext_ned) > 0.5  # the 10 % thrust surplus is a push it sees
    with pytest.raises(ValueError, match="external_force must be True or False"):
        EstimatorSetup(J, M, 100.0, 0.007, 0.04, external_force="yes")


def test_only_the_papers_controller_with_its_feed_forward_uses_the_external_force():
    from offboard.controllers import CONTROLLERS, build_controller, uses_external_force

    assert uses_external_force(LyapunovController(PAPER_VEHICLE))
    assert not uses_external_force(LyapunovController(disturbance_feedforward=False))
    for name in CONTROLLERS[1:]:
        assert not uses_external_force(build_controller(name, PAPER_VEHICLE, 100.0))
    from tools.compare import TimedController

    assert uses_external_force(TimedController(LyapunovController(PAPER_VEHICLE)))  # unknown
    assert uses_external_force(None)  # the default controller: the paper's, feed-forward on


def test_quad_compare_flies_the_papers_controller_with_its_feed_forward():
    """A wrapped controller (quad-compare's timer) still gets the external-force estimate."""
    from tools.compare import compare

    rows, _ = compare(["lyapunov", "paper-law"], ["thrust_loss20"], say=lambda _: None)
    ff, law = (r["rmse_m"] for r in rows)
    assert ff < 0.1 * law, (ff, law)


def test_the_estimate_is_settled_only_once_an_accelerometer_sample_has_pinned_it():
    dob = DisturbanceObserver(M, DisturbanceTuning(0.05, 0.04), GATE)
    assert not dob.settled
    hover = np.array([0.0, 0.0, -G])
    dob.update(0.01, np.zeros(3), None, np.eye(3), M * G)
    dob.update(0.01, np.array([0.04, -0.05, 0.03]), None, np.eye(3), M * G)  # velocity noise
    assert dob.started and not dob.settled  # d took it up: 1 m/s² and more, not a push
    assert np.linalg.norm(dob.d_ned()) > 1.0
    for _ in range(3):
        dob.update(0.01, np.zeros(3), hover, np.eye(3), M * G)
    assert dob.settled and np.linalg.norm(dob.d_ned()) < 0.5


@pytest.mark.parametrize("axis", [3, 4, 5])
def test_one_unsure_axis_of_d_keeps_the_estimate_unsettled(axis):
    """Settled needs every axis of d below the limit: one axis still unsure (its variance just
    above the limit, the others far below) is not settled; all just below is."""
    tuning = DisturbanceTuning(0.05, 0.04)
    dob = DisturbanceObserver(M, tuning, GATE)
    dob.update(0.01, np.zeros(3), None, np.eye(3), M * G)
    limit = tuning.settled_sd_m_s2**2
    dob.P = np.diag([1e-6] * 3 + [0.01 * limit] * 3 + [1e-6] * 3)
    assert dob.settled
    dob.P[axis, axis] = 1.01 * limit
    assert not dob.settled
    dob.P[axis, axis] = 0.99 * limit
    assert dob.settled
