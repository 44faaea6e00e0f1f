"""Tests for mutants of ``offboard/control`` that survived the mutation run of issue 9 (README
"Mutation testing"): boundaries of comparisons (a value exactly at a gate, a tie between
Shepperd's branches), the exact value of the command returned before the first good sample, the
normalisation of a quaternion from a matrix that is not quite orthonormal, and the field names
in the State validation messages."""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.control import (
    Gains,
    Limits,
    LyapunovController,
    Reference,
    StabilityReport,
    State,
    stability_conditions,
    vec,
)
from offboard.control.controller import _lift
from offboard.control.position import GRAVITY_M_S2, position_control
from offboard.control.vehicle import PAPER_VEHICLE

P0 = (0.0, 0.0, -1.0)
HOVER_Q = (0.0, 0.0, 0.0, 1.0)
R2 = math.sqrt(0.5)


def _state(p=P0, v=(0.0, 0.0, 0.0), q=HOVER_Q, w=(0.0, 0.0, 0.0)):
    return State(p_ned=p, v_body=v, q=q, w_body=w)


# --- stability.py: the verdict's labels and the strict J3 > 0 ---------------------------------


def _report(J1, J2, J3):
    return StabilityReport(J1, J2, J3, (0.0, 0.0, 0.0), 1.0, 1.0, holds=False)


def test_verdict_labels_zero_as_failing_and_any_positive_value_as_ok():
    """'ok' means J_i > 0 (Eq. 60): J_i = 0 fails, J_i = 0.5 (below 1) is ok."""
    text = _report(0.0, 0.5, -2.0).verdict()
    assert "J1 = 0 (FAILS), J2 = 0.5 (ok), J3 = -2 (FAILS)" in text


def test_stability_does_not_hold_with_J3_exactly_zero():
    """Q_p = 0 on one axis and theta_max = 0 make J3 = 0 exactly (J1, J2 > 0): Eq. 60 asks for
    J3 > 0, so the proof does not hold."""
    r = stability_conditions(Gains(Q_p=(0.0, 5e3, 2.5e3)), theta_max_m_s2=0.0)
    assert r.J1 > 0 and r.J2 > 0 and r.J3 == 0.0
    assert r.lambda_min_Q_q > 0 and r.lambda_min_Q_w > 0
    assert r.holds is False
    ok = stability_conditions(Gains(Q_p=(1.0, 5e3, 2.5e3)), theta_max_m_s2=0.0)
    assert ok.J3 > 0 and ok.holds is True  # the same with J3 > 0 does hold


# --- controller.py ------------------------------------------------------------------------------


def test_lift_keeps_the_sign_of_a_quaternion_orthogonal_to_the_previous_one():
    """q . prev = 0 (a half-turn between samples): no sign is closer, q is kept as it is."""
    for q, prev in (((0.0, 0.0, 0.0, 1.0), (1.0, 0.0, 0.0, 0.0)),
                    ((0.5, 0.5, 0.5, 0.5), (0.5, -0.5, 0.5, -0.5))):  # fmt: skip
        assert _lift(q, prev) == q


def test_command_before_the_first_good_sample_is_exactly_hover():
    """The command returned for a rejected first sample (and after reset()): hover thrust, a
    3-vector of zero torque, saturated False (a bool)."""
    ctrl = LyapunovController()
    for _ in range(2):
        out = ctrl.update(0.0, _state(p=(math.nan, 0.0, 0.0)), Reference(p=P0))
        assert ctrl.rejected_inputs == 1
        assert out.thrust_n == PAPER_VEHICLE.mass_kg * GRAVITY_M_S2
        assert isinstance(out.torque_nm, np.ndarray) and out.torque_nm.shape == (3,)
        np.testing.assert_array_equal(out.torque_nm, np.zeros(3))
        assert out.saturated is False
        ctrl.update(0.0, _state(), Reference(p=(0.3, 0.0, -1.0)))  # a good step in between
        ctrl.reset()


def test_quaternion_of_norm_exactly_1e_minus_6_is_rejected():
    """The measured quaternion must have norm > 1e-6: exactly 1e-6 is rejected, the next float
    above is accepted."""
    assert math.sqrt(1e-6 * 1e-6) == 1e-6
    ctrl = LyapunovController()
    ctrl.update(0.0, _state(q=(0.0, 0.0, 0.0, 1e-6)), Reference(p=P0))
    assert ctrl.rejected_inputs == 1
    ctrl = LyapunovController()
    ctrl.update(0.0, _state(q=(0.0, 0.0, 0.0, math.nextafter(1e-6, 1.0))), Reference(p=P0))
    assert ctrl.rejected_inputs == 0


def test_position_integral_is_off_with_the_velocity_error_exactly_at_the_gate():
    """Conditional integration needs |e_v| < eta_gate_m_s: at |e_v| = gate exactly (0.125 m/s,
    level, so R = I and e_v = v_body with no rounding) eta stays zero; just below it runs."""
    e_p = (0.02, -0.01, 0.01)
    p = (P0[0] + e_p[0], P0[1] + e_p[1], P0[2] + e_p[2])
    for v, integrates in ((0.125, False), (math.nextafter(0.125, 0.0), True)):
        ctrl = LyapunovController(limits=Limits(eta_gate_m_s=0.125))
        cmds = [ctrl.update(t, _state(p=p, v=(v, 0.0, 0.0)), Reference(p=P0)) for t in (0, 0.01)]
        assert not any(c.saturated for c in cmds)
        eta = ctrl.diagnostics().eta
        if integrates:
            assert np.all(eta != 0.0)
        else:
            np.testing.assert_array_equal(eta, 0.0)


# --- position.py: theta_3 at its lower bound --------------------------------------------------

I9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
Z3 = (0.0, 0.0, 0.0)


def _theta(a_d, jerk_d, snap_d, theta3_min):
    out = position_control(I9, I9, I9, I9, Z3, Z3, Z3, Z3, Z3, Z3, Z3, a_d, jerk_d, snap_d,
                           0.5, 100.0, math.radians(45.0), theta3_min)  # fmt: skip
    return out.theta, out.theta_d, out.theta_dd


def test_theta3_exactly_at_its_bound_keeps_the_reference_derivatives():
    """theta_3 = g - p_d''_z is used as it is while theta_3 >= theta3_min, with the reference's
    jerk and snap; only below the bound is it held at theta3_min with zero derivatives."""
    a_d, jerk_d, snap_d = (0.1, -0.2, 7.848), (0.3, 0.1, 0.5), (0.2, -0.1, 0.7)
    bound = GRAVITY_M_S2 - a_d[2]
    theta, theta_d, theta_dd = _theta(a_d, jerk_d, snap_d, bound)
    assert theta == (-0.1, 0.2, bound)
    assert theta_d == (-0.3, -0.1, -0.5) and theta_dd == (-0.2, 0.1, -0.7)
    theta, theta_d, theta_dd = _theta(a_d, jerk_d, snap_d, math.nextafter(bound, math.inf))
    assert theta[2] > bound and theta_d[2] == 0.0 and theta_dd[2] == 0.0


def test_tilt_exactly_at_its_bound_is_not_saturated():
    """The horizontal part is clipped only when |(u1, u2)| > sin(tilt_max) |theta|: with K_p = I
    and R = I, u1 = -e_p,x exactly, so e_p,x = -h_max puts it on the bound (no clip), the next
    float beyond clips."""
    tilt = math.radians(45.0)
    h_max = math.sin(tilt) * math.sqrt(0.0 * 0.0 + 0.0 * 0.0 + GRAVITY_M_S2 * GRAVITY_M_S2)
    for x, clipped in ((h_max, False), (math.nextafter(h_max, math.inf), True)):
        out = position_control(I9, I9, I9, I9, Z3, Z3, (-x, 0.0, 0.0), Z3, Z3, Z3, Z3, Z3, Z3,
                               Z3, 0.5, 100.0, tilt, 1.0)  # fmt: skip
        assert out.tilt_saturated is clipped
        if not clipped:
            assert out.u_t[0] == h_max


def _thrust(e_p, thrust_max_n):
    out = position_control(I9, I9, I9, I9, Z3, Z3, e_p, Z3, Z3, Z3, Z3, Z3, Z3, Z3, 0.5,
                           thrust_max_n, math.radians(45.0), 1.0)  # fmt: skip
    return out.thrust_n, out.thrust_saturated


def test_thrust_exactly_at_a_limit_is_not_saturated():
    """T is clipped (and flagged) only outside [0, T_max]: T = T_max or T = 0 exactly is not a
    clip. Level, K_p = I: u3 = -e_p,z, s = |theta| = g, T = m (g - u3)."""
    T, sat = _thrust((0.0, 0.0, 0.3), 100.0)
    assert not sat
    assert _thrust((0.0, 0.0, 0.3), T) == (T, False)
    assert _thrust((0.0, 0.0, 0.3), math.nextafter(T, 0.0)) == (math.nextafter(T, 0.0), True)
    assert _thrust((0.0, 0.0, -GRAVITY_M_S2), 100.0) == (0.0, False)
    assert _thrust((0.0, 0.0, -math.nextafter(GRAVITY_M_S2, math.inf)), 100.0) == (0.0, True)


# --- types.py: the State validation names the field ------------------------------------------


@pytest.mark.parametrize(
    ("field", "n"),
    [("p_ned", 3), ("v_body", 3), ("q", 4), ("w_body", 3), ("v_dot_body", 3), ("w_dot_body", 3)],
)
def test_state_shape_error_names_the_field(field, n):
    kw = {"p_ned": np.zeros(3), "v_body": np.zeros(3), "q": np.array(HOVER_Q),
          "w_body": np.zeros(3)}  # fmt: skip
    kw[field] = np.zeros(n + 1)
    message = rf"^{field} must have {n} elements, got shape \({n + 1},\)$"
    with pytest.raises(ValueError, match=message):
        State(**kw)


@pytest.mark.parametrize("field", ["p", "v", "a", "jerk", "snap"])
def test_reference_shape_error_names_the_field(field):
    kw = {"p": np.zeros(3), field: np.zeros((2, 2))}
    with pytest.raises(ValueError, match=rf"^{field} must have 3 elements, got shape \(2, 2\)$"):
        Reference(**kw)


def test_state_vectors_are_flat_float_arrays():
    """Integers become floats, and a column or row of the right size is flattened."""
    s = State(p_ned=[1, 2, 3], v_body=[[0], [1], [0]], q=[[0, 0, 0, 1]], w_body=(0, 0, 1),
              v_dot_body=[[1, 2, 3]], w_dot_body=np.array([[0], [0], [2]]))  # fmt: skip
    for name, n in (("p_ned", 3), ("v_body", 3), ("q", 4), ("w_body", 3), ("v_dot_body", 3),
                    ("w_dot_body", 3)):  # fmt: skip
        a = getattr(s, name)
        assert a.dtype == np.float64 and a.shape == (n,), name
    np.testing.assert_array_equal(s.v_body, [0.0, 1.0, 0.0])


# --- vec.py: Shepperd's method at ties between branches, normalisation ------------------------

# Rotations whose largest of (trace, r00, r11, r22) is shared by two of them; each branch gives a
# different sign of q, and the order trace, x, y, z decides (the first of the tied ones wins).
TIES = {
    # trace = r00 = 1 (-90 deg about x): the trace branch, q_w > 0
    "trace=r00": ([[1, 0, 0], [0, 0, 1], [0, -1, 0]], (-R2, 0.0, 0.0, R2)),
    # trace = r11 = 1 (-90 deg about y)
    "trace=r11": ([[0, 0, -1], [0, 1, 0], [1, 0, 0]], (0.0, -R2, 0.0, R2)),
    # trace = r22 = 1 (-90 deg about z)
    "trace=r22": ([[0, 1, 0], [-1, 0, 0], [0, 0, 1]], (0.0, 0.0, -R2, R2)),
    # r00 = r11 = 0 > trace (half-turn about (1, -1, 0)): the x branch, q_x > 0
    "r00=r11": ([[0, -1, 0], [-1, 0, 0], [0, 0, -1]], (R2, -R2, 0.0, 0.0)),
    # r00 = r22 = 0 > trace (half-turn about (1, 0, -1)): the x branch
    "r00=r22": ([[0, 0, -1], [0, -1, 0], [-1, 0, 0]], (R2, 0.0, -R2, 0.0)),
    # r11 = r22 = 0 > trace (half-turn about (0, 1, -1)): the y branch, q_y > 0
    "r11=r22": ([[-1, 0, 0], [0, 0, -1], [0, -1, 0]], (0.0, R2, -R2, 0.0)),
}


@pytest.mark.parametrize("case", list(TIES))
def test_quat_from_rotation_breaks_ties_in_shepperds_order(case):
    M, expected = TIES[case]
    R = tuple(float(x) for row in M for x in row)
    q = vec.quat_from_rotation(R)
    np.testing.assert_allclose(q, expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(vec.rotation_from_quat(q), R, rtol=0, atol=1e-15)


@pytest.mark.parametrize("branch", range(4))
def test_quat_from_rotation_is_unit_for_a_matrix_not_quite_orthonormal(branch):
    """R_d comes from floating-point algebra: the result is normalised, so a matrix scaled by
    1.1 (every quaternion component non-zero, each branch in turn) still gives a unit q."""
    q0 = [(0.2, -0.3, 0.25, 0.9), (0.9, 0.2, -0.3, 0.25), (0.25, 0.9, 0.2, -0.3),
          (-0.3, 0.25, 0.9, 0.2)][branch]  # fmt: skip
    q0 = tuple(np.array(q0) / np.linalg.norm(q0))
    R = tuple(1.1 * x for x in vec.rotation_from_quat(q0))
    q = vec.quat_from_rotation(R)
    assert math.fsum(c * c for c in q) == pytest.approx(1.0, abs=1e-14)
    assert abs(np.dot(q, q0)) > 0.99  # close to the rotation it was scaled from
