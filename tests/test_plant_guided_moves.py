"""The guided moves' pure parts: ArduCopter's reading of SET_POSITION_TARGET_LOCAL_NED and
_GLOBAL_INT (masks, frames, the combinations it takes, what makes GUIDED stop), PX4's reading of
SET_POSITION_TARGET_GLOBAL_INT, the guided waypoint of a MISSION_ITEM, CONDITION_YAW's turn,
the speed limit of a position target, and PX4's orbit."""

from __future__ import annotations

import math

import pytest

from plant_sitl.autopilot import Setpoint
from plant_sitl.guided_moves import FixedYaw, condition_yaw_refusal, speed_limited
from plant_sitl.guided_targets import (
    GuidedStopError,
    Here,
    TargetRefusedError,
    arducopter_global_target,
    arducopter_local_target,
    mission_item_goto,
    px4_global_target,
)
from plant_sitl.orbit import RADIUS_REFUSAL, Orbit
from plant_sitl.setpoints import setpoint_from_position_target
from plant_sitl.streams import geodetic_from_ned, ned_from_geodetic
from quadlink.mav import mavlink

ORIGIN = (47.3977419, 8.5455938, 488.0)
HERE = Here((1.0, 2.0, -3.0), math.pi / 2, ORIGIN, ORIGIN[2], ned_from_geodetic)
DRONEKIT_VELOCITY = 0b0000111111000111  # the docs' send_ned_velocity: FORCE, yaw bits set
POSITION = 0b0000100111111000  # position and yaw used
NAN = math.nan


def _local(mask, frame=mavlink.MAV_FRAME_LOCAL_NED, xyz=(1.0, 0.0, -2.0), v=(0.5, 0.0, 0.0),
           a=(0.0, 0.0, 0.0), yaw=0.3, yaw_rate=0.0):  # fmt: skip
    return mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, *xyz, *v,
                                                                 *a, yaw, yaw_rate)  # fmt: skip


def _global(mask, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, ned=(4.0, -1.0, -5.0),
            v=(0.0, 1.0, 0.0), a=(0.0, 0.0, 0.0)):  # fmt: skip
    lat, lon, _ = geodetic_from_ned(ned, ORIGIN)
    return mavlink.MAVLink_set_position_target_global_int_message(
        0, 1, 1, frame, mask, round(lat * 1e7), round(lon * 1e7), -ned[2], *v, *a, 0.0, 0.0
    )


def test_arducopter_flies_dronekits_velocity_with_the_force_bit_set():
    sp = arducopter_local_target(_local(DRONEKIT_VELOCITY), HERE)
    assert all(math.isnan(c) for c in sp.p_ned) and sp.v_ned == (0.5, 0.0, 0.0)
    assert math.isnan(sp.yaw_rad) and sp.yaw_rate_rad_s == 0.0
    # PX4 takes it too: FORCE_SET without an acceleration means nothing
    px4 = setpoint_from_position_target(_local(DRONEKIT_VELOCITY), 0.0)
    assert px4.v_ned == (0.5, 0.0, 0.0)


def test_arducopter_offset_and_body_frames():
    body = arducopter_local_target(_local(POSITION, mavlink.MAV_FRAME_BODY_OFFSET_NED), HERE)
    assert body.p_ned == pytest.approx((1.0, 3.0, -5.0))  # 1 m ahead (east), 2 m up, from here
    assert body.yaw_rad == pytest.approx(0.3 + math.pi / 2)  # an offset from the heading
    offset = arducopter_local_target(_local(POSITION, mavlink.MAV_FRAME_LOCAL_OFFSET_NED), HERE)
    assert offset.p_ned == pytest.approx((2.0, 2.0, -5.0)) and offset.yaw_rad == pytest.approx(0.3)
    vel = arducopter_local_target(_local(DRONEKIT_VELOCITY, mavlink.MAV_FRAME_BODY_NED), HERE)
    assert vel.v_ned == pytest.approx((0.0, 0.5, 0.0))


@pytest.mark.parametrize(
    ("mask", "frame", "why"),
    [
        (DRONEKIT_VELOCITY & ~448, mavlink.MAV_FRAME_LOCAL_NED, "force"),  # force + acceleration
        (0b0000110000111000, mavlink.MAV_FRAME_LOCAL_NED, "position with acceleration"),
        (0b0000110111111111, mavlink.MAV_FRAME_LOCAL_NED, "no position"),
        (POSITION, mavlink.MAV_FRAME_GLOBAL, "not a local frame"),
    ],
)
def test_what_makes_arducopters_guided_stop(mask, frame, why):
    with pytest.raises(GuidedStopError, match=why):
        arducopter_local_target(_local(mask, frame), HERE)


def test_a_position_bit_set_ignores_the_whole_position_as_arducopter():
    sp = arducopter_local_target(_local(0b0000110111000001), HERE)  # x ignored, velocity used
    assert all(math.isnan(c) for c in sp.p_ned) and sp.v_ned == (0.5, 0.0, 0.0)
    with pytest.raises(GuidedStopError, match="beyond"):
        arducopter_local_target(_local(DRONEKIT_VELOCITY, v=(2000.0, 0.0, 0.0)), HERE)


def test_global_targets_in_each_firmwares_frames():
    sp = arducopter_global_target(_global(POSITION), HERE)
    assert sp.p_ned == pytest.approx((4.0, -1.0, -5.0), abs=0.02)
    assert sp.yaw_rad == pytest.approx(0.0)
    vel = arducopter_global_target(_global(DRONEKIT_VELOCITY), HERE)
    assert vel.v_ned == (0.0, 1.0, 0.0) and all(math.isnan(c) for c in vel.p_ned)
    with pytest.raises(GuidedStopError, match="terrain"):
        arducopter_global_target(_global(POSITION, mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT), HERE)
    px4 = px4_global_target(_global(POSITION & ~8), HERE)  # and vx: PX4 reads axis by axis
    assert px4.p_ned == pytest.approx((4.0, -1.0, -5.0), abs=0.02)
    assert px4.v_ned[0] == 0.0 and math.isnan(px4.v_ned[1])
    with pytest.raises(TargetRefusedError, match="invalid coordinate frame 0"):
        px4_global_target(_global(POSITION, mavlink.MAV_FRAME_GLOBAL), HERE)
    with pytest.raises(TargetRefusedError, match="force not supported"):
        px4_global_target(_global(DRONEKIT_VELOCITY & ~64), HERE)  # PX4: one axis is enough


def test_the_guided_waypoint_of_a_mission_item_in_both_encodings():
    lat, lon, _ = geodetic_from_ned((3.0, 4.0, 0.0), ORIGIN)
    rel = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
    item = mavlink.MAVLink_mission_item_message(1, 1, 0, rel, mavlink.MAV_CMD_NAV_WAYPOINT, 2, 0,
                                                0, 0, 0, 0, lat, lon, 2.0)  # fmt: skip
    assert mission_item_goto(item, HERE) == pytest.approx((3.0, 4.0, -2.0), abs=0.05)
    item_int = mavlink.MAVLink_mission_item_int_message(
        1, 1, 0, mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_CMD_NAV_WAYPOINT, 2, 0, 0, 0, 0, 0,
        round(lat * 1e7), round(lon * 1e7), ORIGIN[2] + 2.0)  # fmt: skip
    assert mission_item_goto(item_int, HERE) == pytest.approx((3.0, 4.0, -2.0), abs=0.05)
    bad = mavlink.MAVLink_mission_item_message(1, 1, 0, rel, mavlink.MAV_CMD_NAV_WAYPOINT, 2, 0,
                                               0, 0, 0, 0, 95.0, lon, 2.0)  # fmt: skip
    with pytest.raises(ValueError, match="out of range"):
        mission_item_goto(bad, HERE)


def test_condition_yaw_turns_as_arducopters_auto_yaw():
    assert condition_yaw_refusal(400.0, 0.0) is not None
    assert condition_yaw_refusal(90.0, 2.0) is not None and condition_yaw_refusal(90, 1) is None
    turn = FixedYaw.from_command(0.0, 90.0, 0.0, 1.0, relative=False)  # the slew limit
    assert turn.remaining_rad == pytest.approx(math.pi / 2)
    assert turn.rate_rad_s == pytest.approx(math.radians(60.0))
    ccw = FixedYaw.from_command(0.0, 90.0, 10.0, -1.0, relative=False)  # the long way round
    assert ccw.remaining_rad == pytest.approx(-1.5 * math.pi)
    rel = FixedYaw.from_command(1.0, 30.0, 10.0, -1.0, relative=True)
    assert rel.remaining_rad == pytest.approx(-math.radians(30.0))
    for _ in range(40):
        turn = turn.step(0.05)
    assert turn.yaw_rad == pytest.approx(math.pi / 2) and turn.remaining_rad == pytest.approx(0.0)


def test_speed_limit_moves_the_position_target_no_farther_than_speed_over_gain():
    sp = Setpoint((10.0, 0.0, -2.0))
    assert speed_limited(sp, (0.0, 0.0, -2.0), 0.5, 1.0).p_ned == pytest.approx((0.5, 0.0, -2.0))
    assert speed_limited(sp, (9.8, 0.0, -2.0), 0.5, 1.0) is sp  # within reach
    assert speed_limited(sp, (0.0, 0.0, -2.0), None, 1.0) is sp


def test_orbit_enters_at_one_metre_and_takes_the_commands_parameters():
    entered = Orbit.entered((0.0, 0.0, -3.0), 0.0)
    assert entered.radius_m == 1.0 and entered.velocity_m_s == 1.0
    o = entered.commanded(-2.0, 1.5, NAN, (2.0, NAN, NAN), 0.3)
    assert o.radius_m == 2.0 and o.velocity_m_s == -1.5 and o.center_ned == (2.0, 0.0, -3.0)
    fast = entered.commanded(2.0, 5.0, 1.0, (NAN, NAN, NAN), 0.3)
    assert fast.velocity_m_s == pytest.approx(2.0)  # v^2 < 2 m/s^2 * r
    with pytest.raises(ValueError, match=RADIUS_REFUSAL):
        entered.commanded(0.5, NAN, NAN, (NAN, NAN, NAN), 0.0)


def test_orbit_setpoints_approach_then_circle_clockwise_facing_the_centre():
    o = Orbit((0.0, 0.0, -3.0), radius_m=5.0, velocity_m_s=1.0)
    approach = o.setpoint((0.5, 0.0, -3.0))  # near the centre: fly out to the circle
    assert approach.p_ned == pytest.approx((5.0, 0.0, -3.0))
    assert abs(approach.yaw_rad) == pytest.approx(math.pi)
    on = o.setpoint((5.0, 0.0, -3.0))  # north of the centre: clockwise is east
    assert on.v_ned[:2] == pytest.approx((0.0, 1.0)) and math.isnan(on.p_ned[0])
    assert on.a_ned[:2] == pytest.approx((-0.2, 0.0)) and on.p_ned[2] == -3.0
    assert abs(on.yaw_rad) == pytest.approx(math.pi) and on.yaw_rate_rad_s == pytest.approx(0.2)
