"""PX4's cascade (``quadlink.cascade``): its pole placement, quaternion steps, bounds and
anti-windup, each checked against what it says it does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadlink.cascade import (
    AttitudeControl,
    CascadeGains,
    PositionControl,
    RateControl,
    attitude_of_thrust,
    cascade_pi_gains,
    q_between,
    q_conjugate,
    q_multiply,
    rotation_of,
)

M, G, T_MAX = 0.5, 9.81, 12.0
LEVEL = np.array([0.0, 0.0, 0.0, 1.0])


def _unit(rng, n):
    v = rng.normal(size=n)
    return v / np.linalg.norm(v)


def _yaw_q(yaw):
    return np.array([0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)])


@pytest.mark.parametrize(("omega", "zeta", "pole"), [(3.0, 0.9, 0.5), (15.0, 0.8, 2.5),
                                                     (1.0, 0.7, 0.1)])  # fmt: skip
def test_pi_gains_place_the_roots_they_say(omega, zeta, pole):
    k_p, k_v, k_i = cascade_pi_gains(omega, zeta, pole)
    roots = np.sort_complex(np.roots([1.0, k_v, k_v * k_p + k_i, k_i * k_p]))
    want = np.sort_complex(np.roots(np.polymul([1.0, 2 * zeta * omega, omega**2], [1.0, pole])))
    assert np.allclose(roots, want, atol=1e-6)


def test_pi_gains_refuse_a_pole_they_cannot_place():
    with pytest.raises(ValueError, match="slower integrator pole"):
        cascade_pi_gains(3.0, 0.9, 1.0)
    with pytest.raises(ValueError, match="positive"):
        cascade_pi_gains(3.0, -0.9, 0.5)


def test_gains_refuse_what_no_loop_can_fly():
    with pytest.raises(ValueError, match="yaw_weight"):
        CascadeGains(yaw_weight=1.5)
    with pytest.raises(ValueError, match="rate_p_per_s"):
        CascadeGains(rate_p_per_s=(1.0, math.nan, 1.0))
    with pytest.raises(ValueError, match="tilt_max_rad"):
        CascadeGains(tilt_max_rad=2.0)


@pytest.mark.parametrize("seed", range(4))
def test_quaternion_product_composes_rotations(seed):
    rng = np.random.default_rng(seed)
    a, b = _unit(rng, 4), _unit(rng, 4)
    assert np.allclose(rotation_of(q_multiply(a, b)), rotation_of(a) @ rotation_of(b))
    assert np.allclose(q_multiply(a, q_conjugate(a)), LEVEL)


@pytest.mark.parametrize("seed", range(4))
def test_q_between_takes_one_vector_to_the_other(seed):
    rng = np.random.default_rng(seed)
    u, v = _unit(rng, 3), _unit(rng, 3)
    assert np.allclose(rotation_of(q_between(u, v)) @ u, v)
    assert np.allclose(rotation_of(q_between(u, -u)) @ u, -u)  # opposite: a half turn


@pytest.mark.parametrize("yaw", [0.0, 0.8, -2.5, math.pi])
def test_attitude_of_thrust_points_the_thrust_and_keeps_the_heading(yaw):
    f = np.array([1.5, -0.7, -M * G])
    R = rotation_of(attitude_of_thrust(f, yaw))
    assert np.allclose(R[:, 2], -f / np.linalg.norm(f))
    heading = math.atan2(R[1, 0], R[0, 0])
    assert abs(math.remainder(heading - yaw, 2 * math.pi)) < 0.05


def test_attitude_on_its_setpoint_asks_no_rate_and_a_heading_rate_goes_about_down():
    att = AttitudeControl(CascadeGains())
    q = attitude_of_thrust(np.array([0.5, 0.2, -M * G]), 0.4)
    assert np.allclose(att.rate_setpoint(q, q), 0.0, atol=1e-12)
    w = att.rate_setpoint(q, q, 0.3)
    assert np.allclose(rotation_of(q) @ w, [0.0, 0.0, 0.3])  # NED down, 0.3 rad/s


def test_attitude_tilts_at_the_full_gain_and_turns_at_the_weighted_one():
    g = CascadeGains(att_p_per_s=(6.0, 6.0, 6.0), yaw_weight=0.25)
    att = AttitudeControl(g)
    w = att.rate_setpoint(LEVEL, _yaw_q(0.02))  # a small heading error alone
    assert np.allclose(w[:2], 0.0, atol=1e-12)
    assert w[2] == pytest.approx(6.0 * 0.25 * 0.02, rel=1e-3)
    roll = np.array([math.sin(0.01), 0.0, 0.0, math.cos(0.01)])  # 0.02 rad of roll
    w = att.rate_setpoint(LEVEL, q_multiply(roll, _yaw_q(0.02)))
    assert w[0] == pytest.approx(6.0 * 0.02, rel=1e-2)  # the tilt at the full gain
    assert abs(w[2]) == pytest.approx(6.0 * 0.25 * 0.02, rel=5e-2)


def test_attitude_rate_setpoint_is_bounded():
    g = CascadeGains(rate_max_rad_s=(1.0, 2.0, 0.5))
    w = AttitudeControl(g).rate_setpoint(LEVEL, np.array([0.6, 0.6, 0.5, 0.2]))
    assert np.all(np.abs(w) <= np.array([1.0, 2.0, 0.5]) + 1e-12)


def test_hover_on_the_setpoint_asks_for_the_weight():
    pos = PositionControl(CascadeGains(), M, T_MAX)
    p = np.array([0.0, 0.0, -1.0])
    f = pos.update(0.01, p, np.zeros(3), np.zeros(3), p, np.zeros(3))
    assert np.allclose(f, [0.0, 0.0, -M * G])


def test_nan_position_is_not_held_and_nan_velocity_is_no_feed_forward():
    g = CascadeGains()
    pos = PositionControl(g, M, T_MAX)
    v_sp = pos.velocity_setpoint(np.array([1.0, math.nan, math.nan]),
                                 np.array([math.nan, 0.5, 0.2]), np.zeros(3))  # fmt: skip
    assert np.allclose(v_sp, [g.pos_p_per_s[0] * 1.0, 0.5, 0.2])


def test_the_climb_comes_first_and_the_tilt_is_bounded():
    g = CascadeGains(tilt_max_rad=math.radians(30.0))
    pos = PositionControl(g, M, T_MAX)
    far = np.array([100.0, 0.0, -1.0])
    f = pos.update(0.01, far, np.zeros(3), np.array([50.0, 0.0, 0.0]), np.zeros(3), np.zeros(3))
    tilt = math.atan2(math.hypot(f[0], f[1]), -f[2])
    assert tilt == pytest.approx(math.radians(30.0))
    up = pos.update(0.01, np.array([0, 0, -100.0]), np.zeros(3), np.array([0, 0, -80.0]),
                    np.zeros(3), np.zeros(3))  # fmt: skip
    assert -up[2] == pytest.approx(T_MAX) and np.linalg.norm(up) <= T_MAX + 1e-9


def _point_mass(pos: PositionControl, disturbance_m_s2, seconds: float, dt=0.01):
    """A point mass under the loop's thrust vector and a constant extra acceleration."""
    p, v = np.zeros(3), np.zeros(3)
    sp = np.array([0.0, 0.0, 0.0])
    for _ in range(round(seconds / dt)):
        f = pos.update(dt, sp, np.zeros(3), np.zeros(3), p, v)
        a = f / pos.mass_kg + np.array([0.0, 0.0, G]) + disturbance_m_s2
        v = v + a * dt
        p = p + v * dt
    return p


def test_the_velocity_integral_takes_up_a_steady_push():
    g = CascadeGains.from_poles(3.0, 0.9, 0.5, 15.0, 0.8, 2.5)
    push = np.array([0.8, -0.5, 1.0])  # a wind and a load, m/s^2
    p = _point_mass(PositionControl(g, M, T_MAX), push, 20.0)
    assert np.linalg.norm(p) < 2e-3  # held within 2 mm (P alone: |push| / (k_p k_v) ~ 0.16 m)
    without = CascadeGains(pos_p_per_s=g.pos_p_per_s, vel_p_per_s=g.vel_p_per_s,
                           vel_i_per_s2=(0.0,) * 3)  # fmt: skip
    assert np.linalg.norm(_point_mass(PositionControl(without, M, T_MAX), push, 20.0)) > 0.1


def test_the_velocity_integral_does_not_wind_up_against_a_bound():
    g = CascadeGains.from_poles(3.0, 0.9, 0.5, 15.0, 0.8, 2.5, tilt_max_rad=math.radians(20))
    pos = PositionControl(g, M, T_MAX)
    far = np.array([50.0, 0.0, 0.0])
    for _ in range(3000):  # 30 s held at the tilt bound, going nowhere
        pos.update(0.01, far, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    assert pos.v_int_m_s2[0] == 0.0  # cut from the first step: never grown (else 9.81)
    near = np.array([0.05, 0.0, 0.0])  # within reach: the bound lets go, the integral works
    pos.update(0.01, near, np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    assert pos.v_int_m_s2[0] > 0.0


def test_rate_loop_torque_bound_freezes_its_integral_on_that_axis():
    g = CascadeGains(rate_p_per_s=(20.0,) * 3, rate_i_per_s2=(40.0,) * 3)
    J = np.array([2e-3, 2e-3, 4e-3])
    rates = RateControl(g, J, np.array([0.01, 1.0, 1.0]))
    for _ in range(100):
        torque, sat = rates.update(0.01, np.array([5.0, 0.1, 0.0]), np.zeros(3))
    assert sat and torque[0] == pytest.approx(0.01)
    assert rates.w_int_rad_s2[0] == pytest.approx(0.0)  # roll: at its bound, not integrated
    assert rates.w_int_rad_s2[1] == pytest.approx(40.0 * 0.1 * 1.0)  # pitch: 1 s of 0.1 rad/s


def test_rate_loop_is_j_times_the_pid_and_the_d_term_opposes_acceleration():
    g = CascadeGains(rate_p_per_s=(10.0,) * 3, rate_i_per_s2=(0.0,) * 3, rate_d=(0.5,) * 3)
    J = np.array([2e-3, 3e-3, 4e-3])
    rates = RateControl(g, J, np.ones(3))
    torque, sat = rates.update(0.01, np.array([0.1, 0.2, 0.3]), np.zeros(3), np.zeros(3))
    assert np.allclose(torque, J * 10.0 * np.array([0.1, 0.2, 0.3])) and not sat
    torque_d, _ = rates.update(0.01, np.zeros(3), np.zeros(3), np.array([1.0, 0.0, 0.0]))
    assert torque_d[0] == pytest.approx(-J[0] * 0.5)
