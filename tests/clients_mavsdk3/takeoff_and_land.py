"""MAVSDK-Python's takeoff_and_land example as its repository writes it, but for the import
(``mavsdk_grpc``: ``tests/mavsdk3.py``), the vehicle's address and the gRPC port given (tests
run in parallel), and what it saw printed as JSON last.

Usage: takeoff_and_land.py MAVLINK_UDP_PORT GRPC_PORT
"""

import asyncio
import json
import sys

from mavsdk_grpc import System


async def run(udp_port: int, grpc_port: int) -> dict:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{udp_port}")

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

    print("-- Taking off")
    await drone.action.set_takeoff_altitude(2.0)
    await drone.action.takeoff()

    top_m = 0.0
    async for position in drone.telemetry.position():
        top_m = max(top_m, position.relative_altitude_m)
        if position.relative_altitude_m > 1.8:
            break

    print("-- Landing")
    await drone.action.land()

    async for armed in drone.telemetry.armed():
        if not armed:
            break
    async for position in drone.telemetry.position():
        landed_m = position.relative_altitude_m
        break
    return {"top_m": top_m, "landed_m": landed_m}


if __name__ == "__main__":
    result = asyncio.run(run(int(sys.argv[1]), int(sys.argv[2])))
    print(json.dumps(result))
