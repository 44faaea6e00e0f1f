"""Choosing an estimator by name (the ``--estimator`` option of ``quad-sim`` and ``offboard``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimators.actuators import MixerGeometry
from estimators.baselines import FiniteDifferenceEstimator, Px4Estimator
from estimators.common import Estimator
from estimators.disturbance import DisturbanceTuning
from estimators.ekf import EkfEstimator, EkfTuning

ESTIMATOR_NAMES = ("ekf", "px4", "fd")
DEFAULT_ESTIMATOR = "ekf"


@dataclass(frozen=True)
class EstimatorSetup:
    """What every estimator may need: nominal inertia ``J`` (kg·m², 3x3) and mass, the IMU
    stream's nominal rate, the per-sample noise of gyro and accelerometer (standard
    deviations, as the sensor description gives them) and the motors' first-order time
    constant (0: thrust follows the command at once); ``mixer``, the nominal mixer whose motor
    limits clip the command (None: no limits); ``velocity_noise_m_s``, the per-sample noise of
    the velocity (LOCAL_POSITION_NED) the EKF's disturbance filter takes (default 5 cm/s, a
    GNSS receiver's; a motion-capture system is far better); ``external_force``, whether the
    EKF also estimates the external acceleration (``Estimate.a_ext_ned``, the disturbance
    filter): off when the controller flown does not use it, which saves that filter's time
    (about a tenth of a simulated flight's) and changes nothing else."""

    J: np.ndarray
    mass_kg: float
    imu_rate_hz: float
    gyro_noise_rad_s: float
    accel_noise_m_s2: float
    motor_time_constant_s: float = 0.0
    mixer: MixerGeometry | None = None
    velocity_noise_m_s: float = 0.05
    external_force: bool = True

    def __post_init__(self) -> None:
        J = np.array(self.J, dtype=float)
        J.setflags(write=False)
        object.__setattr__(self, "J", J)
        for name in ("mass_kg", "imu_rate_hz", "gyro_noise_rad_s", "accel_noise_m_s2",
                     "velocity_noise_m_s"):  # fmt: skip
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
            object.__setattr__(self, name, v)
        tm = float(self.motor_time_constant_s)
        if not (math.isfinite(tm) and tm >= 0):
            raise ValueError(f"motor_time_constant_s must be finite and >= 0, got {tm!r}")
        object.__setattr__(self, "motor_time_constant_s", tm)
        if not isinstance(self.external_force, (bool, np.bool_)):
            raise ValueError(f"external_force must be True or False, got {self.external_force!r}")
        object.__setattr__(self, "external_force", bool(self.external_force))


def make_estimator(name: str, setup: EstimatorSetup) -> Estimator:
    """A fresh estimator called ``name`` (one of ``ESTIMATOR_NAMES``)."""
    if name == "ekf":
        tuning = EkfTuning(setup.gyro_noise_rad_s, setup.accel_noise_m_s2)
        return EkfEstimator(
            setup.J,
            setup.mass_kg,
            setup.imu_rate_hz,
            tuning,
            setup.motor_time_constant_s,
            setup.mixer,
            (DisturbanceTuning(setup.velocity_noise_m_s, setup.accel_noise_m_s2)
             if setup.external_force else None),
        )  # fmt: skip
    if name == "px4":
        return Px4Estimator(setup.imu_rate_hz)
    if name == "fd":
        return FiniteDifferenceEstimator(setup.imu_rate_hz)
    raise ValueError(
        f"unknown estimator {name!r}: choose one of {', '.join(ESTIMATOR_NAMES)}"
        " ('truth' exists only in the in-process simulation)"
    )
