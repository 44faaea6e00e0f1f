"""The offboard's command client: COMMAND_LONGs one at a time, matched to their COMMAND_ACK.

Commands wait in a queue and go out one at a time: the next leaves only once the vehicle has
answered the one before (ACCEPTED or a refusal; IN_PROGRESS is not an answer). A command that
gets no answer within ``timeout_s`` is sent again, with ``confirmation`` counting the tries, at
most ``retries`` times; then the flight fails. The client has no clock and no socket of its own:
the caller passes the (wall) time to :meth:`CommandClient.service` and gives it the function
that sends, and hands it the vehicle's COMMAND_ACKs (:meth:`CommandClient.on_ack`). What an
answer means for the flight is the sequencer's business (``offboard.sequencer``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass

from offboard.sequencer import FlightError, Request
from quadlink import arducopter, px4, px4_release
from quadlink.mav import mavlink

STREAM_IDS = (
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
)
"""The streams the offboard flies on; it sets each to the control rate."""
STATE_STREAM_HZ = {mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0}
"""The vehicle-state streams it also asks for, at their rate (the landed state: ArduPilot
sends it only on request)."""

MAV_COMMANDS: dict[Request, tuple[int, tuple[float, ...]]] = {
    Request.OFFBOARD: (
        mavlink.MAV_CMD_DO_SET_MODE,
        (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, px4.MAIN_OFFBOARD, 0),
    ),
    Request.ARM: (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,)),
    Request.DISARM: (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,)),
    Request.FORCED_DISARM: (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, 21196.0)),
    Request.HOLD: (
        mavlink.MAV_CMD_DO_SET_MODE,
        (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, px4.MAIN_AUTO, px4.SUB_AUTO_LOITER),
    ),
    Request.LAND: (
        mavlink.MAV_CMD_DO_SET_MODE,
        (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, px4.MAIN_AUTO, px4.SUB_AUTO_LAND),
    ),
}
"""The sequencer's requests (``offboard.sequencer.Request``) as COMMAND_LONGs to PX4: command
and first parameters (21196: the forced disarm of PX4 and ArduPilot)."""

_ARDUCOPTER_MODES = {
    Request.OFFBOARD: arducopter.GUIDED,
    Request.HOLD: arducopter.LOITER,
    Request.LAND: arducopter.LAND,
}


def mav_commands(autopilot: int) -> dict[Request, tuple[int, tuple[float, ...], str]]:
    """The sequencer's requests as ``(command, params, what)`` for the vehicle's autopilot
    (HEARTBEAT ``autopilot``): ArduPilot's GUIDED, LOITER and LAND for PX4's OFFBOARD,
    AUTO.LOITER and AUTO.LAND; arming the same."""
    table = {r: (*MAV_COMMANDS[r], r.value) for r in MAV_COMMANDS}
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        for request, mode in _ARDUCOPTER_MODES.items():
            params = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)
            table[request] = (
                mavlink.MAV_CMD_DO_SET_MODE,
                params,
                f"{arducopter.mode_name(mode)} mode",
            )
    return table


def is_offboard_mode(autopilot: int, custom_mode: int) -> bool:
    """True when a HEARTBEAT's ``custom_mode`` is the mode in which the offboard flies (PX4's
    OFFBOARD, ArduCopter's GUIDED or GUIDED_NOGPS)."""
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return int(custom_mode) in arducopter.GUIDED_MODES
    return px4.modes_from_custom_mode(custom_mode)[0] == px4.MAIN_OFFBOARD


def mode_name(autopilot: int, custom_mode: int) -> str:
    """The vehicle's name of a HEARTBEAT's ``custom_mode``."""
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return arducopter.mode_name(custom_mode)
    return px4.mode_name(custom_mode)


_PX4_DOES = {
    "POSCTL": "it holds position",
    "AUTO.LOITER": "it holds position",
    "AUTO.LAND": "it lands and disarms",
    "AUTO.RTL": "it returns home and lands",
}
_ARDUCOPTER_DOES = {
    arducopter.LOITER: "it holds position",
    arducopter.BRAKE: "it stops and holds",
    arducopter.POSHOLD: "it holds position",
    arducopter.ALT_HOLD: "it holds altitude",
    arducopter.LAND: "it lands and disarms",
    arducopter.RTL: "it returns home and lands",
}


def px4_version_of(autopilot: int, version) -> tuple[int, int, int] | None:
    """The PX4 release an AUTOPILOT_VERSION message (or None) gives; None for ArduPilot, for
    no message, or for a build that reports no version."""
    if version is None or autopilot != mavlink.MAV_AUTOPILOT_PX4:
        return None
    return px4_release.release_of(version.flight_sw_version)


def describe_mode(
    autopilot: int, custom_mode: int, px4_version: tuple[int, ...] | None = None
) -> str:
    """A HEARTBEAT's mode and what the vehicle does in it, for the operator: e.g. "POSCTL (PX4
    1.14's offboard-loss fallback: it holds position)".

    Parameters
    ----------
    autopilot : int
        HEARTBEAT ``autopilot``.
    custom_mode : int
        HEARTBEAT ``custom_mode``.
    px4_version : tuple of int or None
        The PX4 release AUTOPILOT_VERSION gave (None: unknown); it tells which mode is that
        release's offboard-loss fallback without RC (``quadlink.px4_release``: 1.13 COM_OBL_ACT
        default Land, 1.14 on COM_OBL_RC_ACT default Position).
    """
    name = mode_name(autopilot, custom_mode)
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        does = _ARDUCOPTER_DOES.get(int(custom_mode))
        return f"{name} ({does})" if does else name
    does = _PX4_DOES.get(name)
    if does is None:
        return name
    if px4_version is not None and tuple(px4_version[:2]) in px4_release.RELEASES:
        rel = px4_release.release(tuple(px4_version[:2]))
        fallback = {"land": "AUTO.LAND", "position": "POSCTL"}[rel.offboard_loss_no_rc]
        if name == fallback:
            param = f"{rel.offboard_loss_param} 0"
            label = f"PX4 {px4_version[0]}.{px4_version[1]}"
            return f"{name} ({label}'s offboard-loss fallback, {param}: {does})"
    return f"{name} ({does})"


def stream_rate_commands(rate_hz: float) -> list[tuple[int, tuple[float, ...], str]]:
    """(command, params, what) setting each of STREAM_IDS to ``rate_hz`` (Hz)."""
    interval_us = round(1e6 / rate_hz)
    return [
        (
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            (msg_id, interval_us),
            f"{mavlink.mavlink_map[msg_id].msgname} at {rate_hz:g} Hz",
        )
        for msg_id in STREAM_IDS
    ] + [
        (
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            (msg_id, round(1e6 / hz)),
            f"{mavlink.mavlink_map[msg_id].msgname} at {hz:g} Hz",
        )
        for msg_id, hz in STATE_STREAM_HZ.items()
    ]


SendCommand = Callable[[int, tuple[float, ...], int], None]
"""``send(command, params, confirmation)``: puts one COMMAND_LONG on the link."""


@dataclass
class PendingCommand:
    """One command: its MAV_CMD, parameters (the first ones; the link pads with zeros), what it
    is for the messages, the caller's ``tag``, and the tries so far."""

    command: int
    params: tuple[float, ...]
    what: str
    tag: Hashable = None
    attempts: int = 0
    sent_s: float = -math.inf


@dataclass(frozen=True)
class CommandAnswer:
    """The vehicle's final answer to ``request``: a MAV_RESULT other than IN_PROGRESS."""

    request: PendingCommand
    result: int

    @property
    def accepted(self) -> bool:
        """True for MAV_RESULT_ACCEPTED."""
        return self.result == mavlink.MAV_RESULT_ACCEPTED

    @property
    def result_name(self) -> str:
        """The MAV_RESULT's name, e.g. ``MAV_RESULT_DENIED``."""
        entry = mavlink.enums["MAV_RESULT"].get(self.result)
        return entry.name if entry is not None else f"MAV_RESULT {self.result}"


class CommandClient:
    """The queue of commands, one in flight, with retries (module docstring).

    Parameters
    ----------
    send : callable
        ``send(command, params, confirmation)`` sends one COMMAND_LONG.
    timeout_s : float
        Time (s, the clock of the ``now_s`` given to :meth:`service`) to wait for an answer
        before sending again.
    retries : int
        Sends after the first; when the last one times out, :meth:`service` raises.
    """

    def __init__(self, send: SendCommand, timeout_s: float, retries: int) -> None:
        self._send = send
        self.timeout_s = timeout_s
        self.retries = retries
        self._queue: list[PendingCommand] = []
        self.pending: PendingCommand | None = None

    @property
    def idle(self) -> bool:
        """True when no command is in flight or waiting."""
        return self.pending is None and not self._queue

    def submit(
        self, command: int, params: tuple[float, ...], what: str, tag: Hashable = None
    ) -> None:
        """Queue a command; it leaves at a :meth:`service` once those before it are answered."""
        self._queue.append(PendingCommand(command, tuple(params), what, tag))

    def clear(self) -> None:
        """Forget every command, the one in flight too (its late answer will be ignored)."""
        self._queue.clear()
        self.pending = None

    def service(self, now_s: float) -> None:
        """Send the next command, or the one in flight again when ``timeout_s`` has passed since
        its last try; raise FlightError when it has had all its tries."""
        if self.pending is None and self._queue:
            self.pending = self._queue.pop(0)
        p = self.pending
        if p is None or now_s - p.sent_s < self.timeout_s:
            return
        if p.attempts > self.retries:
            raise FlightError(
                f"no COMMAND_ACK for {p.what} after {p.attempts} tries: is the vehicle "
                "still there? (check the link and the vehicle's console)"
            )
        self._send(p.command, p.params, p.attempts)
        p.attempts += 1
        p.sent_s = now_s

    def on_ack(self, msg) -> CommandAnswer | None:
        """Take a COMMAND_ACK: the answer to the command in flight (which is then done), or None
        (not for it, or IN_PROGRESS: the command stays in flight and its timer runs on)."""
        p = self.pending
        if p is None or msg.command != p.command:
            return None
        if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
            return None
        self.pending = None
        return CommandAnswer(p, msg.result)
