"""The EKF that estimates body rates and angular acceleration, and the body-acceleration filter.

Angular part (filterpy ``ExtendedKalmanFilter``), state ``x = [w, d, k]``:

    w_dot = (1 + k) ⊙ J^-1 (tau - w × J w) + d      (paper Eq. 4 with two corrections)
    d_dot = white noise      unmodelled angular acceleration, rad/s² (mixer bias, loads)
    k_dot = white noise      per-axis error of the nominal inverse inertia (1 + k = J / J_true
                             for a diagonal J)
    gyro  = w + noise

``J`` is the nominal inertia and ``tau`` the torque acting, both known: the caller passes the
command, which goes through the nominal mixer's limits and the motors' first-order lag
(``estimators.actuators``, solved exactly over each step), so the filter integrates the mean
acting torque and reports the acceleration at the acting torque at the sample time.

Specific-force part (linear Kalman filter, per axis): ``f = -T/m e3 + b`` with ``T`` the lagged
thrust command and ``b`` a random walk, measured by the accelerometer; the body acceleration then
follows from Eq. 2 as ``v_dot = f - w × v + R^T g e3`` with the EKF's ``w``.

Tuning comes from the sensor noise description (per-sample standard deviations) and from the size
and time scale of what the model misses; see :class:`EkfTuning`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from scipy.stats import chi2

from estimators.actuators import Mixer, MixerGeometry, MotorLag
from estimators.common import (
    ACCEL_RANGE_M_S2,
    GYRO_RANGE_RAD_S,
    CountingEstimator,
    Estimate,
    all_finite,
    command_vector,
    finite_vector,
)
from estimators.disturbance import DisturbanceObserver, DisturbanceTuning
from estimators.kinematics import rotation_matrix, skew, v_dot_body_floats

_H_GYRO = np.hstack([np.eye(3), np.zeros((3, 6))])
_I3 = np.eye(3)

_Rows3 = list[list[float]]
"""A 3x3 matrix as a list of its rows (plain floats)."""


MAX_PREDICT_S = 1.0
"""Longest span one sample's prediction covers (s); longer gaps re-anchor on the gyro."""


@dataclass(frozen=True)
class EkfTuning:
    """Noise description the filters are tuned from.

    ``gyro_noise_rad_s`` / ``accel_noise_m_s2``: standard deviation of one gyro / accelerometer
    sample (the measurement noise R). ``model_error_rad_s2`` and ``model_error_time_s``: size and
    time scale of the angular acceleration the rigid-body model misses; as a random walk its
    intensity is ``2 sigma² / tau`` (the short-term increment of a Gauss-Markov process of that
    size and time constant). ``inertia_error`` / ``inertia_error_time_s``: the same for the
    relative error of the nominal inverse inertia (the paper tests ±30 %).
    ``force_error_m_s2`` / ``force_error_time_s``: the same for the specific force the thrust
    model misses. ``gate_false_alarm``: probability that a good sample falls outside the
    innovation gate (chi-square, 3 degrees of freedom). ``reset_after_samples``: after this
    many samples in a row outside the gate the model, not the sensor, is taken to be wrong and
    the filter re-initialises from the measurement (a single spike is rejected, a real jump is
    followed one sample late). ``reanchor_after_s``: a step longer than this (lost samples)
    re-takes the rates from the gyro and leaves d and k as they were: the rate error grown over
    a long gap says little about them (long against the IMU period and the motor lag, short
    against the 0.2 s a filter may take to recover).
    """

    gyro_noise_rad_s: float
    accel_noise_m_s2: float
    model_error_rad_s2: float = 0.5
    model_error_time_s: float = 2.0
    inertia_error: float = 0.3
    inertia_error_time_s: float = 10.0
    force_error_m_s2: float = 0.2
    force_error_time_s: float = 5.0
    gate_false_alarm: float = 1e-6
    reset_after_samples: int = 2
    reanchor_after_s: float = 0.05

    def __post_init__(self) -> None:
        for name in (
            "gyro_noise_rad_s",
            "accel_noise_m_s2",
            "model_error_rad_s2",
            "model_error_time_s",
            "inertia_error",
            "inertia_error_time_s",
            "force_error_m_s2",
            "force_error_time_s",
            "reanchor_after_s",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"EkfTuning.{name} must be finite and > 0, got {v!r}")
        if not (isinstance(self.reset_after_samples, int) and self.reset_after_samples >= 1):
            raise ValueError(
                f"EkfTuning.reset_after_samples must be an integer >= 1, got "
                f"{self.reset_after_samples!r}"
            )
        if not 0.0 < self.gate_false_alarm < 1.0:
            raise ValueError(
                f"EkfTuning.gate_false_alarm must be in (0, 1), got {self.gate_false_alarm!r}"
            )

    @property
    def q_d(self) -> float:
        """Random-walk intensity of the unmodelled angular acceleration, (rad/s²)²/s."""
        return 2.0 * self.model_error_rad_s2**2 / self.model_error_time_s

    @property
    def q_k(self) -> float:
        """Random-walk intensity of the inverse-inertia error, 1/s."""
        return 2.0 * self.inertia_error**2 / self.inertia_error_time_s

    @property
    def q_b(self) -> float:
        """Random-walk intensity of the unmodelled specific force, (m/s²)²/s."""
        return 2.0 * self.force_error_m_s2**2 / self.force_error_time_s

    @property
    def gate_nis(self) -> float:
        """Largest normalised innovation squared a sample may have (3 degrees of freedom)."""
        return float(chi2.isf(self.gate_false_alarm, 3))


def _inertia(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    J = np.asarray(J, dtype=float)
    if J.shape != (3, 3) or not np.isfinite(J).all():
        raise ValueError(f"J must be a finite 3x3 inertia matrix (kg·m²), got shape {J.shape}")
    if not np.allclose(J, J.T) or np.linalg.eigvalsh(J).min() <= 0.0:
        raise ValueError("J must be symmetric positive definite: pass the nominal vehicle's J")
    return J, np.linalg.inv(J)


def angular_acceleration_model(
    w_body: np.ndarray, torque_nm: np.ndarray, J: np.ndarray, J_inv: np.ndarray
) -> np.ndarray:
    """Eq. 4: ``w_dot = J^-1 (tau - w × J w)``."""
    J_rows, J_inv_rows = (
        np.asarray(J, dtype=float).tolist(),
        np.asarray(J_inv, dtype=float).tolist(),
    )
    w = np.asarray(w_body, dtype=float).tolist()
    tau = np.asarray(torque_nm, dtype=float).tolist()
    return np.array(_eq4_floats(w, tau, J_rows, J_inv_rows))


def _eq4_floats(
    w: list[float], tau: list[float], J: _Rows3, J_inv: _Rows3
) -> tuple[float, float, float]:
    """:func:`angular_acceleration_model` on floats (J, J^-1 as lists of rows)."""
    w0, w1, w2 = w
    (a, b, c), (d, e, f), (g, h, i) = J
    jw0, jw1, jw2 = a * w0 + b * w1 + c * w2, d * w0 + e * w1 + f * w2, g * w0 + h * w1 + i * w2
    v0 = tau[0] - (w1 * jw2 - w2 * jw1)
    v1 = tau[1] - (w2 * jw0 - w0 * jw2)
    v2 = tau[2] - (w0 * jw1 - w1 * jw0)
    (a, b, c), (d, e, f), (g, h, i) = J_inv
    return a * v0 + b * v1 + c * v2, d * v0 + e * v1 + f * v2, g * v0 + h * v1 + i * v2


def angular_acceleration_jacobian(
    w_body: np.ndarray, J: np.ndarray, J_inv: np.ndarray
) -> np.ndarray:
    """d(w_dot)/dw of Eq. 4: ``J^-1 ([(J w)×] - [w×] J)``."""
    return J_inv @ (skew(J @ w_body) - skew(w_body) @ J)


def jacobian_basis(J: np.ndarray, J_inv: np.ndarray) -> np.ndarray:
    """The Jacobian of Eq. 4 is linear in w: ``angular_acceleration_jacobian(w) = B @ w`` with
    ``B[:, :, i]`` its value at the unit vector e_i (one product instead of five per step)."""
    return np.stack([angular_acceleration_jacobian(e, J, J_inv) for e in np.eye(3)], axis=-1)


class _RigidBodyEkf(ExtendedKalmanFilter):
    """filterpy EKF whose prior is the rigid-body model (Eq. 4) over a step of length ``h_s``."""

    def __init__(self) -> None:
        super().__init__(dim_x=9, dim_z=3)
        self.h_s = 0.0

    def predict_x(self, u: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        """Euler step of ``w`` with ``u`` the model acceleration ``J^-1 (tau - w × J w)``."""
        x = self.x.tolist()
        h = self.h_s
        x[0] += h * ((1.0 + x[6]) * u[0] + x[3])
        x[1] += h * ((1.0 + x[7]) * u[1] + x[4])
        x[2] += h * ((1.0 + x[8]) * u[2] + x[5])
        self.x = np.array(x)


def _nis3(y: Sequence[float], S: _Rows3) -> float:
    """``y^T S^-1 y`` for a symmetric positive definite 3x3 ``S`` (adjugate over determinant)."""
    (a, b, c), (_, d, e), (_, _, f) = S
    y0, y1, y2 = y
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * A + b * B + c * C
    D, E, F = a * f - c * c, b * c - a * e, a * d - b * b
    quad = A * y0 * y0 + D * y1 * y1 + F * y2 * y2 + 2.0 * (B * y0 * y1 + C * y0 * y2 + E * y1 * y2)
    return quad / det


def _hx(x: np.ndarray) -> np.ndarray:
    return x[:3]


def _h_jacobian(x: np.ndarray) -> np.ndarray:
    return _H_GYRO


class EkfEstimator(CountingEstimator):
    """Angular-rate/acceleration EKF plus specific-force filter behind the common interface
    (``estimators.common.Estimator``; the model is in the module docstring).

    Parameters
    ----------
    J : numpy.ndarray
        Nominal inertia, kg·m², 3x3 in body FRD (symmetric positive definite).
    mass_kg : float
        Nominal mass, kg (> 0).
    imu_rate_hz : float
        The IMU stream's nominal rate, Hz: longer steps are split into sub-steps of at most one
        period and counted as gaps.
    tuning : EkfTuning
        Measurement noise (per-sample standard deviations) and the size and time scale of what
        the model misses.
    motor_time_constant_s : float
        The motors' first-order lag, s (0: thrust follows the command at once).
    mixer : MixerGeometry, optional
        The nominal mixer (Eq. 64) whose per-motor limits clip the command before the lag;
        None: no limits.
    disturbance : DisturbanceTuning, optional
        Also estimate the external acceleration (``estimators.disturbance``, from the velocity,
        the accelerometer and the modelled thrust) into ``Estimate.a_ext_ned``, None until
        that filter has settled (``DisturbanceObserver.settled``); None: not.

    Raises
    ------
    ValueError
        For a non-finite or non-positive mass or rate, or an inertia that is not a finite,
        symmetric, positive-definite 3x3 matrix.
    """

    def __init__(
        self,
        J: np.ndarray,
        mass_kg: float,
        imu_rate_hz: float,
        tuning: EkfTuning,
        motor_time_constant_s: float = 0.0,
        mixer: MixerGeometry | None = None,
        disturbance: DisturbanceTuning | None = None,
    ) -> None:
        self._J, self._J_inv = _inertia(J)
        self._J_rows, self._J_inv_rows = self._J.tolist(), self._J_inv.tolist()
        self._jacobian_basis = jacobian_basis(self._J, self._J_inv)
        if not (math.isfinite(mass_kg) and mass_kg > 0):
            raise ValueError(f"mass_kg must be finite and > 0, got {mass_kg!r}")
        self._mass_kg = float(mass_kg)
        self._tuning = tuning
        self._lag = MotorLag(motor_time_constant_s)
        self._mixer = Mixer(mixer)
        super().__init__(imu_rate_hz)
        self._gate_nis = tuning.gate_nis
        self._r_gyro = tuning.gyro_noise_rad_s**2
        self._r_accel = tuning.accel_noise_m_s2**2
        self._ekf = _RigidBodyEkf()
        self._ekf.R = np.eye(3) * self._r_gyro
        self._ekf.x = np.zeros(9)
        self._F = np.eye(9)
        self._F_flat = self._F.reshape(-1)  # a view: F[:3, 3:6] and F[:3, 6:] are diagonal
        self._F_wk_diag = self._F_flat[6:27:10]  # view of the diagonal of F[:3, 6:]
        self._Q = np.zeros((9, 9))
        self._Q_flat = self._Q.reshape(-1)  # a view: Q is made of diagonal 3x3 blocks
        self._Q_h = -1.0
        self._b = (0.0, 0.0, 0.0)
        self._P_b = 0.0  # the same on every axis: same noise, same start
        self._gyro_ok = False
        self._accel_ok = False
        self._gyro_gated = 0
        self._accel_gated = 0
        self._u_act = np.zeros(4)
        self._push = (
            None if disturbance is None
            else DisturbanceObserver(mass_kg, disturbance, tuning.gate_nis)
        )  # fmt: skip

    @property
    def state(self) -> np.ndarray:
        """EKF state ``[w (rad/s), d (rad/s²), k (1)]``, a copy."""
        return self._ekf.x.copy()

    @property
    def covariance(self) -> np.ndarray:
        """EKF covariance, a copy."""
        return self._ekf.P.copy()

    # --- angular part -------------------------------------------------------------------------

    def _init_gyro(self, gyro: np.ndarray) -> None:
        t = self._tuning
        self._ekf.x = np.concatenate([gyro, np.zeros(6)])
        self._ekf.P = np.diag(
            [self._r_gyro] * 3 + [t.model_error_rad_s2**2] * 3 + [t.inertia_error**2] * 3
        )
        self._gyro_ok = True
        self._gyro_gated = 0

    def _reanchor(self, gyro: np.ndarray) -> None:
        """After a gap: take the rates from the gyro and keep d and k as they were. A rate error
        grown over a gap says little about d or k; left to the update it would shift them."""
        ekf = self._ekf
        x = ekf.x.copy()
        x[:3] = gyro
        P = ekf.P.copy()
        P[:3, :] = 0.0
        P[:, :3] = 0.0
        P[:3, :3] = ekf.R
        ekf.x, ekf.P = x, P
        self._gyro_gated = 0

    def _process_noise(self, h: float) -> np.ndarray:
        """Q of the random walks over a step ``h`` (d integrated into w); sets F's constant
        block d(w)/d(d) = h I for that step too."""
        if h != self._Q_h:
            # diagonals of the 3x3 blocks, on the flattened 9x9 (row i, column j at 9 i + j)
            self._F_flat[3:24:10] = h  # F[:3, 3:6] = h I
            q, Q = self._tuning.q_d, self._Q_flat
            Q[0:21:10] = q * h**3 / 3.0  # Q[:3, :3]
            Q[3:24:10] = Q[27:48:10] = q * h**2 / 2.0  # Q[:3, 3:6], Q[3:6, :3]
            Q[30:51:10] = q * h  # Q[3:6, 3:6]
            Q[60:81:10] = self._tuning.q_k * h  # Q[6:, 6:]
            self._Q_h = h
        return self._Q

    def _predict_gyro(self, dt: float, u_cmd: np.ndarray) -> None:
        n = max(1, math.ceil(dt / self._clock.period_s - 1e-9))
        h = dt / n
        ekf, F = self._ekf, self._F
        ekf.h_s = h
        ekf.Q = self._process_noise(h)
        for _ in range(n):
            u_mean, self._u_act = self._lag.step(self._u_act, u_cmd, h)
            x = ekf.x.tolist()
            A = self._jacobian_basis @ ekf.x[:3]  # == angular_acceleration_jacobian(w, J, J_inv)
            A *= np.array(((h * (1.0 + x[6]),), (h * (1.0 + x[7]),), (h * (1.0 + x[8]),)))
            A += _I3
            F[:3, :3] = A
            a_m = _eq4_floats(x[:3], u_mean[1:].tolist(), self._J_rows, self._J_inv_rows)
            self._F_wk_diag[:] = (h * a_m[0], h * a_m[1], h * a_m[2])
            ekf.F = F
            ekf.predict(u=a_m)

    def _update_gyro(self, gyro: np.ndarray | None) -> None:
        if gyro is None:
            self._rejected_gyro += 1
            return
        ekf = self._ekf
        x0, x1, x2 = ekf.x[:3].tolist()
        g0, g1, g2 = gyro.tolist()
        (a, b, c), (d, e, f), (g, h, i) = ekf.P[:3, :3].tolist()
        r = self._r_gyro  # ekf.R = r I
        S = [[a + r, b, c], [d, e + r, f], [g, h, i + r]]
        if _nis3((g0 - x0, g1 - x1, g2 - x2), S) > self._gate_nis:
            self._rejected_gyro += 1
            self._gyro_gated += 1
            if self._gyro_gated >= self._tuning.reset_after_samples:
                self._resets += 1
                self._init_gyro(gyro)
            return
        self._gyro_gated = 0
        ekf.update(gyro, _h_jacobian, _hx)

    # --- specific-force part ------------------------------------------------------------------

    def _f_model_z(self) -> float:
        """The modelled specific force ``-T/m`` along body z (zero along x and y)."""
        return -float(self._u_act[0]) / self._mass_kg

    def _init_accel(self, accel: np.ndarray) -> None:
        a0, a1, a2 = accel.tolist()
        self._b = (a0, a1, a2 - self._f_model_z())  # accel - f_model
        self._P_b = self._r_accel
        self._accel_ok = True
        self._accel_gated = 0

    def _filter_accel(self, dt: float, accel: np.ndarray | None) -> bool:
        """Take the accelerometer; whether it was (not refused, not gated)."""
        self._P_b = self._P_b + self._tuning.q_b * dt
        if accel is None:
            self._rejected_accel += 1
            return False
        a0, a1, a2 = accel.tolist()
        b0, b1, b2 = self._b
        y0, y1, y2 = a0 - b0, a1 - b1, a2 - self._f_model_z() - b2  # accel - f_model - b
        S = self._P_b + self._r_accel
        if (y0 * y0 + y1 * y1 + y2 * y2) / S > self._gate_nis:
            self._rejected_accel += 1
            self._accel_gated += 1
            if self._accel_gated >= self._tuning.reset_after_samples:
                self._resets += 1
                self._init_accel(accel)
                return True
            return False
        self._accel_gated = 0
        K = self._P_b / S
        self._b = (b0 + K * y0, b1 + K * y1, b2 + K * y2)
        self._P_b = (1.0 - K) * self._P_b
        return True

    # --- interface ----------------------------------------------------------------------------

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
        """Take one IMU sample and return the estimate at its time.

        Out-of-order samples are dropped (the last estimate is returned). No NaN or inf ever
        leaves: a sample whose processing fails numerically (a singular innovation covariance,
        an overflow from absurd inputs) or yields a non-finite estimate restarts the filter from
        the next good sample, counts a reset, and returns the last good estimate.

        Parameters
        ----------
        t_s : float
            The sample's stamp, s, sensor (vehicle) time; only differences are used.
        gyro_rad_s : numpy.ndarray
            Gyro reading, rad/s, body FRD (3,). Not finite or beyond ``GYRO_RANGE_RAD_S``:
            refused and counted in ``counters.rejected_gyro``.
        accel_m_s2 : numpy.ndarray
            Accelerometer reading (specific force, non-gravitational), m/s², body FRD (3,).
            Not finite or beyond ``ACCEL_RANGE_M_S2``: refused, ``counters.rejected_accel``.
        q : numpy.ndarray
            Attitude, unit quaternion body FRD to NED, scalar last ``[x, y, z, w]`` (4,).
        v_body : numpy.ndarray
            Velocity in body FRD, m/s (3,). Either not finite: the last good q and v_body are
            used and ``counters.bad_attitude`` counts it.
        torque_nm : numpy.ndarray
            Torque command held since the previous sample, N·m, body FRD (3,).
        thrust_n : float
            Collective thrust command held since the previous sample, N, along -z body.

        Returns
        -------
        Estimate
            Body rates (rad/s), angular acceleration (rad/s²) and body acceleration (m/s²),
            body FRD, at ``t_s``.

        Raises
        ------
        ValueError
            When the command is not finite: it comes from our own controller, so that is a bug.
        """
        last = self._last
        tau_cmd, thrust_cmd = command_vector(torque_nm, thrust_n)
        gyro = finite_vector(gyro_rad_s, 3, GYRO_RANGE_RAD_S)
        accel = finite_vector(accel_m_s2, 3, ACCEL_RANGE_M_S2)
        try:
            # Non-finite results are detected below: numpy need not warn about them on the way.
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                est = self._take_sample(t_s, gyro, accel, q, v_body, tau_cmd, thrust_cmd)
        except (np.linalg.LinAlgError, ZeroDivisionError, ValueError, OverflowError):
            est = None
        if est is None or not all_finite(est.w_body, est.w_dot_body, est.v_dot_body, self._ekf.P):
            self._resets += 1
            self._gyro_ok = self._accel_ok = False
            if not np.all(np.isfinite(self._u_act)):
                self._u_act = np.zeros(4)
            self._last = last
        return self._last

    def _take_sample(self, t_s, gyro, accel, q, v_body, tau_cmd, thrust_cmd) -> Estimate:
        dt = self._clock.step(float(t_s))
        if dt is None:
            return self._last
        self._samples += 1
        u_cmd = np.empty(4)
        u_cmd[0] = thrust_cmd
        u_cmd[1:] = tau_cmd
        u_cmd = self._mixer.applied(u_cmd)
        if self._gyro_ok:
            # A long gap re-anchors the rates from the gyro anyway: predict over at most
            # MAX_PREDICT_S, so a far-future stamp cannot make the sub-step loop run for ages.
            self._predict_gyro(min(dt, MAX_PREDICT_S), u_cmd)
            if dt > self._tuning.reanchor_after_s and gyro is not None:
                self._reanchor(gyro)
            else:
                self._update_gyro(gyro)
        else:
            self._u_act = self._lag.step(self._u_act, u_cmd, dt)[1]
            if gyro is not None:
                self._init_gyro(gyro)
            else:
                self._rejected_gyro += 1
        accel_taken = False
        if self._accel_ok:
            accel_taken = self._filter_accel(dt, accel)
        elif accel is not None:
            self._init_accel(accel)
            accel_taken = True
        else:
            self._rejected_accel += 1
        q_ok, v_ok = self._attitude.get(q, v_body)
        a_ext = None
        if self._push is not None:
            R = rotation_matrix(q_ok)
            self._push.update(dt, R @ v_ok, accel if accel_taken else None, R, self._u_act[0])
            if self._push.settled:
                a_ext = self._push.d_ned()
        x = self._ekf.x.tolist()
        w = x[:3]
        a0, a1, a2 = _eq4_floats(w, self._u_act[1:].tolist(), self._J_rows, self._J_inv_rows)
        w_dot = np.array(
            ((1.0 + x[6]) * a0 + x[3], (1.0 + x[7]) * a1 + x[4], (1.0 + x[8]) * a2 + x[5])
        )
        b0, b1, b2 = self._b
        f = (b0, b1, self._f_model_z() + b2)  # f_model + b
        v_dot = v_dot_body_floats(f, w, v_ok.tolist(), q_ok.tolist())
        self._last = Estimate(float(t_s), np.array(w), w_dot, np.array(v_dot), a_ext)
        return self._last
