"""DroneKit (the ``dronekit2`` package, DroneKit-Python's maintained fork) flies plant-sitl as
ArduCopter the way its documentation's guided-mode examples fly ArduCopter SITL: the wait on
``vehicle.is_armable``, GUIDED, ``vehicle.armed = True`` and a wait, ``simple_takeoff`` and the
altitude wait, then each flow of the guide "Guiding and controlling copter": ``simple_goto``
with the wait on the distance left, ``vehicle.groundspeed`` (DO_CHANGE_SPEED), ``condition_yaw``
(CONDITION_YAW), ``send_ned_velocity`` (SET_POSITION_TARGET_LOCAL_NED with the FORCE bit set,
sent at 1 Hz as the docs send it), ``send_global_velocity`` (SET_POSITION_TARGET_GLOBAL_INT),
the ``set_attitude`` example (SET_ATTITUDE_TARGET, thrust 0.5: hold the altitude), then LAND.
Each function below is the docs' own, with the docs' masks."""

from __future__ import annotations

import math
import time

import pytest
from clientwait import STEP_S, until
from dronekit import LocationGlobalRelative, VehicleMode, connect
from pymavlink import mavutil

from tools.demo import wait_for_text
from tools.netutil import START_UP_WAIT_S, free_tcp_port

TAKEOFF_ALT_M = 2.0


@pytest.fixture
def vehicle(spawn):
    """plant-sitl as ArduCopter on a TCP port (ArduPilot SITL's SERIAL0), DroneKit connected
    to it with ``wait_ready=True``; closed at the end."""
    port = free_tcp_port()
    plant = spawn("plant_sitl", ["--autopilot", "ardupilot", "--mavlink",
                                 f"tcpin:127.0.0.1:{port}"], "plant")  # fmt: skip
    wait_for_text(plant.out_path, "listening on", START_UP_WAIT_S, plant)
    v = connect(f"tcp:127.0.0.1:{port}", wait_ready=True, timeout=STEP_S)
    v.acks = []
    v.mission_acks = []
    v.add_message_listener("COMMAND_ACK", lambda _v, _name, m: v.acks.append(m))
    v.add_message_listener("MISSION_ACK", lambda _v, _name, m: v.mission_acks.append(m))
    v.plant_out = plant.out_path
    try:
        yield v
    finally:
        v.close()


def arm_and_takeoff(vehicle, target_alt_m: float) -> None:
    """The docs' ``arm_and_takeoff``."""
    until(lambda: vehicle.is_armable, "is_armable")
    vehicle.mode = VehicleMode("GUIDED")
    until(lambda: vehicle.mode.name == "GUIDED", "GUIDED")
    vehicle.armed = True
    until(lambda: vehicle.armed, "armed")
    vehicle.simple_takeoff(target_alt_m)
    until(lambda: vehicle.location.global_relative_frame.alt >= target_alt_m * 0.95,
           "the take-off altitude")  # fmt: skip


def land(vehicle) -> None:
    vehicle.mode = VehicleMode("LAND")
    until(lambda: not vehicle.armed, "the disarm after landing")


def get_location_metres(original, d_north: float, d_east: float) -> LocationGlobalRelative:
    """The docs' helper: a location ``d_north``/``d_east`` metres from ``original``."""
    earth_radius = 6378137.0
    d_lat = d_north / earth_radius
    d_lon = d_east / (earth_radius * math.cos(math.pi * original.lat / 180))
    return LocationGlobalRelative(original.lat + d_lat * 180 / math.pi,
                                  original.lon + d_lon * 180 / math.pi, original.alt)  # fmt: skip


def get_distance_metres(a, b) -> float:
    """The docs' helper: the ground distance between two locations (approximate)."""
    d_lat = b.lat - a.lat
    d_lon = b.lon - a.lon
    return math.sqrt(d_lat * d_lat + d_lon * d_lon) * 1.113195e5


def goto(vehicle, d_north: float, d_east: float) -> float:
    """The docs' ``goto`` with ``simple_goto``: wait until within 1 % of the distance (5 cm at
    least here); returns the largest ground speed seen on the way."""
    current = vehicle.location.global_relative_frame
    target = get_location_metres(current, d_north, d_east)
    target_distance = get_distance_metres(current, target)
    vehicle.simple_goto(target)
    fastest = 0.0
    deadline = time.monotonic() + STEP_S
    while vehicle.mode.name == "GUIDED":
        remaining = get_distance_metres(vehicle.location.global_relative_frame, target)
        fastest = max(fastest, vehicle.groundspeed or 0.0)
        if remaining <= max(target_distance * 0.01, 0.05):
            return fastest
        if time.monotonic() > deadline:
            pytest.fail(f"the goto never arrived: {remaining:.2f} m left")
        time.sleep(0.1)
    pytest.fail(f"GUIDED left during the goto: {vehicle.mode.name}")


def condition_yaw(vehicle, heading: float, relative: bool = False) -> None:
    """The docs' ``condition_yaw``: MAV_CMD_CONDITION_YAW, clockwise, the default rate."""
    is_relative = 1 if relative else 0
    msg = vehicle.message_factory.command_long_encode(
        0, 0,  # target system, target component
        mavutil.mavlink.MAV_CMD_CONDITION_YAW,  # command
        0,  # confirmation
        heading,  # param 1, yaw in degrees
        0,  # param 2, yaw speed deg/s
        1,  # param 3, direction -1 ccw, 1 cw
        is_relative,  # param 4, relative offset 1, absolute angle 0
        0, 0, 0,  # param 5 ~ 7 not used
    )  # fmt: skip
    vehicle.send_mavlink(msg)


def send_ned_velocity(vehicle, velocity_x: float, velocity_y: float, velocity_z: float,
                      duration: int) -> None:  # fmt: skip
    """The docs' ``send_ned_velocity``: SET_POSITION_TARGET_LOCAL_NED, velocity only (mask
    0b0000111111000111: position, acceleration, force, yaw and yaw rate bits set), at 1 Hz."""
    msg = vehicle.message_factory.set_position_target_local_ned_encode(
        0,  # time_boot_ms (not used)
        0, 0,  # target system, target component
        mavutil.mavlink.MAV_FRAME_LOCAL_NED,  # frame
        0b0000111111000111,  # type_mask (only speeds enabled)
        0, 0, 0,  # x, y, z positions (not used)
        velocity_x, velocity_y, velocity_z,  # x, y, z velocity in m/s
        0, 0, 0,  # x, y, z acceleration (not supported yet, ignored in GCS_Mavlink)
        0, 0,  # yaw, yaw_rate (not supported yet, ignored in GCS_Mavlink)
    )  # fmt: skip
    for _ in range(duration):
        vehicle.send_mavlink(msg)
        time.sleep(1)  # the docs' rate: the flow, not a wait on anything


def send_global_velocity(vehicle, velocity_x: float, velocity_y: float, velocity_z: float,
                         duration: int) -> None:  # fmt: skip
    """The docs' ``send_global_velocity``: SET_POSITION_TARGET_GLOBAL_INT, velocity only."""
    msg = vehicle.message_factory.set_position_target_global_int_encode(
        0,  # time_boot_ms (not used)
        0, 0,  # target system, target component
        mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,  # frame
        0b0000111111000111,  # type_mask (only speeds enabled)
        0,  # lat_int - X Position in WGS84 frame in 1e7 * meters
        0,  # lon_int - Y Position in WGS84 frame in 1e7 * meters
        0,  # alt - Altitude in meters in AMSL altitude (not WGS84 if absolute or relative)
        velocity_x, velocity_y, velocity_z,  # X, Y, Z velocity in NED frame in m/s
        0, 0, 0,  # afx, afy, afz acceleration (not supported yet, ignored in GCS_Mavlink)
        0, 0,  # yaw, yaw_rate (not supported yet, ignored in GCS_Mavlink)
    )  # fmt: skip
    for _ in range(duration):
        vehicle.send_mavlink(msg)
        time.sleep(1)


def to_quaternion(roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0) -> list[float]:
    """The docs' ``to_quaternion``: Euler angles in degrees to [w, x, y, z]."""
    t0 = math.cos(math.radians(yaw * 0.5))
    t1 = math.sin(math.radians(yaw * 0.5))
    t2 = math.cos(math.radians(roll * 0.5))
    t3 = math.sin(math.radians(roll * 0.5))
    t4 = math.cos(math.radians(pitch * 0.5))
    t5 = math.sin(math.radians(pitch * 0.5))
    w = t0 * t2 * t4 + t1 * t3 * t5
    x = t0 * t3 * t4 - t1 * t2 * t5
    y = t0 * t2 * t5 + t1 * t3 * t4
    z = t1 * t2 * t4 - t0 * t3 * t5
    return [w, x, y, z]


def send_attitude_target(vehicle, roll_angle: float = 0.0, pitch_angle: float = 0.0,
                         yaw_angle: float | None = None, yaw_rate: float = 0.0,
                         use_yaw_rate: bool = False, thrust: float = 0.5) -> None:  # fmt: skip
    """The docs' ``send_attitude_target`` (``set_attitude_target.py``): thrust 0.5 holds the
    altitude (ArduCopter reads it as a climb rate); ``use_yaw_rate`` False sets only the yaw
    rate's ignore bit (0b00000100)."""
    if yaw_angle is None:
        yaw_angle = vehicle.attitude.yaw  # the docs' own: radians, sent as degrees
    msg = vehicle.message_factory.set_attitude_target_encode(
        0,  # time_boot_ms
        1,  # target system
        1,  # target component
        0b00000000 if use_yaw_rate else 0b00000100,
        to_quaternion(roll_angle, pitch_angle, yaw_angle),  # quaternion
        0,  # body roll rate in radian
        0,  # body pitch rate in radian
        math.radians(yaw_rate),  # body yaw rate in radian/second
        thrust,  # thrust
    )  # fmt: skip
    vehicle.send_mavlink(msg)


def set_attitude(vehicle, roll_angle: float = 0.0, pitch_angle: float = 0.0,
                 yaw_angle: float | None = None, yaw_rate: float = 0.0,
                 use_yaw_rate: bool = False, thrust: float = 0.5,
                 duration: float = 0.0) -> None:  # fmt: skip
    """The docs' ``set_attitude``: the target every 0.1 s for ``duration``, then level."""
    send_attitude_target(vehicle, roll_angle, pitch_angle, yaw_angle, yaw_rate, use_yaw_rate,
                         thrust)  # fmt: skip
    start = time.monotonic()
    while time.monotonic() - start < duration:
        send_attitude_target(vehicle, roll_angle, pitch_angle, yaw_angle, yaw_rate,
                             use_yaw_rate, thrust)  # fmt: skip
        time.sleep(0.1)
    send_attitude_target(vehicle, 0, 0, 0, 0, True, thrust)


def _ned(vehicle) -> tuple[float, float, float]:
    p = vehicle.location.local_frame
    return p.north, p.east, p.down


def test_dronekit_simple_goto_groundspeed_and_condition_yaw(vehicle):
    arm_and_takeoff(vehicle, TAKEOFF_ALT_M)
    fast = goto(vehicle, 3.0, 0.0)  # the loops' own limit
    assert vehicle.mission_acks and vehicle.mission_acks[-1].type == 0  # MAV_MISSION_ACCEPTED
    assert _ned(vehicle)[0] == pytest.approx(3.0, abs=0.15)
    vehicle.groundspeed = 0.5  # MAV_CMD_DO_CHANGE_SPEED, speed type 1
    until(lambda: any(a.command == mavutil.mavlink.MAV_CMD_DO_CHANGE_SPEED for a in vehicle.acks),
           "the DO_CHANGE_SPEED ACK")  # fmt: skip
    slow = goto(vehicle, -2.0, 0.0)
    assert fast > 1.0 and slow < 0.65, (fast, slow)
    condition_yaw(vehicle, 90)  # absolute: face east
    until(lambda: abs(math.degrees(vehicle.attitude.yaw) - 90.0) < 3.0, "the heading 90 deg")
    condition_yaw(vehicle, 45, relative=True)  # 45 deg more, clockwise
    until(lambda: abs(math.degrees(vehicle.attitude.yaw) - 135.0) < 3.0, "the heading 135 deg")
    results = {a.command: a.result for a in vehicle.acks}
    assert results[mavutil.mavlink.MAV_CMD_CONDITION_YAW] == 0  # MAV_RESULT_ACCEPTED
    assert results[mavutil.mavlink.MAV_CMD_DO_CHANGE_SPEED] == 0
    land(vehicle)


def test_dronekit_velocity_in_local_and_global_frames(vehicle):
    arm_and_takeoff(vehicle, TAKEOFF_ALT_M)
    start = _ned(vehicle)
    send_ned_velocity(vehicle, 1.0, 0.0, 0.0, 2)  # north at 1 m/s for 2 s
    until(lambda: (vehicle.groundspeed or 0.0) < 0.1, "the stop after GUID_TIMEOUT")
    after_local = _ned(vehicle)
    assert after_local[0] - start[0] > 1.0, (start, after_local)
    assert abs(after_local[1] - start[1]) < 0.3, (start, after_local)
    send_global_velocity(vehicle, 0.0, 1.0, 0.0, 2)  # east
    until(lambda: (vehicle.groundspeed or 0.0) < 0.1, "the stop after GUID_TIMEOUT")
    after_global = _ned(vehicle)
    assert after_global[1] - after_local[1] > 1.0, (after_local, after_global)
    assert abs(after_global[2] - start[2]) < 0.3, (start, after_global)
    land(vehicle)


def test_dronekit_set_attitude_as_arducopter_takes_it(vehicle):
    """The docs' ``set_attitude(pitch_angle=-5, thrust=0.5, ...)``: with ``use_yaw_rate``
    False only the yaw rate is ignored, which ArduCopter 4.1 on takes as ill-defined rates
    (``handle_message_set_attitude_target``: GUIDED stops and holds); with ``use_yaw_rate``
    True (all rates used) the vehicle pitches forward and flies north, its altitude held."""
    arm_and_takeoff(vehicle, TAKEOFF_ALT_M)
    start = _ned(vehicle)
    set_attitude(vehicle, pitch_angle=-5, thrust=0.5, duration=2.0)
    held = _ned(vehicle)
    assert math.dist(held, start) < 0.3, (start, held)
    set_attitude(vehicle, pitch_angle=-5, use_yaw_rate=True, thrust=0.5, duration=2.0)
    flown = _ned(vehicle)
    assert flown[0] - held[0] > 0.3, (held, flown)
    assert abs(flown[2] - held[2]) < 0.4, (held, flown)
    land(vehicle)
