"""The estimator the offboard process flies with, built from the nominal vehicle description."""

from __future__ import annotations

from estimators.actuators import MixerGeometry
from estimators.common import Estimator
from estimators.registry import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES, EstimatorSetup, make_estimator

from .nominal_vehicle import NominalVehicle

__all__ = ["DEFAULT_ESTIMATOR", "ESTIMATOR_NAMES", "offboard_estimator"]


def offboard_estimator(name: str, vehicle: NominalVehicle, imu_rate_hz: float) -> Estimator:
    """A fresh estimator ``name`` (``ekf``, ``px4`` or ``fd``) for ``vehicle``: nominal inertia,
    mass, mixer limits and motor lag, tuned for the IMU noise of its description file and the
    HIGHRES_IMU rate the offboard asks for."""
    setup = EstimatorSetup(
        J=vehicle.J,
        mass_kg=vehicle.mass_kg,
        imu_rate_hz=imu_rate_hz,
        gyro_noise_rad_s=vehicle.gyro_noise_rad_s,
        accel_noise_m_s2=vehicle.accel_noise_m_s2,
        motor_time_constant_s=vehicle.motor_time_constant_s,
        velocity_noise_m_s=vehicle.velocity_noise_m_s,
        mixer=MixerGeometry(vehicle.arm_length_m, vehicle.c_d_m, vehicle.motor_thrust_max_n),
    )
    return make_estimator(name, setup)
