"""Hypothesis fuzzing of everything that decodes MAVLink in this project, with a bounded number
of examples: pymavlink's parser on raw bytes and on corrupted frames (none may come out as a
message), the vehicle's message handling and the offboard's telemetry path on CRC-valid frames
with arbitrary field values (nothing may crash, nothing non-finite may reach the motors), and
the signature guard on frames with arbitrary signatures; and the cheap datagram screen both
processes run before the parser (it may drop nothing the decoder would accept, and must drop
every corrupted frame)."""

from __future__ import annotations

import contextlib
import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import quadlink.screen
import quadlink.signing
from offboard.control import LyapunovController, Reference
from offboard.estimation import offboard_estimator
from offboard.inputs import state_from_telemetry
from offboard.link import TelemetryAssembler
from offboard.missions import get_mission
from offboard.nominal_vehicle import load_vehicle
from plant_sitl.command_params import REQUIRED
from plant_sitl.dynamics import Perturbations, Quadrotor
from plant_sitl.sensors import SensorModel, SensorNoise
from plant_sitl.server import ServerConfig, VehicleServer
from plant_sitl.true_vehicle import load_vehicle_model
from quadlink.actuators import controls_from_thrust_torque
from quadlink.mav import mavlink, mavutil
from tools.netutil import free_udp_ports

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

_INT_RANGES = {
    "int8_t": (-(2**7), 2**7 - 1), "uint8_t": (0, 2**8 - 1), "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1), "int32_t": (-(2**31), 2**31 - 1), "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1), "uint64_t": (0, 2**64 - 1),
    "uint8_t_mavlink_version": (0, 255),
}  # fmt: skip


def _field(ftype: str, length: int) -> st.SearchStrategy:
    if ftype == "char":  # a char array, or (length 0) one char
        return st.binary(max_size=length) if length else st.binary(min_size=1, max_size=1)
    if ftype == "float":
        one = st.floats(width=32, allow_nan=True, allow_infinity=True)
    elif ftype == "double":
        one = st.floats(allow_nan=True, allow_infinity=True)
    else:
        lo, hi = _INT_RANGES[ftype]
        one = st.integers(lo, hi)
    return st.lists(one, min_size=length, max_size=length) if length else one


def message_of(msg_class) -> st.SearchStrategy:
    """Any instance of a pymavlink message class, every field drawn over its whole type."""
    lengths = dict(zip(msg_class.ordered_fieldnames, msg_class.array_lengths, strict=True))
    fields = [
        _field(t, lengths[name])
        for name, t in zip(msg_class.fieldnames, msg_class.fieldtypes, strict=True)
    ]
    return st.tuples(*fields).map(lambda values: msg_class(*values))


def _encoder(system: int = 1, component: int = 191):
    class Sink:
        last = b""

        def write(self, buf):
            Sink.last = bytes(buf)

    mav = mavlink.MAVLink(Sink(), srcSystem=system, srcComponent=component)
    return mav, Sink


def _decoder():
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    mav.robust_parsing = True
    return mav


def _frame(msg, system: int = 1, component: int = 191) -> bytes:
    mav, sink = _encoder(system, component)
    mav.send(msg)
    return sink.last


def _decode_all(data: bytes) -> list:
    return _decoder().parse_buffer(data) or []


def _crc_ok(msg) -> bool:
    buf = bytes(msg.get_msgbuf())
    sig = 13 if buf[0] == 0xFD and buf[2] & 1 else 0
    crc = mavutil.x25crc(buf[1 : len(buf) - 2 - sig] + bytes([msg.crc_extra]))
    return struct.unpack("<H", buf[len(buf) - 2 - sig : len(buf) - sig])[0] == crc.crc


@FUZZ
@given(st.binary(max_size=600))
def test_raw_bytes_never_crash_the_parser_nor_pass_a_bad_crc(data):
    for msg in _decode_all(data):
        kind = msg.get_type()
        if kind != "BAD_DATA" and not kind.startswith("UNKNOWN_"):
            assert _crc_ok(msg)


SCREENS = [quadlink.screen.screen_datagram]


def _first_accepted(data: bytes):
    """The first frame pymavlink decodes from ``data`` into a known message, or None."""
    decoded = _decode_all(data)
    first = decoded[0] if decoded else None
    if first is None or first.get_type() == "BAD_DATA" or first.get_type().startswith("UNKNOWN_"):
        return None
    return first


@FUZZ
@given(st.sampled_from(list(mavlink.mavlink_map.values())), st.binary(max_size=255),
       st.booleans(), st.data())  # fmt: skip
def test_screen_passes_every_frame_the_decoder_accepts(cls, payload, v1, data):
    """CRC-valid MAVLink 1 and 2 frames of every id with any payload, and raw bytes after them:
    whenever pymavlink's decoder accepts the first frame, the screen lets the datagram through."""
    if v1 and cls.id < 256:
        head = struct.pack("<BBBBBB", 0xFE, len(payload), 0, 1, 191, cls.id)
    else:
        head = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, 1, 191, cls.id & 0xFFFF,
                           cls.id >> 16)  # fmt: skip
    crc = mavutil.x25crc(head[1:] + payload + bytes([cls.crc_extra]))
    frame = head + payload + struct.pack("<H", crc.crc) + data.draw(st.binary(max_size=40))
    accepted = _first_accepted(frame)
    for screen in SCREENS:
        reason = screen(frame, False)
        assert accepted is None or reason is None, (accepted, reason)


@FUZZ
@given(st.binary(max_size=300))
def test_screen_passes_every_raw_datagram_the_decoder_accepts(data):
    if _first_accepted(data) is not None:
        assert all(screen(data, False) is None for screen in SCREENS)


@FUZZ
@given(st.sampled_from(list(mavlink.mavlink_map.values())).flatmap(message_of), st.data())
def test_screen_drops_every_frame_with_a_corrupted_byte(msg, data):
    """Any single corrupted byte after the marker of an unsigned frame is caught by the screen:
    CRC-16 detects every single-byte error. The one exception is a smaller length byte, which
    moves where the checksum is read: that passes only if the bytes there happen to be a right
    checksum of the shorter frame (1 in 65,536), checked here independently."""
    frame = bytearray(_frame(msg))
    assert all(screen(bytes(frame), False) is None for screen in SCREENS)
    i = data.draw(st.integers(1, len(frame) - 1), label="byte")
    frame[i] ^= data.draw(st.integers(1, 255), label="xor")
    header = 10 if frame[0] == 0xFD else 6
    end = header + frame[1]
    crc = mavutil.x25crc(bytes(frame[1:end]) + bytes([msg.crc_extra]))
    happens_valid = i == 1 and end + 2 <= len(frame) and crc.crc == frame[end] | frame[end + 1] << 8
    for screen in SCREENS:
        assert screen(bytes(frame), False) is not None or happens_valid


WITH_TARGET = [c for c in mavlink.mavlink_map.values() if "target_system" in c.fieldnames]


@FUZZ
@given(st.sampled_from(WITH_TARGET).flatmap(message_of))
def test_target_system_is_read_from_the_payload_as_the_decoder_reads_it(msg):
    """Every message with a target_system field, any values (MAVLink 2 trims trailing zeros,
    so a zero target may be cut off): the raw read equals the decoded field."""
    frame = _frame(msg)
    decoded = _first_accepted(frame)
    assert decoded is not None
    for module in (quadlink.screen,):
        assert module.target_system(frame) == decoded.target_system


def test_target_system_of_messages_without_one_is_none():
    hb = _frame(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    assert quadlink.screen.target_system(hb) is None
    assert len(WITH_TARGET) > 50  # the offsets were found for the dialect's addressed messages
    assert all(c.id in quadlink.screen._TARGET_OFFSET for c in WITH_TARGET)


def test_screen_reasons():
    screen = quadlink.screen.screen_datagram
    hb = _frame(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
    assert screen(hb, False) is None
    assert screen(hb, True) == "unsigned"
    assert screen(b"\x00" * 20, False) == "not MAVLink"
    assert screen(hb[:5], False) == "not MAVLink"
    assert screen(hb[:-1], False) == "truncated"
    assert screen(hb[:2] + bytes([hb[2] | 0x02]) + hb[3:], False) == "unknown flags"
    bad = bytearray(hb)
    bad[-1] ^= 0xFF
    assert screen(bytes(bad), False) == "bad CRC"
    unknown = struct.pack("<BBBBBBBHB", 0xFD, 1, 0, 0, 0, 1, 191, 0xFF00, 0xFF) + b"\x00"
    crc = mavutil.x25crc(unknown[1:])
    assert screen(unknown + struct.pack("<H", crc.crc), False) == "unknown message id"
    signer = mavlink.MAVLink(None, srcSystem=1, srcComponent=191)
    signer.signing.secret_key = bytes(32)
    signer.signing.sign_outgoing = True
    signed = bytes(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(signer))
    assert screen(signed, True) is None
    assert screen(signed[:-1], True) == "truncated"


HANDLED = [
    mavlink.MAVLink_set_actuator_control_target_message,
    mavlink.MAVLink_command_long_message,
    mavlink.MAVLink_set_mode_message,
    mavlink.MAVLink_heartbeat_message,
    mavlink.MAVLink_mission_request_list_message,
    mavlink.MAVLink_highres_imu_message,
    mavlink.MAVLink_local_position_ned_message,
    mavlink.MAVLink_attitude_quaternion_message,
    mavlink.MAVLink_command_ack_message,
    mavlink.MAVLink_statustext_message,
]
any_handled = st.sampled_from(HANDLED).flatmap(message_of)
VEHICLE_INPUTS = [
    *HANDLED,
    mavlink.MAVLink_set_attitude_target_message,
    mavlink.MAVLink_set_position_target_local_ned_message,
    mavlink.MAVLink_command_int_message,
    mavlink.MAVLink_param_set_message,
    mavlink.MAVLink_request_data_stream_message,
    mavlink.MAVLink_set_position_target_global_int_message,
    mavlink.MAVLink_mission_count_message,
    mavlink.MAVLink_mission_item_int_message,
    mavlink.MAVLink_mission_item_message,
    mavlink.MAVLink_mission_request_int_message,
    mavlink.MAVLink_mission_request_message,
    mavlink.MAVLink_mission_ack_message,
    mavlink.MAVLink_mission_clear_all_message,
    mavlink.MAVLink_mission_set_current_message,
    mavlink.MAVLink_mission_write_partial_list_message,
]
any_vehicle_input = st.sampled_from(VEHICLE_INPUTS).flatmap(message_of)


@FUZZ
@given(any_handled, st.data())
def test_a_corrupted_byte_never_reaches_the_decoder_as_a_message(msg, data):
    frame = bytearray(_frame(msg))
    i = data.draw(st.integers(1, len(frame) - 1), label="byte")
    frame[i] ^= data.draw(st.integers(1, 255), label="xor")
    decoded = [m.get_type() for m in _decode_all(bytes(frame))]
    # an id changed into one no dialect has comes out as UNKNOWN_n (pymavlink skips the CRC of
    # those): ignored by every handler here
    assert all(t == "BAD_DATA" or t.startswith("UNKNOWN_") for t in decoded), decoded


@FUZZ
@given(st.sampled_from(list(mavlink.mavlink_map.values())), st.binary(max_size=255), st.data())
def test_crc_valid_frames_of_any_id_with_any_payload_decode_or_are_rejected(cls, payload, data):
    """Frames with a right checksum but arbitrary (short, long, garbage) payloads."""
    seq = data.draw(st.integers(0, 255), label="seq")
    head = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, seq, 1, 191, cls.id & 0xFFFF,
                       cls.id >> 16)  # fmt: skip
    crc = mavutil.x25crc(head[1:] + payload + bytes([cls.crc_extra]))
    frame = head + payload + struct.pack("<H", crc.crc)
    for msg in _decode_all(frame):
        assert msg.get_type() in ("BAD_DATA", cls.msgname)


@pytest.fixture(scope="module", params=["px4", "ardupilot"])
def vehicle_server(request):
    """A vehicle server with one real loopback link (closed at the end of the module), as PX4,
    and as ArduCopter armed in GUIDED (where its setpoints are flown)."""
    vehicle = load_vehicle_model()
    port = free_udp_ports(1)[0]
    config = ServerConfig(links=(f"udpin:127.0.0.1:{port}",), offboard_timeout_s=1e6,
                          autopilot=request.param)  # fmt: skip
    quad = Quadrotor(vehicle, Perturbations(), physics_hz=config.physics_hz)
    sensors = SensorModel(SensorNoise(), 0)
    server = VehicleServer(quad, sensors, vehicle, config, log=lambda text: None)
    if request.param == "ardupilot":
        server.execute(server.commander.request_mode(4, 0, "test").events)  # GUIDED
        server.execute(server.commander.request_arm(0, True, "test").events)
        assert server.commander.armed and server.commander.in_offboard
    yield server, vehicle
    server.close()


_SUPPORTED_COMMANDS = sorted(REQUIRED)
"""Every command the vehicle carries out: drawn over the whole uint16 range, a fuzzed command
is almost never one of them, so these are drawn from this list (their parameters from all)."""
_FRAMES = st.sampled_from([0, 3, 5, 6, 10, 11, 1, 7, 8, 2, 255])
_param = st.floats(width=32, allow_nan=True, allow_infinity=True)
supported_command = st.one_of(
    st.builds(mavlink.MAVLink_command_long_message, st.just(1), st.just(1),
              st.sampled_from(_SUPPORTED_COMMANDS), st.integers(0, 255), *[_param] * 7),
    st.builds(mavlink.MAVLink_command_int_message, st.just(1), st.just(1), _FRAMES,
              st.sampled_from(_SUPPORTED_COMMANDS), st.integers(0, 3), st.integers(0, 1),
              *[_param] * 4, st.integers(-(2**31), 2**31 - 1), st.integers(-(2**31), 2**31 - 1),
              _param),
    st.builds(mavlink.MAVLink_mission_item_int_message, st.just(1), st.just(1),
              st.integers(0, 3), _FRAMES, st.sampled_from([16, 17, 19, 20, 21, 22, 115, 177, 178,
                                                           5001, 5002, 5003, 5004, 5100, 0]),
              st.integers(0, 3), st.integers(0, 1), *[_param] * 4,
              st.integers(-(2**31), 2**31 - 1), st.integers(-(2**31), 2**31 - 1), _param,
              st.integers(0, 2)),
)  # fmt: skip


@FUZZ
@given(
    messages=st.lists(st.one_of(any_vehicle_input, supported_command), min_size=1, max_size=8),
    aim=st.booleans(),
)
def test_vehicle_survives_crc_valid_frames_with_any_values(vehicle_server, messages, aim):
    """The plant's handler on decoded frames with NaN, inf, huge or negative fields, wrong
    targets, unknown commands, setpoints, parameters and stream requests, and the commands it
    carries out and the mission and guided items with any parameters: it never raises, and
    what it applies stays finite and in range."""
    server, vehicle = vehicle_server
    link = server.links[0]
    for msg in messages:
        if aim and hasattr(msg, "target_system"):  # addressed to this vehicle: handled in full
            msg.target_system = 1
        for decoded in _decode_all(_frame(msg)):
            if decoded.get_type() != "BAD_DATA":
                # a refusal (ValueError, OverflowError) is what poll() reports; a TypeError is a bug
                with contextlib.suppress(ValueError, OverflowError):
                    server.handle(link, decoded)
        server.tick()
    assert math.isfinite(server.thrust_n) and 0.0 <= server.thrust_n <= vehicle.thrust_max_n
    assert np.all(np.isfinite(server.torque_nm))
    assert np.all(np.abs(server.torque_nm) <= np.asarray(vehicle.torque_max_nm) + 1e-9)
    truth = server.quad.truth()
    assert np.all(np.isfinite(truth.p_ned)) and np.all(np.isfinite(truth.q))


TELEMETRY = [
    mavlink.MAVLink_local_position_ned_message,
    mavlink.MAVLink_attitude_quaternion_message,
    mavlink.MAVLink_highres_imu_message,
]
any_telemetry = st.sampled_from(TELEMETRY).flatmap(message_of)
OFFBOARD_STATE: dict = {}


@FUZZ
@given(st.lists(any_telemetry, min_size=3, max_size=12), st.booleans())
def test_offboard_telemetry_with_any_values_never_yields_a_non_finite_command(messages, use_ekf):
    if "controller" not in OFFBOARD_STATE:
        nominal = load_vehicle()
        OFFBOARD_STATE.update(nominal=nominal, controller=LyapunovController(nominal))
    nominal, controller = OFFBOARD_STATE["nominal"], OFFBOARD_STATE["controller"]
    controller.reset()
    estimator = offboard_estimator("ekf", nominal, 100.0) if use_ekf else None
    mission = get_mission("hover")
    assembler = TelemetryAssembler()
    last = None
    for msg in messages:
        for decoded in _decode_all(_frame(msg, 1, 1)):
            tel = assembler.add(decoded)
            if tel is None:
                continue
            state = state_from_telemetry(tel, estimator, last)
            t = tel.t_s if math.isfinite(tel.t_s) else 0.0
            ref: Reference = mission.reference(min(max(t, 0.0), mission.t_end_s))
            cmd = controller.update(tel.t_s, state, ref)
            assert math.isfinite(cmd.thrust_n) and np.all(np.isfinite(cmd.torque_nm))
            controls = controls_from_thrust_torque(
                cmd.thrust_n, cmd.torque_nm, nominal.thrust_max_n, nominal.torque_max_nm
            )
            assert all(-1.0 <= c <= 1.0 for c in controls[:3]) and 0.0 <= controls[3] <= 1.0
            last = cmd


class _Endpoint:
    def __init__(self) -> None:
        self.mav = _decoder()

    setup_signing = mavutil.mavfile.setup_signing


@FUZZ
@given(any_handled, st.binary(min_size=13, max_size=13))
def test_guard_accepts_no_frame_with_an_arbitrary_signature(msg, block):
    """A frame carrying any signature block not made with the key is refused and counted."""
    key = bytes(range(32))
    receiver = _Endpoint()
    guard = quadlink.signing.SignatureGuard(receiver, quadlink.signing.SigningSession(key))
    body = bytearray(_frame(msg))
    body[2] |= mavlink.MAVLINK_IFLAG_SIGNED
    crc = mavutil.x25crc(bytes(body[1:-2]) + bytes([msg.crc_extra]))
    frame = bytes(body[:-2]) + struct.pack("<H", crc.crc) + block
    if quadlink.signing.signature_valid(key, frame):
        return  # a 2^-48 chance: hypothesis found the key's signature
    decoded = receiver.mav.parse_buffer(frame) or []
    assert all(m.get_type() == "BAD_DATA" for m in decoded)
    assert guard.forged == 1 and guard.rejected == 1


@pytest.mark.parametrize("msg_id", [65536.0, -1.0, 1e9])
def test_a_message_interval_asked_of_an_id_past_16_bits_is_answered_not_raised(
    vehicle_server, msg_id
):
    """MESSAGE_INTERVAL's id is 16 bits: the fuzz found GET_MESSAGE_INTERVAL of 65536 raising
    from the encoder. It is answered FAILED now, as ArduPilot does."""
    server, _ = vehicle_server
    msg = mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, 0, msg_id, 0, 0, 0, 0, 0, 0
    )
    for decoded in _decode_all(_frame(msg)):
        server.handle(server.links[0], decoded)
