"""SET_ACTUATOR_CONTROL_TARGET group 0 and a thrust and body torque, both ways (docs/conventions.md,
MAVLink mapping): ``controls[0..2]`` = torque / torque_max in [-1, 1], ``controls[3]`` =
thrust / thrust_max in [0, 1], ``controls[4..7]`` = 0.

The sender clips into range (a saturated command is still a command); the receiver refuses
what is out of range or not finite (a target it cannot trust is never clipped into one).
Each side scales with its own vehicle's maxima: the offboard's nominal ones, the plant's true
ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def normalisation_maxima(
    arm_length_m: float, c_d_m: float, motor_thrust_max_n: float
) -> tuple[float, np.ndarray]:
    """``(thrust_max_n, torque_max_nm)`` that ``controls`` are fractions of, for the X mixer of
    Eq. 64: T_max = 4 T_i,max and (tau_x,max, tau_y,max, tau_z,max) = (2 l, 2 l, 2 c_d) T_i,max
    (N and N m, body FRD)."""
    t = float(motor_thrust_max_n)
    return 4.0 * t, np.array([2 * arm_length_m * t, 2 * arm_length_m * t, 2 * c_d_m * t])


@dataclass(frozen=True)
class Airframe:
    """The rotor geometry of a vehicle file's ``[vehicle]`` table, which both processes read
    (each into its own vehicle: the offboard's nominal one, the plant's true one), and the
    normalisation maxima it defines: the offboard scales what it sends with its nominal ones,
    the plant reads targets with its true ones."""

    name: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    arm_length_m: float
    c_d_m: float
    motor_thrust_max_n: float

    @property
    def thrust_max_n(self) -> float:
        """T_max (N) that ``controls[3]`` is a fraction of."""
        return normalisation_maxima(self.arm_length_m, self.c_d_m, self.motor_thrust_max_n)[0]

    @property
    def torque_max_nm(self) -> np.ndarray:
        """tau_max (N m, body FRD) that ``controls[0..2]`` are fractions of."""
        return normalisation_maxima(self.arm_length_m, self.c_d_m, self.motor_thrust_max_n)[1]


def controls_from_thrust_torque(
    thrust_n: float, torque_nm: Sequence[float], thrust_max_n: float, torque_max_nm: Sequence[float]
) -> list[float]:
    """The eight ``controls`` of a thrust (N) and body FRD torque (N m), clipped into range.

    Raises ValueError when an input is not finite or a maximum is not positive."""
    tau = np.asarray(torque_nm, dtype=float).reshape(3)
    tau_max = np.asarray(torque_max_nm, dtype=float).reshape(3)
    if not (math.isfinite(thrust_n) and np.all(np.isfinite(tau))):
        raise ValueError(f"actuator command is not finite: thrust {thrust_n}, torque {tau}")
    if thrust_max_n <= 0 or np.any(tau_max <= 0):
        raise ValueError("thrust_max_n and torque_max_nm must be > 0 (check the vehicle file)")
    u_tau = np.clip(tau / tau_max, -1.0, 1.0)
    u_t = min(max(thrust_n / thrust_max_n, 0.0), 1.0)
    return [float(u_tau[0]), float(u_tau[1]), float(u_tau[2]), u_t, 0.0, 0.0, 0.0, 0.0]


def thrust_torque_from_controls(
    controls: Sequence[float], thrust_max_n: float, torque_max_nm: Sequence[float]
) -> tuple[float, np.ndarray]:
    """``(thrust_n, torque_nm)`` = ``(controls[3] T_max, controls[0..2] tau_max)``.

    Raises ValueError when a value is not finite or out of range (torques in [-1, 1], thrust in
    [0, 1])."""
    c = [float(x) for x in controls]
    if len(c) < 4 or not all(math.isfinite(x) for x in c[:4]):
        raise ValueError(f"controls[0..3] must be 4 finite numbers, got {c[:4]}")
    if not all(-1.0 <= x <= 1.0 for x in c[:3]):
        raise ValueError(f"torque controls[0..2] must lie in [-1, 1], got {c[:3]}")
    if not 0.0 <= c[3] <= 1.0:
        raise ValueError(f"thrust controls[3] must lie in [0, 1], got {c[3]}")
    tau_max = np.asarray(torque_max_nm, dtype=float).reshape(3)
    return c[3] * float(thrust_max_n), np.array(c[:3]) * tau_max
