"""Reference trajectories (pure math): callables ``t_s -> Reference`` with analytic derivatives.

Every trajectory returns position, velocity, acceleration, jerk and snap in NED (m, s) and yaw
with its analytic rate and acceleration; nothing here is differentiated numerically
(conventions note 10). Yaw is returned wrapped to (-π, π]; its rates are those of the unwrapped
angle.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from offboard.control.types import Reference

Trajectory = Callable[[float], Reference]
"""Anything that maps a time (s) to a :class:`Reference`."""

_TWO_PI = 2.0 * math.pi
_MIN_SPEED2_M2_S2 = 1e-12
"""Below this squared horizontal speed the heading is undefined: yaw rates are reported as 0."""


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to (-π, π]."""
    wrapped = math.remainder(float(angle_rad), _TWO_PI)
    return math.pi if wrapped == -math.pi else wrapped


def _finite_vec3(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float).reshape(-1)
    if a.shape != (3,):
        raise ValueError(f"{name} must have 3 elements (NED, m), got shape {np.shape(x)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {a.tolist()}")
    return a


def _finite(x: float, name: str) -> float:
    v = float(x)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {x!r}")
    return v


def heading_and_rates(
    v_xy: tuple[float, float], a_xy: tuple[float, float], j_xy: tuple[float, float]
) -> tuple[float, float, float]:
    """Heading of the horizontal velocity and its analytic first two derivatives.

    ψ = atan2(v2, v1), which equals Eq. 65's 2 atan2(√(v1²+v2²) − v1, v2) modulo 2π;
    ψ̇ = (v1 a2 − v2 a1)/(v1² + v2²) and ψ̈ follows from the jerk by the quotient rule.
    At zero horizontal speed the heading is undefined: the rates are then reported as 0.
    """
    v1, v2 = v_xy
    a1, a2 = a_xy
    j1, j2 = j_xy
    yaw = wrap_angle(math.atan2(v2, v1))
    speed2 = v1 * v1 + v2 * v2
    if speed2 < _MIN_SPEED2_M2_S2:
        return yaw, 0.0, 0.0
    num = v1 * a2 - v2 * a1
    num_dot = v1 * j2 - v2 * j1
    speed2_dot = 2.0 * (v1 * a1 + v2 * a2)
    yaw_rate = num / speed2
    yaw_acc = (num_dot * speed2 - num * speed2_dot) / (speed2 * speed2)
    return yaw, yaw_rate, yaw_acc


@dataclass(frozen=True)
class Figure8:
    """The paper's "8-shaped" curve, Eq. 65, with τ = t − t0 measured from its start::

        p_d(τ) = [a_x cos(ωτ), a_y sin(2ωτ), a_z cos(ωτ)] + centre − [0, 0, altitude_offset]

    with ω = 2π/period. The defaults are Eq. 65's: amplitudes (2, 1, 1/3) m, ω = 3π/32 rad/s
    (period 64/3 s), centre (−2, 0, −1.13) m NED, so the curve starts at (0, 0, −0.797) m, right
    above the take-off point. ``altitude_offset_m`` > 0 raises the curve (the paper flew the
    slung-load experiment 0.3 m higher). Yaw is the heading of the horizontal velocity
    (Eq. 65's ψ_d) with analytic rates.
    """

    t0_s: float = 10.0
    centre_ned: Sequence[float] = (-2.0, 0.0, -1.13)
    amplitude_m: Sequence[float] = (2.0, 1.0, 1.0 / 3.0)
    period_s: float = 64.0 / 3.0
    altitude_offset_m: float = 0.0
    _c: np.ndarray = field(init=False, repr=False, compare=False)
    _a: np.ndarray = field(init=False, repr=False, compare=False)
    _w: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _finite(self.t0_s, "t0_s")
        centre = _finite_vec3(self.centre_ned, "centre_ned")
        amp = _finite_vec3(self.amplitude_m, "amplitude_m")
        period = _finite(self.period_s, "period_s")
        if period <= 0.0:
            raise ValueError(f"period_s must be > 0, got {self.period_s}")
        offset = _finite(self.altitude_offset_m, "altitude_offset_m")
        object.__setattr__(self, "centre_ned", tuple(centre.tolist()))
        object.__setattr__(self, "amplitude_m", tuple(amp.tolist()))
        object.__setattr__(self, "_c", centre - np.array([0.0, 0.0, offset]))
        object.__setattr__(self, "_a", amp)
        object.__setattr__(self, "_w", _TWO_PI / period)

    def __call__(self, t_s: float) -> Reference:
        w = self._w
        wt = w * (float(t_s) - self.t0_s)
        c, s = math.cos(wt), math.sin(wt)
        c2, s2 = math.cos(2.0 * wt), math.sin(2.0 * wt)
        ax, ay, az = self._a
        w2, w3, w4 = w * w, w * w * w, w * w * w * w
        # x and z follow cos(ωτ), y follows sin(2ωτ); derivatives up to snap in closed form.
        v1, v2 = -ax * w * s, 2.0 * ay * w * c2
        a1, a2 = -ax * w2 * c, -4.0 * ay * w2 * s2
        j1, j2 = ax * w3 * s, -8.0 * ay * w3 * c2
        p = self._c + np.array([ax * c, ay * s2, az * c])
        v = np.array([v1, v2, -az * w * s])
        a = np.array([a1, a2, -az * w2 * c])
        j = np.array([j1, j2, az * w3 * s])
        snap = np.array([ax * w4 * c, 16.0 * ay * w4 * s2, az * w4 * c])
        yaw, yaw_rate, yaw_acc = heading_and_rates((v1, v2), (a1, a2), (j1, j2))
        return Reference(
            p=p, v=v, a=a, jerk=j, snap=snap, yaw=yaw, yaw_rate=yaw_rate, yaw_acc=yaw_acc
        )


@dataclass(frozen=True)
class Hover:
    """Hold a fixed position (m, NED) and yaw (rad)."""

    p_ned: Sequence[float]
    yaw: float = 0.0
    _p: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = _finite_vec3(self.p_ned, "p_ned")
        object.__setattr__(self, "p_ned", tuple(p.tolist()))
        object.__setattr__(self, "yaw", wrap_angle(_finite(self.yaw, "yaw")))
        object.__setattr__(self, "_p", p)

    def __call__(self, t_s: float) -> Reference:
        return Reference(p=self._p.copy(), yaw=self.yaw)


# Smootherstep of order 9, s(x) = 126x^5 - 420x^6 + 540x^7 - 315x^8 + 70x^9: s(0) = 0, s(1) = 1
# and its first four derivatives vanish at both ends (C4 rest-to-rest). Coefficients low to high;
# the derivative polynomials are exact (coefficient arithmetic, not finite differences).
_SMOOTHERSTEP = np.polynomial.Polynomial([0, 0, 0, 0, 0, 126, -420, 540, -315, 70])
_SMOOTHERSTEP_DERIVS = tuple(tuple(float(c) for c in _SMOOTHERSTEP.deriv(k).coef) for k in range(5))
SMOOTHERSTEP_PEAK_RATE = 630.0 / 256.0
"""max s'(x) = s'(1/2) = 630/256: peak speed of a SmoothMove over its mean speed."""


def _horner(coef: tuple[float, ...], x: float) -> float:
    acc = 0.0
    for c in reversed(coef):
        acc = acc * x + c
    return acc


def smootherstep(x: float) -> tuple[float, float, float, float, float]:
    """s(x) and its first four derivatives with respect to x, x clipped to [0, 1]."""
    if x <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    if x >= 1.0:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    return tuple(_horner(c, x) for c in _SMOOTHERSTEP_DERIVS)  # type: ignore[return-value]


@dataclass(frozen=True)
class SmoothMove:
    """Rest-to-rest move from p0 (yaw0) at t0 to p1 (yaw1) at t1 along a straight line.

    p(t) = p0 + s(x) (p1 − p0) with x = (t − t0)/(t1 − t0) and s the 9th-order smootherstep, so
    velocity, acceleration, jerk and snap are zero at both ends. Yaw turns by the shortest angle
    with the same profile. Before t0 it holds the start, after t1 the end.
    """

    t0_s: float
    t1_s: float
    p0_ned: Sequence[float]
    p1_ned: Sequence[float]
    yaw0: float = 0.0
    yaw1: float = 0.0
    _p0: np.ndarray = field(init=False, repr=False, compare=False)
    _dp: np.ndarray = field(init=False, repr=False, compare=False)
    _dyaw: float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t0 = _finite(self.t0_s, "t0_s")
        t1 = _finite(self.t1_s, "t1_s")
        if t1 <= t0:
            raise ValueError(f"SmoothMove needs t1_s > t0_s, got t0_s={t0}, t1_s={t1}")
        p0 = _finite_vec3(self.p0_ned, "p0_ned")
        p1 = _finite_vec3(self.p1_ned, "p1_ned")
        yaw0 = wrap_angle(_finite(self.yaw0, "yaw0"))
        yaw1 = wrap_angle(_finite(self.yaw1, "yaw1"))
        object.__setattr__(self, "p0_ned", tuple(p0.tolist()))
        object.__setattr__(self, "p1_ned", tuple(p1.tolist()))
        object.__setattr__(self, "yaw0", yaw0)
        object.__setattr__(self, "yaw1", yaw1)
        object.__setattr__(self, "_p0", p0)
        object.__setattr__(self, "_dp", p1 - p0)
        object.__setattr__(self, "_dyaw", wrap_angle(yaw1 - yaw0))

    @property
    def duration_s(self) -> float:
        return self.t1_s - self.t0_s

    def __call__(self, t_s: float) -> Reference:
        T = self.t1_s - self.t0_s
        s0, s1, s2, s3, s4 = smootherstep((float(t_s) - self.t0_s) / T)
        d1, d2, d3, d4 = s1 / T, s2 / T**2, s3 / T**3, s4 / T**4
        dp, dyaw = self._dp, self._dyaw
        return Reference(
            p=self._p0 + s0 * dp,
            v=d1 * dp,
            a=d2 * dp,
            jerk=d3 * dp,
            snap=d4 * dp,
            yaw=wrap_angle(self.yaw0 + s0 * dyaw),
            yaw_rate=d1 * dyaw,
            yaw_acc=d2 * dyaw,
        )


def _deriv_rows(c: np.ndarray, order: int) -> np.ndarray:
    """Coefficients (low to high, one column per axis) of the ``order``-th derivative."""
    return np.polynomial.polynomial.polyder(c, order, axis=0) if order else c


@dataclass(frozen=True)
class SmoothStop:
    """Brings a moving reference to rest in ``duration_s``, continuously up to snap.

    Per axis a polynomial of degree 8 in τ = t − t0 matches the position, velocity,
    acceleration, jerk and snap of ``start`` at τ = 0 and has zero velocity, acceleration, jerk
    and snap at τ = duration; where it stops follows from those conditions (``end_ned``). Yaw
    is a quartic matching yaw, rate and acceleration at the start, with zero rate and
    acceleration at the end. After the stop it holds the end point.
    """

    t0_s: float
    duration_s: float
    start: Reference
    _c: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)
    _cy: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _finite(self.t0_s, "t0_s")
        T = _finite(self.duration_s, "duration_s")
        if T <= 0.0:
            raise ValueError(f"duration_s must be > 0, got {self.duration_s}")
        r = self.start
        given = np.array([r.p, r.v, r.a / 2.0, r.jerk / 6.0, r.snap / 24.0])  # c0..c4, (5, 3)
        if not np.all(np.isfinite(given)):
            raise ValueError("the start reference of a SmoothStop must be finite")
        # Rows r = 1..4: d^r/dτ^r of sum c_k τ^k at τ = T vanishes; unknowns c5..c8.
        fall = [
            [math.perm(k, order) * T ** (k - order) for k in range(9)] for order in (1, 2, 3, 4)
        ]
        A = np.array(fall)
        rhs = -A[:, :5] @ given
        coef = np.vstack([given, np.linalg.solve(A[:, 5:], rhs)])
        yaw_given = np.array([r.yaw, r.yaw_rate, r.yaw_acc / 2.0])
        Ay = np.array([[3 * T**2, 4 * T**3], [6 * T, 12 * T**2]])
        rhs_y = -np.array([yaw_given[1] + 2 * yaw_given[2] * T, 2 * yaw_given[2]])
        yaw_coef = np.concatenate([yaw_given, np.linalg.solve(Ay, rhs_y)])
        object.__setattr__(self, "_c", tuple(_deriv_rows(coef, k) for k in range(5)))
        object.__setattr__(self, "_cy", tuple(_deriv_rows(yaw_coef, k) for k in range(3)))

    @property
    def t1_s(self) -> float:
        return self.t0_s + self.duration_s

    @property
    def end_ned(self) -> np.ndarray:
        """Where the reference comes to rest (m, NED)."""
        return np.polynomial.polynomial.polyval(self.duration_s, self._c[0])

    @property
    def yaw_end(self) -> float:
        """Heading at rest (rad), wrapped."""
        return wrap_angle(np.polynomial.polynomial.polyval(self.duration_s, self._cy[0]))

    def __call__(self, t_s: float) -> Reference:
        tau = min(max(float(t_s) - self.t0_s, 0.0), self.duration_s)
        pv = np.polynomial.polynomial.polyval
        p, v, a, j, s = (pv(tau, c) for c in self._c)
        yaw, yaw_rate, yaw_acc = (float(pv(tau, c)) for c in self._cy)
        if float(t_s) - self.t0_s >= self.duration_s:
            v, a, j, s = (np.zeros(3) for _ in range(4))
            yaw_rate = yaw_acc = 0.0
        return Reference(p=p, v=v, a=a, jerk=j, snap=s, yaw=wrap_angle(yaw), yaw_rate=yaw_rate,
                         yaw_acc=yaw_acc)  # fmt: skip


@dataclass(frozen=True)
class Delayed:
    """``trajectory`` flown ``delay_s`` later: at time t it gives ``trajectory(t - delay_s)``
    (a negative delay flies it earlier)."""

    trajectory: Trajectory
    delay_s: float

    def __post_init__(self) -> None:
        _finite(self.delay_s, "delay_s")

    def __call__(self, t_s: float) -> Reference:
        return self.trajectory(t_s - self.delay_s)


@dataclass(frozen=True)
class Piecewise:
    """Trajectory made of segments ``[(t_start_s, trajectory), ...]``, start times increasing.

    At time t the segment with the latest start ≤ t is evaluated (each segment sees absolute
    time); before the first start the first segment is used.
    """

    segments: Sequence[tuple[float, Trajectory]]
    _starts: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _trajs: tuple[Trajectory, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        segs = tuple((float(t), traj) for t, traj in self.segments)
        if not segs:
            raise ValueError("Piecewise needs at least one (t_start_s, trajectory) segment")
        starts = tuple(t for t, _ in segs)
        for t in starts:
            _finite(t, "segment start time")
        if any(b <= a for a, b in itertools.pairwise(starts)):
            raise ValueError(f"segment start times must strictly increase, got {list(starts)}")
        for _, traj in segs:
            if not callable(traj):
                raise TypeError(f"segment {traj!r} is not a trajectory (callable t_s -> Reference)")
        object.__setattr__(self, "segments", segs)
        object.__setattr__(self, "_starts", starts)
        object.__setattr__(self, "_trajs", tuple(traj for _, traj in segs))

    @property
    def start_times_s(self) -> tuple[float, ...]:
        return self._starts

    def segment_at(self, t_s: float) -> Trajectory:
        """The segment that is active at ``t_s``."""
        i = bisect.bisect_right(self._starts, t_s) - 1
        return self._trajs[max(i, 0)]

    def __call__(self, t_s: float) -> Reference:
        return self.segment_at(t_s)(t_s)

    def then(self, t_start_s: float, traj: Trajectory) -> Piecewise:
        """A new Piecewise with ``traj`` appended from ``t_start_s``."""
        return Piecewise((*self.segments, (t_start_s, traj)))

    def until(self, t_s: float) -> Piecewise:
        """A new Piecewise keeping only the segments that start before ``t_s``."""
        kept = tuple(seg for seg in self.segments if seg[0] < t_s)
        return Piecewise(kept or self.segments[:1])
