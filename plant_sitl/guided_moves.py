"""Heading and speed commands of the guided moves (pure math, no I/O).

* :class:`FixedYaw`: ArduCopter's MAV_CMD_CONDITION_YAW (``ArduCopter/GCS_MAVLink_Copter.cpp``,
  ``handle_MAV_CMD_CONDITION_YAW``: param1 angle 0-360 deg, param2 turn rate deg/s, param3
  direction -1 counter-clockwise / +1 clockwise, param4 1 relative / 0 absolute; anything else
  FAILED), turned as ``Mode::AutoYaw::set_fixed_yaw`` (``ArduCopter/autoyaw.cpp``) turns it: a
  relative angle is an offset from the current heading in the direction given, an absolute one
  is reached the short way unless a direction forces the other; the rate is the one given,
  at most ATC_SLEW_YAW (none given: ATC_SLEW_YAW).
* :func:`speed_limited`: a position target flown at no more than a horizontal speed
  (ArduCopter's WPNAV_SPEED as MAV_CMD_DO_CHANGE_SPEED sets it in GUIDED,
  ``ModeGuided::set_speed_NE_ms``; PX4's cruising speed, ``Navigator::set_cruising_speed``):
  the position loop's target is moved no farther ahead than the speed over its gain.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from plant_sitl.autopilot import Setpoint

SLEW_YAW_DEG_S = 60.0
"""ArduCopter's ATC_SLEW_YAW default (6000 cdeg/s): the fastest fixed-yaw turn."""


def wrap_pi(angle_rad: float) -> float:
    """``angle_rad`` in [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def condition_yaw_refusal(angle_deg: float, relative: float) -> str | None:
    """Why ArduCopter answers FAILED to a CONDITION_YAW (None: it takes it): the angle outside
    0-360 degrees, or param4 neither 0 nor 1."""
    if not 0.0 <= angle_deg <= 360.0:
        return f"angle {angle_deg:g} deg is not within 0-360"
    if relative not in (0.0, 1.0):
        return f"param4 {relative:g} is neither 0 (absolute) nor 1 (relative)"
    return None


@dataclass(frozen=True)
class FixedYaw:
    """A heading being turned to: ``yaw_rad`` the heading commanded now, ``remaining_rad`` the
    signed turn still to do, at ``rate_rad_s``."""

    yaw_rad: float
    remaining_rad: float
    rate_rad_s: float

    @classmethod
    def from_command(
        cls,
        yaw_now_rad: float,
        angle_deg: float,
        rate_deg_s: float,
        direction: float,
        relative: bool,
        slew_max_deg_s: float = SLEW_YAW_DEG_S,
    ) -> FixedYaw:
        """The turn a CONDITION_YAW asks from heading ``yaw_now_rad`` (module docstring).

        Parameters
        ----------
        yaw_now_rad : float
            The heading commanded now.
        angle_deg, rate_deg_s, direction : float
            param1, param2 and param3 (direction < 0: counter-clockwise, > 0: clockwise).
        relative : bool
            param4 is 1.
        slew_max_deg_s : float
            ATC_SLEW_YAW, the rate used when ``rate_deg_s`` is not positive and the limit.

        Returns
        -------
        FixedYaw
            The turn, not yet started.
        """
        angle = math.radians(angle_deg)
        if relative:
            offset = angle if direction >= 0 else -angle
        else:
            offset = wrap_pi(angle - yaw_now_rad)
            if direction < 0 < offset:
                offset -= 2.0 * math.pi
            elif direction > 0 > offset:
                offset += 2.0 * math.pi
        rate = slew_max_deg_s if not rate_deg_s > 0.0 else min(slew_max_deg_s, rate_deg_s)
        return cls(float(yaw_now_rad), offset, math.radians(rate))

    def step(self, dt_s: float) -> FixedYaw:
        """The turn ``dt_s`` later."""
        turn = math.copysign(min(abs(self.remaining_rad), self.rate_rad_s * dt_s),
                             self.remaining_rad)  # fmt: skip
        return FixedYaw(wrap_pi(self.yaw_rad + turn), self.remaining_rad - turn, self.rate_rad_s)

    def applied(self, sp: Setpoint) -> Setpoint:
        """``sp`` flown with this heading."""
        return dataclasses.replace(sp, yaw_rad=self.yaw_rad, yaw_rate_rad_s=0.0)


def speed_limited(sp: Setpoint, p_ned, speed_m_s: float | None, k_p_per_s: float) -> Setpoint:
    """``sp`` with its horizontal position target no farther from ``p_ned`` than
    ``speed_m_s / k_p_per_s`` along the way to it, so that the P position loop asks at most
    ``speed_m_s`` (None: unchanged; a setpoint without a horizontal position or with a
    velocity: unchanged)."""
    x, y, z = sp.p_ned
    has_velocity = not all(math.isnan(c) for c in sp.v_ned)
    if speed_m_s is None or math.isnan(x) or math.isnan(y) or has_velocity:
        return sp
    dx, dy = x - float(p_ned[0]), y - float(p_ned[1])
    distance = math.hypot(dx, dy)
    reach = speed_m_s / k_p_per_s
    if distance <= reach:
        return sp
    scale = reach / distance
    carrot = (float(p_ned[0]) + dx * scale, float(p_ned[1]) + dy * scale, z)
    return dataclasses.replace(sp, p_ned=carrot)
