"""The mission flown: PX4's AUTO.MISSION and ArduCopter's AUTO, in small (pure math, no I/O).

:class:`MissionRun` takes the mission's items (``plant_sitl.mission_store.MissionItem``) turned
into :class:`Step` s (targets in the plant's local NED frame, :func:`steps_from_items`) and,
once per loop step, the estimate; it returns the :class:`~plant_sitl.autopilot.Setpoint` for
the position loops and, when the mission hands the vehicle over, the behaviour that follows
(RTL, LAND). What happened on the way (:class:`Reached`, :class:`CurrentChanged`,
:class:`Said`) waits in :attr:`MissionRun.events` for the server.

Read from the firmware:

- PX4 ``src/modules/navigator/mission_block.cpp`` ``MissionBlock::is_mission_item_reached_or_
  completed``: a multicopter waypoint is reached within its acceptance radius (param2; 0 or
  not given: NAV_ACC_RAD) horizontally and NAV_MC_ALT_RAD vertically, then held param1
  seconds (``time_inside``); a take-off is done at its altitude; NAV_LOITER_TIME holds param1
  seconds; NAV_LOITER_UNLIM never completes. ``mission.cpp`` / ``mission_base.cpp``: a
  mission started on the ground first climbs (to MIS_TAKEOFF_ALT, or the first waypoint's
  altitude if higher); DO_JUMP jumps to param1 param2 times (then goes on); DO_CHANGE_SPEED
  sets the cruise speed (param2 m/s; -2: back to MPC_XY_CRUISE); an item without a position
  that the vehicle has nothing to do with (camera, gimbal, ROI) is passed over; at
  NAV_RETURN_TO_LAUNCH the vehicle switches to AUTO.RTL; at the end it loiters at the last
  position ("Mission finished, loitering"). Yaw: towards the next waypoint (MIS_YAWMODE 0).
- ArduCopter ``mode_auto.cpp`` (``ModeAuto::verify_nav_wp``: reached at WPNAV_RADIUS, then
  held param1 seconds, "Reached command #N"; ``do_takeoff``, ``do_land``, ``do_RTL``,
  ``do_loiter_time``, ``do_change_speed``, ``exit_mission``: hold at the end, or stay landed
  after LAND) and ``libraries/AP_Mission/AP_Mission.cpp`` (``start_command``: "Mission: N
  Type"; ``advance_current_nav_cmd``; DO_JUMP's repeat count, -1 for ever; item 0 is home and
  never flown). The acceptance radius is WPNAV_RADIUS (param2 is not read for a copter); the
  speed WPNAV_SPEED. Yaw: towards the next waypoint (WP_YAW_BEHAVIOR 2).

Speeds are capped by the loops' own limits (MPC_XY_VEL_MAX here). A NAV_LAND (and the landing
after NAV_RETURN_TO_LAUNCH) is handed to the vehicle's LAND behaviour: on PX4 the mode shows
AUTO.LAND (PX4 stays in AUTO.MISSION while it lands), on ArduCopter the mode stays AUTO.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from plant_sitl.autopilot import Setpoint

RTL = "rtl"
LAND = "land"
"""What the mission hands the vehicle over to (the flight maps them to its behaviours)."""

# MAV_CMD numbers (MAVLink common.xml)
NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TIME, NAV_RETURN_TO_LAUNCH = 16, 17, 19, 20
NAV_LAND, NAV_TAKEOFF, NAV_LOITER_TO_ALT, NAV_DELAY = 21, 22, 31, 93
CONDITION_YAW, DO_JUMP, DO_CHANGE_SPEED = 115, 177, 178
_POSITION_FRAMES = frozenset({0, 3, 5, 6, 10, 11})  # MAV_FRAME_GLOBAL*, *_TERRAIN_ALT*
_RELATIVE_FRAMES = frozenset({3, 6, 10, 11})
_NAMES = {
    NAV_WAYPOINT: "WP", NAV_LOITER_UNLIM: "LoitUnlim", NAV_LOITER_TIME: "LoitTime",
    NAV_RETURN_TO_LAUNCH: "RTL", NAV_LAND: "Land", NAV_TAKEOFF: "Takeoff",
    NAV_LOITER_TO_ALT: "LoitAltitude", NAV_DELAY: "Delay", CONDITION_YAW: "CondYaw",
    DO_JUMP: "Jump", DO_CHANGE_SPEED: "ChangeSpeed",
}  # fmt: skip
"""ArduPilot's short names of the commands (``AP_Mission::Mission_Command::type``)."""
TRAVEL_YAW_M = 1.0
"""Farther than this from the target horizontally, the nose turns towards it."""
LAND_ACCEPTANCE_M = 0.3
"""A NAV_LAND's descent starts within this of its position horizontally (as the navigator's
RTL over home, ``navigator.HOME_ACCEPTANCE_M``)."""


@dataclass(frozen=True)
class MissionSettings:
    """What the mission reads (SI; the firmware's parameter in brackets)."""

    acceptance_radius_m: float = 2.0  # [PX4 NAV_ACC_RAD (PX4: 10 m); ArduPilot WPNAV_RADIUS]
    alt_acceptance_m: float = 0.8  # [PX4 NAV_MC_ALT_RAD]
    cruise_m_s: float = 5.0  # [PX4 MPC_XY_CRUISE; ArduPilot WPNAV_SPEED (10 m/s)]
    takeoff_alt_m: float = 2.5  # [PX4 MIS_TAKEOFF_ALT]


@dataclass(frozen=True)
class Step:
    """One mission item as flown: ``target_ned`` its position in the local NED frame (None:
    none; a NaN component: the previous item's position, else the vehicle's: both firmwares
    stop at a waypoint before a LAND or loiter "here"), the rest as MISSION_ITEM_INT has it."""

    seq: int
    command: int
    target_ned: tuple[float, float, float] | None
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0


@dataclass(frozen=True)
class Reached:
    """MISSION_ITEM_REACHED ``seq``."""

    seq: int


@dataclass(frozen=True)
class CurrentChanged:
    """The current item is now ``seq``; ``finished`` once the mission is complete."""

    seq: int
    finished: bool = False


@dataclass(frozen=True)
class Said:
    """A STATUSTEXT; ``level`` "info" or "warning"."""

    level: str
    text: str


MissionEvent = Reached | CurrentChanged | Said


def steps_from_items(
    items: Sequence,
    ned_of: Callable[[float, float, float], np.ndarray],
    home_alt_amsl: float,
) -> tuple[Step, ...]:
    """The steps of ``items`` (``plant_sitl.mission_store.MissionItem``): positions through
    ``ned_of(lat_deg, lon_deg, alt_amsl_m)``;
    a relative altitude is above ``home_alt_amsl``; latitude and longitude both 0 mean "where
    the vehicle is" (ArduPilot's convention; PX4 uploads carry a real position)."""
    steps = []
    for seq, item in enumerate(items):
        target = None
        if item.frame in _POSITION_FRAMES:
            alt = item.z + (home_alt_amsl if item.frame in _RELATIVE_FRAMES else 0.0)
            if item.x == 0.0 and item.y == 0.0:
                z = float(ned_of(0.0, 0.0, alt)[2]) if math.isfinite(alt) else math.nan
                target = (math.nan, math.nan, z)
            else:
                n, e, d = (float(c) for c in ned_of(item.x, item.y, alt))
                target = (n, e, d if math.isfinite(alt) else math.nan)
        steps.append(Step(seq, item.command, target, item.param1, item.param2, item.param3,
                          item.param4))  # fmt: skip
    return tuple(steps)


def _finite(x: float, default: float) -> float:
    return x if math.isfinite(x) else default


@dataclass
class _State:
    index: int
    hold_until_s: float | None = None
    origin: np.ndarray | None = None
    jumps: dict[int, int] = field(default_factory=dict)


class MissionRun:
    """One mission being flown (module docstring).

    Parameters
    ----------
    steps : sequence of Step
        The mission (on ArduPilot item 0, home, is skipped).
    settings : MissionSettings
        Read at every step, so a PARAM_SET acts at once (replace the attribute).
    ardupilot : bool
        ArduCopter's AUTO rather than PX4's AUTO.MISSION.
    start : int
        The item to start from (MISSION_CURRENT).
    k_p_per_s : float
        The position loop's gain: the carrot is ``speed / k_p`` ahead along the track.
    """

    def __init__(
        self,
        steps: Sequence[Step],
        settings: MissionSettings,
        ardupilot: bool,
        start: int = 0,
        k_p_per_s: float = 1.0,
    ) -> None:
        self.steps = tuple(steps)
        self.settings = settings
        self.ardupilot = ardupilot
        self.k_p_per_s = k_p_per_s
        first = max(start, 1) if ardupilot else start
        self._state = _State(first if first < len(self.steps) else len(self.steps))
        self.speed_m_s: float | None = None
        """DO_CHANGE_SPEED's speed (None: the cruise setting)."""
        self.finished = False
        self.events: list[MissionEvent] = []
        self.time_s = 0.0
        self._yaw = 0.0
        self._hold = np.zeros(3)
        self._climb_z: float | None = None
        self._announced = -1
        self._last_target: np.ndarray | None = None

    @property
    def current(self) -> int:
        """The current item's sequence number (MISSION_CURRENT)."""
        return min(self._state.index, max(len(self.steps) - 1, 0))

    def engage(self, p_ned: np.ndarray, yaw_rad: float, on_ground: bool) -> None:
        """Start (or resume) at the current item from the estimate; on the ground PX4 climbs
        first (module docstring)."""
        self._yaw = float(yaw_rad)
        self._hold = np.array(p_ned, dtype=float)
        self._state.origin = self._hold.copy()
        self._state.hold_until_s = None
        self._climb_z = None
        if on_ground and not self.ardupilot:
            alt = self.settings.takeoff_alt_m
            step = self._next_position_step()
            if step is not None and step.command != NAV_TAKEOFF:
                alt = max(alt, float(p_ned[2]) - step.target_ned[2])
            if step is None or step.command != NAV_TAKEOFF:
                self._climb_z = float(p_ned[2]) - alt
        self.events.append(CurrentChanged(self.current))

    def _next_position_step(self) -> Step | None:
        for step in self.steps[self._state.index :]:
            if step.target_ned is not None and math.isfinite(step.target_ned[2]):
                return step
        return None

    # --- one loop step -----------------------------------------------------------------------
    def setpoint(self, p_ned: np.ndarray, dt_s: float) -> tuple[Setpoint, str | None]:
        """The setpoint for the estimate ``p_ned``, ``dt_s`` after the previous call, and the
        behaviour the vehicle goes on with when the mission hands over (None: carry on)."""
        self.time_s += dt_s
        p = np.asarray(p_ned, dtype=float)
        if self._climb_z is not None:  # PX4's take-off before the first item
            if abs(self._climb_z - p[2]) > self.settings.alt_acceptance_m:
                return self._hold_sp(z=self._climb_z), None
            self._climb_z = None
            self._hold = np.array([self._hold[0], self._hold[1], p[2]])
        for _ in range(len(self.steps) + 1):  # items done at once (DO_*) go on to the next
            if self.finished or self._state.index >= len(self.steps):
                return self._end(), None
            step = self.steps[self._state.index]
            self._announce(step)
            result = self._fly(step, p)
            if result is not None:
                return result
        return self._hold_sp(), None

    def _announce(self, step: Step) -> None:
        if self._announced == step.seq:
            return
        self._announced = step.seq
        if self.ardupilot:
            name = _NAMES.get(step.command, str(step.command))
            self.events.append(Said("info", f"Mission: {step.seq} {name}"))

    def _advance(self, to: int | None = None) -> None:
        s = self._state
        s.index = s.index + 1 if to is None else to
        s.hold_until_s = None
        s.origin = None
        if s.index < len(self.steps):
            self.events.append(CurrentChanged(s.index))

    def _reached(self, step: Step) -> None:
        self.events.append(Reached(step.seq))
        if self.ardupilot and step.command in (NAV_WAYPOINT, NAV_LOITER_TIME):
            self.events.append(Said("info", f"Reached command #{step.seq}"))

    def _end(self) -> Setpoint:
        if not self.finished:
            self.finished = True
            self.events.append(CurrentChanged(self.current, finished=True))
            if not self.ardupilot:
                self.events.append(Said("info", "Mission finished, loitering"))
        return self._hold_sp()

    def _hold_sp(self, z: float | None = None) -> Setpoint:
        x, y, hz = (float(c) for c in self._hold)
        return Setpoint((x, y, hz if z is None else z), yaw_rad=self._yaw)

    def _target(self, step: Step, p: np.ndarray) -> np.ndarray:
        s = self._state
        if s.origin is None:
            before = self._last_target is None or step.command == NAV_TAKEOFF
            s.origin = p.copy() if before else self._last_target.copy()
        t = np.array(step.target_ned, dtype=float)
        return np.where(np.isnan(t), s.origin, t)

    def _fly(self, step: Step, p: np.ndarray) -> tuple[Setpoint, str | None] | None:
        """The setpoint for ``step``, or None when it is done and the next one is due."""
        cmd, s, cfg = step.command, self._state, self.settings
        if cmd == DO_JUMP:
            target, repeat = int(step.param1), int(step.param2)
            done = s.jumps.get(step.seq, 0)
            if 0 <= target < len(self.steps) and (repeat < 0 or done < repeat):
                s.jumps[step.seq] = done + 1
                self._advance(to=target)
            else:
                self._advance()
            return None
        if cmd == DO_CHANGE_SPEED:
            speed = step.param2
            if speed > 0 and math.isfinite(speed):
                self.speed_m_s = float(speed)
            elif speed == -2:
                self.speed_m_s = None
            self._advance()
            return None
        if cmd == CONDITION_YAW:  # param1 degrees, param3 -1 counter-clockwise, param4 1 relative
            angle = math.radians(_finite(step.param1, 0.0))
            if step.param4 == 1:
                angle = self._yaw + (-angle if step.param3 < 0 else angle)
            self._yaw = math.remainder(angle, math.tau)
            self._advance()
            return None
        if cmd == NAV_RETURN_TO_LAUNCH:
            self._reached(step)
            self._advance()
            self.finished = True
            self.events.append(CurrentChanged(self.current, finished=True))
            return self._hold_sp(), RTL
        if step.target_ned is None and cmd != NAV_DELAY:
            self._advance()  # nothing for this vehicle to do (camera, gimbal, ROI, ...)
            return None
        if cmd == NAV_DELAY:
            return self._wait(step, _finite(step.param1, 0.0))
        target = self._target(step, p)
        if cmd == NAV_TAKEOFF:  # straight up where the item began; done at its altitude
            self._hold = np.array([s.origin[0], s.origin[1], min(target[2], p[2])])
            if p[2] - target[2] > cfg.alt_acceptance_m:
                return self._hold_sp(z=float(target[2])), None
            self._last_target = self._hold.copy()
            self._reached(step)
            self._advance()
            return None
        horizontal = math.hypot(target[0] - p[0], target[1] - p[1])
        radius = cfg.acceptance_radius_m
        if not self.ardupilot and step.param2 > 0.001 and math.isfinite(step.param2):
            radius = step.param2
        if cmd == NAV_LAND:
            arrived = horizontal <= LAND_ACCEPTANCE_M
        elif self.ardupilot:
            arrived = math.dist(target, p) <= radius
        else:
            arrived = horizontal <= radius and abs(target[2] - p[2]) <= cfg.alt_acceptance_m
        if s.hold_until_s is None and not arrived:
            return self._travel(target, p), None
        if cmd == NAV_LAND:
            self._reached(step)
            self._hold = target
            self._advance()
            self.finished = True
            self.events.append(CurrentChanged(self.current, finished=True))
            return self._hold_sp(), LAND
        self._hold = target
        self._last_target = target
        if cmd == NAV_LOITER_UNLIM:
            return self._hold_sp(), None
        hold_s = _finite(step.param1, 0.0) if cmd in (NAV_WAYPOINT, NAV_LOITER_TIME) else 0.0
        return self._wait(step, hold_s, reached_first=True)

    def _wait(self, step: Step, hold_s: float, reached_first: bool = False):
        s = self._state
        if s.hold_until_s is None:
            s.hold_until_s = self.time_s + max(hold_s, 0.0)
            if s.hold_until_s > self.time_s:
                return self._hold_sp(), None
        if self.time_s < s.hold_until_s:
            return self._hold_sp(), None
        self._reached(step)
        self._advance()
        return None

    def _travel(self, target: np.ndarray, p: np.ndarray) -> Setpoint:
        """Towards ``target`` along the track at the mission speed: the setpoint is a carrot
        ``speed / k_p`` ahead (the position loop then flies about that speed), and the nose
        turns towards the target."""
        s = self._state
        start = s.origin if s.origin is not None else p
        track = target - start
        length = float(np.linalg.norm(track))
        speed = self.speed_m_s if self.speed_m_s is not None else self.settings.cruise_m_s
        lead = speed / max(self.k_p_per_s, 1e-3)
        if length < 1e-6:
            carrot = target
        else:
            u = track / length
            along = float(np.clip((p - start) @ u, 0.0, length))
            carrot = start + u * min(length, along + lead)
        dn, de = target[0] - p[0], target[1] - p[1]
        if math.hypot(dn, de) > TRAVEL_YAW_M:
            self._yaw = math.atan2(de, dn)
        self._hold = p.copy()
        return Setpoint(tuple(float(c) for c in carrot), yaw_rad=self._yaw)
