"""Latency compensation: the vehicle's state some time ahead, predicted with the nominal model.

On a link with a known delay d between a sensor sample and the moment its actuator target acts,
the commands already on their way decide the state at t + d. Predicting the state there with the
nominal rigid body (Eqs. 1-4, thrust along -z body, no drag) and controlling for t + d is a
Smith predictor: the loop then behaves as if the link had no delay, as far as the model is right.
The paper's gains tolerate about 20 ms of loop delay; beyond 30 ms they go unstable.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from .control.position import GRAVITY_M_S2
from .control.vehicle import NominalVehicle

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
RigidState = tuple[Vec3, Vec3, Quat, Vec3]
"""(p_ned, v_ned, q scalar-last body to NED, w_body)."""


def _deriv(x: list[float], T_m: float, tau: Vec3, J: Vec3) -> list[float]:
    """d/dt of [p_ned, v_ned, q, w] (Eqs. 1-4 with the NED velocity)."""
    _, _, _, vx, vy, vz, qx, qy, qz, qw, wx, wy, wz = x
    # third column of R(q): the body z axis in NED
    r02 = 2.0 * (qx * qz + qy * qw)
    r12 = 2.0 * (qy * qz - qx * qw)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    Jx, Jy, Jz = J
    return [
        vx,
        vy,
        vz,
        -T_m * r02,
        -T_m * r12,
        GRAVITY_M_S2 - T_m * r22,
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy + qz * wx - qx * wz),
        0.5 * (qw * wz + qx * wy - qy * wx),
        -0.5 * (qx * wx + qy * wy + qz * wz),
        (tau[0] - (Jz - Jy) * wy * wz) / Jx,
        (tau[1] - (Jx - Jz) * wz * wx) / Jy,
        (tau[2] - (Jy - Jx) * wx * wy) / Jz,
    ]


def predict_state(
    state: RigidState,
    commands: Sequence[tuple[float, Vec3]],
    period_s: float,
    vehicle: NominalVehicle,
    applied: tuple[float, Vec3] | None = None,
    max_step_s: float = 0.002,
) -> RigidState:
    """Integrate the nominal rigid body from ``state`` through ``commands`` (thrust N, torque
    N·m), each held for ``period_s``, with fixed-step RK4 (steps of at most ``max_step_s``).

    The motors follow the commands with the vehicle's first-order lag, starting from
    ``applied`` (what acts now; None: the first command). The lag is linear per motor, so it
    acts alike on thrust and torques; each RK4 step holds its exact mid-step value. The
    ground (z = 0) is not crossed: a prediction below it is put back on it at rest vertically.
    """
    p, v, q, w = state
    x = [*p, *v, *q, *w]
    J = vehicle.inertia_kg_m2
    m = vehicle.mass_kg
    n_sub = max(1, math.ceil(period_s / max_step_s - 1e-9))
    h = period_s / n_sub
    tm = vehicle.motor_time_constant_s
    keep = math.exp(-h / tm) if tm > 0.0 else 0.0
    keep_mid = math.exp(-0.5 * h / tm) if tm > 0.0 else 0.0
    if applied is None:
        applied = commands[0] if commands else (0.0, (0.0, 0.0, 0.0))
    u = [applied[0], *applied[1]]
    for thrust, tau_cmd in commands:
        target = (thrust, *tau_cmd)
        for _ in range(n_sub):
            mid = [c + (a - c) * keep_mid for a, c in zip(u, target, strict=True)]
            u = [c + (a - c) * keep for a, c in zip(u, target, strict=True)]
            T_m = mid[0] / m
            tau = (mid[1], mid[2], mid[3])
            k1 = _deriv(x, T_m, tau, J)
            k2 = _deriv([a + 0.5 * h * b for a, b in zip(x, k1, strict=True)], T_m, tau, J)
            k3 = _deriv([a + 0.5 * h * b for a, b in zip(x, k2, strict=True)], T_m, tau, J)
            k4 = _deriv([a + h * b for a, b in zip(x, k3, strict=True)], T_m, tau, J)
            x = [
                a + h / 6.0 * (b + 2.0 * c + 2.0 * d + e)
                for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)
            ]
            n = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
            x[6], x[7], x[8], x[9] = x[6] / n, x[7] / n, x[8] / n, x[9] / n
    if x[2] > 0.0:
        x[2] = 0.0
        x[5] = min(x[5], 0.0)
    return (x[0], x[1], x[2]), (x[3], x[4], x[5]), (x[6], x[7], x[8], x[9]), (x[10], x[11], x[12])
