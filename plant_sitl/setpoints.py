"""OFFBOARD setpoints from MAVLink, as PX4 reads them (pure, no I/O).

SET_POSITION_TARGET_LOCAL_NED: position, velocity, acceleration, yaw and yaw rate, each used
unless its ``type_mask`` bit says ignore; frame MAV_FRAME_LOCAL_NED, or MAV_FRAME_BODY_NED for
velocity and acceleration about the current heading (MAVSDK's body velocity), as PX4.
SET_ATTITUDE_TARGET: an attitude quaternion (with body-rate feed-forward where given) or, with
the attitude ignored, body rates; normalised collective thrust in [0, 1] always. A used field
that is not finite, a force setpoint, a thrust that is ignored or out of range, or another
frame: ValueError saying which (PX4 ignores such setpoints as well; it does not say why).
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
    if mask & FORCE_SET:
        raise ValueError("force setpoints are not supported")
    p = _used(mask, POS_IGNORE, (msg.x, msg.y, msg.z), "position")
    v = _used(mask, VEL_IGNORE, (msg.vx, msg.vy, msg.vz), "velocity")
    a = _used(mask, ACC_IGNORE, (msg.afx, msg.afy, msg.afz), "acceleration")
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


def setpoint_from_attitude_target(msg) -> AttitudeSetpoint:
    """The loops' setpoint of a SET_ATTITUDE_TARGET."""
    mask = int(msg.type_mask)
    if mask & THRUST_IGNORE:
        raise ValueError("thrust must be given (type_mask ignores it)")
    if not (math.isfinite(msg.thrust) and 0.0 <= msg.thrust <= 1.0):
        raise ValueError(f"thrust {msg.thrust} outside [0, 1]")
    rates = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
    w = tuple(0.0 if math.isnan(c) else c for c in _used(mask, RATE_IGNORE, rates, "body rate"))
    q = None
    if mask & ATTITUDE_IGNORE and all(mask & bit for bit in RATE_IGNORE):
        raise ValueError("neither the attitude nor a body rate is used (type_mask)")
    if not mask & ATTITUDE_IGNORE:
        q_wxyz = tuple(float(c) for c in msg.q)
        norm = math.sqrt(sum(c * c for c in q_wxyz))
        if not (math.isfinite(norm) and abs(norm - 1.0) < 0.01):
            raise ValueError(f"attitude quaternion {list(q_wxyz)} is not a unit quaternion")
        q = tuple(float(c) / norm for c in q_xyzw_from_mavlink(q_wxyz))
    return AttitudeSetpoint(float(msg.thrust), q, w)
