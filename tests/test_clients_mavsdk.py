"""MAVSDK (the ``mavsdk`` package, native binding) flies plant-sitl as it flies PX4 SITL: arm,
take off to 1.5 m (its take-off altitude set through the PARAM protocol), hold, an OFFBOARD
position setpoint, an OFFBOARD body-rate setpoint, a goto_location, land, disarm. Every
command MAVSDK sends carries NaN in the parameters it leaves unset; each is accepted."""

from __future__ import annotations

import asyncio
import math

import mavsdk.asyncio as mavsdk
import pytest
from clientwait import STEP_S, Latest, follow, stop_following, until_async
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.offboard import AttitudeRate, OffboardAsync, PositionNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from tools.demo import plant_links


async def _hold(latest: Latest, seconds: float) -> float:
    """The largest distance from where the vehicle was at the start, over ``seconds``."""
    start = _ned(latest)
    worst = 0.0
    for _ in range(round(seconds / 0.05)):
        await asyncio.sleep(0.05)
        worst = max(worst, math.dist(_ned(latest), start))
    return worst


def _ned(latest: Latest) -> tuple[float, float, float]:
    p = latest.ned.position
    return p.north_m, p.east_m, p.down_m


async def _fly(port: int) -> dict[str, float]:
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(config) as sdk:  # destroyed at the end: its threads and socket
        return await _fly_with(sdk, port)


async def _fly_with(sdk, port: int) -> dict[str, float]:
    await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    system = await sdk.first_autopilot(timeout_s=STEP_S)
    assert system is not None, "MAVSDK discovered no autopilot"
    telemetry, action = TelemetryAsync(system), ActionAsync(system)
    offboard, param = OffboardAsync(system), ParamAsync(system)
    latest = Latest()
    tasks = [
        asyncio.ensure_future(follow(telemetry.subscribe_position_velocity_ned(), latest, "ned")),
        asyncio.ensure_future(follow(telemetry.subscribe_armed(), latest, "armed")),
        asyncio.ensure_future(follow(telemetry.subscribe_flight_mode(), latest, "mode")),
        asyncio.ensure_future(follow(telemetry.subscribe_attitude_euler(), latest, "attitude")),
        asyncio.ensure_future(follow(telemetry.subscribe_position(), latest, "position")),
    ]
    figures = {}
    try:
        await until_async(lambda: latest.ned is not None and latest.armed is not None, "telemetry")
        await action.set_takeoff_altitude(1.5)
        figures["takeoff_param_m"] = await param.get_param_float("MIS_TAKEOFF_ALT")
        hover = await param.get_param_float("MPC_THR_HOVER")
        await action.arm()
        await until_async(lambda: latest.armed, "armed")
        await action.takeoff()
        await until_async(lambda: latest.mode is not None and latest.mode.name == "HOLD",
                     "the take-off done (HOLD)")  # fmt: skip
        await asyncio.sleep(2.0)  # the last 0.1 m of the climb, in HOLD (as PX4)
        figures["takeoff_alt_m"] = -latest.ned.position.down_m
        figures["hold_drift_m"] = await _hold(latest, 2.0)
        p = latest.ned.position
        target = (p.north_m + 0.5, p.east_m, p.down_m)
        await offboard.set_position_ned(PositionNedYaw(*target, 0.0))
        await offboard.start()
        await until_async(lambda: latest.mode.name == "OFFBOARD", "OFFBOARD")
        await until_async(lambda: math.dist(target, _ned(latest)) < 0.1, "the setpoint reached")
        await offboard.set_attitude_rate(AttitudeRate(0.0, 0.0, 0.0, hover))
        await asyncio.sleep(1.0)
        att = latest.attitude
        figures["rate_tilt_deg"] = max(abs(att.roll_deg), abs(att.pitch_deg))
        await offboard.stop()
        # goto_location (MAV_CMD_DO_REPOSITION): 1 m east, same altitude AMSL
        here, ned = latest.position, _ned(latest)
        east_deg = math.degrees(1.0 / (6_378_137.0 * math.cos(math.radians(here.latitude_deg))))
        await action.goto_location(here.latitude_deg, here.longitude_deg + east_deg,
                                   here.absolute_altitude_m, math.nan)  # fmt: skip
        goal = (ned[0], ned[1] + 1.0, ned[2])
        await until_async(lambda: math.dist(goal, _ned(latest)) < 0.1, "the goto_location reached")
        await action.land()
        await until_async(lambda: not latest.armed, "the disarm after landing")
        figures["landed_down_m"] = latest.ned.position.down_m
    finally:
        await stop_following(tasks)
    return figures


def test_mavsdk_arms_takes_off_flies_offboard_lands_and_disarms(spawn, ports):
    plant = spawn("plant_sitl", [arg for url in plant_links(ports) for arg in ("--mavlink", url)],
                  "plant")  # fmt: skip
    figures = asyncio.run(asyncio.wait_for(_fly(ports[1]), 6 * STEP_S))
    out = plant.out_path.read_text()
    assert figures["takeoff_param_m"] == pytest.approx(1.5)
    assert figures["takeoff_alt_m"] == pytest.approx(1.5, abs=0.15), figures
    assert figures["hold_drift_m"] < 0.1, figures
    assert figures["rate_tilt_deg"] < 5.0, figures
    assert abs(figures["landed_down_m"]) < 0.05, figures
    assert "Mode AUTO.TAKEOFF" in out and "Mode OFFBOARD" in out and "Disarmed: landed" in out
    assert "denied" not in out, out  # no NaN parameter refused, nothing else either
