"""Baselines the EKF is compared against, behind the same interface.

- :class:`FiniteDifferenceEstimator`: raw gyro, its finite difference, raw accelerometer.
- :class:`Px4Estimator`: what PX4's sensors module does (``VehicleAngularVelocity`` /
  ``VehicleAcceleration``): the raw gyro differentiated then smoothed by a second-order
  Butterworth low-pass (``IMU_DGYRO_CUTOFF``, 20 Hz), body rates from the gyro low-passed
  (``IMU_GYRO_CUTOFF``, 40 Hz), specific force low-passed (``IMU_ACCEL_CUTOFF``, 30 Hz).
"""

from __future__ import annotations

import math

import numpy as np

from estimators.common import (
    ACCEL_RANGE_M_S2,
    GYRO_RANGE_RAD_S,
    CountingEstimator,
    Estimate,
    finite_vector,
)
from estimators.kinematics import v_dot_body_from_imu

PX4_GYRO_CUTOFF_HZ = 40.0
PX4_DGYRO_CUTOFF_HZ = 20.0
PX4_ACCEL_CUTOFF_HZ = 30.0


class LowPass2p:
    """Second-order Butterworth low-pass for a vector signal at a fixed sample rate (bilinear
    transform with pre-warping, direct form II). A cutoff at or above Nyquist disables it, as in
    PX4; a non-finite output resets it to the input."""

    def __init__(self, sample_rate_hz: float, cutoff_hz: float, n: int = 3) -> None:
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise ValueError(f"sample_rate_hz must be finite and > 0, got {sample_rate_hz!r}")
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0):
            raise ValueError(f"cutoff_hz must be finite and > 0, got {cutoff_hz!r}")
        self.enabled = cutoff_hz < 0.5 * sample_rate_hz
        k = math.tan(math.pi * cutoff_hz / sample_rate_hz) if self.enabled else 0.0
        c = 1.0 + math.sqrt(2.0) * k + k * k
        self.b0 = k * k / c
        self.b1 = 2.0 * self.b0
        self.b2 = self.b0
        self.a1 = 2.0 * (k * k - 1.0) / c
        self.a2 = (1.0 - math.sqrt(2.0) * k + k * k) / c
        self._d1 = np.zeros(n)
        self._d2 = np.zeros(n)

    def reset(self, x: np.ndarray) -> np.ndarray:
        """Set the state so that a constant input ``x`` is the steady output."""
        x = np.asarray(x, dtype=float)
        if self.enabled:
            self._d1 = x / (self.b0 + self.b1 + self.b2)
            self._d2 = self._d1.copy()
        return x

    def apply(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if not self.enabled:
            return x
        d0 = x - self.a1 * self._d1 - self.a2 * self._d2
        y = self.b0 * d0 + self.b1 * self._d1 + self.b2 * self._d2
        self._d2 = self._d1
        self._d1 = d0
        if not np.isfinite(y).all():
            return self.reset(x)
        return y


class _GyroDifference(CountingEstimator):
    """Shared bookkeeping of the baselines: last finite gyro and accelerometer."""

    def __init__(self, imu_rate_hz: float) -> None:
        super().__init__(imu_rate_hz)
        self._gyro_prev: np.ndarray | None = None
        self._t_gyro_prev = 0.0
        self._accel_prev = np.zeros(3)

    def _take(
        self, t_s: float, gyro_rad_s: np.ndarray, accel_m_s2: np.ndarray
    ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray | None] | None:
        """Returns (gyro, raw derivative, accel), each None when unusable, or None to drop the
        sample (out of order)."""
        gyro = finite_vector(gyro_rad_s, 3, GYRO_RANGE_RAD_S)
        accel = finite_vector(accel_m_s2, 3, ACCEL_RANGE_M_S2)
        if self._clock.step(float(t_s)) is None:
            return None
        self._samples += 1
        if accel is None:
            self._rejected_accel += 1
        deriv = None
        if gyro is None:
            self._rejected_gyro += 1
        else:
            if self._gyro_prev is not None:
                deriv = (gyro - self._gyro_prev) / (t_s - self._t_gyro_prev)
            self._gyro_prev, self._t_gyro_prev = gyro, float(t_s)
        return gyro, deriv, accel


class FiniteDifferenceEstimator(_GyroDifference):
    """Body rates from the raw gyro, angular acceleration from its finite difference."""

    def update(
        self,
        t_s: float,
        gyro_rad_s: np.ndarray,
        accel_m_s2: np.ndarray,
        q: np.ndarray,
        v_body: np.ndarray,
        torque_nm: np.ndarray,
        thrust_n: float,
    ) -> Estimate:
        """Take one sample (the command is not used)."""
        taken = self._take(t_s, gyro_rad_s, accel_m_s2)
        if taken is None:
            return self._last
        gyro, deriv, accel = taken
        w = gyro if gyro is not None else self._last.w_body
        w_dot = deriv if deriv is not None else self._last.w_dot_body
        if accel is not None:
            self._accel_prev = accel
        q_ok, v_ok = self._attitude.get(q, v_body)
        v_dot = v_dot_body_from_imu(self._accel_prev, w, v_ok, q_ok)
        self._last = Estimate(float(t_s), w, w_dot, v_dot)
        return self._last


class Px4Estimator(_GyroDifference):
    """PX4-style filtering at the IMU stream's rate; cutoffs default to PX4's parameters."""

    def __init__(
        self,
        imu_rate_hz: float,
        gyro_cutoff_hz: float = PX4_GYRO_CUTOFF_HZ,
        dgyro_cutoff_hz: float = PX4_DGYRO_CUTOFF_HZ,
        accel_cutoff_hz: float = PX4_ACCEL_CUTOFF_HZ,
    ) -> None:
        super().__init__(imu_rate_hz)
        self._lp_gyro = LowPass2p(imu_rate_hz, gyro_cutoff_hz)
        self._lp_dgyro = LowPass2p(imu_rate_hz, dgyro_cutoff_hz)
        self._lp_accel = LowPass2p(imu_rate_hz, accel_cutoff_hz)
        self._started_gyro = False
        self._started_dgyro = False
        self._started_accel = False

    def update(
        self,
        t_s: float,
        gyro_rad_s: np.ndarray,
        accel_m_s2: np.ndarray,
        q: np.ndarray,
        v_body: np.ndarray,
        torque_nm: np.ndarray,
        thrust_n: float,
    ) -> Estimate:
        """Take one sample (the command is not used)."""
        taken = self._take(t_s, gyro_rad_s, accel_m_s2)
        if taken is None:
            return self._last
        gyro, deriv, accel = taken
        w, w_dot = self._last.w_body, self._last.w_dot_body
        if gyro is not None:
            w = self._lp_gyro.apply(gyro) if self._started_gyro else self._lp_gyro.reset(gyro)
            self._started_gyro = True
        if deriv is not None:
            w_dot = (
                self._lp_dgyro.apply(deriv) if self._started_dgyro else self._lp_dgyro.reset(deriv)
            )
            self._started_dgyro = True
        if accel is not None:
            self._accel_prev = (
                self._lp_accel.apply(accel) if self._started_accel else self._lp_accel.reset(accel)
            )
            self._started_accel = True
        q_ok, v_ok = self._attitude.get(q, v_body)
        v_dot = v_dot_body_from_imu(self._accel_prev, w, v_ok, q_ok)
        self._last = Estimate(float(t_s), w, w_dot, v_dot)
        return self._last
