"""The mission protocol (plant_sitl.mission_protocol) seen by a plain pymavlink ground station:
uploads and downloads of missions, fences and rally points with both item kinds, partial writes,
clearing, wrong sequence numbers, re-requests, time-outs and bad items, as PX4 and ArduPilot
answer them."""

from __future__ import annotations

import math
import subprocess
import time

import mavclient
import pytest
from mavclient import drain, recv

from quadlink.mav import mavlink, mavutil
from tools.netutil import free_udp_ports, python_module_command, stop_process

HOME = (35.6586, 139.7454, 40.0)
WP = mavlink.MAV_CMD_NAV_WAYPOINT
REL_INT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
MISSION, FENCE, RALLY = (mavlink.MAV_MISSION_TYPE_MISSION, mavlink.MAV_MISSION_TYPE_FENCE,
                         mavlink.MAV_MISSION_TYPE_RALLY)  # fmt: skip
REQUESTS = ["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"]


@pytest.fixture(scope="module")
def px4(tmp_path_factory):
    """A PX4-flavoured plant and a ground-station client on its UDP link."""
    (port,) = free_udp_ports(1)
    out = open(tmp_path_factory.mktemp("px4") / "plant.out", "w")  # noqa: SIM115
    proc = subprocess.Popen(
        python_module_command("plant_sitl", [
            "--mavlink", f"udpin:127.0.0.1:{port}", "--home", ",".join(map(str, HOME))]),
        stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    gcs = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255)
    try:
        deadline = time.monotonic() + 20
        while gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5) is None:
            gcs.mav.heartbeat_send(6, 8, 0, 0, 0)  # a udpin link learns its peer from traffic
            assert time.monotonic() < deadline, "no HEARTBEAT from the plant"
        yield gcs
    finally:
        gcs.close()
        stop_process(proc, timeout_s=3.0)
        out.close()


@pytest.fixture(scope="module")
def ardupilot(tmp_path_factory):
    """An ArduCopter-flavoured plant over TCP and a client on it."""
    path = tmp_path_factory.mktemp("ap") / "plant.out"
    with mavclient.ardupilot_plant(path, ["--home", ",".join(map(str, HOME))]) as conn:
        yield conn


def wp(i: int, lat_deg: float = HOME[0], lon_deg: float = HOME[1], alt_m: float = 5.0):
    """A waypoint's fields (frame, command, params 1-4, lat, lon, alt), ``i`` metres north."""
    return (REL_INT, WP, 0.0, 1.0, 0.0, 0.0, lat_deg + i * 9e-6, lon_deg, alt_m)


def send_item(conn, seq, item, mission_type=MISSION, as_int=True, current=0, target=1):
    frame, cmd, p1, p2, p3, p4, x, y, z = item
    if as_int:
        frame = {REL: REL_INT}.get(frame, frame)
        geodetic = frame in (REL_INT, mavlink.MAV_FRAME_GLOBAL_INT)
        xi, yi = (round(x * 1e7), round(y * 1e7)) if geodetic else (int(x), int(y))
        conn.mav.mission_item_int_send(target, 1, seq, frame, cmd, current, 1, p1, p2, p3, p4,
                                       xi, yi, z, mission_type)  # fmt: skip
    else:
        frame = {REL_INT: REL}.get(frame, frame)
        conn.mav.mission_item_send(target, 1, seq, frame, cmd, current, 1, p1, p2, p3, p4,
                                   x, y, z, mission_type)  # fmt: skip


def upload(conn, items, mission_type=MISSION, as_int=True, texts=None, timeout_s=10.0):
    """Upload ``items`` as a ground station does, answering each request; returns the
    MISSION_ACK's result and the kinds of request the vehicle sent."""
    drain(conn)
    conn.mav.mission_count_send(1, 1, len(items), mission_type)
    kinds = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=[*REQUESTS, "STATUSTEXT"], blocking=True, timeout=0.2)
        if msg is None:
            continue
        if msg.get_type() == "STATUSTEXT":
            if texts is not None:
                texts.append(msg.text)
            continue
        if msg.get_type() == "MISSION_ACK":
            return msg.type, kinds
        kinds.append(msg.get_type())
        assert msg.mission_type == mission_type
        send_item(conn, msg.seq, items[msg.seq], mission_type, as_int)
    pytest.fail("no MISSION_ACK for the upload")


def download(conn, mission_type=MISSION, as_int=True):
    """The list of ``mission_type`` as a ground station downloads it (MISSION_ITEM(_INT)s)."""
    drain(conn)
    conn.mav.mission_request_list_send(1, 1, mission_type)
    count = recv(conn, "MISSION_COUNT", 5.0, lambda m: m.mission_type == mission_type).count
    kind = "MISSION_ITEM_INT" if as_int else "MISSION_ITEM"
    got = []
    for seq in range(count):
        for _ in range(5):
            if as_int:
                conn.mav.mission_request_int_send(1, 1, seq, mission_type)
            else:
                conn.mav.mission_request_send(1, 1, seq, mission_type)
            msg = conn.recv_match(type=kind, blocking=True, timeout=1.0)
            if msg is not None and msg.seq == seq:
                got.append(msg)
                break
        else:
            pytest.fail(f"no {kind} {seq}")
    conn.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED, mission_type)
    return got


# --- PX4 ------------------------------------------------------------------------------------------
def test_px4_uploads_and_downloads_a_mission_of_int_items(px4):
    items = [wp(i) for i in range(3)]
    result, kinds = upload(px4, items)
    assert result == mavlink.MAV_MISSION_ACCEPTED
    assert kinds[1:] == ["MISSION_REQUEST_INT"] * 2  # after an INT item, PX4 asks in INT
    got = download(px4)
    assert [m.seq for m in got] == [0, 1, 2]
    for m, item in zip(got, items, strict=True):
        assert (m.frame, m.command) == (REL_INT, WP)
        assert m.x == round(item[6] * 1e7) and m.y == round(item[7] * 1e7)  # exact
        assert m.z == pytest.approx(5.0) and m.param2 == pytest.approx(1.0)
    assert [m.current for m in got] == [1, 0, 0]


def test_px4_legacy_items_fence_and_rally_and_clear_all(px4):
    items = [(REL, WP, 0.0, 0.0, 0.0, 0.0, HOME[0] + i * 1e-5, HOME[1], 4.0) for i in range(2)]
    result, kinds = upload(px4, items, as_int=False)
    assert result == mavlink.MAV_MISSION_ACCEPTED and kinds[-1] == "MISSION_REQUEST"
    got = download(px4, as_int=False)
    assert [m.frame for m in got] == [REL, REL]  # the float variant of the frame
    assert got[1].x == pytest.approx(HOME[0] + 1e-5, abs=1e-5)
    vertex = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    square = [(REL_INT, vertex, 4.0, 0, 0, 0, HOME[0] + dn * 1e-4, HOME[1] + de * 1e-4, 0.0)
              for dn, de in ((1, 1), (1, -1), (-1, -1), (-1, 1))]  # fmt: skip
    assert upload(px4, square, FENCE)[0] == mavlink.MAV_MISSION_ACCEPTED
    rally = [(REL_INT, mavlink.MAV_CMD_NAV_RALLY_POINT, 0, 0, 0, 0, HOME[0], HOME[1], 10.0)]
    assert upload(px4, rally, RALLY)[0] == mavlink.MAV_MISSION_ACCEPTED
    fence = download(px4, FENCE)
    assert [m.command for m in fence] == [vertex] * 4 and fence[0].param1 == 4.0
    assert [m.command for m in download(px4, RALLY)] == [mavlink.MAV_CMD_NAV_RALLY_POINT]
    drain(px4)
    px4.mav.mission_clear_all_send(1, 1, mavlink.MAV_MISSION_TYPE_ALL)
    ack = recv(px4, "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert ack.mission_type == mavlink.MAV_MISSION_TYPE_ALL
    for mission_type in (MISSION, FENCE, RALLY):
        assert download(px4, mission_type) == []


def test_px4_refuses_bad_items_and_keeps_the_mission(px4):
    assert upload(px4, [wp(0), wp(1)])[0] == mavlink.MAV_MISSION_ACCEPTED
    texts = []
    nan = (REL, WP, 0.0, 0.0, 0.0, 0.0, math.nan, HOME[1], 5.0)
    assert upload(px4, [wp(0), nan], as_int=False, texts=texts)[0] == (
        mavlink.MAV_MISSION_INVALID_PARAM5_X
    )
    assert "IGN MISSION_ITEM: Invalid item" in texts
    unknown = (REL_INT, 31000, 0, 0, 0, 0, HOME[0], HOME[1], 5.0)  # MAV_CMD_WAYPOINT_USER_1
    assert upload(px4, [unknown])[0] == mavlink.MAV_MISSION_UNSUPPORTED
    local = (mavlink.MAV_FRAME_LOCAL_NED, WP, 0, 0, 0, 0, 1, 1, -5.0)
    assert upload(px4, [local])[0] == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    rally_in_mission = (REL_INT, mavlink.MAV_CMD_NAV_RALLY_POINT, 0, 0, 0, 0, HOME[0], HOME[1], 5)
    assert upload(px4, [rally_in_mission])[0] == mavlink.MAV_MISSION_ERROR
    assert upload(px4, [wp(0)] * 65, FENCE)[0] == mavlink.MAV_MISSION_NO_SPACE
    drain(px4)
    px4.mav.mission_count_send(7, 1, 1, MISSION)  # another vehicle's: not answered
    assert px4.recv_match(type=REQUESTS, blocking=True, timeout=0.6) is None
    assert len(download(px4)) == 2  # nothing refused replaced the mission


def test_px4_ignores_an_item_out_of_order_and_asks_again_then_times_out(px4):
    drain(px4)
    px4.mav.mission_count_send(1, 1, 2, MISSION)
    first = recv(px4, "MISSION_REQUEST_INT", 3.0)
    assert first.seq == 0
    send_item(px4, 1, wp(1))  # not the one asked for: PX4 ignores it ...
    again = recv(px4, "MISSION_REQUEST_INT", 3.0)  # ... and asks for 0 again after 250 ms
    assert again.seq == 0
    texts = []
    deadline = time.monotonic() + 20.0
    while "Operation timeout" not in texts:  # 5 s without an item: the upload is dropped
        assert time.monotonic() < deadline, texts
        msg = px4.recv_match(type="STATUSTEXT", blocking=True, timeout=0.5)
        if msg is not None:
            texts.append(msg.text)
    assert upload(px4, [wp(0)])[0] == mavlink.MAV_MISSION_ACCEPTED  # and a new one starts


def test_px4_set_current_and_partial_write_unsupported(px4):
    assert upload(px4, [wp(i) for i in range(3)])[0] == mavlink.MAV_MISSION_ACCEPTED
    px4.mav.mission_set_current_send(1, 1, 2)
    assert [m.current for m in download(px4)] == [0, 0, 1]
    drain(px4)
    px4.mav.mission_write_partial_list_send(1, 1, 1, 1, MISSION)  # PX4 has no handler for it
    assert px4.recv_match(type=REQUESTS, blocking=True, timeout=0.6) is None


# --- ArduPilot ------------------------------------------------------------------------------------
def test_ardupilot_lists_home_as_item_0(ardupilot):
    got = download(ardupilot)
    assert len(got) == 1
    home = got[0]
    assert (home.command, home.frame) == (WP, mavlink.MAV_FRAME_GLOBAL)
    assert home.x == round(HOME[0] * 1e7) and home.y == round(HOME[1] * 1e7)
    assert home.z == pytest.approx(HOME[2], abs=0.05)


def test_ardupilot_upload_download_partial_write(ardupilot):
    items = [wp(0, alt_m=0.0), wp(1), wp(2), wp(3)]  # item 0: the home slot
    texts = []
    result, kinds = upload(ardupilot, items, as_int=False, texts=texts)
    assert result == mavlink.MAV_MISSION_ACCEPTED
    assert set(kinds) == {"MISSION_REQUEST"}  # ArduPilot asks with MISSION_REQUEST
    assert "Flight plan received" in texts
    got = download(ardupilot)
    assert len(got) == 4
    assert got[0].x == round(HOME[0] * 1e7) and got[0].z == pytest.approx(HOME[2], abs=0.05)
    assert got[2].frame == REL  # ArduPilot's float frame, in MISSION_ITEM_INT too
    assert got[2].x == pytest.approx((HOME[0] + 2 * 9e-6) * 1e7, abs=40)  # a float32 upload
    drain(ardupilot)
    ardupilot.mav.mission_write_partial_list_send(1, 1, 2, 2, MISSION)
    req = recv(ardupilot, "MISSION_REQUEST", 3.0)
    assert req.seq == 2
    send_item(ardupilot, 2, wp(7, alt_m=6.0))
    assert recv(ardupilot, "MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
    got = download(ardupilot, as_int=False)
    assert len(got) == 4 and got[2].z == pytest.approx(6.0)
    assert got[2].x == pytest.approx(HOME[0] + 7 * 9e-6, abs=1e-5)
    drain(ardupilot)
    ardupilot.mav.mission_write_partial_list_send(1, 1, 3, 9, MISSION)
    assert recv(ardupilot, "MISSION_ACK").type == mavlink.MAV_MISSION_ERROR


def test_ardupilot_wrong_sequence_bad_items_and_past_the_end(ardupilot):
    drain(ardupilot)
    ardupilot.mav.mission_count_send(1, 1, 3, MISSION)
    assert recv(ardupilot, "MISSION_REQUEST", 3.0).seq == 0
    send_item(ardupilot, 2, wp(2))
    assert recv(ardupilot, "MISSION_ACK").type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    send_item(ardupilot, 0, wp(0))
    assert recv(ardupilot, "MISSION_REQUEST", 3.0).seq == 1
    send_item(ardupilot, 1, (REL_INT, 31000, 0, 0, 0, 0, HOME[0], HOME[1], 5.0))
    assert recv(ardupilot, "MISSION_ACK").type == mavlink.MAV_MISSION_UNSUPPORTED
    jump0 = (mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_JUMP, 0, 1, 0, 0, 0, 0, 0)
    assert upload(ardupilot, [wp(0), wp(1), jump0])[0] == mavlink.MAV_MISSION_ERROR
    assert upload(ardupilot, [wp(0), wp(1)])[0] == mavlink.MAV_MISSION_ACCEPTED
    drain(ardupilot)
    ardupilot.mav.mission_request_int_send(1, 1, 5, MISSION)
    assert recv(ardupilot, "MISSION_COUNT").count == 2
    assert recv(ardupilot, "MISSION_ACK").type == mavlink.MAV_MISSION_ERROR
    drain(ardupilot)
    ardupilot.mav.mission_clear_all_send(1, 1, MISSION)
    assert recv(ardupilot, "MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
    assert len(download(ardupilot)) == 1  # home stays


def test_ardupilot_guided_goto_is_not_a_mission_item(ardupilot):
    """GUIDED's go-to (current 2) is GUIDED's, not the protocol's: outside GUIDED it is answered
    as ``handle_guided_request`` fails (MAV_MISSION_ERROR), no item is asked for, and the
    mission is untouched."""
    before = [(m.seq, m.command, m.x, m.y) for m in download(ardupilot)]
    drain(ardupilot)
    send_item(ardupilot, 0, wp(3), current=2)
    ack = recv(ardupilot, "MISSION_ACK", 5.0)
    assert ack.type == mavlink.MAV_MISSION_ERROR  # the vehicle boots in STABILIZE
    assert ardupilot.recv_match(type=REQUESTS[:2], blocking=True, timeout=0.6) is None
    assert [(m.seq, m.command, m.x, m.y) for m in download(ardupilot)] == before


# --- the mission's parameters ---------------------------------------------------------------------
def _set_param(conn, name: str, value: float) -> float:
    drain(conn)
    conn.mav.param_set_send(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
    return recv(conn, "PARAM_VALUE", 5.0, lambda m: m.param_id == name).param_value


def test_px4_mission_parameters_are_live(px4):
    assert _set_param(px4, "NAV_ACC_RAD", 3.0) == pytest.approx(3.0)
    assert _set_param(px4, "MPC_XY_CRUISE", 2.5) == pytest.approx(2.5)
    assert _set_param(px4, "NAV_MC_ALT_RAD", -1.0) == pytest.approx(0.8)  # refused: kept


def test_ardupilot_mission_parameters_in_its_units(ardupilot):
    assert _set_param(ardupilot, "WPNAV_RADIUS", 150.0) == pytest.approx(150.0)
    assert _set_param(ardupilot, "WPNAV_SPEED", 500.0) == pytest.approx(500.0)
    assert _set_param(ardupilot, "WPNAV_ACCEL", 250.0) == pytest.approx(250.0)


# --- MAV_CMD_MISSION_START and MAV_CMD_DO_SET_MISSION_CURRENT -------------------------------------
def test_px4_mission_commands(px4):
    drain(px4)
    px4.mav.mission_clear_all_send(1, 1, MISSION)
    recv(px4, "MISSION_ACK")
    rejected = mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # no mission: AUTO.MISSION refused
    assert mavclient.command(px4, mavlink.MAV_CMD_MISSION_START, 0, 0) == rejected
    assert upload(px4, [wp(i) for i in range(3)])[0] == mavlink.MAV_MISSION_ACCEPTED
    set_current = mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
    assert mavclient.command(px4, set_current, 2) == mavlink.MAV_RESULT_ACCEPTED
    assert recv(px4, "MISSION_CURRENT", 5.0, lambda m: m.seq == 2).total == 3
    assert mavclient.command(px4, set_current, 7) == mavlink.MAV_RESULT_FAILED
    assert [m.current for m in download(px4)] == [0, 0, 1]


def test_ardupilot_mission_start_takes_no_first_or_last_item(ardupilot):
    start = mavlink.MAV_CMD_MISSION_START
    assert mavclient.command(ardupilot, start, 1, 0) == mavlink.MAV_RESULT_DENIED
    drain(ardupilot)
    ardupilot.mav.mission_clear_all_send(1, 1, MISSION)
    recv(ardupilot, "MISSION_ACK")
    texts = []
    assert mavclient.command(ardupilot, start, 0, 0, texts=texts) == mavlink.MAV_RESULT_FAILED
    assert "Mode change to AUTO failed: init failed" in texts, texts


def test_px4_ignores_another_components_mission(px4):
    drain(px4)
    px4.mav.mission_request_list_send(1, 42, MISSION)  # a camera's, say: not the autopilot's
    assert px4.recv_match(type="MISSION_COUNT", blocking=True, timeout=0.6) is None
    px4.mav.mission_request_list_send(1, 190, MISSION)  # the mission planner's: answered
    assert recv(px4, "MISSION_COUNT").mission_type == MISSION
    px4.mav.mission_ack_send(1, 1, mavlink.MAV_MISSION_ACCEPTED, MISSION)


def test_ardupilot_auto_armed_on_the_ground_needs_a_takeoff_first(ardupilot):
    assert upload(ardupilot, [wp(0), wp(1), wp(2)])[0] == mavlink.MAV_MISSION_ACCEPTED
    flag, guided, auto = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 3  # ArduCopter's numbers
    set_mode = mavlink.MAV_CMD_DO_SET_MODE
    assert mavclient.command(ardupilot, set_mode, flag, guided) == mavlink.MAV_RESULT_ACCEPTED
    arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
    assert mavclient.command(ardupilot, arm, 1) == mavlink.MAV_RESULT_ACCEPTED
    try:
        texts = []
        result = mavclient.command(ardupilot, set_mode, flag, auto, texts=texts)
        assert result == mavlink.MAV_RESULT_FAILED
        assert texts[:2] == ["Auto: Missing Takeoff Cmd", "Mode change to AUTO failed: init failed"]
    finally:
        assert mavclient.command(ardupilot, arm, 0) == mavlink.MAV_RESULT_ACCEPTED
