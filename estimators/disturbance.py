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

The Kalman steps are written out on the model's structure (F couples only v and d, Q is
diagonal, each measurement has three rows) and compiled by numba when this module is imported
(cached beside this file): filterpy's general ``KalmanFilter`` took about 220 µs per sample
and the same steps in numpy about 110, in what was, per sample, the costliest filter of a
simulated flight; compiled they take a few. ``tests/test_disturbance.py`` checks them against
filterpy's, step for step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import boolean, float64, int64, njit, void

from estimators.kinematics import GRAVITY_M_S2

_VEC = float64[::1]
_MAT = float64[:, ::1]


@dataclass(frozen=True)
class DisturbanceTuning:
    """Noise description of the disturbance filter: the measurement noises (per sample, as the
    vehicle file gives them), and the size and time scale of the random walks of d and b (their
    intensity ``2 sigma² / tau``, as in ``EkfTuning``); ``settled_sd_m_s2``, the standard
    deviation of d (its largest axis, the filter's own) below which the estimate is given
    (:attr:`DisturbanceObserver.settled`): on a (re)start d is unknown to g, and the first
    velocities, before an accelerometer sample has pinned it, pass their noise into it (a
    tenth of a second after take-off, pushes of 1 m/s² that were not there)."""

    velocity_noise_m_s: float
    accel_noise_m_s2: float
    push_m_s2: float = 0.25
    push_time_s: float = 2.0
    bias_m_s2: float = 0.05
    bias_time_s: float = 300.0
    velocity_process_m_s2: float = 0.01
    settled_sd_m_s2: float = 0.1

    def __post_init__(self) -> None:
        for name in ("velocity_noise_m_s", "accel_noise_m_s2", "push_m_s2", "push_time_s",
                     "bias_m_s2", "bias_time_s", "velocity_process_m_s2",
                     "settled_sd_m_s2"):  # fmt: skip
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"DisturbanceTuning.{name} must be finite and > 0, got {v!r}")


@njit(boolean(_MAT, _MAT), cache=True)
def _inv3(S: np.ndarray, out: np.ndarray) -> bool:
    """``out`` = S^-1 of a 3x3 (adjugate over determinant); False when S is singular."""
    a, b, c = S[0, 0], S[0, 1], S[0, 2]
    d, e, f = S[1, 0], S[1, 1], S[1, 2]
    g, h, i = S[2, 0], S[2, 1], S[2, 2]
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    if not (det != 0.0 and math.isfinite(det)):
        return False
    inv = 1.0 / det
    out[0, 0], out[0, 1], out[0, 2] = A * inv, (c * h - b * i) * inv, (b * f - c * e) * inv
    out[1, 0], out[1, 1], out[1, 2] = B * inv, (a * i - c * g) * inv, (c * d - a * f) * inv
    out[2, 0], out[2, 1], out[2, 2] = C * inv, (b * g - a * h) * inv, (a * e - b * d) * inv
    return True


@njit(void(_VEC, _MAT, _VEC, float64, _VEC, float64), cache=True)
def _predict(
    x: np.ndarray, P: np.ndarray, q: np.ndarray, dt: float, a_thrust: np.ndarray, g: float
) -> None:
    """x = F x + B u, P = F P F^T + Q dt (F: v += d dt; ``a_thrust`` the thrust's acceleration,
    NED), in place."""
    x[0] += (x[3] - a_thrust[0]) * dt
    x[1] += (x[4] - a_thrust[1]) * dt
    x[2] += (x[5] + g - a_thrust[2]) * dt
    # F P F^T with F = I + dt E, E taking d into v: rows and columns of v gain dt d
    for i in range(3):
        for j in range(9):
            P[i, j] += dt * P[i + 3, j]
    for i in range(9):
        for j in range(3):
            P[i, j] += dt * P[i, j + 3]
    for i in range(9):
        P[i, i] += q[i] * dt


@njit(boolean(_VEC, _MAT, _VEC, _MAT, _MAT, _MAT), cache=True)
def _correct(x: np.ndarray, P: np.ndarray, y: np.ndarray, PHt: np.ndarray, S: np.ndarray,
             HP: np.ndarray) -> bool:  # fmt: skip
    """x += K y, P -= K (H P), K = P H^T S^-1, then P symmetrised; False (nothing changed)
    when S is singular."""
    S_inv = np.empty((3, 3))
    if not _inv3(S, S_inv):
        return False
    K = np.zeros((9, 3))
    for i in range(9):
        for j in range(3):
            K[i, j] = PHt[i, 0] * S_inv[0, j] + PHt[i, 1] * S_inv[1, j] + PHt[i, 2] * S_inv[2, j]
    for i in range(9):
        x[i] += K[i, 0] * y[0] + K[i, 1] * y[1] + K[i, 2] * y[2]
        for j in range(9):
            P[i, j] -= K[i, 0] * HP[0, j] + K[i, 1] * HP[1, j] + K[i, 2] * HP[2, j]
    for i in range(9):
        for j in range(i + 1, 9):
            m = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = m
            P[j, i] = m
    return True


@njit(int64(_VEC, _MAT, _VEC, float64, float64), cache=True)
def _correct_velocity(
    x: np.ndarray, P: np.ndarray, v_ned: np.ndarray, r_v: float, gate_nis: float
) -> int:
    """The velocity measurement z = v (H = [I, 0, 0]): 1 taken, 0 outside the gate (nothing
    changed), -1 a singular innovation covariance."""
    y = v_ned - x[:3]
    S = P[:3, :3].copy()
    for i in range(3):
        S[i, i] += r_v
    S_inv = np.empty((3, 3))
    if not _inv3(S, S_inv):
        return -1
    if y @ (S_inv @ y) > gate_nis:
        return 0
    return 1 if _correct(x, P, y, P[:, :3].copy(), S, P[:3, :].copy()) else -1


@njit(boolean(_VEC, _MAT, _VEC, _MAT, float64), cache=True)
def _correct_accel(x: np.ndarray, P: np.ndarray, z: np.ndarray, R: np.ndarray, r_a: float) -> bool:
    """The accelerometer's residual z = R^T d + b (H = [0, R^T, I]); False: singular."""
    PHt = np.empty((9, 3))  # P H^T = P_d R + P_b (columns 3:6 and 6:9)
    for i in range(9):
        for j in range(3):
            PHt[i, j] = P[i, 3] * R[0, j] + P[i, 4] * R[1, j] + P[i, 5] * R[2, j] + P[i, 6 + j]
    S = np.empty((3, 3))
    HP = np.empty((3, 9))
    y = np.empty(3)
    for i in range(3):
        for j in range(3):
            RtPHt = R[0, i] * PHt[3, j] + R[1, i] * PHt[4, j] + R[2, i] * PHt[5, j]
            S[i, j] = RtPHt + PHt[6 + i, j]
        S[i, i] += r_a
        for j in range(9):
            HP[i, j] = R[0, i] * P[3, j] + R[1, i] * P[4, j] + R[2, i] * P[5, j] + P[6 + i, j]
        y[i] = z[i] - (R[0, i] * x[3] + R[1, i] * x[4] + R[2, i] * x[5] + x[6 + i])
    return _correct(x, P, y, PHt, S, HP)


class DisturbanceObserver:
    """The filter of the module docstring for a vehicle of ``mass_kg``; ``gate_nis`` the
    largest normalised innovation squared a 3-axis measurement may have. The steps are the
    compiled ones of the module docstring."""

    def __init__(self, mass_kg: float, tuning: DisturbanceTuning, gate_nis: float) -> None:
        self._mass_kg = float(mass_kg)
        self._tuning = tuning
        self._gate_nis = float(gate_nis)
        q_d = 2.0 * tuning.push_m_s2**2 / tuning.push_time_s
        q_b = 2.0 * tuning.bias_m_s2**2 / tuning.bias_time_s
        self._q = np.array([tuning.velocity_process_m_s2**2] * 3 + [q_d] * 3 + [q_b] * 3)
        self._r_v = tuning.velocity_noise_m_s**2
        self._r_a = tuning.accel_noise_m_s2**2
        self._settled_var = tuning.settled_sd_m_s2**2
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

    @property
    def settled(self) -> bool:
        """Whether the filter is sure enough of d to give it: started, and the standard
        deviation of each axis of d below ``DisturbanceTuning.settled_sd_m_s2``."""
        P, limit = self.P, self._settled_var
        return self._started and max(P[3, 3], P[4, 4], P[5, 5]) <= limit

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
        a_thrust = (thrust_n / self._mass_kg) * np.ascontiguousarray(R[:, 2], dtype=float)
        _predict(self.x, self.P, self._q, max(float(dt_s), 0.0), a_thrust, GRAVITY_M_S2)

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
        v_ned = np.ascontiguousarray(v_ned, dtype=float)
        if not self._started:
            self._start(v_ned)
            self._v_last = v_ned
            return
        self.predict(dt_s, R, thrust_n)
        if self._v_last is None or not np.array_equal(v_ned, self._v_last):
            self._v_last = v_ned
            taken = _correct_velocity(self.x, self.P, v_ned, self._r_v, self._gate_nis)
            if taken < 0:
                raise np.linalg.LinAlgError("disturbance filter: singular velocity innovation")
            if taken:
                self._gated = 0
            else:
                self.rejected_velocity += 1
                self._gated += 1
                if self._gated >= 2:
                    self._start(v_ned)
                    self._gated = 0
                return
        if accel_m_s2 is not None:
            z = np.array(accel_m_s2, dtype=float)
            z[2] += thrust_n / self._mass_kg
            R = np.ascontiguousarray(R, dtype=float)
            if not _correct_accel(self.x, self.P, z, R, self._r_a):
                raise np.linalg.LinAlgError("disturbance filter: singular accelerometer innovation")
