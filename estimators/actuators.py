"""What the motors make of a command: the mixer's limits (Eq. 64) and the motors' lag.

The estimator predicts from the actuation that acts, not the one commanded: the command is
allocated to the four motors with the inverse of Eq. 64, each set-point clipped to
``[0, T_i,max]``, mixed back, and the result followed with a first-order lag. Actuation vectors
are ``u = [T (N), tau_x, tau_y, tau_z (N·m)]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MixerGeometry:
    """The nominal X mixer of Eq. 64: arm length ``l`` (m), yaw moment per newton ``c_d`` (m),
    per-motor thrust limit (N)."""

    arm_length_m: float
    c_d_m: float
    motor_thrust_max_n: float

    def __post_init__(self) -> None:
        for name in ("arm_length_m", "c_d_m", "motor_thrust_max_n"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"MixerGeometry.{name} must be finite and > 0, got {v!r}")
            object.__setattr__(self, name, v)

    @property
    def mix_matrix(self) -> np.ndarray:
        """Eq. 64: ``u = M [T_1, T_2, T_3, T_4]``."""
        l, c = self.arm_length_m, self.c_d_m
        return np.array([[1.0, 1.0, 1.0, 1.0], [l, -l, -l, l], [-l, -l, l, l], [c, -c, c, -c]])


class Mixer:
    """Clips a command to what the four motors can give (None geometry: no limits)."""

    def __init__(self, geometry: MixerGeometry | None) -> None:
        self.geometry = geometry
        if geometry is not None:
            self._M = geometry.mix_matrix
            self._M_inv = np.linalg.inv(self._M)
            self._t_max = geometry.motor_thrust_max_n

    def applied(self, u_cmd: np.ndarray) -> np.ndarray:
        """The actuation the motors are asked for once each set-point is within its limits."""
        if self.geometry is None:
            return u_cmd
        motors = self._M_inv @ u_cmd
        m = motors.tolist()
        if min(m) >= 0.0 and max(m) <= self._t_max:
            return u_cmd
        return self._M @ np.clip(motors, 0.0, self._t_max)


class MotorLag:
    """First-order lag of the acting actuation behind its set-point, solved exactly for a
    set-point held over a step: ``u(h) = c + (u0 - c) e^(-h/tau_m)``."""

    def __init__(self, time_constant_s: float) -> None:
        if not (math.isfinite(time_constant_s) and time_constant_s >= 0):
            raise ValueError(
                f"motor_time_constant_s must be finite and >= 0 (0: no lag), got "
                f"{time_constant_s!r}"
            )
        self.time_constant_s = float(time_constant_s)

    def step(self, u0: np.ndarray, cmd: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(mean over the step, value at its end) of the lagged quantity."""
        tm = self.time_constant_s
        if tm == 0.0 or h <= 0.0:
            return cmd, cmd
        e = math.exp(-h / tm)
        gap = u0 - cmd
        return cmd + gap * (tm * (1.0 - e) / h), cmd + gap * e
