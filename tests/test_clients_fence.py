"""Geofences from real clients, as their documentation writes the flows: MAVSDK 4 (the native
binding) uploads an inclusion polygon with its geofence plugin to the PX4 flavour, takes off,
flies out with goto_location and sees the breach action (return home and land); a polygon of
two points MAVSDK refuses itself, before anything is sent (INVALID_ARGUMENT). MAVProxy loads a
fence file with ``fence load`` into the ArduPilot flavour (a bad one is refused with
ArduPilot's words), lists it, enables it with ``fence enable`` and sees the breach in flight
(BRAKE)."""

from __future__ import annotations

import asyncio
import math
import sys
import time
from pathlib import Path

import mavsdk.asyncio as mavsdk
import pexpect
import pytest
from clientwait import STEP_S, Latest, follow, stop_following, until_async
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.geofence import (
    FenceType,
    GeofenceAsync,
    GeofenceData,
    GeofenceError,
    Point,
    Polygon,
)
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from plant_sitl.streams import EARTH_RADIUS_M, HOME_LAT_DEG, HOME_LON_DEG
from quadlink.mav import mavutil
from tools.demo import plant_links, wait_for_text
from tools.netutil import START_UP_WAIT_S, free_tcp_port


def _offset_deg(north_m: float, east_m: float) -> tuple[float, float]:
    """Latitude and longitude this far from the plant's default home."""
    lat = HOME_LAT_DEG + math.degrees(north_m / EARTH_RADIUS_M)
    lon = HOME_LON_DEG + math.degrees(
        east_m / (EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT_DEG)))
    )
    return lat, lon


SQUARE_M = ((-4.0, -4.0), (-4.0, 4.0), (4.0, 4.0), (4.0, -4.0))


async def _mavsdk_fence_flight(port: int) -> dict:
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(config) as sdk:  # destroyed at the end: its threads and socket
        await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await sdk.first_autopilot(timeout_s=STEP_S)
        assert system is not None, "MAVSDK discovered no autopilot"
        telemetry, action = TelemetryAsync(system), ActionAsync(system)
        geofence, param = GeofenceAsync(system), ParamAsync(system)
        latest = Latest()
        tasks = [
            asyncio.ensure_future(
                follow(telemetry.subscribe_position_velocity_ned(), latest, "ned")
            ),
            asyncio.ensure_future(follow(telemetry.subscribe_armed(), latest, "armed")),
            asyncio.ensure_future(follow(telemetry.subscribe_flight_mode(), latest, "mode")),
            asyncio.ensure_future(follow(telemetry.subscribe_position(), latest, "position")),
        ]
        out: dict = {}
        try:
            await until_async(lambda: latest.position is not None and latest.mode is not None,
                         "telemetry")  # fmt: skip
            # MAVSDK's geofence example: the polygon's points around home, then upload
            two = Polygon([Point(*_offset_deg(*c)) for c in SQUARE_M[:2]], FenceType.INCLUSION)
            try:
                await geofence.upload_geofence(GeofenceData(polygons=[two], circles=[]))
                out["two_points"] = "accepted"
            except GeofenceError as exc:
                out["two_points"] = exc.result.name
            points = [Point(*_offset_deg(*c)) for c in SQUARE_M]
            polygon = Polygon(points, FenceType.INCLUSION)
            await geofence.upload_geofence(GeofenceData(polygons=[polygon], circles=[]))
            back = await geofence.download_geofence()
            out["downloaded"] = [(p.latitude_deg, p.longitude_deg) for p in back.polygons[0].points]
            out["sent"] = [(p.latitude_deg, p.longitude_deg) for p in points]
            await param.set_param_int("GF_ACTION", 3)  # return
            await param.set_param_float("RTL_RETURN_ALT", 1.5)
            await action.set_takeoff_altitude(1.5)
            await action.arm()
            await until_async(lambda: latest.armed, "armed")
            await action.takeoff()
            await until_async(lambda: latest.mode.name == "HOLD", "the take-off done (HOLD)")
            here = latest.position
            lat, lon = _offset_deg(10.0, 0.0)
            await action.goto_location(lat, lon, here.absolute_altitude_m, math.nan)
            await until_async(lambda: latest.mode.name == "RETURN_TO_LAUNCH", "the breach's return")
            out["north_at_breach_m"] = latest.ned.position.north_m
            await until_async(lambda: not latest.armed, "the landing at home and the disarm")
            out["north_landed_m"] = latest.ned.position.north_m
        finally:
            await stop_following(tasks)
        return out


def test_mavsdk_uploads_a_geofence_and_px4_returns_home_when_it_is_breached(spawn, ports):
    plant = spawn("plant_sitl", [arg for url in plant_links(ports) for arg in ("--mavlink", url)],
                  "plant")  # fmt: skip
    out = asyncio.run(asyncio.wait_for(_mavsdk_fence_flight(ports[1]), 8 * STEP_S))
    log = plant.out_path.read_text()
    assert out["two_points"] == "INVALID_ARGUMENT", out  # MAVSDK's own check: nothing sent
    flat = [deg for point in out["downloaded"] for deg in point]
    assert flat == pytest.approx([deg for point in out["sent"] for deg in point], abs=1e-7)
    assert 3.5 < out["north_at_breach_m"] < 6.5, out
    assert abs(out["north_landed_m"]) < 0.5, out
    assert "Geofence violation: approaching or outside geofence" in log
    assert "Mode AUTO.RTL: geofence breached" in log and "Disarmed: landed" in log


# --- MAVProxy ------------------------------------------------------------------------------------
def _fence_file(path: Path, corners_m) -> Path:
    """A QGC WPL 110 file of one inclusion polygon, as ``fence save`` writes one."""
    lines = ["QGC WPL 110"]
    for seq, c in enumerate(corners_m):
        lat, lon = _offset_deg(*c)
        lines.append(f"{seq}\t0\t0\t5001\t{len(corners_m)}\t0\t0\t0\t{lat:.8f}\t{lon:.8f}\t0\t1")
    path.write_text("\n".join(lines) + "\n")
    return path


def _start_mavproxy(master: str, tmp_path: Path) -> pexpect.spawn:
    return pexpect.spawn(
        sys.executable,
        ["-m", "MAVProxy.mavproxy", f"--master={master}", f"--state-basedir={tmp_path}",
         "--default-modules=param,mode,cmdlong,arm,fence"],
        encoding="utf-8", timeout=STEP_S, logfile=open(tmp_path / "mavproxy.out", "w"),
    )  # fmt: skip


def _wait_relative_alt(tlog: Path, alt_m: float) -> None:
    """Wait until MAVProxy's own log of the link (its tlog) has a GLOBAL_POSITION_INT at
    ``alt_m`` above home (bounded: STEP_S)."""
    deadline = time.monotonic() + STEP_S
    while time.monotonic() < deadline:
        conn = mavutil.mavlink_connection(str(tlog))
        try:
            while (m := conn.recv_match(type="GLOBAL_POSITION_INT")) is not None:
                if m.relative_alt >= alt_m * 1000:
                    return
        finally:
            conn.close()
        time.sleep(0.2)
    pytest.fail(f"MAVProxy's tlog never had the vehicle {alt_m} m above home")


def test_mavproxy_loads_lists_and_enables_an_arducopter_fence_that_brakes_when_breached(
    spawn, tmp_path
):
    port = free_tcp_port()
    plant = spawn("plant_sitl", ["--autopilot", "ardupilot", "--mavlink",
                                 f"tcpin:127.0.0.1:{port}"], "plant")  # fmt: skip
    wait_for_text(plant.out_path, "listening on", START_UP_WAIT_S, plant)
    mp = _start_mavproxy(f"tcp:127.0.0.1:{port}", tmp_path)
    try:
        mp.expect(r"Received (\d+) parameters")
        mp.sendline(f"fence load {_fence_file(tmp_path / 'bad.txt', SQUARE_M[:2])}")
        mp.expect("Fence validation failed")
        assert "Invalid vertex count (2)" in mp.before
        mp.sendline(f"fence load {_fence_file(tmp_path / 'fence.txt', SQUARE_M)}")
        mp.expect(r"Sent all 4 fence items")
        mp.sendline("fence list")
        mp.expect(r"Requesting 4 fence items")
        mp.sendline("param set FENCE_TYPE 4")  # the uploaded zones only
        mp.sendline("param set FENCE_ACTION 4")  # brake or land
        mp.sendline("fence enable")
        mp.expect(r"Got COMMAND_ACK: DO_FENCE_ENABLE: ACCEPTED")
        mp.sendline("mode GUIDED")
        mp.expect("GUIDED>")
        mp.sendline("arm throttle")
        mp.expect("Armed")
        mp.sendline("takeoff 1.5")
        mp.expect(r"Got COMMAND_ACK: NAV_TAKEOFF: ACCEPTED")
        _wait_relative_alt(tmp_path / "mav.tlog", 1.4)
        # pitched 10 degrees nose down, thrust 0.5 (no climb): towards the north, until
        # GUID_TIMEOUT levels it (MAVProxy's ``velocity`` sets the FORCE bit, which this
        # plant refuses for now)
        mp.sendline("attitude 0.99619 0 -0.08716 0 0.5")
        mp.expect("Polygon fence breached")
        mp.expect("BRAKE>")
        mp.sendline("mode LAND")
        mp.expect("LAND>")
    finally:
        mp.terminate(force=True)
        mp.logfile.close()
    log = plant.out_path.read_text()
    assert "Invalid vertex count (2)" in log and "Mode BRAKE: geofence breached" in log, log
