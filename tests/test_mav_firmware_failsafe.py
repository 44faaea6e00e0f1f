"""What each PX4 release does when the offboard stops, refuses a disarm in the air, and makes of
a NAV_TAKEOFF below the vehicle: plant-sitl as that release (``--px4-version``), a plain
pymavlink client streaming SET_POSITION_TARGET_LOCAL_NED over real loopback UDP
(``quadlink.px4_release`` names the firmware's source of each behaviour)."""

from __future__ import annotations

import struct
import time

import pytest

from plant_sitl.streams import HOME_ALT_M
from quadlink import px4, px4_release
from quadlink.mav import mavlink, mavutil

WAIT_S = 60.0  # wall-clock bound of anything simulated (a machine 5x slower, both cores busy)
OFFBOARD = px4.custom_mode(px4.MAIN_OFFBOARD)
POSCTL = px4.custom_mode(px4.MAIN_POSCTL)
AUTO_LAND = px4.custom_mode(px4.MAIN_AUTO, px4.SUB_AUTO_LAND)
AUTO_LOITER = px4.custom_mode(px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def _vehicle(spawn, ports, version: str):
    """plant-sitl as PX4 ``version`` at twice real time, and a client on its one link."""
    url = f"udpin:127.0.0.1:{ports[0]}@127.0.0.1:{ports[1]}"
    spawn("plant_sitl", ["--px4-version", version, "--speed", "2", "--mavlink", url],
          f"plant-{version}")  # fmt: skip
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{ports[1]}", source_system=255)
    assert conn.wait_heartbeat(timeout=WAIT_S) is not None, "the vehicle never answered"
    return conn


def _until(conn, cond, what: str, stream_z: float | None = None, texts: list | None = None):
    """The first message satisfying ``cond``; position targets at ``stream_z`` (m, NED) go out
    every 50 ms meanwhile (None: none); STATUSTEXTs are appended to ``texts``."""
    deadline, next_send = time.monotonic() + WAIT_S, 0.0
    while time.monotonic() < deadline:
        if stream_z is not None and time.monotonic() >= next_send:
            conn.mav.set_position_target_local_ned_send(
                0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 2552, 0.0, 0.0, stream_z,
                0, 0, 0, 0, 0, 0, 0.0, 0.0)  # fmt: skip
            next_send = time.monotonic() + 0.05
        msg = conn.recv_match(blocking=True, timeout=0.02)
        if msg is None:
            continue
        if texts is not None and msg.get_type() == "STATUSTEXT":
            texts.append(msg.text)
        if cond(msg):
            return msg
    pytest.fail(f"no {what} within {WAIT_S} s (texts: {texts})")


def _command(conn, command: int, *params: float, **kw) -> int:
    """COMMAND_LONG to 1/1; the result of its ACK (``_until``'s keywords)."""
    conn.mav.command_long_send(1, 1, command, 0, *(list(params) + [0.0] * (7 - len(params))))
    ack = _until(conn, lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                 f"COMMAND_ACK for {command}", **kw)  # fmt: skip
    return ack.result


def _heartbeat(mode: int):
    return lambda m: m.get_type() == "HEARTBEAT" and m.custom_mode == mode


def _below(z_m: float):
    return lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.z < z_m


@pytest.mark.parametrize(
    ("version", "fallback"), [("1.13", AUTO_LAND), ("1.15", POSCTL)], ids=["1.13", "1.15"]
)
def test_offboard_loss_falls_back_as_the_release_and_returns_to_offboard(
    version, fallback, spawn, ports
):
    """1.13: COM_OBL_ACT 0, AUTO.LAND; 1.15: COM_OBL_RC_ACT 0, POSCTL, holding; both after
    COM_OF_LOSS_T (1 s) and back in OFFBOARD when setpoints return. The disarm in the air is
    TEMPORARILY_REJECTED with the release's text."""
    release = px4_release.release(tuple(int(c) for c in version.split(".")))
    conn = _vehicle(spawn, ports, version)
    texts: list[str] = []
    try:
        _until(conn, lambda m: m.get_type() == "HEARTBEAT", "heartbeat", stream_z=-1.0)
        flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        accepted = mavlink.MAV_RESULT_ACCEPTED
        assert _command(conn, mavlink.MAV_CMD_DO_SET_MODE, flag, px4.MAIN_OFFBOARD,
                        stream_z=-1.0) == accepted  # fmt: skip
        assert _command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, stream_z=-1.0) == accepted
        _until(conn, _below(-0.9), "climb to 1 m", stream_z=-1.0)
        refused = _command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, stream_z=-1.0,
                           texts=texts)  # fmt: skip
        assert refused == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
        hb = _until(conn, _heartbeat(fallback), "the fallback's heartbeat", texts=texts)  # none
        assert hb.base_mode & ARMED and hb.system_status == mavlink.MAV_STATE_CRITICAL
        assert release.disarm_denied_text in texts, texts
        assert any(t.startswith("Failsafe: no offboard target 1.00 s") for t in texts), texts
        if fallback == POSCTL:
            _until(conn, lambda m: m.get_type() == "HEARTBEAT", "heartbeat")
            z = _until(conn, lambda m: m.get_type() == "LOCAL_POSITION_NED", "position").z
            assert abs(z + 1.0) < 0.1, z  # holds where it was
        else:
            _until(conn, lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.z > -0.8, "descent")
        hb = _until(conn, _heartbeat(OFFBOARD), "OFFBOARD again", stream_z=-1.0, texts=texts)
        assert hb.base_mode & ARMED and hb.system_status == mavlink.MAV_STATE_ACTIVE
    finally:
        conn.close()


@pytest.mark.parametrize("version", ["1.14", "1.15"])
def test_takeoff_below_the_vehicle_is_accepted_and_flown_as_the_release_does(version, spawn, ports):
    """1.14: raised to the vehicle + MIS_TAKEOFF_ALT, "Using minimum takeoff altitude"; 1.15:
    "Already higher than takeoff altitude", it stays (take-off done at once, AUTO.LOITER)."""
    conn = _vehicle(spawn, ports, version)
    texts: list[str] = []
    try:
        conn.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)
        _until(conn, lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "MIS_TAKEOFF_ALT",
               "MIS_TAKEOFF_ALT set")  # fmt: skip
        altitude_action = struct.unpack("<f", struct.pack("<i", 1))[0]  # INT32, byte-wise as PX4
        conn.mav.param_set_send(
            1, 1, b"COM_OBL_RC_ACT", altitude_action, mavlink.MAV_PARAM_TYPE_INT32
        )
        _until(conn, lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "COM_OBL_RC_ACT",
               "COM_OBL_RC_ACT", texts=texts)  # fmt: skip
        assert any("COM_OBL_RC_ACT 1 is not emulated" in t for t in texts), texts
        accepted = mavlink.MAV_RESULT_ACCEPTED
        assert _command(conn, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == accepted  # POSCTL
        below = HOME_ALT_M - 10.0  # AMSL: 10 m under the ground
        takeoff = mavlink.MAV_CMD_NAV_TAKEOFF
        assert _command(conn, takeoff, 0, 0, 0, 0, 0, 0, below, texts=texts) == accepted
        if version == "1.14":
            _until(conn, _below(-0.9), "the climb to MIS_TAKEOFF_ALT", texts=texts)
            assert "Using minimum takeoff altitude: 1.00 m" in texts, texts
        else:
            _until(conn, _heartbeat(AUTO_LOITER), "the take-off done", texts=texts)
            assert "Already higher than takeoff altitude" in texts, texts
            _until(conn, lambda m: m.get_type() == "HEARTBEAT", "heartbeat")
            z = _until(conn, lambda m: m.get_type() == "LOCAL_POSITION_NED", "position").z
            assert abs(z) < 0.02, z  # stayed on the ground
    finally:
        conn.close()
