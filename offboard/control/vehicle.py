"""The nominal vehicle the controller assumes: its description, no file behind it (files are
read by ``offboard.nominal_vehicle``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadlink.actuators import Airframe


@dataclass(frozen=True)
class NominalVehicle(Airframe):
    """Rigid-body and actuator parameters of a quadrotor with the paper's X mixer (Eq. 64), and
    the IMU and velocity noise (per-sample standard deviations) the estimators are tuned for."""

    motor_time_constant_s: float = 0.0
    gyro_noise_rad_s: float = 0.007
    accel_noise_m_s2: float = 0.04
    velocity_noise_m_s: float = 0.05

    def __post_init__(self) -> None:
        values = (
            self.mass_kg,
            *self.inertia_kg_m2,
            self.arm_length_m,
            self.c_d_m,
            self.motor_thrust_max_n,
            self.gyro_noise_rad_s,
            self.accel_noise_m_s2,
            self.velocity_noise_m_s,
        )
        if not all(math.isfinite(v) and v > 0 for v in values):
            raise ValueError(f"vehicle {self.name!r}: every parameter must be finite and > 0")
        if not (math.isfinite(self.motor_time_constant_s) and self.motor_time_constant_s >= 0):
            raise ValueError(f"vehicle {self.name!r}: motor_time_constant_s must be >= 0")

    @property
    def J(self) -> np.ndarray:
        """Inertia matrix (kg·m²)."""
        return np.diag(self.inertia_kg_m2)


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
    velocity_noise_m_s=0.008,
)
"""The paper's AR.Drone 2.0 (Sec. 5), the controller's default: the values of
``offboard/vehicles/ardrone2.toml`` (``load_vehicle()`` reads that file into the same value; a test
holds them equal), where each is explained."""
