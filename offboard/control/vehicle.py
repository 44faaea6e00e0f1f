"""The nominal vehicle the controller assumes: its description, no file behind it (files are
read by ``offboard.nominal_vehicle``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NominalVehicle:
    """Rigid-body and actuator parameters of a quadrotor with the paper's X mixer (Eq. 64), and
    the IMU noise (per-sample standard deviations) the estimators are tuned for."""

    name: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    arm_length_m: float
    c_d_m: float
    motor_thrust_max_n: float
    motor_time_constant_s: float = 0.0
    gyro_noise_rad_s: float = 0.007
    accel_noise_m_s2: float = 0.04

    def __post_init__(self) -> None:
        values = (
            self.mass_kg,
            *self.inertia_kg_m2,
            self.arm_length_m,
            self.c_d_m,
            self.motor_thrust_max_n,
            self.gyro_noise_rad_s,
            self.accel_noise_m_s2,
        )
        if not all(math.isfinite(v) and v > 0 for v in values):
            raise ValueError(f"vehicle {self.name!r}: every parameter must be finite and > 0")
        if not (math.isfinite(self.motor_time_constant_s) and self.motor_time_constant_s >= 0):
            raise ValueError(f"vehicle {self.name!r}: motor_time_constant_s must be >= 0")

    @property
    def J(self) -> np.ndarray:
        """Inertia matrix (kg·m²)."""
        return np.diag(self.inertia_kg_m2)

    @property
    def thrust_max_n(self) -> float:
        """T_max = 4 T_i,max (DESIGN.md, MAVLink mapping)."""
        return 4.0 * self.motor_thrust_max_n

    @property
    def torque_max_nm(self) -> np.ndarray:
        """(tau_x,max, tau_y,max, tau_z,max) = (2 l, 2 l, 2 c_d) T_i,max."""
        t = self.motor_thrust_max_n
        return np.array([2 * self.arm_length_m * t, 2 * self.arm_length_m * t, 2 * self.c_d_m * t])


PAPER_VEHICLE = NominalVehicle(
    name="ardrone2",
    mass_kg=0.5,
    inertia_kg_m2=(0.0027, 0.0029, 0.0053),
    arm_length_m=0.127,
    c_d_m=0.0033,
    motor_thrust_max_n=3.0,
    motor_time_constant_s=0.01,
    gyro_noise_rad_s=0.007,
    accel_noise_m_s2=0.04,
)
"""The paper's AR.Drone 2.0 (Sec. 5), the controller's default: the values of
``offboard/vehicles/ardrone2.toml`` (``load_vehicle()`` reads that file into the same value; a test
holds them equal), where each is explained."""
