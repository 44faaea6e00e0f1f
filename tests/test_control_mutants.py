"""Tests that close holes mutation testing showed in ``offboard/control`` (README "Mutation
testing"): each checks one law or one piece of plumbing against an independent numpy version,
with dense gain matrices (the paper's are diagonal, so index slips in the products would hide),
or one documented behaviour (integrator gates and bounds, clips, flags, path lifting)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are
from scipy.spatial.transform import Rotation

from offboard.control import (
    Gains,
    Limits,
    LyapunovController,
    Reference,
    State,
    lqr_gains,
    stability_conditions,
    vec,
)
from offboard.control.attitude import attitude_control, quaternion_error
from offboard.control.controller import _lift
from offboard.control.desired import desired_attitude
from offboard.control.gains import attitude_system, position_system
from offboard.control.position import GRAVITY_M_S2, position_control
from offboard.nominal_vehicle import PAPER_VEHICLE

E3 = np.array([0.0, 0.0, 1.0])
J_DIAG = np.array(PAPER_VEHICLE.inertia_kg_m2)
MASS = PAPER_VEHICLE.mass_kg
TAU_MAX = PAPER_VEHICLE.torque_max_nm


def skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def t9(M) -> tuple:
    return tuple(float(x) for x in np.asarray(M, dtype=float).reshape(9))


def dense(rng, scale=1.0):
    return rng.normal(scale=scale, size=(3, 3)) + 3.0 * scale * np.eye(3)


# --- the attitude law -----------------------------------------------------------------------


def hamilton(a, b):
    """a ⊗ b, scalar-last."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.r_[a[3] * b[:3] + b[3] * a[:3] + np.cross(a[:3], b[:3]), a[3] * b[3] - a[:3] @ b[:3]]


def attitude_reference(K_xq, K_xw, K_eqi, J, q, q_d, w, w_d, w_d_dot, e_qi, q4e_min):
    """Eq. 47 with Eq. 63 and conventions notes 1-2, in numpy from the quaternion algebra."""
    qe = hamilton(np.r_[-np.asarray(q_d[:3]), q_d[3]], q)  # q_d* ⊗ q
    e_q, q4e = qe[:3], qe[3]
    R, R_d = Rotation.from_quat(q).as_matrix(), Rotation.from_quat(q_d).as_matrix()
    Rt = R.T @ R_d
    e_w = w - Rt @ w_d
    Sigma = q4e * np.eye(3) + skew(e_q)
    x_w = Sigma @ e_w
    Sigma_dot = (-0.5 * e_q @ e_w) * np.eye(3) + skew(0.5 * x_w)
    tau_li = -(K_xq @ e_q + K_xw @ x_w + K_eqi @ e_qi)
    q4e_safe = q4e if abs(q4e) >= q4e_min else (q4e_min if q4e >= 0 else -q4e_min)
    Sigma_safe = q4e_safe * np.eye(3) + skew(e_q)
    Jm = np.diag(J)
    ff = -np.cross(w, Rt @ w_d) + Rt @ w_d_dot
    tau = Jm @ (np.linalg.solve(Sigma_safe, tau_li - Sigma_dot @ e_w) + ff) + np.cross(w, Jm @ w)
    return tau, e_q, q4e, e_w


@pytest.mark.parametrize("trial", range(8))
def test_attitude_control_is_eq_47_with_dense_gains(trial):
    rng = np.random.default_rng(100 + trial)
    K_xq, K_xw, K_eqi = dense(rng, 5.0), dense(rng, 2.0), dense(rng, 10.0)
    J = J_DIAG * rng.uniform(0.5, 2.0, size=3)
    q = Rotation.random(random_state=rng.integers(1 << 31)).as_quat()
    angle = 0.4 if trial < 4 else math.pi - 0.05  # near q4e = 0 for the last four
    q_d = (Rotation.from_quat(q) * Rotation.from_rotvec(angle * Rotation.random(
        random_state=rng.integers(1 << 31)).apply(E3))).as_quat()  # fmt: skip
    if trial % 2:
        q_d = -q_d  # q4e < 0
    w, w_d, w_d_dot = rng.normal(size=3), rng.normal(size=3), rng.normal(scale=3.0, size=3)
    e_qi = rng.normal(scale=0.02, size=3)
    q4e_min = 0.1
    out = attitude_control(
        t9(K_xq), t9(K_xw), t9(K_eqi), tuple(J), tuple(q), tuple(q_d),
        t9(Rotation.from_quat(q).as_matrix()), t9(Rotation.from_quat(q_d).as_matrix()),
        tuple(w), tuple(w_d), tuple(w_d_dot), tuple(e_qi), q4e_min,
    )  # fmt: skip
    tau, e_q, q4e, e_w = attitude_reference(
        K_xq, K_xw, K_eqi, J, q, q_d, w, w_d, w_d_dot, e_qi, q4e_min
    )
    assert (abs(q4e) < q4e_min) == (trial >= 4)
    assert q4e == pytest.approx(out.q4e, abs=1e-12)
    np.testing.assert_allclose(out.e_q, e_q, atol=1e-12)
    np.testing.assert_allclose(out.e_w, e_w, atol=1e-12)
    np.testing.assert_allclose(out.torque_nm, tau, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("q4e_target", [0.0, 0.1, -0.1])
def test_attitude_control_at_the_q4e_bound(q4e_target):
    """Sigma^-1 uses |q4e| >= q4e_min with q4e's sign, q4e = 0 counting as positive; exactly at
    the bound nothing changes."""
    rng = np.random.default_rng(8)
    K_xq, K_xw, K_eqi = dense(rng, 5.0), dense(rng, 2.0), dense(rng, 10.0)
    # q_d^T q = q4e_target exactly: q_d = (0, 0, 0, 1), q = (sqrt(1 - c²), 0, 0, c)
    q = np.array([math.sqrt(1.0 - q4e_target**2), 0.0, 0.0, q4e_target])
    q_d = np.array([0.0, 0.0, 0.0, 1.0])
    w, w_d, w_d_dot = np.array([0.3, -0.2, 0.1]), np.array([0.1, 0.2, -0.3]), np.zeros(3)
    e_qi = np.array([0.01, -0.02, 0.005])
    out = attitude_control(
        t9(K_xq), t9(K_xw), t9(K_eqi), tuple(J_DIAG), tuple(q), tuple(q_d),
        t9(Rotation.from_quat(q).as_matrix()), t9(np.eye(3)), tuple(w), tuple(w_d),
        tuple(w_d_dot), tuple(e_qi), 0.1,
    )  # fmt: skip
    assert out.q4e == q4e_target
    tau = attitude_reference(K_xq, K_xw, K_eqi, J_DIAG, q, q_d, w, w_d, w_d_dot, e_qi, 0.1)[0]
    np.testing.assert_allclose(out.torque_nm, tau, rtol=1e-9, atol=1e-12)


def test_quaternion_error_is_hamilton_and_scalar_last():
    """e_q = vec(q_d* ⊗ q) and q4e = q_d^T q, for unnormalised inputs too (both are linear in q)."""
    rng = np.random.default_rng(4)
    for _ in range(10):
        q_d, q = rng.normal(size=4), rng.normal(size=4)
        qe = hamilton(np.r_[-q_d[:3], q_d[3]], q)
        e_q, q4e = quaternion_error(tuple(q_d), tuple(q))
        np.testing.assert_allclose(e_q, qe[:3], atol=1e-12)
        assert q4e == pytest.approx(qe[3], abs=1e-12)
        assert q4e == pytest.approx(float(q_d @ q), abs=1e-12)
    # scipy's composition agrees with hamilton() (the two conventions are the same)
    a, b = Rotation.random(random_state=1), Rotation.random(random_state=2)
    ab = hamilton(a.as_quat(), b.as_quat())
    assert abs(abs(ab @ (a * b).as_quat()) - 1.0) < 1e-12


# --- the controller's plumbing: update() is the three laws composed --------------------------


def expected_step(ctrl, state, ref, prev):
    """One step of update() recomposed in numpy: errors, the vehicle's acceleration and jerk
    (Eq. 2: measured, or the model with the previous thrust held), the angular acceleration
    (given, or Eq. 4 with the previous torque), then position_control -> desired_attitude ->
    the attitude law (numpy, above), torque clipped to the mixer's maxima."""
    L, lim = ctrl.lqr, ctrl.limits
    q = state.q / np.linalg.norm(state.q)
    if prev["q"] is not None and q @ prev["q"] < 0:
        q = -q
    R = Rotation.from_quat(q).as_matrix()
    w, v_b = state.w_body, state.v_body
    e_p = state.p_ned - ref.p
    e_v = R @ v_b - ref.v
    T_m = prev["thrust"] / MASS
    if state.v_dot_body is not None:
        a_n = R @ (state.v_dot_body + np.cross(w, v_b))
    else:
        a_n = GRAVITY_M_S2 * E3 - T_m * R @ E3
    j_n = -T_m * R @ np.cross(w, E3)  # d/dt R e3 = R (w x e3), thrust rate 0
    if state.w_dot_body is not None:
        w_dot = state.w_dot_body
    else:
        w_dot = (prev["torque"] - np.cross(w, J_DIAG * w)) / J_DIAG
    pos = position_control(
        t9(L.K_p), t9(L.K_v), t9(L.K_eta), t9(R), tuple(w), tuple(w_dot), tuple(e_p),
        tuple(e_v), tuple(prev["eta"]), tuple(a_n), tuple(j_n), tuple(ref.a), tuple(ref.jerk),
        tuple(ref.snap), MASS, PAPER_VEHICLE.thrust_max_n, lim.tilt_max_rad, lim.theta3_min,
    )  # fmt: skip
    R_d, w_d, w_d_dot, _ = desired_attitude(
        pos.u_t, pos.u_t_d, pos.u_t_dd, pos.theta, pos.theta_d, pos.theta_dd, ref.yaw,
        ref.yaw_rate, ref.yaw_acc,
    )  # fmt: skip
    q_d = Rotation.from_matrix(np.reshape(R_d, (3, 3))).as_quat()
    if prev["q_d"] is not None and q_d @ prev["q_d"] < 0:
        q_d = -q_d
    tau, e_q, q4e, _ = attitude_reference(
        L.K_xq, L.K_xw, L.K_eqi, J_DIAG, q, q_d, w, np.array(w_d), np.array(w_d_dot),
        prev["e_qi"], lim.q4e_min,
    )  # fmt: skip
    tau_c = np.clip(tau, -TAU_MAX, TAU_MAX)
    sat = pos.tilt_saturated or pos.thrust_saturated or bool(np.any(tau_c != tau))
    return dict(thrust=pos.thrust_n, torque=tau_c, saturated=sat, q=q, q_d=q_d, omega_d=w_d,
                omega_d_dot=w_d_dot, e_q=e_q, q4e=q4e)  # fmt: skip


def _random_flight_state(rng, k, given):
    # near the heading asked for, small rates: the torque stays within its limits at times
    q = Rotation.from_euler("z", 0.2) * Rotation.from_rotvec(rng.normal(scale=0.03, size=3))
    q = q.as_quat() * (-1) ** k  # the sign of the measurement flips every step
    return State(
        p_ned=np.array([0.05, -0.04, -1.0]) + rng.normal(scale=0.05, size=3),
        v_body=rng.normal(scale=0.1, size=3), q=q * rng.uniform(0.5, 2.0),
        w_body=rng.normal(scale=0.05, size=3),
        v_dot_body=rng.normal(size=3) if given else None,
        w_dot_body=rng.normal(scale=2.0, size=3) if given else None,
    )  # fmt: skip


@pytest.mark.parametrize("given", [False, True], ids=["model", "measured"])
def test_update_is_the_composition_of_the_laws(given):
    """Ten steps with random states near hover and a moving reference: the command and the
    diagnostics equal the composition above, step after step (integrators, previous command
    and path-lifting memory carried as update() documents)."""
    rng = np.random.default_rng(21 if given else 22)
    ctrl = LyapunovController()
    prev = dict(q=None, q_d=None, thrust=MASS * GRAVITY_M_S2, torque=np.zeros(3),
                eta=np.zeros(3), e_qi=np.zeros(3))  # fmt: skip
    saturated = []
    for k in range(10):
        t = 0.01 * k
        ref = Reference(
            p=[0.1 * t, -0.05 + 0.02 * t, -1.0], v=[0.1, 0.02, -0.01],
            a=rng.normal(scale=0.1, size=3),
            jerk=rng.normal(scale=0.1, size=3), snap=rng.normal(scale=0.3, size=3),
            yaw=0.2 + 0.01 * t, yaw_rate=0.01, yaw_acc=0.01 * rng.normal(),
        )  # fmt: skip
        state = _random_flight_state(rng, k, given)
        exp = expected_step(ctrl, state, ref, prev)
        cmd = ctrl.update(t, state, ref)
        d = ctrl.diagnostics()
        assert cmd.thrust_n == pytest.approx(exp["thrust"], rel=1e-9)
        np.testing.assert_allclose(cmd.torque_nm, exp["torque"], rtol=1e-7, atol=1e-12)
        assert cmd.saturated == exp["saturated"]
        saturated.append(cmd.saturated)
        np.testing.assert_allclose(d.q_d, exp["q_d"], atol=1e-9)
        np.testing.assert_allclose(d.omega_d, exp["omega_d"], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(d.omega_d_dot, exp["omega_d_dot"], rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(d.e_q, exp["e_q"], atol=1e-12)
        assert d.q4e == pytest.approx(exp["q4e"], abs=1e-12)
        prev.update(q=exp["q"], q_d=d.q_d, thrust=cmd.thrust_n, torque=cmd.torque_nm,
                    eta=d.eta, e_qi=d.e_qi)  # fmt: skip
    assert ctrl.numerical_faults == 0 and ctrl.rejected_inputs == 0
    assert np.any(ctrl.diagnostics().e_qi != 0)  # the integral was part of the check
    assert any(saturated) and not all(saturated)  # both kinds of step were compared


# --- integrators (Eqs. 7 and 61): explicit Euler on the vehicle's clock, gated, bounded --------

HOVER_Q = np.array([0.0, 0.0, 0.0, 1.0])
P0 = np.array([0.0, 0.0, -1.0])


def _hold(ctrl, times, p=P0, v=(0.0, 0.0, 0.0), q=HOVER_Q, w=(0.0, 0.0, 0.0), ref=None):
    ref = ref or Reference(p=P0)
    cmds = []
    for t in times:
        cmds.append(ctrl.update(t, State(p_ned=p, v_body=v, q=q, w_body=w), ref))
    return cmds


def test_position_integral_is_euler_of_e_p_on_the_sample_clock():
    """eta += e_p dt from the second sample on; a repeated or older stamp adds nothing and does
    not move the clock back; a gap counts at most max_dt_periods control periods."""
    e_p = np.array([0.02, -0.03, 0.01])
    ctrl = LyapunovController()
    _hold(ctrl, [0.0], p=e_p + P0)
    np.testing.assert_array_equal(ctrl.diagnostics().eta, 0.0)
    _hold(ctrl, [0.01, 0.01, 0.005, 0.02], p=e_p + P0)
    np.testing.assert_allclose(ctrl.diagnostics().eta, 0.02 * e_p, rtol=1e-12)
    _hold(ctrl, [1.02], p=e_p + P0)  # a 1 s gap: 5 periods of 10 ms
    np.testing.assert_allclose(ctrl.diagnostics().eta, 0.07 * e_p, rtol=1e-12)
    slow = LyapunovController(rate_hz=50.0)  # the cap is in periods of the control rate
    _hold(slow, [0.0, 1.0], p=e_p + P0)
    np.testing.assert_allclose(slow.diagnostics().eta, 0.1 * e_p, rtol=1e-12)
    assert ctrl.numerical_faults == 0 and slow.numerical_faults == 0


@pytest.mark.parametrize(
    ("v", "integrates"),
    [((0.19, 0.0, 0.0), True), ((0.0, -0.19, 0.0), True), ((0.0, 0.0, 0.19), True),
     ((0.21, 0.0, 0.0), False), ((0.0, 0.21, 0.0), False), ((0.0, 0.0, -0.21), False),
     ((0.12, 0.12, 0.12), False), ((0.11, -0.11, 0.11), True)],
)  # fmt: skip
def test_position_integral_runs_only_while_the_velocity_error_is_small(v, integrates):
    """Conditional integration: |e_v| < eta_gate_m_s (0.2 m/s), the 3-D norm."""
    e_p = np.array([0.02, -0.03, 0.01])
    ctrl = LyapunovController()
    _hold(ctrl, [0.0, 0.01], p=e_p + P0, v=v)
    eta = ctrl.diagnostics().eta
    if integrates:
        np.testing.assert_allclose(eta, 0.01 * e_p, rtol=1e-12)
    else:
        np.testing.assert_array_equal(eta, 0.0)
    gateless = LyapunovController(limits=Limits(eta_gate_m_s=math.inf))
    _hold(gateless, [0.0, 0.01], p=e_p + P0, v=v)
    np.testing.assert_allclose(gateless.diagnostics().eta, 0.01 * e_p, rtol=1e-12)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_position_integral_is_bounded_per_axis(sign):
    e_p = sign * np.array([0.3, -0.2, 0.5])
    ctrl = LyapunovController(limits=Limits(eta_max=0.01))
    cmds = _hold(ctrl, [0.01 * k for k in range(12)], p=e_p + P0)
    assert not any(c.saturated for c in cmds)
    np.testing.assert_allclose(ctrl.diagnostics().eta, 0.01 * np.sign(e_p), rtol=1e-12)


@pytest.mark.parametrize("offset", [(3.0, 0.0, 0.0), (0.0, -3.0, 0.0), (0.0, 0.0, 3.0),
                                    (0.0, 0.0, -3.0)])  # fmt: skip
def test_position_integral_is_frozen_while_tilt_or_thrust_is_clipped(offset):
    ctrl = LyapunovController()
    cmds = _hold(ctrl, [0.0, 0.01, 0.02], p=np.add(offset, [0, 0, -1]))
    assert all(c.saturated for c in cmds)
    np.testing.assert_array_equal(ctrl.diagnostics().eta, 0.0)
    if offset[2] > 0:  # far below the reference: full thrust
        assert cmds[-1].thrust_n == PAPER_VEHICLE.thrust_max_n
    elif offset[2] < 0:  # far above: no thrust
        assert cmds[-1].thrust_n == 0.0


def _yawed(angle):
    return Rotation.from_euler("z", angle).as_quat()


def test_quaternion_integral_is_euler_of_e_q_and_bounded():
    """e_qi += e_q dt while no torque is clipped, bounded by e_qi_max per axis."""
    q = Rotation.from_rotvec([0.004, -0.003, 0.002]).as_quat()
    ctrl = LyapunovController()
    cmds = _hold(ctrl, [0.0, 0.01, 0.02, 0.03], q=q)
    assert not any(c.saturated for c in cmds)
    e_q = ctrl.diagnostics().e_q
    assert np.all(np.abs(e_q) > 5e-4)
    # e_q changes a little between steps (q_d follows the position loop); the sum is close
    assert np.allclose(ctrl.diagnostics().e_qi, 0.03 * e_q, rtol=0.05)
    bounded = LyapunovController(limits=Limits(e_qi_max=1e-5))
    _hold(bounded, [0.01 * k for k in range(5)], q=q)
    np.testing.assert_allclose(bounded.diagnostics().e_qi, 1e-5 * np.sign(e_q), rtol=1e-12)
    neg = LyapunovController(limits=Limits(e_qi_max=1e-5))
    _hold(neg, [0.01 * k for k in range(5)], q=Rotation.from_quat(q).inv().as_quat())
    np.testing.assert_allclose(neg.diagnostics().e_qi, -1e-5 * np.sign(e_q), rtol=1e-12)


def test_quaternion_integral_is_frozen_while_a_torque_is_clipped():
    ctrl = LyapunovController()
    cmds = _hold(ctrl, [0.0, 0.01, 0.02], q=_yawed(0.8))  # the tiny yaw authority saturates
    assert all(c.saturated for c in cmds)
    assert abs(cmds[-1].torque_nm[2]) == TAU_MAX[2]
    np.testing.assert_array_equal(ctrl.diagnostics().e_qi, 0.0)
    np.testing.assert_array_equal(ctrl.diagnostics().eta, 0.0)  # e_v = 0, e_p = 0


def test_torque_is_clipped_per_axis_to_the_mixer_maxima():
    for axis in range(3):
        for sign in (1.0, -1.0):
            rotvec = np.zeros(3)
            rotvec[axis] = sign * 0.5
            ctrl = LyapunovController()
            cmd = _hold(ctrl, [0.0], q=Rotation.from_rotvec(rotvec).as_quat(), w=40 * rotvec)[0]
            assert cmd.saturated
            assert cmd.torque_nm[axis] == -sign * TAU_MAX[axis]  # it turns back
            assert np.all(np.abs(cmd.torque_nm) <= TAU_MAX)


def test_saturated_is_false_when_nothing_is_clipped():
    ctrl = LyapunovController()
    cmd = _hold(ctrl, [0.0], p=(0.05, -0.05, -1.02), q=_yawed(0.01))[0]
    assert not cmd.saturated and 0.0 < cmd.thrust_n < PAPER_VEHICLE.thrust_max_n


# --- the measured quaternion: path lifting, normalisation, rejection -------------------------


def test_measured_quaternion_sign_flip_mid_flight_changes_nothing():
    """The integral term is the one part of the law that is odd in q's sign (conventions note 9):
    lifting the measurement keeps the command the same when q is reported as -q."""
    q = Rotation.from_rotvec([0.01, -0.02, 0.03]).as_quat()
    a, b = LyapunovController(), LyapunovController()
    _hold(a, [0.0, 0.01, 0.02], q=q)
    _hold(b, [0.0, 0.01, 0.02], q=q)
    assert np.any(a.diagnostics().e_qi != 0)
    ca = _hold(a, [0.03], q=q)[0]
    cb = _hold(b, [0.03], q=-q)[0]
    assert ca.thrust_n == cb.thrust_n
    np.testing.assert_allclose(ca.torque_nm, cb.torque_nm, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a.diagnostics().e_qi, b.diagnostics().e_qi, rtol=1e-12)


def test_lift_picks_the_sign_continuous_with_the_previous_quaternion():
    """Path lifting (conventions note 9) on its own: q or -q, whichever has q . prev >= 0, for
    quaternions with every component large in turn."""
    rng = np.random.default_rng(9)
    for _ in range(200):
        q, prev = rng.normal(size=4), rng.normal(size=4)
        out = np.array(_lift(tuple(q), tuple(prev)))
        np.testing.assert_array_equal(out, q if q @ prev >= 0 else -q)
        assert out @ prev >= 0
    q = (0.1, 0.2, 0.3, 0.9)
    assert _lift(q, None) == q


def test_measured_quaternion_is_normalised_and_only_a_zero_one_is_rejected():
    q = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_quat()
    ref = Reference(p=[0, 0, -1])
    base = LyapunovController().update(0.0, _state(q), ref)
    for k in (1e-5, 0.5, 3.0):
        ctrl = LyapunovController()
        cmd = ctrl.update(0.0, _state(k * q), ref)
        assert ctrl.rejected_inputs == 0
        assert cmd.thrust_n == pytest.approx(base.thrust_n, rel=1e-12)
        np.testing.assert_allclose(cmd.torque_nm, base.torque_nm, rtol=1e-9, atol=1e-15)
    ctrl = LyapunovController()
    ctrl.update(0.0, _state(1e-7 * q), ref)
    assert ctrl.rejected_inputs == 1


def _state(q, **kw):
    return State(p_ned=[0, 0, -1], v_body=np.zeros(3), q=q, w_body=np.zeros(3), **kw)


NAN = float("nan")


@pytest.mark.parametrize(
    "field",
    ["t", "p", "v", "q", "w", "v_dot", "w_dot", "ref_p", "ref_v", "ref_a", "ref_jerk",
     "ref_snap", "yaw", "yaw_rate", "yaw_acc"],
)  # fmt: skip
def test_every_non_finite_input_is_rejected(field):
    """Each input, the optional measurements and every reference field included, is checked."""
    ctrl = LyapunovController()
    good = ctrl.update(0.0, _state(HOVER_Q, v_dot_body=np.zeros(3), w_dot_body=np.zeros(3)),
                       Reference(p=[0, 0, -1]))  # fmt: skip
    vec = [0.0, NAN, 0.0]
    st = dict(p_ned=[0, 0, -1], v_body=np.zeros(3), q=HOVER_Q, w_body=np.zeros(3),
              v_dot_body=np.zeros(3), w_dot_body=np.zeros(3))  # fmt: skip
    rf = dict(p=[0, 0, -1])
    t = 0.01
    key = {"p": "p_ned", "v": "v_body", "q": "q", "w": "w_body", "v_dot": "v_dot_body",
           "w_dot": "w_dot_body"}  # fmt: skip
    if field == "t":
        t = math.inf
    elif field in key:
        st[key[field]] = [0, NAN, 0, 1] if field == "q" else vec
    elif field.startswith("ref_"):
        rf[field[4:]] = vec
    else:
        rf[field] = NAN
    out = ctrl.update(t, State(**st), Reference(**rf))
    assert out is good and ctrl.rejected_inputs == 1 and ctrl.numerical_faults == 0


# --- numerical faults --------------------------------------------------------------------------


def test_a_step_that_cannot_be_computed_is_a_counted_fault():
    """With theta3_min = 0 a free-falling reference makes theta = 0 and Eq. 33's root s = 0 (a
    division by zero), and an absurd snap overflows to inf: both return the previous command,
    count a fault, touch no state, and the next good step is computed."""
    ctrl = LyapunovController(limits=Limits(theta3_min=0.0))
    good = ctrl.update(0.0, _state(HOVER_Q), Reference(p=[0, 0, -1]))
    eta0 = ctrl.diagnostics().eta
    falling = Reference(p=[0, 0, -1], a=[0, 0, GRAVITY_M_S2])
    assert ctrl.update(0.01, _state(HOVER_Q), falling) is good
    assert ctrl.numerical_faults == 1
    huge = Reference(p=[0, 0, -1], snap=[1e300, -1e300, 1e300], jerk=[1e300, 1e300, 0])
    assert ctrl.update(0.02, _state(HOVER_Q), huge) is good
    assert ctrl.numerical_faults == 2 and ctrl.rejected_inputs == 0
    np.testing.assert_array_equal(ctrl.diagnostics().eta, eta0)
    cmd = ctrl.update(0.03, _state(HOVER_Q), Reference(p=[0, 0, -1]))
    assert cmd is not good and ctrl.numerical_faults == 2
    assert math.isfinite(cmd.thrust_n) and np.all(np.isfinite(cmd.torque_nm))


# --- construction and defaults -----------------------------------------------------------------


@pytest.mark.parametrize("rate", [0.0, -100.0, math.nan, math.inf])
def test_rate_must_be_a_positive_number(rate):
    with pytest.raises(ValueError, match="rate_hz"):
        LyapunovController(rate_hz=rate)


def test_any_positive_rate_is_accepted():
    """Slow rates too: the rate only bounds one integration step (max_dt_periods periods)."""
    for rate in (0.5, 1.0, 1e4):
        ctrl = LyapunovController(rate_hz=rate)
        assert ctrl.rate_hz == rate
        e_p = np.array([0.01, 0.0, 0.0])
        _hold(ctrl, [0.0, 100.0], p=e_p + P0)
        dt = min(100.0, 5.0 / rate)
        np.testing.assert_allclose(ctrl.diagnostics().eta, dt * e_p, rtol=1e-12)


def test_defaults_before_the_first_step():
    ctrl = LyapunovController()
    d = ctrl.diagnostics()
    np.testing.assert_array_equal(d.q_d, [0, 0, 0, 1])
    for name in ("omega_d", "omega_d_dot", "e_q", "eta", "e_qi"):
        np.testing.assert_array_equal(getattr(d, name), 0.0)
    assert d.q4e == 1.0 and d.rejected_inputs == 0 and d.numerical_faults == 0
    # The command returned before any good sample: hover thrust, no torque.
    out = ctrl.update(0.0, _state([0, 0, 0, 0]), Reference(p=[0, 0, -1]))
    assert out.thrust_n == MASS * GRAVITY_M_S2 and not out.saturated
    np.testing.assert_array_equal(out.torque_nm, 0.0)
    assert ctrl.rate_hz == 100.0 and ctrl.limits == Limits()
    g = lqr_gains(Gains())
    np.testing.assert_allclose(ctrl.lqr.K_p, g.K_p)


# --- gains and the stability conditions (Eq. 60) ---------------------------------------------


def test_the_two_lti_systems_are_eqs_11_and_62():
    I, Z = np.eye(3), np.zeros((3, 3))
    A, B = position_system()  # x_p' = x_v, x_v' = u, x_eta' = x_p
    np.testing.assert_array_equal(A, np.block([[Z, I, Z], [Z, Z, Z], [I, Z, Z]]))
    np.testing.assert_array_equal(B, np.vstack([Z, I, Z]))
    A, B = attitude_system()  # x_q' = x_w / 2 (Eq. 39 linearised), x_w' = tau_l, e_qi' = x_q
    np.testing.assert_array_equal(A, np.block([[Z, 0.5 * I, Z], [Z, Z, Z], [I, Z, Z]]))
    np.testing.assert_array_equal(B, np.vstack([Z, I, Z]))


def test_both_riccati_solutions_are_returned():
    g = Gains(Q_q=(1e5, 2e5, 3e5), Q_w=(1e3, 2e3, 5e3), Q_qi=(1e4, 2e4, 3e4), R_q=7.0)
    out = lqr_gains(g)
    A, B = attitude_system()
    P = solve_continuous_are(A, B, np.diag([*g.Q_q, *g.Q_w, *g.Q_qi]), g.R_q * np.eye(3))
    np.testing.assert_allclose(out.P_att, P, rtol=1e-8)
    np.testing.assert_allclose(np.hstack([out.K_xq, out.K_xw, out.K_eqi]), B.T @ P / g.R_q,
                               rtol=1e-8, atol=1e-9)  # fmt: skip
    assert out.K_eta.shape == out.K_eqi.shape == (3, 3)


def test_weights_may_be_zero_or_small_but_not_negative():
    Gains(Q_eta=(0.0, 0.0, 0.0), Q_p=(0.5, 0.5, 0.5), Q_qi=(0.0, 1e-3, 0.2))
    for bad in ((-1.0, 1.0, 1.0), (1.0, -1e-9, 1.0), (1.0, 1.0, math.inf), (1.0, 1.0)):
        with pytest.raises(ValueError, match="gain weight Q_p must be 3 finite values >= 0"):
            Gains(Q_p=bad)


def _scaled(g: Gains, s: float) -> Gains:
    """Every weight times s: the gains (hence the controller) are the same, P scales by s."""
    return Gains(**{k: tuple(s * x for x in v) if isinstance(v, tuple) else s * v
                    for k, v in dataclasses.asdict(g).items()})  # fmt: skip


def stability_reference(g: Gains, theta_max: float):
    """Eq. 60 from stability.py's docstring, with P from scipy: Upsilon_i = 4 sqrt(2) sqrt(3)
    |P_k|_2 theta_max for P_k = P2, P4, P5 (k = 2, 4, 5), worst case q4e² = 1."""
    A, B = position_system()
    P = solve_continuous_are(A, B, np.diag([*g.Q_p, *g.Q_v, *g.Q_eta]), g.R_p * np.eye(3))
    blocks = (P[:3, 3:6], P[3:6, 3:6], P[3:6, 6:])
    u1, u2, u3 = (4 * math.sqrt(2) * math.sqrt(2 + 1) * np.linalg.norm(b, 2) * theta_max
                  for b in blocks)  # fmt: skip
    lp, lv, le, lq, lw = (min(x) for x in (g.Q_p, g.Q_v, g.Q_eta, g.Q_q, g.Q_w))
    J1 = le * lq - u3**2 / 4
    J2 = lv * J1 - le * u2**2 / 4
    J3 = lp * J2 - lv * le * u1**2 / 4
    holds = bool(J1 > 0 and J2 > 0 and J3 > 0 and lq > 0 and lw > 0)
    return (J1, J2, J3), (u1, u2, u3), lq, lw, holds


GAIN_CASES = {
    "paper": Gains(),
    "small_R_p": Gains(R_p=1.0),
    # axis 0 weighs most: the P blocks' largest entries are in their first row and column
    "uneven": Gains(Q_p=(9e3, 2e3, 1e3), Q_v=(6e3, 1e3, 2e3), Q_eta=(300.0, 50.0, 80.0), R_p=0.5),
    "no_rate_weight": Gains(R_p=1.0, Q_w=(0.0, 5e4, 2e4)),
    "tiny": _scaled(Gains(R_p=1.0), 1e-5),  # J1, J2, J3 in (0, 1), min Q_w = 0.2
    "tinier": _scaled(Gains(R_p=1.0), 1e-6),  # and min Q_q = 0.65
}


@pytest.mark.parametrize("case", list(GAIN_CASES))
@pytest.mark.parametrize("theta_max", [9.81, 4.0])
def test_stability_conditions_are_eq_60(case, theta_max):
    g = GAIN_CASES[case]
    r = stability_conditions(g, theta_max_m_s2=theta_max)
    J, upsilon, lq, lw, holds = stability_reference(g, theta_max)
    np.testing.assert_allclose([r.J1, r.J2, r.J3], J, rtol=1e-6)
    np.testing.assert_allclose(r.upsilon, upsilon, rtol=1e-7)
    assert (r.lambda_min_Q_q, r.lambda_min_Q_w) == (lq, lw)
    assert r.holds is holds
    expected = {"paper": False, "small_R_p": True, "no_rate_weight": False, "tiny": True,
                "tinier": True}  # fmt: skip
    if case in expected and theta_max == 9.81:
        assert holds is expected[case]


def test_stability_verdict_reads_each_condition():
    bad, good = stability_conditions(), stability_conditions(Gains(R_p=1.0))
    signs = ", ".join(f"{n} = {v:.4g} ({'ok' if v > 0 else 'FAILS'})"
                      for n, v in (("J1", bad.J1), ("J2", bad.J2), ("J3", bad.J3)))  # fmt: skip
    assert signs.endswith("(FAILS)") and signs.count("(ok)") == 2
    assert bad.verdict() == (
        f"Eq. 60 does not hold: the combined-system proof does not cover these gains ({signs}); "
        "the cascade is still ISS (Theorem 2), but retune following Sec. 4's procedure (Q_eta, "
        "Q_q, R_p for J1, then Q_v for J2, then Q_p for J3; a smaller R_p or a larger Q_q "
        "shrinks the Upsilon terms)"
    )
    signs = ", ".join(f"{n} = {v:.4g} (ok)" for n, v in (("J1", good.J1), ("J2", good.J2),
                                                          ("J3", good.J3)))  # fmt: skip
    assert good.verdict() == (
        f"Eq. 60 holds: exponential stability of the combined system is proved ({signs})"
    )


# --- the small-vector algebra ------------------------------------------------------------------


def test_vec_functions_match_numpy():
    rng = np.random.default_rng(13)
    for _ in range(10):
        a, b, c = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3)
        A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        k = float(rng.normal())
        ta, tb, tA, tB = tuple(a), tuple(b), t9(A), t9(B)
        np.testing.assert_allclose(vec.add(ta, tb), a + b, rtol=1e-15)
        np.testing.assert_allclose(vec.sub(ta, tb), a - b, rtol=1e-15)
        np.testing.assert_allclose(vec.scale(k, ta), k * a, rtol=1e-15)
        assert vec.dot(ta, tb) == pytest.approx(a @ b, rel=1e-12)
        np.testing.assert_allclose(vec.cross(ta, tb), np.cross(a, b), rtol=1e-12, atol=1e-15)
        assert vec.norm(ta) == pytest.approx(np.linalg.norm(a), rel=1e-15)
        np.testing.assert_allclose(vec.matvec(tA, ta), A @ a, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(vec.mattvec(tA, ta), A.T @ a, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(np.reshape(vec.matmul(tA, tB), (3, 3)), A @ B, rtol=1e-12,
                                   atol=1e-15)  # fmt: skip
        np.testing.assert_allclose(np.reshape(vec.mattmul(tA, tB), (3, 3)), A.T @ B, rtol=1e-12,
                                   atol=1e-15)  # fmt: skip
        np.testing.assert_array_equal(np.reshape(vec.from_columns(ta, tb, tuple(c)), (3, 3)),
                                      np.column_stack([a, b, c]))  # fmt: skip


@pytest.mark.parametrize("axis", range(4))
def test_quat_from_rotation_takes_every_branch(axis):
    """Shepperd's method picks the largest of the trace and the diagonal: rotations by 170 deg
    about x, y, z and a small one exercise all four branches."""
    rotvec = np.zeros(3)
    if axis < 3:
        rotvec[axis] = math.radians(170.0)
        rotvec += [0.05, -0.03, 0.02]
    else:
        rotvec = np.array([0.1, -0.2, 0.15])
    rot = Rotation.from_rotvec(rotvec)
    q = np.array(vec.quat_from_rotation(t9(rot.as_matrix())))
    assert abs(abs(q @ rot.as_quat()) - 1.0) < 1e-12
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(np.reshape(vec.rotation_from_quat(tuple(q)), (3, 3)),
                               rot.as_matrix(), atol=1e-12)  # fmt: skip
