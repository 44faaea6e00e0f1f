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


def _gain(vector: Sequence[float], motors: Sequence[float], top_n: float) -> float:
    """How far along ``vector`` the motors move to come back inside ``[0, top_n]`` as far as
    they can: the most negative and the most positive step any motor out of bounds asks for,
    summed (zero when all are inside)."""
    k_min = k_max = 0.0
    for v, m in zip(vector, motors, strict=True):
        if v == 0.0:
            continue
        for bound in (0.0, top_n):
            if (m < bound) if bound == 0.0 else (m > bound):
                k = (bound - m) / v
                k_min, k_max = min(k_min, k), max(k_max, k)
    return k_min + k_max


def _desaturate(
    motors: list[float], vector: Sequence[float], top_n: float, reduce_only: bool = False
) -> list[float]:
    """Two passes along ``vector`` (the second at half gain); ``reduce_only``: only a step
    against ``vector`` is taken (for the thrust: never more thrust to get out of a bound)."""
    k = _gain(vector, motors, top_n)
    if reduce_only and k > 0.0:
        return motors
    motors = [m + k * v for m, v in zip(motors, vector, strict=True)]
    k = 0.5 * _gain(vector, motors, top_n)
    return [m + k * v for m, v in zip(motors, vector, strict=True)]


def allocate_px4(
    thrust_n: float,
    torque_nm: Sequence[float],
    arm_length_m: float,
    c_d_m: float,
    motor_max_n: float,
) -> tuple[float, np.ndarray]:
    """The thrust and torque PX4's multicopter allocation makes of a demand the motors cannot
    all give: roll and pitch before yaw, and never more thrust to make room.

    PX4 1.14 on: ``ControlAllocationSequentialDesaturation::mixAirmodeDisabled`` and ``mixYaw``
    (``src/modules/control_allocator/ControlAllocation/``), MC_AIRMODE 0, its default; PX4 1.13's
    ``MultirotorMixer::mix_airmode_disabled`` (``src/lib/mixer/MultirotorMixer``) orders the same
    steps. Mixed without yaw, the thrust is lowered (never raised) to bring the motors inside
    ``[0, motor_max_n]``, then roll and then pitch are cut as far as still needed; yaw is added
    last and cut alone, with 15 % headroom above the top, and the thrust lowered once more. PX4
    skips motors whose effect on an axis is under 0.2 (normalised); on a symmetric quadrotor no
    motor is that weak, so the rule changes nothing here. Inside the bounds the demand is given
    back unchanged, bit for bit.

    Parameters
    ----------
    thrust_n : float
        Collective thrust demand, N.
    torque_nm : sequence of 3 float
        Body FRD torque demand, N·m.
    arm_length_m, c_d_m : float
        Eq. 64's geometry (the vehicle file's).
    motor_max_n : float
        Each motor's largest thrust, N.

    Returns
    -------
    tuple
        ``(thrust_n, torque_nm)`` the allocated motor thrusts give (Eq. 64). As in PX4, a motor
        may still be outside ``[0, motor_max_n]`` after the last step (the yaw headroom, the
        second half-gain pass); PX4 clips it after (``clipActuatorSetpoint``), and so do the
        motors here.
    """
    tx, ty, tz = (float(t) for t in torque_nm)
    wanted = unmix_floats(thrust_n, tx, ty, tz, arm_length_m, c_d_m)
    if all(0.0 <= m <= motor_max_n for m in wanted):
        return float(thrust_n), np.array([tx, ty, tz])
    thrust = (0.25, 0.25, 0.25, 0.25)
    roll = unmix_floats(0.0, 1.0, 0.0, 0.0, arm_length_m, c_d_m)
    pitch = unmix_floats(0.0, 0.0, 1.0, 0.0, arm_length_m, c_d_m)
    yaw = unmix_floats(0.0, 0.0, 0.0, 1.0, arm_length_m, c_d_m)
    motors = list(unmix_floats(thrust_n, tx, ty, 0.0, arm_length_m, c_d_m))
    motors = _desaturate(motors, thrust, motor_max_n, reduce_only=True)
    motors = _desaturate(motors, roll, motor_max_n)
    motors = _desaturate(motors, pitch, motor_max_n)
    motors = [m + tz * v for m, v in zip(motors, yaw, strict=True)]
    motors = _desaturate(motors, yaw, 1.15 * motor_max_n)
    motors = _desaturate(motors, thrust, motor_max_n, reduce_only=True)
    return mix(motors, arm_length_m, c_d_m)
