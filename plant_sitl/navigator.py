"""What the built-in modes fly: PX4's navigator, in small (pure math, no I/O).

Each mode becomes a :class:`~plant_sitl.autopilot.Setpoint` for the position loops, recomputed
every tick from the vehicle's estimate:

* POSCTL (no sticks), MANUAL (no sticks: treated as POSCTL) and AUTO.LOITER hold the position
  and heading where the mode was entered;
* AUTO.TAKEOFF climbs straight up at ``takeoff_speed_m_s`` to the take-off altitude above the
  ground it left (:func:`takeoff_altitude`: what each PX4 release makes of NAV_TAKEOFF's), then
  hands over to AUTO.LOITER (as PX4);
* AUTO.RTL climbs to ``rtl_return_alt_m`` above home (or stays higher), flies home at the
  horizontal speed limit and then lands: the mode becomes AUTO.LAND (PX4 stays in AUTO.RTL
  while it lands; the landing and the disarm are the same);
* AUTO.LAND descends at the landing speed where the mode was entered.

Home is where the vehicle armed (as PX4 sets it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant_sitl.autopilot import Setpoint
from quadlink import px4

TAKEOFF = (px4.MAIN_AUTO, px4.SUB_AUTO_TAKEOFF)
LOITER = (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)
RTL = (px4.MAIN_AUTO, px4.SUB_AUTO_RTL)
LAND = (px4.MAIN_AUTO, px4.SUB_AUTO_LAND)
MISSION = (px4.MAIN_AUTO, px4.SUB_AUTO_MISSION)
"""AUTO.MISSION (ArduCopter's AUTO): flown by ``plant_sitl.mission_exec``, not here."""
ALTITUDE_ACCEPTANCE_M = 0.1
"""Take-off done, RTL climb done: within this of the target altitude."""
HOME_ACCEPTANCE_M = 0.3
"""RTL over home: within this horizontally."""


def takeoff_altitude(
    requested_amsl: float | None, here_amsl: float, min_alt_m: float, raises_to_minimum: bool
) -> tuple[float, list[tuple[str, str]]]:
    """The altitude (m AMSL) AUTO.TAKEOFF climbs to, and the navigator's messages about it
    (``(level, text)``, level "info" or "critical"), as PX4's ``Takeoff::set_takeoff_position``
    (``src/modules/navigator/takeoff.cpp``) picks it.

    Parameters
    ----------
    requested_amsl : float or None
        NAV_TAKEOFF's param7 (None: not given, NaN in MAVLink).
    here_amsl : float
        The vehicle's altitude now.
    min_alt_m : float
        MIS_TAKEOFF_ALT, metres above the vehicle.
    raises_to_minimum : bool
        PX4 1.13/1.14 (``Px4Release.takeoff_raises_to_minimum``): an altitude below
        ``here_amsl + min_alt_m`` is raised to it (critical "Using minimum takeoff altitude",
        not said within 0.1 m; none given: the same as info). 1.15 on: the altitude given is
        flown as it is (none given: ``here + min_alt_m``, info "Using default takeoff
        altitude").

    Returns
    -------
    tuple
        ``(altitude_amsl, notices)``. Either way an altitude below the vehicle becomes the
        vehicle's own, critical "Already higher than takeoff altitude": PX4 does not descend
        (the take-off is then done at once).
    """
    if not math.isfinite(here_amsl) or not min_alt_m >= 0.0:
        raise ValueError(f"take-off from {here_amsl} m AMSL with MIS_TAKEOFF_ALT {min_alt_m} m")
    notices: list[tuple[str, str]] = []
    minimum = here_amsl + min_alt_m
    given = requested_amsl is not None and math.isfinite(requested_amsl)
    if raises_to_minimum:
        text = f"Using minimum takeoff altitude: {min_alt_m:.2f} m"
        if not given:
            target = minimum
            notices.append(("info", text))
        else:
            target = float(requested_amsl)
            if target < minimum:
                if target < minimum - 0.1:
                    notices.append(("critical", text))
                target = minimum
    elif given:
        target = float(requested_amsl)
    else:
        target = minimum
        notices.append(("info", f"Using default takeoff altitude: {min_alt_m:.1f} m"))
    if target < here_amsl:
        target = here_amsl
        notices.append(("critical", "Already higher than takeoff altitude"))
    return target, notices


@dataclass(frozen=True)
class NavigatorSettings:
    """Mission-level settings (SI; PX4's parameter in brackets)."""

    takeoff_alt_m: float = 2.5  # [MIS_TAKEOFF_ALT]
    takeoff_speed_m_s: float = 1.0  # [MPC_TKO_SPEED]
    rtl_return_alt_m: float = 5.0  # [RTL_RETURN_ALT] (PX4: 60 m, for a real field)
    land_speed_m_s: float = 0.7  # [MPC_LAND_SPEED]
    k_p_per_s: float = 1.0  # the position loop's gain, for the take-off climb profile


class Navigator:
    """The setpoint of the built-in mode in use, and the mode that follows when it is done."""

    def __init__(self, settings: NavigatorSettings | None = None) -> None:
        self.settings = settings or NavigatorSettings()
        self.mode: tuple[int, int] = (px4.MAIN_POSCTL, 0)
        self.home_ned = np.zeros(3)
        self._hold = np.zeros(3)
        self._target_z = 0.0
        self._rtl_climbed = False

    def set_home(self, p_ned: np.ndarray) -> None:
        """Home, where the vehicle armed."""
        self.home_ned = np.array(p_ned, dtype=float)

    def engage(
        self, mode: tuple[int, int], p_ned: np.ndarray, takeoff_alt_m: float | None = None
    ) -> None:
        """Start flying ``mode`` from the estimated position ``p_ned``; ``takeoff_alt_m`` (above
        the ground here) for AUTO.TAKEOFF, default the setting."""
        s = self.settings
        after_takeoff = mode == LOITER and self.mode == TAKEOFF
        self.mode = mode
        if after_takeoff:  # hold at the take-off altitude, not where the climb was called done
            self._hold = np.array([self._hold[0], self._hold[1], self._target_z])
        else:
            self._hold = np.array(p_ned, dtype=float)
        if mode == TAKEOFF:
            alt = s.takeoff_alt_m if takeoff_alt_m is None else float(takeoff_alt_m)
            self._target_z = float(p_ned[2]) - alt
        elif mode == RTL:
            self._target_z = min(float(p_ned[2]), float(self.home_ned[2]) - s.rtl_return_alt_m)
            self._rtl_climbed = False

    def reposition(self, p_ned: np.ndarray) -> None:
        """MAV_CMD_DO_REPOSITION: AUTO.LOITER holding ``p_ned`` instead of where it was
        entered (the position loop flies there at its speed limit)."""
        self._hold = np.array(p_ned, dtype=float)

    def setpoint(self, p_ned: np.ndarray) -> tuple[Setpoint, tuple[int, int] | None]:
        """The setpoint for the estimate ``p_ned``, and the next mode when this one is done
        (None: carry on)."""
        s = self.settings
        x, y, z = (float(c) for c in self._hold)
        if self.mode == LAND:
            return Setpoint((x, y, math.nan), (0.0, 0.0, s.land_speed_m_s)), None
        if self.mode == TAKEOFF:
            dz = self._target_z - float(p_ned[2])
            if abs(dz) <= ALTITUDE_ACCEPTANCE_M:
                return Setpoint((x, y, self._target_z)), LOITER
            v_z = float(np.clip(s.k_p_per_s * dz, -s.takeoff_speed_m_s, s.takeoff_speed_m_s))
            return Setpoint((x, y, math.nan), (0.0, 0.0, v_z)), None
        if self.mode == RTL:
            if not self._rtl_climbed:
                if abs(self._target_z - float(p_ned[2])) > ALTITUDE_ACCEPTANCE_M:
                    return Setpoint((x, y, self._target_z)), None
                self._rtl_climbed = True
            hx, hy = float(self.home_ned[0]), float(self.home_ned[1])
            if math.hypot(hx - float(p_ned[0]), hy - float(p_ned[1])) <= HOME_ACCEPTANCE_M:
                return Setpoint((hx, hy, self._target_z)), LAND
            return Setpoint((hx, hy, self._target_z)), None
        return Setpoint((x, y, z)), None
