"""The vehicle's reading of commands and OFFBOARD setpoints, and its navigator (pure parts):
MAVLink's NaN for "unused", COMMAND_INT's scaling, PX4's type masks and frames, and the
take-off and return programs flown on the real plant dynamics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_sitl.autopilot import BuiltinAutopilot
from plant_sitl.command_params import INT32_MAX, from_command_int, from_command_long, invalid_reason
from plant_sitl.dynamics import Perturbations, Quadrotor
from plant_sitl.navigator import LAND, LOITER, RTL, TAKEOFF, Navigator
from plant_sitl.setpoints import (
    ATTITUDE_IGNORE,
    THRUST_IGNORE,
    ardupilot_attitude_target,
    px4_attitude_target,
    setpoint_from_position_target,
)
from plant_sitl.true_vehicle import load_vehicle_model
from quadlink.mav import mavlink

NAN = math.nan
POSITION_ONLY = 2552  # MAVSDK's set_position_ned: position and yaw used
VELOCITY_ONLY = 1 | 2 | 4 | 64 | 128 | 256 | 1024  # velocity and yaw rate used


def _long(cmd, *params):
    p = list(params) + [NAN] * (7 - len(params))
    return mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p)


def test_nan_is_unused_where_allowed_and_refused_where_required():
    arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    assert invalid_reason(from_command_long(_long(arm, 1.0))) is None
    assert invalid_reason(from_command_long(_long(arm))) == "param1 is required"
    assert invalid_reason(from_command_long(_long(arm, 1.0, math.inf))) == "param2 is infinite"
    takeoff = from_command_long(_long(mavlink.MAV_CMD_NAV_TAKEOFF))
    assert invalid_reason(takeoff) is None and not takeoff.given(7)
    assert takeoff.param(7, 2.5) == 2.5
    interval = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    assert invalid_reason(from_command_long(_long(interval, 30))) == "param2 is required"


@pytest.mark.parametrize(
    ("command", "required"),
    [
        (mavlink.MAV_CMD_REQUEST_MESSAGE, 1),  # the message id: nothing to send without it
        (mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 1),
        (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 1),
        (mavlink.MAV_CMD_DO_SET_MODE, 1),
    ],
)
def test_a_command_without_its_subject_is_refused(command, required):
    """NaN where the command names what it acts on is refused, never read as message id 0 or
    mode 0."""
    given = [7.0] * 7
    assert invalid_reason(from_command_long(_long(command, *given))) is None
    given[required - 1] = NAN
    reason = invalid_reason(from_command_long(_long(command, *given)))
    assert reason == f"param{required} is required"


def test_command_int_scales_x_y_by_frame_and_int32_max_is_unused():
    msg = mavlink.MAVLink_command_int_message(
        1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0,
        NAN, NAN, NAN, NAN, 473977420, INT32_MAX, 12.5,
    )  # fmt: skip
    cmd = from_command_int(msg)
    assert cmd.params[4] == pytest.approx(47.397742) and math.isnan(cmd.params[5])
    assert cmd.params[6] == 12.5 and cmd.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    local = mavlink.MAVLink_command_int_message(
        1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0, 0, 0, 0, 0, 0, 0, 12_500, -20_000, 0
    )
    assert from_command_int(local).params[4:6] == pytest.approx((1.25, -2.0))


def _position_target(mask, frame=mavlink.MAV_FRAME_LOCAL_NED, xyz=(1, 2, -3), v=(0.5, 0, 0)):
    return mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, *xyz, *v, 0.1, 0.2, 0.3, 0.7, 0.4
    )


def test_position_target_uses_exactly_what_the_type_mask_says():
    sp = setpoint_from_position_target(_position_target(POSITION_ONLY), yaw_now_rad=0.0)
    assert sp.p_ned == (1, 2, -3) and all(math.isnan(c) for c in (*sp.v_ned, *sp.a_ned))
    assert sp.yaw_rad == pytest.approx(0.7) and sp.yaw_rate_rad_s == 0.0
    sp = setpoint_from_position_target(_position_target(VELOCITY_ONLY), yaw_now_rad=0.0)
    assert all(math.isnan(c) for c in sp.p_ned) and sp.v_ned == (0.5, 0, 0)
    assert math.isnan(sp.yaw_rad) and sp.yaw_rate_rad_s == pytest.approx(0.4)


def test_body_frame_velocity_turns_with_the_heading():
    msg = _position_target(VELOCITY_ONLY, mavlink.MAV_FRAME_BODY_NED)
    sp = setpoint_from_position_target(msg, yaw_now_rad=math.pi / 2)
    assert sp.v_ned == pytest.approx((0.0, 0.5, 0.0))


@pytest.mark.parametrize(
    ("mask", "frame", "xyz", "message"),
    [
        (POSITION_ONLY, mavlink.MAV_FRAME_LOCAL_NED, (NAN, 0, 0), "position x is nan"),
        (511, mavlink.MAV_FRAME_LOCAL_NED, (0, 0, 0), "no position, velocity"),
        (POSITION_ONLY & ~64 | 512, mavlink.MAV_FRAME_LOCAL_NED, (0, 0, 0), "force not supp"),
        (POSITION_ONLY, mavlink.MAV_FRAME_BODY_NED, (0, 0, 0), "velocity and acceleration"),
        (POSITION_ONLY, mavlink.MAV_FRAME_GLOBAL, (0, 0, 0), "frame 0 not supported"),
    ],
)
def test_bad_position_targets_say_why(mask, frame, xyz, message):
    with pytest.raises(ValueError, match=message):
        setpoint_from_position_target(_position_target(mask, frame, xyz), 0.0)


def _attitude_target(mask, q=(1.0, 0.0, 0.0, 0.0), rates=(0.1, 0.2, 0.3), thrust=0.5):
    return mavlink.MAVLink_set_attitude_target_message(0, 1, 1, mask, q, *rates, thrust)


def test_px4_publishes_an_attitude_and_a_rate_setpoint_side_by_side():
    """``handle_message_set_attitude_target`` (1.13 to 1.16): two independent branches; the
    rates count only with the roll AND pitch bits clear; the attitude branch takes the yaw rate
    as its heading feed-forward and no roll or pitch rate."""
    attitude, rates = px4_attitude_target(_attitude_target(0))
    assert attitude.q == pytest.approx((0.0, 0.0, 0.0, 1.0)) and attitude.yaw_rate_rad_s == 0.3
    assert attitude.w_body_rad_s == (0, 0, 0) and attitude.thrust == 0.5
    assert rates.q is None and rates.w_body_rad_s == pytest.approx((0.1, 0.2, 0.3))
    attitude, rates = px4_attitude_target(_attitude_target(0b011))  # roll, pitch ignored
    assert rates is None and attitude.yaw_rate_rad_s == 0.3
    attitude, rates = px4_attitude_target(_attitude_target(0b100))  # yaw ignored: still rates
    assert attitude.yaw_rate_rad_s == 0.0 and math.isnan(rates.w_body_rad_s[2])
    attitude, rates = px4_attitude_target(_attitude_target(ATTITUDE_IGNORE, q=(0, 0, 0, 0)))
    assert attitude is None and rates.w_body_rad_s == pytest.approx((0.1, 0.2, 0.3))
    half = px4_attitude_target(_attitude_target(0b111, q=(0.5, 0.0, 0.0, 0.0)))[0]
    assert half.q == pytest.approx((0.0, 0.0, 0.0, 1.0))  # PX4 normalises q_d
    assert px4_attitude_target(_attitude_target(0b111, thrust=1.5))[0].thrust == 1.0
    assert px4_attitude_target(_attitude_target(0b111 | THRUST_IGNORE))[0].thrust == 0.0
    for bad, message in (
        (_attitude_target(ATTITUDE_IGNORE | 0b011), "neither the attitude nor the roll and"),
        (_attitude_target(0, q=(0, 0, 0, 0)), "not finite and non-zero"),
        (_attitude_target(0, thrust=NAN), "thrust nan is not finite"),
    ):
        with pytest.raises(ValueError, match=message):
            px4_attitude_target(bad)


def test_arducopter_takes_all_three_rates_as_feed_forward_or_stops():
    """``GCS_MAVLink_Copter.cpp``: the rates all used or all ignored; the quaternion within
    1e-3 of unit length squared; thrust used. Anything else: GUIDED stops (ValueError)."""
    sp = ardupilot_attitude_target(_attitude_target(0))
    assert sp.q == pytest.approx((0.0, 0.0, 0.0, 1.0)) and sp.w_body_rad_s == (0.1, 0.2, 0.3)
    assert ardupilot_attitude_target(_attitude_target(0b111)).w_body_rad_s == (0, 0, 0)
    rates = ardupilot_attitude_target(_attitude_target(ATTITUDE_IGNORE, q=(0, 0, 0, 0)))
    assert rates.q is None and rates.w_body_rad_s == (0.1, 0.2, 0.3)
    assert ardupilot_attitude_target(_attitude_target(0, q=(1.0004, 0, 0, 0))).q is not None
    for bad, message in (
        (_attitude_target(THRUST_IGNORE), "thrust ignored"),
        (_attitude_target(0, q=(1.001, 0, 0, 0)), "not of unit length"),
        (_attitude_target(0b011), "some body rates ignored"),
        (_attitude_target(0, thrust=NAN), "not finite"),
    ):
        with pytest.raises(ValueError, match=message):
            ardupilot_attitude_target(bad)


def _fly_navigator(nav: Navigator, seconds: float, start=(0.0, 0.0, 0.0)):
    """The navigator's setpoints flown by the built-in loops on the real plant dynamics; mode
    changes the navigator asks for are carried out. Returns the positions and modes."""
    vehicle = load_vehicle_model()
    quad = Quadrotor(vehicle, Perturbations(), 1000.0, start, 0.0)
    ap = BuiltinAutopilot(vehicle.mass_kg, vehicle.inertia_kg_m2, vehicle.thrust_max_n,
                          vehicle.torque_max_nm)  # fmt: skip
    ap.hold_heading(0.0)
    log = []
    for _ in range(round(seconds * 1000)):
        tr = quad.truth()
        sp, next_mode = nav.setpoint(tr.p_ned)
        if next_mode is not None:
            nav.engage(next_mode, tr.p_ned)
        thrust, torque = ap.track(sp, tr.p_ned, tr.v_ned, tr.q, tr.w_body, 0.001)
        quad.set_command(thrust, torque)
        quad.advance(0.001)
        log.append((tr.p_ned.copy(), nav.mode))
    return log


def test_takeoff_climbs_to_its_altitude_then_loiters():
    nav = Navigator()
    nav.engage(TAKEOFF, np.zeros(3), takeoff_alt_m=1.5)
    log = _fly_navigator(nav, 6.0)
    p_end, mode = log[-1]
    assert mode == LOITER
    assert p_end == pytest.approx([0.0, 0.0, -1.5], abs=0.1)
    climb = np.diff([p[2] for p, _ in log]) * 1000
    assert -min(climb) <= nav.settings.takeoff_speed_m_s + 0.15  # the take-off speed holds


def test_return_climbs_flies_home_and_lands():
    nav = Navigator()
    nav.set_home(np.zeros(3))
    nav.settings = type(nav.settings)(rtl_return_alt_m=2.0)
    start = (3.0, -2.0, -1.0)
    nav.engage(RTL, np.array(start))
    log = _fly_navigator(nav, 14.0, start)
    modes = [m for _, m in log]
    assert modes[0] == RTL and modes[-1] == LAND
    at_land = log[modes.index(LAND)][0]
    assert math.hypot(at_land[0], at_land[1]) <= 0.35 and at_land[2] == pytest.approx(-2, abs=0.15)
    assert min(p[2] for p, _ in log) >= -2.2  # no higher than the return altitude
    assert log[-1][0][2] > at_land[2] + 1.0  # descending


def test_geodetic_and_local_positions_convert_both_ways_about_the_home():
    from plant_sitl.streams import geodetic_from_ned, ned_from_geodetic

    home = (35.6586, 139.7454, 40.0)
    for p in ((0.0, 0.0, 0.0), (12.5, -3.0, -2.0), (-100.0, 250.0, -30.0)):
        lat, lon, alt = geodetic_from_ned(p, home)
        assert ned_from_geodetic(lat, lon, alt, home) == pytest.approx(p, abs=1e-6)
    lat, lon, alt = geodetic_from_ned((111.0, 0.0, -5.0), home)
    assert lat - home[0] == pytest.approx(111.0 / 6_378_137.0 * 180 / math.pi)
    assert alt == pytest.approx(45.0)
