"""What the vehicle does with what it receives: commands, mode requests, offboard setpoints.

``Commands.handle`` takes one accepted message of a link: COMMAND_LONG and COMMAND_INT
(arm/disarm, set mode, take-off, land, return, set/get message interval, request message,
capabilities; parameters as ``command_params`` reads them, NaN where MAVLink allows it),
SET_MODE, TIMESYNC, the mission protocol's messages (``plant_sitl.mission_protocol``), the
OFFBOARD setpoints (SET_ACTUATOR_CONTROL_TARGET, SET_POSITION_TARGET_LOCAL_NED and _GLOBAL_INT,
SET_ATTITUDE_TARGET) and the guided moves (ArduPilot's MISSION_ITEM goto, CONDITION_YAW,
DO_CHANGE_SPEED, PX4's DO_ORBIT). The arming
and mode rules are the commander's; this module reads the MAVLink fields, asks it, and answers:
every command gets a COMMAND_ACK with an honest result, a refusal the result code and the
STATUSTEXT the firmware sends (:meth:`Commands._refused`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from plant_sitl import ftp, stream_modes
from plant_sitl.ardupilot_streams import default_interval_us, request_data_stream
from plant_sitl.clock import target_answered
from plant_sitl.command_params import (
    REQUIRED,
    Command,
    from_command_int,
    from_command_long,
    invalid_reason,
)
from plant_sitl.commander import AUTO_TAKEOFF, REJECT_MODE_TEXT, Decision
from plant_sitl.guided_commands import GuidedCommands
from plant_sitl.guided_targets import (
    arducopter_global_target,
    arducopter_local_target,
    px4_global_target,
)
from plant_sitl.link import Link, interval_us_from_hz
from plant_sitl.mission_commands import MissionCommands
from plant_sitl.mission_items import is_protocol_item
from plant_sitl.navigator import LOITER, takeoff_altitude
from plant_sitl.prearm import blocking
from plant_sitl.rotation import yaw_from_quat
from plant_sitl.setpoints import (
    ardupilot_attitude_target,
    px4_attitude_target,
    setpoint_from_position_target,
)
from plant_sitl.streams import (
    NAMES,
    geodetic_from_ned,
    ned_from_geodetic,
    send,
)
from quadlink.actuators import thrust_torque_from_controls
from quadlink.mav import mavlink
from quadlink.px4_release import REJECT_MODE_TEXT_COMPONENT

if TYPE_CHECKING:
    from plant_sitl.server import VehicleServer

TARGET_REFUSAL_REPORT_US = 1_000_000
"""At most one STATUSTEXT about refused setpoints per this much simulated time."""

MIN_TAKEOFF_ALT_M = 0.5
"""ArduCopter's take-off and PX4's reposition refuse an altitude less than this above the vehicle
(or the ground); PX4's take-off takes any (``navigator.takeoff_altitude``)."""

_RELATIVE_ALT_FRAMES = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)


FENCE_ENABLE_RESULT = {
    True: mavlink.MAV_RESULT_ACCEPTED,
    False: mavlink.MAV_RESULT_FAILED,
    None: mavlink.MAV_RESULT_UNSUPPORTED,
}
"""MAV_CMD_DO_FENCE_ENABLE's answer: ArduPilot's ``GCS_MAVLINK::handle_command_do_fence_enable``
(``ArduCopterFence.enable_command``); PX4 has no handler (``Commander::handle_command``'s
``default:``)."""
MISSION_MESSAGES = frozenset(
    {
        "MISSION_COUNT", "MISSION_ITEM", "MISSION_ITEM_INT", "MISSION_REQUEST_LIST",
        "MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK", "MISSION_CLEAR_ALL",
        "MISSION_SET_CURRENT", "MISSION_WRITE_PARTIAL_LIST",
    }
)  # fmt: skip
"""The messages of the mission protocol."""
_LOOP_TARGETS = frozenset(
    {"SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_ATTITUDE_TARGET"}
)
_MISSION_ITEMS = frozenset({"MISSION_ITEM", "MISSION_ITEM_INT"})

_NAVIGATOR_SEVERITY = {"info": mavlink.MAV_SEVERITY_INFO, "critical": mavlink.MAV_SEVERITY_CRITICAL}


def _requester(msg) -> str:
    return f"{msg.get_srcSystem()}/{msg.get_srcComponent()}"


class Commands(GuidedCommands):
    """The message handlers of ``vehicle`` (a ``VehicleServer``)."""

    def __init__(self, vehicle: VehicleServer) -> None:
        self.vehicle = vehicle
        self._refusal_reported_us = -(10**12)
        self.mission = MissionCommands(vehicle)

    def handle(self, link: Link, msg) -> None:
        """React to one received message."""
        v = self.vehicle
        link.stats.received += 1
        kind = msg.get_type()
        if kind == "SET_ACTUATOR_CONTROL_TARGET":
            self._actuator_target(link, msg)
        elif kind in _LOOP_TARGETS:
            self._loop_target(link, msg)
        elif kind in _MISSION_ITEMS and not is_protocol_item(msg, v.ardupilot):
            self._guided_item(link, msg)
        elif kind == "COMMAND_LONG":
            self._command(link, msg, from_command_long(msg))
        elif kind == "COMMAND_INT":
            self._command(link, msg, from_command_int(msg))
        elif kind == "SET_MODE":
            if msg.target_system in (0, v.config.system_id):
                mode = v.commander.mode_from_custom_mode(msg.custom_mode)
                # PX4 turns the message into MAV_CMD_DO_SET_MODE and the commander answers that
                # (MavlinkReceiver::handle_message_set_mode); ArduCopter 4.5 answers nothing
                # (GCS_MAVLINK::handle_set_mode, since ArduPilot PR 14452): the HEARTBEAT tells
                ack_as = None if v.ardupilot else mavlink.MAV_CMD_DO_SET_MODE
                self._request_mode(link, msg, ack_as, mode)
        elif kind == "REQUEST_DATA_STREAM" and v.ardupilot:
            request_data_stream(link, msg, v.config.system_id)
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:  # a request: answer with the vehicle clock in ns, as PX4 does
                link.conn.mav.timesync_send(v.now_us * 1000, msg.ts1)
        elif kind.startswith("PARAM_"):
            v.params.handle(link, msg)
        elif kind in MISSION_MESSAGES and is_protocol_item(msg, v.ardupilot):
            self._mission(link, msg)
        elif kind == "FILE_TRANSFER_PROTOCOL" and not v.ardupilot:
            self._ftp(link, msg)

    def _ftp(self, link: Link, msg) -> None:
        """MAVLink FTP as a vehicle with no files (``plant_sitl.ftp``)."""
        if msg.target_system not in (0, self.vehicle.config.system_id):
            link.rx.wrong_target += 1
            return
        answer = ftp.reply(msg.payload)
        if answer is not None:
            link.conn.mav.file_transfer_protocol_send(
                0, msg.get_srcSystem(), msg.get_srcComponent(), list(answer)
            )

    def _mission(self, link: Link, msg) -> None:
        """The mission protocol (``plant_sitl.mission_protocol``) for every mission type."""
        v = self.vehicle
        if msg.target_system not in (0, v.config.system_id):
            link.rx.wrong_target += 1
            return
        self.mission.handle(link, msg)

    # --- answers -----------------------------------------------------------------------------
    def _ack(self, link: Link, msg, command: int, result: int) -> None:
        link.conn.mav.command_ack_send(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def _deny(self, link: Link, msg, command: int, text: str) -> None:
        """A refusal: DENIED as PX4 answers, FAILED as ArduPilot does."""
        self.vehicle.statustext(mavlink.MAV_SEVERITY_WARNING, text)
        refused = mavlink.MAV_RESULT_FAILED if self.vehicle.ardupilot else mavlink.MAV_RESULT_DENIED
        self._ack(link, msg, command, refused)

    def _refused(self, link: Link, msg, command: int | None, text: str, kind: str) -> None:
        """A request the commander refused (``kind`` "arm", "disarm" or "mode"), answered as
        the firmware answers it; ``command`` None: no COMMAND_ACK (ArduCopter's SET_MODE).

        PX4 (``Commander::handle_command``): TEMPORARILY_REJECTED; arming refusals say why
        (``Commander::arm``), a disarm in the air says the release's "Disarming denied ... not
        landed" (``Commander::disarm``), a mode whose requirements fail says "Switching to
        <mode> is currently not available" to component 190 only (``printRejectMode``); texts
        of plant-sitl's own limits (a mode it does not fly, its failsafe override) always go.
        ArduCopter: FAILED (``GCS_MAVLINK::handle_command_component_arm_disarm``,
        ``handle_command_do_set_mode``), with "Arm: ..." (``AP_Arming::check_failed``) or
        "Mode change to X failed: ..." (``Copter::mode_change_failed``); a disarm refused in the
        air says nothing (``AP_Arming_Copter::disarm``)."""
        v = self.vehicle
        severity = mavlink.MAV_SEVERITY_CRITICAL
        if v.ardupilot:
            result = mavlink.MAV_RESULT_FAILED
            if kind == "mode":
                severity = mavlink.MAV_SEVERITY_WARNING
            said: str | None = None if kind == "disarm" else text
        else:
            result = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            said = v.config.px4.disarm_denied_text if kind == "disarm" else text
            rejected_mode = kind == "mode" and text.startswith(REJECT_MODE_TEXT.split("{")[0])
            if rejected_mode and msg.get_srcComponent() != REJECT_MODE_TEXT_COMPONENT:
                said = None
        if said:
            v.statustext(severity, said)
        if command is not None:
            self._ack(link, msg, command, result)

    def _decide(
        self, link: Link, msg, command: int | None, decision: Decision, kind: str = "mode"
    ) -> None:
        """Carry out the commander's decision on a request (``kind``: see :meth:`_refused`);
        ``command`` None: no ACK."""
        if not decision.ok:
            self._refused(link, msg, command, decision.refusal, kind)
            return
        self.vehicle.execute(decision.events)
        if command is not None:
            self._ack(link, msg, command, mavlink.MAV_RESULT_ACCEPTED)

    # --- COMMAND_LONG and COMMAND_INT -------------------------------------------------------
    def _command(self, link: Link, msg, command: Command) -> None:
        v = self.vehicle
        cmd = command.command
        if msg.target_system not in (0, v.config.system_id):
            link.rx.wrong_target += 1
            return
        if cmd not in REQUIRED:
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_UNSUPPORTED)
            return
        reason = invalid_reason(command)
        if reason is not None:
            v.report_rejection(f"Command {cmd} denied: {reason}")
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_DENIED)
            return
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            self._arm_disarm(link, msg, command)
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if not int(command.param(1, 0)) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self._deny(link, msg, cmd, "Mode denied: only custom modes")
                return
            mode = v.commander.mode_from_command(command.param(2, 0), command.param(3, 0))
            self._request_mode(link, msg, cmd, mode)
        elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF and v.ardupilot:
            self._guided_takeoff(link, msg, command)
        elif cmd == mavlink.MAV_CMD_NAV_TAKEOFF:
            self._takeoff(link, msg, command)
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            self._request_mode(link, msg, cmd, v.commander.LAND)
        elif cmd == mavlink.MAV_CMD_DO_REPOSITION and v.ardupilot:
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_UNSUPPORTED)
        elif cmd == mavlink.MAV_CMD_DO_REPOSITION:
            self._reposition(link, msg, command)
        elif cmd == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._request_mode(link, msg, cmd, v.commander.RTL)
        elif cmd in (mavlink.MAV_CMD_MISSION_START, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT):
            self.mission.command(link, msg, command, self)
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._set_message_interval(link, msg, int(command.param(1, 0)), command.param(2, 0))
        elif cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = int(command.param(1, 0))
            if not 0 <= msg_id <= 0xFFFF:  # MESSAGE_INTERVAL's id is 16 bits: ArduPilot's
                # handle_command_get_message_interval answers FAILED; so does plant-sitl for PX4
                self._ack(link, msg, cmd, mavlink.MAV_RESULT_FAILED)
                return
            link.conn.mav.message_interval_send(msg_id, link.interval_us.get(msg_id, -1))
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(command.param(1, 0))
            name = NAMES.get(msg_id)
            ok = (name is None or name in v.streamable) and send(v, link, msg_id)
            result = mavlink.MAV_RESULT_ACCEPTED
            if not ok:
                result = stream_modes.request_message_refusal(v.ardupilot)
            self._ack(link, msg, cmd, result)
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            send(v, link, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
        elif cmd == mavlink.MAV_CMD_DO_FENCE_ENABLE:
            enabled = v.geofence.enable_command(command.param(1, 0)) if v.ardupilot else None
            self._ack(link, msg, cmd, FENCE_ENABLE_RESULT[enabled])
        elif cmd == mavlink.MAV_CMD_CONDITION_YAW and v.ardupilot:
            self._condition_yaw(link, msg, command)
        elif cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            self._change_speed(link, msg, command)
        elif cmd == mavlink.MAV_CMD_DO_ORBIT and not v.ardupilot:
            self._orbit(link, msg, command)
        elif cmd in (mavlink.MAV_CMD_CONDITION_YAW, mavlink.MAV_CMD_DO_ORBIT):
            # PX4 outside a mission: CONDITION_YAW is no command of its commander; ArduCopter
            # has no DO_ORBIT handler (GCS_MAVLINK::handle_command_int_packet's default). Both
            # answer UNSUPPORTED without a text.
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_UNSUPPORTED)

    def _arm_disarm(self, link: Link, msg, command: Command) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM: param1 1 arm, 0 disarm (anything else denied, as
        PX4); param2 the force code (NaN: none). An arm is first put to the firmware's pre-arm
        checks (``plant_sitl.prearm``): one that blocks refuses it in the firmware's words."""
        v, cmd = self.vehicle, command.command
        action = command.param(1, -1.0)
        if action not in (0.0, 1.0):  # PX4 Commander::handle_command, ArduPilot GCS_Common.cpp
            if not v.ardupilot:
                v.statustext(mavlink.MAV_SEVERITY_CRITICAL,
                             f"Unsupported ARM_DISARM param: {action:.3f}")  # fmt: skip
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_UNSUPPORTED)
            return
        if action == 1.0 and not v.commander.armed and blocking(failures := v.prearm_failures()):
            for severity, text in v.checks.arm_texts(failures):  # plant_sitl.prearm
                v.statustext(severity, text)
            rejected = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_FAILED if v.ardupilot else rejected)
            return
        if action == 1.0:
            cmdr = v.commander  # the commander's refusal first, then the fence's pre-arm check
            refusal = (
                None
                if cmdr.armed
                else (
                    cmdr.arm_refusal(v.now_us, v.on_ground)
                    or v.geofence.arm_refusal(v.fence_view())
                )
            )
            decision = (Decision(refusal) if refusal
                        else cmdr.request_arm(v.now_us, v.on_ground, _requester(msg)))  # fmt: skip
        else:
            force = command.param(2, 0.0)
            decision = v.commander.request_disarm(v.on_ground, _requester(msg), force)
        self._decide(link, msg, cmd, decision, "arm" if action == 1.0 else "disarm")

    def _takeoff(self, link: Link, msg, command: Command) -> None:
        """MAV_CMD_NAV_TAKEOFF: climb to param7 (AMSL; COMMAND_INT in a relative-altitude
        frame: above home) or, NaN, to the take-off altitude setting; straight up from here
        (param5/6, the position, are not used: PX4 also climbs where it stands). An altitude
        too low is what the release makes of it (``navigator.takeoff_altitude``): accepted,
        with the navigator's STATUSTEXT after the ACK, as PX4's commander answers and its
        navigator then complains."""
        v, cmd = self.vehicle, command.command
        origin_amsl = v.config.home[2]
        here_amsl = origin_amsl - float(v.sensor_sample().p_ned[2])
        requested = None
        if command.given(7):
            requested = command.params[6]
            if command.frame in _RELATIVE_ALT_FRAMES:
                requested += origin_amsl - float(v.flight.navigator.home_ned[2])
        target, notices = takeoff_altitude(
            requested, here_amsl, v.flight.navigator.settings.takeoff_alt_m,
            v.config.px4.takeoff_raises_to_minimum,
        )  # fmt: skip
        alt_m = target - here_amsl
        decision = v.commander.request_mode(AUTO_TAKEOFF, v.now_us, _requester(msg), alt_m)
        self._decide(link, msg, cmd, decision)
        if decision.ok:
            for level, text in notices:
                v.statustext(_NAVIGATOR_SEVERITY[level], text)

    def _guided_takeoff(self, link: Link, msg, command: Command) -> None:
        """MAV_CMD_NAV_TAKEOFF as ArduCopter takes it: in GUIDED, armed and landed, climb to
        param7 metres (above home; NaN or less than 0.5 m: refused) and hold, in GUIDED."""
        v, cmd = self.vehicle, command.command
        alt_m = command.param(7, math.nan)
        above_home = float(v.flight.navigator.home_ned[2]) - float(v.sensor_sample().p_ned[2])
        if not alt_m - above_home >= MIN_TAKEOFF_ALT_M:
            self._deny(link, msg, cmd, f"Takeoff failed: {alt_m:g} m is not above the vehicle")
            return
        decision = v.commander.request_takeoff(v.on_ground, alt_m - above_home)
        self._decide(link, msg, cmd, decision)

    def _reposition(self, link: Link, msg, command: Command) -> None:
        """MAV_CMD_DO_REPOSITION (as PX4: AUTO.LOITER at the given place): params 5/6
        latitude/longitude (NaN: where it is), param7 altitude AMSL, or above home in a
        relative-altitude COMMAND_INT frame (NaN: the current one). param1, a ground speed,
        as PX4's ``Navigator::run`` takes it: positive, the speed flown there; otherwise the
        cruising speed (DO_CHANGE_SPEED), or the loops' limit. The yaw (param4) is not used:
        the heading is held (PX4 turns to it)."""
        v, cmd = self.vehicle, command.command
        if not v.commander.armed or v.on_ground:
            self._deny(link, msg, cmd, "Reposition denied: not flying")
            return
        here = v.sensor_sample().p_ned
        home = v.config.home
        lat, lon, _ = geodetic_from_ned(here, home)
        alt = home[2] - float(here[2])
        if command.given(7):
            alt = command.params[6]
            if command.frame in _RELATIVE_ALT_FRAMES:
                alt += home[2] - float(v.flight.navigator.home_ned[2])
        target = ned_from_geodetic(command.param(5, lat), command.param(6, lon), alt, home)
        if target[2] > -MIN_TAKEOFF_ALT_M:
            self._deny(link, msg, cmd, f"Reposition denied: {alt:.1f} m AMSL is at the ground")
            return
        decision = v.commander.request_mode(LOITER, v.now_us, _requester(msg))
        if not decision.ok:
            self._deny(link, msg, cmd, decision.refusal)
            return
        v.execute(decision.events)
        v.flight.navigator.reposition(np.array(target))
        speed = command.param(1, -1.0)  # PX4: a ground speed given, else the cruising speed
        v.flight.loiter_speed_m_s = speed if speed > 0.0 else v.flight.cruise_speed_m_s
        self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _request_mode(
        self, link: Link, msg, cmd: int | None, mode: tuple[int, int], alt_m: float | None = None
    ) -> None:
        v = self.vehicle
        for text in self.mission.check(mode):  # the mission mode's refusal, kept up to date
            v.statustext(mavlink.MAV_SEVERITY_CRITICAL, text)
        entering = self.mission.entering(mode)
        decision = v.commander.request_mode(mode, v.now_us, _requester(msg), alt_m)
        if decision.ok and entering:
            self.mission.start()
        self._decide(link, msg, cmd, decision)

    def _set_message_interval(self, link: Link, msg, msg_id: int, interval: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL as the firmware answers it
        (``stream_modes.set_interval_refusal``). Interval 0 is the default: PX4's the link
        mode's (``Mavlink::configure_streams_to_default``; none in the mode: off), ArduCopter's
        the message's group rate (``ardupilot_streams.default_interval_us``; in no group:
        FAILED). -1 stops it (PX4: any negative; ArduCopter 4.5 takes other negatives as
        under 1 ms, ``GCS_MAVLINK::set_message_interval``). Faster than the firmware sends is
        capped as it caps (``stream_modes.capped_interval_us``). PX4's param3 (the link's data
        rate) is not emulated."""
        v, cmd = self.vehicle, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        name = NAMES.get(msg_id)
        refusal = stream_modes.set_interval_refusal(v.ardupilot, name, v.streamable)
        if refusal is not None:
            self._ack(link, msg, cmd, refusal)
            return
        if interval == 0:
            if v.ardupilot:
                interval_us = default_interval_us(link, name)
                if interval_us is None:
                    self._ack(link, msg, cmd, mavlink.MAV_RESULT_FAILED)
                    return
            else:
                rate_hz = v.mode_rates_hz(link.url, table_only=True).get(name, 0.0)
                interval_us = interval_us_from_hz(v.capped_hz(name, rate_hz))
        elif interval == -1 or (interval < 0 and not v.ardupilot):
            interval_us = 0
        else:  # ArduCopter 4.5 takes another negative as "under 1 ms": as fast as it sends
            interval_us = stream_modes.capped_interval_us(
                v.ardupilot, name, max(1, int(interval)), v.config.imu_integ_rate_hz
            )
        link.set_interval(msg_id, interval_us)
        self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)

    # --- OFFBOARD setpoints -----------------------------------------------------------------
    def _refuse_target(self, link: Link, exc: ValueError, kind: str) -> None:
        """Count a refused setpoint; say why at most once per TARGET_REFUSAL_REPORT_US (PX4's
        flavour: ArduPilot says nothing, it ignores what it does not take)."""
        v = self.vehicle
        link.stats.targets_refused += 1
        if v.ardupilot:
            return
        if v.now_us - self._refusal_reported_us >= TARGET_REFUSAL_REPORT_US:
            self._refusal_reported_us = v.now_us
            v.statustext(mavlink.MAV_SEVERITY_WARNING, f"{kind} refused: {exc}")

    def _loop_target(self, link: Link, msg) -> None:
        """SET_POSITION_TARGET_LOCAL_NED, SET_POSITION_TARGET_GLOBAL_INT or SET_ATTITUDE_TARGET:
        flown by the vehicle's loops, read as the firmware reads them (``plant_sitl.setpoints``,
        ``plant_sitl.guided_targets``). ArduCopter's GUIDED stops and holds for one it does not
        take (``mode_guided.init(true)``); PX4 drops it."""
        v = self.vehicle
        if msg.target_system not in (0, v.config.system_id):
            link.rx.wrong_target += 1
            return
        raw_rates = None
        kind = msg.get_type()
        try:
            if kind == "SET_POSITION_TARGET_GLOBAL_INT":
                reader = arducopter_global_target if v.ardupilot else px4_global_target
                setpoint = reader(msg, self._here())
            elif kind == "SET_POSITION_TARGET_LOCAL_NED" and v.ardupilot:
                setpoint = arducopter_local_target(msg, self._here())
            elif kind == "SET_POSITION_TARGET_LOCAL_NED":
                setpoint = setpoint_from_position_target(msg, yaw_from_quat(v.sensor_sample().q))
            elif v.ardupilot:
                setpoint = ardupilot_attitude_target(msg)
            else:
                attitude, raw_rates = px4_attitude_target(msg)
                setpoint = raw_rates if attitude is None else attitude
                raw_rates = None if attitude is None else raw_rates
        except ValueError as exc:
            if v.ardupilot and v.commander.offboard_flying:
                v.flight.stop(v.sensor_sample().p_ned, v.now_us, v.on_ground)
            self._refuse_target(link, exc, "Setpoint")
            return
        if target_answered(link, int(msg.time_boot_ms) * 1000, v.timing, v.config.lockstep):
            v.log(f"lockstep partner on {link.url} ({msg.get_type()}, stamped in ms)")
        if not v.flight.takes(setpoint):  # GUIDED_NOGPS and a position target
            link.stats.targets_ignored += 1
            return
        v.flight.offboard_target(setpoint, v.now_us, raw_rates)
        if v.commander.target_received(v.now_us):
            link.stats.targets_applied += 1
        else:
            link.stats.targets_ignored += 1

    def _actuator_target(self, link: Link, msg) -> None:
        v = self.vehicle
        if msg.target_system not in (0, v.config.system_id):
            link.rx.wrong_target += 1
            return
        if target_answered(link, msg.time_usec, v.timing, v.config.lockstep):
            v.log(f"lockstep partner on {link.url}")
        if not v.takes_actuator_targets:
            # ArduPilot has no handler, nor has PX4 from 1.14 on (quadlink.px4_release): the
            # message is dropped without a word, as theirs is; counted for the exit summary.
            link.stats.targets_refused += 1
            return
        try:
            if msg.group_mlx != 0:
                raise ValueError(f"group {msg.group_mlx} not supported (only group 0)")
            thrust_n, torque_nm = thrust_torque_from_controls(
                msg.controls, v.thrust_max_n, v.torque_max_nm
            )
        except ValueError as exc:
            self._refuse_target(link, exc, "Actuator target")
            return
        v.flight.offboard_target(None)
        if v.commander.target_received(v.now_us):
            v.thrust_n, v.torque_nm = thrust_n, torque_nm
            v.apply_motors(allocated=False)
            link.stats.targets_applied += 1
        else:
            link.stats.targets_ignored += 1
