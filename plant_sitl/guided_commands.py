"""The guided moves' message handlers of ``Commands`` (``plant_sitl.commands``), kept apart.

ArduPilot's guided waypoint (a MISSION_ITEM(_INT) with current 2 or 3, answered before the
mission protocol), MAV_CMD_CONDITION_YAW (ArduCopter), MAV_CMD_DO_CHANGE_SPEED (both) and
MAV_CMD_DO_ORBIT (PX4). The reading and the math are pure elsewhere
(``plant_sitl.guided_targets``, ``plant_sitl.guided_moves``, ``plant_sitl.orbit``); these
methods read the MAVLink fields, ask the commander, hand the result to the vehicle's loops and
answer as the firmware answers.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from plant_sitl.autopilot import Setpoint
from plant_sitl.command_params import Command
from plant_sitl.commander import ORBIT
from plant_sitl.guided_moves import FixedYaw, condition_yaw_refusal
from plant_sitl.guided_targets import GUIDED_ITEM, Here, mission_item_goto
from plant_sitl.link import Link
from plant_sitl.orbit import Orbit
from plant_sitl.rotation import yaw_from_quat
from plant_sitl.streams import ned_from_geodetic
from quadlink.mav import mavlink

if TYPE_CHECKING:
    from plant_sitl.server import VehicleServer


SPEED_TYPE_ENUM_END = 4
"""MAVLink's SPEED_TYPE_ENUM_END, which ArduCopter's DO_CHANGE_SPEED answers DENIED; a larger
type matches none of its cases and is FAILED."""


def _requester(msg) -> str:
    return f"{msg.get_srcSystem()}/{msg.get_srcComponent()}"


class GuidedCommands:
    """The guided moves' handlers; ``Commands`` supplies ``vehicle``, ``_ack``, ``_deny`` and
    ``_mission``."""

    vehicle: VehicleServer

    def _here(self) -> Here:
        """The read-only view a guided target is read with."""
        v = self.vehicle
        s = v.sensor_sample()
        home_alt_m = v.config.home[2] - float(v.flight.navigator.home_ned[2])
        return Here(tuple(float(c) for c in s.p_ned), yaw_from_quat(s.q), tuple(v.config.home),
                    home_alt_m, ned_from_geodetic)  # fmt: skip

    def _guided_item(self, link: Link, msg) -> None:
        """ArduPilot's MISSION_ITEM(_INT) with current 2 (a guided waypoint) or 3 (an altitude
        change), as ``GCS_MAVLINK::handle_mission_item`` answers them, before the mission
        protocol: current 2 a NAV_WAYPOINT flown in GUIDED (``ModeAuto::do_guided``,
        ``ModeGuided::set_destination``: ACCEPTED; not in GUIDED, another command or a place it
        cannot fly to: MAV_MISSION_ERROR); CONDITION_YAW is taken as the command is; current 3
        is ACCEPTED and changes nothing, as with ArduCopter's ``handle_change_alt_request``
        (older releases: a to-do that only adds home's altitude; newer: none of Copter's own).
        Other items are the mission protocol's (``mission_items.is_protocol_item``)."""
        v = self.vehicle
        if msg.target_system not in (0, v.config.system_id):
            link.rx.wrong_target += 1
            return
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        result = mavlink.MAV_MISSION_ACCEPTED
        if msg.current == GUIDED_ITEM:
            result = self._guided_request(msg)
        link.conn.mav.mission_ack_send(*peer, result, mavlink.MAV_MISSION_TYPE_MISSION)

    def _guided_request(self, msg) -> int:
        """The MISSION_ACK result of a guided waypoint (:meth:`_guided_item`)."""
        v = self.vehicle
        in_guided = v.commander.in_offboard and v.flight.takes(Setpoint())
        if msg.command == mavlink.MAV_CMD_CONDITION_YAW and in_guided:
            if condition_yaw_refusal(msg.param1, msg.param4) is None:
                self._turn(msg.param1, msg.param2, msg.param3, msg.param4)
            return mavlink.MAV_MISSION_ACCEPTED
        if msg.command != mavlink.MAV_CMD_NAV_WAYPOINT or not in_guided:
            return mavlink.MAV_MISSION_ERROR
        try:
            target = mission_item_goto(msg, self._here())
        except ValueError as exc:
            v.log(f"guided waypoint refused: {exc}")
            return mavlink.MAV_MISSION_ERROR
        v.flight.offboard_target(Setpoint(target), v.now_us)
        v.commander.target_received(v.now_us)
        return mavlink.MAV_MISSION_ACCEPTED

    def _turn(self, angle_deg: float, rate_deg_s: float, direction: float, relative: float) -> None:
        """Start the turn from the heading commanded now, as ArduCopter's ``set_fixed_yaw``
        starts from its attitude target: a turn's own heading while one is on, else the
        estimate (GUIDED holds the heading it has)."""
        v = self.vehicle
        on = v.flight.fixed_yaw
        yaw_now = on.yaw_rad if on is not None else yaw_from_quat(v.sensor_sample().q)
        turn = FixedYaw.from_command(yaw_now, angle_deg, rate_deg_s, direction, relative == 1.0)
        v.flight.condition_yaw(turn)

    def _condition_yaw(self, link: Link, msg, command: Command) -> None:
        """MAV_CMD_CONDITION_YAW as ArduCopter (``handle_MAV_CMD_CONDITION_YAW``): param1 the
        angle (0-360 deg), param2 the rate (deg/s; 0 or NaN: ATC_SLEW_YAW), param3 the direction
        (-1 ccw, 1 cw), param4 1 relative, 0 absolute; ACCEPTED in any mode (flown where a mode
        has an automatic heading: GUIDED here), FAILED out of range, without a text."""
        v, cmd = self.vehicle, command.command
        angle, relative = command.param(1, math.nan), command.param(4, 0.0)
        if condition_yaw_refusal(angle, relative) is not None:
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_FAILED)
            return
        if v.commander.in_offboard:
            self._turn(angle, command.param(2, 0.0), command.param(3, 0.0), relative)
        self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _change_speed(self, link: Link, msg, command: Command) -> None:
        """MAV_CMD_DO_CHANGE_SPEED outside a mission, as each firmware handles it.

        ArduCopter (``handle_MAV_CMD_DO_CHANGE_SPEED``): param2 not positive (or NaN) DENIED;
        param1 0 (airspeed, taken as ground speed) or 1 the horizontal speed, 2 climb, 3
        descent, 4 (SPEED_TYPE_ENUM_END) DENIED, others FAILED; the mode takes it or answers
        FAILED: GUIDED takes the horizontal speed (``ModeGuided::set_speed_NE_ms``, reset when
        GUIDED is entered again); the climb and descent speeds are accepted and not flown
        (plant-sitl's GUIDED has no waypoint controller's vertical limit apart from the
        loops'). PX4 (``Navigator::run``): always
        ACCEPTED; param2 positive sets the cruising speed, otherwise it is reset; the next
        reposition flies at it (``plant_sitl.flight``)."""
        v, cmd = self.vehicle, command.command
        speed = command.param(2, math.nan)
        if not v.ardupilot:
            v.flight.cruise_speed_m_s = speed if speed > 0.0 else None
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
            return
        kind = int(command.param(1, 0.0))  # SPEED_TYPE(param1): truncated
        if not speed > 0.0 or kind == SPEED_TYPE_ENUM_END:
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_DENIED)
            return
        if kind not in (0, 1, 2, 3) or not v.commander.in_offboard:  # no case, or not GUIDED
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_FAILED)
            return
        if kind in (0, 1):
            v.flight.speed_xy_m_s = speed
        self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _orbit(self, link: Link, msg, command: Command) -> None:
        """MAV_CMD_DO_ORBIT as PX4 takes it (``plant_sitl.orbit``): the commander switches to
        ORBIT (``Commander::handle_command``; refused: TEMPORARILY_REJECTED, "Orbit command
        rejected"), the orbit task takes the parameters (a radius out of range: FAILED, "Orbit
        radius limit exceeded"). The centre: params 5/6 latitude/longitude, param7 altitude
        AMSL (NaN: kept; entering ORBIT, where the vehicle is). Not flying: DENIED, plant-sitl's
        own ("Orbit denied: not flying"; PX4 would switch and stay landed)."""
        v, cmd = self.vehicle, command.command
        if not v.commander.armed or v.on_ground:
            self._deny(link, msg, cmd, "Orbit denied: not flying")
            return
        s = v.sensor_sample()
        lat, lon, alt = (
            command.param(5, math.nan),
            command.param(6, math.nan),
            command.param(7, math.nan),
        )
        center = [math.nan] * 3
        if math.isfinite(lat) and math.isfinite(lon):
            center[:2] = ned_from_geodetic(lat, lon, v.config.home[2], v.config.home)[:2]
        if math.isfinite(alt):
            center[2] = v.config.home[2] - alt
        yaw = yaw_from_quat(s.q)
        base = v.flight.orbit or Orbit.entered(s.p_ned, yaw)
        try:
            orbit = base.commanded(command.params[0], command.params[1], command.params[2],
                                   tuple(center), yaw)  # fmt: skip
        except ValueError as exc:
            v.statustext(mavlink.MAV_SEVERITY_CRITICAL, str(exc))
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_FAILED)
            return
        decision = v.commander.request_mode(ORBIT, v.now_us, _requester(msg))
        if not decision.ok:
            v.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Orbit command rejected")
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
            return
        v.execute(decision.events)
        v.flight.orbit = orbit
        self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
