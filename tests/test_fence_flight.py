"""The geofence in flight, in process: a vehicle server with its fence list filled, flown by
the messages a client sends (``VehicleServer.handle``), on simulated time (bounded, no
sleeps), per breach action and per flavour. What it says comes from the server's log, which
carries every STATUSTEXT."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_sitl.dynamics import Perturbations, Quadrotor
from plant_sitl.mission_store import FENCE
from plant_sitl.sensors import SensorModel, SensorNoise
from plant_sitl.server import ServerConfig, VehicleServer
from plant_sitl.streams import geodetic_from_ned
from plant_sitl.true_vehicle import load_vehicle_model
from quadlink import arducopter as ac
from quadlink import px4
from quadlink.mav import mavlink
from tests.test_geofence import SQUARE, circle, polygon
from tools.netutil import free_udp_ports

POSITION_ONLY = 0b0000_1101_1111_1000  # SET_POSITION_TARGET_LOCAL_NED: position, no yaw


@pytest.fixture
def make_server():
    """Vehicle servers with one loopback link each, closed at the end."""
    made = []

    def make(autopilot="px4", px4_version=None):
        vehicle = load_vehicle_model()
        port = free_udp_ports(1)[0]
        config = ServerConfig(links=(f"udpin:127.0.0.1:{port}",), autopilot=autopilot,
                              px4_version=px4_version)  # fmt: skip
        quad = Quadrotor(vehicle, Perturbations(), physics_hz=config.physics_hz)
        texts: list[str] = []
        server = VehicleServer(quad, SensorModel(SensorNoise(), 0), vehicle, config,
                               log=texts.append)  # fmt: skip
        made.append(server)
        return server, texts

    yield make
    for server in made:
        server.close()


def fly_until(server, done, max_s: float) -> bool:
    """Tick the simulated clock until ``done()`` or ``max_s`` simulated seconds passed."""
    end_us = server.now_us + round(max_s * 1e6)
    while server.now_us < end_us:
        server.tick()
        if done():
            return True
    return False


def command(server, cmd, *params):
    """A COMMAND_LONG to the vehicle, as a client sends it."""
    p = [*params, *([0.0] * (7 - len(params)))]
    msg = mavlink.MAVLink_command_long_message(1, 1, cmd, 0, *p)
    server.handle(server.links[0], msg)


def param_set(server, name: str, value: float):
    """PARAM_SET by name (the value as the flavour's encoding carries it)."""
    index = server.params._index[name]
    kind = server.params.params[index].kind
    field = float(value)
    if kind == mavlink.MAV_PARAM_TYPE_INT32 and not server.ardupilot:
        field = float(np.frombuffer(np.int32(value).tobytes(), np.float32)[0])
    msg = mavlink.MAVLink_param_set_message(1, 1, name.encode(), field, kind)
    server.handle(server.links[0], msg)
    assert server.params.params[index].get() == value


def north_m(server) -> float:
    return float(server.sensor_sample().p_ned[0])


def px4_take_off(server, texts, until_loiter=True):
    param_set(server, "MIS_TAKEOFF_ALT", 1.5)
    command(server, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert server.commander.armed, texts
    alt_amsl = server.config.home[2] + 1.5
    command(server, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, alt_amsl)
    loiter = (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)
    if until_loiter:
        assert fly_until(server, lambda: server.commander.mode == loiter, 15.0), texts


def px4_go_north(server, metres: float):
    lat, lon, alt = geodetic_from_ned((metres, 0.0, -1.5), server.config.home)
    command(server, mavlink.MAV_CMD_DO_REPOSITION, -1, 1, 0, math.nan, lat, lon, alt)


def test_px4_returns_home_on_leaving_the_uploaded_polygon(make_server):
    server, texts = make_server()
    server.missions.replace(FENCE, tuple(polygon(SQUARE)))  # 10 m square about home
    param_set(server, "GF_ACTION", 3)
    param_set(server, "RTL_RETURN_ALT", 1.5)  # home at the height it flies: a short flight
    px4_take_off(server, texts)
    px4_go_north(server, 12.0)
    assert fly_until(server, lambda: server.commander.mode == server.commander.RTL, 15.0), texts
    assert 4.5 < north_m(server) < 7.0
    assert "Geofence violation: approaching or outside geofence" in texts
    assert "Mode AUTO.RTL: geofence breached" in texts
    assert fly_until(server, lambda: abs(north_m(server)) < 1.0, 20.0), texts  # home again
    assert "Failsafe activated" not in texts  # 1.13 has no failsafe framework


def test_px4_1_14_holds_at_the_maximum_distance_and_says_failsafe_activated(make_server):
    server, texts = make_server(px4_version=(1, 14))
    param_set(server, "GF_MAX_HOR_DIST", 3.0)  # GF_ACTION's default: hold
    px4_take_off(server, texts)
    px4_go_north(server, 10.0)
    breach = "Geofence violation: exceeding maximum distance to Home"
    assert fly_until(server, lambda: breach in texts, 15.0), texts
    assert texts[texts.index(breach) + 1] == "Failsafe activated"
    fly_until(server, lambda: False, 4.0)  # it stops and holds, in AUTO.LOITER
    assert server.commander.mode == (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)
    assert 3.0 < north_m(server) < 5.0
    assert float(np.linalg.norm(server.sensor_sample().v_ned)) < 0.3


def test_px4_lands_where_the_altitude_limit_is_breached(make_server):
    server, texts = make_server()
    param_set(server, "GF_MAX_VER_DIST", 1.0)
    param_set(server, "GF_ACTION", 5)
    px4_take_off(server, texts, until_loiter=False)  # climbs through the limit
    assert fly_until(server, lambda: not server.commander.armed, 20.0), texts
    assert "Geofence violation: exceeding maximum altitude above Home" in texts
    assert "Mode AUTO.LAND: geofence breached" in texts


def test_px4_refuses_to_arm_outside_the_fence(make_server):
    server, texts = make_server()
    off_home = [(5.0, 5.0), (5.0, 9.0), (9.0, 9.0), (9.0, 5.0)]
    server.missions.replace(FENCE, (*polygon(off_home), *polygon(SQUARE, inclusion=False)))
    server.tick()
    assert texts.count("Geofence invalid, doesn't contain Home position") == 2  # both dropped
    assert not server.geofence.fence.zones
    server.missions.replace(FENCE, tuple(polygon(SQUARE)))
    param_set(server, "GF_MAX_HOR_DIST", 2.0)
    server.flight.navigator.set_home(np.array([3.0, 0.0, 0.0]))  # home moved off the vehicle
    server.tick()
    command(server, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert not server.commander.armed
    assert texts[-1] == "Geofence violation: exceeding maximum distance to Home"


def ardupilot_take_off(server, texts, fence_params):
    for name, value in fence_params.items():
        param_set(server, name, value)
    command(server, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            ac.GUIDED)  # fmt: skip
    command(server, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert server.commander.armed, texts
    command(server, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.5)
    hold = (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)  # the take-off done: GUIDED holds
    assert fly_until(server, lambda: server.flight.navigator.mode == hold, 15.0), texts


def ardupilot_go_north(server, metres: float):
    msg = mavlink.MAVLink_set_position_target_local_ned_message(
        0,
        1,
        1,
        mavlink.MAV_FRAME_LOCAL_NED,
        POSITION_ONLY,
        metres,
        0.0,
        -1.5,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    server.handle(server.links[0], msg)


def test_arducopter_circle_fence_returns_home_with_rtl_or_land(make_server):
    server, texts = make_server("ardupilot")
    ardupilot_take_off(server, texts, {"FENCE_ENABLE": 1, "FENCE_RADIUS": 4.0,
                                       "FENCE_MARGIN": 1.0})  # fmt: skip
    ardupilot_go_north(server, 10.0)
    assert fly_until(server, lambda: server.commander.mode == ac.RTL, 15.0), texts
    assert 3.5 < north_m(server) < 6.0
    assert "Circle fence breached" in texts
    assert fly_until(server, lambda: "Fence breach cleared" in texts, 20.0), texts
    assert server.commander.mode == ac.RTL and north_m(server) < 4.0  # on its way home


def test_arducopter_brakes_in_an_uploaded_polygon_with_brake_or_land(make_server):
    server, texts = make_server("ardupilot")
    server.missions.replace(FENCE, tuple(polygon(SQUARE)))
    server.tick()  # the fence loads at the next tick, as every upload is followed by some
    ardupilot_take_off(server, texts, {"FENCE_ENABLE": 1, "FENCE_TYPE": 4, "FENCE_ACTION": 4})
    ardupilot_go_north(server, 12.0)
    assert fly_until(server, lambda: server.commander.mode == ac.BRAKE, 15.0), texts
    assert "Polygon fence breached" in texts
    fly_until(server, lambda: False, 4.0)
    assert server.commander.mode == ac.BRAKE and 5.0 < north_m(server) < 7.5
    assert float(np.linalg.norm(server.sensor_sample().v_ned)) < 0.3


def test_arducopter_pre_arm_check_and_do_fence_enable(make_server):
    server, texts = make_server("ardupilot")
    off_home = [(5.0, 5.0), (5.0, 9.0), (9.0, 9.0), (9.0, 5.0)]
    server.missions.replace(FENCE, (*polygon(off_home), circle((0.0, 0.0), 30.0)))
    server.tick()
    command(server, mavlink.MAV_CMD_DO_FENCE_ENABLE, 1)
    assert server.geofence.settings.enable == 1
    command(server, mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            ac.GUIDED)  # fmt: skip
    command(server, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert not server.commander.armed
    assert texts[-1] == "PreArm: Vehicle breaching Polygon fence"
    command(server, mavlink.MAV_CMD_DO_FENCE_ENABLE, 0)
    command(server, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert server.commander.armed
