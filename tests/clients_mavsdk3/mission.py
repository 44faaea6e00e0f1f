"""MAVSDK-Python's mission example as its repository writes it, but for the import
(``mavsdk_grpc``: ``tests/mavsdk3.py``), the addresses given, a smaller square (4 m at 3 m up,
3 m/s, instead of tens of metres at 25 m and 10 m/s) so it flies in seconds, and what it saw
printed as JSON last.

Usage: mission.py MAVLINK_UDP_PORT GRPC_PORT
"""

import asyncio
import contextlib
import json
import math
import sys

from mavsdk_grpc import System
from mavsdk_grpc.mission import MissionItem, MissionPlan

SEEN = {"progress": [], "in_air": False}


async def run(udp_port: int, grpc_port: int) -> dict:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{udp_port}")

    print_mission_progress_task = asyncio.ensure_future(print_mission_progress(drone))
    running_tasks = [print_mission_progress_task]
    termination_task = asyncio.ensure_future(observe_is_in_air(drone, running_tasks))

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
    home = await first(drone.telemetry.home())

    m_deg = math.degrees(1.0 / 6_378_137.0)  # a metre north, in degrees
    m_lon = m_deg / math.cos(math.radians(home.latitude_deg))
    corners = [(4.0, 0.0), (4.0, 4.0), (0.0, 4.0)]
    mission_items = []
    for north_m, east_m in corners:
        mission_items.append(
            MissionItem(
                home.latitude_deg + north_m * m_deg,
                home.longitude_deg + east_m * m_lon,
                3,
                3,
                True,
                float("nan"),
                float("nan"),
                MissionItem.CameraAction.NONE,
                float("nan"),
                float("nan"),
                float("nan"),
                float("nan"),
                float("nan"),
                MissionItem.VehicleAction.NONE,
            )
        )

    mission_plan = MissionPlan(mission_items)

    await drone.mission.set_return_to_launch_after_mission(True)

    print("-- Uploading mission")
    await drone.mission.upload_mission(mission_plan)
    downloaded = await drone.mission.download_mission()

    print("-- Arming")
    await drone.action.arm()

    print("-- Starting mission")
    await drone.mission.start_mission()

    await termination_task
    position = await first(drone.telemetry.position())
    async for armed in drone.telemetry.armed():
        if not armed:
            break
    return {
        "progress": SEEN["progress"],
        "downloaded": len(downloaded.mission_items),
        "finished": await drone.mission.is_mission_finished(),
        "landed_north_m": (position.latitude_deg - home.latitude_deg) / m_deg,
        "landed_east_m": (position.longitude_deg - home.longitude_deg) / m_lon,
        "landed_m": position.relative_altitude_m,
    }


async def first(stream):
    """The first value of a telemetry stream."""
    async for value in stream:
        return value


async def print_mission_progress(drone):
    async for mission_progress in drone.mission.mission_progress():
        print(f"Mission progress: {mission_progress.current}/{mission_progress.total}")
        SEEN["progress"].append([mission_progress.current, mission_progress.total])


async def observe_is_in_air(drone, running_tasks):
    """Monitors whether the drone is flying or not and returns after landing"""

    was_in_air = False

    async for is_in_air in drone.telemetry.in_air():
        if is_in_air:
            was_in_air = is_in_air

        if was_in_air and not is_in_air:
            for task in running_tasks:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
            return


if __name__ == "__main__":
    result = asyncio.run(run(int(sys.argv[1]), int(sys.argv[2])))
    print(json.dumps(result))
