"""MAVSDK-Python 3.x (the gRPC binding, ``tests/mavsdk3.py``) flies plant-sitl's PX4 flavour
with its own examples: do_orbit, then set_current_speed and goto_location, and the return, a
script in ``tests/clients_mavsdk3`` run as a process of its own. (Offboard body velocity and
attitude are MAVSDK 4's, ``tests/test_clients_mavsdk_guided.py``.)"""

from __future__ import annotations

import mavsdk3
import pytest

from tools.demo import plant_links
from tools.netutil import free_tcp_port

FLIGHT_S = 360.0  # a flight of the examples, on a machine five times slower and loaded


def _fly(spawn, ports, script: str) -> tuple[dict, str]:
    plant = spawn("plant_sitl", [arg for url in plant_links(ports) for arg in ("--mavlink", url)],
                  "plant")  # fmt: skip
    seen = mavsdk3.run(script, [str(ports[1]), str(free_tcp_port())], FLIGHT_S)
    return seen, plant.out_path.read_text()


def test_mavsdk3_orbit_and_goto_examples(spawn, ports):
    seen, out = _fly(spawn, ports, "orbit_goto.py")
    low, high = seen["orbit_radius_m"]
    assert low > 2.6 and high < 3.4, seen
    assert -135.0 < seen["orbit_angle_deg"] < -90.0, seen  # from the south point, clockwise
    assert seen["goto_fastest_m_s"] < 0.65 and seen["goto_east_m"] == pytest.approx(2.0, abs=0.2)
    assert "Mode ORBIT" in out and "Mode AUTO.RTL" in out and "Disarmed: landed" in out
    assert "denied" not in out, out
