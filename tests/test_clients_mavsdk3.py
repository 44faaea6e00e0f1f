"""MAVSDK-Python 3.x (the gRPC binding, ``tests/mavsdk3.py``) flies plant-sitl as PX4 with the
examples' own code (``tests/clients_mavsdk3/``): offboard position and velocity, a mission with
the return after it; each flow a test, each script run whole (its health loop and take-off:
``test_clients_mavsdk3_health.py``)."""

from __future__ import annotations

import math

import mavsdk3
import pytest

from tools.demo import plant_links
from tools.netutil import free_tcp_port

FLOW_S = 240.0  # a whole flow, with mavsdk_server's start, on a machine five times slower


@pytest.fixture
def px4_plant(spawn, ports):
    """plant-sitl as PX4 SITL, its ground-station link pushing to ``ports[1]``."""
    args = [arg for url in plant_links(ports) for arg in ("--mavlink", url)]
    return spawn("plant_sitl", args, "plant")


def test_offboard_position_and_velocity_examples(px4_plant, ports):
    seen = mavsdk3.run("offboard_position_velocity.py", [str(ports[1]), str(free_tcp_port())],
                       FLOW_S)  # fmt: skip
    assert "offboard_error" not in seen, seen
    assert seen["up"][2] == pytest.approx(-2.0, abs=0.1), seen
    assert seen["north"][0] == pytest.approx(2.0, abs=0.1), seen
    assert seen["yaw_deg"] == pytest.approx(90.0, abs=3.0), seen
    assert seen["speed_east_m_s"] == pytest.approx(1.0, abs=0.1), seen
    assert seen["still_m_s"] < 0.1, seen
    assert abs(seen["landed"][2]) < 0.1, seen


def test_mission_example_flies_the_square_and_returns(px4_plant, ports):
    seen = mavsdk3.run("mission.py", [str(ports[1]), str(free_tcp_port())], FLOW_S)
    assert seen["downloaded"] == 3, seen
    assert seen["progress"][-1] == [3, 3], seen
    assert seen["finished"], seen
    assert math.hypot(seen["landed_north_m"], seen["landed_east_m"]) < 0.5, seen
    assert abs(seen["landed_m"]) < 0.2, seen
    out = px4_plant.out_path.read_text()
    assert "Mode AUTO.MISSION" in out and "Mode AUTO.RTL" in out, out
