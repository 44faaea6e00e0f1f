"""PX4's orbit (MAV_CMD_DO_ORBIT; the navigation state ORBIT, reported as POSCTL with the sub
mode ORBIT), as its flight task flies it (pure math, no I/O).

What ``src/modules/flight_mode_manager/tasks/Orbit/FlightTaskOrbit.cpp`` does, in small:

* entered, the orbit is 1 m (the smallest radius) at 1 m/s clockwise about where the vehicle is,
  facing the centre (``FlightTaskOrbit::activate``);
* MAV_CMD_DO_ORBIT (``FlightTaskOrbit::applyCommandParameters``): param1 the radius, its sign the
  direction (positive clockwise seen from above); param2 the speed; param3 the yaw behaviour;
  param5/6 the centre (latitude, longitude), param7 its altitude AMSL; each NaN keeps what the
  orbit had. A radius outside 1 m .. MC_ORBIT_RAD_MAX is refused ("Orbit radius limit
  exceeded"); the speed is bounded by 10 m/s and by the centripetal acceleration
  v^2 / r < 2 m/s^2 (``_sanitizeParams``: the speed gives way, not the radius);
* away from the circle (more than 2 m off the radius, or off the centre's altitude by more than
  NAV_MC_ALT_RAD) it flies to the nearest point of the circle facing the centre
  (``_generate_circle_approach_setpoints``); on it, the tangential velocity plus the radius
  error as a radial velocity, and the centripetal acceleration as feed-forward
  (``_generate_circle_setpoints``); the heading as ``_generate_circle_yaw_setpoints``: 0 front to
  the centre, 1 the heading it had when commanded, 2 uncontrolled (held here), 3 front along the
  tangent, 4 the pilot's (none here: held).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plant_sitl.autopilot import Setpoint

RADIUS_MIN_M = 1.0
RADIUS_MAX_M = 1000.0  # [MC_ORBIT_RAD_MAX]
SPEED_MAX_M_S = 10.0
ACCEL_MAX_M_S2 = 2.0
ON_CIRCLE_M = 2.0
ALT_ACCEPTANCE_M = 0.8  # [NAV_MC_ALT_RAD]

FRONT_TO_CENTER, HOLD_INITIAL_HEADING, UNCONTROLLED, FRONT_TANGENT, RC_CONTROLLED = range(5)

RADIUS_REFUSAL = "Orbit radius limit exceeded"
"""PX4's critical text for a radius out of range."""


@dataclass(frozen=True)
class Orbit:
    """An orbit: centre (NED, m), radius (m), signed speed (m/s, positive clockwise), yaw
    behaviour (MAVLink ORBIT_YAW_BEHAVIOUR) and the heading held by behaviour 1 (rad)."""

    center_ned: tuple[float, float, float]
    radius_m: float = RADIUS_MIN_M
    velocity_m_s: float = 1.0
    yaw_behaviour: int = FRONT_TO_CENTER
    initial_yaw_rad: float = 0.0

    @classmethod
    def entered(cls, p_ned, yaw_rad: float) -> Orbit:
        """The orbit of a vehicle that has just entered ORBIT at ``p_ned``."""
        return cls(tuple(float(c) for c in p_ned), initial_yaw_rad=float(yaw_rad))

    def commanded(
        self,
        radius_m: float,
        velocity_m_s: float,
        yaw_behaviour: float,
        center_ned: tuple[float, float, float],
        yaw_now_rad: float,
    ) -> Orbit:
        """This orbit changed by a DO_ORBIT (module docstring); NaN: kept.

        Parameters
        ----------
        radius_m, velocity_m_s, yaw_behaviour : float
            param1 (signed), param2 and param3.
        center_ned : tuple of float
            The centre from params 5-7, NaN where not given.
        yaw_now_rad : float
            The heading now, which behaviour 1 holds.

        Returns
        -------
        Orbit
            The new orbit.

        Raises
        ------
        ValueError
            :data:`RADIUS_REFUSAL` for a radius outside 1 m .. MC_ORBIT_RAD_MAX.
        """
        clockwise, radius, speed = self.velocity_m_s > 0.0, self.radius_m, abs(self.velocity_m_s)
        if math.isfinite(radius_m):
            clockwise, radius = radius_m > 0.0, abs(radius_m)
        if math.isfinite(velocity_m_s):
            speed = velocity_m_s
        if not RADIUS_MIN_M <= radius <= RADIUS_MAX_M:
            raise ValueError(RADIUS_REFUSAL)
        velocity = max(-SPEED_MAX_M_S, min(SPEED_MAX_M_S, speed if clockwise else -speed))
        if velocity * velocity >= ACCEL_MAX_M_S2 * radius:
            velocity = math.copysign(math.sqrt(ACCEL_MAX_M_S2 * radius), velocity)
        behaviour = int(yaw_behaviour) if math.isfinite(yaw_behaviour) else self.yaw_behaviour
        center = tuple(n if math.isfinite(n) else o
                       for n, o in zip(center_ned, self.center_ned, strict=True))  # fmt: skip
        return Orbit(center, radius, velocity, behaviour, float(yaw_now_rad))

    def on_circle(self, p_ned) -> bool:
        """Within 2 m of the radius and NAV_MC_ALT_RAD of the centre's altitude."""
        cx, cy, cz = self.center_ned
        d = math.hypot(float(p_ned[0]) - cx, float(p_ned[1]) - cy)
        return abs(d - self.radius_m) < ON_CIRCLE_M and abs(float(p_ned[2]) - cz) < ALT_ACCEPTANCE_M

    def setpoint(self, p_ned) -> Setpoint:
        """What the loops fly now, for the vehicle at ``p_ned`` (module docstring)."""
        cx, cy, cz = self.center_ned
        rx, ry = float(p_ned[0]) - cx, float(p_ned[1]) - cy
        d = math.hypot(rx, ry)
        ux, uy = (rx / d, ry / d) if d > 1e-6 else (1.0, 0.0)
        to_center_yaw = math.atan2(-ry, -rx)
        if not self.on_circle(p_ned):
            p = (cx + ux * self.radius_m, cy + uy * self.radius_m, cz)
            return Setpoint(p, yaw_rad=to_center_yaw)
        v, r = self.velocity_m_s, self.radius_m
        radial = r - d
        vel = (-uy * v + ux * radial, ux * v + uy * radial, math.nan)
        acc = (-ux * v * v / r, -uy * v * v / r, math.nan)
        yaw, yaw_rate = math.nan, 0.0
        if self.yaw_behaviour == HOLD_INITIAL_HEADING:
            yaw = self.initial_yaw_rad
        elif self.yaw_behaviour == FRONT_TANGENT:
            sign = 1.0 if v > 0.0 else -1.0
            yaw, yaw_rate = math.atan2(sign * rx, -sign * ry), v / r
        elif self.yaw_behaviour not in (UNCONTROLLED, RC_CONTROLLED):
            yaw, yaw_rate = to_center_yaw, v / r
        return Setpoint((math.nan, math.nan, cz), vel, acc, yaw, yaw_rate)
