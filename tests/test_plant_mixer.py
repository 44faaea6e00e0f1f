"""Eq. 64 mixer, its inverse and the MAVLink normalisation figures."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plant_sitl import load_vehicle_model, mix, mixer_matrix, unmix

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
