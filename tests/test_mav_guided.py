"""The guided moves' answers, seen by a plain pymavlink client: what each firmware accepts and
refuses, with the result code it answers (and the text where it sends one). ArduCopter over
TCP as ArduPilot SITL's SERIAL0: the guided waypoint's MISSION_ACK out of GUIDED and in it, the
altitude-change item, CONDITION_YAW and DO_CHANGE_SPEED out of range and out of GUIDED,
DO_ORBIT unsupported; PX4 over UDP: CONDITION_YAW unsupported, DO_ORBIT on the ground."""

from __future__ import annotations

import mavclient
import pytest

from quadlink import arducopter as ac
from quadlink.mav import mavutil
from tools.demo import plant_links

mavlink = mavutil.mavlink
WAIT_S = 30.0  # wall-clock bound of anything simulated (a machine 5x slower, both cores busy)
ACCEPTED, FAILED, DENIED = (mavlink.MAV_RESULT_ACCEPTED, mavlink.MAV_RESULT_FAILED,
                            mavlink.MAV_RESULT_DENIED)  # fmt: skip


def _mission_ack(conn, current: int, command: int = mavlink.MAV_CMD_NAV_WAYPOINT) -> int:
    """Send a guided MISSION_ITEM_INT (``current`` 2 or 3) 10 m up at the origin; the ACK's
    result."""
    mavclient.drain(conn)
    conn.mav.mission_item_int_send(1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command,
                                   current, 0, 0, 0, 0, 0, 473977419, 85455938, 10.0)  # fmt: skip
    return mavclient.recv(conn, "MISSION_ACK", WAIT_S).type


def test_arducopter_answers_the_guided_moves_as_it_does(tmp_path):
    with mavclient.ardupilot_plant(tmp_path / "plant.out", [], WAIT_S) as conn:
        command = lambda *a: mavclient.command(conn, *a, timeout_s=WAIT_S)  # noqa: E731
        # STABILIZE: no guided waypoint (ModeAuto::do_guided), the altitude item still ACCEPTED
        assert _mission_ack(conn, 2) == mavlink.MAV_MISSION_ERROR
        assert _mission_ack(conn, 3) == mavlink.MAV_MISSION_ACCEPTED
        assert command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 2.0) == FAILED  # not GUIDED's
        assert command(mavlink.MAV_CMD_CONDITION_YAW, 400, 0, 1, 0) == FAILED
        assert command(mavlink.MAV_CMD_CONDITION_YAW, 90, 0, 1, 0) == ACCEPTED
        assert command(mavlink.MAV_CMD_DO_ORBIT, 5, 1) == mavlink.MAV_RESULT_UNSUPPORTED
        flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert command(mavlink.MAV_CMD_DO_SET_MODE, flag, ac.GUIDED) == ACCEPTED
        assert _mission_ack(conn, 2) == mavlink.MAV_MISSION_ACCEPTED
        assert _mission_ack(conn, 2, mavlink.MAV_CMD_NAV_LOITER_UNLIM) == mavlink.MAV_MISSION_ERROR
        assert command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 0.0) == DENIED  # not positive
        assert command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 4, 2.0) == DENIED  # SPEED_TYPE_ENUM_END
        assert command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 5, 2.0) == FAILED  # no case of its own
        assert command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 2.0) == ACCEPTED


@pytest.fixture
def px4(spawn, ports):
    plant = spawn("plant_sitl", [arg for url in plant_links(ports) for arg in ("--mavlink", url)],
                  "plant")  # fmt: skip
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports[1]}", source_system=245,
                                      source_component=190)  # fmt: skip
    try:
        assert conn.wait_heartbeat(timeout=WAIT_S) is not None, plant.out_path.read_text()
        yield conn
    finally:
        conn.close()


def test_px4_answers_the_guided_moves_as_it_does(px4):
    texts: list[str] = []
    command = lambda *a: mavclient.command(px4, *a, timeout_s=WAIT_S, texts=texts)  # noqa: E731
    assert command(mavlink.MAV_CMD_CONDITION_YAW, 90, 0, 1, 0) == mavlink.MAV_RESULT_UNSUPPORTED
    assert command(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, 2.0, -1) == ACCEPTED
    assert command(mavlink.MAV_CMD_DO_ORBIT, 5, 1) == DENIED
    assert any("Orbit denied: not flying" in t for t in texts), texts
