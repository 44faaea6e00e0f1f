"""Quaternion helpers for the plant: Hamilton product, scalar last ``[qx, qy, qz, qw]``, body FRD
to NED (docs/conventions.md; Eq. 3 of the paper). Plain floats inside, arrays at the edges."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def quat_multiply(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` of scalar-last quaternions."""
    ax, ay, az, aw = (float(c) for c in a)
    bx, by, bz, bw = (float(c) for c in b)
    return np.array(quat_multiply_floats(ax, ay, az, aw, bx, by, bz, bw))


def quat_multiply_floats(
    ax: float, ay: float, az: float, aw: float, bx: float, by: float, bz: float, bw: float
) -> tuple[float, float, float, float]:
    """Hamilton product ``a ⊗ b`` on the components, scalar last (the float form of
    :func:`quat_multiply`)."""
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by + ay * bw + az * bx - ax * bz,
        aw * bz + az * bw + ax * by - ay * bx,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_normalize(q: Sequence[float]) -> np.ndarray:
    """Unit quaternion in the direction of ``q``; ValueError on a zero or non-finite one."""
    x, y, z, w = (float(c) for c in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or n == 0.0:
        raise ValueError(f"quaternion {list(q)} cannot be normalised: give a finite non-zero one")
    return np.array([x / n, y / n, z / n, w / n])


def rotation_matrix(q: Sequence[float]) -> np.ndarray:
    """R(q), body FRD to NED, of a unit scalar-last quaternion."""
    x, y, z, w = (float(c) for c in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_from_rotvec(rotvec_rad: Sequence[float]) -> np.ndarray:
    """Unit quaternion of the rotation by angle |r| about axis r/|r| (exponential map)."""
    rx, ry, rz = (float(c) for c in rotvec_rad)
    return np.array(quat_from_rotvec_floats(rx, ry, rz))


def quat_from_rotvec_floats(rx: float, ry: float, rz: float) -> tuple[float, float, float, float]:
    """:func:`quat_from_rotvec` on the components of the rotation vector (rad)."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    # sin(a/2)/a, with its series near zero to stay exact for tiny noise rotations
    k = 0.5 - angle * angle / 48.0 if angle < 1e-4 else math.sin(0.5 * angle) / angle
    return (k * rx, k * ry, k * rz, math.cos(0.5 * angle))


def quat_from_yaw(yaw_rad: float) -> np.ndarray:
    """Level attitude with heading ``yaw_rad`` (rotation about NED z)."""
    return np.array([0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad)])


def yaw_from_quat(q: Sequence[float]) -> float:
    """Heading of the body x axis projected on the horizontal plane, Z-Y-X yaw (rad)."""
    x, y, z, w = (float(c) for c in q)
    return math.atan2(2 * (x * y + z * w), 1 - 2 * (y * y + z * z))
