"""The vehicle's commander: arming, flight modes, the offboard-loss failsafe, land detection.

Pure state machine: no MAVLink, no sockets, no clock. Time comes in as the simulated
``now_us`` (integer µs) and the ground contact as ``on_ground`` (the truth's); every request
answers with a ``Decision`` (a refusal text, or the events of what changed) and supervision
with the events of what it did. The server turns events into STATUSTEXTs, HEARTBEATs and motor
commands, refusals into denied COMMAND_ACKs. The rules are PX4's where PX4 has one:

* arming needs the vehicle on the ground, no failsafe, a mode other than AUTO.LAND, and in
  OFFBOARD a recent offboard setpoint; disarming in the air needs ``FORCE_DISARM_MAGIC``;
* only ``FLOWN_MODES`` are accepted; OFFBOARD needs a recent target; during a failsafe only
  AUTO.LAND is;
* armed in OFFBOARD without a valid target for ``offboard_timeout_s`` (PX4's COM_OF_LOSS_T),
  the failsafe does what the PX4 release emulated does without RC (``failsafe`` "firmware",
  :meth:`Commander.check_offboard_signal`): the action of its offboard-loss parameter
  (1.13 COM_OBL_ACT, default Land; 1.14+ COM_OBL_RC_ACT, default Position), flown while the mode
  asked for stays OFFBOARD, so the vehicle goes back to OFFBOARD by itself when setpoints come
  back (unless a mode was asked for meanwhile); or, as plant-sitl's own overrides, lands
  (``failsafe`` "land": AUTO.LAND, no other mode until disarmed) or kills (disarms);
* armed outside OFFBOARD the built-in modes fly, motors idle on the ground except in AUTO.LAND;
* in AUTO.LAND, on the ground for ``landed_disarm_s``, it disarms.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from quadlink import px4
from quadlink.px4_release import COM_OF_LOSS_T_S

POSCTL = (px4.MAIN_POSCTL, 0)
OFFBOARD = (px4.MAIN_OFFBOARD, 0)
AUTO_LAND = (px4.MAIN_AUTO, px4.SUB_AUTO_LAND)
AUTO_TAKEOFF = (px4.MAIN_AUTO, px4.SUB_AUTO_TAKEOFF)
AUTO_MISSION = (px4.MAIN_AUTO, px4.SUB_AUTO_MISSION)
ORBIT = (px4.MAIN_POSCTL, px4.SUB_POSCTL_ORBIT)

FLOWN_MODES: frozenset[tuple[int, int]] = frozenset(
    {
        (px4.MAIN_MANUAL, 0),
        POSCTL,
        ORBIT,
        AUTO_TAKEOFF,
        (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER),
        AUTO_MISSION,
        (px4.MAIN_AUTO, px4.SUB_AUTO_RTL),
        AUTO_LAND,
        (px4.MAIN_OFFBOARD, 0),
    }
)
"""The PX4 modes this vehicle flies; a request for any other is refused."""

REJECT_MODE_TEXT = "Switching to {} is currently not available"
"""PX4's ``Commander::printRejectMode`` text for a mode whose requirements are not met (the
server sends it only to component 190, as PX4 does)."""

FORCE_DISARM_MAGIC = 21196.0
"""MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm in the air (as PX4)."""

FAILSAFES = ("firmware", "land", "kill")
"""``Commander.failsafe``: the release's own offboard-loss action, or plant-sitl's overrides."""

_FALLBACK_MODES = {
    "position": POSCTL,
    "hold": (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER),
    "return": (px4.MAIN_AUTO, px4.SUB_AUTO_RTL),
    "land": AUTO_LAND,
}
"""The offboard-loss actions that fly a mode (``quadlink.px4_release``), and the mode; the others
(terminate, lockdown, disarm) stop the motors."""


@dataclass(frozen=True)
class Notice:
    """Something to tell the operator; ``level`` is "info", "warning" or "critical"."""

    level: str
    text: str


@dataclass(frozen=True)
class ArmingChanged:
    """The vehicle armed (``armed``) or disarmed, for the reason ``why``."""

    armed: bool
    why: str

    @property
    def text(self) -> str:
        """The operator's message."""
        return f"{'Armed' if self.armed else 'Disarmed'}: {self.why}"


@dataclass(frozen=True)
class ModeChanged:
    """The vehicle entered a mode, for the reason ``why``: ``mode`` is what the vehicle's loops
    fly (a PX4 (main, sub) pair, the navigator's behaviour), ``name`` the mode as the autopilot
    calls it (None: PX4's name of ``mode``)."""

    mode: tuple[int, int]
    why: str
    takeoff_alt_m: float | None = None  # AUTO.TAKEOFF: metres above the ground (None: default)
    name: str | None = None

    @property
    def text(self) -> str:
        """The operator's message."""
        return f"Mode {self.name or px4.MODE_NAMES[self.mode]}: {self.why}"


@dataclass(frozen=True)
class Engaged:
    """The loops start flying ``mode`` (a PX4 behaviour) within the same autopilot mode (e.g.
    ArduCopter's take-off and final descent inside GUIDED and RTL): no message, no heartbeat."""

    mode: tuple[int, int]
    takeoff_alt_m: float | None = None


Event = Notice | ArmingChanged | ModeChanged | Engaged


@dataclass(frozen=True)
class Decision:
    """The answer to a request: ``refusal`` is None when accepted, then ``events`` says what
    changed (nothing when the vehicle already was where it was asked to be)."""

    refusal: str | None = None
    events: tuple[Event, ...] = ()

    @property
    def ok(self) -> bool:
        """True when the request was accepted."""
        return self.refusal is None


class FirmwareRelease(Protocol):
    """What the commander needs of a PX4 release (``quadlink.px4_release.Px4Release``)."""

    @property
    def name(self) -> str: ...  # "PX4 1.14.3"

    @property
    def offboard_loss_param(self) -> str: ...  # "COM_OBL_ACT" or "COM_OBL_RC_ACT"

    @property
    def offboard_loss_actions(self) -> Mapping[int, str]: ...  # parameter value -> action


class BuiltinCommand(enum.Enum):
    """What the built-in modes do with the motors this tick."""

    IDLE = "idle"  # on the ground outside AUTO.LAND, .TAKEOFF, .MISSION: motors at zero
    FLY = "fly"  # the built-in loops fly the mode


class LandedState(enum.Enum):
    """EXTENDED_SYS_STATE's landed state."""

    ON_GROUND = "on_ground"
    LANDING = "landing"
    IN_AIR = "in_air"


class Commander:
    """Arming, mode and failsafe state of the vehicle, and the rules that change it.

    Parameters
    ----------
    offboard_timeout_s : float
        Simulated seconds without a valid offboard setpoint after which the offboard signal is
        lost (> 0; PX4's COM_OF_LOSS_T, default 1 s).
    failsafe : str
        On offboard loss while flying OFFBOARD: "firmware" (what ``release`` does, by its
        offboard-loss parameter, :attr:`offboard_loss_code`), "land" (AUTO.LAND until disarmed)
        or "kill" (disarm).
    landed_disarm_s : float
        Simulated seconds on the ground in AUTO.LAND before the automatic disarm.
    release : FirmwareRelease or None
        The PX4 release (``quadlink.px4_release.Px4Release``) whose failsafe "firmware" is;
        needed for it.
    """

    LAND = AUTO_LAND
    RTL = (px4.MAIN_AUTO, px4.SUB_AUTO_RTL)
    FAILSAFE_MODES: Mapping[str, tuple[int, int]] = {
        "hold": (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER),
        "return": RTL,
        "land": AUTO_LAND,
    }
    """The mode each failsafe action flies (:meth:`fly_failsafe`)."""

    def __init__(
        self,
        offboard_timeout_s: float = COM_OF_LOSS_T_S,
        failsafe: str = "land",
        landed_disarm_s: float = 0.5,
        release: FirmwareRelease | None = None,
    ) -> None:
        if failsafe not in FAILSAFES:
            raise ValueError(f"unknown failsafe {failsafe!r}: use 'firmware', 'land' or 'kill'")
        if failsafe == "firmware" and release is None:
            raise ValueError("the firmware failsafe needs the PX4 release it is")
        if not offboard_timeout_s > 0:
            raise ValueError(f"offboard timeout must be > 0 s, got {offboard_timeout_s}")
        self.offboard_timeout_s = offboard_timeout_s
        self.failsafe = failsafe
        self.landed_disarm_s = landed_disarm_s
        self.release = release
        self.offboard_loss_code = 0
        """The value of the release's offboard-loss parameter (both default 0)."""
        self.offboard_fallback = False
        """A failsafe flies another mode while the mode asked for is still OFFBOARD."""
        self.armed = False
        self.mode: tuple[int, int] = POSCTL
        self.failsafe_active = False
        self.last_target_us: int | None = None
        self._ground_since_us: int | None = None
        self.mission_refusal: str | None = REJECT_MODE_TEXT.format("Mission")
        """Why AUTO.MISSION is refused (None: a valid mission is stored); the server keeps it
        (``plant_sitl.mission_commands``), as PX4's ModeChecks read the mission's validity."""

    # --- state -------------------------------------------------------------------------------
    @property
    def mode_name(self) -> str:
        """Readable PX4 mode name."""
        return px4.MODE_NAMES[self.mode]

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT ``custom_mode`` of the current mode."""
        return px4.custom_mode(*self.mode)

    def mode_from_custom_mode(self, custom_mode: int) -> tuple[int, int]:
        """The mode a SET_MODE ``custom_mode`` asks for."""
        main, sub = px4.modes_from_custom_mode(custom_mode)
        return self.mode_from_command(main, sub)

    @staticmethod
    def mode_from_command(param2: float, param3: float) -> tuple[int, int]:
        """The mode MAV_CMD_DO_SET_MODE's param2 (main) and param3 (sub) ask for."""
        main, sub = int(param2), int(param3)
        return main, sub if main == px4.MAIN_AUTO else 0

    @property
    def offboard_loss_action(self) -> str:
        """What offboard loss does: an override ("land", "kill") or the release's action for
        :attr:`offboard_loss_code` ("position", "hold", "return", "land", "terminate",
        "lockdown" or "disarm")."""
        if self.failsafe != "firmware":
            return self.failsafe
        return self.release.offboard_loss_actions[self.offboard_loss_code]

    def set_offboard_loss_code(self, code: int) -> None:
        """Set the release's offboard-loss parameter (PARAM_SET); it replaces an override."""
        if self.release is None:
            raise ValueError("no PX4 release: no offboard-loss parameter")
        actions = self.release.offboard_loss_actions
        if code not in actions:
            known = ", ".join(f"{c} {a}" for c, a in actions.items())
            raise ValueError(
                f"{self.release.offboard_loss_param} {code} is not emulated: use {known}"
            )
        self.offboard_loss_code = int(code)
        self.failsafe = "firmware"

    @property
    def in_failsafe(self) -> bool:
        """A failsafe flies the vehicle (HEARTBEAT's MAV_STATE_CRITICAL)."""
        return self.failsafe_active or self.offboard_fallback

    @property
    def in_offboard(self) -> bool:
        """The current mode is OFFBOARD (the offboard's targets drive the motors)."""
        return self.mode[0] == px4.MAIN_OFFBOARD

    @property
    def builtin_flying(self) -> bool:
        """Armed outside OFFBOARD: the built-in modes have the motors, every tick."""
        return self.armed and not self.in_offboard

    @property
    def offboard_flying(self) -> bool:
        """Armed in OFFBOARD without a failsafe: the offboard's setpoints have the motors."""
        return self.armed and self.in_offboard and not self.failsafe_active

    def offboard_signal_ok(self, now_us: int) -> bool:
        """A valid offboard setpoint arrived within the offboard timeout before ``now_us``."""
        if self.last_target_us is None:
            return False
        return (now_us - self.last_target_us) * 1e-6 <= self.offboard_timeout_s

    def landed_state(self, on_ground: bool) -> LandedState:
        """On the ground, landing (AUTO.LAND in the air) or in the air."""
        if on_ground:
            return LandedState.ON_GROUND
        if self.mode == AUTO_LAND:
            return LandedState.LANDING
        return LandedState.IN_AIR

    # --- changes -----------------------------------------------------------------------------
    def _set_armed(self, armed: bool, why: str) -> tuple[Event, ...]:
        if armed == self.armed:
            return ()
        self.armed = armed
        if not armed:
            self.failsafe_active = False
            self.offboard_fallback = False
        self._ground_since_us = None
        return (ArmingChanged(armed, why),)

    def _set_mode(
        self, mode: tuple[int, int], why: str, takeoff_alt_m: float | None = None
    ) -> tuple[Event, ...]:
        if mode == self.mode:
            return ()
        self.mode = mode
        return (ModeChanged(mode, why, takeoff_alt_m),)

    # --- requests ----------------------------------------------------------------------------
    def arm_refusal(self, now_us: int, on_ground: bool) -> str | None:
        """Why arming is refused now (None: it may arm)."""
        if self.failsafe_active:
            return "Arming denied: failsafe active"
        if not on_ground:
            return "Arming denied: not on the ground"
        if self.mode == AUTO_LAND:
            return "Arming denied: mode AUTO.LAND"
        if self.in_offboard and not self.offboard_signal_ok(now_us):
            return "Arming denied: no offboard setpoint"
        return None

    def request_arm(self, now_us: int, on_ground: bool, by: str) -> Decision:
        """Arm (already armed: accepted, nothing changes); ``by`` names the requester."""
        refusal = None if self.armed else self.arm_refusal(now_us, on_ground)
        if refusal:
            return Decision(refusal)
        return Decision(events=self._set_armed(True, f"by {by}"))

    def request_disarm(self, on_ground: bool, by: str, force_code: float = 0.0) -> Decision:
        """Disarm; in the air only with ``force_code`` == FORCE_DISARM_MAGIC."""
        if self.armed and not on_ground and force_code != FORCE_DISARM_MAGIC:
            return Decision("Disarm denied: flying (force: param2=21196)")
        return Decision(events=self._set_armed(False, f"by {by}"))

    def mode_refusal(self, mode: tuple[int, int], now_us: int) -> str | None:
        """Why ``mode`` (PX4 main, sub) is refused now (None: it may be entered)."""
        if mode not in FLOWN_MODES:
            return f"Mode ({mode[0]},{mode[1]}) not supported"
        if mode == AUTO_MISSION and mode != self.mode and self.mission_refusal:
            return self.mission_refusal
        if mode[0] == px4.MAIN_OFFBOARD and not self.offboard_signal_ok(now_us):
            return REJECT_MODE_TEXT.format("Offboard")  # mode_util::nav_state_names
        if self.failsafe_active and mode != AUTO_LAND:
            return "Mode change denied: failsafe active"
        return None

    def request_mode(
        self, mode: tuple[int, int], now_us: int, by: str, takeoff_alt_m: float | None = None
    ) -> Decision:
        """Enter ``mode`` (already in it: accepted, nothing changes); ``takeoff_alt_m`` for
        AUTO.TAKEOFF (None: the default altitude)."""
        refusal = self.mode_refusal(mode, now_us)
        if refusal:
            return Decision(refusal)
        self.offboard_fallback = False  # the user's intention changed: no return to OFFBOARD
        return Decision(events=self._set_mode(mode, f"by {by}", takeoff_alt_m))

    def mode_done(self, next_mode: tuple[int, int]) -> tuple[Event, ...]:
        """A built-in mode finished its job (take-off reached, home reached): ``next_mode``."""
        done = px4.MODE_NAMES[self.mode]
        return self._set_mode(next_mode, f"{done} done")

    def fly_failsafe(self, now_us: int, actions: Sequence[str], why: str) -> tuple[Event, ...]:
        """A failsafe (e.g. the geofence's, ``plant_sitl.fence_failsafe``) flies the first of
        ``actions`` this vehicle can enter, in the firmware's order of preference ("hold",
        "return", "land", ... : :attr:`FAILSAFE_MODES`; "disarm" stops the motors); each one
        refused is said, with the mode refusal's words (e.g. ArduCopter's "Mode change to
        SMART_RTL failed: ...", as ``Copter::set_mode`` says it before the next is tried)."""
        said: list[Event] = []
        for action in actions:
            if action == "disarm":
                return (*said, *self._set_armed(False, why))
            mode = self.FAILSAFE_MODES.get(action)
            refusal = f"{action} not flown" if mode is None else self.mode_refusal(mode, now_us)
            if refusal is None:
                self.offboard_fallback = False
                if mode == self.mode:  # already there: fly it again from here (a hold stops)
                    return (*said, self._reengaged())
                return (*said, *self._set_mode(mode, why))
            said.append(Notice("warning", refusal))
        return tuple(said)

    def _reengaged(self) -> Event:
        return Engaged(self.mode)

    def target_received(self, now_us: int) -> bool:
        """A valid offboard setpoint (actuator, position or attitude target) arrived at
        ``now_us``; True when it drives the motors (armed in OFFBOARD, no failsafe), False when
        it only keeps the signal alive."""
        self.last_target_us = now_us
        return self.offboard_flying

    # --- supervision (once per tick, in this order) ------------------------------------------
    def check_offboard_signal(self, now_us: int) -> tuple[Event, ...]:
        """The failsafe: armed in OFFBOARD with the signal lost, the offboard-loss action.

        ``failsafe`` "firmware" is PX4's: 1.13 ``Commander::offboard_control_update`` (the
        signal is lost ``COM_OF_LOSS_T`` after the last setpoint) and ``state_machine_helper.cpp``
        ``set_nav_state`` (no RC: ``set_offboard_loss_nav_state(COM_OBL_ACT)``, only the
        navigation state changes); 1.14+ ``OffboardChecks::checkAndReport`` and
        ``Failsafe::checkModeFallback`` (``COM_OBL_RC_ACT``, no RC check on that path, no
        ``COM_FAIL_ACT_T`` hold first). The mode asked for stays OFFBOARD, so when setpoints come
        back the vehicle returns to OFFBOARD (1.13: ``set_nav_state``'s else-branch; 1.14+: the
        ``WhenConditionClears`` action is removed). Terminate, lockdown and disarm stop the
        motors: here a disarm (PX4's termination and lockdown keep the armed state, motors off).
        """
        if self.offboard_fallback:
            if not self.offboard_signal_ok(now_us):
                return ()
            self.offboard_fallback = False
            back = Notice("info", "Failsafe cleared: offboard setpoints are back")
            return (back, *self._set_mode(OFFBOARD, "offboard signal back"))
        if not (self.armed and self.in_offboard) or self.offboard_signal_ok(now_us):
            return ()
        lost = self.offboard_timeout_s
        if self.failsafe == "firmware":
            action = self.offboard_loss_action
            param = f"{self.release.offboard_loss_param} {self.offboard_loss_code}"
            notice = Notice("critical", f"Failsafe: no offboard target {lost:.2f} s, {action} "
                                        f"({self.release.name} {param})")  # fmt: skip
            if action not in _FALLBACK_MODES:
                return (notice, *self._set_armed(False, f"failsafe {action}"))
            self.offboard_fallback = True
            return (notice, *self._set_mode(_FALLBACK_MODES[action], "offboard lost"))
        if self.failsafe == "kill":
            notice = Notice("critical", f"Failsafe: no offboard target {lost:.2f} s, kill")
            return (notice, *self._set_armed(False, "failsafe kill"))
        self.failsafe_active = True
        notice = Notice("critical", f"Failsafe: no offboard target {lost:.2f} s, land")
        return (notice, *self._set_mode(AUTO_LAND, "offboard lost"))

    def builtin_command(self, on_ground: bool) -> BuiltinCommand | None:
        """What the built-in modes do this tick (None: they do not fly; OFFBOARD or disarmed)."""
        if not self.builtin_flying:
            return None
        if on_ground and self.mode not in (AUTO_LAND, AUTO_TAKEOFF, AUTO_MISSION):
            return BuiltinCommand.IDLE
        return BuiltinCommand.FLY

    def check_landing(self, now_us: int, on_ground: bool) -> tuple[Event, ...]:
        """Land detection in AUTO.LAND: disarm after ``landed_disarm_s`` on the ground (the
        timer restarts whenever the vehicle leaves the ground)."""
        if not (self.armed and self.mode == AUTO_LAND):
            return ()
        if not on_ground:
            self._ground_since_us = None
        elif self._ground_since_us is None:
            self._ground_since_us = now_us
        elif (now_us - self._ground_since_us) * 1e-6 >= self.landed_disarm_s:
            return self._set_armed(False, "landed")
        return ()
