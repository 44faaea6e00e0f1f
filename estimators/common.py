"""What every estimator shares: the value it returns, its counters and the sample clock.

All estimators take one IMU sample at a time (with the attitude, body velocity and last command
that go with it) and return an :class:`Estimate`. Time comes from the sensor stamps only
(docs/conventions.md, time): the clock below turns them into steps and counts what is wrong
with them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

# A step longer than this many nominal sample periods counts as a gap (a dropped sample or more).
GAP_PERIODS = 1.5


@dataclass(frozen=True)
class Estimate:
    """What an estimator gives the controller for one sample.

    Attributes
    ----------
    t_s : float
        Sensor (vehicle) time the estimate is valid at, s.
    w_body : numpy.ndarray
        Body rates, rad/s, body FRD (3,).
    w_dot_body : numpy.ndarray
        Angular acceleration, rad/s², body FRD (3,).
    v_dot_body : numpy.ndarray
        Body acceleration, the time derivative of the body-frame velocity (Eq. 2), m/s², body
        FRD (3,).
    a_ext_ned : numpy.ndarray or None
        The external acceleration, m/s², NED (3,): what pushes the vehicle besides gravity and
        its thrust (a load, a thrust loss, wind, drag, a mixer's bias;
        ``estimators.disturbance``). None from an estimator without a thrust model.
    """

    t_s: float
    w_body: np.ndarray
    w_dot_body: np.ndarray
    v_dot_body: np.ndarray
    a_ext_ned: np.ndarray | None = None


@dataclass(frozen=True)
class EstimatorCounters:
    """What an estimator refused or noticed so far.

    ``rejected_gyro`` / ``rejected_accel``: samples not used (not finite, beyond the sensor's
    range, or outside the innovation gate); ``gaps``: steps longer than ``GAP_PERIODS`` nominal
    periods; ``out_of_order``: samples whose stamp was not after the previous one (dropped);
    ``resets``: re-initialisations after a run of gated samples; ``bad_attitude``: samples
    whose q or v_body was not finite (the last good ones were used)."""

    samples: int = 0
    rejected_gyro: int = 0
    rejected_accel: int = 0
    gaps: int = 0
    out_of_order: int = 0
    resets: int = 0
    bad_attitude: int = 0


class Estimator(Protocol):
    """The interface the simulation and the offboard process fly with
    (``offboard.inputs.state_from_telemetry`` calls it once per sample).

    Attributes
    ----------
    counters : EstimatorCounters
        What the estimator refused or noticed so far.
    """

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
        """Take one sample and return the estimate at its time.

        Parameters
        ----------
        t_s : float
            The sample's stamp, s, sensor (vehicle) time.
        gyro_rad_s : numpy.ndarray
            Gyro reading, rad/s, body FRD (3,).
        accel_m_s2 : numpy.ndarray
            Accelerometer reading (specific force), m/s², body FRD (3,).
        q : numpy.ndarray
            Attitude, unit quaternion body FRD to NED, scalar last ``[x, y, z, w]`` (4,).
        v_body : numpy.ndarray
            Velocity in body FRD, m/s (3,).
        torque_nm : numpy.ndarray
            Torque command applied since the last sample, N·m, body FRD (3,).
        thrust_n : float
            Collective thrust command applied since the last sample, N, along -z body.

        Returns
        -------
        Estimate
            w (rad/s), w_dot (rad/s²) and v_dot (m/s²), body FRD, at ``t_s``.
        """
        ...

    @property
    def counters(self) -> EstimatorCounters: ...


GYRO_RANGE_RAD_S = math.radians(4000.0)
ACCEL_RANGE_M_S2 = 32 * 9.80665
"""The widest full-scale ranges of the MEMS IMUs flight controllers carry (±4000 °/s, ±32 g):
a reading beyond them is not a measurement, and is refused like a NaN."""


def finite_vector(x: np.ndarray, n: int, limit: float = math.inf) -> np.ndarray | None:
    """``x`` as a float array of ``n`` elements, or None when any element is not finite or
    lies outside ``±limit``."""
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        a = a.reshape(-1)
        if a.shape != (n,):
            raise ValueError(f"expected {n} elements, got shape {np.shape(x)}")
    values = a.tolist()
    if not all(map(math.isfinite, values)):
        return None
    return a if max(map(abs, values)) <= limit else None


def all_finite(*arrays: np.ndarray) -> bool:
    """Whether every element of ``arrays`` is finite: one sum of all, since a NaN or an inf
    anywhere makes the total NaN or infinite (so does a total past 1.8e308 of finite values,
    which no estimate reaches: such a sample is refused, the safe side). The sum is Python's
    over the elements as floats, which neither warns nor raises (inf - inf is NaN) and, for
    the few elements of an estimate, takes a fraction of numpy's per-call cost."""
    total = 0.0
    for a in arrays:
        total += sum(a.reshape(-1).tolist())
    return math.isfinite(total)


def command_vector(torque_nm: np.ndarray, thrust_n: float) -> tuple[np.ndarray, float]:
    """Validate the command: it comes from our own controller, so non-finite is a bug."""
    tau = np.asarray(torque_nm, dtype=float)
    if tau.shape != (3,):
        tau = tau.reshape(-1)
    if tau.shape != (3,) or not all(map(math.isfinite, [*tau.tolist(), thrust_n])):
        raise ValueError(
            f"command must be a finite 3-vector torque and a finite thrust, got torque_nm={tau!r}"
            f" thrust_n={thrust_n!r}: check the controller output before feeding the estimator"
        )
    return tau, float(thrust_n)


class SampleClock:
    """Turns sensor stamps into steps, counting gaps and out-of-order stamps."""

    def __init__(self, imu_rate_hz: float) -> None:
        if not (math.isfinite(imu_rate_hz) and imu_rate_hz > 0):
            raise ValueError(f"imu_rate_hz must be finite and > 0, got {imu_rate_hz!r}")
        self.period_s = 1.0 / imu_rate_hz
        self.t_last_s: float | None = None
        self.gaps = 0
        self.out_of_order = 0

    def step(self, t_s: float) -> float | None:
        """The step since the previous accepted stamp (0.0 for the first sample), or None when
        the stamp is not after it (the sample must then be dropped)."""
        if not math.isfinite(t_s):
            self.out_of_order += 1
            return None
        if self.t_last_s is None:
            self.t_last_s = t_s
            return 0.0
        dt = t_s - self.t_last_s
        if dt <= 0.0:
            self.out_of_order += 1
            return None
        if dt > GAP_PERIODS * self.period_s:
            self.gaps += 1
        self.t_last_s = t_s
        return dt


class AttitudeHold:
    """Keeps the last finite attitude and body velocity for samples that lack them."""

    def __init__(self) -> None:
        self.q = np.array([0.0, 0.0, 0.0, 1.0])
        self.v_body = np.zeros(3)
        self.bad = 0

    def get(self, q: np.ndarray, v_body: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        qq = finite_vector(q, 4)
        vv = finite_vector(v_body, 3)
        if qq is None or vv is None or not any(qq.tolist()):
            self.bad += 1
        else:
            self.q, self.v_body = qq, vv
        return self.q, self.v_body


class CountingEstimator:
    """Bookkeeping every estimator shares: the sample clock, the last good attitude, the
    counters of what it refused, and the last estimate it gave."""

    def __init__(self, imu_rate_hz: float) -> None:
        self._clock = SampleClock(imu_rate_hz)
        self._attitude = AttitudeHold()
        self._samples = 0
        self._rejected_gyro = 0
        self._rejected_accel = 0
        self._resets = 0
        self._last = Estimate(0.0, np.zeros(3), np.zeros(3), np.zeros(3))

    @property
    def counters(self) -> EstimatorCounters:
        return EstimatorCounters(
            samples=self._samples,
            rejected_gyro=self._rejected_gyro,
            rejected_accel=self._rejected_accel,
            gaps=self._clock.gaps,
            out_of_order=self._clock.out_of_order,
            resets=self._resets,
            bad_attitude=self._attitude.bad,
        )
