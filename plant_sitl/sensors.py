"""Sensor model: the truth state plus white noise and constant biases, from a seeded generator.

Every noise figure is a standard deviation per sample, whatever the sampling rate (the
vehicle file states them for the 100 Hz control rate). Position and NED velocity mimic a
motion-capture system; attitude gets a small random rotation on the body side,
``q_meas = q ⊗ exp(delta)``, ``delta ~ N(0, sigma² I)`` rad; gyro and accelerometer (specific
force, body FRD) get a constant bias plus white noise, like a calibrated MEMS IMU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from plant_sitl.rotation import quat_from_rotvec_floats, quat_multiply_floats
from plant_sitl.vehicle_model import SensorNoise

if TYPE_CHECKING:
    from plant_sitl.dynamics import TruthState

__all__ = ["SensorModel", "SensorNoise", "SensorSample"]


@dataclass(frozen=True)
class SensorSample:
    """One measurement of the whole sensor set, stamped with simulated time."""

    t_s: float
    p_ned: np.ndarray
    v_ned: np.ndarray
    q: np.ndarray  # scalar last, unit, body FRD -> NED
    gyro_rad_s: np.ndarray  # body rates
    accel_m_s2: np.ndarray  # specific force, body FRD


class SensorModel:
    """Draws sensor samples from truth states; the same seed gives the same noise sequence."""

    def __init__(self, noise: SensorNoise, seed: int | None = 0) -> None:
        if not isinstance(noise, SensorNoise):
            raise TypeError(f"noise must be a SensorNoise, got {type(noise).__name__}")
        self.noise = noise
        self._rng = np.random.default_rng(seed)
        self._sigma = noise.sigmas
        self._bias = np.zeros(15)
        self._bias[9:12] = noise.gyro_bias_rad_s
        self._bias[12:15] = noise.accel_bias_m_s2
        self._perfect = noise.is_perfect

    def sample(self, truth: TruthState) -> SensorSample:
        """Measure ``truth``: truth + bias + sigma * N(0, 1) on each channel."""
        if self._perfect:
            return SensorSample(
                t_s=truth.t_s,
                p_ned=truth.p_ned.copy(),
                v_ned=truth.v_ned.copy(),
                q=truth.q.copy(),
                gyro_rad_s=truth.w_body.copy(),
                accel_m_s2=truth.specific_force_body.copy(),
            )
        e = self._bias + self._sigma * self._rng.standard_normal(15)
        qx, qy, qz, qw = truth.q.tolist()
        dq = quat_from_rotvec_floats(*e[6:9].tolist())
        qx, qy, qz, qw = quat_multiply_floats(qx, qy, qz, qw, *dq)
        n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        return SensorSample(
            t_s=truth.t_s,
            p_ned=truth.p_ned + e[0:3],
            v_ned=truth.v_ned + e[3:6],
            q=np.array((qx / n, qy / n, qz / n, qw / n)),
            gyro_rad_s=truth.w_body + e[9:12],
            accel_m_s2=truth.specific_force_body + e[12:15],
        )
