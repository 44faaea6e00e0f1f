"""Guided targets as each firmware reads them off MAVLink (pure, no I/O).

* ArduCopter's GUIDED (``ArduCopter/GCS_MAVLink_Copter.cpp``,
  ``handle_message_set_position_target_local_ned`` and
  ``handle_message_set_position_target_global_int``): :func:`arducopter_local_target` and
  :func:`arducopter_global_target`. A position is used only when none of its three ignore bits
  is set (likewise velocity and acceleration); the combinations taken are position,
  position + velocity (acceleration optional), velocity (acceleration optional) and
  acceleration; FORCE_SET only matters with the acceleration used (then refused). Anything else
  makes GUIDED stop and hold where it is (``mode_guided.init(true)``): :class:`GuidedStopError`.
* PX4's OFFBOARD (``src/modules/mavlink/mavlink_receiver.cpp``,
  ``MavlinkReceiver::handle_message_set_position_target_global_int``):
  :func:`px4_global_target`, each velocity and acceleration axis by its own bit, the position
  only with all three position bits clear; a frame it does not know, or a force target, is
  refused with its critical text (:class:`TargetRefusedError`).
* ArduPilot's guided waypoint, a MISSION_ITEM(_INT) with current = 2
  (``libraries/GCS_MAVLink/GCS_Common.cpp``, ``GCS_MAVLINK::handle_mission_item``, then
  ``ModeAuto::do_guided`` and ``ModeGuided::set_destination``): :func:`mission_item_goto`.

Positions come back in the plant's local NED frame (m, about the geodetic ``origin`` of
:class:`Here`, ArduPilot's EKF origin and PX4's local reference); a terrain-relative altitude is
refused: plant-sitl has no terrain database.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from plant_sitl.autopilot import Setpoint
from plant_sitl.setpoints import (
    ACC_IGNORE,
    FORCE_SET,
    POS_IGNORE,
    VEL_IGNORE,
    YAW_IGNORE,
    YAW_RATE_IGNORE,
)
from quadlink.mav import mavlink

SANE_LIMIT = 1000.0
"""ArduCopter's ``sane_vel_or_acc_vector``: a velocity component beyond this (m/s) is refused."""

_ABSOLUTE = frozenset({mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT})
_ABOVE_HOME = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)
_ABOVE_TERRAIN = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT}
)
_BODY = frozenset({mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED})
_OFFSET = frozenset({mavlink.MAV_FRAME_LOCAL_OFFSET_NED, *_BODY})
_LOCAL = frozenset({mavlink.MAV_FRAME_LOCAL_NED, *_OFFSET})

NedFromGeodetic = Callable[[float, float, float, Sequence[float]], tuple[float, float, float]]


class GuidedStopError(ValueError):
    """A target ArduCopter's GUIDED does not take: it stops and holds where it is."""


class TargetRefusedError(ValueError):
    """A target PX4 drops, saying why (the text is its ``mavlink_log_critical``)."""


@dataclass(frozen=True)
class Here:
    """What reading a target needs of the vehicle: its estimated position (NED, m) and heading
    (rad), the geodetic origin of the NED frame (lat_deg, lon_deg, alt_m AMSL), home's altitude
    (m AMSL) and the flat-earth conversion to NED (``streams.ned_from_geodetic``)."""

    p_ned: tuple[float, float, float]
    yaw_rad: float
    origin: tuple[float, float, float]
    home_alt_m: float
    ned_from_geodetic: NedFromGeodetic


def _all_used(mask: int, bits: tuple[int, int, int]) -> bool:
    return not mask & (bits[0] | bits[1] | bits[2])


def _finite3(values, what: str, error: type[ValueError]) -> tuple[float, float, float]:
    out = tuple(float(c) for c in values)
    if not all(math.isfinite(c) for c in out):
        raise error(f"{what} {list(out)} is not finite")
    return out


def _sane(values, what: str) -> tuple[float, float, float]:
    v = _finite3(values, what, GuidedStopError)
    if any(abs(c) > SANE_LIMIT for c in v):
        raise GuidedStopError(f"{what} {list(v)} is beyond {SANE_LIMIT:g}")
    return v


def _rotate_xy(v: tuple[float, float, float], yaw_rad: float) -> tuple[float, float, float]:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def _yaw(msg, mask: int, relative_to: float | None) -> tuple[float, float]:
    """(yaw_rad, yaw_rate_rad_s) of a target: NaN yaw when ignored (the heading held), 0 rate
    when ignored; ``relative_to`` a heading: the yaw is an offset from it (a body frame)."""
    yaw, rate = math.nan, 0.0
    if not mask & YAW_IGNORE:
        yaw = float(msg.yaw)
        if not math.isfinite(yaw):
            raise GuidedStopError(f"yaw is {yaw} (not finite)")
        if relative_to is not None:
            yaw += relative_to
    if not mask & YAW_RATE_IGNORE:
        rate = float(msg.yaw_rate)
        if not math.isfinite(rate):
            raise GuidedStopError(f"yaw rate is {rate} (not finite)")
    return yaw, rate


def _combine(
    p: tuple | None, v: tuple | None, a: tuple | None, yaw: float, yaw_rate: float
) -> Setpoint:
    """ArduCopter's choice of controller for what is used (module docstring)."""
    nan3 = (math.nan,) * 3
    if p is not None and (v is not None or a is None):
        return Setpoint(p, v or nan3, a or nan3, yaw, yaw_rate)  # position (+ velocity)
    if p is None and (v is not None or a is not None):
        return Setpoint(nan3, v or nan3, a or nan3, yaw, yaw_rate)  # velocity and/or accel
    raise GuidedStopError("no position, velocity or acceleration, or position with acceleration")


def _force_check(mask: int, error: type[ValueError], text: str) -> None:
    if mask & FORCE_SET and _all_used(mask, ACC_IGNORE):
        raise error(text)


def arducopter_local_target(msg, here: Here) -> Setpoint:
    """What ArduCopter's GUIDED flies for a SET_POSITION_TARGET_LOCAL_NED (module docstring).

    Frames: MAV_FRAME_LOCAL_NED (position about the origin), LOCAL_OFFSET_NED (position an
    offset from the vehicle), BODY_NED and BODY_OFFSET_NED (position an offset from the vehicle,
    and position, velocity and acceleration turned by the heading; the yaw an offset from it).

    Parameters
    ----------
    msg : MAVLink_set_position_target_local_ned_message
        The target.
    here : Here
        The vehicle now.

    Returns
    -------
    Setpoint
        For the loops (NaN: not held).

    Raises
    ------
    GuidedStopError
        A frame other than those, a force target with the acceleration used, a combination
        ArduCopter does not take, a velocity not sane, or a used field not finite.
    """
    mask, frame = int(msg.type_mask), int(msg.coordinate_frame)
    if frame not in _LOCAL:
        raise GuidedStopError(f"frame {frame} is not a local frame GUIDED takes")
    _force_check(mask, GuidedStopError, "force targets are not supported")
    body = frame in _BODY
    p = v = a = None
    if _all_used(mask, POS_IGNORE):
        p = _finite3((msg.x, msg.y, msg.z), "position", GuidedStopError)
        if body:
            p = _rotate_xy(p, here.yaw_rad)
        if frame in _OFFSET:
            p = tuple(c + float(h) for c, h in zip(p, here.p_ned, strict=True))
    if _all_used(mask, VEL_IGNORE):
        v = _sane((msg.vx, msg.vy, msg.vz), "velocity")
        v = _rotate_xy(v, here.yaw_rad) if body else v
    if _all_used(mask, ACC_IGNORE):
        a = _finite3((msg.afx, msg.afy, msg.afz), "acceleration", GuidedStopError)
        a = _rotate_xy(a, here.yaw_rad) if body else a
    yaw, yaw_rate = _yaw(msg, mask, here.yaw_rad if body else None)
    return _combine(p, v, a, yaw, yaw_rate)


def global_position_ned(
    frame: int, lat_deg: float, lon_deg: float, alt_m: float, here: Here, error: type[ValueError]
) -> tuple[float, float, float]:
    """The local NED point of a global position in ``frame``: altitude AMSL (GLOBAL, GLOBAL_INT)
    or above home (GLOBAL_RELATIVE_ALT and _INT); ``error`` raised for a latitude or longitude
    out of range, a terrain frame (no terrain here) or another frame."""
    if not (abs(lat_deg) <= 90.0 and abs(lon_deg) <= 180.0):
        raise error(f"latitude {lat_deg} / longitude {lon_deg} out of range")
    if not math.isfinite(alt_m):
        raise error(f"altitude {alt_m} is not finite")
    if frame in _ABOVE_HOME:
        alt_m += here.home_alt_m
    elif frame in _ABOVE_TERRAIN:
        raise error("terrain-relative altitude: plant-sitl has no terrain data")
    elif frame not in _ABSOLUTE:
        raise error(f"frame {frame} is not a global frame")
    return tuple(float(c) for c in here.ned_from_geodetic(lat_deg, lon_deg, alt_m, here.origin))


def arducopter_global_target(msg, here: Here) -> Setpoint:
    """What ArduCopter's GUIDED flies for a SET_POSITION_TARGET_GLOBAL_INT: the position in
    its global frame (:func:`global_position_ned`), velocity and acceleration NED (never
    rotated), an absolute yaw; the same combinations as :func:`arducopter_local_target`.

    Raises
    ------
    GuidedStopError
        As :func:`arducopter_local_target`, and a position ArduCopter cannot place
        (latitude/longitude out of range, a frame without an altitude frame, terrain).
    """
    mask = int(msg.type_mask)
    _force_check(mask, GuidedStopError, "force targets are not supported")
    p = v = a = None
    if _all_used(mask, POS_IGNORE):
        lat_deg, lon_deg = msg.lat_int * 1e-7, msg.lon_int * 1e-7
        frame = int(msg.coordinate_frame)
        p = global_position_ned(frame, lat_deg, lon_deg, float(msg.alt), here, GuidedStopError)
    if _all_used(mask, VEL_IGNORE):
        v = _sane((msg.vx, msg.vy, msg.vz), "velocity")
    if _all_used(mask, ACC_IGNORE):
        a = _finite3((msg.afx, msg.afy, msg.afz), "acceleration", GuidedStopError)
    yaw, yaw_rate = _yaw(msg, mask, None)
    return _combine(p, v, a, yaw, yaw_rate)


def _per_axis(mask: int, bits, values, what: str) -> tuple[float, float, float]:
    out = []
    for bit, value in zip(bits, values, strict=True):
        value = math.nan if mask & bit else float(value)
        if math.isinf(value):
            raise TargetRefusedError(f"{what} {list(values)} is not finite")
        out.append(value)
    return tuple(out)


PX4_GLOBAL_FRAMES = frozenset(
    {mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)
"""The frames PX4 places a SET_POSITION_TARGET_GLOBAL_INT in (its terrain frame needs a
terrain estimate, which plant-sitl has not)."""


def px4_global_target(msg, here: Here) -> Setpoint:
    """What PX4's OFFBOARD flies for a SET_POSITION_TARGET_GLOBAL_INT (module docstring): the
    position (all three position bits clear) in GLOBAL_INT (AMSL) or GLOBAL_RELATIVE_ALT_INT
    (above home), each velocity, acceleration, yaw and yaw-rate field unless its bit says
    ignore (a NaN one is not used, as PX4 takes a non-finite setpoint field).

    Raises
    ------
    TargetRefusedError
        With PX4's text: another frame ("invalid coordinate frame"), a force target with
        acceleration; or nothing used (PX4 drops that silently: the text is plant-sitl's).
    """
    mask, frame = int(msg.type_mask), int(msg.coordinate_frame)
    p = (math.nan,) * 3
    if _all_used(mask, POS_IGNORE):
        if frame not in PX4_GLOBAL_FRAMES:
            text = f"SET_POSITION_TARGET_GLOBAL_INT invalid coordinate frame {frame}"
            raise TargetRefusedError(text)
        p = global_position_ned(frame, msg.lat_int * 1e-7, msg.lon_int * 1e-7, float(msg.alt),
                                here, TargetRefusedError)  # fmt: skip
    v = _per_axis(mask, VEL_IGNORE, (msg.vx, msg.vy, msg.vz), "velocity")
    a = _per_axis(mask, ACC_IGNORE, (msg.afx, msg.afy, msg.afz), "acceleration")
    if any(math.isfinite(c) for c in a) and mask & FORCE_SET:
        raise TargetRefusedError("SET_POSITION_TARGET_LOCAL_NED force not supported")
    if not any(math.isfinite(c) for c in (*p, *v, *a)):
        raise TargetRefusedError("no position, velocity or acceleration is used (type_mask)")
    yaw = math.nan if mask & YAW_IGNORE else float(msg.yaw)
    yaw_rate = 0.0 if mask & YAW_RATE_IGNORE or not math.isfinite(msg.yaw_rate) else msg.yaw_rate
    return Setpoint(p, v, a, yaw if math.isfinite(yaw) else math.nan, float(yaw_rate))


GUIDED_ITEM = 2
"""MISSION_ITEM(_INT).current: a guided-mode waypoint, not part of the mission."""
ALTITUDE_ITEM = 3
"""MISSION_ITEM(_INT).current: an altitude change only."""


def mission_item_goto(msg, here: Here) -> tuple[float, float, float]:
    """Where ArduCopter's GUIDED goes for a MISSION_ITEM or MISSION_ITEM_INT with current = 2
    and command NAV_WAYPOINT (``ModeAuto::do_guided``, ``ModeGuided::set_destination``): the
    item's position in its frame (MISSION_ITEM: x, y degrees; MISSION_ITEM_INT: degrees * 1e7).

    Raises
    ------
    ValueError
        A position that cannot be placed (:func:`global_position_ned`); the caller answers
        MAV_MISSION_ERROR, as ``handle_mission_item`` answers a guided request that failed.
    """
    scale = 1e-7 if msg.get_type() == "MISSION_ITEM_INT" else 1.0
    return global_position_ned(int(msg.frame), msg.x * scale, msg.y * scale, float(msg.z), here,
                               ValueError)  # fmt: skip
