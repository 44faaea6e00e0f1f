"""OFFBOARD setpoints from MAVLink, as PX4 reads them (pure, no I/O).

SET_POSITION_TARGET_LOCAL_NED: position, velocity, acceleration, yaw and yaw rate, each used
unless its ``type_mask`` bit says ignore; frame MAV_FRAME_LOCAL_NED, or MAV_FRAME_BODY_NED for
velocity and acceleration about the current heading (MAVSDK's body velocity), as PX4.
SET_ATTITUDE_TARGET, as each firmware reads it: :func:`px4_attitude_target` (an attitude
setpoint and a rate setpoint, published side by side) and :func:`ardupilot_attitude_target`
(an attitude with body-rate feed-forward, or body rates). A used field that is not finite, a
force setpoint or another frame: ValueError saying which (PX4 ignores such setpoints as well;
it does not say why). FORCE_SET matters only with an acceleration used
(``MavlinkReceiver::handle_message_set_position_target_local_ned``: "force not supported");
otherwise it is ignored, as DroneKit's velocity mask sets it.
"""

from __future__ import annotations

import math

from plant_sitl.autopilot import AttitudeSetpoint, Setpoint
from quadlink.mav import mavlink
from quadlink.quat import q_xyzw_from_mavlink

POS_IGNORE = (1, 2, 4)
VEL_IGNORE = (8, 16, 32)
ACC_IGNORE = (64, 128, 256)
FORCE_SET = 512
YAW_IGNORE = 1024
YAW_RATE_IGNORE = 2048

RATE_IGNORE = (1, 2, 4)  # SET_ATTITUDE_TARGET body roll, pitch, yaw rate
THRUST_BODY_SET = 32
THRUST_IGNORE = 64
ATTITUDE_IGNORE = 128


def _used(mask: int, bits: tuple[int, ...], values, what: str) -> tuple[float, float, float]:
    out = []
    for bit, value, axis in zip(bits, values, "xyz", strict=True):
        if mask & bit:
            out.append(math.nan)
        elif not math.isfinite(value):
            raise ValueError(f"{what} {axis} is {value} (not finite)")
        else:
            out.append(float(value))
    return tuple(out)


def _rotate_by_yaw(v: tuple[float, float, float], yaw_rad: float) -> tuple[float, float, float]:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def setpoint_from_position_target(msg, yaw_now_rad: float) -> Setpoint:
    """The loops' setpoint of a SET_POSITION_TARGET_LOCAL_NED; ``yaw_now_rad`` turns a body
    frame velocity and acceleration into NED."""
    mask = int(msg.type_mask)
    p = _used(mask, POS_IGNORE, (msg.x, msg.y, msg.z), "position")
    v = _used(mask, VEL_IGNORE, (msg.vx, msg.vy, msg.vz), "velocity")
    a = _used(mask, ACC_IGNORE, (msg.afx, msg.afy, msg.afz), "acceleration")
    if mask & FORCE_SET and not all(math.isnan(c) for c in a):  # only with an acceleration
        raise ValueError("SET_POSITION_TARGET_LOCAL_NED force not supported")
    if all(math.isnan(c) for c in (*p, *v, *a)):
        raise ValueError("no position, velocity or acceleration is used (type_mask)")
    frame = int(msg.coordinate_frame)
    if frame == mavlink.MAV_FRAME_BODY_NED:
        if not all(math.isnan(c) for c in p):
            raise ValueError("a body-frame target may carry velocity and acceleration only")
        v = _rotate_by_yaw(v, yaw_now_rad)
        a = _rotate_by_yaw(a, yaw_now_rad)
    elif frame != mavlink.MAV_FRAME_LOCAL_NED:
        raise ValueError(f"frame {frame} not supported (MAV_FRAME_LOCAL_NED or BODY_NED)")
    yaw = math.nan
    if not mask & YAW_IGNORE:
        if not math.isfinite(msg.yaw):
            raise ValueError(f"yaw is {msg.yaw} (not finite)")
        yaw = float(msg.yaw)
    yaw_rate = 0.0
    if not mask & YAW_RATE_IGNORE:
        if not math.isfinite(msg.yaw_rate):
            raise ValueError(f"yaw rate is {msg.yaw_rate} (not finite)")
        yaw_rate = float(msg.yaw_rate)
    return Setpoint(p, v, a, yaw, yaw_rate)


def _quaternion(msg) -> tuple[float, float, float, float]:
    """The target's attitude, scalar last; ValueError when not finite or zero."""
    q_wxyz = tuple(float(c) for c in msg.q)
    norm = math.sqrt(sum(c * c for c in q_wxyz))
    if not (math.isfinite(norm) and norm > 1e-6):
        raise ValueError(f"attitude quaternion {list(q_wxyz)} is not finite and non-zero")
    return q_xyzw_from_mavlink(q_wxyz)


def _thrust(value: float) -> float:
    """Normalised collective thrust as both firmwares end up applying it: clipped to [0, 1]
    (PX4's control allocator clips each motor, ArduCopter constrains it and its mixer clips);
    not finite: ValueError (neither firmware checks; a NaN would reach the motors)."""
    if not math.isfinite(value):
        raise ValueError(f"thrust {value} is not finite")
    return min(max(float(value), 0.0), 1.0)


def px4_attitude_target(msg) -> tuple[AttitudeSetpoint | None, AttitudeSetpoint | None]:
    """``(attitude, rates)``: what PX4 publishes for a SET_ATTITUDE_TARGET, each None when
    not published (``mavlink_receiver.cpp``, ``handle_message_set_attitude_target``, the same
    from 1.13 to 1.16; ``quadlink.px4_release``).

    * attitude (ATTITUDE_IGNORE clear): ``vehicle_attitude_setpoint``, q_d with
      ``yaw_sp_move_rate`` = the body yaw rate (NaN if ignored; roll and pitch rates unused);
      thrust from ``thrust`` (``fill_thrust``, a multirotor: along -z body), or from
      ``thrust_body`` with THRUST_BODY_SET, or zero with THROTTLE_IGNORE.
    * rates (roll AND pitch rate ignore bits clear; the yaw bit does not count):
      ``vehicle_rates_setpoint``, the three rates (NaN where ignored or NaN:
      ``MulticopterRateControl::Run`` puts the measured rate there, holding that axis), thrust
      from ``thrust`` (zero with THROTTLE_IGNORE).

    PX4 normalises q_d in its attitude loop; a zero or non-finite one, or a non-finite used
    field, is refused here (ValueError), where PX4 would fly NaN.
    """
    mask = int(msg.type_mask)
    has_attitude = not mask & ATTITUDE_IGNORE
    has_rates = not mask & RATE_IGNORE[0] and not mask & RATE_IGNORE[1]
    if not (has_attitude or has_rates):
        raise ValueError("neither the attitude nor the roll and pitch rates are used (type_mask)")
    thrust = 0.0 if mask & THRUST_IGNORE else _thrust(msg.thrust)
    attitude = rates = None
    if has_attitude:
        q = _quaternion(msg)
        norm = math.sqrt(sum(c * c for c in q))
        yaw_rate = math.nan if mask & RATE_IGNORE[2] else float(msg.body_yaw_rate)
        if not (math.isnan(yaw_rate) or math.isfinite(yaw_rate)):
            raise ValueError(f"body yaw rate is {yaw_rate} (not finite)")
        t_att = thrust
        if mask & THRUST_BODY_SET and not mask & THRUST_IGNORE:
            t_att = _thrust(-float(getattr(msg, "thrust_body", (0.0, 0.0, 0.0))[2]))
        q_d = tuple(c / norm for c in q)
        attitude = AttitudeSetpoint(
            t_att, q_d, yaw_rate_rad_s=0.0 if math.isnan(yaw_rate) else yaw_rate
        )
    if has_rates:
        values = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
        w = tuple(
            math.nan if mask & bit else float(c) for bit, c in zip(RATE_IGNORE, values, strict=True)
        )
        if any(math.isinf(c) for c in w):
            raise ValueError(f"body rates {list(w)} are not finite")
        rates = AttitudeSetpoint(thrust, None, w)
    return attitude, rates


UNIT_QUATERNION_TOLERANCE = 1e-3
"""ArduPilot's ``Quaternion::is_unit_length``: |q.q - 1| below this."""


def ardupilot_attitude_target(msg) -> AttitudeSetpoint:
    """What ArduCopter's GUIDED flies for a SET_ATTITUDE_TARGET
    (``ArduCopter/GCS_MAVLink_Copter.cpp``, ``handle_message_set_attitude_target``, then
    ``ModeGuided::set_angle``): the attitude with all three body rates as feed-forward
    (``input_quaternion(q, ang_vel)``) or, with ATTITUDE_IGNORE, the three body rates; the
    rates either all used or all ignored (zero). ``thrust`` as ArduCopter reads it (a thrust,
    or a climb rate without GUID_OPTIONS bit 3: ``plant_sitl.guided``).

    Raises
    ------
    ValueError
        What makes ArduCopter stop and hold instead (``mode_guided.init(true)``): the thrust
        ignored, a quaternion off unit length (|q.q - 1| >= 1e-3), some rates ignored and
        others not; and a non-finite field.
    """
    mask = int(msg.type_mask)
    if mask & THRUST_IGNORE:
        raise ValueError("thrust ignored (type_mask): GUIDED stops")
    thrust = _thrust(msg.thrust)
    q = None
    if not mask & ATTITUDE_IGNORE:
        q_wxyz = tuple(float(c) for c in msg.q)
        if not abs(sum(c * c for c in q_wxyz) - 1.0) < UNIT_QUATERNION_TOLERANCE:
            raise ValueError(f"attitude quaternion {list(q_wxyz)} is not of unit length")
        q = q_xyzw_from_mavlink(q_wxyz)
    rate_bits = mask & 0b111
    if rate_bits not in (0, 0b111):
        raise ValueError("some body rates ignored and others not (type_mask): GUIDED stops")
    w = (0.0, 0.0, 0.0)
    if rate_bits == 0:
        w = _used(0, RATE_IGNORE, (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate),
                  "body rate")  # fmt: skip
    return AttitudeSetpoint(thrust, q, w)
