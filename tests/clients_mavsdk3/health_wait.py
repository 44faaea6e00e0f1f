"""MAVSDK-Python's first loop, "Waiting for drone to have a global position estimate...", as its
examples write it (``mavsdk_grpc``: ``tests/mavsdk3.py``), watched for a given time, then an
arm attempt; what it saw printed as JSON last.

Usage: health_wait.py MAVLINK_UDP_PORT GRPC_PORT SECONDS
"""

import asyncio
import json
import sys

from mavsdk_grpc import System
from mavsdk_grpc.action import ActionError


async def wait_for_position(drone) -> None:
    async for health in drone.telemetry.health():
        if health.is_global_position_ok and health.is_home_position_ok:
            return


async def run(udp_port: int, grpc_port: int, seconds: float) -> dict:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{udp_port}")

    async for state in drone.core.connection_state():
        if state.is_connected:
            break

    try:
        await asyncio.wait_for(wait_for_position(drone), seconds)
        ended = True
    except TimeoutError:
        ended = False
    health = None
    async for latest in drone.telemetry.health():
        health = latest
        break
    try:
        await drone.action.arm()
        arm_error = None
    except ActionError as exc:
        arm_error = str(exc._result.result)
    return {
        "ended": ended,
        "global_ok": health.is_global_position_ok,
        "home_ok": health.is_home_position_ok,
        "armable": health.is_armable,
        "arm_error": arm_error,
    }


if __name__ == "__main__":
    result = asyncio.run(run(int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])))
    print(json.dumps(result))
