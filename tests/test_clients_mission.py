"""Missions flown by the real clients as their documentation writes them: MAVSDK 4 (the native
binding) on the PX4 flavour, the mission example (upload, return after the mission, arm,
start, progress to the end, back home and disarmed) and mission_raw's upload and download;
dronekit2 on the ArduPilot flavour, DroneKit's mission example (clear, add, upload, download,
home_location, AUTO, ``commands.next`` to the end); MAVProxy's ``wp load``, ``wp list``,
``wp set`` and ``mode auto``. Each flight a few metres, short holds."""

from __future__ import annotations

import asyncio
import math
import sys
import time

import dronekit
import mavsdk.asyncio as mavsdk
import pexpect
import pytest
from clientwait import STEP_S, until
from dronekit import Command, VehicleMode
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.plugins.mission import MissionItem, MissionPlan
from mavsdk.plugins.mission_raw import MissionItem as RawItem

from quadlink.mav import mavutil
from tools.demo import ardupilot_links, plant_links, wait_for_text
from tools.netutil import START_UP_WAIT_S, free_tcp_port

HOME = (47.397742, 8.545594, 488.0)  # the plant's default home (PX4 SITL's)
M_PER_DEG_LAT = 6_378_137.0 * math.pi / 180.0


def _north_east(north_m: float, east_m: float) -> tuple[float, float]:
    """Latitude and longitude ``north_m``, ``east_m`` from home."""
    lat = HOME[0] + north_m / M_PER_DEG_LAT
    lon = HOME[1] + east_m / (M_PER_DEG_LAT * math.cos(math.radians(HOME[0])))
    return lat, lon


def _item(north_m: float, east_m: float, alt_m: float, speed_m_s: float) -> MissionItem:
    """A MissionItem as MAVSDK's mission example builds one (stop at it, no camera)."""
    lat, lon = _north_east(north_m, east_m)
    nan = float("nan")
    return MissionItem(lat, lon, alt_m, speed_m_s, False, nan, nan, MissionItem.CameraAction.NONE,
                       nan, nan, nan, nan, nan, MissionItem.VehicleAction.NONE)  # fmt: skip


async def _connect(sdk, port: int):
    await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    system = await sdk.first_autopilot(timeout_s=STEP_S)
    assert system is not None, "MAVSDK discovered no autopilot"
    return system


async def _mission_flight(port: int) -> dict:
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(config) as sdk:
        system = await _connect(sdk, port)
        telemetry, action, mission = (
            TelemetryAsync(system),
            ActionAsync(system),
            MissionAsync(system),
        )
        async for health in telemetry.subscribe_health():  # MAVSDK's own first loop
            if health.is_global_position_ok and health.is_home_position_ok:
                break
        plan = MissionPlan([_item(0.0, 0.0, 2.0, 2.0), _item(3.0, 0.0, 2.0, 2.0),
                            _item(3.0, 3.0, 2.0, 2.0)])  # fmt: skip
        await mission.set_return_to_launch_after_mission(True)
        await mission.upload_mission(plan)
        downloaded = await mission.download_mission()
        await action.arm()
        await mission.start_mission()
        seen = []
        async for progress in mission.subscribe_mission_progress():
            seen.append((progress.current, progress.total))
            if progress.current == progress.total:
                break
        modes = []
        async for mode in telemetry.subscribe_flight_mode():
            modes.append(mode.name)
            if mode.name in ("RETURN_TO_LAUNCH", "LAND"):
                break
        async for armed in telemetry.subscribe_armed():
            if not armed:
                break
        async for p in telemetry.subscribe_position_velocity_ned():
            landed = (p.position.north_m, p.position.east_m, p.position.down_m)
            break
        return {"progress": seen, "modes": modes, "landed": landed,
                "downloaded": downloaded.mission_items}  # fmt: skip


def test_mavsdk_mission_example_flies_to_the_end_and_returns(spawn, ports):
    plant = spawn("plant_sitl", [arg for url in plant_links(ports) for arg in ("--mavlink", url)],
                  "plant")  # fmt: skip
    got = asyncio.run(asyncio.wait_for(_mission_flight(ports[1]), 4 * STEP_S))
    out = plant.out_path.read_text()
    assert got["progress"][-1] == (3, 3), got
    assert [c for c, _ in got["progress"]] == sorted(c for c, _ in got["progress"]), got
    assert len(got["downloaded"]) == 3
    assert got["downloaded"][1].latitude_deg == pytest.approx(_north_east(3.0, 0.0)[0], abs=1e-7)
    assert "Mode AUTO.MISSION" in out and "Mode AUTO.RTL" in out and "Disarmed: landed" in out
    assert math.hypot(*got["landed"][:2]) < 0.5, got  # back home
    assert abs(got["landed"][2]) < 0.1, got


async def _raw_round_trip(port: int):
    config = mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
    async with mavsdk.Mavsdk(config) as sdk:
        system = await _connect(sdk, port)
        raw = MissionRawAsync(system)
        items = []
        for seq, (north, east) in enumerate(((0.0, 0.0), (4.0, 0.0), (4.0, 4.0))):
            lat, lon = _north_east(north, east)
            items.append(RawItem(seq, 6, 16, int(seq == 0), 1, 0.0, 1.0, 0.0, float("nan"),
                                 round(lat * 1e7), round(lon * 1e7), 3.0, 0))  # fmt: skip
        items.append(RawItem(3, 2, 20, 0, 1, 0.0, 0.0, 0.0, 0.0, 0, 0, 0.0, 0))
        await raw.upload_mission(items)
        return items, await raw.download_mission()


def test_mavsdk_mission_raw_upload_and_download(spawn, ports):
    spawn("plant_sitl", [arg for url in plant_links(ports) for arg in ("--mavlink", url)], "plant")
    sent, got = asyncio.run(asyncio.wait_for(_raw_round_trip(ports[1]), 2 * STEP_S))
    assert [(i.seq, i.frame, i.command, i.x, i.y) for i in got] == [
        (i.seq, i.frame, i.command, i.x, i.y) for i in sent
    ]
    assert got[0].current == 1 and got[1].z == pytest.approx(3.0)


# --- DroneKit on the ArduPilot flavour -----------------------------------------------------------
def _dronekit_mission(port: int) -> dict:
    """DroneKit's mission example (``examples/mission_basic``), shortened to a few metres."""
    vehicle = dronekit.connect(f"tcp:127.0.0.1:{port}", wait_ready=True, heartbeat_timeout=STEP_S)
    try:
        cmds = vehicle.commands
        cmds.download()
        cmds.wait_ready()
        home = vehicle.home_location
        rel = mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
        wp = mavutil.mavlink.MAV_CMD_NAV_WAYPOINT
        cmds.clear()
        cmds.add(Command(0, 0, 0, rel, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0,
                         0, 0, 2))  # fmt: skip
        for north, east in ((3.0, 0.0), (3.0, 3.0)):
            lat, lon = _north_east(north, east)
            cmds.add(Command(0, 0, 0, rel, wp, 0, 0, 0, 0, 0, 0, lat, lon, 2))
        cmds.add(Command(0, 0, 0, rel, mavutil.mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0,
                         0, 0, 0))  # fmt: skip
        cmds.upload()
        cmds.download()
        cmds.wait_ready()
        uploaded = [(c.command, round(c.x, 6), round(c.y, 6)) for c in cmds]
        # arm_and_takeoff, as the example
        until(lambda: vehicle.is_armable, "is_armable")
        vehicle.mode = VehicleMode("GUIDED")
        until(lambda: vehicle.mode.name == "GUIDED", "GUIDED")
        vehicle.armed = True
        until(lambda: vehicle.armed, "armed")
        vehicle.simple_takeoff(2)
        until(lambda: vehicle.location.global_relative_frame.alt >= 2 * 0.95, "the take-off")
        vehicle.commands.next = 0
        vehicle.mode = VehicleMode("AUTO")
        nexts = []
        deadline = time.monotonic() + 2 * STEP_S
        while vehicle.armed and time.monotonic() < deadline:
            if not nexts or nexts[-1] != vehicle.commands.next:
                nexts.append(vehicle.commands.next)
            time.sleep(0.2)
        return {"home": (home.lat, home.lon), "uploaded": uploaded, "nexts": nexts,
                "armed": vehicle.armed, "mode": vehicle.mode.name,
                "landed": vehicle.location.local_frame}  # fmt: skip
    finally:
        vehicle.close()


def test_dronekit_mission_example_on_ardupilot(spawn, ports, tmp_path):
    tcp = free_tcp_port()
    links = [a for u in ardupilot_links(tcp, ports) for a in ("--mavlink", u)]
    plant = spawn("plant_sitl", ["--autopilot", "ardupilot", *links], "plant")
    wait_for_text(plant.out_path, "listening on", START_UP_WAIT_S, plant)
    got = _dronekit_mission(tcp)
    out = plant.out_path.read_text()
    assert got["home"] == pytest.approx(HOME[:2], abs=1e-5)  # item 0, in float32 MISSION_ITEM
    assert [c for c, _, _ in got["uploaded"]] == [22, 16, 16, 21]
    assert got["uploaded"][1][1] == pytest.approx(_north_east(3.0, 0.0)[0], abs=1e-5)
    assert got["nexts"][-1] == 4 and got["nexts"] == sorted(got["nexts"]), got
    assert not got["armed"] and got["mode"] == "AUTO", got
    assert "Reached command #2" in out and "Mission: 4 Land" in out, out
    assert "Disarmed: landed" in out
    north, east = got["landed"].north, got["landed"].east
    assert math.hypot(north - 3.0, east - 3.0) < 1.0, got  # landed at the last waypoint


# --- MAVProxy ------------------------------------------------------------------------------------
def _qgc_wpl(path, items) -> None:
    """A QGC WPL 110 file (MAVProxy's ``wp save`` format): index, current, frame, command,
    params 1-4, latitude, longitude, altitude, autocontinue."""
    lines = ["QGC WPL 110"]
    for i, (frame, command, lat, lon, alt) in enumerate(items):
        fields = [i, int(i == 0), frame, command, 0, 0, 0, 0, f"{lat:.8f}", f"{lon:.8f}", alt, 1]
        lines.append("\t".join(str(f) for f in fields))
    path.write_text("\n".join(lines) + "\n")


def test_mavproxy_wp_load_list_set_and_mode_auto(spawn, tmp_path):
    port = free_tcp_port()
    args = ["--autopilot", "ardupilot", "--mavlink", f"tcpin:127.0.0.1:{port}"]
    plant = spawn("plant_sitl", args, "plant")
    wait_for_text(plant.out_path, "listening on", START_UP_WAIT_S, plant)
    plan = tmp_path / "mission.txt"
    (n1, e1), (n2, e2) = _north_east(3.0, 0.0), _north_east(3.0, 3.0)
    items = [(0, 16, HOME[0], HOME[1], HOME[2]), (3, 22, 0.0, 0.0, 2.0), (3, 16, n1, e1, 2.0),
             (3, 16, n2, e2, 2.0), (3, 21, 0.0, 0.0, 0.0)]  # fmt: skip
    _qgc_wpl(plan, items)
    mp = pexpect.spawn(
        sys.executable,
        ["-m", "MAVProxy.mavproxy", f"--master=tcp:127.0.0.1:{port}",
         f"--state-basedir={tmp_path}", "--default-modules=param,mode,cmdlong,arm,wp"],
        encoding="utf-8", timeout=STEP_S, logfile=open(tmp_path / "mavproxy.out", "w"),  # noqa: SIM115
    )  # fmt: skip
    try:
        mp.expect(r"STABILIZE> Mode STABILIZE")
        mp.expect(r"Received (\d+) parameters")
        mp.sendline("wp list")
        mp.expect(r"16 0 (47\.\d+) (8\.\d+) (\d+\.\d+) p1")  # only home: ArduPilot's item 0
        assert float(mp.match.group(1)) == pytest.approx(HOME[0], abs=1e-6)
        mp.sendline(f"wp load {plan}")
        mp.expect(r"Sent all 5 waypoints")
        mp.sendline("wp list")
        mp.expect(r"Requesting 5 waypoints")
        mp.expect(r"21 3 0\.0+ 0\.0+ 0\.0+ p1")  # the LAND, last of the five
        mp.sendline("wp set 2")
        mp.expect(r"waypoint 2")
        mp.sendline("wp set 1")
        mp.expect(r"waypoint 1")
        mp.sendline("mode GUIDED")
        mp.expect("GUIDED>")
        mp.sendline("arm throttle")
        mp.expect(r"Armed")
        mp.sendline("mode AUTO")
        mp.expect("AUTO>")
        mp.expect(r"waypoint 4", timeout=2 * STEP_S)
        mp.expect(r"Disarmed", timeout=STEP_S)
    finally:
        mp.terminate(force=True)
        mp.logfile.close()
    out = plant.out_path.read_text()
    assert "Flight plan received" in out and "Mission: 1 Takeoff" in out, out
    assert "Reached command #2" in out and "Reached command #3" in out, out
    assert "Disarmed: landed" in out, out
