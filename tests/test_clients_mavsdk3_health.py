"""MAVSDK-Python 3.x (the gRPC binding, ``tests/mavsdk3.py``) against plant-sitl as PX4: its
examples' first loop, ``async for health in drone.telemetry.health(): if
health.is_global_position_ok and health.is_home_position_ok: break``, ends and its
takeoff_and_land example flies; without a GPS fix the loop does not end and arming is refused."""

from __future__ import annotations

import pytest
from mavsdk3 import run

from tools.demo import plant_links
from tools.netutil import free_tcp_port

STEP_S = 60.0  # a loaded machine five times slower has room


def _plant(spawn, ports, *args: str):
    links = [arg for url in plant_links(ports) for arg in ("--mavlink", url)]
    return spawn("plant_sitl", [*links, *args], "plant")


def test_mavsdk3_takeoff_and_land_passes_its_health_loop(spawn, ports):
    plant = _plant(spawn, ports)
    seen = run("takeoff_and_land.py", [str(ports[1]), str(free_tcp_port())], 5 * STEP_S)
    assert seen["top_m"] > 1.8, seen
    assert abs(seen["landed_m"]) < 0.1, seen
    assert "Disarmed: landed" in plant.out_path.read_text()


def test_mavsdk3_health_loop_does_not_end_without_a_fix(spawn, ports):
    plant = _plant(spawn, ports, "--gps-fix", "none")
    seen = run("health_wait.py", [str(ports[1]), str(free_tcp_port()), "8"], 3 * STEP_S)
    assert not seen["ended"], seen
    assert not seen["global_ok"] and not seen["home_ok"] and not seen["armable"], seen
    assert seen["arm_error"] is not None, seen
    out = plant.out_path.read_text()
    assert "Arming denied: Resolve system health failures first" in out, out
    assert "Armed" not in out, out


@pytest.mark.parametrize("charge", ["0.06"])
def test_mavsdk3_arming_refused_with_a_critical_battery(spawn, ports, charge):
    plant = _plant(spawn, ports, "--battery-charge", charge)
    seen = run("health_wait.py", [str(ports[1]), str(free_tcp_port()), "5"], 3 * STEP_S)
    assert seen["ended"], "the position is fine: only the battery fails"
    assert not seen["armable"] and seen["arm_error"] is not None, seen
    assert "Low battery level" in plant.out_path.read_text()
