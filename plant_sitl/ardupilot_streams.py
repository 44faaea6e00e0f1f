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

DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    mavlink.MAV_DATA_STREAM_RAW_SENSORS: ("RAW_IMU",),
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "GPS_RAW_INT", "EXTENDED_SYS_STATE"),
    mavlink.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    mavlink.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    mavlink.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    mavlink.MAV_DATA_STREAM_EXTRA3: ("SYSTEM_TIME", "BATTERY_STATUS", "EKF_STATUS_REPORT"),
}
"""REQUEST_DATA_STREAM's groups as ArduPilot fills them (``GCS_MAVLink_Parameters.cpp``,
``all_stream_entries``: RAW_SENSORS has RAW_IMU, SCALED_IMU2/3, SCALED_PRESSURE*; EXTRA2
VFR_HUD; EXTRA3 SYSTEM_TIME, BATTERY_STATUS and EKF_STATUS_REPORT among others), with the
messages this vehicle has (one IMU, so no SCALED_IMU2/3: ArduPilot skips a missing instance;
EXTENDED_SYS_STATE, which ArduPilot sends with EXTENDED_STATUS here); MAV_DATA_STREAM_ALL is
all of them. HIGHRES_IMU, SCALED_IMU and ATTITUDE_QUATERNION are in no group, as in ArduPilot:
MAV_CMD_SET_MESSAGE_INTERVAL asks for them."""

GROUP_OF: dict[str, int] = {n: g for g, names in DATA_STREAM_GROUPS.items() for n in names}


def default_interval_us(link: Link, name: str) -> int | None:
    """MAV_CMD_SET_MESSAGE_INTERVAL's interval 0 ("default") for ``name`` on ``link`` as
    ArduCopter 4.5 takes it (``GCS_Common.cpp``, ``get_default_interval_for_mavlink_message_id``):
    its group's rate as last set (REQUEST_DATA_STREAM; 0, off, until then: Copter's stream
    rates default to 0), or None when it is in no group (the command then FAILS)."""
    group = GROUP_OF.get(name)
    if group is None:
        return None if name != "HEARTBEAT" else 1_000_000
    return interval_us_from_hz(link.group_rates_hz.get(group, 0.0))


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
    everything = msg.req_stream_id == mavlink.MAV_DATA_STREAM_ALL
    for group in DATA_STREAM_GROUPS if everything else (msg.req_stream_id,):
        link.group_rates_hz[group] = rate_hz
    for name in names:
        link.set_interval(STREAMS[name], interval_us_from_hz(rate_hz))


SR_GROUPS: dict[str, int] = {
    "RAW_SENS": mavlink.MAV_DATA_STREAM_RAW_SENSORS,
    "EXT_STAT": mavlink.MAV_DATA_STREAM_EXTENDED_STATUS,
    "POSITION": mavlink.MAV_DATA_STREAM_POSITION,
    "EXTRA1": mavlink.MAV_DATA_STREAM_EXTRA1,
    "EXTRA2": mavlink.MAV_DATA_STREAM_EXTRA2,
    "EXTRA3": mavlink.MAV_DATA_STREAM_EXTRA3,
}
"""The ``SRn_`` parameters of the groups this vehicle has (``GCS_MAVLink_Parameters.cpp``,
``GCS_MAVLINK::var_info``: one set per link n, in Hz; REQUEST_DATA_STREAM writes them too)."""


def set_group_rate(link: Link, group: int, rate_hz: float) -> None:
    """An ``SRn_`` parameter written: ``group``'s messages on ``link`` at ``rate_hz`` (0: off),
    as REQUEST_DATA_STREAM sets them."""
    link.group_rates_hz[group] = float(rate_hz)
    for name in DATA_STREAM_GROUPS[group]:
        link.set_interval(STREAMS[name], interval_us_from_hz(float(rate_hz)))
