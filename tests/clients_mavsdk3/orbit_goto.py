"""MAVSDK-Python's do_orbit and goto examples, one after the other in one flight, as its
repository writes them, but for the import (``mavsdk_grpc``: ``tests/mavsdk3.py``), the
addresses given, metres and seconds instead of tens of them (the orbit's centre 3 m north of the
vehicle, flown for an eighth of a turn), ``set_current_speed`` before the goto, waits on what
happens instead of sleeps, and what it saw printed as JSON. The examples' health wait is left
out until the health work makes it end on plant-sitl.

Usage: orbit_goto.py MAVLINK_UDP_PORT GRPC_PORT
"""

import asyncio
import json
import math
import sys

from mavsdk_grpc import System
from mavsdk_grpc.action import OrbitYawBehavior

LATEST = {}
EARTH_RADIUS_M = 6378137.0


async def follow(drone):
    async for pv in drone.telemetry.position_velocity_ned():
        LATEST["ned"] = (pv.position.north_m, pv.position.east_m, pv.position.down_m)
        LATEST["speed"] = math.hypot(pv.velocity.north_m_s, pv.velocity.east_m_s)


async def run(udp_port: int, grpc_port: int) -> dict:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{udp_port}")
    task = asyncio.ensure_future(follow(drone))

    print("Waiting for drone to connect...")
    async for state in drone.core.connection_state():
        if state.is_connected:
            print("-- Connected to drone!")
            break

    print("Fetching amsl altitude at home location....")
    async for terrain_info in drone.telemetry.home():
        absolute_altitude = terrain_info.absolute_altitude_m
        break

    print("-- Arming")
    await drone.action.arm()
    print("--- Taking Off")
    await drone.action.set_takeoff_altitude(2.0)
    await drone.action.takeoff()
    async for position in drone.telemetry.position():
        if position.relative_altitude_m > 1.9:
            break

    position = await drone.telemetry.position().__anext__()
    orbit_height = absolute_altitude + 2.0
    center_lat = position.latitude_deg + math.degrees(3.0 / EARTH_RADIUS_M)
    center = (LATEST["ned"][0] + 3.0, LATEST["ned"][1])
    yaw_behavior = OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER
    print("Do orbit at 2m height from the ground")
    await drone.action.do_orbit(
        radius_m=3,
        velocity_ms=1,
        yaw_behavior=yaw_behavior,
        latitude_deg=center_lat,
        longitude_deg=position.longitude_deg,
        absolute_altitude_m=orbit_height,
    )
    radii, angle = [], 0.0
    for _ in range(1200):  # the example sleeps 60 s; this waits for an eighth of a turn
        await asyncio.sleep(0.1)
        n, e, _ = LATEST["ned"]
        radii.append(math.hypot(n - center[0], e - center[1]))
        angle = math.degrees(math.atan2(e - center[1], n - center[0]))
        if -135.0 < angle < 0.0:  # clockwise from the south point, through the west
            break
    seen = {"orbit_radius_m": (min(radii[-10:]), max(radii[-10:])), "orbit_angle_deg": angle}

    print("-- Hold, then set the speed")
    await drone.action.hold()
    for _ in range(1200):  # until the hold has stopped the orbit (2 min at most)
        await asyncio.sleep(0.1)
        if LATEST["speed"] < 0.05:
            break
    await drone.action.set_current_speed(0.5)
    here = await drone.telemetry.position().__anext__()
    start = LATEST["ned"]
    east = math.degrees(2.0 / (EARTH_RADIUS_M * math.cos(math.radians(here.latitude_deg))))
    flying_alt = absolute_altitude + 2.0
    await drone.action.goto_location(here.latitude_deg, here.longitude_deg + east, flying_alt, 0)
    fastest = 0.0
    for _ in range(1200):  # the example stays connected; this waits for the arrival (2 min)
        await asyncio.sleep(0.1)
        fastest = max(fastest, LATEST["speed"])
        if abs(LATEST["ned"][1] - start[1] - 2.0) < 0.1 and LATEST["speed"] < 0.05:
            break
    seen["goto_fastest_m_s"] = fastest
    seen["goto_east_m"] = LATEST["ned"][1] - start[1]

    print("-- Return to launch")
    await drone.action.return_to_launch()
    async for armed in drone.telemetry.armed():
        if not armed:
            break
    seen["landed"] = LATEST["ned"]
    task.cancel()
    return seen


if __name__ == "__main__":
    result = asyncio.run(run(int(sys.argv[1]), int(sys.argv[2])))
    print(json.dumps(result))
