"""MAVSDK-Python's offboard_position_ned and offboard_velocity_ned examples, one after the
other in one flight, as its repository writes them, but for the import (``mavsdk_grpc``:
``tests/mavsdk3.py``), the addresses given, metres instead of tens of metres, a take-off first
(the examples start from the ground in OFFBOARD: so does this), and what it saw printed as JSON.

Usage: offboard_position_velocity.py MAVLINK_UDP_PORT GRPC_PORT
"""

import asyncio
import json
import math
import sys

from mavsdk_grpc import System
from mavsdk_grpc.offboard import OffboardError, PositionNedYaw, VelocityNedYaw

LATEST = {}


async def follow(drone):
    async for pv in drone.telemetry.position_velocity_ned():
        LATEST["ned"] = (pv.position.north_m, pv.position.east_m, pv.position.down_m)
        LATEST["v"] = (pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s)


async def run(udp_port: int, grpc_port: int) -> dict:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{udp_port}")

    follow_task = asyncio.ensure_future(follow(drone))

    print("Waiting for drone to connect...")
    async for state in drone.core.connection_state():
        if state.is_connected:
            print("-- Connected to drone!")
            break

    print("Waiting for drone to have a global position estimate...")
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok:
            print("-- Global position estimate OK")
            break

    print("-- Arming")
    await drone.action.arm()

    print("-- Setting initial setpoint")
    await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))

    print("-- Starting offboard")
    try:
        await drone.offboard.start()
    except OffboardError as error:
        print(f"Starting offboard mode failed with error code: {error._result.result}")
        print("-- Disarming")
        await drone.action.disarm()
        return {"offboard_error": str(error._result.result)}

    seen = {}
    print("-- Go 0m North, 0m East, -2m Down within local coordinate system")
    await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -2.0, 0.0))
    await asyncio.sleep(8)
    seen["up"] = LATEST["ned"]

    print("-- Go 2m North, 0m East, -2m Down within local coordinate system, turn to face East")
    await drone.offboard.set_position_ned(PositionNedYaw(2.0, 0.0, -2.0, 90.0))
    await asyncio.sleep(8)
    seen["north"] = LATEST["ned"]
    async for att in drone.telemetry.attitude_euler():
        seen["yaw_deg"] = att.yaw_deg
        break

    print("-- Go East 1 m/s")
    await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 1.0, 0.0, 90.0))
    await asyncio.sleep(3)
    seen["v_east"] = LATEST["v"]

    print("-- Stopping")
    await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 90.0))
    await asyncio.sleep(3)
    seen["stopped"] = LATEST["v"]

    print("-- Stopping offboard")
    try:
        await drone.offboard.stop()
    except OffboardError as error:
        print(f"Stopping offboard mode failed with error code: {error._result.result}")

    print("-- Landing")
    await drone.action.land()
    async for armed in drone.telemetry.armed():
        if not armed:
            break
    seen["landed"] = LATEST["ned"]
    follow_task.cancel()
    seen["speed_east_m_s"] = seen["v_east"][1]
    seen["still_m_s"] = math.hypot(*seen["stopped"])
    return seen


if __name__ == "__main__":
    result = asyncio.run(run(int(sys.argv[1]), int(sys.argv[2])))
    print(json.dumps(result))
