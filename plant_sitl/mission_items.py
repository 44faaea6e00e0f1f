"""Mission items as the mission protocol reads and writes them: frames, the commands each
list takes, MISSION_ITEM(_INT) to :class:`~plant_sitl.mission_store.MissionItem` and the
refusals (``plant_sitl.mission_protocol`` uses them; pure).

Read from PX4's ``src/modules/mavlink/mavlink_mission.cpp`` (``parse_mavlink_mission_item``,
``format_mavlink_mission_item``, ``handle_mission_item_both``) and ArduPilot's
``libraries/AP_Mission/AP_Mission.cpp`` (``mavlink_int_to_mission_cmd``,
``mission_cmd_to_mavlink_int``) and ``GCS_MAVLink_Copter.cpp`` (``handle_mission_item``).
"""

from __future__ import annotations

import math

from plant_sitl.mission_store import FENCE, MISSION, RALLY, MissionItem
from quadlink.mav import mavlink

GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    }
)
TERRAIN_FRAMES = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
)
INT_FRAME = {
    mavlink.MAV_FRAME_GLOBAL: mavlink.MAV_FRAME_GLOBAL_INT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
}
FLOAT_FRAME = {v: k for k, v in INT_FRAME.items()}

_C = mavlink
NAV_COMMANDS = frozenset(
    {
        _C.MAV_CMD_NAV_WAYPOINT,
        _C.MAV_CMD_NAV_LOITER_UNLIM,
        _C.MAV_CMD_NAV_LOITER_TIME,
        _C.MAV_CMD_NAV_LAND,
        _C.MAV_CMD_NAV_TAKEOFF,
        _C.MAV_CMD_NAV_LOITER_TO_ALT,
        _C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        _C.MAV_CMD_NAV_DELAY,
    }
)
"""The navigation commands of a mission both firmwares take (PX4's
``parse_mavlink_mission_item``, ArduPilot's ``AP_Mission::mavlink_int_to_mission_cmd``)."""
DO_COMMANDS = frozenset(
    {
        _C.MAV_CMD_DO_JUMP,
        _C.MAV_CMD_DO_CHANGE_SPEED,
        _C.MAV_CMD_DO_SET_HOME,
        _C.MAV_CMD_DO_LAND_START,
        _C.MAV_CMD_DO_SET_ROI,
        _C.MAV_CMD_DO_SET_ROI_LOCATION,
        _C.MAV_CMD_DO_SET_ROI_NONE,
        _C.MAV_CMD_DO_MOUNT_CONTROL,
        _C.MAV_CMD_DO_MOUNT_CONFIGURE,
        _C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        _C.MAV_CMD_DO_DIGICAM_CONTROL,
        _C.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        _C.MAV_CMD_IMAGE_START_CAPTURE,
        _C.MAV_CMD_IMAGE_STOP_CAPTURE,
        _C.MAV_CMD_VIDEO_START_CAPTURE,
        _C.MAV_CMD_VIDEO_STOP_CAPTURE,
        _C.MAV_CMD_SET_CAMERA_MODE,
        _C.MAV_CMD_CONDITION_DELAY,
        _C.MAV_CMD_CONDITION_DISTANCE,
        _C.MAV_CMD_CONDITION_YAW,
        _C.MAV_CMD_DO_GRIPPER,
    }
)
"""The other commands of a mission plant-sitl takes: both firmwares take them; the ones the
vehicle has nothing to do with (camera, gimbal, gripper) are passed over in flight."""
FENCE_COMMANDS = frozenset(
    {
        _C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        _C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        _C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        _C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
        _C.MAV_CMD_NAV_FENCE_RETURN_POINT,
    }
)
RALLY_COMMANDS = frozenset({_C.MAV_CMD_NAV_RALLY_POINT})
_ACCEPTED = {
    MISSION: NAV_COMMANDS | DO_COMMANDS,
    FENCE: FENCE_COMMANDS,
    RALLY: RALLY_COMMANDS,
}


def is_protocol_item(msg, ardupilot: bool) -> bool:
    """Whether a message belongs to the mission protocol: on ArduPilot a MISSION_ITEM(_INT) of
    the mission with ``current`` 2 (GUIDED go-to) or 3 (altitude change) is a command of GUIDED
    (``GCS_MAVLINK::handle_mission_item`` takes it before the protocol), not an item of a list
    (``plant_sitl.guided_targets.mission_item_goto``)."""
    mission_type = getattr(msg, "mission_type", MISSION)
    current = getattr(msg, "current", 0)
    return not (ardupilot and mission_type == MISSION and current in (2, 3))


def item_from_message(msg) -> MissionItem:
    """The :class:`MissionItem` a MISSION_ITEM or MISSION_ITEM_INT carries (global frames:
    latitude and longitude in degrees; MISSION_ITEM_INT's integers over 1e7)."""
    x, y = float(msg.x), float(msg.y)
    if msg.get_type() == "MISSION_ITEM_INT" and (
        msg.frame in GLOBAL_FRAMES or msg.frame in TERRAIN_FRAMES
    ):
        x, y = x * 1e-7, y * 1e-7
    return MissionItem(
        command=int(msg.command), frame=int(msg.frame),
        param1=float(msg.param1), param2=float(msg.param2),
        param3=float(msg.param3), param4=float(msg.param4),
        x=x, y=y, z=float(msg.z), autocontinue=bool(msg.autocontinue),
    )  # fmt: skip


def item_refusal(item: MissionItem, mission_type: int, ardupilot: bool, float_message: bool):
    """Why the vehicle refuses ``item`` in a list of ``mission_type``: a MAV_MISSION_RESULT, or
    None when it takes it.

    Frames: global ones (and ArduPilot's terrain frames) for positions, MAV_FRAME_MISSION for
    the rest; PX4 reads a float MISSION_ITEM in an ``_INT`` frame as UNSUPPORTED_FRAME. A
    command neither firmware takes here is UNSUPPORTED; a fence or rally command in a mission
    ERROR (PX4's ``handle_mission_item_both``). A position not finite or off the globe is
    INVALID_PARAM5_X / PARAM6_Y, an altitude not finite INVALID_PARAM7 (ArduPilot's
    ``check_lat``/``check_lng``; PX4 takes it and its feasibility check refuses the mission).
    """
    frames = set(GLOBAL_FRAMES)
    if ardupilot:
        frames |= TERRAIN_FRAMES
    elif float_message:
        frames -= {mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
    frames.add(mavlink.MAV_FRAME_MISSION)
    if ardupilot:  # ArduPilot reads any frame of a command without a position
        frames.add(mavlink.MAV_FRAME_LOCAL_NED)
    if item.frame not in frames:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if mission_type == MISSION and item.command in FENCE_COMMANDS | RALLY_COMMANDS:
        return mavlink.MAV_MISSION_ERROR
    if item.command not in _ACCEPTED[mission_type]:
        return mavlink.MAV_MISSION_UNSUPPORTED
    if item.frame in GLOBAL_FRAMES or item.frame in TERRAIN_FRAMES:
        if not (math.isfinite(item.x) and abs(item.x) <= 90.0):
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not (math.isfinite(item.y) and abs(item.y) <= 180.0):
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
        if not math.isfinite(item.z):
            return mavlink.MAV_MISSION_INVALID_PARAM7
    if (
        not ardupilot  # ArduPilot checks the count when the fence is complete (validate_fence)
        and item.command in (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                             mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)
        and not item.param1 >= 3
    ):  # fmt: skip
        return mavlink.MAV_MISSION_ERROR  # PX4: "Fence: too few vertices"
    return None


def listed(items, mission_type: int, ardupilot: bool, home) -> tuple[MissionItem, ...]:
    """A list as a download gives it: on ArduPilot the mission's item 0 is home (``home``: lat,
    lon in degrees, altitude AMSL), and always there (``AP_Mission::read_cmd_from_storage``)."""
    items = tuple(items)
    if ardupilot and mission_type == MISSION:
        lat, lon, alt = home
        home_item = MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_FRAME_GLOBAL,
                                x=lat, y=lon, z=alt)  # fmt: skip
        items = (home_item, *items[1:])
    return items


def item_fields(
    seq: int, item: MissionItem, mission_type: int, current: bool, int_message: bool,
    ardupilot: bool,
) -> tuple[str, tuple]:  # fmt: skip
    """pymavlink's method (``mission_item_int`` or ``mission_item``) and the fields after the
    target ids for ``item``: PX4 gives the frame's int or float variant as the message is
    (``format_mavlink_mission_item``), ArduPilot the float one in both
    (``AP_Mission::mission_cmd_to_mavlink_int``); positions in MISSION_ITEM_INT as degrees
    times 1e7."""
    frame = item.frame
    if int_message and not ardupilot:
        frame = INT_FRAME.get(frame, frame)
    else:
        frame = FLOAT_FRAME.get(frame, frame)
    geodetic = item.frame in GLOBAL_FRAMES or item.frame in TERRAIN_FRAMES
    if int_message:
        scale = 1e7 if geodetic else 1.0
        x, y = round(item.x * scale), round(item.y * scale)
        method = "mission_item_int"
    else:
        x, y = item.x, item.y
        method = "mission_item"
    return method, (
        seq, frame, item.command, int(current), int(item.autocontinue),
        item.param1, item.param2, item.param3, item.param4, x, y, item.z, mission_type,
    )  # fmt: skip
