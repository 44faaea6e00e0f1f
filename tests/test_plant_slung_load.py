"""Slung load on an elastic cable: take-off from the ground, hanging, momentum, ground friction."""

import dataclasses

import numpy as np
import pytest

from plant_sitl import GRAVITY_M_S2, Perturbations, Quadrotor, load_vehicle_model

VEH = load_vehicle_model()
INSTANT = dataclasses.replace(VEH, motor_time_constant_s=0.0)
CABLE = VEH.slung_load
M_LOAD = 0.05


def test_load_lifts_off_when_the_vehicle_climbs_past_the_cable_length() -> None:
    quad = Quadrotor(VEH, Perturbations(slung_load_kg=M_LOAD))
    tr = quad.truth()
    np.testing.assert_array_equal(tr.load_p_ned, [0, 0, 0])
    quad.set_command(1.1 * VEH.mass_kg * GRAVITY_M_S2, (0, 0, 0))
    lift_altitude = None
    for _ in range(2500):
        quad.advance(0.001)
        tr = quad.truth()
        assert tr.load_p_ned[2] <= 0.0 and tr.p_ned[2] <= 0.0
        if lift_altitude is None and tr.load_p_ned[2] < 0.0:
            lift_altitude = -tr.p_ned[2]
    assert lift_altitude == pytest.approx(CABLE.cable_length_m, abs=0.01)
    assert -tr.load_p_ned[2] > 0.5  # flying with the vehicle
    assert tr.p_ned[2] - tr.load_p_ned[2] == pytest.approx(-CABLE.cable_length_m, abs=0.02)


def test_hanging_load_settles_straight_below_with_static_stretch() -> None:
    thrust_n = (VEH.mass_kg + M_LOAD) * GRAVITY_M_S2
    quad = Quadrotor(
        INSTANT,
        Perturbations(slung_load_kg=M_LOAD),
        p0_ned=(0.0, 0.0, -3.0),
        load_p0_ned=(0.0, 0.0, -1.98),  # 2 cm of extra stretch: a vertical bounce
    )
    quad.set_command(thrust_n, (0, 0, 0))
    quad.advance(3.0)
    tr = quad.truth()
    stretch = M_LOAD * GRAVITY_M_S2 / CABLE.cable_stiffness_n_m
    np.testing.assert_allclose(
        tr.load_p_ned - tr.p_ned, [0, 0, CABLE.cable_length_m + stretch], atol=1e-6
    )
    np.testing.assert_allclose(tr.load_v_ned - tr.v_ned, 0.0, atol=1e-5)
    centre_of_mass_v = (VEH.mass_kg * tr.v_ned + M_LOAD * tr.load_v_ned) / (VEH.mass_kg + M_LOAD)
    np.testing.assert_allclose(centre_of_mass_v, 0.0, atol=1e-12)
    # the accelerometer feels the load's weight through the cable
    np.testing.assert_allclose(
        tr.specific_force_body, [0, 0, -(thrust_n - M_LOAD * GRAVITY_M_S2) / VEH.mass_kg], atol=1e-4
    )


def _system(quad: Quadrotor) -> tuple[np.ndarray, float]:
    tr = quad.truth()
    m = VEH.mass_kg
    momentum = m * tr.v_ned + M_LOAD * tr.load_v_ned
    stretch = max(0.0, np.linalg.norm(tr.load_p_ned - tr.p_ned) - CABLE.cable_length_m)
    energy = 0.5 * (m * tr.v_ned @ tr.v_ned + M_LOAD * tr.load_v_ned @ tr.load_v_ned)
    return momentum, energy + 0.5 * CABLE.cable_stiffness_n_m * stretch**2


def test_free_flight_with_load_conserves_momentum_and_undamped_energy() -> None:
    undamped = dataclasses.replace(
        VEH, slung_load=dataclasses.replace(CABLE, cable_damping_n_s_m=0.0)
    )
    quad = Quadrotor(
        undamped,
        Perturbations(slung_load_kg=M_LOAD),
        p0_ned=(0.0, 0.0, -20.0),
        v0_ned=(1.0, -0.5, 0.2),
        gravity_m_s2=0.0,
        load_p0_ned=(0.3, 0.9, -19.5),
        load_v0_ned=(-2.0, 1.5, 3.0),
    )
    p0, e0 = _system(quad)
    stretched = 0
    for _ in range(40):
        quad.advance(0.05)
        p1, e1 = _system(quad)
        np.testing.assert_allclose(p1, p0, rtol=1e-12, atol=1e-13)
        assert e1 == pytest.approx(e0, rel=1e-3)  # the slack/taut kink costs RK4 its order
        tr = quad.truth()
        stretched += np.linalg.norm(tr.load_p_ned - tr.p_ned) > CABLE.cable_length_m
    assert stretched > 0  # the cable did pull
    np.testing.assert_allclose(quad.truth().w_body, 0.0, atol=1e-15)  # no torque at the CoM


def test_load_slides_to_rest_on_the_ground_by_friction() -> None:
    quad = Quadrotor(
        INSTANT,
        Perturbations(slung_load_kg=M_LOAD),
        p0_ned=(0.0, 0.0, -0.5),  # cable slack
        load_p0_ned=(0.0, 0.0, 0.0),
        load_v0_ned=(1.0, 0.0, 0.0),
    )
    quad.set_command(VEH.mass_kg * GRAVITY_M_S2, (0, 0, 0))
    quad.advance(1.0)
    tr = quad.truth()
    assert tr.load_p_ned[2] == 0.0
    assert abs(tr.load_v_ned[0]) < 1e-3
    mu_g = CABLE.ground_friction * GRAVITY_M_S2
    assert tr.load_p_ned[0] == pytest.approx(1.0**2 / (2 * mu_g), rel=0.05)
    np.testing.assert_allclose(tr.p_ned, [0, 0, -0.5], atol=1e-9)  # the vehicle felt nothing


def test_without_load_ground_the_vehicle_lifts_the_hanging_load_from_the_start() -> None:
    quad = Quadrotor(VEH, Perturbations(slung_load_kg=M_LOAD, load_ground_contact=False))
    stretch = M_LOAD * GRAVITY_M_S2 / CABLE.cable_stiffness_n_m
    np.testing.assert_allclose(quad.truth().load_p_ned, [0, 0, CABLE.cable_length_m + stretch])
    weight_n = VEH.mass_kg * GRAVITY_M_S2
    quad.set_command(1.05 * weight_n, (0, 0, 0))  # lifts the vehicle alone, not with the load
    quad.advance(1.0)
    assert quad.truth().on_ground
    np.testing.assert_allclose(quad.truth().load_v_ned, 0.0, atol=1e-9)
    quad.set_command(1.2 * weight_n, (0, 0, 0))
    quad.advance(1.0)
    tr = quad.truth()
    assert not tr.on_ground and tr.p_ned[2] < -0.1
    np.testing.assert_allclose(tr.load_p_ned[:2], 0.0, atol=1e-12)
    assert tr.load_p_ned[2] - tr.p_ned[2] == pytest.approx(CABLE.cable_length_m, abs=0.01)
