"""What each link streams from the start, and how stream requests are answered, per firmware:
plant-sitl as PX4 (link modes, release tables, the HIGHRES_IMU cap) and as ArduCopter 4.5 (a
board without HIGHRES_IMU, RAW_IMU and SCALED_IMU), seen by plain pymavlink clients over real
UDP and TCP; and the offboard checking the rates before it arms. Rates are counted on the
vehicle's own stamps, so a slow host changes none of them."""

from __future__ import annotations

import subprocess
import time

import mavclient
import pytest

from quadlink.mav import mavutil
from tools.demo import fly_loopback, read_csv
from tools.netutil import (
    START_UP_WAIT_S,
    free_udp_ports,
    python_module_command,
    stop_process,
)

mavlink = mavutil.mavlink
WAIT_S = 30.0  # wall bound of anything simulated (a machine 5x slower)
STAMPED = {"time_usec": 1e-6, "time_boot_ms": 1e-3}


def vehicle_s(msg) -> float | None:
    for field, scale in STAMPED.items():
        value = getattr(msg, field, None)
        if value is not None:
            return int(value) * scale
    return None


def rates_hz(conns: dict, window_s: float) -> dict[str, dict[str, float]]:
    """Messages per vehicle second by type on each connection, over ``window_s`` of vehicle
    time (the clock: the newest stamp any message of that connection carried)."""
    counts = {name: {} for name in conns}
    start = {name: None for name in conns}
    now = {name: None for name in conns}
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        idle = True
        for name, conn in conns.items():
            msg = conn.recv_match(blocking=False)
            if msg is None:
                continue
            idle = False
            stamp = vehicle_s(msg)
            if stamp is not None:
                now[name] = max(stamp, now[name] or stamp)
                start[name] = start[name] if start[name] is not None else now[name]
            if start[name] is not None and now[name] - start[name] < window_s:
                kind = msg.get_type()
                counts[name][kind] = counts[name].get(kind, 0) + 1
        if all(s is not None and now[n] - s >= window_s for n, s in start.items()):
            return {n: {k: c / window_s for k, c in counts[n].items()} for n in conns}
        if idle:
            time.sleep(0.001)
    pytest.fail(f"no {window_s} s of vehicle time within {WAIT_S} s")


def command(conn, cmd, *params, seen=None):
    """COMMAND_LONG to 1/1; the ACK's result (other messages by type into ``seen``)."""
    return mavclient.command(conn, cmd, *params, timeout_s=WAIT_S, seen=seen)


@pytest.fixture(scope="module")
def px4(tmp_path_factory):
    """plant-sitl as PX4 1.14 with three links: one without a mode (onboard), the SITL
    ground-station mode and plain NORMAL, each pushing to its own client."""
    binds = free_udp_ports(3)
    listens = free_udp_ports(3)
    modes = {"onboard": "", "gcs": "#mode=gcs", "normal": "#mode=normal"}
    args = ["--px4-version", "1.14"]
    for (bind, listen), suffix in zip(zip(binds, listens, strict=True), modes.values(),
                                      strict=True):  # fmt: skip
        args += ["--mavlink", f"udpin:127.0.0.1:{bind}@127.0.0.1:{listen}{suffix}"]
    out = open(tmp_path_factory.mktemp("px4") / "plant.out", "w")  # noqa: SIM115
    proc = subprocess.Popen(python_module_command("plant_sitl", args), stdout=out,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)  # fmt: skip
    conns = {
        mode: mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
        for mode, port in zip(modes, listens, strict=True)
    }
    try:
        for conn in conns.values():
            assert conn.wait_heartbeat(timeout=START_UP_WAIT_S) is not None, "no HEARTBEAT"
        yield conns
    finally:
        for conn in conns.values():
            conn.close()
        stop_process(proc, timeout_s=3.0)
        out.close()


def test_px4_links_stream_their_modes_defaults(px4):
    """PX4 1.14's ONBOARD and NORMAL tables (``Mavlink::configure_streams_to_default``), the
    ground-station link with PX4 SITL's 50 Hz overrides (``px4-rc.mavlink``)."""
    rates = rates_hz(px4, 2.0)
    onboard, gcs, normal = rates["onboard"], rates["gcs"], rates["normal"]
    expected = {"HIGHRES_IMU": 50, "ATTITUDE_QUATERNION": 50, "LOCAL_POSITION_NED": 30,
                "ATTITUDE": 100, "ODOMETRY": 30, "ALTITUDE": 10, "VFR_HUD": 10,
                "GLOBAL_POSITION_INT": 50, "SYS_STATUS": 5, "EXTENDED_SYS_STATE": 5}  # fmt: skip
    for name, hz in expected.items():
        assert onboard.get(name, 0) == pytest.approx(hz, rel=0.1), (name, onboard)
    assert "SYSTEM_TIME" in onboard and "ACTUATOR_CONTROL_TARGET" not in onboard  # 1.14
    for name in ("LOCAL_POSITION_NED", "ATTITUDE_QUATERNION", "ATTITUDE", "GLOBAL_POSITION_INT"):
        assert gcs.get(name, 0) == pytest.approx(50, rel=0.1), (name, gcs)
    assert gcs.get("VFR_HUD", 0) == pytest.approx(4, rel=0.3)
    for links in (gcs, normal):
        assert not {"HIGHRES_IMU", "ODOMETRY", "SYSTEM_TIME"} & set(links), links
    assert normal.get("ATTITUDE_QUATERNION", 0) == pytest.approx(10, rel=0.15), normal
    assert normal.get("ATTITUDE", 0) == pytest.approx(15, rel=0.15), normal


def test_px4_answers_stream_requests_as_px4(px4):
    """``MavlinkReceiver::set_message_interval``: HEARTBEAT and ids without a stream FAILED,
    0 the mode's default; ``handle_request_message_command``: unknown DENIED; HIGHRES_IMU no
    faster than IMU_INTEG_RATE (200 Hz)."""
    api = px4["onboard"]
    interval, request = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE
    failed, denied = mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_DENIED
    assert command(api, interval, mavlink.MAVLINK_MSG_ID_HEARTBEAT, 100_000) == failed
    assert command(api, interval, mavlink.MAVLINK_MSG_ID_RAW_IMU, 100_000) == failed
    assert command(api, interval, mavlink.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET, 0) == failed
    assert command(api, request, 9999) == denied
    assert command(api, request, mavlink.MAVLINK_MSG_ID_RAW_IMU) == denied
    imu = mavlink.MAVLINK_MSG_ID_HIGHRES_IMU
    assert command(api, interval, imu, 1000) == mavlink.MAV_RESULT_ACCEPTED  # 1 kHz asked
    mavclient.drain(api)
    assert rates_hz({"api": api}, 1.0)["api"]["HIGHRES_IMU"] == pytest.approx(200, rel=0.05)
    assert command(api, interval, imu, 0) == mavlink.MAV_RESULT_ACCEPTED  # the default again
    seen = {}
    assert command(api, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, imu, seen=seen) == 0
    reply = seen.get("MESSAGE_INTERVAL") or mavclient.recv(api, "MESSAGE_INTERVAL")
    assert reply.interval_us == 20_000  # ONBOARD's 50 Hz


def test_ardupilot_board_without_highres_imu(tmp_path):
    """ArduCopter 4.5 on a 1 MB board: nothing but HEARTBEAT until asked; HIGHRES_IMU FAILED
    (no ``ap_message``: ``GCS_MAVLINK::set_message_interval``, ``handle_command_request_message``),
    as ALTITUDE (ArduPilot has none); RAW_IMU in RAW_SENSORS and SCALED_IMU by interval, in mG
    and mrad/s; interval 0: the group's rate, FAILED for a message in no group; intervals
    below 3 ms capped at 0.8 x SCHED_LOOP_RATE."""
    with mavclient.ardupilot_plant(tmp_path / "plant.out", ["--no-highres-imu"], WAIT_S) as conn:
        interval, request = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAV_CMD_REQUEST_MESSAGE
        failed, ok = mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_ACCEPTED
        seen: dict = {}
        imu, raw, scaled = (mavlink.MAVLINK_MSG_ID_HIGHRES_IMU, mavlink.MAVLINK_MSG_ID_RAW_IMU,
                            mavlink.MAVLINK_MSG_ID_SCALED_IMU)  # fmt: skip
        assert command(conn, interval, imu, 10_000, seen=seen) == failed
        assert command(conn, request, imu, seen=seen) == failed
        assert command(conn, interval, mavlink.MAVLINK_MSG_ID_ALTITUDE, 10_000, seen=seen) == failed
        assert set(seen) <= {"HEARTBEAT"}, seen  # nothing streamed on its own
        conn.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_RAW_SENSORS, 20, 1)
        msg = mavclient.recv(conn, "RAW_IMU", WAIT_S)
        assert msg.zacc == pytest.approx(-1000, abs=2) and msg.xgyro == 0  # mG at rest
        assert command(conn, interval, scaled, 20_000) == ok
        assert mavclient.recv(conn, "SCALED_IMU", WAIT_S).zacc == pytest.approx(-1000, abs=2)
        assert command(conn, interval, raw, 0) == ok  # its group's 20 Hz
        assert command(conn, interval, scaled, 0) == failed  # in no group: no default
        quaternion = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
        assert command(conn, interval, quaternion, 1000) == ok  # 1 kHz: 4.5 accepts, caps
        mavclient.drain(conn)
        rate = rates_hz({"c": conn}, 1.0)["c"]
        assert rate["ATTITUDE_QUATERNION"] == pytest.approx(1000 / 3, rel=0.05), rate
        assert rate["RAW_IMU"] == pytest.approx(20, rel=0.1)
        assert rate["SCALED_IMU"] == pytest.approx(50, rel=0.1)  # the FAILED 0 changed nothing


SHORT_HOVER = {"altitude_m": 0.5, "hold_s": 1.0, "t_takeoff_s": 0.3, "climb_s": 1.0}


def test_offboard_refuses_a_vehicle_without_highres_imu_before_anything_spins(tmp_path):
    run = fly_loopback(tmp_path, "hover", SHORT_HOVER, ["--no-highres-imu"],
                       offboard_args=["--output=rates"], timeout_s=120,
                       autopilot="ardupilot")  # fmt: skip
    out = run.offboard_out.read_text()
    assert run.offboard_rc == 1, run.output()
    assert "refused HIGHRES_IMU at 100 Hz: MAV_RESULT_FAILED" in out, out
    assert "nothing was armed" in out and "1 MB of flash" in out
    assert "Armed" not in run.plant_out.read_text()


def test_offboard_measures_the_streams_and_refuses_a_rate_px4_cannot_give(tmp_path):
    """300 Hz asked of PX4: accepted, but HIGHRES_IMU comes at IMU_INTEG_RATE's 200 Hz; the
    offboard says what it measured and stops before OFFBOARD."""
    run = fly_loopback(tmp_path, "hover", SHORT_HOVER, ["--lockstep"],
                       offboard_args=["--rate-hz=300"], timeout_s=120)  # fmt: skip
    out = run.offboard_out.read_text()
    assert run.offboard_rc == 1, run.output()
    assert "HIGHRES_IMU below the 300 Hz asked" in out, out
    assert "HIGHRES_IMU 200.0 Hz" in out and "IMU_INTEG_RATE" in out
    assert "ATTITUDE_QUATERNION 3" in out  # the others came at about 300 Hz (3 ms ticks: 333)
    truth = read_csv(run.truth_log)
    assert max(truth["armed"]) == 0
