"""``plant-sitl --autopilot ardupilot`` as a MAVLink vehicle, seen by a plain pymavlink client
over real TCP, the way a ground station or companion computer meets ArduPilot SITL: its
heartbeat, its silence until streams are asked for, its parameters and version, its modes,
arming, GUIDED take-off and LAND."""

from __future__ import annotations

import time

import mavclient
import pytest

from quadlink import arducopter as ac
from quadlink.mav import mavutil

mavlink = mavutil.mavlink
WAIT_S = 30.0  # wall-clock bound of anything simulated (a machine 5x slower, both cores busy)


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    """One ArduCopter-flavoured plant on a TCP server port, and a pymavlink client on it."""
    out_path = tmp_path_factory.mktemp("ardupilot") / "plant.out"
    with mavclient.ardupilot_plant(out_path, ["--speed", "2"], WAIT_S) as conn:
        yield conn, out_path


def recv(conn, kind, timeout_s=WAIT_S, cond=lambda m: True):
    return mavclient.recv(conn, kind, timeout_s, cond)


def command(conn, cmd, *params, texts=None):
    """COMMAND_LONG to 1/1; the ACK's result (STATUSTEXTs on the way appended to ``texts``)."""
    return mavclient.command(conn, cmd, *params, timeout_s=WAIT_S, texts=texts)


def set_mode(conn, mode: int, texts=None) -> int:
    flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    return command(conn, mavlink.MAV_CMD_DO_SET_MODE, flag, mode, texts=texts)


def types_within(conn, seconds: float) -> set[str]:
    mavclient.drain(conn)
    seen, end = set(), time.monotonic() + seconds
    while time.monotonic() < end:
        msg = conn.recv_match(blocking=True, timeout=0.1)
        if msg is not None:
            seen.add(msg.get_type())
    return seen


def read_param(conn, name: str):
    mavclient.drain(conn)
    conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    return recv(conn, "PARAM_VALUE", cond=lambda m: m.param_id == name)


def test_heartbeat_is_arducopters_and_nothing_else_streams_until_asked(vehicle):
    conn, _ = vehicle
    hb = recv(conn, "HEARTBEAT")
    assert (hb.type, hb.autopilot) == (
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    )
    assert hb.custom_mode == ac.STABILIZE and conn.flightmode == "STABILIZE"  # pymavlink's table
    flags = (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
             | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED)  # fmt: skip
    assert hb.base_mode & flags == flags and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert types_within(conn, 2.5) <= {"HEARTBEAT"}


def test_request_data_stream_groups_and_message_intervals(vehicle):
    conn, _ = vehicle
    conn.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 10, 1)
    seen = types_within(conn, 3.0)
    assert {"LOCAL_POSITION_NED", "GLOBAL_POSITION_INT"} <= seen and "ATTITUDE" not in seen
    conn.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 10, 0)  # stop
    time.sleep(0.3)
    assert "LOCAL_POSITION_NED" not in types_within(conn, 1.5)
    imu = mavlink.MAVLINK_MSG_ID_HIGHRES_IMU
    assert command(conn, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, imu, 50_000) == 0
    assert "HIGHRES_IMU" in types_within(conn, 2.0)  # in no group, as in ArduPilot
    assert command(conn, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, imu, -1) == 0


def test_parameters_are_c_cast_and_the_version_says_so(vehicle):
    conn, _ = vehicle
    opt = read_param(conn, "GUID_OPTIONS")
    assert (opt.param_type, opt.param_value) == (mavlink.MAV_PARAM_TYPE_INT32, 0.0)
    conn.mav.param_set_send(1, 1, b"GUID_OPTIONS", 8.0, mavlink.MAV_PARAM_TYPE_INT32)
    assert recv(conn, "PARAM_VALUE", cond=lambda m: m.param_id == "GUID_OPTIONS").param_value == 8
    delay = read_param(conn, "DISARM_DELAY")
    assert (delay.param_type, delay.param_value) == (mavlink.MAV_PARAM_TYPE_INT16, 10.0)
    hover = read_param(conn, "MOT_THST_HOVER").param_value
    assert 0.3 < hover < 0.5  # AR.Drone 2.0: 0.5 kg against 12 N
    version_id = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    conn.mav.command_long_send(
        1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, version_id, 0, 0, 0, 0, 0, 0
    )
    version = recv(conn, "AUTOPILOT_VERSION")
    caps = version.capabilities
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    assert not caps & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert not caps & 1024  # takes no actuator targets
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    assert version.flight_sw_version >> 16 == (4 << 8) | 5  # ArduCopter 4.5


def test_modes_by_number_and_refusals_as_arducopter(vehicle):
    conn, _ = vehicle
    texts: list[str] = []
    assert set_mode(conn, ac.GUIDED_NOGPS) == mavlink.MAV_RESULT_ACCEPTED
    recv(conn, "HEARTBEAT", cond=lambda m: m.custom_mode == ac.GUIDED_NOGPS)
    assert conn.flightmode == "GUIDED_NOGPS"
    assert set_mode(conn, ac.AUTO, texts) == mavlink.MAV_RESULT_FAILED  # no missions here
    assert set_mode(conn, ac.LAND) == mavlink.MAV_RESULT_ACCEPTED
    assert command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, texts=texts) == (
        mavlink.MAV_RESULT_FAILED
    )
    assert "Mode change to AUTO failed: init failed" in texts, texts
    mavclient.drain(
        conn
    )  # SET_MODE: refused with the same text, and no COMMAND_ACK (ArduCopter 4.5)
    conn.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ac.AUTO)
    recv(conn, "STATUSTEXT", cond=lambda m: m.text == "Mode change to AUTO failed: init failed")
    interval = mavlink.MAV_CMD_GET_MESSAGE_INTERVAL
    conn.mav.command_long_send(
        1, 1, interval, 0, mavlink.MAVLINK_MSG_ID_HEARTBEAT, 0, 0, 0, 0, 0, 0
    )
    acks = []
    recv(conn, "COMMAND_ACK", cond=lambda m: acks.append(m.command) or m.command == interval)
    assert acks == [interval], acks  # nothing for the SET_MODE before the next command's answer
    assert "Arm: Mode not armable" in texts, texts


def test_guided_takeoff_holds_in_guided_and_land_disarms_by_itself(vehicle):
    conn, out_path = vehicle
    conn.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 10, 1)
    assert set_mode(conn, ac.GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    takeoff = mavlink.MAV_CMD_NAV_TAKEOFF
    assert command(conn, takeoff, 0, 0, 0, 0, 0, 0, 1.5) == mavlink.MAV_RESULT_FAILED  # disarmed
    assert command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    # actuator targets are not taken, and not answered: ArduPilot has no handler for them
    conn.mav.set_actuator_control_target_send(0, 0, 1, 1, [0.0, 0.0, 0.0, 1.0] + [0.0] * 4)
    assert command(conn, takeoff, 0, 0, 0, 0, 0, 0, 1.5) == mavlink.MAV_RESULT_ACCEPTED
    recv(conn, "LOCAL_POSITION_NED", cond=lambda m: m.z < -1.4)
    hb = recv(conn, "HEARTBEAT")
    assert hb.custom_mode == ac.GUIDED and hb.base_mode & mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    time.sleep(1.0)
    assert abs(recv(conn, "LOCAL_POSITION_NED").z + 1.5) < 0.15  # holds at the take-off height
    disarm = command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert disarm == mavlink.MAV_RESULT_FAILED  # flying: only forced
    assert set_mode(conn, ac.LAND) == mavlink.MAV_RESULT_ACCEPTED
    recv(conn, "HEARTBEAT", cond=lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
    assert recv(conn, "LOCAL_POSITION_NED").z > -0.05
    out = out_path.read_text()
    assert "Disarmed: landed" in out and "Actuator target refused" not in out
