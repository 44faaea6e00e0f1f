"""The MAVLink edge conversions, on both sides, with the real pymavlink codec."""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from offboard import link as off
from offboard.nominal_vehicle import load_vehicle
from plant_sitl import server as plant
from plant_sitl.true_vehicle import load_vehicle_model
from quadlink import actuators, px4
from quadlink.mav import mavlink
from quadlink.quat import q_mavlink_from_xyzw, q_xyzw_from_mavlink

finite = st.floats(-1e3, 1e3, allow_nan=False)


@given(st.lists(finite, min_size=4, max_size=4))
def test_quaternion_order_round_trips_both_ways(q):
    q_xyzw = np.array(q)
    wxyz = q_mavlink_from_xyzw(q_xyzw)
    assert wxyz[0] == q_xyzw[3] and wxyz[1:] == list(q_xyzw[:3])
    np.testing.assert_array_equal(q_xyzw_from_mavlink(wxyz), q_xyzw)
    assert q_mavlink_from_xyzw(q_xyzw) == wxyz


def test_quaternion_reaches_the_other_side_through_the_codec():
    rot = Rotation.from_euler("ZYX", [0.7, -0.2, 0.3])
    q_xyzw = rot.as_quat()
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    w, x, y, z = q_mavlink_from_xyzw(q_xyzw)
    buf = mav.attitude_quaternion_encode(10, w, x, y, z, 0.0, 0.0, 0.0).pack(mav)
    msg = mavlink.MAVLink(None).decode(bytearray(buf))
    q_back = q_xyzw_from_mavlink((msg.q1, msg.q2, msg.q3, msg.q4))
    np.testing.assert_allclose(q_back, q_xyzw, atol=1e-7)


def test_euler_of_attitude_message_matches_scipy():
    rot = Rotation.from_euler("ZYX", [2.5, 0.4, -0.6])
    roll, pitch, yaw = plant.euler_from_q(rot.as_quat())
    np.testing.assert_allclose([yaw, pitch, roll], [2.5, 0.4, -0.6], atol=1e-12)


@given(st.floats(0.0, 12.0), st.lists(st.floats(-0.76, 0.76), min_size=3, max_size=3))
def test_actuator_normalisation_offboard_to_plant_round_trip(thrust_n, torque):
    nominal, truth = load_vehicle(), load_vehicle_model()
    controls = actuators.controls_from_thrust_torque(
        thrust_n, torque, nominal.thrust_max_n, nominal.torque_max_nm
    )
    assert len(controls) == 8 and controls[4:] == [0.0] * 4
    t_back, tau_back = actuators.thrust_torque_from_controls(
        controls, truth.thrust_max_n, truth.torque_max_nm
    )
    tau_expected = np.clip(torque, -nominal.torque_max_nm, nominal.torque_max_nm)
    assert t_back == pytest.approx(min(thrust_n, nominal.thrust_max_n), rel=1e-12)
    np.testing.assert_allclose(tau_back, tau_expected, rtol=1e-12, atol=1e-15)
    t_off, tau_off = actuators.thrust_torque_from_controls(
        controls, nominal.thrust_max_n, nominal.torque_max_nm
    )
    assert t_off == pytest.approx(t_back) and np.allclose(tau_off, tau_back)


def test_actuator_scaling_uses_design_maxima():
    v = load_vehicle()
    assert v.thrust_max_n == pytest.approx(4 * v.motor_thrust_max_n)
    c = actuators.controls_from_thrust_torque(v.thrust_max_n / 2, [0.0, 0.0, 0.0], v.thrust_max_n,
                                           v.torque_max_nm)  # fmt: skip
    assert c[3] == pytest.approx(0.5)
    tau_x_max = 2 * v.arm_length_m * v.motor_thrust_max_n
    c = actuators.controls_from_thrust_torque(0.0, [tau_x_max, 0.0, 0.0], v.thrust_max_n,
                                           v.torque_max_nm)  # fmt: skip
    assert c[0] == pytest.approx(1.0)


def test_offboard_refuses_nan_and_plant_refuses_out_of_range():
    v = load_vehicle()
    with pytest.raises(ValueError, match="not finite"):
        actuators.controls_from_thrust_torque(math.nan, [0, 0, 0], v.thrust_max_n, v.torque_max_nm)
    for bad in ([0, 0, 0, 1.5], [1.2, 0, 0, 0.5], [0, 0, math.nan, 0.5], [0, 0, 0, -0.1]):
        with pytest.raises(ValueError, match="controls"):
            actuators.thrust_torque_from_controls(bad, v.thrust_max_n, v.torque_max_nm)


def test_px4_custom_mode_encoding_agrees_on_both_sides():
    assert px4.custom_mode(6) == px4.custom_mode(6) == 6 << 16
    cm = px4.custom_mode(4, 6)
    assert px4.modes_from_custom_mode(cm) == px4.modes_from_custom_mode(cm) == (4, 6)
    assert px4.mode_name(cm) == "AUTO.LAND" == px4.MODE_NAMES[(4, 6)]
    assert px4.mode_name(6 << 16) == "OFFBOARD"


def test_telemetry_assembler_joins_messages_in_project_frames():
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    dec = mavlink.MAVLink(None)
    asm = off.TelemetryAssembler()

    def feed(msg):
        return asm.add(dec.decode(bytearray(msg.pack(mav))))

    imu = mav.highres_imu_encode(20000, 0.1, 0.2, -9.81, 0.01, 0.02, 0.03, 0, 0, 0, 0, 0, 0, 0, 63)
    assert feed(imu) is None  # nothing to join yet
    assert feed(mav.local_position_ned_encode(20, 1.0, 2.0, -3.0, 0.5, 0.0, -0.1)) is None
    assert feed(mav.attitude_quaternion_encode(20, 1.0, 0.0, 0.0, 0.0, 0, 0, 0)) is None
    tel = feed(imu)
    assert tel.stamp_us == 20000 and tel.t_s == pytest.approx(0.02)
    np.testing.assert_allclose(tel.p_ned, [1.0, 2.0, -3.0])
    np.testing.assert_allclose(tel.v_ned, [0.5, 0.0, -0.1], atol=1e-7)
    np.testing.assert_allclose(tel.q, [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(tel.accel_m_s2, [0.1, 0.2, -9.81], atol=1e-6)


def test_link_url_with_push_address():
    assert plant.parse_link_url("udpin:0.0.0.0:14580@127.0.0.1:14540") == (
        "udpin:0.0.0.0:14580",
        ("127.0.0.1", 14540),
    )
    assert plant.parse_link_url("udpout:127.0.0.1:14550") == ("udpout:127.0.0.1:14550", None)
    with pytest.raises(ValueError, match="HOST:PORT"):
        plant.parse_link_url("udpin:0.0.0.0:14580@nowhere")
    with pytest.raises(ValueError, match="udpin"):
        plant.parse_link_url("udpout:1.2.3.4:5@127.0.0.1:6")


def test_stream_interval_rounds_to_physics_ticks():
    assert plant.interval_us_from_hz(100.0) == 10_000
    assert plant.interval_us_from_hz(0.0) == 0
    with pytest.raises(ValueError, match="finite"):
        plant.interval_us_from_hz(math.inf)


def test_receive_stops_draining_at_its_time_budget(monkeypatch):
    """A flood faster than the offboard can read must not keep it in ``receive`` for ever: with
    no time to drain (budget 0) nothing is read although datagrams wait; with the default
    budget they all come."""
    import time

    from quadlink.mav import mavutil
    from tools.netutil import free_udp_ports

    port = free_udp_ports(1)[0]
    link = off.VehicleLink(f"udpin:127.0.0.1:{port}")
    sender = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1)
    try:
        for _ in range(50):
            sender.mav.heartbeat_send(2, 12, 0, 0, 4)
        time.sleep(0.05)
        monkeypatch.setattr(off, "MIN_DRAIN_S", 0.0)
        assert list(link.receive(0.0)) == []
        monkeypatch.setattr(off, "MIN_DRAIN_S", 1.0)
        assert len(list(link.receive(0.0))) == 50
    finally:
        sender.close()
        link.close()


def test_receive_never_leaves_part_of_a_datagram_in_the_parser(monkeypatch):
    """The vehicle sends a sample's messages in one datagram. If the drain budget runs out while
    the caller handles the first of them, the rest must still come from this call: a later call
    waits on the socket, which would not show frames already read (in lockstep both sides
    would then wait for each other)."""
    import time

    from tools.netutil import free_udp_ports

    port = free_udp_ports(1)[0]
    link = off.VehicleLink(f"udpin:127.0.0.1:{port}")

    class Sink:
        def __init__(self) -> None:
            self.chunks: list[bytes] = []

        def write(self, buf):
            self.chunks.append(bytes(buf))

    sink = Sink()
    enc = mavlink.MAVLink(sink, srcSystem=1, srcComponent=1)
    for _ in range(3):
        enc.heartbeat_send(2, 12, 0, 0, 4)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sender.sendto(b"".join(sink.chunks), ("127.0.0.1", port))
        time.sleep(0.05)
        monkeypatch.setattr(off, "MIN_DRAIN_S", 0.001)
        got = []
        for msg in link.receive(0.0):
            got.append(msg.get_type())
            time.sleep(0.01)  # the budget runs out while this one is handled
        assert got == ["HEARTBEAT"] * 3
    finally:
        sender.close()
        link.close()


def test_after_lock_on_the_offboard_hears_only_the_vehicle_address():
    """Once a vehicle heartbeat arrives, the socket is connected to where it came from: a
    stranger's datagrams (here a heartbeat and a forged-looking frame) are dropped by the kernel,
    the vehicle's still arrive, and only the vehicle is answered."""
    import time

    from quadlink.mav import mavutil
    from tools.netutil import free_udp_ports

    port = free_udp_ports(1)[0]
    link = off.VehicleLink(f"udpin:127.0.0.1:{port}")
    vehicle = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                         source_component=1)  # fmt: skip
    stranger = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                          source_component=1)  # fmt: skip
    try:
        vehicle.mav.heartbeat_send(2, 12, 0, 0, 4)
        link.wait_heartbeat(2.0)
        assert link.vehicle_address is not None
        stranger.mav.heartbeat_send(2, 12, 0, 0, 4)
        stranger.mav.statustext_send(2, b"from a stranger")
        vehicle.mav.statustext_send(6, b"from the vehicle")
        time.sleep(0.05)
        texts = [m.text for m in link.receive(0.1) if m.get_type() == "STATUSTEXT"]
        assert texts == ["from the vehicle"]
        assert link.conn.clients == {link.vehicle_address}
    finally:
        vehicle.close()
        stranger.close()
        link.close()
