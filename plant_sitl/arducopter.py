"""ArduCopter's arming and mode rules, for ``plant-sitl --autopilot ardupilot`` (pure, no I/O).

The same interface as :class:`plant_sitl.commander.Commander` (the server and the command
handlers use either), with ArduCopter's rules where they differ from PX4's, as ArduCopter's
``AP_Arming_Copter``, ``mode.cpp``, ``mode_guided.cpp`` and ``land_detector.cpp`` have them:

* modes are ArduCopter's numbers (``quadlink.arducopter``); it boots in STABILIZE; the ones
  flown here are :data:`FLOWN_MODES`; any other is refused with ``Copter::set_mode``'s texts
  (``ArduCopter/mode.cpp``): a number with no mode "No such mode N"
  (``AP_Vehicle::notify_no_such_mode``), AUTO without a mission it can fly "Mode change to
  AUTO failed: init failed" (``ModeAuto::init``; :attr:`ArduCopterCommander.mission_refusal`,
  which the server keeps from the stored mission), a real mode not
  emulated here "Mode change to X failed: not emulated by plant-sitl" (plant-sitl's own);
* GUIDED and GUIDED_NOGPS take the offboard's setpoints and may be entered without any (they
  hold where they are until one comes); there is no offboard-loss failsafe: GUIDED's own
  timeouts level the vehicle and hold (``plant_sitl.guided``);
* arming only on the ground, in a mode that allows it (not RTL, LAND, BRAKE, AUTO: "Arm: Mode
  not armable"); disarming in the air only forced (param2 21196), as from a ground station;
* LAND and RTL's final descent disarm once landed for ``landed_disarm_s`` (ArduCopter's land
  detector: 1 s); in any other mode the vehicle disarms after ``disarm_delay_s`` on the ground
  (DISARM_DELAY, 10 s) unless it is taking off.

Without a pilot's RC: STABILIZE, ALT_HOLD, LOITER, POSHOLD and BRAKE hold position and
altitude where they were entered (sticks centred; a real STABILIZE would need the pilot's
throttle).
"""

from __future__ import annotations

from plant_sitl.commander import (
    BuiltinCommand,
    Commander,
    Decision,
    Engaged,
    Event,
    LandedState,
    ModeChanged,
)
from quadlink import arducopter as ac
from quadlink import px4

_HOLD = (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)
_TAKEOFF = (px4.MAIN_AUTO, px4.SUB_AUTO_TAKEOFF)
_RTL = (px4.MAIN_AUTO, px4.SUB_AUTO_RTL)
_LAND = (px4.MAIN_AUTO, px4.SUB_AUTO_LAND)
_MISSION = (px4.MAIN_AUTO, px4.SUB_AUTO_MISSION)
GUIDED_BEHAVIOUR = (px4.MAIN_OFFBOARD, 0)
GUIDED_NOGPS_BEHAVIOUR = (px4.MAIN_OFFBOARD, 1)

BEHAVIOUR: dict[int, tuple[int, int]] = {
    ac.STABILIZE: _HOLD,
    ac.ALT_HOLD: _HOLD,
    ac.LOITER: _HOLD,
    ac.POSHOLD: _HOLD,
    ac.BRAKE: _HOLD,
    ac.GUIDED: GUIDED_BEHAVIOUR,
    ac.GUIDED_NOGPS: GUIDED_NOGPS_BEHAVIOUR,
    ac.RTL: _RTL,
    ac.LAND: _LAND,
    ac.AUTO: _MISSION,
}
"""What the vehicle's loops fly in each ArduCopter mode flown here (the navigator's
behaviours, named by PX4's modes)."""
FLOWN_MODES = frozenset(BEHAVIOUR)
ARMABLE_MODES = frozenset(
    {ac.STABILIZE, ac.ALT_HOLD, ac.LOITER, ac.POSHOLD, ac.GUIDED, ac.GUIDED_NOGPS}
)
"""ArduCopter's modes that allow arming (``Mode::allows_arming``) among those flown."""
TAKEOFF_MODES = frozenset({ac.GUIDED})
"""Modes where MAV_CMD_NAV_TAKEOFF is taken (GUIDED's user take-off)."""


class ArduCopterCommander(Commander):
    """ArduCopter's arming, mode and landing rules (module docstring).

    Parameters
    ----------
    landed_disarm_s : float
        Simulated seconds on the ground in LAND (or RTL's descent) before the disarm.
    disarm_delay_s : float
        Simulated seconds on the ground in any other mode before the automatic disarm
        (DISARM_DELAY; 0 disables it).
    """

    LAND = ac.LAND
    RTL = ac.RTL
    FAILSAFE_MODES = {  # noqa: RUF012 (read-only, as the base's)
        "hold": ac.LOITER,
        "return": ac.RTL,
        "land": ac.LAND,
        "brake": ac.BRAKE,
        "smart_rtl": ac.SMART_RTL,
    }
    """The mode each failsafe action asks for (``Commander.fly_failsafe``); SMART_RTL is refused
    (not emulated), so a chain goes on to the next, as ArduCopter's when SmartRTL fails."""

    def __init__(self, landed_disarm_s: float = 1.0, disarm_delay_s: float = 10.0) -> None:
        super().__init__(offboard_timeout_s=1.0, failsafe="land", landed_disarm_s=landed_disarm_s)
        self.disarm_delay_s = disarm_delay_s
        self.mode: int = ac.STABILIZE  # type: ignore[assignment]
        self.behaviour: tuple[int, int] = BEHAVIOUR[ac.STABILIZE]
        self.mission_refusal = "Mode change to AUTO failed: init failed"
        """Why AUTO is refused (None: ``ModeAuto::init`` would succeed); kept by the server
        from the stored mission (``plant_sitl.mission_commands``)."""

    # --- state -------------------------------------------------------------------------------
    @property
    def mode_name(self) -> str:
        """ArduCopter's name of the mode."""
        return ac.mode_name(self.mode)

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT ``custom_mode``: the mode number as it is."""
        return int(self.mode)

    def mode_from_custom_mode(self, custom_mode: int) -> int:
        """The mode a SET_MODE ``custom_mode`` asks for."""
        return int(custom_mode)

    @staticmethod
    def mode_from_command(param2: float, param3: float) -> int:
        """The mode MAV_CMD_DO_SET_MODE's param2 asks for (param3 is not used)."""
        return int(param2)

    @property
    def in_offboard(self) -> bool:
        """GUIDED or GUIDED_NOGPS: the offboard's setpoints are flown."""
        return self.mode in ac.GUIDED_MODES

    @property
    def autopilot_flying(self) -> bool:
        """True when the vehicle is in one of ArduPilot's autopilot modes (HEARTBEAT's
        GUIDED_ENABLED flag)."""
        return self.mode in (ac.GUIDED, ac.GUIDED_NOGPS, ac.RTL, ac.LAND, ac.AUTO)

    def offboard_signal_ok(self, now_us: int) -> bool:
        """ArduCopter needs no setpoint stream to enter GUIDED or to arm in it."""
        return True

    def landed_state(self, on_ground: bool) -> LandedState:
        """On the ground, landing (LAND, RTL's descent) or in the air."""
        if on_ground:
            return LandedState.ON_GROUND
        if self.behaviour == _LAND:
            return LandedState.LANDING
        return LandedState.IN_AIR

    # --- changes -----------------------------------------------------------------------------
    def _set_mode(self, mode, why: str, takeoff_alt_m: float | None = None) -> tuple[Event, ...]:
        if mode == self.mode:
            return ()
        self.mode = mode
        self.behaviour = BEHAVIOUR[mode]
        return (ModeChanged(self.behaviour, why, takeoff_alt_m, ac.mode_name(mode)),)

    def _engage(self, behaviour: tuple[int, int], alt_m: float | None = None) -> tuple[Event, ...]:
        self.behaviour = behaviour
        self._ground_since_us = None
        return (Engaged(behaviour, alt_m),)

    def _reengaged(self) -> Event:
        return self._engage(self.behaviour)[0]

    # --- requests ----------------------------------------------------------------------------
    def arm_refusal(self, now_us: int, on_ground: bool) -> str | None:
        """Why arming is refused now (None: it may arm)."""
        if not on_ground:
            return "Arm: not landed"
        if self.mode not in ARMABLE_MODES:
            return "Arm: Mode not armable"
        return None

    def mode_refusal(self, mode, now_us: int) -> str | None:
        """Why ``mode`` (an ArduCopter mode number) is refused now (None: it may be entered),
        in ``Copter::set_mode``'s words (module docstring)."""
        if mode == ac.AUTO and mode != self.mode and self.mission_refusal:
            return self.mission_refusal
        if mode in FLOWN_MODES:
            return None
        if int(mode) not in ac.MODE_NAMES:
            return f"No such mode {int(mode)}"
        reason = "init failed" if mode == ac.AUTO else "not emulated by plant-sitl"
        return f"Mode change to {ac.mode_name(mode)} failed: {reason}"

    def request_takeoff(self, on_ground: bool, alt_m: float) -> Decision:
        """MAV_CMD_NAV_TAKEOFF: in GUIDED, armed and landed, climb ``alt_m`` (metres above the
        ground) and hold there, still in GUIDED."""
        if not self.armed or self.mode not in TAKEOFF_MODES or not on_ground:
            return Decision("Takeoff failed: needs GUIDED, armed, on the ground")
        return Decision(events=self._engage(_TAKEOFF, alt_m))

    def mode_done(self, next_mode: tuple[int, int]) -> tuple[Event, ...]:
        """A behaviour finished (take-off reached: hold, in GUIDED; RTL over home: its final
        descent, still RTL)."""
        if self.mode in ac.GUIDED_MODES and next_mode == _HOLD:
            return self._engage(_HOLD)
        if self.mode in (ac.RTL, ac.AUTO) and next_mode == _LAND:
            return self._engage(_LAND)
        if self.mode == ac.AUTO and next_mode == _RTL:  # a mission's RTL, flown within AUTO
            return self._engage(_RTL)
        return self._set_mode(ac.LOITER if next_mode == _HOLD else ac.LAND, "done")

    # --- supervision -------------------------------------------------------------------------
    def check_offboard_signal(self, now_us: int) -> tuple[Event, ...]:
        """No offboard-loss failsafe in ArduCopter (GUIDED's timeouts hold the vehicle)."""
        return ()

    def builtin_command(self, on_ground: bool) -> BuiltinCommand | None:
        """What the built-in modes do this tick (None: disarmed, or GUIDED: its own)."""
        if not self.builtin_flying:
            return None
        if on_ground and self.behaviour not in (_LAND, _TAKEOFF, _MISSION):
            return BuiltinCommand.IDLE
        return BuiltinCommand.FLY

    def check_landing(self, now_us: int, on_ground: bool) -> tuple[Event, ...]:
        """Disarm after ``landed_disarm_s`` on the ground in LAND (or RTL's descent), after
        ``disarm_delay_s`` in any other mode, not while taking off (the timer restarts when
        the vehicle leaves the ground)."""
        if not self.armed or self.behaviour == _TAKEOFF or not on_ground:
            self._ground_since_us = None
            return ()
        if self._ground_since_us is None:
            self._ground_since_us = now_us
            return ()
        landing = self.behaviour == _LAND
        delay = self.landed_disarm_s if landing else self.disarm_delay_s
        if not landing and delay <= 0:
            return ()
        if (now_us - self._ground_since_us) * 1e-6 >= delay:
            return self._set_armed(False, "landed" if landing else "auto disarm")
        return ()
