"""MAVLink 2 set-up and the one receive-and-parse path both processes use.

Every module of the project that speaks MAVLink imports ``mavutil`` and ``mavlink`` from here
(the package selected MAVLink 2 before pymavlink was imported). :func:`parse_datagram` turns
one received UDP datagram into messages: the screen (``quadlink.screen``) first, then frames
addressed to another system, then the signature of a signed frame, and only then pymavlink's
parser, each datagram on its own. What is refused comes back as BAD_DATA with the reason, and
:class:`RxCounts` tallies the reasons the same way on both sides.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from pymavlink import mavutil

from quadlink.screen import IFLAG_SIGNED, MARKER_V2, frame_length, screen_datagram, target_system

mavlink = mavutil.mavlink

SIGNING_REJECTION = "Invalid signature"
"""pymavlink's BAD_DATA reason for a frame its signing check refused (the guard counts them)."""

WRONG_TARGET = "wrong target"
"""BAD_DATA reason for a frame addressed to another system."""

UNSIGNED = "unsigned"
"""The screen's reason for an unsigned frame on a link that requires signing."""


def _bad(data: bytes, reason: str):
    return mavlink.MAVLink_bad_data(bytearray(data), reason)


def parse_datagram(conn, data: bytes, addr, guard=None, system_id: int | None = None) -> list:
    """The messages of one UDP datagram received on the pymavlink connection ``conn``.

    Parameters
    ----------
    conn : pymavlink ``mavudp``
        The connection the datagram arrived on; its parser decodes it.
    data : bytes
        The datagram.
    addr : tuple
        Its sender. A ``udpin`` link answers a sender (adds it to its clients) only once it sent
        a valid, and with signing authentic, frame: junk from many ports cannot make it send
        everything to all of them.
    guard : quadlink.signing.SignatureGuard, optional
        The link's signing guard: frames must be signed, and a single signed frame is
        checked before it is decoded.
    system_id : int, optional
        This process's system id: frames addressed to another system (``target_system`` not
        0) are refused without decoding, as a MAVLink router drops them. None accepts all
        (a passive monitor).

    Returns
    -------
    list
        Decoded messages in order, or one BAD_DATA whose ``reason`` says why the datagram was
        refused. A partial frame at the end of a datagram is dropped, so a truncated frame
        cannot swallow the start of the next (genuine) datagram.
    """
    reason = screen_datagram(data, guard is not None)
    if reason is not None:
        return [_bad(data, reason)]
    if system_id is not None and target_system(data) not in (None, 0, system_id):
        return [_bad(data, WRONG_TARGET)]
    if (
        guard is not None
        and data[0] == MARKER_V2
        and data[2] & IFLAG_SIGNED
        and len(data) == frame_length(data)  # one whole signed frame: check it first
        and not guard.authentic(data)
    ):
        return [_bad(data, SIGNING_REJECTION)]
    mav = conn.mav
    mav.buf, mav.buf_index = bytearray(), 0
    mav.expected_length = mavlink.HEADER_LEN_V1 + 2
    msgs = []
    msg = mav.parse_char(data)
    while msg is not None:
        msgs.append(msg)
        msg = mav.parse_char(b"")
    mav.buf, mav.buf_index = bytearray(), 0
    if not msgs:
        return [_bad(data, "no whole frame")]
    if acceptable(msgs[0]):
        conn.last_address = addr  # who sent the last valid datagram (as pymavlink's recv)
        if conn.udp_server:
            conn.clients.add(addr)  # answered from now on (as pymavlink's own recv does)
            conn.clients_last_alive[addr] = time.time()
    for m in msgs:
        conn.post_message(m)
    return msgs


def acceptable(msg) -> bool:
    """False for what the parser refused (BAD_DATA) or does not know (UNKNOWN_...)."""
    kind = msg.get_type()
    return kind != "BAD_DATA" and not kind.startswith("UNKNOWN_")


def recv_datagram(conn, guard=None, system_id: int | None = None) -> list | None:
    """The messages of the next datagram waiting on a pymavlink connection (see
    :func:`parse_datagram`), or None when nothing is waiting; on a stream link (TCP, serial)
    the next message pymavlink decodes."""
    if not isinstance(conn, mavutil.mavudp):
        msg = conn.recv_msg()
        return None if msg is None else [msg]
    try:
        data, addr = conn.port.recvfrom(65535)
    except (BlockingIOError, InterruptedError, ConnectionRefusedError):
        return None
    return parse_datagram(conn, data, addr, guard, system_id)


@dataclass
class RxCounts:
    """Refused traffic of one link, by reason (the signing guard keeps its own counts)."""

    bad_frames: int = 0
    wrong_target: int = 0

    def count(self, msg, guard=None) -> bool:
        """Tally ``msg`` if it is refused; True when it is acceptable."""
        if acceptable(msg):
            return True
        reason = getattr(msg, "reason", "")
        if reason == UNSIGNED and guard is not None:
            guard.unsigned += 1
        elif reason == WRONG_TARGET:
            self.wrong_target += 1
        elif reason != SIGNING_REJECTION:  # the guard counted those
            self.bad_frames += 1
        return False
