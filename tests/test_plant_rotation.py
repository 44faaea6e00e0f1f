"""Plant quaternion helpers against scipy's Rotation (scalar last, Hamilton)."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from plant_sitl.rotation import (
    quat_from_rotvec,
    quat_from_yaw,
    quat_multiply,
    quat_normalize,
    rotation_matrix,
    yaw_from_quat,
)

component = st.floats(-1.0, 1.0, allow_nan=False)
quats = st.lists(component, min_size=4, max_size=4).filter(lambda q: np.linalg.norm(q) > 0.1)


def _same_rotation(a: np.ndarray, b: np.ndarray) -> None:
    assert min(np.linalg.norm(a - b), np.linalg.norm(a + b)) < 1e-12


@settings(max_examples=100, deadline=None)
@given(quats)
def test_rotation_matrix_matches_scipy(q: list[float]) -> None:
    qn = quat_normalize(q)
    np.testing.assert_allclose(rotation_matrix(qn), Rotation.from_quat(qn).as_matrix(), atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(quats, quats)
def test_product_matches_scipy_composition(a: list[float], b: list[float]) -> None:
    qa, qb = quat_normalize(a), quat_normalize(b)
    expected = (Rotation.from_quat(qa) * Rotation.from_quat(qb)).as_quat()
    _same_rotation(quat_multiply(qa, qb), expected)


@pytest.mark.parametrize("rotvec", [(0.3, -0.2, 1.1), (1e-6, 2e-6, -3e-6), (0.0, 0.0, 0.0)])
def test_rotvec_matches_scipy(rotvec: tuple[float, float, float]) -> None:
    _same_rotation(quat_from_rotvec(rotvec), Rotation.from_rotvec(rotvec).as_quat())


@settings(max_examples=50, deadline=None)
@given(quats)
def test_yaw_is_zyx_yaw(q: list[float]) -> None:
    qn = quat_normalize(q)
    assume(abs(rotation_matrix(qn)[2, 0]) < 0.999)  # yaw is undefined at pitch ±90°
    yaw = Rotation.from_quat(qn).as_euler("ZYX")[0]
    assert math.cos(yaw_from_quat(qn) - yaw) == pytest.approx(1.0, abs=1e-9)


def test_yaw_round_trip() -> None:
    for yaw in (-3.0, -0.5, 0.0, 1.2, 3.1):
        assert yaw_from_quat(quat_from_yaw(yaw)) == pytest.approx(yaw)


def test_zero_quaternion_is_refused() -> None:
    with pytest.raises(ValueError, match="cannot be normalised"):
        quat_normalize([0, 0, 0, 0])
