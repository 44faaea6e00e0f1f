"""The vehicle's mission service: what the server does with the mission protocol's actions and
the flown mission's events, and the messages that report the mission.

Small functions over explicit parts (the links, the lists, the protocol, the run), no state of
their own: :func:`apply_actions` carries out ``plant_sitl.mission_protocol``'s actions,
:func:`new_run` builds the :class:`~plant_sitl.mission_exec.MissionRun` for the stored mission,
:func:`start_refusal` says why a mission cannot start (the firmware's words),
:func:`send_events` turns the run's events into MISSION_ITEM_REACHED, MISSION_CURRENT and
STATUSTEXT, :func:`mission_current_args` fills MISSION_CURRENT as each firmware does:

- PX4 (``MavlinkMissionManager::send_mission_current``, ``get_mission_state``): sent when the
  current item changes and at 1 Hz; ``total`` the count (UINT16_MAX without a mission);
  ``mission_state`` NOT_STARTED before an item was reached, COMPLETE when finished, ACTIVE in
  AUTO.MISSION, PAUSED in AUTO.LOITER, UNKNOWN otherwise; the last MISSION_ITEM_REACHED is
  repeated with the next ten 1 Hz reports.
- ArduPilot (``GCS_MAVLINK::send_mission_current``): ``total`` excludes home (item 0);
  NO_MISSION with nothing but home, else NOT_STARTED, ACTIVE or COMPLETE from
  ``AP_Mission::state``; ``mission_mode`` 1 in AUTO, 2 otherwise. Sent on a change, and at
  1 Hz on the links that stream the EXTENDED_STATUS group (SR*_EXT_STAT, with SYS_STATUS);
  **differs**: ArduPilot sends it at that group's rate.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from plant_sitl.mission_actions import Current, Reply, Store, Text
from plant_sitl.mission_exec import (
    NAV_TAKEOFF,
    CurrentChanged,
    MissionRun,
    MissionSettings,
    Reached,
    Said,
    steps_from_items,
)
from plant_sitl.mission_protocol import MissionProtocol
from plant_sitl.mission_store import MISSION, MissionStore
from plant_sitl.streams import geodetic_from_ned, ned_from_geodetic
from quadlink.mav import mavlink

REPORT_US = 1_000_000
"""MISSION_CURRENT's period (PX4's ``_slow_rate_limiter``: 1 Hz)."""
REACHED_REPEATS = 10
"""PX4 repeats the last MISSION_ITEM_REACHED with this many 1 Hz reports."""

_LEVEL = {"info": mavlink.MAV_SEVERITY_INFO, "warning": mavlink.MAV_SEVERITY_WARNING}


def apply_actions(
    actions, links: Sequence, statustext: Callable[[int, str], None], store: MissionStore,
    protocol: MissionProtocol,
) -> bool:  # fmt: skip
    """Carry out the mission protocol's actions; True when the mission list was replaced."""
    replaced = False
    for action in actions:
        if isinstance(action, Reply):
            getattr(links[action.link].conn.mav, action.method + "_send")(*action.args)
        elif isinstance(action, Text):
            statustext(action.severity, action.text)
        elif isinstance(action, Store):
            store.replace(action.mission_type, action.items)
            replaced = replaced or action.mission_type == MISSION
        elif isinstance(action, Current):
            protocol.current_seq = action.seq
    return replaced


def start_refusal(store: MissionStore, ardupilot: bool, armed_on_ground: bool) -> str | None:
    """Why the mission cannot start now (None: it can), as the firmware says it.

    PX4 (``ModeChecks::checkAndReport``, ``Commander::printRejectMode``): no valid mission,
    "Switching to Mission is currently not available". ArduCopter (``ModeAuto::init``): only
    home, "Mode change to AUTO failed: init failed"; armed on the ground with a first command
    other than a take-off, "Auto: Missing Takeoff Cmd" and the same failure."""
    items = store.items(MISSION)
    if not ardupilot:
        return None if items else "Switching to Mission is currently not available"
    if len(items) <= 1:
        return "Mode change to AUTO failed: init failed"
    first = next((i for i in items[1:] if i.command < 100), None)  # the first NAV command
    if armed_on_ground and (first is None or first.command != NAV_TAKEOFF):
        return "Auto: Missing Takeoff Cmd"
    return None


def new_run(
    store: MissionStore, protocol: MissionProtocol, ardupilot: bool, settings: MissionSettings,
    home_ned: np.ndarray, origin: Sequence[float], k_p_per_s: float,
) -> MissionRun:  # fmt: skip
    """The stored mission, to be flown from the protocol's current item; home (NED) gives
    relative altitudes their zero, ``origin`` (lat, lon, alt AMSL) the local frame."""
    home_alt = geodetic_from_ned(home_ned, origin)[2]
    steps = steps_from_items(
        store.items(MISSION),
        lambda lat, lon, alt: np.array(ned_from_geodetic(lat, lon, alt, origin)),
        home_alt,
    )
    return MissionRun(steps, settings, ardupilot, protocol.current_seq, k_p_per_s)


class Reports:
    """When MISSION_CURRENT and the repeated MISSION_ITEM_REACHED are next due."""

    def __init__(self) -> None:
        self.next_us = 0
        self.reached: int | None = None
        self.repeats = 0
        self.started = False


def mission_current_args(
    run: MissionRun | None, protocol: MissionProtocol, store: MissionStore, ardupilot: bool,
    mode: str, started: bool,
) -> tuple[int, int, int, int]:  # fmt: skip
    """MISSION_CURRENT's ``(seq, total, mission_state, mission_mode)``; ``mode`` is "mission"
    (AUTO.MISSION, AUTO), "loiter" (PX4's AUTO.LOITER) or "other"."""
    count = len(store.items(MISSION))
    seq = protocol.current_seq if run is None else run.current
    finished = run is not None and run.finished
    if ardupilot:
        total = max(count - 1, 0)
        if total == 0:
            state = mavlink.MISSION_STATE_NO_MISSION
        elif finished:
            state = mavlink.MISSION_STATE_COMPLETE
        elif mode == "mission":
            state = mavlink.MISSION_STATE_ACTIVE
        else:
            state = mavlink.MISSION_STATE_PAUSED if started else mavlink.MISSION_STATE_NOT_STARTED
        return seq, total, state, 1 if mode == "mission" else 2
    if count == 0:
        return seq, 65535, mavlink.MISSION_STATE_UNKNOWN, 0
    if finished:
        state = mavlink.MISSION_STATE_COMPLETE
    elif not started:
        state = mavlink.MISSION_STATE_NOT_STARTED
    elif mode == "mission":
        state = mavlink.MISSION_STATE_ACTIVE
    elif mode == "loiter":
        state = mavlink.MISSION_STATE_PAUSED
    else:
        state = mavlink.MISSION_STATE_UNKNOWN
    return seq, count, state, 0


def send_events(
    run: MissionRun, links: Sequence, statustext: Callable[[int, str], None], reports: Reports,
    protocol: MissionProtocol, current: Callable[[], tuple[int, int, int, int]],
) -> None:  # fmt: skip
    """Send what the run reported since the last call (and clear it)."""
    events, run.events = run.events, []
    for ev in events:
        if isinstance(ev, Said):
            statustext(_LEVEL[ev.level], ev.text)
        elif isinstance(ev, Reached):
            reports.started = True
            reports.reached, reports.repeats = ev.seq, 0
            for link in links:
                link.conn.mav.mission_item_reached_send(ev.seq)
        elif isinstance(ev, CurrentChanged):
            protocol.current_seq = ev.seq
            args = current()
            for link in links:
                link.conn.mav.mission_current_send(*args)


def send_reports(
    now_us: int, links: Sequence, reports: Reports, ardupilot: bool,
    current: Callable[[], tuple[int, int, int, int]],
) -> None:  # fmt: skip
    """MISSION_CURRENT at 1 Hz, with PX4's repeats of the last MISSION_ITEM_REACHED; on
    ArduPilot only on links that stream SYS_STATUS (its EXTENDED_STATUS group)."""
    if now_us < reports.next_us:
        return
    if ardupilot:
        links = [lk for lk in links if lk.interval_us.get(mavlink.MAVLINK_MSG_ID_SYS_STATUS, 0) > 0]
    reports.next_us = now_us + REPORT_US
    args = current()
    repeat = not ardupilot and reports.reached is not None and reports.repeats < REACHED_REPEATS
    if repeat:
        reports.repeats += 1
    for link in links:
        link.conn.mav.mission_current_send(*args)
        if repeat:
            link.conn.mav.mission_item_reached_send(reports.reached)
