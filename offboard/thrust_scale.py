"""The thrust scale of the attitude and rate outputs, estimated in flight (pure, no I/O).

SET_ATTITUDE_TARGET's thrust is a fraction of the vehicle's maximum collective thrust; the
offboard computes thrust in newtons, so it needs that maximum. Before take-off it has only the
vehicle's hover thrust parameter (``offboard.prepare``), which may be wrong: PX4's
MPC_THR_HOVER is a setting the vehicle never updates (its hover thrust estimator only starts
from it), ArduCopter's MOT_THST_HOVER is learned but may not be yet, and neither says anything
about a motor curve the firmware does not compensate (PX4's THR_MDL_FAC left at 0 on motors
whose thrust grows with the square of the command).

:class:`ThrustScaleEstimator` measures it in flight, as PX4's hover thrust estimator does
(``mc_hover_thrust_estimator``: the accelerometer's vertical specific force against the thrust
allocated, airborne only, ``ZeroOrderHoverThrustEkf``'s linear thrust model): the collective
thrust the vehicle produced, ``m (-f_z)`` from the body-z specific force ``f_z`` (FRD, m/s²) and
the nominal mass, against the normalised thrust applied, by exponentially weighted least
squares of ``F = s T`` (time constant ``time_constant_s``), seeded by the parameter's scale
(one time constant of hover at the seed), within ``bounds`` times the seed. Samples on the
ground, below or above ``thrust_range`` (the vehicle clips, the motors saturate) or not finite
are not fused. On the ground the accelerometer says nothing of the thrust, but a vehicle that
stays there while asked for more than its weight has less thrust than the estimate says: then
the estimate is brought down toward ``m g / T`` (time constant ``ground_time_constant_s``) until
it lifts off, so that a take-off with a scale too high does not stall on the ground (PX4's
estimator fuses airborne samples only; this bound is the offboard's own). With a non-linear
net curve ``s`` is the secant at the thrust flown, which is what normalising the next commands
needs. The nominal mass is the controller's, so the scale is
the one that makes the controller's accelerations come true even when the true mass differs.

:func:`boost_precompensated`: ArduCopter in GUIDED divides a thrust given as thrust by the cosine
of the tilt (``AC_AttitudeControl_Multi::get_throttle_boosted``, unless ATC_ANGLE_BOOST is 0);
the paper's thrust is already the thrust along the body axis, so the offboard sends it times
that cosine and the vehicle applies what the controller asked.

:class:`ThrustFeed` joins them for the offboard's flight, one sample at a time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from offboard.control.position import GRAVITY_M_S2
from offboard.control.vec import rotation_from_quat

TIME_CONSTANT_S = 0.3
"""The estimate's memory (s): long against the motors' lag and the link's delay (10 ms here),
short against a take-off (whatever thrust error is left then, the controller's disturbance
estimate takes up and must later unlearn)."""
GROUND_TIME_CONSTANT_S = 0.3
"""How fast a vehicle held on the ground while asked for more than its weight brings the estimate
down (s): well inside the 1.5 s the take-off's no-response check allows."""
SCALE_BOUNDS = (0.5, 2.0)
"""The estimate stays within these multiples of the seed."""
THRUST_RANGE = (0.05, 0.95)
"""Normalised thrusts fused (outside: idle, clipped or saturating)."""


class ThrustScaleEstimator:
    """The maximum collective thrust (N) the attitude and rate outputs normalise by, estimated
    in flight (module docstring).

    Parameters
    ----------
    seed_n : float
        The scale from the vehicle's hover thrust parameter (N, > 0).
    mass_kg : float
        The controller's nominal mass (kg, > 0).
    time_constant_s : float
        The weighting's time constant (s, > 0).
    bounds : tuple of float
        The estimate's bounds as multiples of ``seed_n``.
    thrust_range : tuple of float
        The normalised thrusts that are fused.
    ground_time_constant_s : float
        The ground bound's time constant (s, > 0).
    """

    def __init__(self, seed_n: float, mass_kg: float, time_constant_s: float = TIME_CONSTANT_S,
                 bounds: tuple[float, float] = SCALE_BOUNDS,
                 thrust_range: tuple[float, float] = THRUST_RANGE,
                 ground_time_constant_s: float = GROUND_TIME_CONSTANT_S) -> None:  # fmt: skip
        for name, value in (("seed_n", seed_n), ("mass_kg", mass_kg),
                            ("time_constant_s", time_constant_s),
                            ("ground_time_constant_s", ground_time_constant_s)):  # fmt: skip
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not 0.0 < bounds[0] <= 1.0 <= bounds[1]:
            raise ValueError(f"bounds must bracket 1 and be > 0, got {bounds}")
        self.seed_n = float(seed_n)
        self.mass_kg = float(mass_kg)
        self.time_constant_s = float(time_constant_s)
        self.ground_time_constant_s = float(ground_time_constant_s)
        self.low_n, self.high_n = bounds[0] * self.seed_n, bounds[1] * self.seed_n
        self.thrust_range = thrust_range
        hover = min(max(self.mass_kg * GRAVITY_M_S2 / self.seed_n, thrust_range[0]), 1.0)
        self._ft = self.seed_n * hover * hover  # weighted mean of F T (N)
        self._tt = hover * hover  # weighted mean of T^2
        self.thrust_max_n = self.seed_n
        """The estimate (N at full thrust)."""
        self.fused_s = 0.0
        """Flight time fused so far (s)."""

    def update(self, dt_s: float, thrust: float, specific_force_z_m_s2: float,
               airborne: bool, grounded: bool = False) -> float:  # fmt: skip
        """Fuse one sample: over ``dt_s`` (s) the vehicle applied the normalised ``thrust`` and
        its accelerometer read ``specific_force_z_m_s2`` (body FRD z, negative when thrusting);
        ``airborne``: it flies; ``grounded``: it rests on the ground (module docstring).
        Returns the estimate (N)."""
        low, high = self.thrust_range
        if grounded and not airborne and dt_s > 0.0 and low < thrust <= 1.0:
            return self._held_on_ground(dt_s, thrust)
        usable = (airborne and dt_s > 0.0 and low < thrust < high
                  and math.isfinite(specific_force_z_m_s2) and math.isfinite(dt_s))  # fmt: skip
        if not usable:
            return self.thrust_max_n
        a = dt_s / (self.time_constant_s + dt_s)
        force_n = -self.mass_kg * specific_force_z_m_s2
        self._ft += a * (force_n * thrust - self._ft)
        self._tt += a * (thrust * thrust - self._tt)
        self.thrust_max_n = min(max(self._ft / self._tt, self.low_n), self.high_n)
        self.fused_s += dt_s
        return self.thrust_max_n

    def _held_on_ground(self, dt_s: float, thrust: float) -> float:
        at_most_n = self.mass_kg * GRAVITY_M_S2 / thrust
        if at_most_n < self.thrust_max_n:
            a = dt_s / (self.ground_time_constant_s + dt_s)
            lowered = self.thrust_max_n + a * (at_most_n - self.thrust_max_n)
            self.thrust_max_n = max(lowered, self.low_n)
            self._ft = self.thrust_max_n * self._tt  # the airborne fit starts from it
        return self.thrust_max_n


def boost_precompensated(thrust: float, cos_tilt: float) -> float:
    """The thrust to send ArduCopter (GUIDED, thrust as thrust, ATC_ANGLE_BOOST on) for it to
    apply ``thrust``: ``thrust * constrain(cos_tilt, 0.1, 1)``, the inverse of its angle boost
    wherever that is a pure boost (below 84 degrees of tilt, where its inverted-flight factor
    is 1)."""
    return thrust * min(max(cos_tilt, 0.1), 1.0)


def cos_tilt_of(q_xyzw) -> float:
    """The cosine of the tilt of a scalar-last attitude (body FRD to NED): R[2, 2]."""
    return rotation_from_quat(tuple(float(c) for c in q_xyzw))[8]


AIRBORNE_HEIGHT_M = 0.05
"""The in-flight estimate fuses samples this far above where the controller took over."""
GROUNDED_HEIGHT_M = 0.03
"""Within this of where the controller took over, still, the vehicle is taken as on the ground."""


@dataclass
class ThrustFeed:
    """The attitude and rate outputs' thrust, sample by sample: the scale that normalises it
    (the vehicle's parameter, then the in-flight :class:`ThrustScaleEstimator` when there is
    one), ArduCopter's angle boost pre-compensated, and what was found, for the end of the
    flight.

    Parameters
    ----------
    thrust_max_n : float
        The scale read before take-off (N at full thrust).
    source : str
        Where it came from, for the report ("MPC_THR_HOVER", "the nominal vehicle file").
    estimator : ThrustScaleEstimator or None
        The in-flight estimate (None: the scale stays ``thrust_max_n``).
    angle_boost : bool
        The vehicle divides the thrust by cos tilt (ArduCopter, ATC_ANGLE_BOOST).
    """

    thrust_max_n: float
    source: str
    estimator: ThrustScaleEstimator | None = None
    angle_boost: bool = False
    _applied: float = field(default=0.0, init=False)
    _stamp_s: float | None = field(default=None, init=False)
    _z_takeoff_m: float | None = field(default=None, init=False)

    def scale_n(self, t_s: float, z_ned_m: float, vz_ned_m_s: float, accel_z_m_s2: float,
                landed: bool) -> float:  # fmt: skip
        """The scale (N) for the sample at ``t_s``: the estimate fed with its body-z specific
        force and the thrust applied since the last one (airborne: not ``landed`` and
        ``AIRBORNE_HEIGHT_M`` above where the controller took over; grounded: within
        ``GROUNDED_HEIGHT_M`` of it, not moving up or down), or the parameter's."""
        est = self.estimator
        if est is None:
            return self.thrust_max_n
        if self._z_takeoff_m is None:
            self._z_takeoff_m = z_ned_m
        dt_s = 0.0 if self._stamp_s is None else t_s - self._stamp_s
        self._stamp_s = t_s
        airborne = not landed and z_ned_m < self._z_takeoff_m - AIRBORNE_HEIGHT_M
        grounded = z_ned_m > self._z_takeoff_m - GROUNDED_HEIGHT_M and abs(vz_ned_m_s) < 0.1
        return est.update(dt_s, self._applied, accel_z_m_s2, airborne, grounded)

    def sent(self, thrust: float, q_xyzw) -> float:
        """What to send for the normalised ``thrust`` the controller asked at attitude
        ``q_xyzw`` (times cos tilt where the vehicle boosts it); remembered as applied."""
        self._applied = thrust
        return boost_precompensated(thrust, cos_tilt_of(q_xyzw)) if self.angle_boost else thrust

    def report(self) -> str:
        """What the in-flight estimate found, for the end of the flight."""
        est = self.estimator
        if est is None:
            return f"thrust scale not estimated in flight: {self.thrust_max_n:.1f} N throughout"
        if est.fused_s <= 0.0:
            return f"thrust scale estimated in flight: no airborne sample, {est.seed_n:.1f} N kept"
        off = abs(est.seed_n - est.thrust_max_n) / est.seed_n * 100.0
        return (f"thrust scale estimated in flight: {est.thrust_max_n:.1f} N at full thrust "
                f"({self.source} said {est.seed_n:.1f} N: {off:.0f} % off; "
                f"{est.fused_s:.1f} s fused)")  # fmt: skip
