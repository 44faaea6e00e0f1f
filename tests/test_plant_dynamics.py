"""Rigid body (Eqs. 1-4), RK4 accuracy, motors, ground contact, perturbations and drag."""

import dataclasses
import itertools
import math

import numpy as np
import pytest
from scipy.integrate import quad as quad_integral
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from plant_sitl import (
    GRAVITY_M_S2,
    PAPER_MIXER_BIAS_N,
    Perturbations,
    Quadrotor,
    load_vehicle_model,
    mix,
    unmix,
)
from plant_sitl.rotation import rotation_matrix, yaw_from_quat

VEH = load_vehicle_model()
INSTANT = dataclasses.replace(VEH, motor_time_constant_s=0.0)
HOVER_N = VEH.mass_kg * GRAVITY_M_S2
Q_TILTED = (0.1, 0.2, 0.3, 0.9)


def _momentum_energy(quad: Quadrotor) -> tuple[np.ndarray, float]:
    tr = quad.truth()
    J = np.diag(quad.vehicle.inertia_kg_m2)
    return rotation_matrix(tr.q) @ J @ tr.w_body, 0.5 * tr.w_body @ J @ tr.w_body


def _free_body_errors(physics_hz: float) -> tuple[float, float]:
    quad = Quadrotor(
        VEH,
        physics_hz=physics_hz,
        p0_ned=(0.0, 0.0, -5.0),
        w0_body=(2.0, -3.0, 1.5),
        q0=Q_TILTED,
        gravity_m_s2=0.0,
    )
    L0, E0 = _momentum_energy(quad)
    quad.advance(5.0)
    L1, E1 = _momentum_energy(quad)
    return float(np.linalg.norm(L1 - L0) / np.linalg.norm(L0)), abs(E1 - E0) / E0


def test_free_rigid_body_conserves_momentum_and_energy_to_rk4_accuracy() -> None:
    assert len(set(VEH.inertia_kg_m2)) == 3  # asymmetric body
    dL_1k, dE_1k = _free_body_errors(1000.0)
    assert dL_1k < 1e-11
    assert dE_1k < 1e-13
    dL_250, _ = _free_body_errors(250.0)
    dL_500, _ = _free_body_errors(500.0)
    assert dL_250 / dL_500 > 12.0  # fourth order: halving the step divides the error by ~16


def _paper_body_form(t, x, m, J, thrust_n, torque_nm, g):
    """Eqs. 1-4 literally: body velocity, quaternion kinematics with Omega(w)."""
    v, q, w = x[3:6], x[6:10], x[10:13]
    R = Rotation.from_quat(q).as_matrix()
    wx, wy, wz = w
    Omega = np.array(
        [[0, wz, -wy, wx], [-wz, 0, wx, wy], [wy, -wx, 0, wz], [-wx, -wy, -wz, 0]], dtype=float
    )
    e3 = np.array([0.0, 0.0, 1.0])
    p_dot = R @ v
    v_dot = -np.cross(w, v) - thrust_n / m * e3 + R.T @ (g * e3)
    q_dot = 0.5 * Omega @ q
    w_dot = np.linalg.solve(J, -np.cross(w, J @ w) + torque_nm)
    return np.concatenate([p_dot, v_dot, q_dot, w_dot])


def test_matches_eqs_1_to_4_in_body_form() -> None:
    thrust_n, torque_nm = 1.1 * HOVER_N, np.array([0.004, -0.003, 0.002])
    quad = Quadrotor(INSTANT, p0_ned=(1.0, 2.0, -3.0), v0_ned=(0.5, -0.2, 0.1), q0=Q_TILTED)
    quad.set_command(thrust_n, torque_nm)
    tr = quad.truth()
    x0 = np.concatenate([tr.p_ned, tr.v_body, tr.q, tr.w_body])
    args = (VEH.mass_kg, VEH.J, thrust_n, torque_nm, GRAVITY_M_S2)
    ref = solve_ivp(_paper_body_form, (0, 1.0), x0, args=args, rtol=1e-12, atol=1e-12).y[:, -1]
    quad.advance(1.0)
    tr = quad.truth()
    np.testing.assert_allclose(tr.p_ned, ref[0:3], atol=1e-8)
    np.testing.assert_allclose(tr.v_body, ref[3:6], atol=1e-8)
    np.testing.assert_allclose(tr.q, ref[6:10] / np.linalg.norm(ref[6:10]), atol=1e-8)
    np.testing.assert_allclose(tr.w_body, ref[10:13], atol=1e-8)
    f = _paper_body_form(0, ref, *args)
    np.testing.assert_allclose(tr.v_dot_body, f[3:6], atol=1e-7)
    np.testing.assert_allclose(tr.w_dot_body, f[10:13], atol=1e-7)
    np.testing.assert_allclose(tr.specific_force_body, [0, 0, -thrust_n / VEH.mass_kg], atol=1e-12)
    np.testing.assert_allclose(tr.v_ned, rotation_matrix(tr.q) @ tr.v_body, atol=1e-12)


def test_rests_on_the_ground_until_thrust_exceeds_weight() -> None:
    quad = Quadrotor(VEH, yaw0_rad=0.4)
    tr = quad.truth()
    assert tr.on_ground
    np.testing.assert_allclose(tr.specific_force_body, [0, 0, -GRAVITY_M_S2], atol=1e-12)
    quad.set_command(0.98 * HOVER_N, (0.05, -0.05, 0.01))  # torques do not tip it over
    quad.advance(1.0)
    tr = quad.truth()
    assert tr.on_ground
    np.testing.assert_array_equal(tr.p_ned, [0, 0, 0])
    np.testing.assert_array_equal(tr.w_body, [0, 0, 0])
    assert yaw_from_quat(tr.q) == pytest.approx(0.4)
    quad.set_command(0.98 * HOVER_N, (0, 0, 0))  # let the motors forget the torque
    quad.advance(0.5)
    quad.set_command(1.05 * HOVER_N, (0, 0, 0))
    quad.advance(1.0)
    tr = quad.truth()
    assert not tr.on_ground
    # thrust lags from 0.98 to 1.05 m g: T / (m g) = 1.05 - 0.07 exp(-t / tau), up from t0
    tau = VEH.motor_time_constant_s
    t0 = tau * math.log(0.07 / 0.05)
    climb = quad_integral(lambda s: (1 - s) * (0.05 - 0.07 * math.exp(-s / tau)), t0, 1.0)[0]
    assert tr.p_ned[2] == pytest.approx(-GRAVITY_M_S2 * climb, rel=1e-3)
    np.testing.assert_allclose(tr.p_ned[:2], 0.0, atol=1e-12)


def test_lands_without_sinking_level_and_keeping_yaw() -> None:
    quad = Quadrotor(VEH, p0_ned=(0.0, 0.0, -0.5), yaw0_rad=1.0)
    quad.set_command(0.0, (0.002, 0.0, 0.0005))  # falls while rolling and yawing
    z_max, landed_at, previous = -1.0, None, quad.truth()
    for i in range(1000):
        quad.advance(0.001)
        tr = quad.truth()
        z_max = max(z_max, tr.p_ned[2])
        if tr.on_ground and landed_at is None:
            landed_at = i
            yaw_before = yaw_from_quat(previous.q)
        previous = tr
    assert landed_at is not None and landed_at < 400  # sqrt(2 * 0.5 / g) = 0.32 s
    assert z_max == 0.0
    tr = quad.truth()
    assert tr.on_ground
    np.testing.assert_array_equal(tr.v_ned, [0, 0, 0])
    np.testing.assert_array_equal(tr.w_body, [0, 0, 0])
    assert abs(tr.q[0]) < 1e-15 and abs(tr.q[1]) < 1e-15
    assert yaw_from_quat(tr.q) == pytest.approx(yaw_before, abs=1e-3)
    assert yaw_from_quat(tr.q) != pytest.approx(1.0, abs=1e-3)


def test_motor_first_order_lag_is_exact() -> None:
    quad = Quadrotor(VEH, p0_ned=(0, 0, -10.0), gravity_m_s2=0.0)
    quad.set_motor_targets([1.0, 2.0, 0.5, 0.0])
    tau = VEH.motor_time_constant_s
    quad.advance(tau)
    np.testing.assert_allclose(
        quad.truth().motor_thrust_n, np.array([1.0, 2.0, 0.5, 0.0]) * (1 - math.exp(-1)), rtol=1e-9
    )
    quad.advance(20 * tau)
    np.testing.assert_allclose(quad.truth().motor_thrust_n, [1.0, 2.0, 0.5, 0.0], rtol=1e-8)


def test_instant_motors_without_lag() -> None:
    quad = Quadrotor(INSTANT, p0_ned=(0, 0, -10.0))
    quad.set_motor_targets([1.0, 1.0, 1.0, 1.0])
    quad.advance(0.001)
    np.testing.assert_array_equal(quad.truth().motor_thrust_n, [1.0, 1.0, 1.0, 1.0])


def test_motor_limits_clip_each_motor() -> None:
    quad = Quadrotor(INSTANT, p0_ned=(0, 0, -10.0))
    quad.set_command(2 * VEH.thrust_max_n, (0, 0, 0))
    np.testing.assert_array_equal(quad.motor_targets_n, [VEH.motor_thrust_max_n] * 4)
    quad.set_command(HOVER_N, (1.0, 0.0, 0.0))  # far beyond the roll authority
    np.testing.assert_array_equal(quad.motor_targets_n, [3.0, 0.0, 0.0, 3.0])
    quad.set_motor_targets([-1.0, 4.0, 1.0, 0.0])
    np.testing.assert_array_equal(quad.motor_targets_n, [0.0, 3.0, 1.0, 0.0])


def test_mixer_bias_adds_to_allocation() -> None:
    pert = Perturbations(mixer_bias_n=PAPER_MIXER_BIAS_N)
    quad = Quadrotor(INSTANT, pert, p0_ned=(0, 0, -10.0))
    quad.set_command(HOVER_N, (0.0, 0.0, 0.0))
    quad.advance(0.001)
    tr = quad.truth()
    motors = unmix(HOVER_N, [0, 0, 0], VEH.arm_length_m, VEH.c_d_m) + np.array(PAPER_MIXER_BIAS_N)
    np.testing.assert_allclose(tr.motor_thrust_n, motors, atol=1e-12)
    _, tau_bias = mix(PAPER_MIXER_BIAS_N, VEH.arm_length_m, VEH.c_d_m)
    assert np.all(np.abs(tau_bias) > 0)
    np.testing.assert_allclose(
        tr.w_dot_body, tau_bias / np.array(VEH.inertia_kg_m2), rtol=1e-3, atol=1e-9
    )
    nominal = Quadrotor(INSTANT, p0_ned=(0, 0, -10.0))
    nominal.set_command(HOVER_N, (0.0, 0.0, 0.0))
    nominal.advance(0.001)
    np.testing.assert_allclose(nominal.truth().w_dot_body, 0.0, atol=1e-12)


@pytest.mark.parametrize("scale", [0.7, 1.3])
def test_inertia_and_mass_scales(scale: float) -> None:
    quad = Quadrotor(
        INSTANT, Perturbations(inertia_scale=scale, mass_scale=scale), p0_ned=(0, 0, -10.0)
    )
    torque = np.array([0.01, -0.02, 0.003])
    quad.set_command(HOVER_N, torque)
    quad.advance(0.001)
    tr = quad.truth()
    J = scale * np.array(VEH.inertia_kg_m2)
    w = tr.w_body
    gyroscopic = np.cross(w, J * w)
    np.testing.assert_allclose(tr.w_dot_body, (torque - gyroscopic) / J, rtol=1e-12)
    np.testing.assert_allclose(tr.w_dot_body, torque / J, rtol=1e-3)
    np.testing.assert_allclose(
        tr.specific_force_body, [0, 0, -HOVER_N / (scale * VEH.mass_kg)], rtol=1e-12, atol=1e-15
    )


def test_drag_opposes_body_velocity() -> None:
    start = dict(p0_ned=(0, 0, -10.0), v0_ned=(2.0, -1.0, 0.5), q0=Q_TILTED, gravity_m_s2=0.0)
    quad = Quadrotor(VEH, Perturbations(drag=True), **start)
    tr = quad.truth()
    d, c = np.array(VEH.drag.rotor_linear_n_s_m), np.array(VEH.drag.body_quadratic_n_s2_m2)
    v = tr.v_body
    expected = -(d * v + c * np.linalg.norm(v) * v) / VEH.mass_kg
    np.testing.assert_allclose(tr.specific_force_body, expected, rtol=1e-12)
    np.testing.assert_allclose(tr.v_dot_body, expected, rtol=1e-12)  # w = 0
    assert np.all(tr.v_dot_body * v <= 0)
    speeds = []
    for _ in range(5):
        quad.advance(0.5)
        speeds.append(np.linalg.norm(quad.truth().v_ned))
    assert all(b < a for a, b in itertools.pairwise(speeds))
    still = Quadrotor(VEH, **start)
    still.advance(2.5)
    np.testing.assert_allclose(still.truth().v_ned, [2.0, -1.0, 0.5], atol=1e-12)


def test_wind_pushes_through_the_drag_model_on_the_air_relative_velocity() -> None:
    """At rest in a 3 m/s wind from the west (blowing east): the drag of a -3 m/s air speed."""
    wind = (0.0, 3.0, 0.0)
    quad = Quadrotor(VEH, Perturbations(wind_ned_m_s=wind), p0_ned=(0, 0, -10.0), gravity_m_s2=0.0)
    tr = quad.truth()
    d, c = np.array(VEH.drag.rotor_linear_n_s_m), np.array(VEH.drag.body_quadratic_n_s2_m2)
    rel = -np.array(wind)  # the vehicle's velocity through the air, body = NED (level, yaw 0)
    expected = -(d * rel + c * np.linalg.norm(rel) * rel) / VEH.mass_kg
    np.testing.assert_allclose(tr.v_dot_body, expected, rtol=1e-12)
    assert expected[1] > 0.0
    quad.advance(30.0)  # it drifts until it moves with the air
    np.testing.assert_allclose(quad.truth().v_ned, wind, atol=0.05)


def test_a_gust_rises_and_falls_as_one_minus_cosine() -> None:
    p = Perturbations(wind_ned_m_s=(1.0, 0.0, 0.0), gust_ned_m_s=(0.0, 2.0, 0.0),
                      gust_start_s=5.0, gust_duration_s=2.0)  # fmt: skip
    assert p.windy and not Perturbations().windy
    assert p.wind_at(4.9) == (1.0, 0.0, 0.0) and p.wind_at(7.1) == (1.0, 0.0, 0.0)
    assert p.wind_at(6.0) == pytest.approx((1.0, 2.0, 0.0))  # the peak, half-way
    assert p.wind_at(5.5) == pytest.approx((1.0, 1.0, 0.0))  # (1 - cos(pi/2)) / 2 of it


def test_a_thrust_loss_takes_its_share_from_its_start() -> None:
    p = Perturbations(thrust_loss=0.2, thrust_loss_start_s=0.5)
    quad = Quadrotor(INSTANT, p, p0_ned=(0, 0, -10.0))
    quad.set_command(HOVER_N, (0.0, 0.0, 0.0))
    quad.advance(0.2)
    assert quad.truth().v_dot_body[2] == pytest.approx(0.0, abs=1e-9)  # hovering
    quad.advance(0.5)
    assert quad.truth().v_dot_body[2] == pytest.approx(0.2 * GRAVITY_M_S2, rel=1e-9)  # sinking


def test_a_centre_of_mass_offset_turns_the_body_with_the_thrust() -> None:
    """The CoM 1 cm ahead of the rotors and 0.5 cm to the right: thrust T pitches the nose
    down by T x 0.01 and rolls left by T x 0.005 (FRD)."""
    offset = (0.01, 0.005)
    quad = Quadrotor(INSTANT, Perturbations(com_offset_m=offset), p0_ned=(0, 0, -10.0))
    quad.set_command(HOVER_N, (0.0, 0.0, 0.0))
    quad.advance(0.001)
    jx, jy, _ = VEH.inertia_kg_m2
    w_dot = quad.truth().w_dot_body
    assert w_dot[0] == pytest.approx(HOVER_N * 0.005 / jx, rel=1e-6)
    assert w_dot[1] == pytest.approx(-HOVER_N * 0.01 / jy, rel=1e-6)


def test_motor_lag_and_cable_length_scale_the_vehicle_files() -> None:
    slow = Quadrotor(VEH, Perturbations(motor_lag_scale=2.0), p0_ned=(0, 0, -10.0),
                     gravity_m_s2=0.0)  # fmt: skip
    slow.set_motor_targets([1.0, 1.0, 1.0, 1.0])
    slow.advance(2.0 * VEH.motor_time_constant_s)
    np.testing.assert_allclose(slow.truth().motor_thrust_n, 1.0 - math.exp(-1), rtol=1e-9)
    short = Perturbations(slung_load_kg=0.05, cable_length_scale=0.5, load_ground_contact=False)
    hang = Quadrotor(VEH, short, p0_ned=(0, 0, -10.0))
    below = hang.truth().load_p_ned[2] - hang.truth().p_ned[2]
    assert below == pytest.approx(0.5 * VEH.slung_load.cable_length_m, abs=0.01)


def test_advance_moves_whole_steps_without_drift() -> None:
    quad = Quadrotor(VEH)
    for _ in range(10):
        quad.advance(0.0004)
    assert quad.t_s == pytest.approx(0.004)
    quad.advance(0.0101)
    assert quad.t_s == pytest.approx(0.014)
    for _ in range(1000):
        quad.advance(0.01)
    assert quad.t_s == pytest.approx(10.014, abs=1e-9)
    with pytest.raises(ValueError, match="duration_s"):
        quad.advance(-0.01)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(p0_ned=(0, 0, 0.1)), "below the ground"),
        (dict(v0_ned=(1.0, 0, 0)), "starts at rest"),
        (dict(q0=Q_TILTED), "is level"),
        (dict(physics_hz=0.0), "physics_hz"),
        (dict(p0_ned=(0, float("nan"), -1)), "p0_ned"),
        (dict(perturbations=Perturbations(slung_load_kg=1e-5)), "too light"),
    ],
)
def test_bad_start_is_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Quadrotor(VEH, **kwargs)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(inertia_scale=0.0), "inertia_scale"),
        (dict(mass_scale=float("nan")), "mass_scale"),
        (dict(slung_load_kg=-0.1), "slung_load_kg"),
        (dict(mixer_bias_n=(0.1, 0.0)), "mixer_bias_n"),
        (dict(drag="yes"), "drag"),
        (dict(load_ground_contact=1), "load_ground_contact"),
        (dict(wind_ned_m_s=(1.0, math.inf, 0.0)), "wind_ned_m_s"),
        (dict(gust_duration_s=0.0), "gust_duration_s"),
        (dict(thrust_loss=1.0), "thrust_loss"),
        (dict(thrust_loss_start_s=-1.0), "thrust_loss_start_s"),
        (dict(com_offset_m=(0.01,)), "com_offset_m"),
        (dict(motor_lag_scale=-1.0), "motor_lag_scale"),
        (dict(cable_length_scale=0.0), "cable_length_scale"),
    ],
)
def test_bad_perturbations_are_refused(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        Perturbations(**kwargs)


def test_bad_command_is_refused() -> None:
    quad = Quadrotor(VEH)
    with pytest.raises(ValueError, match="thrust_n"):
        quad.set_command(float("nan"), (0, 0, 0))
    with pytest.raises(ValueError, match="torque_nm"):
        quad.set_command(1.0, (0, 0))
    with pytest.raises(ValueError, match="motor_thrust_n"):
        quad.set_motor_targets([1.0, 1.0, float("inf"), 1.0])


@pytest.mark.parametrize(
    ("torque_nm", "axis", "direction_ned"),
    [
        ((0.002, 0.0, 0.0), 0, (0.0, 1.0)),  # roll right: drifts east
        ((0.0, 0.002, 0.0), 1, (-1.0, 0.0)),  # nose up: drifts south
    ],
)
def test_frd_torque_signs(torque_nm, axis: int, direction_ned) -> None:
    quad = Quadrotor(VEH, p0_ned=(0, 0, -10.0))
    quad.set_command(HOVER_N, torque_nm)
    quad.advance(0.05)
    quad.set_command(HOVER_N, (0, 0, 0))
    quad.advance(0.5)
    tr = quad.truth()
    assert tr.w_body[axis] > 0
    angles = Rotation.from_quat(tr.q).as_euler("ZYX")  # yaw, pitch, roll
    assert (angles[2] if axis == 0 else angles[1]) > 0
    horizontal = tr.v_ned[:2] / np.linalg.norm(tr.v_ned[:2])
    np.testing.assert_allclose(horizontal, direction_ned, atol=1e-3)


def _truth_reference(quad: Quadrotor):
    """truth()'s derived fields the slow way: R(q) as a matrix, np.cross (the first version)."""
    s = quad._state
    k = quad._derivative_now()
    R = rotation_matrix(np.array(s[6:10]))
    v_body = R.T @ np.array(s[3:6])
    a_ned = np.array(k[3:6])
    v_dot_body = R.T @ a_ned - np.cross(np.array(s[10:13]), v_body)
    specific = R.T @ (a_ned - np.array([0.0, 0.0, quad._g]))
    return v_body, v_dot_body, specific, np.array(k[10:13])


@pytest.mark.parametrize(
    "perturbations", [Perturbations(), Perturbations(drag=True, slung_load_kg=0.05)]
)
def test_truth_matches_the_matrix_form(perturbations: Perturbations) -> None:
    quad = Quadrotor(
        VEH, perturbations, p0_ned=(0.0, 0.0, -3.0), q0=Q_TILTED,
        v0_ned=(1.0, -2.0, 0.5), w0_body=(0.4, -0.7, 1.1),
    )  # fmt: skip
    quad.set_command(1.2 * HOVER_N, (0.002, -0.001, 0.0005))
    for _ in range(5):
        quad.advance(0.013)
        tr = quad.truth()
        v_body, v_dot_body, specific, w_dot = _truth_reference(quad)
        np.testing.assert_allclose(tr.v_body, v_body, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(tr.v_dot_body, v_dot_body, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(tr.specific_force_body, specific, rtol=0.0, atol=1e-12)
        np.testing.assert_array_equal(tr.w_dot_body, w_dot)


# Recorded with the first (unoptimised) implementation of the step and truth(): on_ground, p_ned,
# v_ned, q, w_body, v_dot_body, w_dot_body, specific_force_body (, load_p_ned, load_v_ned) after
# steps 151, 300 and 400 of _recorded_flight.
# fmt: off
_RECORDED_NOMINAL = [
    [
      0.0, -1.5152268198164394, 0.4005349004377004, -3.202293003139573,
      -2.4138758759721024, 0.783772951423644, -1.621087883327682, 0.08879356273126653,
      0.08306505012196311, 0.18671413748708293, 0.9748608780375685, 0.09846491228783234,
      -0.3291293017593646, 0.17266968146339814, -1.7607199268635547, 2.0850622058667607,
      4.074611615551913, 0.7367885265484131, -0.2203363110071389, 0.18934001705851228,
      -1.2871503851769018e-16, -9.863248052566048e-17, -5.886000000000002,
    ],
    [
      0.0, -6.225480758703345, 3.2632469117023906, -0.9142817546621308,
      -4.260852178960558, 3.1500846381244854, 4.8028729579479075, 0.18503274305879158,
      0.13355568270719903, 0.4026763451930485, 0.8864409312721983, 0.20188291527477945,
      0.21919295146036566, 0.3737743231542052, 1.2636824238076914, 4.947909479265684,
      1.3591048648236528, 0.4512038352833379, -0.8532317668597706, 0.02790666811958277,
      6.256145808985596e-17, 1.3948982596835324e-16, -5.886,
    ],
    [
      0.0, -6.941780981647637, 3.986988051243673, -0.6310281109306347,
      0.8410232683358182, 0.2976630195747418, -1.5174531622044491, -0.02543667531946818,
      -0.11350559510226388, 0.4442069218572348, 0.8883409626957959, -0.22022103177621644,
      -0.15808743756753635, -0.06458166602950785, 1.5074229896037548, -1.0330519115474037,
      -2.355686528935229, 0.6404486285319269, 0.8580420451554941, -0.14213140367062432,
      5.212809614969182e-17, 3.3568620966481485e-16, -11.772000000000002,
    ],
]
_RECORDED_PERTURBED = [
    [
      0.0, 1.063640294027074, 3.481532242394586, -0.01046071048886783,
      0.29279730326000886, 1.026685321591713, -0.06007657427466071, -0.0024503266480664166,
      0.0071759943681361255, 0.4886152928388517, -0.8724663870935943, 0.291112476920723,
      -0.25729487981169397, 0.012437240963875109, 0.26879217385131343, -0.08888149708138408,
      3.335040274818685, 3.7871565747805738, -3.2097990730151027, 0.1619005816810097,
      0.17553361222399988, -0.19067147252223687, -6.431228126302759, 1.3375478732570996,
      4.399433677120512, 0.0, -0.045176298152966116, -0.913148846011183,
      0.0,
    ],
    [
      1.0, 1.0932679910612668, 3.581790710146334, 0.0,
      0.0, 0.0, 0.0, 0.0,
      0.0, 0.4883843149953312, -0.8726286500376556, 0.0,
      0.0, 0.0, 0.0, 0.0,
      0.0, 0.0, 0.0, 0.0,
      0.0, 0.0, -9.81, 1.3333249678837729,
      4.314076059827197, 0.0, -2.626849305409698e-59, -5.309652428267097e-58,
      0.0,
    ],
    [
      0.0, 2.8555396397852864, 3.100245151100481, -0.16220727145852948,
      5.234236446029819, -1.3411626414600433, 2.9628418818043953, -0.18228024663810236,
      0.8970834703978993, 0.1752977947749976, -0.3623338818982254, 3.1534121802838424,
      -3.2117406068302436, 0.09879551846914847, -11.665142322171299, -13.032491849137443,
      -8.077515168126531, 4.038093339601466, -2.1022919324645697, 0.28823386112273874,
      1.8938562057363664, 1.3431810970675329, -8.008991458455288, 1.882650575568158,
      3.3097760543669588, -0.019697503804016542, 4.157229605433342, -4.688273442125468,
      0.5555936576779957,
    ],
]
# fmt: on


def _recorded_flight(perturbations: Perturbations) -> list[list[float]]:
    """Take-off, climb, sink (a landing with the load), take-off again under a varying torque."""
    quad = Quadrotor(VEH, perturbations, p0_ned=(0.0, 0.0, 0.0), yaw0_rad=0.3)
    out = []
    for i in range(400):
        t = i * 0.01
        scale = 1.4 if i < 100 else 0.6 if i < 300 else 1.2
        thrust = HOVER_N * scale + 0.5 * perturbations.slung_load_kg * GRAVITY_M_S2
        torque = (0.002 * math.sin(5 * t), 0.003 * math.cos(3 * t), 0.001 * math.sin(t))
        quad.set_command(thrust, torque)
        quad.advance(0.01)
        if i in (150, 299, 399):
            tr = quad.truth()
            load = [] if tr.load_p_ned is None else [*tr.load_p_ned, *tr.load_v_ned]
            out.append(
                [float(tr.on_ground), *tr.p_ned, *tr.v_ned, *tr.q, *tr.w_body, *tr.v_dot_body,
                 *tr.w_dot_body, *tr.specific_force_body, *load]
            )  # fmt: skip
    return out


@pytest.mark.parametrize(
    ("perturbations", "recorded"),
    [
        (Perturbations(), _RECORDED_NOMINAL),
        (
            Perturbations(
                drag=True, slung_load_kg=0.05, inertia_scale=1.3, mixer_bias_n=PAPER_MIXER_BIAS_N
            ),
            _RECORDED_PERTURBED,
        ),
    ],
)
def test_flight_matches_the_recorded_one(perturbations: Perturbations, recorded) -> None:
    """Speed-ups of the integrator must not change the trajectory beyond rounding."""
    flown = _recorded_flight(perturbations)
    assert [row[0] for row in flown] == [row[0] for row in recorded]
    np.testing.assert_allclose(np.array(flown), np.array(recorded), rtol=1e-12, atol=1e-12)
