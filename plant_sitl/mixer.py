"""The paper's motor mixer, Eq. 64, and its exact inverse.

``[T, tau_x, tau_y, tau_z] = M [T_1, T_2, T_3, T_4]`` with
``M = [[1, 1, 1, 1], [l, -l, -l, l], [-l, -l, l, l], [c_d, -c_d, c_d, -c_d]]``.
The rows of M are orthogonal, so ``M^-1 = M^T diag(1/4, 1/(4 l²), 1/(4 l²), 1/(4 c_d²))``.
In FRD (thrust along -z body) this numbering puts motor 1 rear-left, 2 rear-right, 3 front-right
and 4 front-left, with 1 and 3 producing positive yaw moment.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def _check_geometry(arm_length_m: float, c_d_m: float) -> None:
    if not (math.isfinite(arm_length_m) and arm_length_m > 0):
        raise ValueError(f"arm_length_m must be finite and > 0, got {arm_length_m}")
    if not (math.isfinite(c_d_m) and c_d_m > 0):
        raise ValueError(f"c_d_m must be finite and > 0, got {c_d_m}")


def mixer_matrix(arm_length_m: float, c_d_m: float) -> np.ndarray:
    """The 4x4 matrix M of Eq. 64 mapping motor thrusts to (T, tau)."""
    _check_geometry(arm_length_m, c_d_m)
    l, c = arm_length_m, c_d_m
    return np.array([[1.0, 1.0, 1.0, 1.0], [l, -l, -l, l], [-l, -l, l, l], [c, -c, c, -c]])


def mix(
    motor_thrusts_n: Sequence[float], arm_length_m: float, c_d_m: float
) -> tuple[float, np.ndarray]:
    """Eq. 64: collective thrust (N) and body torque (N·m) from the four motor thrusts (N)."""
    m = np.asarray(motor_thrusts_n, dtype=float)
    if m.shape != (4,) or not np.all(np.isfinite(m)):
        raise ValueError(f"motor_thrusts_n must be 4 finite values, got {motor_thrusts_n!r}")
    u = mixer_matrix(arm_length_m, c_d_m) @ m
    return float(u[0]), u[1:]


def unmix(
    thrust_n: float, torque_nm: Sequence[float], arm_length_m: float, c_d_m: float
) -> np.ndarray:
    """Inverse of Eq. 64: the four motor thrusts (N) giving ``thrust_n`` and ``torque_nm``."""
    tau = np.asarray(torque_nm, dtype=float)
    if tau.shape != (3,) or not np.all(np.isfinite(tau)) or not math.isfinite(thrust_n):
        raise ValueError(
            f"need a finite thrust_n and 3 finite torque_nm values, got {thrust_n!r}, {torque_nm!r}"
        )
    _check_geometry(arm_length_m, c_d_m)
    return np.array(unmix_floats(float(thrust_n), *tau.tolist(), arm_length_m, c_d_m))


def unmix_floats(
    thrust_n: float, tx: float, ty: float, tz: float, arm_length_m: float, c_d_m: float
) -> tuple[float, float, float, float]:
    """``unmix`` on plain floats without checks (the plant's hot path)."""
    t = 0.25 * thrust_n
    x = 0.25 * tx / arm_length_m
    y = 0.25 * ty / arm_length_m
    z = 0.25 * tz / c_d_m
    return (t + x - y + z, t - x - y - z, t - x + y + z, t + x + y - z)
