"""The one receive-and-parse path both processes use (``quadlink.mav``), over real UDP sockets
with the real pymavlink codec: what it refuses and why, how it counts, when it answers a
sender, and that the offboard's link now runs the same checks as the vehicle's."""

from __future__ import annotations

import socket
import time

import pytest

from offboard.link import VehicleLink
from quadlink.mav import (
    SIGNING_REJECTION,
    WRONG_TARGET,
    RxCounts,
    mavlink,
    mavutil,
    parse_datagram,
    recv_datagram,
)
from quadlink.signing import SignatureGuard, SigningSession

KEY = bytes(range(32))


class _Frames:
    """Encodes messages as (system, component) into bytes, signed with ``key`` if given."""

    def __init__(self, system: int = 1, component: int = 1, key: bytes | None = None):
        self.out: list[bytes] = []
        self.mav = mavlink.MAVLink(self, srcSystem=system, srcComponent=component)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)

    def write(self, buf: bytes) -> None:
        self.out.append(bytes(buf))

    def __call__(self, msg) -> bytes:
        self.mav.send(msg)
        return self.out[-1]


def _heartbeat():
    return mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3)


def _command(target: int):
    return mavlink.MAVLink_command_long_message(target, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)


@pytest.fixture
def conn():
    c = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=1, source_component=1)
    yield c
    c.close()


def _address(conn) -> tuple[str, int]:
    return conn.port.getsockname()


def test_a_valid_datagram_is_decoded_and_its_sender_answered(conn):
    frames = _Frames()
    data = frames(_heartbeat()) + frames(_command(1))
    msgs = parse_datagram(conn, data, ("127.0.0.1", 40000))
    assert [m.get_type() for m in msgs] == ["HEARTBEAT", "COMMAND_LONG"]
    assert ("127.0.0.1", 40000) in conn.clients and conn.last_address == ("127.0.0.1", 40000)


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"\x00" * 30, "not MAVLink"),
        (_Frames()(_heartbeat())[:-3], "truncated"),
        (_Frames()(_heartbeat())[:-2] + b"\x00\x00", "bad CRC"),
    ],
)
def test_junk_is_refused_with_its_reason_and_its_sender_not_answered(conn, data, reason):
    (msg,) = parse_datagram(conn, data, ("127.0.0.1", 40001))
    assert msg.get_type() == "BAD_DATA" and msg.reason == reason
    assert ("127.0.0.1", 40001) not in conn.clients
    counts = RxCounts()
    assert not counts.count(msg) and counts.bad_frames == 1


def test_a_frame_for_another_system_is_refused_without_decoding(conn):
    data = _Frames()(_command(7))
    (msg,) = parse_datagram(conn, data, ("127.0.0.1", 40002), system_id=1)
    assert msg.get_type() == "BAD_DATA" and msg.reason == WRONG_TARGET
    counts = RxCounts()
    counts.count(msg)
    assert counts.wrong_target == 1 and counts.bad_frames == 0
    for target in (0, 1):  # broadcast and this system pass
        (ok,) = parse_datagram(conn, _Frames()(_command(target)), ("127.0.0.1", 40002), system_id=1)
        assert ok.get_type() == "COMMAND_LONG"
    (passive,) = parse_datagram(conn, data, ("127.0.0.1", 40002))  # a monitor accepts all
    assert passive.get_type() == "COMMAND_LONG"


def test_with_signing_unsigned_and_forged_frames_are_counted_by_the_guard(conn):
    guard = SignatureGuard(conn, SigningSession(KEY))
    counts = RxCounts()
    (unsigned,) = parse_datagram(conn, _Frames()(_heartbeat()), ("127.0.0.1", 40003), guard)
    assert unsigned.reason == "unsigned" and not counts.count(unsigned, guard)
    forged = _Frames(key=bytes(32))(_heartbeat())
    (bad,) = parse_datagram(conn, forged, ("127.0.0.1", 40003), guard)
    assert bad.reason == SIGNING_REJECTION and not counts.count(bad, guard)
    assert (guard.unsigned, guard.forged, counts.bad_frames) == (1, 1, 0)
    assert ("127.0.0.1", 40003) not in conn.clients
    (good,) = parse_datagram(conn, _Frames(key=KEY)(_heartbeat()), ("127.0.0.1", 40003), guard)
    assert good.get_type() == "HEARTBEAT" and counts.count(good, guard)
    assert ("127.0.0.1", 40003) in conn.clients


def test_recv_datagram_reads_one_datagram_from_the_socket(conn):
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        frames = _Frames()
        sender.sendto(frames(_heartbeat()) + frames(_heartbeat()), _address(conn))
        sender.sendto(frames(_command(1)), _address(conn))
        conn.port.setblocking(True)
        conn.port.settimeout(5.0)
        first = recv_datagram(conn)
        second = recv_datagram(conn)
        assert [m.get_type() for m in first] == ["HEARTBEAT", "HEARTBEAT"]
        assert [m.get_type() for m in second] == ["COMMAND_LONG"]
        conn.port.setblocking(False)
        assert recv_datagram(conn) is None
    finally:
        sender.close()


def test_the_offboard_link_drops_frames_addressed_to_another_system():
    link = VehicleLink("udpin:127.0.0.1:0", source_system=1)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        frames = _Frames(system=1, component=1)
        addr = link.conn.port.getsockname()
        sender.sendto(frames(_command(9)), addr)
        sender.sendto(frames(_heartbeat()), addr)
        got: list[str] = []
        deadline = time.monotonic() + 30.0
        while "HEARTBEAT" not in got and time.monotonic() < deadline:
            got += [m.get_type() for m in link.receive(0.5)]
        assert got == ["HEARTBEAT"]
        assert link.rx.wrong_target == 1 and link.rx.bad_frames == 0
    finally:
        sender.close()
        link.close()
