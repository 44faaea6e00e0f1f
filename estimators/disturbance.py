"""The external acceleration: what pushes the vehicle besides gravity and its own thrust.

A linear Kalman filter over the state x = [v (3), d (3), b (3)]: the NED velocity
(m/s), the external acceleration d (m/s², NED: a load, a thrust loss, wind, drag, a mixer's
bias) and the accelerometer's bias b (m/s², body FRD). Its model and measurements:

    v' = g e3 - (T/m) R e3 + d                    Newton, T the thrust the motors give
    d' = noise,  b' = noise                        random walks, d fast, b slow
    z_v = v                                        the velocity (LOCAL_POSITION_NED)
    z_a = f + (T/m) e3 = R^T d + b                 the accelerometer's specific force f minus
                                                   the thrust's: the unexplained part, body

The accelerometer sees a change of d at once; the velocity tells, over time, what of the
accelerometer's residual is a real push and what its bias (a bias moves nothing): so d follows
a load picked up within a few samples, yet a calibrated IMU's few milli-g of bias are not fed
forward as a push that is not there. On the ground the ground's reaction is a push of -g e3:
the controller bounds what it feeds forward (``offboard.control.controller.Limits``).

Tuning (``DisturbanceTuning``): d a random walk of 0.25 m/s² over 2 s, b of 0.05 m/s² (a
calibrated accelerometer's few milli-g) over 300 s, the velocity model good to 0.01 m/s²; the
measurement noises those of the vehicle file. With the paper's vehicle and sensors a step of d
(a 50 g load on the 420 g vehicle is 1.2 m/s², a 20 % thrust loss 2 m/s²) is followed within
0.1 s (the accelerometer's share), the estimate's noise is about 0.01-0.02 m/s² per axis, and
the accelerometer's bias is told apart within seconds. A faster random walk of d made no
difference to the flights (``quad-sim --suite paper``) but more noise. Pure: numpy in, numpy
out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimators.kinematics import GRAVITY_M_S2


@dataclass(frozen=True)
class DisturbanceTuning:
    """Noise description of the disturbance filter: the measurement noises (per sample, as the
    vehicle file gives them), and the size and time scale of the random walks of d and b (their
    intensity ``2 sigma² / tau``, as in ``EkfTuning``)."""

    velocity_noise_m_s: float
    accel_noise_m_s2: float
    push_m_s2: float = 0.25
    push_time_s: float = 2.0
    bias_m_s2: float = 0.05
    bias_time_s: float = 300.0
    velocity_process_m_s2: float = 0.01

    def __post_init__(self) -> None:
        for name in ("velocity_noise_m_s", "accel_noise_m_s2", "push_m_s2", "push_time_s",
                     "bias_m_s2", "bias_time_s", "velocity_process_m_s2"):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"DisturbanceTuning.{name} must be finite and > 0, got {v!r}")


class DisturbanceObserver:
    """The filter of the module docstring for a vehicle of ``mass_kg``; ``gate_nis`` the
    largest normalised innovation squared a 3-axis measurement may have.

    The Kalman steps are written out on the model's structure (F couples only v and d, Q is
    diagonal, each measurement has three rows) instead of filterpy's general ``KalmanFilter``,
    which took twice as long per sample (about 110 against 220 µs in one run on this project's
    machine) in what is, per sample, the costliest filter of a simulated flight;
    ``tests/test_disturbance.py`` checks them against filterpy's, step for step."""

    def __init__(self, mass_kg: float, tuning: DisturbanceTuning, gate_nis: float) -> None:
        self._mass_kg = float(mass_kg)
        self._tuning = tuning
        self._gate_nis = float(gate_nis)
        self._R_v = np.eye(3) * tuning.velocity_noise_m_s**2
        self._R_a = np.eye(3) * tuning.accel_noise_m_s2**2
        q_d = 2.0 * tuning.push_m_s2**2 / tuning.push_time_s
        q_b = 2.0 * tuning.bias_m_s2**2 / tuning.bias_time_s
        self._q = np.array([tuning.velocity_process_m_s2**2] * 3 + [q_d] * 3 + [q_b] * 3)
        self._diag = np.arange(9) * 10  # the diagonal of a flattened 9x9
        self.x = np.zeros(9)
        """The state [v_ned (m/s), d_ned (m/s²), b_body (m/s²)]."""
        self.P = np.eye(9)
        """Its covariance."""
        self._started = False
        self._v_last: np.ndarray | None = None
        self._gated = 0
        self.rejected_velocity = 0

    @property
    def started(self) -> bool:
        """Whether a velocity has started the filter."""
        return self._started

    def d_ned(self) -> np.ndarray:
        """The external acceleration estimate, m/s², NED (zero before the start)."""
        return self.x[3:6].copy()

    def b_body(self) -> np.ndarray:
        """The accelerometer bias estimate, m/s², body FRD."""
        return self.x[6:9].copy()

    def _start(self, v_ned: np.ndarray) -> None:
        self.x = np.zeros(9)
        self.x[:3] = v_ned
        self.P = np.diag([self._tuning.velocity_noise_m_s**2] * 3
                         + [GRAVITY_M_S2**2] * 3 + [self._tuning.bias_m_s2**2] * 3)  # fmt: skip
        self._started = True

    def predict(self, dt_s: float, R: np.ndarray, thrust_n: float) -> None:
        """x = F x + B u, P = F P F^T + Q dt over ``dt_s`` (F: v += d dt; u the thrust's and
        gravity's acceleration)."""
        dt = max(float(dt_s), 0.0)
        x, P = self.x, self.P
        x[:3] += (x[3:6] + np.array([0.0, 0.0, GRAVITY_M_S2]) - thrust_n / self._mass_kg
                  * R[:, 2]) * dt  # fmt: skip
        # F P F^T with F = I + dt E, E taking d into v: rows and columns of v gain dt d
        P[:3, :] += dt * P[3:6, :]
        P[:, :3] += dt * P[:, 3:6]
        P.reshape(-1)[self._diag] += self._q * dt

    def _correct(self, y: np.ndarray, PHt: np.ndarray, S: np.ndarray, H_rows) -> None:
        """x += K y, P -= K (H P) with K = P H^T S^-1; ``H_rows`` gives H P from P."""
        K = PHt @ np.linalg.inv(S)
        self.x += K @ y
        self.P -= K @ H_rows(self.P)
        self.P = 0.5 * (self.P + self.P.T)

    def update(
        self,
        dt_s: float,
        v_ned: np.ndarray,
        accel_m_s2: np.ndarray | None,
        R: np.ndarray,
        thrust_n: float,
    ) -> None:
        """One sample: predict over ``dt_s`` with the thrust ``thrust_n`` (N, what the motors
        give: the estimator's actuator model) along -b3 of attitude ``R`` (body to NED), then
        take the velocity (skipped when the same as the last: a telemetry stream slower than
        the IMU) and the accelerometer's specific force (None: refused upstream, where the
        estimator's own gate screens it). A velocity whose innovation is outside the gate is not
        taken and counted in ``rejected_velocity``; two in a row restart the filter from the
        velocity."""
        v_ned = np.asarray(v_ned, dtype=float)
        if not self._started:
            self._start(v_ned)
            self._v_last = v_ned
            return
        self.predict(dt_s, R, thrust_n)
        if self._v_last is None or not np.array_equal(v_ned, self._v_last):
            self._v_last = v_ned
            y = v_ned - self.x[:3]
            S = self.P[:3, :3] + self._R_v
            if float(y @ np.linalg.solve(S, y)) <= self._gate_nis:
                self._correct(y, self.P[:, :3].copy(), S, lambda P: P[:3, :])
                self._gated = 0
            else:
                self.rejected_velocity += 1
                self._gated += 1
                if self._gated >= 2:
                    self._start(v_ned)
                    self._gated = 0
                return
        if accel_m_s2 is not None:
            Tm = thrust_n / self._mass_kg
            z = np.asarray(accel_m_s2, dtype=float) + np.array([0.0, 0.0, Tm])
            # H = [0, R^T, I]: H x = R^T d + b, P H^T = P_d R + P_b (columns 3:6 and 6:9)
            P = self.P
            PHt = P[:, 3:6] @ R + P[:, 6:9]
            S = R.T @ PHt[3:6] + PHt[6:9] + self._R_a
            y = z - (R.T @ self.x[3:6] + self.x[6:9])
            self._correct(y, PHt, S, lambda P: R.T @ P[3:6, :] + P[6:9, :])
