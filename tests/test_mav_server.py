"""plant-sitl as a MAVLink vehicle, seen by a plain pymavlink client over real UDP."""

from __future__ import annotations

import math
import socket
import time

import mavclient
import pytest
from mavclient import recv

from plant_sitl.link import SO_TIMESTAMPNS, Link
from quadlink.mav import mavutil
from quadlink.signing import SigningSession
from tools.netutil import START_UP_WAIT_S, free_udp_ports, python_module_command, stop_process

mavlink = mavutil.mavlink
POSCTL = 3 << 16
OFFBOARD = 6 << 16


HOME = (35.6586, 139.7454, 40.0)  # --home of the module's vehicle: lat, lon (deg), alt AMSL (m)


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    """One plant process for the module: an offboard-style link pushing to ``api_port`` and a
    ground-station link that answers whoever talks to it on ``gcs_port``."""
    import subprocess

    bind_api, api_port, gcs_port = free_udp_ports(3)
    out = open(tmp_path_factory.mktemp("plant") / "plant.out", "w")  # noqa: SIM115
    proc = subprocess.Popen(
        python_module_command("plant_sitl", [
            "--mavlink", f"udpin:127.0.0.1:{bind_api}@127.0.0.1:{api_port}",
            "--mavlink", f"udpin:127.0.0.1:{gcs_port}", "--offboard-timeout", "0.3",
            "--home", f"{HOME[0]},{HOME[1]},{HOME[2]}"]),
        stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    api = mavutil.mavlink_connection(f"udpin:127.0.0.1:{api_port}", source_system=255)
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{gcs_port}", source_system=255)
    try:
        # a udpin socket learns where to send from what it gets; a cold start takes seconds
        assert api.wait_heartbeat(timeout=START_UP_WAIT_S) is not None, "no HEARTBEAT"
        yield proc, api, gcs
    finally:
        api.close()
        gcs.close()
        stop_process(proc, timeout_s=3.0)
        out.close()


def command(conn, cmd, *params, timeout_s=3.0, texts=None, seen=None):
    """Send a COMMAND_LONG to vehicle 1/1 and return the ACK's result (``mavclient.command``)."""
    return mavclient.command(conn, cmd, *params, timeout_s=timeout_s, texts=texts, seen=seen)


def stream_targets(conn, n, thrust=0.0, group=0):
    for _ in range(n):
        conn.mav.set_actuator_control_target_send(0, group, 1, 1, [0, 0, 0, thrust, 0, 0, 0, 0])
        time.sleep(0.01)


def test_discovered_as_px4_quadrotor_on_both_links(vehicle):
    _, api, gcs = vehicle
    hb = recv(api, "HEARTBEAT")
    assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == POSCTL
    gcs.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    assert recv(gcs, "HEARTBEAT").type == mavlink.MAV_TYPE_QUADROTOR


def test_streams_position_attitude_imu_at_rest(vehicle):
    _, api, _ = vehicle
    pos = recv(api, "LOCAL_POSITION_NED")
    assert abs(pos.z) < 1e-6 and abs(pos.vz) < 1e-6
    att = recv(api, "ATTITUDE_QUATERNION")
    assert att.q1 == pytest.approx(1.0)
    imu1 = recv(api, "HIGHRES_IMU")
    imu2 = recv(api, "HIGHRES_IMU")
    assert imu2.time_usec > imu1.time_usec  # simulated time moves on
    assert imu2.zacc == pytest.approx(-9.81, abs=1e-3)  # specific force at rest, body FRD
    assert recv(api, "EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def test_timesync_is_answered_with_the_clock_of_the_imu_stamps(vehicle):
    """As PX4: a request (tc1 = 0) comes back with ts1 echoed and tc1 = the vehicle's clock in
    ns, the clock HIGHRES_IMU is stamped with (what ``offboard --latency-ms auto`` relies on)."""
    _, api, _ = vehicle
    before = recv(api, "HIGHRES_IMU").time_usec
    api.mav.timesync_send(0, 123_456_789)
    reply = recv(api, "TIMESYNC", cond=lambda m: m.ts1 == 123_456_789)
    after = recv(api, "HIGHRES_IMU").time_usec
    assert before * 1000 <= reply.tc1 <= after * 1000


def test_message_interval_and_requests(vehicle):
    _, api, _ = vehicle
    imu = mavlink.MAVLINK_MSG_ID_HIGHRES_IMU
    assert command(api, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, imu, 20000) == 0
    seen = {}
    assert command(api, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, imu, seen=seen) == 0
    assert seen["MESSAGE_INTERVAL"].message_id == imu
    assert seen["MESSAGE_INTERVAL"].interval_us == 20000
    assert command(api, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, imu, 10000) == 0
    unsupported = mavlink.MAV_RESULT_UNSUPPORTED
    failed = mavlink.MAV_RESULT_FAILED  # PX4: no stream class for the id (test_mav_streams)
    assert command(api, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 10000) == failed
    avid = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    ok = mavlink.MAV_RESULT_ACCEPTED
    assert command(api, mavlink.MAV_CMD_REQUEST_MESSAGE, avid, seen=seen) == ok
    caps = seen["AUTOPILOT_VERSION"].capabilities
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2 and caps & 1024  # actuator target
    home = mavlink.MAVLINK_MSG_ID_HOME_POSITION
    assert command(api, mavlink.MAV_CMD_REQUEST_MESSAGE, home, seen=seen) == ok
    assert seen["HOME_POSITION"].latitude != 0
    assert command(api, mavlink.MAV_CMD_DO_SET_SERVO) == unsupported


def test_offboard_and_arming_refused_without_signal_then_ground_station_arms(vehicle):
    _, api, _ = vehicle
    custom = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    denied = mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # PX4's Commander::handle_command
    texts = []
    assert command(api, mavlink.MAV_CMD_DO_SET_MODE, custom, 6, 0, texts=texts) == denied
    assert not any("Switching to Offboard" in t for t in texts), texts  # only to component 190
    api.mav.srcComponent = 190  # MAV_COMP_ID_MISSIONPLANNER, as QGroundControl
    try:
        assert command(api, mavlink.MAV_CMD_DO_SET_MODE, custom, 6, 0, texts=texts) == denied
    finally:
        api.mav.srcComponent = 0
    assert "Switching to Offboard is currently not available" in texts, texts
    stream_targets(api, 10)
    assert command(api, mavlink.MAV_CMD_DO_SET_MODE, custom, 6, 0) == mavlink.MAV_RESULT_ACCEPTED
    assert recv(api, "HEARTBEAT").custom_mode == OFFBOARD
    time.sleep(0.5)  # longer than --offboard-timeout without a target
    assert command(api, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, texts=texts) == denied
    assert any("Arming denied: no offboard" in t for t in texts)
    assert command(api, mavlink.MAV_CMD_DO_SET_MODE, custom, 3, 0) == mavlink.MAV_RESULT_ACCEPTED
    assert command(api, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    armed = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    recv(api, "HEARTBEAT", cond=lambda m: m.base_mode & armed)
    pos = recv(api, "LOCAL_POSITION_NED")
    assert abs(pos.z) < 1e-3  # armed in POSCTL without sticks: stays on the ground
    assert command(api, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0) == mavlink.MAV_RESULT_ACCEPTED
    recv(api, "HEARTBEAT", cond=lambda m: not m.base_mode & armed)


def test_set_mode_is_answered_as_the_do_set_mode_px4_turns_it_into(vehicle):
    """MavlinkReceiver::handle_message_set_mode makes a MAV_CMD_DO_SET_MODE of it, which the
    commander answers: a COMMAND_ACK for 176."""
    _, api, _ = vehicle
    while api.recv_match(blocking=False) is not None:
        pass
    flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    api.mav.set_mode_send(1, flag, 3 << 16)  # POSCTL
    ack = recv(api, "COMMAND_ACK", cond=lambda m: m.command == mavlink.MAV_CMD_DO_SET_MODE)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED


def test_ground_stations_see_a_healthy_vehicle_at_its_configured_home(vehicle):
    """What MAVProxy and QGroundControl read to show a flyable vehicle: a 3-D GPS fix and the
    global position at ``--home``, a full battery (BATTERY_STATUS and SYS_STATUS), the landed
    state, HOME_POSITION on request."""
    _, api, _ = vehicle
    gps = recv(api, "GPS_RAW_INT")
    assert gps.fix_type == mavlink.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible >= 10
    assert (gps.lat * 1e-7, gps.lon * 1e-7) == pytest.approx(HOME[:2], abs=1e-5)
    assert gps.alt * 1e-3 == pytest.approx(HOME[2], abs=0.1)
    pos = recv(api, "GLOBAL_POSITION_INT")
    assert (pos.lat * 1e-7, pos.lon * 1e-7) == pytest.approx(HOME[:2], abs=1e-5)
    battery = recv(api, "BATTERY_STATUS", timeout_s=5.0)
    assert 95 <= battery.battery_remaining <= 100 and battery.voltages[0] > 4000
    status = recv(api, "SYS_STATUS")
    assert status.voltage_battery > 12_000 and 95 <= status.battery_remaining <= 100
    landed = recv(api, "EXTENDED_SYS_STATE", timeout_s=5.0)
    assert landed.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    seen = {}
    request = mavlink.MAV_CMD_REQUEST_MESSAGE
    home_id = mavlink.MAVLINK_MSG_ID_HOME_POSITION
    assert command(api, request, home_id, seen=seen) == mavlink.MAV_RESULT_ACCEPTED
    home = seen.get("HOME_POSITION") or recv(api, "HOME_POSITION")
    assert home.latitude * 1e-7 == pytest.approx(HOME[0], abs=1e-5)


def test_bad_home_is_explained():
    import subprocess

    done = subprocess.run(python_module_command("plant_sitl", ["--home", "95,0,0"]),
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2 and "latitude -89..89" in done.stderr, done.stderr
    done = subprocess.run(python_module_command("plant_sitl", ["--home", "1,2"]),
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2 and "LAT,LON,ALT" in done.stderr, done.stderr


def test_command_parameters_follow_their_mavlink_definitions(vehicle):
    """NaN is MAVLink's "unused": accepted where a command's definition lets the parameter be
    left out (MAVSDK fills every unset parameter with it), denied with the reason where it is
    required; infinity is never valid; an arming action other than 0 or 1 is unsupported (PX4)."""
    _, api, _ = vehicle
    nan, texts = math.nan, []
    arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    denied, accepted = mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_ACCEPTED
    assert command(api, arm, nan, *[nan] * 6, texts=texts) == denied
    assert command(api, arm, 1.0, math.inf, texts=texts) == denied
    assert command(api, arm, 0.5, texts=texts) == mavlink.MAV_RESULT_UNSUPPORTED  # as PX4
    assert command(api, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, nan, texts=texts) == denied
    assert not recv(api, "HEARTBEAT").base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    interval = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    attitude = mavlink.MAVLINK_MSG_ID_ATTITUDE
    assert command(api, interval, attitude, 100_000, *[nan] * 5) == accepted
    seen = {}
    request = mavlink.MAV_CMD_REQUEST_MESSAGE
    version = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    assert command(api, request, version, *[nan] * 6, seen=seen) == accepted
    recv(api, "AUTOPILOT_VERSION") if "AUTOPILOT_VERSION" not in seen else None
    assert command(api, mavlink.MAV_CMD_DO_SET_SERVO, 1, 1500) == mavlink.MAV_RESULT_UNSUPPORTED
    reasons = " | ".join(texts)  # invalid-input reports are rate-limited: the first is said
    for reason in ("Command 400 denied: param1 is required", "Unsupported ARM_DISARM param: 0.500"):
        assert reason in reasons, reasons


def test_bad_actuator_targets_are_refused_and_counted(vehicle):
    _, api, _ = vehicle
    before = recv(api, "SYS_STATUS").errors_count1
    stream_targets(api, 3, group=2)
    api.mav.set_actuator_control_target_send(0, 0, 1, 1, [0, 0, 0, math.nan, 0, 0, 0, 0])
    recv(api, "STATUSTEXT", cond=lambda m: "refused" in m.text)
    after = recv(api, "SYS_STATUS", timeout_s=3.0, cond=lambda m: m.errors_count1 > before)
    assert after.errors_count1 == before + 4


@pytest.mark.skipif(SO_TIMESTAMPNS is None, reason="kernel receive stamps are Linux-only")
def test_a_datagram_is_stamped_when_it_reached_the_socket_not_when_it_was_read():
    """The plant's latency and jitter figures use the kernel's receive stamp: a frame read 80 ms
    after it arrived still carries its arrival time."""
    port = free_udp_ports(1)[0]
    link = Link(f"udpin:127.0.0.1:{port}", 1, 1, {}, 1000)
    sender = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
    try:
        sent_s = time.time()
        sender.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        time.sleep(0.08)
        msg = link.recv_msg()
        read_s = time.time()
        assert msg is not None and msg.get_type() == "HEARTBEAT"
        assert abs(link.rx_wall_s - sent_s) < 0.02, link.rx_wall_s - sent_s
        assert read_s - link.rx_wall_s > 0.07
    finally:
        sender.close()
        link.close()


@pytest.mark.skipif(SO_TIMESTAMPNS is None, reason="kernel drop counts are Linux-only")
def test_datagrams_the_kernel_dropped_on_a_full_queue_are_counted():
    """What a flood pushes out of a full receive queue is lost before the vehicle sees it:
    the kernel's running count comes with the next datagram and is reported as 'queue full'."""
    port = free_udp_ports(1)[0]
    link = Link(f"udpin:127.0.0.1:{port}", 1, 1, {}, 1000)
    link.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # a few datagrams
    sender = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
    try:
        for _ in range(200):
            sender.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        read = 0
        while link.recv_msg() is not None:
            read += 1
        assert link.rejected()["queue full"] == 0  # not known until a datagram carries it
        sender.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        time.sleep(0.05)
        assert link.recv_msg() is not None
        assert 0 < read < 200 and link.rejected()["queue full"] == 200 - read
    finally:
        sender.close()
        link.close()


def test_a_forged_signed_frame_is_refused_before_decoding_and_counted_once():
    """With a key, a signed frame whose signature is wrong costs a hash and is counted once as
    forged; a frame signed with the key is accepted."""
    port = free_udp_ports(1)[0]
    key = bytes(range(32))
    link = Link(f"udpin:127.0.0.1:{port}", 1, 1, {}, 1000, signing=SigningSession(key))
    good = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
    bad = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
    try:
        good.setup_signing(key, sign_outgoing=True)
        bad.setup_signing(bytes(32), sign_outgoing=True)
        bad.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        time.sleep(0.05)
        assert link.recv_msg() is None
        assert (link.guard.forged, link.guard.unsigned, link.guard.replayed) == (1, 0, 0)
        good.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        time.sleep(0.05)
        msg = link.recv_msg()
        assert msg is not None and msg.get_type() == "HEARTBEAT"
        assert link.guard.forged == 1
    finally:
        good.close()
        bad.close()
        link.close()


def test_every_frame_of_a_multi_frame_datagram_is_handled_without_new_traffic():
    """A sender may pack several frames into one datagram (the plant itself does). After the
    first, the link reports the rest as buffered, so a poll takes them without waiting on the
    socket, which would not show them."""
    port = free_udp_ports(1)[0]
    link = Link(f"udpin:127.0.0.1:{port}", 1, 1, {}, 1000)
    chunks: list[bytes] = []

    class Sink:
        def write(self, buf):
            chunks.append(bytes(buf))

    enc = mavlink.MAVLink(Sink(), srcSystem=255, srcComponent=190)
    for _ in range(3):
        enc.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
        sender.sendto(b"".join(chunks), ("127.0.0.1", port))
        time.sleep(0.05)
        try:
            assert link.recv_msg().get_type() == "HEARTBEAT" and link.buffered
            assert [link.recv_msg().get_type() for _ in range(2)] == ["HEARTBEAT"] * 2
            assert link.recv_msg() is None and not link.buffered
        finally:
            link.close()


def test_a_stalled_vehicle_slips_its_schedule_instead_of_bursting(tmp_path):
    """SIGSTOP the plant for about 0.15 s (what a loaded host does to it, in one piece): on
    SIGCONT its clock resumes where it stopped instead of running the missed ticks off in a
    burst, so its vehicle time never gets ahead of the wall time since it resumed (plus
    MAX_LAG_S), and the slip is counted."""
    import json
    import signal
    import subprocess

    bind, port = free_udp_ports(2)
    stats = tmp_path / "stats.json"
    out = open(tmp_path / "plant.out", "w")  # noqa: SIM115
    proc = subprocess.Popen(
        python_module_command("plant_sitl", [
            "--mavlink", f"udpin:127.0.0.1:{bind}@127.0.0.1:{port}", "--stats", str(stats),
            "--rate", "HIGHRES_IMU=100"]),
        stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    try:
        assert conn.wait_heartbeat(timeout=START_UP_WAIT_S) is not None, "no HEARTBEAT"
        # well into the run loop (its wall-clock schedule set)
        before_us = recv(conn, "HIGHRES_IMU", 20, lambda m: m.time_usec >= 300_000).time_usec
        proc.send_signal(signal.SIGSTOP)
        time.sleep(0.1)
        # the last sample sent before the stop
        while (msg := conn.recv_match(type="HIGHRES_IMU", blocking=True, timeout=0.02)) is not None:
            before_us = max(before_us, msg.time_usec)
        resumed = time.monotonic()
        proc.send_signal(signal.SIGCONT)
        after_us, last_read = before_us, resumed
        while time.monotonic() - resumed < 0.3:
            msg = conn.recv_match(type="HIGHRES_IMU", blocking=True, timeout=0.05)
            if msg is not None:
                after_us, last_read = max(after_us, msg.time_usec), time.monotonic()
        # every sample read was sent by then: a burst would put the vehicle 0.12 s further on
        ahead_s = (after_us - before_us) * 1e-6 - (last_read - resumed)
        assert after_us > before_us and ahead_s <= 0.03, ahead_s  # MAX_LAG_S + 28 ms of margin
    finally:
        conn.close()
        stop_process(proc, timeout_s=5.0)
        out.close()
    report = json.loads(stats.read_text())
    assert report["slips"] >= 1 and report["slipped_s"] >= 0.09, report
    assert "slips" in (tmp_path / "plant.out").read_text()


def _param_values(conn, count_hint: int = 0, timeout_s: float = 5.0) -> dict:
    """PARAM_VALUEs after a PARAM_REQUEST_LIST, by name (value, type, count, index)."""
    while conn.recv_match(blocking=False) is not None:  # what queued up while nobody read
        pass
    conn.mav.param_request_list_send(1, 1)
    seen, deadline = {}, time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
        if m is not None:
            seen[m.param_id] = m
            if len(seen) == m.param_count:
                return seen
    pytest.fail(f"only {len(seen)} PARAM_VALUEs")


def _param_set(conn, name: str, value: float, kind: int):
    while conn.recv_match(blocking=False) is not None:
        pass
    conn.mav.param_set_send(1, 1, name.encode(), value, kind)
    return recv(conn, "PARAM_VALUE", timeout_s=5.0, cond=lambda m: m.param_id == name)


def test_parameters_are_listed_read_and_set_as_the_param_protocol_says(vehicle):
    """Every PARAM_VALUE carries the full count and its own index (all indices once); names
    are unique and at most 16 characters; a set takes effect and is echoed; a read-only, an
    out-of-range or a wrongly typed set is answered with the unchanged value; INT32 values
    travel byte-wise (PX4)."""
    import struct

    _, api, _ = vehicle
    real, int32 = mavlink.MAV_PARAM_TYPE_REAL32, mavlink.MAV_PARAM_TYPE_INT32
    params = _param_values(api)
    count = next(iter(params.values())).param_count
    assert sorted(m.param_index for m in params.values()) == list(range(count)) and count >= 25
    assert all(len(name) <= 16 for name in params)
    sys_id = params["MAV_SYS_ID"]
    assert sys_id.param_type == int32
    assert struct.unpack("<i", struct.pack("<f", sys_id.param_value))[0] == 1
    assert _param_set(api, "MPC_TKO_SPEED", 1.7, real).param_value == pytest.approx(1.7)
    assert _param_values(api)["MPC_TKO_SPEED"].param_value == pytest.approx(1.7)
    hover = params["MPC_THR_HOVER"].param_value
    assert _param_set(api, "MPC_THR_HOVER", 0.9, real).param_value == pytest.approx(hover)
    assert _param_set(api, "MPC_TKO_SPEED", 50.0, real).param_value == pytest.approx(1.7)
    assert _param_set(api, "MPC_TKO_SPEED", 1.0, int32).param_value == pytest.approx(1.7)
    api.mav.param_request_read_send(1, 1, b"", params["MIS_TAKEOFF_ALT"].param_index)
    read = recv(api, "PARAM_VALUE", cond=lambda m: m.param_id == "MIS_TAKEOFF_ALT")
    assert read.param_value == pytest.approx(2.5)
