"""What ``plant-sitl --autopilot ardupilot`` does on the wire that PX4 does not: its streams.

ArduPilot streams nothing but its heartbeat on a new link until a client asks, by groups with
REQUEST_DATA_STREAM (MAVProxy, Mission Planner) or per message with
MAV_CMD_SET_MESSAGE_INTERVAL (MAVSDK, QGroundControl, the offboard).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from plant_sitl.link import interval_us_from_hz
from plant_sitl.streams import STREAMS
from quadlink.mav import mavlink

if TYPE_CHECKING:
    from plant_sitl.link import Link

ARDUPILOT_RATES_HZ: dict[str, float] = {name: 0.0 for name in STREAMS} | {"HEARTBEAT": 1.0}
"""ArduPilot's streams on a new link: the heartbeat alone, until a client asks for more with
REQUEST_DATA_STREAM (MAVProxy) or MAV_CMD_SET_MESSAGE_INTERVAL (MAVSDK, the offboard)."""

DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "GPS_RAW_INT", "EXTENDED_SYS_STATE"),
    mavlink.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("BATTERY_STATUS",),
}
"""REQUEST_DATA_STREAM's groups as ArduPilot fills them (``GCS_Common.cpp``), with the
messages this vehicle has (EXTENDED_SYS_STATE, which ArduPilot sends with EXTENDED_STATUS
here); MAV_DATA_STREAM_ALL is all of them. HIGHRES_IMU and ATTITUDE_QUATERNION are in no
group, as in ArduPilot: MAV_CMD_SET_MESSAGE_INTERVAL asks for them."""


def request_data_stream(link: Link, msg, system_id: int) -> None:
    """ArduPilot's REQUEST_DATA_STREAM: set a group's messages to ``req_message_rate`` Hz
    (``start_stop`` 0 or a rate of 0: off)."""
    if msg.target_system not in (0, system_id):
        link.rx.wrong_target += 1
        return
    if msg.req_stream_id == mavlink.MAV_DATA_STREAM_ALL:
        names = [n for group in DATA_STREAM_GROUPS.values() for n in group]
    else:
        names = list(DATA_STREAM_GROUPS.get(msg.req_stream_id, ()))
    rate_hz = float(msg.req_message_rate) if msg.start_stop else 0.0
    for name in names:
        link.set_interval(STREAMS[name], interval_us_from_hz(rate_hz))
