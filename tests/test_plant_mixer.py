"""Eq. 64 mixer, its inverse and the MAVLink normalisation figures."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plant_sitl import load_vehicle_model, mix, mixer_matrix, unmix
from plant_sitl.mixer import allocate_px4

VEH = load_vehicle_model()
L, CD = VEH.arm_length_m, VEH.c_d_m

finite = st.floats(-50.0, 50.0, allow_nan=False)


def test_matrix_is_eq_64() -> None:
    l, c = L, CD
    expected = [[1, 1, 1, 1], [l, -l, -l, l], [-l, -l, l, l], [c, -c, c, -c]]
    np.testing.assert_array_equal(mixer_matrix(L, CD), np.array(expected))


@settings(max_examples=200, deadline=None)
@given(st.lists(finite, min_size=4, max_size=4))
def test_unmix_inverts_mix(motors: list[float]) -> None:
    thrust_n, torque_nm = mix(motors, L, CD)
    np.testing.assert_allclose(unmix(thrust_n, torque_nm, L, CD), motors, rtol=1e-12, atol=1e-11)


@settings(max_examples=200, deadline=None)
@given(finite, st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3))
def test_mix_inverts_unmix(thrust_n: float, torque_nm: list[float]) -> None:
    t, tau = mix(unmix(thrust_n, torque_nm, L, CD), L, CD)
    assert t == pytest.approx(thrust_n, abs=1e-11)
    np.testing.assert_allclose(tau, torque_nm, atol=1e-12)


def test_unmix_times_matrix_is_identity() -> None:
    columns = [unmix(1.0 if i == 0 else 0.0, np.eye(4)[i, 1:], L, CD) for i in range(4)]
    np.testing.assert_allclose(mixer_matrix(L, CD) @ np.array(columns).T, np.eye(4), atol=1e-12)


def test_normalisation_is_reached_by_extreme_motor_sets() -> None:
    t_i = VEH.motor_thrust_max_n
    assert mix([t_i] * 4, L, CD)[0] == pytest.approx(VEH.thrust_max_n)
    assert mix([t_i, 0, 0, t_i], L, CD)[1][0] == pytest.approx(VEH.torque_max_nm[0])
    assert mix([0, 0, t_i, t_i], L, CD)[1][1] == pytest.approx(VEH.torque_max_nm[1])
    assert mix([t_i, 0, t_i, 0], L, CD)[1][2] == pytest.approx(VEH.torque_max_nm[2])
    np.testing.assert_allclose(VEH.torque_max_nm, [0.762, 0.762, 0.0198])


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: mix([1.0, 2.0, 3.0], L, CD), "4 finite"),
        (lambda: mix([1.0, 2.0, float("nan"), 0.0], L, CD), "4 finite"),
        (lambda: unmix(float("inf"), [0, 0, 0], L, CD), "finite thrust_n"),
        (lambda: unmix(1.0, [0, 0], L, CD), "3 finite"),
        (lambda: mixer_matrix(-0.1, CD), "arm_length_m"),
        (lambda: mixer_matrix(L, 0.0), "c_d_m"),
    ],
)
def test_bad_input_is_refused(call, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call()


TMAX = VEH.motor_thrust_max_n
HOVER_N = VEH.hover_thrust_n


def test_a_demand_the_motors_can_give_is_allocated_unchanged() -> None:
    torque = [0.01, -0.02, 0.003]
    thrust_n, torque_nm = allocate_px4(HOVER_N, torque, L, CD, TMAX)
    assert thrust_n == HOVER_N and torque_nm.tolist() == torque  # bit for bit


def test_a_yaw_demand_past_its_authority_keeps_roll_pitch_and_thrust() -> None:
    """PX4's order: roll and pitch are kept whole, the thrust is not raised, and yaw takes what
    is left (a motor pair at zero: the yaw authority at this thrust)."""
    roll_pitch = (0.05, -0.03)
    thrust_n, torque_nm = allocate_px4(HOVER_N, [*roll_pitch, 10.0], L, CD, TMAX)
    assert thrust_n == pytest.approx(HOVER_N, abs=1e-12)
    assert torque_nm[:2] == pytest.approx(roll_pitch, abs=1e-12)
    motors = unmix(thrust_n, torque_nm, L, CD)
    assert min(motors) == pytest.approx(0.0, abs=1e-12) and max(motors) <= 1.15 * TMAX
    assert 0.0 < torque_nm[2] < 10.0
    per_axis = allocate_px4(HOVER_N, [0.0, 0.0, -10.0], L, CD, TMAX)[1]
    assert per_axis[2] < 0.0  # the sign of the demand is kept


def test_a_thrust_demand_past_the_motors_is_lowered_to_keep_the_roll() -> None:
    thrust_n, torque_nm = allocate_px4(4 * TMAX, [0.1, 0.0, 0.0], L, CD, TMAX)
    assert thrust_n < 4 * TMAX and torque_nm[0] == pytest.approx(0.1, abs=1e-12)
    assert max(unmix(thrust_n, torque_nm, L, CD)) == pytest.approx(TMAX, abs=1e-12)


@settings(max_examples=300, deadline=None)
@given(st.floats(0.0, 3 * 4 * TMAX), st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3))
def test_the_allocation_never_adds_thrust(thrust, torque) -> None:
    """Neither the allocation nor the motors' clip after it (PX4's ``clipActuatorSetpoint``)
    gives more thrust than asked."""
    thrust_n, torque_nm = allocate_px4(thrust, torque, L, CD, TMAX)
    assert thrust_n <= thrust + 1e-9
    motors = np.clip(unmix(thrust_n, torque_nm, L, CD), 0.0, TMAX)
    assert motors.sum() <= thrust + 1e-9
