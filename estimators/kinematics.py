"""Kinematic relations between IMU readings and the body-frame derivatives the controller uses."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

GRAVITY_M_S2 = 9.81


def rotation_matrix(q: np.ndarray) -> np.ndarray:
    """R(q), body FRD to NED, for a scalar-last unit quaternion ``[qx, qy, qz, qw]``."""
    x, y, z, w = (float(c) for c in q)
    r = _rotation_floats(x, y, z, w)
    return np.array([r[0:3], r[3:6], r[6:9]])


def _rotation_floats(x: float, y: float, z: float, w: float) -> tuple[float, ...]:
    """The entries of R(q), row by row (q need not be unit: it is normalised here)."""
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n if n > 0.0 else 0.0
    return (
        1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w),
        s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w),
        s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y),
    )  # fmt: skip


def v_body_from_ned(q: np.ndarray, v_ned: np.ndarray) -> np.ndarray:
    """Body-frame velocity ``v_body = R(q)^T v_ned`` (docs/conventions.md)."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation_floats(
        *np.asarray(q, dtype=float).tolist()
    )
    v0, v1, v2 = np.asarray(v_ned, dtype=float).tolist()
    return np.array(
        (
            r00 * v0 + r10 * v1 + r20 * v2,
            r01 * v0 + r11 * v1 + r21 * v2,
            r02 * v0 + r12 * v1 + r22 * v2,
        )
    )


def v_dot_body_from_imu(
    specific_force_body: np.ndarray, w_body: np.ndarray, v_body: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """Body acceleration from the accelerometer, Eq. 2 rearranged:
    ``v_dot = f - w x v + R^T g e3`` where ``f`` is the specific force in body FRD."""
    return np.array(
        v_dot_body_floats(
            np.asarray(specific_force_body, dtype=float).tolist(),
            np.asarray(w_body, dtype=float).tolist(),
            np.asarray(v_body, dtype=float).tolist(),
            np.asarray(q, dtype=float).tolist(),
        )
    )


def v_dot_body_floats(
    f: Sequence[float], w: Sequence[float], v: Sequence[float], q: Sequence[float]
) -> tuple[float, float, float]:
    """:func:`v_dot_body_from_imu` on plain floats (3, 3, 3 and 4 of them)."""
    f0, f1, f2 = f
    w0, w1, w2 = w
    v0, v1, v2 = v
    g0, g1, g2 = _gravity_body_floats(*q)
    return (
        f0 - (w1 * v2 - w2 * v1) + g0,
        f1 - (w2 * v0 - w0 * v2) + g1,
        f2 - (w0 * v1 - w1 * v0) + g2,
    )


def gravity_body(q: np.ndarray) -> np.ndarray:
    """Gravity in body FRD, ``R(q)^T g e3`` (the third row of R(q), times g)."""
    x, y, z, w = (float(c) for c in q)
    return np.array(_gravity_body_floats(x, y, z, w))


def _gravity_body_floats(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    n = x * x + y * y + z * z + w * w
    s = 2.0 * GRAVITY_M_S2 / n if n > 0.0 else 0.0
    return s * (x * z - y * w), s * (y * z + x * w), GRAVITY_M_S2 - s * (x * x + y * y)


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a × b`` for 3-vectors (``np.cross`` costs tens of µs per call at this size)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def skew(a: np.ndarray) -> np.ndarray:
    """[a×], the cross-product matrix of the paper's notation: ``skew(a) @ b == a × b``."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    return np.array([[0.0, -a2, a1], [a2, 0.0, -a0], [-a1, a0, 0.0]])
