"""SYS_STATUS's sensor bits and ArduPilot's EKF_STATUS_REPORT flags, as each firmware fills
them for this vehicle (pure: bit arithmetic on the pre-arm checks' results).

The vehicle has a gyro, an accelerometer, a GPS (its position sensor: ``--gps-fix``) and a
battery; no magnetometer, barometer, RC receiver or airspeed sensor.

PX4 (``src/modules/mavlink/streams/SYS_STATUS.hpp``, ``MavlinkStreamSysStatus::send`` and
``fillOutComponent``, from the commander's ``health_report``): a component is *present* when a
check said so (``setIsPresent``; the GPS only while the EKF fuses it), *healthy* when no check
reported an error or warning on it (so a component that is absent and silent is healthy),
*enabled* when present or unhealthy; PREARM_CHECK is a health bit only, set when arming is
allowed in the current mode (``can_arm_mode_flags``). The bits filled are the battery, motor
outputs, parachute, accel, gyro, mag, GPS, RC, attitude (ATTITUDE_STABILIZATION and AHRS),
local position (XY_POSITION_CONTROL), logging, absolute and differential pressure.

ArduCopter (``libraries/GCS_MAVLink/GCS.cpp``, ``GCS::update_sensor_status_flags``, and
``ArduCopter/GCS_Copter.cpp``, ``GCS_Copter::update_vehicle_sensor_status_flags``): gyro and
accel present, enabled, healthy; the GPS present and enabled once a receiver reports
(fix type above NO_GPS), healthy with a 3-D fix; AHRS healthy when the EKF is; the battery
present always; motor outputs present, enabled (no safety switch), healthy; the attitude,
yaw, altitude and position controllers present, enabled and healthy; the geofence healthy
while not breached (present and enabled only with a fence: ``AC_Fence::sys_status_*``);
PREARM_CHECK present always, enabled when ``ARMING_CHECK`` is not 0, healthy when armed or
the checks pass. PX4 fills no geofence bit at all.

MAVSDK (``src/mavsdk/plugins/telemetry/telemetry_impl.cpp``, ``process_sys_status``) reads
``is_global_position_ok`` as GPS present and healthy, ``is_local_position_ok`` as that or
optical flow or vision present and healthy, ``is_armable`` as PREARM_CHECK healthy; it falls
back to GPS_RAW_INT's fix (3-D, 8 satellites) only when SYS_STATUS declares no position sensor.
``is_home_position_ok`` is any HOME_POSITION received (sent only once home is set: with a fix).
"""

from __future__ import annotations

from plant_sitl.prearm import Failure, blocking
from quadlink.mav import mavlink

_S = mavlink
PX4_COMPONENT_BITS: dict[str, int] = {
    "battery": _S.MAV_SYS_STATUS_SENSOR_BATTERY,
    "motors_escs": _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS,
    "parachute": _S.MAV_SYS_STATUS_RECOVERY_SYSTEM,
    "accel": _S.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    "gyro": _S.MAV_SYS_STATUS_SENSOR_3D_GYRO,
    "magnetometer": _S.MAV_SYS_STATUS_SENSOR_3D_MAG,
    "gps": _S.MAV_SYS_STATUS_SENSOR_GPS,
    "remote_control": _S.MAV_SYS_STATUS_SENSOR_RC_RECEIVER,
    "attitude_estimate": _S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | _S.MAV_SYS_STATUS_AHRS,
    "local_position_estimate": _S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL,
    "logging": _S.MAV_SYS_STATUS_LOGGING,
    "absolute_pressure": _S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
    "differential_pressure": _S.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE,
}
"""PX4's ``health_component_t`` names and the SYS_STATUS bits ``fillOutComponent`` maps them to
(attitude_estimate fills two)."""

ARDU_CONTROLLER_BITS = (
    _S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | _S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | _S.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | _S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | _S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
)
"""ArduCopter's controller bits (``GCS_Copter::update_vehicle_sensor_status_flags``)."""

EKF_GOOD = (
    _S.EKF_ATTITUDE
    | _S.EKF_VELOCITY_HORIZ
    | _S.EKF_VELOCITY_VERT
    | _S.EKF_POS_HORIZ_REL
    | _S.EKF_POS_HORIZ_ABS
    | _S.EKF_POS_VERT_ABS
    | _S.EKF_PRED_POS_HORIZ_REL
    | _S.EKF_PRED_POS_HORIZ_ABS
)
"""EKF_STATUS_REPORT flags of ArduPilot's EKF3 aiding from a 3-D fix (``NavEKF3_core::
send_status_report``: 831, what ArduCopter SITL reports once it is ready)."""

EKF_NO_GPS = (
    _S.EKF_ATTITUDE
    | _S.EKF_VELOCITY_HORIZ
    | _S.EKF_VELOCITY_VERT
    | _S.EKF_POS_VERT_ABS
    | _S.EKF_CONST_POS_MODE
)
"""Its flags without horizontal aiding: constant-position mode, no horizontal position."""


def px4_sys_status(failures: tuple[Failure, ...], gps_fused: bool) -> tuple[int, int, int]:
    """PX4's ``(present, enabled, health)`` for this vehicle given its failing checks.

    Parameters
    ----------
    failures : tuple of Failure
        ``plant_sitl.prearm.px4_failures``'s result.
    gps_fused : bool
        The EKF fuses the GPS (a 3-D fix): the GPS is marked present.

    Returns
    -------
    tuple of int
        The SYS_STATUS ``onboard_control_sensors_present``, ``_enabled`` and ``_health``.
    """
    present_names = {"battery", "accel", "gyro", "attitude_estimate", "local_position_estimate"}
    if gps_fused:
        present_names.add("gps")
    failed_names = {f.component for f in failures}
    if "position" in failed_names:  # the local position is the GPS's here
        failed_names.add("local_position_estimate")
    present = enabled = health = 0
    for name, bits in PX4_COMPONENT_BITS.items():
        if name in present_names:
            present |= bits
        if name not in failed_names:
            health |= bits
        if name in present_names or name in failed_names:
            enabled |= bits
    if not blocking(failures):
        health |= _S.MAV_SYS_STATUS_PREARM_CHECK
    return present, enabled, health


def arducopter_sys_status(
    failures: tuple[Failure, ...],
    gps_fix_ok: bool,
    armed: bool,
    arming_check: int,
    geofence: tuple[bool, bool, bool] = (False, False, True),
) -> tuple[int, int, int]:
    """ArduCopter's ``(present, enabled, health)`` for this vehicle (module docstring).

    Parameters
    ----------
    failures : tuple of Failure
        ``plant_sitl.prearm.arducopter_failures``'s result.
    gps_fix_ok : bool
        The receiver has a 3-D fix.
    armed : bool
        The vehicle is armed (PREARM_CHECK is then healthy).
    arming_check : int
        ``ARMING_CHECK`` (0: PREARM_CHECK not enabled).
    geofence : tuple of bool
        The fence's (present, enabled, healthy) bits
        (``plant_sitl.fence_failsafe.ArduCopterFence.sys_status_geofence``); default none.

    Returns
    -------
    tuple of int
        The SYS_STATUS ``onboard_control_sensors_present``, ``_enabled`` and ``_health``.
    """
    always = (
        _S.MAV_SYS_STATUS_SENSOR_3D_GYRO
        | _S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
        | _S.MAV_SYS_STATUS_SENSOR_GPS
        | _S.MAV_SYS_STATUS_AHRS
        | _S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
        | _S.MAV_SYS_STATUS_SENSOR_BATTERY
        | ARDU_CONTROLLER_BITS
    )
    present = always | _S.MAV_SYS_STATUS_PREARM_CHECK
    enabled = always
    health = always
    fence_present, fence_enabled, fence_healthy = geofence
    if fence_present:
        present |= _S.MAV_SYS_STATUS_GEOFENCE
    if fence_enabled:
        enabled |= _S.MAV_SYS_STATUS_GEOFENCE
    if fence_healthy:
        health |= _S.MAV_SYS_STATUS_GEOFENCE
    if not gps_fix_ok:
        health &= ~_S.MAV_SYS_STATUS_SENSOR_GPS
    if arming_check:
        enabled |= _S.MAV_SYS_STATUS_PREARM_CHECK
        if armed or not blocking(failures):
            health |= _S.MAV_SYS_STATUS_PREARM_CHECK
    return present, enabled, health


def ekf_flags(gps_fix_ok: bool) -> int:
    """EKF_STATUS_REPORT ``flags``: :data:`EKF_GOOD` with a fix, :data:`EKF_NO_GPS` without."""
    return EKF_GOOD if gps_fix_ok else EKF_NO_GPS
