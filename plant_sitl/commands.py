"""What the vehicle does with what it receives: commands, mode requests, actuator targets.

``Commands.handle`` takes one accepted message of a link: COMMAND_LONG (arm/disarm, set mode,
land, set/get message interval, request message, capabilities), SET_MODE, TIMESYNC,
MISSION_REQUEST_LIST and SET_ACTUATOR_CONTROL_TARGET. The arming and mode rules are the
commander's; this module reads the MAVLink fields, asks it, and answers: every COMMAND_LONG gets
a COMMAND_ACK with an honest result, every refusal a STATUSTEXT.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from plant_sitl.clock import target_answered
from plant_sitl.commander import AUTO_LAND, Decision
from plant_sitl.link import Link, interval_us_from_hz
from plant_sitl.streams import STREAMS, send
from quadlink import px4
from quadlink.actuators import thrust_torque_from_controls
from quadlink.mav import mavlink

if TYPE_CHECKING:
    from plant_sitl.server import VehicleServer

TARGET_REFUSAL_REPORT_US = 1_000_000
"""At most one STATUSTEXT about refused actuator targets per this much simulated time."""


def _requester(msg) -> str:
    return f"{msg.get_srcSystem()}/{msg.get_srcComponent()}"


class Commands:
    """The message handlers of ``vehicle`` (a ``VehicleServer``)."""

    def __init__(self, vehicle: VehicleServer) -> None:
        self.vehicle = vehicle
        self._refusal_reported_us = -(10**12)

    def handle(self, link: Link, msg) -> None:
        """React to one received message."""
        v = self.vehicle
        link.stats.received += 1
        kind = msg.get_type()
        if kind == "SET_ACTUATOR_CONTROL_TARGET":
            self._actuator_target(link, msg)
        elif kind == "COMMAND_LONG":
            self._command_long(link, msg)
        elif kind == "SET_MODE":
            if msg.target_system in (0, v.config.system_id):
                main, sub = px4.modes_from_custom_mode(msg.custom_mode)
                self._request_mode(link, msg, None, (main, sub if main == px4.MAIN_AUTO else 0))
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:  # a request: answer with the vehicle clock in ns, as PX4 does
                link.conn.mav.timesync_send(v.now_us * 1000, msg.ts1)
        elif kind == "MISSION_REQUEST_LIST":
            link.conn.mav.mission_count_send(msg.get_srcSystem(), msg.get_srcComponent(), 0)

    # --- answers -----------------------------------------------------------------------------
    def _ack(self, link: Link, msg, command: int, result: int) -> None:
        link.conn.mav.command_ack_send(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def _deny(self, link: Link, msg, command: int, text: str) -> None:
        self.vehicle.statustext(mavlink.MAV_SEVERITY_WARNING, text)
        self._ack(link, msg, command, mavlink.MAV_RESULT_DENIED)

    def _decide(self, link: Link, msg, command: int | None, decision: Decision) -> None:
        """Carry out the commander's decision on a request; ``command`` None: SET_MODE (no
        ACK)."""
        if not decision.ok:
            if command is None:
                self.vehicle.statustext(mavlink.MAV_SEVERITY_WARNING, decision.refusal)
            else:
                self._deny(link, msg, command, decision.refusal)
            return
        self.vehicle.execute(decision.events)
        if command is not None:
            self._ack(link, msg, command, mavlink.MAV_RESULT_ACCEPTED)

    # --- COMMAND_LONG ------------------------------------------------------------------------
    def _command_long(self, link: Link, msg) -> None:
        v = self.vehicle
        cmd = msg.command
        if msg.target_system not in (0, v.config.system_id):
            link.rx.wrong_target += 1
            return
        if not all(math.isfinite(p) for p in (msg.param1, msg.param2, msg.param3)):
            v.report_rejection(f"Command {cmd} denied: param1-3 must be finite")
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_DENIED)
            return
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            commander = v.commander
            if msg.param1 >= 0.5:
                decision = commander.request_arm(v.now_us, v.on_ground, _requester(msg))
            else:
                decision = commander.request_disarm(v.on_ground, _requester(msg), msg.param2)
            self._decide(link, msg, cmd, decision)
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if not int(msg.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self._deny(link, msg, cmd, "Mode denied: only PX4 custom modes")
                return
            mode = (int(msg.param2), int(msg.param3) if int(msg.param2) == px4.MAIN_AUTO else 0)
            self._request_mode(link, msg, cmd, mode)
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            self._request_mode(link, msg, cmd, AUTO_LAND)
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._set_message_interval(link, msg, int(msg.param1), msg.param2)
        elif cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = int(msg.param1)
            link.conn.mav.message_interval_send(msg_id, link.interval_us.get(msg_id, -1))
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            ok = send(v, link, int(msg.param1))
            result = mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_UNSUPPORTED
            self._ack(link, msg, cmd, result)
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            send(v, link, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
        else:
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_UNSUPPORTED)

    def _request_mode(self, link: Link, msg, cmd: int | None, mode: tuple[int, int]) -> None:
        v = self.vehicle
        self._decide(link, msg, cmd, v.commander.request_mode(mode, v.now_us, _requester(msg)))

    def _set_message_interval(self, link: Link, msg, msg_id: int, interval: float) -> None:
        cmd = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        if msg_id not in STREAMS.values():
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_UNSUPPORTED)
            return
        if interval == 0:
            name = next(n for n, i in STREAMS.items() if i == msg_id)
            rate_hz = self.vehicle.config.rates_hz.get(name, 0.0)
            link.set_interval(msg_id, interval_us_from_hz(rate_hz))
        elif interval < 0:
            link.set_interval(msg_id, 0)
        else:
            link.set_interval(msg_id, int(interval))
        self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)

    # --- SET_ACTUATOR_CONTROL_TARGET ---------------------------------------------------------
    def _actuator_target(self, link: Link, msg) -> None:
        v = self.vehicle
        if msg.target_system not in (0, v.config.system_id):
            link.rx.wrong_target += 1
            return
        if target_answered(link, msg.time_usec, v.timing, v.config.lockstep):
            v.log(f"lockstep partner on {link.url}")
        try:
            if msg.group_mlx != 0:
                raise ValueError(f"group {msg.group_mlx} not supported (only group 0)")
            thrust_n, torque_nm = thrust_torque_from_controls(
                msg.controls, v.thrust_max_n, v.torque_max_nm
            )
        except ValueError as exc:
            link.stats.targets_refused += 1
            if v.now_us - self._refusal_reported_us >= TARGET_REFUSAL_REPORT_US:
                self._refusal_reported_us = v.now_us
                v.statustext(mavlink.MAV_SEVERITY_WARNING, f"Actuator target refused: {exc}")
            return
        if v.commander.target_received(v.now_us):
            v.thrust_n, v.torque_nm = thrust_n, torque_nm
            v.apply_motors()
            link.stats.targets_applied += 1
        else:
            link.stats.targets_ignored += 1
