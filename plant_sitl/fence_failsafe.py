"""What each firmware does with its geofence: the breach check, the action, the arming check (pure).

The fence is the uploaded list (``plant_sitl.geofence``) plus each firmware's parameter fences.
:class:`Px4Geofence` and :class:`ArduCopterFence` keep the breach state and answer, once per
tick, with the firmware's messages and the failsafe actions in the order the firmware tries
them ("hold", "return", "land", "brake", "smart_rtl", "disarm"), which the commander turns into
mode changes (``Commander.fly_failsafe``). Both only act while armed; a breach is reported once, and
a new one needs the vehicle back inside first (ArduCopter: or 20 m further out than the breach,
its backup fence).

PX4 (``src/modules/navigator/geofence.cpp``, ``navigator_main.cpp``, commander):

* every 200 ms (``Navigator::geofence_breach_check``) the estimate is tested against
  GF_MAX_HOR_DIST (``Geofence::isCloserThanMaxDistToHome``: breached at dist_xy >= the limit,
  0 off), GF_MAX_VER_DIST (``isBelowMaxAltitude``: altitude above home >= the limit, 0 off) and
  the zones (``isInsidePolygonOrCircle``: every zone must allow the point);
* the action is GF_ACTION (``geofence_params.c``: 0 none, 1 warning, 2 hold (default), 3 return,
  4 terminate, 5 land). 1.13: ``Commander::run`` switches, on the breach's first check, to
  AUTO.LOITER, AUTO.RTL or AUTO.LAND, or terminates ("Geofence violation! Flight terminated").
  1.14 on: ``GeofenceChecks::checkAndReport`` raises ``geofence_breached`` when GF_ACTION is not
  none, and ``Failsafe::checkStateAndMode`` flies ``fromGfActParam``'s action (Hold, RTL, Land,
  cleared by a mode change or disarm; Terminate never clears), saying "Failsafe activated"
  (``FailsafeBase::notifyUser``). The checks' words for the breach ("Geofence violation:
  approaching or outside geofence", "...exceeding maximum distance to Home", "...exceeding
  maximum altitude above Home") are the arming refusal, and plant-sitl also says them once per
  breach in flight (PX4 1.14+ sends them through its events interface);
* a fence list is loaded zone by zone (``Geofence::_updateFence``): a zone that does not allow
  home is dropped with "Geofence invalid, doesn't contain Home position"
  (``checkHomeRequirementsForGeofence``), and in flight with GF_ACTION not none one that does
  not allow the vehicle's position with "Geofence invalid, doesn't contain current vehicle
  position" (``checkCurrentPositionRequirementsForGeofence``).

ArduCopter 4.5 (``libraries/AC_Fence/AC_Fence.cpp``, ``ArduCopter/fence.cpp``):

* with FENCE_ENABLE 1, the fences FENCE_TYPE selects (bit 0 max altitude FENCE_ALT_MAX above
  home, bit 1 circle FENCE_RADIUS about home, bit 2 the uploaded zones, bit 3 min altitude
  FENCE_ALT_MIN, armed only once FENCE_ALT_MIN + FENCE_MARGIN is reached and not while landing)
  are checked (``AC_Fence::check``, ``check_fence_alt_max``, ``check_fence_circle``,
  ``check_fence_polygon``: breached at altitude >= FENCE_ALT_MAX and home distance >=
  FENCE_RADIUS; a breached altitude or circle fence breaches again 20 m further out);
* a new breach says "<fences> breached" (``AC_Fence::print_fence_message``, e.g. "Circle fence
  breached", "Max Alt and Polygon fences breached"), then ``Copter::fence_check`` acts on
  FENCE_ACTION (0 report only, 1 RTL or land (default), 2 always land, 3 SmartRTL or RTL or land,
  4 brake or land, 5 SmartRTL or land): on the ground it disarms, more than 100 m outside
  (AC_FENCE_GIVE_UP_DISTANCE) it lands, else it tries the action's modes in turn; once no fence
  is breached it says "Fence breach cleared";
* the pre-arm checks (``AC_Fence::pre_arm_check``) answer "PreArm: " and "Fences enabled, but none
  selected", "Vehicle breaching <fences>", "Circle FENCE_MARGIN is greater than FENCE_RADIUS",
  "FENCE_MARGIN too big" and the others of :meth:`ArduCopterFence.arm_refusal`.

The check runs at ArduCopter's main-loop task rate here, 25 Hz (``fence_check`` in
``Copter.cpp``'s scheduler table); PX4's at its 200 ms.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from plant_sitl.commander import Event, Notice
from plant_sitl.geofence import FENCE_LIST, Fence, FenceItem, load_fence

GF_NONE, GF_WARN, GF_HOLD, GF_RETURN, GF_TERMINATE, GF_LAND = range(6)
GF_ACTIONS = {0: "none", 1: "warning", 2: "hold", 3: "return", 4: "terminate", 5: "land"}
"""PX4's GF_ACTION values (``geofence_params.c``)."""

FENCE_ACTIONS = {
    0: "report only",
    1: "RTL or land",
    2: "always land",
    3: "SmartRTL or RTL or land",
    4: "brake or land",
    5: "SmartRTL or land",
}
"""ArduCopter's FENCE_ACTION values (``AC_Fence::var_info``)."""
_AP_CHAINS = {
    1: ("return", "land"),
    2: ("land",),
    3: ("smart_rtl", "return", "land"),
    4: ("brake", "land"),
    5: ("smart_rtl", "land"),
}

ALT_MAX, CIRCLE, POLYGON, ALT_MIN = 1, 2, 4, 8
"""FENCE_TYPE bits (AC_FENCE_TYPE_*)."""
_NAMES = ((ALT_MAX, "Max Alt"), (CIRCLE, "Circle"), (POLYGON, "Polygon"), (ALT_MIN, "Min Alt"))
BACKUP_M = 20.0
"""AC_FENCE_ALT_MAX/ALT_MIN/CIRCLE_RADIUS_BACKUP_DISTANCE (Copter)."""
GIVE_UP_M = 100.0
"""AC_FENCE_GIVE_UP_DISTANCE: further out than this, ArduCopter lands."""

WHY = "geofence breached"
_NO_HOME = "Geofence invalid, doesn't contain Home position"


@dataclass(frozen=True)
class FenceView:
    """What the fence reads of the vehicle: its estimate and home (NED m from the origin), and
    whether it is on the ground or landing."""

    p_ned: tuple[float, float, float]
    home_ned: tuple[float, float, float]
    on_ground: bool
    landing: bool = False

    @property
    def alt_above_home_m(self) -> float:
        """Altitude above home, m."""
        return self.home_ned[2] - self.p_ned[2]

    @property
    def home_distance_m(self) -> float:
        """Horizontal distance from home, m."""
        return math.hypot(self.p_ned[0] - self.home_ned[0], self.p_ned[1] - self.home_ned[1])


@dataclass(frozen=True)
class Response:
    """What the firmware does about its fence this tick: messages, then the failsafe actions
    in the order tried (empty: none)."""

    notices: tuple[Notice, ...] = ()
    actions: tuple[str, ...] = ()


class FenceLists(Protocol):
    """What the fence reads of the vehicle's lists (``plant_sitl.mission_store.MissionStore``)."""

    def items(self, mission_type: int) -> Sequence[FenceItem]: ...

    def changes(self, mission_type: int) -> int: ...


class FailsafeCommander(Protocol):
    """What the fence needs of the commander (``plant_sitl.commander.Commander``)."""

    @property
    def armed(self) -> bool: ...

    def fly_failsafe(self, now_us: int, actions: Sequence[str], why: str) -> tuple[Event, ...]: ...


class _FenceMonitor:
    """The supervision both firmwares share: reload on a new list, check at the firmware's
    period while armed, hand the actions to the commander."""

    period_us = 200_000

    def __init__(self, origin: Sequence[float]) -> None:
        self.origin = tuple(float(c) for c in origin)
        self.fence = Fence()
        self._loaded = 0
        self._next_us = 0
        self._was_armed = False

    def supervise(
        self,
        now_us: int,
        lists: FenceLists,
        view: Callable[[], FenceView],
        commander: FailsafeCommander,
    ) -> tuple[Event, ...]:
        """One tick: what the fence says and makes the commander do (``view`` is called only
        when the fence needs the estimate).

        Parameters
        ----------
        now_us : int
            Simulated time, µs.
        lists : FenceLists
            The vehicle's lists; the fence list is reloaded when it changed.
        view : callable
            The vehicle's estimate now, as a :class:`FenceView`.
        commander : FailsafeCommander
            Flies the failsafe actions.

        Returns
        -------
        tuple of Event
            Notices and the commander's events, for the server to execute.
        """
        events: list[Event] = []
        if lists.changes(FENCE_LIST) != self._loaded:
            self._loaded = lists.changes(FENCE_LIST)
            self.fence = load_fence(lists.items(FENCE_LIST), self.origin)
            events += self.loaded(view(), commander.armed)
        if not commander.armed:
            self._was_armed = False
            return tuple(events)
        if not self._was_armed:
            self._was_armed = True
            self.reset()
        if now_us < self._next_us:
            return tuple(events)
        self._next_us = now_us + self.period_us
        response = self.check(view())
        events += response.notices
        if response.actions:
            events += commander.fly_failsafe(now_us, response.actions, WHY)
        return tuple(events)

    def loaded(self, view: FenceView, armed: bool) -> tuple[Notice, ...]:
        """What the firmware does with a new list (:attr:`fence` holds it)."""
        return ()

    def reset(self) -> None:
        """Forget the breach state (on arming)."""

    def check(self, view: FenceView) -> Response:
        """The breach check at ``view``."""
        raise NotImplementedError


@dataclass(frozen=True)
class Px4FenceSettings:
    """PX4's geofence parameters (``geofence_params.c``)."""

    action: int = GF_HOLD  # [GF_ACTION]
    max_hor_dist_m: float = 0.0  # [GF_MAX_HOR_DIST], 0: off
    max_ver_dist_m: float = 0.0  # [GF_MAX_VER_DIST], 0: off


class Px4Geofence(_FenceMonitor):
    """PX4's geofence (module docstring).

    Parameters
    ----------
    origin : sequence of float
        The NED origin (lat_deg, lon_deg, alt_m).
    failsafe_framework : bool
        PX4 1.14 and later (the failsafe framework's "Failsafe activated"); False: 1.13.
    """

    period_us = 200_000  # Navigator::geofence_breach_check's GEOFENCE_CHECK_INTERVAL_US

    def __init__(self, origin: Sequence[float], failsafe_framework: bool) -> None:
        super().__init__(origin)
        self.settings = Px4FenceSettings()
        self.failsafe_framework = failsafe_framework
        self._breached = False

    def set_action(self, value: float) -> None:
        """PARAM_SET GF_ACTION."""
        self.settings = dataclasses.replace(self.settings, action=int(value))

    def violations(self, view: FenceView) -> tuple[str, ...]:
        """The checks' words for each fence ``view`` breaches (empty: inside)."""
        s, out = self.settings, []
        if s.max_hor_dist_m > 0 and not view.home_distance_m < s.max_hor_dist_m:
            out.append("Geofence violation: exceeding maximum distance to Home")
        if s.max_ver_dist_m > 0 and not view.alt_above_home_m < s.max_ver_dist_m:
            out.append("Geofence violation: exceeding maximum altitude above Home")
        if self.fence.breached(view.p_ned[0], view.p_ned[1]):
            out.append("Geofence violation: approaching or outside geofence")
        return tuple(out)

    def loaded(self, view: FenceView, armed: bool) -> tuple[Notice, ...]:
        """Drop the zones that fail ``Geofence::_updateFence``'s checks, saying why."""
        notices = []
        flying = self.settings.action != GF_NONE and not view.on_ground
        for zone in self.fence.zones:
            home_ok = zone.allows(view.home_ned[0], view.home_ned[1])
            here_ok = not flying or zone.allows(view.p_ned[0], view.p_ned[1])
            if not home_ok:
                notices.append(Notice("critical", _NO_HOME))
            if not here_ok:
                notices.append(Notice("critical", "Geofence invalid, doesn't contain current "
                                                  "vehicle position"))  # fmt: skip
            if not (home_ok and here_ok):
                self.fence = self.fence.without(zone)
        return tuple(notices)

    def reset(self) -> None:
        self._breached = False

    def check(self, view: FenceView) -> Response:
        """The breach check: on a new breach, the words and GF_ACTION's action."""
        action = self.settings.action
        violations = self.violations(view) if action != GF_NONE else ()
        new = bool(violations) and not self._breached
        self._breached = bool(violations)
        if not new:
            return Response()
        notices = [Notice("critical", text) for text in violations]
        if action == GF_WARN:
            return Response(tuple(notices))
        if self.failsafe_framework:
            notices.append(Notice("critical", "Failsafe activated"))
        elif action == GF_TERMINATE:
            notices.append(Notice("critical", "Geofence violation! Flight terminated"))
        acts = {GF_HOLD: "hold", GF_RETURN: "return", GF_LAND: "land", GF_TERMINATE: "disarm"}
        return Response(tuple(notices), (acts[action],))

    def arm_refusal(self, view: FenceView) -> str | None:
        """Why the fence refuses arming (``GeofenceChecks::checkAndReport``, every mode).

        Parameters
        ----------
        view : FenceView
            The vehicle now.

        Returns
        -------
        str or None
            The first breach's words while GF_ACTION is not none; None: arming may go on.
        """
        if self.settings.action == GF_NONE:
            return None
        violations = self.violations(view)
        return violations[0] if violations else None


@dataclass(frozen=True)
class ArduFenceSettings:
    """ArduCopter's fence parameters (``AC_Fence::var_info``; metres)."""

    enable: int = 0  # [FENCE_ENABLE]
    type_mask: int = ALT_MAX | CIRCLE | POLYGON  # [FENCE_TYPE], Copter's default 7
    action: int = 1  # [FENCE_ACTION]
    alt_max_m: float = 100.0  # [FENCE_ALT_MAX]
    alt_min_m: float = -10.0  # [FENCE_ALT_MIN]
    radius_m: float = 300.0  # [FENCE_RADIUS]
    margin_m: float = 2.0  # [FENCE_MARGIN]


def fence_names(fences: int) -> str:
    """The fences of a FENCE_TYPE mask by name, as ``AC_Fence::get_fence_names`` writes them.

    Parameters
    ----------
    fences : int
        FENCE_TYPE bits.

    Returns
    -------
    str
        "Circle fence", "Max Alt and Circle fences", ... ("" for none).
    """
    names = [name for bit, name in _NAMES if fences & bit]
    if not names:
        return ""
    text = names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
    return f"{text} fence{'s' if len(names) > 1 else ''}"


class ArduCopterFence(_FenceMonitor):
    """ArduCopter's fence (module docstring)."""

    period_us = 40_000

    def __init__(self, origin: Sequence[float]) -> None:
        super().__init__(origin)
        self.settings = ArduFenceSettings()
        self.reset()

    def reset(self) -> None:
        self.breaches = 0
        self._backup_m = {ALT_MAX: 0.0, CIRCLE: 0.0, ALT_MIN: 0.0}
        self._floor_enabled = False

    def set_enabled(self, enabled: bool) -> None:
        """FENCE_ENABLE (and MAV_CMD_DO_FENCE_ENABLE): disabling clears every breach."""
        self.settings = dataclasses.replace(self.settings, enable=int(enabled))
        if not enabled:
            self.breaches = 0

    def enable_command(self, param1: float) -> bool:
        """MAV_CMD_DO_FENCE_ENABLE (``GCS_MAVLINK::handle_command_do_fence_enable``, 4.5): 0
        disables, 1 enables (refused with no fence present), 2 disables the floor; anything
        else is refused. True: accepted."""
        if param1 == 0:
            self.set_enabled(False)
        elif param1 == 1 and self.present():
            self.set_enabled(True)
        elif param1 == 2:
            self._floor_enabled = False
        else:
            return False
        return True

    def sys_status_geofence(self) -> tuple[bool, bool, bool]:
        """SYS_STATUS's MAV_SYS_STATUS_GEOFENCE bits, (present, enabled, healthy), as
        ``AC_Fence::sys_status_present``, ``sys_status_enabled`` (not with FENCE_ACTION report
        only) and ``sys_status_failed`` (a breach) give them (4.5)."""
        present = bool(self.present())
        enabled = present and self.settings.action != 0 and bool(self.settings.enable)
        return present, enabled, not (present and self.breaches)

    def present(self) -> int:
        """``AC_Fence::present``: the configured fences there is something to check for."""
        mask = ALT_MAX | CIRCLE | ALT_MIN | (POLYGON if self.fence.zones else 0)
        return self.settings.type_mask & mask

    def enabled_fences(self) -> int:
        """The fences checked now (the floor only once armed at its altitude)."""
        if not self.settings.enable:
            return 0
        floor = ALT_MIN if self._floor_enabled else 0
        return self.present() & (~ALT_MIN | floor)

    def distances_m(self, view: FenceView) -> dict[int, float]:
        """How far outside each fence ``view`` is (m; <= 0 inside)."""
        s, alt = self.settings, view.alt_above_home_m
        return {
            ALT_MAX: alt - s.alt_max_m,
            ALT_MIN: s.alt_min_m - alt,
            CIRCLE: view.home_distance_m - s.radius_m,
            POLYGON: self.fence.distance_outside_m(view.p_ned[0], view.p_ned[1]),
        }

    def breached_now(self, view: FenceView, fences: int) -> int:
        """Which of ``fences`` ``view`` is outside of (the limits count as outside)."""
        d = self.distances_m(view)
        out = 0
        for bit in (ALT_MAX, ALT_MIN, CIRCLE):
            if fences & bit and d[bit] >= 0.0:
                out |= bit
        if fences & POLYGON and self.fence.breached(view.p_ned[0], view.p_ned[1]):
            out |= POLYGON
        return out

    def check(self, view: FenceView) -> Response:
        """``AC_Fence::check`` and ``Copter::fence_check``: new breaches, their words and
        FENCE_ACTION's modes; the clearing."""
        s = self.settings
        if not s.enable:
            self.breaches = 0
            return Response()
        landing = view.landing or view.on_ground
        alt = view.alt_above_home_m
        if s.type_mask & ALT_MIN and not landing and alt >= s.alt_min_m + s.margin_m:
            self._floor_enabled = True  # AC_Fence::auto_enable_fence_floor
        if landing:
            self._floor_enabled = False
        fences = self.enabled_fences()
        self.breaches &= fences
        orig, now = self.breaches, self.breached_now(view, fences)
        d = self.distances_m(view)
        new = 0
        for bit in (ALT_MAX, ALT_MIN, CIRCLE, POLYGON):
            if not now & bit:
                self.breaches &= ~bit
                if bit in self._backup_m:
                    self._backup_m[bit] = 0.0
                continue
            backup = self._backup_m.get(bit, 0.0)
            if not orig & bit or (bit != POLYGON and backup and d[bit] >= backup):
                new |= bit
                self.breaches |= bit
                if bit != POLYGON:
                    self._backup_m[bit] = d[bit] + BACKUP_M
        if not new:
            if orig and not self.breaches and not view.on_ground:
                return Response((Notice("notice", "Fence breach cleared"),))
            return Response()
        notices = () if view.on_ground else (Notice("notice", f"{fence_names(new)} breached"),)
        if s.action == 0:
            return Response(notices)
        if view.on_ground:
            return Response(notices, ("disarm",))
        if max(d[bit] for bit in (ALT_MAX, ALT_MIN, CIRCLE, POLYGON) if new & bit) > GIVE_UP_M:
            return Response(notices, ("land",))
        return Response(notices, _AP_CHAINS.get(s.action, _AP_CHAINS[1]))

    def arm_refusal(self, view: FenceView) -> str | None:
        """Why the fence's pre-arm check refuses arming (``AC_Fence::pre_arm_check``).

        Parameters
        ----------
        view : FenceView
            The vehicle now.

        Returns
        -------
        str or None
            "PreArm: " and the first failure; None: the check passes.
        """
        why = self._pre_arm(view)
        return None if why is None else f"PreArm: {why}"

    def _pre_arm(self, view: FenceView) -> str | None:
        s = self.settings
        if s.enable and not self.present():
            return "Fences enabled, but none selected"
        if not s.enable or not s.type_mask:
            return None
        if s.type_mask & POLYGON:
            circles = (z for z in self.fence.zones if z.is_circle and z.inclusion)
            if any(z.radius_m < s.margin_m for z in circles):
                return "Polygon fence margin is greater than inclusion circle radius"
        if s.radius_m < 0:
            return "Invalid Circle FENCE_RADIUS value"
        if s.radius_m < s.margin_m:
            return "Circle FENCE_MARGIN is greater than FENCE_RADIUS"
        if s.alt_max_m < 0:
            return "Invalid FENCE_ALT_MAX value"
        if s.alt_min_m < -100.0:
            return "Invalid FENCE_ALT_MIN value"
        breaching = self.breached_now(view, self.present() & ~ALT_MIN)
        if breaching:
            return f"Vehicle breaching {fence_names(breaching)}"
        if s.margin_m < 0:
            return "Invalid FENCE_MARGIN value"
        if s.alt_max_m < s.alt_min_m:
            return "FENCE_ALT_MAX < FENCE_ALT_MIN"
        if s.alt_max_m - s.alt_min_m <= 2.0 * s.margin_m:
            return "FENCE_MARGIN too big"
        return None
