"""DroneKit (``dronekit2``, DroneKit's maintained fork) flies plant-sitl as ArduCopter the way
DroneKit's documentation writes it (``examples/simple_goto``, "Taking off"): ``connect``,
``while not vehicle.is_armable``, GUIDED, ``vehicle.armed = True`` and its wait, ``simple_takeoff``
and the altitude wait, then LAND. ``is_armable`` ends on EKF_STATUS_REPORT's predicted absolute
horizontal position and GPS_RAW_INT's fix; without a fix it never does, and arming is refused
with ArduCopter's "Arm: Need Position Estimate"; a battery below BATT_ARM_MAH is refused with
"Arm: Battery 1 below minimum arming capacity".

DroneKit's own loops poll once a second (``time.sleep(1)``, its docs' idiom); each here has a
deadline, so a vehicle that never becomes ready fails the test instead of hanging it.
"""

from __future__ import annotations

import time

from clientwait import STEP_S, until
from dronekit import VehicleMode, connect

from tools.demo import wait_for_text
from tools.netutil import START_UP_WAIT_S, free_tcp_port

NOT_READY_S = 8.0  # how long a wait that must not end is watched
TAKEOFF_ALT_M = 1.5


def _vehicle(spawn, *args: str):
    port = free_tcp_port()
    plant = spawn("plant_sitl", ["--autopilot", "ardupilot", *args,
                                 "--mavlink", f"tcpin:127.0.0.1:{port}"], "plant")  # fmt: skip
    wait_for_text(plant.out_path, "listening on", START_UP_WAIT_S, plant)
    vehicle = connect(f"tcp:127.0.0.1:{port}", wait_ready=True, timeout=STEP_S,
                      heartbeat_timeout=STEP_S)  # fmt: skip
    return plant, vehicle


def test_dronekit_is_armable_guided_arm_takeoff_land(spawn):
    plant, vehicle = _vehicle(spawn)
    try:
        until(lambda: vehicle.is_armable, "is_armable")
        vehicle.mode = VehicleMode("GUIDED")
        vehicle.armed = True
        until(lambda: vehicle.armed, "armed")
        vehicle.simple_takeoff(TAKEOFF_ALT_M)
        until(lambda: vehicle.location.global_relative_frame.alt >= TAKEOFF_ALT_M * 0.95,
               "the take-off altitude")  # fmt: skip
        figures = {
            "groundspeed": vehicle.groundspeed,
            "heading": vehicle.heading,
            "attitude": vehicle.attitude,
            "gps_fix": vehicle.gps_0.fix_type,
            "satellites": vehicle.gps_0.satellites_visible,
            "ekf_ok": vehicle.ekf_ok,
        }
        vehicle.mode = VehicleMode("LAND")
        until(lambda: not vehicle.armed, "the disarm after landing")
    finally:
        vehicle.close()
    assert figures["groundspeed"] is not None and figures["groundspeed"] < 0.5, figures
    assert figures["heading"] is not None and 0 <= figures["heading"] < 360, figures
    assert abs(figures["attitude"].roll) < 0.1 and abs(figures["attitude"].pitch) < 0.1
    assert figures["gps_fix"] == 3 and figures["satellites"] >= 8, figures
    assert figures["ekf_ok"], figures
    out = plant.out_path.read_text()
    assert "Mode GUIDED" in out and "Mode LAND" in out and "Disarmed: landed" in out, out


def _refused(vehicle, expected: str) -> tuple[bool, list[str]]:
    """Watch is_armable for NOT_READY_S, then GUIDED and try to arm; the texts seen."""
    texts: list[str] = []
    vehicle.add_message_listener("STATUSTEXT", lambda _v, _n, m: texts.append(m.text))
    deadline = time.monotonic() + NOT_READY_S
    ever_armable = False
    while time.monotonic() < deadline:
        ever_armable |= vehicle.is_armable
        time.sleep(0.2)
    vehicle.mode = VehicleMode("GUIDED")
    until(lambda: vehicle.mode.name == "GUIDED", "GUIDED")
    vehicle.armed = True
    until(lambda: expected in texts, f"the refusal {expected!r}")
    return ever_armable, texts


def test_dronekit_without_a_fix_is_never_armable_and_arming_is_refused(spawn):
    plant, vehicle = _vehicle(spawn, "--gps-fix", "none")
    try:
        ever_armable, texts = _refused(vehicle, "Arm: Need Position Estimate")
        # ArduCopter's own report, from its 1 Hz check once GUIDED needs a position
        until(lambda: "PreArm: Need Position Estimate" in texts, "the PreArm report")
        armed = vehicle.armed
        fix = vehicle.gps_0.fix_type
    finally:
        vehicle.close()
    assert not ever_armable
    assert not armed and fix == 1, (armed, fix)
    assert "Armed" not in plant.out_path.read_text()


def test_dronekit_battery_below_arming_capacity_is_refused(spawn):
    plant, vehicle = _vehicle(spawn, "--battery-charge", "0.2")
    try:
        vehicle.parameters["BATT_ARM_MAH"] = 300
        until(lambda: vehicle.parameters["BATT_ARM_MAH"] == 300, "BATT_ARM_MAH written")
        _, texts = _refused(vehicle, "Arm: Battery 1 below minimum arming capacity")
        until(lambda: "PreArm: Battery 1 below minimum arming capacity" in texts, "PreArm")
        armed = vehicle.armed
    finally:
        vehicle.close()
    assert not armed
    assert "Armed" not in plant.out_path.read_text()
