"""MAVSDK's (native binding, 4.x) day-one flows against plant-sitl as PX4: the health loop of
MAVSDK's examples ends (global position and home ok, armable) from SYS_STATUS's GPS and
PREARM_CHECK bits and HOME_POSITION, then arm, take off, land; the loop does not end and arming
is refused without a GPS fix or with a nearly flat battery; the telemetry MAVSDK subscribes to
(altitude, VFR_HUD, odometry, IMU) comes.

On the ArduPilot flavour MAVSDK connects to SERIAL0 (TCP) as to ArduPilot SITL, which streams
nothing until asked: MAVSDK asks for no stream groups, so the health loop needs the SRn_
stream rates set first (its param plugin), as against ArduPilot SITL without MAVProxy in
front; then the same loop, arm, take-off (MAVSDK switches to GUIDED) and land. A pymavlink
ground station checks ArduCopter's day-one parameters (live SRn_ rates, ARMING_CHECK,
read-only FRAME_CLASS).
"""

from __future__ import annotations

import asyncio
import time

import mavclient
import mavsdk.asyncio as mavsdk
import pytest
from clientwait import stop_following
from mavclient import recv
from mavsdk.asyncio.plugins.action import ActionAsync, ActionError
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from quadlink.mav import mavlink
from tools.demo import plant_links, wait_for_text
from tools.netutil import START_UP_WAIT_S, free_tcp_port

STEP_S = 60.0  # a loaded machine five times slower has room
NOT_READY_S = 8.0  # how long a loop that must not end is watched (SYS_STATUS comes at 1 Hz+)


async def _system(sdk, port: int, url: str = "udpin://127.0.0.1:{port}"):
    await sdk.add_any_connection(url.format(port=port))
    system = await sdk.first_autopilot(timeout_s=STEP_S)
    assert system is not None, "MAVSDK discovered no autopilot"
    return system


async def _wait_ready(telemetry) -> object:
    """MAVSDK's examples' loop: until global position and home position are ok."""
    async for health in telemetry.subscribe_health():
        if health.is_global_position_ok and health.is_home_position_ok:
            return health
    raise AssertionError("the health stream ended")


async def _first(stream, timeout_s: float = STEP_S):
    async def first():
        async for value in stream:
            return value

    return await asyncio.wait_for(first(), timeout_s)


async def _fly(port: int, ardupilot: bool = False) -> dict:
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(config) as sdk:
        url = "tcpout://127.0.0.1:{port}" if ardupilot else "udpin://127.0.0.1:{port}"
        system = await _system(sdk, port, url)
        telemetry, action = TelemetryAsync(system), ActionAsync(system)
        if ardupilot:  # SERIAL0's stream groups: SYS_STATUS, positions, attitude
            for name in ("SR0_EXT_STAT", "SR0_POSITION", "SR0_EXTRA1"):
                await ParamAsync(system).set_param_int(name, 4)
        health = await asyncio.wait_for(_wait_ready(telemetry), STEP_S)
        result = {"armable": health.is_armable, "local_ok": health.is_local_position_ok}
        await action.set_takeoff_altitude(1.0)
        await action.arm()
        await action.takeoff()

        async def until_in_air() -> None:
            async for in_air in telemetry.subscribe_in_air():
                if in_air:
                    return

        await asyncio.wait_for(until_in_air(), STEP_S)
        await action.land()

        async def until_disarmed() -> None:
            async for armed in telemetry.subscribe_armed():
                if not armed:
                    return

        await asyncio.wait_for(until_disarmed(), STEP_S)
        result["landed"] = True
        return result


async def _not_ready(port: int) -> dict:
    """Watch the health loop for NOT_READY_S (it must not end), then try to arm."""
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(config) as sdk:
        system = await _system(sdk, port)
        telemetry, action = TelemetryAsync(system), ActionAsync(system)
        texts: list[str] = []

        async def follow_texts() -> None:
            async for status in telemetry.subscribe_status_text():
                texts.append(status.text)

        task = asyncio.ensure_future(follow_texts())
        try:
            ended = True
            try:
                await asyncio.wait_for(_wait_ready(telemetry), NOT_READY_S)
            except TimeoutError:
                ended = False
            health = await _first(telemetry.subscribe_health())
            try:
                await action.arm()
                arm_error = None
            except ActionError as exc:
                arm_error = exc
            await asyncio.sleep(1.0)  # the refusal's STATUSTEXTs follow its ACK
        finally:
            await stop_following([task])
        return {"ended": ended, "health": health, "arm_error": arm_error, "texts": texts}


def _plant(spawn, ports, *args: str):
    links = [arg for url in plant_links(ports) for arg in ("--mavlink", url)]
    return spawn("plant_sitl", [*links, *args], "plant")


def test_mavsdk_health_loop_ends_then_arm_takeoff_land(spawn, ports):
    plant = _plant(spawn, ports)
    result = asyncio.run(asyncio.wait_for(_fly(ports[1]), 5 * STEP_S))
    assert result["armable"] and result["local_ok"], result
    assert result["landed"]
    assert "Disarmed: landed" in plant.out_path.read_text()


def test_mavsdk_on_ardupilot_health_loop_ends_then_arm_takeoff_land(spawn):
    port = free_tcp_port()
    plant = spawn("plant_sitl", ["--autopilot", "ardupilot",
                                 "--mavlink", f"tcpin:127.0.0.1:{port}"], "plant")  # fmt: skip
    wait_for_text(plant.out_path, "listening on", START_UP_WAIT_S, plant)
    result = asyncio.run(asyncio.wait_for(_fly(port, ardupilot=True), 5 * STEP_S))
    assert result["armable"] and result["local_ok"], result
    out = plant.out_path.read_text()
    assert "param SR0_EXT_STAT = 4" in out and "Mode GUIDED" in out, out
    assert "Disarmed: landed" in out, out


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (("--gps-fix", "none"), "Preflight: GPS fix too low"),
        (("--battery-charge", "0.06"), "Low battery level"),
    ],
    ids=["no-gps-fix", "battery-critical"],
)
def test_mavsdk_health_loop_does_not_end_and_arming_is_refused(spawn, ports, args, said):
    plant = _plant(spawn, ports, *args)
    result = asyncio.run(asyncio.wait_for(_not_ready(ports[1]), 4 * STEP_S))
    out = plant.out_path.read_text()
    assert not result["health"].is_armable, result
    assert result["arm_error"] is not None, out
    assert said in result["texts"], (result["texts"], out)
    assert "Arming denied: Resolve system health failures first" in result["texts"], out
    if args[0] == "--gps-fix":
        assert not result["ended"], "the health loop ended without a GPS fix"
        assert not result["health"].is_global_position_ok
        assert not result["health"].is_home_position_ok
    assert "Armed" not in out, out


async def _subscriptions(port: int) -> dict:
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(config) as sdk:
        system = await _system(sdk, port)
        t = TelemetryAsync(system)
        await t.set_rate_scaled_imu(10.0)
        return {
            "altitude": await _first(t.subscribe_altitude()),
            "fixedwing_metrics": await _first(t.subscribe_fixedwing_metrics()),
            "odometry": await _first(t.subscribe_odometry()),
            "imu": await _first(t.subscribe_imu()),
            "scaled_imu": await _first(t.subscribe_scaled_imu()),
            "gps_info": await _first(t.subscribe_gps_info()),
            "battery": await _first(t.subscribe_battery()),
            "home": await _first(t.subscribe_home()),
            "unix_epoch_us": await _first(t.subscribe_unix_epoch_time()),
        }


def test_mavsdk_subscriptions_get_values(spawn, ports):
    _plant(spawn, ports)
    got = asyncio.run(asyncio.wait_for(_subscriptions(ports[1]), 4 * STEP_S))
    assert abs(got["altitude"].altitude_relative_m) < 0.05, got["altitude"]
    assert got["altitude"].altitude_amsl_m == pytest.approx(488.0, abs=0.05)
    assert got["fixedwing_metrics"].throttle_percentage == 0.0
    assert abs(got["odometry"].position_body.z_m) < 0.05
    assert got["imu"].acceleration_frd.down_m_s2 == pytest.approx(-9.81, abs=0.3)
    # MAVSDK 4 turns the mG and mrad/s into SI
    assert got["scaled_imu"].acceleration_frd.down_m_s2 == pytest.approx(-9.81, abs=0.3)
    assert got["gps_info"].num_satellites >= 8
    assert got["battery"].remaining_percent == pytest.approx(100.0, abs=1.0)
    assert got["home"].absolute_altitude_m == pytest.approx(488.0, abs=0.05)
    assert abs(got["unix_epoch_us"] * 1e-6 - time.time()) < 60.0, "UTM_GLOBAL_POSITION's UTC"


async def _ardupilot_subscriptions(port: int) -> dict:
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(config) as sdk:
        system = await _system(sdk, port, "tcpout://127.0.0.1:{port}")
        t, param = TelemetryAsync(system), ParamAsync(system)
        for name in ("SR0_RAW_SENS", "SR0_EXTRA2", "SR0_EXT_STAT"):  # RAW_IMU, VFR_HUD, GPS
            await param.set_param_int(name, 4)
        await t.set_rate_scaled_imu(10.0)  # in no group: SET_MESSAGE_INTERVAL, as ArduPilot
        return {
            "raw_imu": await _first(t.subscribe_raw_imu()),
            "scaled_imu": await _first(t.subscribe_scaled_imu()),
            "fixedwing_metrics": await _first(t.subscribe_fixedwing_metrics()),
            "gps_info": await _first(t.subscribe_gps_info()),
            "sr0_extra2": await param.get_param_int("SR0_EXTRA2"),
        }


def test_mavsdk_on_ardupilot_subscriptions_get_values(spawn):
    port = free_tcp_port()
    plant = spawn("plant_sitl", ["--autopilot", "ardupilot",
                                 "--mavlink", f"tcpin:127.0.0.1:{port}"], "plant")  # fmt: skip
    wait_for_text(plant.out_path, "listening on", START_UP_WAIT_S, plant)
    got = asyncio.run(asyncio.wait_for(_ardupilot_subscriptions(port), 4 * STEP_S))
    # RAW_IMU as sent (mG, ArduPilot's send_raw_imu); MAVSDK 4 turns SCALED_IMU's into m/s²
    assert got["raw_imu"].acceleration_frd.down_m_s2 == pytest.approx(-1000.0, abs=30.0)
    assert got["scaled_imu"].acceleration_frd.down_m_s2 == pytest.approx(-9.81, abs=0.3)
    assert got["fixedwing_metrics"].throttle_percentage == 0.0
    assert got["gps_info"].num_satellites >= 8
    assert got["sr0_extra2"] == 4, "the SRn_ parameter reads the group's live rate"


def test_ardupilot_day_one_parameters_are_live_and_facts_read_only(tmp_path):
    """pymavlink, as a ground station: FRAME_CLASS is a fact (a write is refused, the value
    kept, the reason said); SR0_EXTRA2 sets VFR_HUD's rate on this link and reads it back;
    ARMING_CHECK 0 takes PREARM_CHECK out of SYS_STATUS's enabled bits."""
    texts: list[str] = []

    def param(conn, name: str, value: float, kind: int):
        """PARAM_SET and its PARAM_VALUE; the STATUSTEXTs on the way kept in ``texts``."""
        mavclient.drain(conn)
        conn.mav.param_set_send(1, 1, name.encode(), value, kind)
        got = recv(conn, ["PARAM_VALUE", "STATUSTEXT"], 10.0,
                   lambda m: texts.append(m.text) if m.get_type() == "STATUSTEXT"
                   else m.param_id == name)  # fmt: skip
        return got

    with mavclient.ardupilot_plant(tmp_path / "plant.out", []) as conn:
        kept = param(conn, "FRAME_CLASS", 2.0, mavlink.MAV_PARAM_TYPE_INT8)
        assert kept.param_value == 1.0
        assert "Param set denied: FRAME_CLASS is read-only" in texts, texts
        assert param(conn, "SR0_EXTRA2", 5.0, mavlink.MAV_PARAM_TYPE_INT16).param_value == 5.0
        first = recv(conn, "VFR_HUD", 10.0)
        assert first.alt == pytest.approx(488.0, abs=0.05)
        param(conn, "SR0_EXT_STAT", 2.0, mavlink.MAV_PARAM_TYPE_INT16)
        bit = mavlink.MAV_SYS_STATUS_PREARM_CHECK
        assert recv(conn, "SYS_STATUS", 10.0).onboard_control_sensors_enabled & bit
        param(conn, "ARMING_CHECK", 0.0, mavlink.MAV_PARAM_TYPE_INT32)
        assert recv(conn, "SYS_STATUS", 10.0,
                    lambda m: not m.onboard_control_sensors_enabled & bit)  # fmt: skip
