"""mavtail: link health and readable values from the real codec, and rates off a live plant."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from scipy.spatial.transform import Rotation

from quadlink.mav import mavutil
from tools.demo import wait_for_text
from tools.mavtail import TelemetryTail, euler_deg_from_mavlink_q, format_snapshot
from tools.netutil import START_UP_WAIT_S, free_tcp_port

mavlink = mavutil.mavlink


def _decoded(packets: list[bytes]) -> list:
    """Run raw bytes through pymavlink's robust parser, as a link would."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    out = []
    for buf in packets:
        msg = parser.parse_char(bytearray(buf))
        while msg is not None:
            out.append(msg)
            msg = parser.parse_char(bytearray())
    return out


def test_sequence_gaps_and_bad_crcs_are_counted():
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    packets = []
    for k in range(10):
        msg = mav.heartbeat_encode(2, 12, 129, 6 << 16, 4)
        if k in (3, 4, 7):  # lost on the way: the sender's sequence moves on
            msg.pack(mav)
            mav.seq = (mav.seq + 1) % 256
            continue
        buf = bytearray(msg.pack(mav))
        mav.seq = (mav.seq + 1) % 256
        if k == 8:
            buf[-1] ^= 0xFF  # corrupt the checksum
        packets.append(bytes(buf))
    tail = TelemetryTail()
    for i, msg in enumerate(_decoded(packets)):
        tail.add(msg, now_s=0.1 * i)
    snap = tail.snapshot(1.0, whole_capture=True)
    assert snap["link"]["bad_crc"] == 1
    assert snap["link"]["packets"] == 6
    assert snap["link"]["lost"] == 4  # 3 dropped + the one with the bad CRC
    vehicle = snap["vehicles"]["1/1"]
    assert vehicle["armed"] is True and vehicle["mode"] == "OFFBOARD"
    assert vehicle["type"] == "QUADROTOR" and vehicle["autopilot"] == "PX4"
    assert "ARMED" in format_snapshot(snap, "test")


def test_filter_and_readable_attitude():
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    x, y, z, w = Rotation.from_euler("ZYX", [30.0, 10.0, -5.0], degrees=True).as_quat()
    packets = [mav.attitude_quaternion_encode(0, w, x, y, z, 0, 0, 0.5).pack(mav),
               mav.local_position_ned_encode(0, 1, 2, -3, 0, 0, 0).pack(mav)]  # fmt: skip
    tail = TelemetryTail(filter_types=["attitude_quaternion"])
    for msg in _decoded(packets):
        tail.add(msg, 0.0)
    snap = tail.snapshot(0.0)
    assert list(snap["messages"]) == ["ATTITUDE_QUATERNION"]
    latest = snap["messages"]["ATTITUDE_QUATERNION"]["latest"]
    assert latest["roll_pitch_yaw_deg"] == pytest.approx([-5.0, 10.0, 30.0], abs=1e-3)
    assert latest["rates_deg_s"][2] == pytest.approx(28.648, abs=1e-3)
    assert euler_deg_from_mavlink_q((1, 0, 0, 0)) == pytest.approx((0.0, 0.0, 0.0))


def test_json_reports_configured_stream_rates_within_20_percent(spawn, ports):
    rates = {"HIGHRES_IMU": 100.0, "ATTITUDE_QUATERNION": 50.0, "LOCAL_POSITION_NED": 25.0,
             "ATTITUDE": 10.0}  # fmt: skip
    args = ["--mavlink", f"udpin:127.0.0.1:{ports[0]}"]
    for name, hz in rates.items():
        args += ["--rate", f"{name}={hz}"]
    spawn("plant_sitl", args, "plant")
    out = subprocess.run(
        [sys.executable, "-m", "tools.mavtail", f"udpout:127.0.0.1:{ports[0]}", "--once",
         "--json", "--duration", "3"],
        capture_output=True, text=True, timeout=180,  # a failure bound (slow start-up)
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    snap = json.loads(out.stdout)
    imu = snap["messages"]["HIGHRES_IMU"]
    # the vehicle's real-time factor over the capture: 1 on a quiet host, less on a loaded one
    # whose plant slips its schedule; the wall rates scale with it, the rates by the vehicle's
    # own clock are the configured ones
    rtf = imu["rate_hz"] / imu["sender_rate_hz"]
    assert 0.2 < rtf < 1.1, imu
    for name, hz in rates.items():
        msg = snap["messages"][name]
        assert msg["sender_rate_hz"] == pytest.approx(hz, rel=0.02), (name, msg)
        assert msg["rate_hz"] == pytest.approx(hz * rtf, rel=0.2), (name, msg, rtf)
    assert snap["vehicles"]["1/1"]["mode"] == "POSCTL"
    assert snap["link"]["lost"] == 0


def test_no_traffic_is_an_error(ports):
    out = subprocess.run(
        [sys.executable, "-m", "tools.mavtail", f"udpin:127.0.0.1:{ports[0]}", "--once",
         "--duration", "0.5"],
        capture_output=True, text=True, timeout=180,  # a failure bound (slow start-up)
    )  # fmt: skip
    assert out.returncode == 1 and "no MAVLink traffic" in out.stderr


def test_an_ardupilot_is_asked_for_its_streams_as_mavproxy_does(spawn, tmp_path):
    """ArduPilot sends a new link nothing but heartbeats: mavtail asks for all its streams at
    4 Hz (REQUEST_DATA_STREAM, MAV_DATA_STREAM_ALL) and then shows them, modes by ArduCopter's
    names."""
    port = free_tcp_port()
    plant = spawn("plant_sitl", ["--autopilot", "ardupilot", "--mavlink",
                                 f"tcpin:127.0.0.1:{port}"], "plant")  # fmt: skip
    wait_for_text(plant.out_path, "listening on", START_UP_WAIT_S, plant)
    out = subprocess.run(
        [sys.executable, "-m", "tools.mavtail", f"tcp:127.0.0.1:{port}", "--once", "--json",
         "--duration", "4"],
        capture_output=True, text=True, timeout=180,  # a failure bound (slow start-up)
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    snap = json.loads(out.stdout)
    assert snap["vehicles"]["1/1"]["mode"] == "STABILIZE"
    assert snap["vehicles"]["1/1"]["autopilot"] == "ARDUPILOTMEGA"
    for name in ("LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT"):  # time-stamped ones
        assert snap["messages"][name]["sender_rate_hz"] == pytest.approx(4.0, rel=0.05), name
    assert "SYS_STATUS" in snap["messages"] and "BATTERY_STATUS" in snap["messages"]
    assert "HIGHRES_IMU" not in snap["messages"]  # in no group: asked for by interval only
