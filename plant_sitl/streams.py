"""What the vehicle sends: one small encoder per message type, and the stream table.

``ENCODERS`` maps a message id to a function ``encoder(vehicle, link)`` that sends one message of
that type on ``link`` from the vehicle's state at its current tick (the sensor sample for what
the offboard flies on, the commander's state for HEARTBEAT and EXTENDED_SYS_STATE). ``STREAMS``
lists the streamed ones in the order they go out within a tick (their default rates per link
mode: ``plant_sitl.stream_modes``); ``send`` is what MAV_CMD_REQUEST_MESSAGE and the stream
schedule both use.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from plant_sitl import health
from plant_sitl.clock import sample_sent
from plant_sitl.commander import LandedState
from plant_sitl.prearm import SATELLITES_WITH_FIX
from plant_sitl.rotation import rotation_matrix
from quadlink.actuators import controls_from_thrust_torque
from quadlink.mav import mavlink
from quadlink.px4_release import version_number
from quadlink.quat import q_mavlink_from_xyzw

if TYPE_CHECKING:
    from plant_sitl.link import Link
    from plant_sitl.server import VehicleServer

HOME_LAT_DEG = 47.397742
HOME_LON_DEG = 8.545594
HOME_ALT_M = 488.0
"""Geodetic home of the local NED origin (PX4 SITL's default), for GLOBAL_POSITION_INT."""
EARTH_RADIUS_M = 6_378_137.0

STREAMS: dict[str, int] = {
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    "EXTENDED_SYS_STATE": mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "SYSTEM_TIME": mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,
    "HOME_POSITION": mavlink.MAVLINK_MSG_ID_HOME_POSITION,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "ATTITUDE_QUATERNION": mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "ODOMETRY": mavlink.MAVLINK_MSG_ID_ODOMETRY,
    "GLOBAL_POSITION_INT": mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "ALTITUDE": mavlink.MAVLINK_MSG_ID_ALTITUDE,
    "VFR_HUD": mavlink.MAVLINK_MSG_ID_VFR_HUD,
    "GPS_RAW_INT": mavlink.MAVLINK_MSG_ID_GPS_RAW_INT,
    "BATTERY_STATUS": mavlink.MAVLINK_MSG_ID_BATTERY_STATUS,
    "ACTUATOR_CONTROL_TARGET": mavlink.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
    "RAW_IMU": mavlink.MAVLINK_MSG_ID_RAW_IMU,
    "SCALED_IMU": mavlink.MAVLINK_MSG_ID_SCALED_IMU,
    "EKF_STATUS_REPORT": mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
    "UTM_GLOBAL_POSITION": mavlink.MAVLINK_MSG_ID_UTM_GLOBAL_POSITION,
    "HIGHRES_IMU": mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
}
"""Streamed messages by name, in the order they are sent within a tick: HIGHRES_IMU last, since
it is the offboard's control trigger and the lockstep's sample. Which of them a link streams,
at what rate, and which the firmware emulated has at all: ``plant_sitl.stream_modes``."""

NAMES: dict[int, str] = {i: n for n, i in STREAMS.items()}
"""The streamed messages' names by id."""

GRAVITY_MSS = 9.80665
"""ArduPilot's ``GRAVITY_MSS`` (``libraries/AP_Math/definitions.h``): the g of RAW_IMU's mG."""

_LANDED_STATES = {
    LandedState.ON_GROUND: mavlink.MAV_LANDED_STATE_ON_GROUND,
    LandedState.LANDING: mavlink.MAV_LANDED_STATE_LANDING,
    LandedState.IN_AIR: mavlink.MAV_LANDED_STATE_IN_AIR,
}


def euler_from_q(q_xyzw: Sequence[float]) -> tuple[float, float, float]:
    """Z-Y-X (roll, pitch, yaw) in rad of a scalar-last quaternion, for the ATTITUDE message."""
    R = rotation_matrix(q_xyzw)
    roll = math.atan2(R[2, 1], R[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def geodetic_from_ned(
    p_ned: Sequence[float], origin: Sequence[float] = (HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_M)
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m AMSL) of a local NED point, flat-earth about the geodetic
    ``origin`` (lat_deg, lon_deg, alt_m AMSL) of the NED frame."""
    lat0, lon0, alt0 = (float(c) for c in origin)
    lat = lat0 + math.degrees(float(p_ned[0]) / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(float(p_ned[1]) / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, lon, alt0 - float(p_ned[2])


def statustext_chunks(text: str) -> list[bytes]:
    """STATUSTEXT's ``text`` fields for ``text``: one, or (over 50 characters) 50-character
    chunks a receiver joins by their id and ``chunk_seq``, the last shorter than 50 (an empty
    one when the text is a multiple of 50), as MAVLink 2's STATUSTEXT defines it."""
    data = text.encode("ascii", "replace")
    if len(data) <= 50:
        return [data]
    chunks = [data[i : i + 50] for i in range(0, len(data), 50)]
    return [*chunks, b""] if len(chunks[-1]) == 50 else chunks


# --- encoders: one message each, from the vehicle's state at its current tick -----------------
def heartbeat(v: VehicleServer, link: Link) -> None:
    """HEARTBEAT: armed flag, the autopilot's custom mode, CRITICAL while a failsafe flies;
    ArduPilot's flavour also sets the flags ArduCopter sets (stabilised, manual input, and
    guided in its autopilot modes)."""
    cmd = v.commander
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if cmd.armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    autopilot = mavlink.MAV_AUTOPILOT_PX4
    if v.ardupilot:
        autopilot = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        base |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if cmd.autopilot_flying:
            base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    if cmd.in_failsafe:
        status = mavlink.MAV_STATE_CRITICAL
    else:
        status = mavlink.MAV_STATE_ACTIVE if cmd.armed else mavlink.MAV_STATE_STANDBY
    link.conn.mav.heartbeat_send(
        mavlink.MAV_TYPE_QUADROTOR, autopilot, base, cmd.custom_mode, status
    )


def _highres_imu(v: VehicleServer, link: Link) -> None:
    s = v.sensor_sample()
    g, a = s.gyro_rad_s, s.accel_m_s2
    link.conn.mav.highres_imu_send(
        v.now_us, a[0], a[1], a[2], g[0], g[1], g[2],
        0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0b111111,
    )  # fmt: skip
    sample_sent(link, v.now_us)


def _attitude_quaternion(v: VehicleServer, link: Link) -> None:
    s = v.sensor_sample()
    w, x, y, z = q_mavlink_from_xyzw(s.q)
    g = s.gyro_rad_s
    link.conn.mav.attitude_quaternion_send(v.now_us // 1000, w, x, y, z, g[0], g[1], g[2])


def _local_position_ned(v: VehicleServer, link: Link) -> None:
    s = v.sensor_sample()
    p, vel = s.p_ned, s.v_ned
    link.conn.mav.local_position_ned_send(
        v.now_us // 1000, p[0], p[1], p[2], vel[0], vel[1], vel[2]
    )


def _attitude(v: VehicleServer, link: Link) -> None:
    s = v.sensor_sample()
    roll, pitch, yaw = euler_from_q(s.q)
    g = s.gyro_rad_s
    link.conn.mav.attitude_send(v.now_us // 1000, roll, pitch, yaw, g[0], g[1], g[2])


def _global_position_int(v: VehicleServer, link: Link) -> None:
    s = v.sensor_sample()
    lat, lon, alt = geodetic_from_ned(s.p_ned, v.config.home)
    yaw = euler_from_q(s.q)[2]
    vel = s.v_ned
    link.conn.mav.global_position_int_send(
        v.now_us // 1000,
        round(lat * 1e7),
        round(lon * 1e7),
        round(alt * 1000),
        round(-s.p_ned[2] * 1000),
        round(vel[0] * 100),
        round(vel[1] * 100),
        round(vel[2] * 100),
        round(math.degrees(yaw) % 360 * 100),
    )


def ned_from_geodetic(
    lat_deg: float, lon_deg: float, alt_m: float, origin: Sequence[float]
) -> tuple[float, float, float]:
    """The local NED point (m) of a geodetic one, flat-earth about ``origin`` (the inverse of
    :func:`geodetic_from_ned`)."""
    lat0, lon0, alt0 = (float(c) for c in origin)
    north = math.radians(lat_deg - lat0) * EARTH_RADIUS_M
    east = math.radians(lon_deg - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return north, east, alt0 - alt_m


def _gps_raw_int(v: VehicleServer, link: Link) -> None:
    """The receiver's fix (``--gps-fix``) at the estimated position (the simulated position
    sensor): a 3-D fix with 14 satellites, or no fix with none and unknown accuracy."""
    s = v.sensor_sample()
    lat, lon, alt = geodetic_from_ned(s.p_ned, v.config.home)
    vel = s.v_ned
    ground_cm_s = round(math.hypot(vel[0], vel[1]) * 100)
    course = round(math.degrees(math.atan2(vel[1], vel[0])) % 360 * 100) if ground_cm_s else 65535
    fix = v.checks.gps_fix_type
    fixed = fix >= mavlink.GPS_FIX_TYPE_3D_FIX
    eph, epv, sats = (80, 120, SATELLITES_WITH_FIX) if fixed else (65535, 65535, 0)
    link.conn.mav.gps_raw_int_send(
        v.now_us, fix, round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
        eph, epv, ground_cm_s, course, sats,
    )  # fmt: skip


def _battery_status(v: VehicleServer, link: Link) -> None:
    b = v.battery_now()
    cell_mv = round(b.voltage_v / b.cells * 1000)
    cells = [cell_mv] * b.cells + [65535] * (10 - b.cells)
    link.conn.mav.battery_status_send(
        0, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, 32767, cells,
        round(b.current_a * 100), round(b.used_mah), -1, round(b.remaining * 100),
    )  # fmt: skip


def _sys_status(v: VehicleServer, link: Link) -> None:
    """SYS_STATUS as the firmware fills it (``plant_sitl.health``) from its pre-arm checks
    (``plant_sitl.prearm``); the drop and error counts are the links' refused input."""
    failures = v.prearm_failures()
    fix_ok = v.checks.gps_fix_type >= mavlink.GPS_FIX_TYPE_3D_FIX
    if v.ardupilot:
        armed, checks = v.commander.armed, v.checks.arming_check
        fence = v.geofence.sys_status_geofence()
        present, enabled, healthy = health.arducopter_sys_status(failures, fix_ok, armed, checks,
                                                                 fence)  # fmt: skip
    else:
        present, enabled, healthy = health.px4_sys_status(failures, fix_ok)
    refused = sum(lk.stats.targets_refused for lk in v.links)
    dropped = sum(sum(lk.rejected().values()) for lk in v.links)
    b = v.battery_now()
    link.conn.mav.sys_status_send(
        present, enabled, healthy, 0, round(b.voltage_v * 1000), round(b.current_a * 100),
        round(b.remaining * 100), 0, min(dropped, 65535), min(refused, 65535), 0, 0, 0,
    )  # fmt: skip


def _ekf_status_report(v: VehicleServer, link: Link) -> None:
    """ArduPilot's EKF_STATUS_REPORT (``NavEKF3_core::send_status_report``): its flags
    (``plant_sitl.health.ekf_flags``), small test ratios (a converged filter), no compass."""
    flags = health.ekf_flags(v.checks.gps_fix_type >= mavlink.GPS_FIX_TYPE_3D_FIX)
    link.conn.mav.ekf_status_report_send(flags, 0.02, 0.02, 0.02, 0.0, 0.0, 0.0)


def _extended_sys_state(v: VehicleServer, link: Link) -> None:
    landed = _LANDED_STATES[v.commander.landed_state(v.on_ground)]
    link.conn.mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_MC, landed)


def _actuator_control_target(v: VehicleServer, link: Link) -> None:
    armed = v.commander.armed
    controls = controls_from_thrust_torque(
        v.thrust_n if armed else 0.0,
        v.torque_nm if armed else np.zeros(3),
        v.thrust_max_n,
        v.torque_max_nm,
    )
    link.conn.mav.actuator_control_target_send(v.now_us, 0, controls)


def _int16(x: float) -> int:
    return max(-32768, min(32767, round(x)))


def _imu_milli(v: VehicleServer) -> tuple[list[int], list[int]]:
    """The sample's specific force in mG and body rates in mrad/s, int16 (ArduPilot's
    ``GCS_MAVLINK::send_raw_imu``: ``accel * 1000 / GRAVITY_MSS``, ``gyro * 1000``)."""
    s = v.sensor_sample()
    acc = [_int16(a * 1000.0 / GRAVITY_MSS) for a in s.accel_m_s2]
    gyro = [_int16(g * 1000.0) for g in s.gyro_rad_s]
    return acc, gyro


def _raw_imu(v: VehicleServer, link: Link) -> None:
    """RAW_IMU as ArduPilot fills it (``GCS_Common.cpp``, ``GCS_MAVLINK::send_raw_imu``): IMU 0,
    mG and mrad/s, stamped when sent (here: the sample's tick); no magnetometer (0)."""
    acc, gyro = _imu_milli(v)
    link.conn.mav.raw_imu_send(v.now_us, *acc, *gyro, 0, 0, 0, 0, 0)


def _scaled_imu(v: VehicleServer, link: Link) -> None:
    """SCALED_IMU (instance 0; ArduPilot's ``send_scaled_imu(0, ...)``, PX4's
    ``streams/SCALED_IMU.hpp``): mG and mrad/s, ``time_boot_ms``; no magnetometer (0)."""
    acc, gyro = _imu_milli(v)
    link.conn.mav.scaled_imu_send(v.now_us // 1000, *acc, *gyro, 0, 0, 0)


def _altitude(v: VehicleServer, link: Link) -> None:
    """ALTITUDE as PX4's ``streams/ALTITUDE.hpp`` from the local position: AMSL (monotonic
    the same: the plant's estimate never resets), local (up from the NED origin), relative
    (up from home); no terrain estimate nor distance sensor (NaN)."""
    z = float(v.sensor_sample().p_ned[2])
    amsl = v.config.home[2] - z
    relative = float(v.flight.navigator.home_ned[2]) - z
    link.conn.mav.altitude_send(v.now_us, amsl, amsl, -z, relative, math.nan, math.nan)


def _vfr_hud(v: VehicleServer, link: Link) -> None:
    """VFR_HUD (PX4 ``streams/VFR_HUD.hpp``, ArduPilot ``send_vfr_hud``): ground speed, heading
    (deg), throttle (% of the thrust maximum while armed), AMSL altitude, climb rate. No
    airspeed sensor and no wind: the airspeed is the ground speed."""
    s = v.sensor_sample()
    vel = s.v_ned
    ground = math.hypot(float(vel[0]), float(vel[1]))
    heading = round(math.degrees(euler_from_q(s.q)[2])) % 360
    thrust = v.thrust_n if v.commander.armed else 0.0
    throttle = max(0, min(100, round(100.0 * thrust / v.thrust_max_n)))
    alt = v.config.home[2] - float(s.p_ned[2])
    link.conn.mav.vfr_hud_send(ground, ground, heading, throttle, alt, -float(vel[2]))


def _odometry(v: VehicleServer, link: Link) -> None:
    """ODOMETRY as PX4's ``streams/ODOMETRY.hpp``: pose in LOCAL_NED, velocity and rates in
    BODY_FRD (the child frame), covariances unknown (NaN first element)."""
    s = v.sensor_sample()
    R = rotation_matrix(s.q)
    v_body = R.T @ np.asarray(s.v_ned, dtype=float)
    g = s.gyro_rad_s
    unknown = [math.nan] + [0.0] * 20
    link.conn.mav.odometry_send(
        v.now_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
        *(float(c) for c in s.p_ned), list(q_mavlink_from_xyzw(s.q)), *(float(c) for c in v_body),
        float(g[0]), float(g[1]), float(g[2]), unknown, unknown, 0,
        mavlink.MAV_ESTIMATOR_TYPE_AUTOPILOT,
    )  # fmt: skip


_UTM_FLAGS = (
    mavlink.UTM_DATA_AVAIL_FLAGS_TIME_VALID
    | mavlink.UTM_DATA_AVAIL_FLAGS_POSITION_AVAILABLE
    | mavlink.UTM_DATA_AVAIL_FLAGS_ALTITUDE_AVAILABLE
    | mavlink.UTM_DATA_AVAIL_FLAGS_HORIZONTAL_VELO_AVAILABLE
    | mavlink.UTM_DATA_AVAIL_FLAGS_VERTICAL_VELO_AVAILABLE
)


def _utm_global_position(v: VehicleServer, link: Link) -> None:
    """UTM_GLOBAL_POSITION as PX4's ``streams/UTM_GLOBAL_POSITION.hpp`` (MAVSDK's
    ``unix_epoch_time`` reads its ``time``): the host's UTC, the global position (alt: AMSL
    here, the plant has no geoid), NED velocity, flight state; only with a global position (a
    fix), no UAS id (a SITL without a board GUID), no distance sensor, no next waypoint."""
    if v.checks.gps_fix_type < mavlink.GPS_FIX_TYPE_3D_FIX:
        return
    s = v.sensor_sample()
    lat, lon, alt = geodetic_from_ned(s.p_ned, v.config.home)
    vel = s.v_ned
    if not v.commander.armed:
        state = mavlink.UTM_FLIGHT_STATE_UNKNOWN
    elif v.on_ground:
        state = mavlink.UTM_FLIGHT_STATE_GROUND
    else:
        state = mavlink.UTM_FLIGHT_STATE_AIRBORNE
    link.conn.mav.utm_global_position_send(
        time.time_ns() // 1000, [0] * 18, round(lat * 1e7), round(lon * 1e7),
        round(alt * 1000), 0, round(vel[0] * 100), round(vel[1] * 100), round(vel[2] * 100),
        80, 120, 10, 0, 0, 0, 0, state, _UTM_FLAGS,
    )  # fmt: skip


def _system_time(v: VehicleServer, link: Link) -> None:
    """SYSTEM_TIME: the host's UTC (as PX4 SITL's clock) and the vehicle's time since boot."""
    link.conn.mav.system_time_send(time.time_ns() // 1000, v.now_us // 1000)


ARDUCOPTER_VERSION = (4, 5, 7)
"""The ArduCopter release ``--autopilot ardupilot`` says it is in AUTOPILOT_VERSION."""


def _autopilot_version(v: VehicleServer, link: Link) -> None:
    """AUTOPILOT_VERSION as the PX4 release emulated sends it (``quadlink.px4_release``:
    ``Mavlink::send_autopilot_capabilities``): its capabilities, its version as a release tag's
    (``flight_sw_version`` and, as PX4, the same ``middleware_sw_version``), board version 1
    as PX4 SITL; the uid is the system id (SITL's is the simulation id plus the instance)."""
    if v.ardupilot:
        _ardupilot_version(v, link)
        return
    release = v.config.px4
    version = release.flight_sw_version
    link.conn.mav.autopilot_version_send(
        release.capabilities, version, version, 0, 1, [0] * 8, [0] * 8, [0] * 8, 0, 0,
        v.config.system_id,
    )  # fmt: skip


def _ardupilot_version(v: VehicleServer, link: Link) -> None:
    """ArduCopter's AUTOPILOT_VERSION: its capabilities (no actuator targets; parameters as
    C-cast floats) and release."""
    caps = (
        mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
        | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
        | mavlink.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
    )
    version = version_number(ARDUCOPTER_VERSION)
    link.conn.mav.autopilot_version_send(
        caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, v.config.system_id
    )


def _home_position(v: VehicleServer, link: Link) -> None:
    """HOME_POSITION once home is set: PX4 (``streams/HOME_POSITION.hpp``, a valid
    ``home_position``) and ArduPilot (``GCS_MAVLINK::send_home_position``, ``home_is_set``)
    set it from a position fix, so without one (``--gps-fix none``) there is none."""
    if v.checks.gps_fix_type < mavlink.GPS_FIX_TYPE_3D_FIX:
        return
    home = v.flight.navigator.home_ned
    lat, lon, alt = geodetic_from_ned(home, v.config.home)
    link.conn.mav.home_position_send(
        round(lat * 1e7), round(lon * 1e7), round(alt * 1000),
        float(home[0]), float(home[1]), float(home[2]), [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
        v.now_us,
    )  # fmt: skip


ENCODERS: dict[int, Callable[[VehicleServer, Link], None]] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU: _highres_imu,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _attitude_quaternion,
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: _local_position_ned,
    mavlink.MAVLINK_MSG_ID_ATTITUDE: _attitude,
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: _global_position_int,
    mavlink.MAVLINK_MSG_ID_GPS_RAW_INT: _gps_raw_int,
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: _battery_status,
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: _sys_status,
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: _extended_sys_state,
    mavlink.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET: _actuator_control_target,
    mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: _autopilot_version,
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: _home_position,
    mavlink.MAVLINK_MSG_ID_RAW_IMU: _raw_imu,
    mavlink.MAVLINK_MSG_ID_SCALED_IMU: _scaled_imu,
    mavlink.MAVLINK_MSG_ID_ALTITUDE: _altitude,
    mavlink.MAVLINK_MSG_ID_VFR_HUD: _vfr_hud,
    mavlink.MAVLINK_MSG_ID_ODOMETRY: _odometry,
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: _system_time,
    mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT: _ekf_status_report,
    mavlink.MAVLINK_MSG_ID_UTM_GLOBAL_POSITION: _utm_global_position,
}
"""Every message the vehicle can send (streamed or on request), by id."""


def send(v: VehicleServer, link: Link, msg_id: int) -> bool:
    """Send one message of type ``msg_id`` on ``link``; False when it is not one we send."""
    encoder = ENCODERS.get(msg_id)
    if encoder is None:
        return False
    encoder(v, link)
    return True


def emit_due(v: VehicleServer) -> bool:
    """Send every stream due at the vehicle's tick, link by link in STREAMS order; a link that
    sent a HIGHRES_IMU sample flushes it at once. True when some link sent a sample."""
    imu_sent = False
    for link in v.links:
        imu = False
        for msg_id in STREAMS.values():
            if link.due(msg_id, v.now_us):
                send(v, link, msg_id)
                imu |= msg_id == mavlink.MAVLINK_MSG_ID_HIGHRES_IMU
        if imu:  # the sample leaves now: the log is written while the offboard computes
            link.buffer.flush()
            link.last_imu_wall_s = time.time()
            imu_sent = True
    return imu_sent


def ticks_to_next_message(links: Sequence[Link], now_us: int, tick_us: int) -> int:
    """Physics ticks (at least 1) until the next stream is due on any link."""
    due = [min(lk.next_due_us.values()) for lk in links if lk.next_due_us]
    if not due:
        return 1
    return max(1, -(-(min(due) - now_us) // tick_us))
