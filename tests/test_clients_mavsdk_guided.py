"""MAVSDK (the ``mavsdk`` package, native binding) flies plant-sitl's PX4 flavour the way its
offboard and action examples fly PX4 SITL: arm, take off, then each flow a test: OFFBOARD
velocity (``VelocityNedYaw``, ``VelocityBodyYawspeed``), attitude (``Attitude``) and global
position (``PositionGlobalYaw``: SET_POSITION_TARGET_GLOBAL_INT); ``action.do_orbit``
(MAV_CMD_DO_ORBIT), ``action.set_current_speed`` (MAV_CMD_DO_CHANGE_SPEED) followed by
``action.goto_location`` (MAV_CMD_DO_REPOSITION at the cruising speed); then land. Offboard
position is ``tests/test_clients_mavsdk.py``'s."""

from __future__ import annotations

import asyncio
import math

import mavsdk.asyncio as mavsdk
from clientwait import STEP_S, stop_following, until_async
from mavsdk.asyncio.plugins.action import ActionAsync, OrbitYawBehavior
from mavsdk.asyncio.plugins.offboard import (
    Attitude,
    OffboardAsync,
    PositionGlobalYaw,
    VelocityBodyYawspeed,
    VelocityNedYaw,
)
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from tools.demo import plant_links

EARTH_RADIUS_M = 6_378_137.0


class _Drone:
    """MAVSDK's plugins for one system, and the latest telemetry they reported."""

    def __init__(self, system) -> None:
        self.telemetry, self.action = TelemetryAsync(system), ActionAsync(system)
        self.offboard, self.param = OffboardAsync(system), ParamAsync(system)
        self.ned = self.armed = self.attitude = self.position = self.velocity = None
        self.texts: list[str] = []
        streams = {
            "ned": self.telemetry.subscribe_position_velocity_ned(),
            "armed": self.telemetry.subscribe_armed(),
            "attitude": self.telemetry.subscribe_attitude_euler(),
            "position": self.telemetry.subscribe_position(),
        }
        self.tasks = [asyncio.ensure_future(self._follow(s, a)) for a, s in streams.items()]
        self.tasks.append(asyncio.ensure_future(self._texts()))

    async def _follow(self, stream, attr: str) -> None:
        async for value in stream:
            setattr(self, attr, value)

    async def _texts(self) -> None:
        async for text in self.telemetry.subscribe_status_text():
            self.texts.append(text.text)

    def p_ned(self) -> tuple[float, float, float]:
        p = self.ned.position
        return p.north_m, p.east_m, p.down_m

    def speed_xy(self) -> float:
        v = self.ned.velocity
        return math.hypot(v.north_m_s, v.east_m_s)

    async def close(self) -> None:
        await stop_following(self.tasks)


async def _take_off(d: _Drone) -> None:
    await until_async(lambda: d.ned is not None and d.armed is not None and d.position is not None,
                 "telemetry")  # fmt: skip
    await d.action.set_takeoff_altitude(1.5)
    await d.action.arm()
    await until_async(lambda: d.armed, "armed")
    await d.action.takeoff()
    await until_async(lambda: -d.ned.position.down_m > 1.4, "the take-off altitude")


async def _land(d: _Drone) -> None:
    await d.action.land()
    await until_async(lambda: not d.armed, "the disarm after landing")


async def _fly(port: int, flow) -> dict:
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(config) as sdk:  # destroyed at the end: its threads and socket
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=STEP_S)
        assert system is not None, "MAVSDK discovered no autopilot"
        d = _Drone(system)
        try:
            await _take_off(d)
            figures = await flow(d)
            await _land(d)
            figures["texts"] = list(d.texts)
            return figures
        finally:
            await d.close()


def _run(spawn, ports, flow) -> tuple[dict, str]:
    plant = spawn("plant_sitl", [arg for url in plant_links(ports) for arg in ("--mavlink", url)],
                  "plant")  # fmt: skip
    figures = asyncio.run(asyncio.wait_for(_fly(ports[1], flow), 8 * STEP_S))
    return figures, plant.out_path.read_text()


async def _offboard_velocity_attitude_global(d: _Drone) -> dict:
    figures = {}
    hover = await d.param.get_param_float("MPC_THR_HOVER")
    await d.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    await d.offboard.start()
    start = d.p_ned()
    await d.offboard.set_velocity_ned(VelocityNedYaw(0.5, 0.0, 0.0, 0.0))  # north, facing north
    await until_async(lambda: d.p_ned()[0] - start[0] > 1.0, "1 m north at 0.5 m/s")
    figures["ned_east_drift_m"] = abs(d.p_ned()[1] - start[1])
    await d.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.5, 0.0, 0.0))  # right: east
    here = d.p_ned()
    await until_async(lambda: d.p_ned()[1] - here[1] > 1.0, "1 m to the right (east)")
    await d.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 30.0))  # turn
    await until_async(lambda: d.attitude.yaw_deg > 45.0, "the yaw rate turning past 45 deg")
    await d.offboard.set_attitude(Attitude(0.0, 0.0, 90.0, hover))  # level, facing east
    await until_async(lambda: abs(d.attitude.yaw_deg - 90.0) < 3.0, "the attitude's heading")
    await d.offboard.set_attitude(Attitude(5.0, 0.0, 90.0, hover))  # roll 5 deg
    await until_async(lambda: abs(d.attitude.roll_deg - 5.0) < 1.0, "the attitude's 5 deg roll")
    home = d.position
    north_deg = math.degrees(1.0 / EARTH_RADIUS_M)
    goal_alt = home.absolute_altitude_m
    await d.offboard.set_position_global(PositionGlobalYaw(
        home.latitude_deg + north_deg, home.longitude_deg, goal_alt, 0.0,
        PositionGlobalYaw.AltitudeType.AMSL))  # fmt: skip
    await until_async(lambda: abs(d.position.latitude_deg - home.latitude_deg - north_deg) < 1e-6
                 and d.speed_xy() < 0.1, "the global position target")  # fmt: skip
    figures["global_alt_error_m"] = abs(d.position.absolute_altitude_m - goal_alt)
    await d.offboard.stop()
    return figures


async def _orbit_speed_goto(d: _Drone) -> dict:
    figures = {}
    here = d.position
    north_deg = math.degrees(2.0 / EARTH_RADIUS_M)
    center = (d.p_ned()[0] + 2.0, d.p_ned()[1])
    await d.action.do_orbit(2.0, 1.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER,
                            here.latitude_deg + north_deg, here.longitude_deg,
                            here.absolute_altitude_m)  # fmt: skip
    start_angle = math.atan2(d.p_ned()[1] - center[1], d.p_ned()[0] - center[0])
    turned = {"max": 0.0, "radius": []}

    def around() -> bool:
        n, e, _ = d.p_ned()
        angle = math.atan2(e - center[1], n - center[0])
        turned["max"] = max(turned["max"], (angle - start_angle) % (2 * math.pi))
        turned["radius"].append(math.hypot(n - center[0], e - center[1]))
        return turned["max"] > math.pi / 2

    await until_async(around, "a quarter of the orbit")
    figures["orbit_radius_m"] = (min(turned["radius"][-20:]), max(turned["radius"][-20:]))
    await d.action.hold()
    await until_async(lambda: d.speed_xy() < 0.1, "the hold stopping the orbit")
    await d.action.set_current_speed(0.5)
    here, ned = d.position, d.p_ned()
    east_deg = math.degrees(2.0 / (EARTH_RADIUS_M * math.cos(math.radians(here.latitude_deg))))
    fastest = {"v": 0.0}
    await d.action.goto_location(here.latitude_deg, here.longitude_deg + east_deg,
                                 here.absolute_altitude_m, math.nan)  # fmt: skip
    goal = (ned[0], ned[1] + 2.0, ned[2])

    def arrived() -> bool:
        fastest["v"] = max(fastest["v"], d.speed_xy())
        return math.dist(goal, d.p_ned()) < 0.1

    await until_async(arrived, "the goto_location reached")
    figures["goto_fastest_m_s"] = fastest["v"]
    return figures


def test_mavsdk_offboard_velocity_attitude_and_global_position(spawn, ports):
    figures, out = _run(spawn, ports, _offboard_velocity_attitude_global)
    assert figures["ned_east_drift_m"] < 0.2, figures
    assert figures["global_alt_error_m"] < 0.2, figures
    assert "Mode OFFBOARD" in out and "Disarmed: landed" in out
    assert "refused" not in out and "denied" not in out, out


def test_mavsdk_orbit_set_current_speed_and_goto(spawn, ports):
    figures, out = _run(spawn, ports, _orbit_speed_goto)
    low, high = figures["orbit_radius_m"]
    assert low > 1.6 and high < 2.4, figures
    assert figures["goto_fastest_m_s"] < 0.65, figures
    assert "Mode ORBIT" in out and "Disarmed: landed" in out
    assert "denied" not in out, out
