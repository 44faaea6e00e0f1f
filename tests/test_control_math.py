"""The controller's math against independent computations: Riccati solutions, the quaternion
identities of conventions note 1, Eqs. 28/30/34 for R_d, and Lemma 2's omega_d by
differentiation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are
from scipy.spatial.transform import Rotation

from offboard.control import (
    PAPER_GAINS,
    Gains,
    LyapunovController,
    Reference,
    State,
    lqr_gains,
    stability_conditions,
)
from offboard.control.attitude import attitude_control, quaternion_error, sigma_inv_apply
from offboard.control.desired import desired_attitude, normalize_with_rates
from offboard.control.gains import attitude_system, position_system
from offboard.control.vec import quat_from_rotation, rotation_from_quat

RNG = np.random.default_rng(7)


def skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def random_quat(rng=RNG):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def test_lqr_gains_equal_scipy_care():
    g = lqr_gains(PAPER_GAINS)
    A, B = position_system()
    Q = np.diag([*PAPER_GAINS.Q_p, *PAPER_GAINS.Q_v, *PAPER_GAINS.Q_eta])
    P = solve_continuous_are(A, B, Q, PAPER_GAINS.R_p * np.eye(3))
    K = B.T @ P / PAPER_GAINS.R_p
    np.testing.assert_allclose(np.hstack([g.K_p, g.K_v, g.K_eta]), K, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(g.P_pos, P, rtol=1e-8)
    A, B = attitude_system()
    Q = np.diag([*PAPER_GAINS.Q_q, *PAPER_GAINS.Q_w, *PAPER_GAINS.Q_qi])
    P = solve_continuous_are(A, B, Q, PAPER_GAINS.R_q * np.eye(3))
    K = B.T @ P / PAPER_GAINS.R_q
    np.testing.assert_allclose(np.hstack([g.K_xq, g.K_xw, g.K_eqi]), K, rtol=1e-8, atol=1e-9)


def test_closed_loops_are_stable_and_integral_mode_is_slow():
    g = lqr_gains()
    A, B = position_system()
    poles = np.linalg.eigvals(A - B @ np.hstack([g.K_p, g.K_v, g.K_eta]))
    assert poles.real.max() < 0
    assert -0.2 < poles.real.max() < -0.1  # conventions note 4: slowest about -0.13 rad/s
    A, B = attitude_system()
    assert np.linalg.eigvals(A - B @ np.hstack([g.K_xq, g.K_xw, g.K_eqi])).real.max() < 0


def test_bad_gains_are_refused():
    with pytest.raises(ValueError, match="R_p"):
        Gains(R_p=0.0)
    with pytest.raises(ValueError, match="Q_v"):
        Gains(Q_v=(1.0, float("nan"), 1.0))


@pytest.mark.parametrize("trial", range(20))
def test_quaternion_identities(trial):
    q_d, q = random_quat(), random_quat()
    e_q, q4e = quaternion_error(tuple(q_d), tuple(q))
    # e_q and q4e are the vector and scalar parts of q_d* ⊗ q
    qe = (Rotation.from_quat(q_d).inv() * Rotation.from_quat(q)).as_quat()
    sign = 1.0 if np.dot(qe, [*e_q, q4e]) >= 0 else -1.0
    np.testing.assert_allclose(sign * qe, [*e_q, q4e], atol=1e-12)
    e_q = np.array(e_q)
    Sigma = q4e * np.eye(3) + skew(e_q)
    assert np.linalg.det(Sigma) == pytest.approx(q4e, abs=1e-12)
    R, R_d = Rotation.from_quat(q).as_matrix(), Rotation.from_quat(q_d).as_matrix()
    R_tilde = R.T @ R_d
    # Eq. 38: Sigma^-1 Sigma^T = R_tilde
    np.testing.assert_allclose(np.linalg.solve(Sigma, Sigma.T), R_tilde, atol=1e-9)
    # Eq. 55
    R55 = (q4e**2 - e_q @ e_q) * np.eye(3) + 2 * np.outer(e_q, e_q) - 2 * q4e * skew(e_q)
    np.testing.assert_allclose(R55, R_tilde, atol=1e-12)
    v = RNG.normal(size=3)
    np.testing.assert_allclose(
        sigma_inv_apply(tuple(e_q), q4e, tuple(v)), np.linalg.solve(Sigma, v), rtol=1e-8
    )


@pytest.mark.parametrize("trial", range(10))
def test_rotation_quaternion_round_trip(trial):
    q = random_quat()
    R = rotation_from_quat(tuple(q))
    np.testing.assert_allclose(np.reshape(R, (3, 3)), Rotation.from_quat(q).as_matrix(), atol=1e-12)
    q2 = np.array(quat_from_rotation(R))
    assert abs(abs(q2 @ q) - 1.0) < 1e-12


def _random_inputs(rng):
    u_t = np.array([*rng.normal(scale=2.0, size=2), 9.81 + rng.normal()])
    theta = np.array([*rng.normal(scale=1.0, size=2), 9.81 + rng.normal(scale=0.5)])
    return u_t, theta


@pytest.mark.parametrize("trial", range(10))
def test_desired_attitude_satisfies_eqs_28_30_34(trial):
    rng = np.random.default_rng(trial)
    u_t, theta = _random_inputs(rng)
    u_t *= np.linalg.norm(theta) / np.linalg.norm(u_t)  # |u_t| = |theta| (Eq. 27)
    yaw = rng.uniform(-math.pi, math.pi)
    z = (0.0, 0.0, 0.0)
    R_d, _, _, R1 = desired_attitude(tuple(u_t), z, z, tuple(theta), z, z, yaw, 0.0, 0.0)
    R_d, R1 = np.reshape(R_d, (3, 3)), np.reshape(R1, (3, 3))
    np.testing.assert_allclose(R1 @ [0, 0, 1], u_t / np.linalg.norm(u_t), atol=1e-12)  # Eq. 28
    R2 = R_d @ R1  # R_d = R2 R1^T  (Eq. 34)
    np.testing.assert_allclose(R2 @ [0, 0, 1], theta / np.linalg.norm(theta), atol=1e-12)  # Eq. 30
    np.testing.assert_allclose(R_d.T @ theta, u_t, atol=1e-9)  # Eq. 27: R1 R2^T theta = u_t
    for M in (R_d, R1, R2):
        np.testing.assert_allclose(M.T @ M, np.eye(3), atol=1e-12)
        assert np.linalg.det(M) == pytest.approx(1.0)
    # R2's heading (Eq. 31): d_2 = d_3 x d_psi / |d_3 x d_psi| is perpendicular to d_psi
    d_psi = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    assert abs(d_psi @ (R2 @ [0, 1, 0])) < 1e-12


def test_normalize_with_rates_matches_differences():
    def a(t):
        return np.array([math.sin(t), 2 + math.cos(3 * t), 9 + t * t])

    def ad(t):
        return np.array([math.cos(t), -3 * math.sin(3 * t), 2 * t])

    def add(t):
        return np.array([-math.sin(t), -9 * math.cos(3 * t), 2.0])

    t, h = 0.3, 1e-4
    n, n_d, n_dd = normalize_with_rates(tuple(a(t)), tuple(ad(t)), tuple(add(t)))
    np.testing.assert_allclose(n, a(t) / np.linalg.norm(a(t)))
    fd = (a(t + h) / np.linalg.norm(a(t + h)) - a(t - h) / np.linalg.norm(a(t - h))) / (2 * h)
    np.testing.assert_allclose(n_d, fd, atol=1e-7)
    n_p = normalize_with_rates(tuple(a(t + h)), tuple(ad(t + h)), tuple(add(t + h)))[1]
    n_m = normalize_with_rates(tuple(a(t - h)), tuple(ad(t - h)), tuple(add(t - h)))[1]
    np.testing.assert_allclose(n_dd, (np.array(n_p) - np.array(n_m)) / (2 * h), atol=1e-6)


def test_omega_d_is_the_rate_of_R_d():
    """Lemma 2 / Eq. 36: R_d^T dR_d/dt = [omega_d x] and omega_d_dot its derivative, with u_t and
    theta moving along smooth curves (|u_t| = |theta| is not needed for this identity)."""

    def signals(t):
        u = np.array([0.8 * math.sin(1.3 * t), 0.5 * math.cos(0.7 * t), 9.0 + 0.3 * math.sin(t)])
        ud = np.array([0.8 * 1.3 * math.cos(1.3 * t), -0.35 * math.sin(0.7 * t), 0.3 * math.cos(t)])
        udd = np.array(
            [-0.8 * 1.69 * math.sin(1.3 * t), -0.245 * math.cos(0.7 * t), -0.3 * math.sin(t)]
        )
        th = np.array([0.4 * math.cos(t), -0.2 * math.sin(2 * t), 9.81])
        thd = np.array([-0.4 * math.sin(t), -0.4 * math.cos(2 * t), 0.0])
        thdd = np.array([-0.4 * math.cos(t), 0.8 * math.sin(2 * t), 0.0])
        yaw, yr, ya = (
            0.5 * t + 0.1 * math.sin(2 * t),
            0.5 + 0.2 * math.cos(2 * t),
            -0.4 * math.sin(2 * t),
        )
        return desired_attitude(*map(tuple, (u, ud, udd, th, thd, thdd)), yaw, yr, ya)

    t, h = 0.7, 1e-5
    R_d, w_d, w_d_dot, _ = signals(t)
    R_d = np.reshape(R_d, (3, 3))
    R_dot = (np.reshape(signals(t + h)[0], (3, 3)) - np.reshape(signals(t - h)[0], (3, 3))) / (
        2 * h
    )
    W = R_d.T @ R_dot
    np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], w_d, atol=1e-7)
    fd = (np.array(signals(t + h)[1]) - np.array(signals(t - h)[1])) / (2 * h)
    np.testing.assert_allclose(w_d_dot, fd, atol=1e-5)


def test_attitude_law_linearises_the_error_dynamics():
    """With the exact model, Eq. 47/63 makes x_w' = tau_li (Eq. 62): check by stepping the true
    rigid body a tiny interval and differentiating x_w = Sigma e_w numerically."""
    rng = np.random.default_rng(3)
    J = np.array([0.0027, 0.0029, 0.0053])
    g = lqr_gains()
    K = [tuple(k.reshape(9)) for k in (g.K_xq, g.K_xw, g.K_eqi)]
    q = random_quat(rng)
    q_d = Rotation.from_quat(q) * Rotation.from_rotvec(rng.normal(scale=0.3, size=3))
    q_d = q_d.as_quat()
    w, w_d, w_d_dot = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
    e_qi = tuple(rng.normal(scale=0.01, size=3))
    R_d0 = Rotation.from_quat(q_d).as_matrix()

    def x_w_at(dt, tau):
        # propagate the body with constant torque and the desired frame with w_d, w_d_dot
        w1 = w + dt * (tau - np.cross(w, J * w)) / J
        qq = (Rotation.from_quat(q) * Rotation.from_rotvec(dt * (w + w1) / 2)).as_quat()
        wd1 = w_d + dt * w_d_dot
        qd1 = (Rotation.from_quat(q_d) * Rotation.from_rotvec(dt * (w_d + wd1) / 2)).as_quat()
        e_q, q4e = quaternion_error(tuple(qd1), tuple(qq))
        Rt = Rotation.from_quat(qq).as_matrix().T @ Rotation.from_quat(qd1).as_matrix()
        e_w = w1 - Rt @ wd1
        return q4e * e_w + np.cross(e_q, e_w), np.array(e_q)

    out = attitude_control(
        *K, tuple(J), tuple(q), tuple(q_d), rotation_from_quat(tuple(q)),
        tuple(R_d0.reshape(9)), tuple(w), tuple(w_d), tuple(w_d_dot), e_qi, 0.01,
    )  # fmt: skip
    tau = np.array(out.torque_nm)
    h = 1e-6
    xw_p, _ = x_w_at(h, tau)
    xw_m, _ = x_w_at(-h, tau)
    x_w0, e_q0 = x_w_at(0.0, tau)
    tau_li = -(g.K_xq @ e_q0 + g.K_xw @ x_w0 + g.K_eqi @ np.array(e_qi))
    np.testing.assert_allclose((xw_p - xw_m) / (2 * h), tau_li, rtol=1e-4, atol=1e-4)


def test_stability_report_is_readable_and_responds_to_gains():
    paper = stability_conditions()
    assert isinstance(paper.verdict(), str) and "Eq. 60" in paper.verdict()
    assert paper.J1 > 0 and paper.J2 > 0  # J3 fails with Table 1 (see stability.py)
    assert not paper.holds and "does not hold" in paper.verdict()
    tuned = stability_conditions(Gains(R_p=1.0))
    assert tuned.holds and "holds" in tuned.verdict()
    assert all(a < b for a, b in zip(tuned.upsilon, paper.upsilon, strict=True))


def _assert_computed(*ctrls):
    """Every step was computed: a step that raises or goes non-finite returns the previous
    command (which may well pass the test's checks) and counts a fault."""
    for ctrl in ctrls:
        assert ctrl.numerical_faults == 0 and ctrl.rejected_inputs == 0


def _hover_state(q=(0.0, 0.0, 0.0, 1.0)):
    return State(p_ned=[0, 0, -1], v_body=np.zeros(3), q=q, w_body=np.zeros(3))


def test_hover_needs_weight_and_no_torque():
    ctrl = LyapunovController()
    cmd = ctrl.update(0.0, _hover_state(), Reference(p=[0, 0, -1]))
    assert cmd.thrust_n == pytest.approx(0.5 * 9.81, rel=1e-9)
    np.testing.assert_allclose(cmd.torque_nm, 0.0, atol=1e-12)
    _assert_computed(ctrl)


def test_quaternion_sign_of_the_measurement_does_not_matter():
    q = random_quat()
    a, b = LyapunovController(), LyapunovController()
    ref = Reference(p=[0.3, -0.2, -1.0], yaw=0.4)
    ca = a.update(0.0, _hover_state(q), ref)
    cb = b.update(0.0, _hover_state(-q), ref)
    assert ca.thrust_n == pytest.approx(cb.thrust_n)
    np.testing.assert_allclose(ca.torque_nm, cb.torque_nm, atol=1e-12)
    _assert_computed(a, b)


def test_path_lifting_keeps_q_d_continuous():
    """Yaw reference sweeping through ±pi: q_d's sign never jumps between steps."""
    ctrl = LyapunovController()
    prev = None
    for k in range(400):
        yaw = -math.pi + 0.02 * k
        q = Rotation.from_euler("z", yaw).as_quat()
        ctrl.update(0.01 * k, _hover_state(q), Reference(p=[0, 0, -1], yaw=yaw, yaw_rate=2.0))
        q_d = ctrl.diagnostics().q_d
        if prev is not None:
            assert q_d @ prev > 0.9
        prev = q_d
    _assert_computed(ctrl)


def test_non_finite_inputs_are_rejected_and_counted():
    ctrl = LyapunovController()
    good = ctrl.update(0.0, _hover_state(), Reference(p=[0, 0, -1]))
    bad = State(p_ned=[0, float("nan"), -1], v_body=np.zeros(3), q=[0, 0, 0, 1], w_body=np.zeros(3))
    out = ctrl.update(0.01, bad, Reference(p=[0, 0, -1]))
    assert out == good and ctrl.rejected_inputs == 1
    zero_q = State(p_ned=[0, 0, -1], v_body=np.zeros(3), q=[0, 0, 0, 0], w_body=np.zeros(3))
    ctrl.update(0.02, zero_q, Reference(p=[0, 0, -1]))
    assert ctrl.rejected_inputs == 2
    assert ctrl.update(0.03, _hover_state(), Reference(p=[0, 0, -1])).thrust_n > 0
    assert ctrl.numerical_faults == 0  # rejected, not faulted


def test_constant_torque_disturbance_is_integrated_out():
    """Remark 5: the quaternion integral removes a constant-disturbance attitude offset."""
    J = np.array([0.0027, 0.0029, 0.0053])
    ctrl = LyapunovController()
    rot, w = Rotation.identity(), np.zeros(3)
    dist = np.array([0.01, -0.01, 0.002])
    dt = 0.001
    for k in range(5000):
        if k % 10 == 0:
            st = State(p_ned=[0, 0, -1], v_body=np.zeros(3), q=rot.as_quat(), w_body=w)
            tau = ctrl.update(k * dt, st, Reference(p=[0, 0, -1])).torque_nm
        w = w + dt * (tau + dist - np.cross(w, J * w)) / J
        rot = rot * Rotation.from_rotvec(w * dt)
    e_q = ctrl.diagnostics().e_q
    assert np.linalg.norm(e_q) < 2e-3
    _assert_computed(ctrl)
