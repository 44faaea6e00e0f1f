"""The quaternion order at the MAVLink boundary (docs/conventions.md): MAVLink's ``q1..q4`` are
scalar first, ``[w, x, y, z]``; the project is scalar last, ``[x, y, z, w]`` (as scipy)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def q_xyzw_from_mavlink(q_wxyz: Sequence[float]) -> np.ndarray:
    """MAVLink's ``q1..q4 = [w, x, y, z]`` to the project's ``[x, y, z, w]``."""
    w, x, y, z = (float(c) for c in q_wxyz)
    return np.array([x, y, z, w])


def q_mavlink_from_xyzw(q_xyzw: Sequence[float]) -> list[float]:
    """The project's scalar-last ``[x, y, z, w]`` to MAVLink's scalar-first ``[w, x, y, z]``."""
    x, y, z, w = (float(c) for c in q_xyzw)
    return [w, x, y, z]


def yaw_from_q_xyzw(q_xyzw: Sequence[float]) -> float:
    """Heading (rad, about NED down; Z-Y-X yaw) of a scalar-last body FRD to NED quaternion."""
    x, y, z, w = (float(c) for c in q_xyzw)
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
