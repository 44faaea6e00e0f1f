"""A cheap first look at each received datagram, before pymavlink's parser sees it.

Junk must cost little, or a flood of it takes the CPU the physics and the controller need:
pymavlink's parser and decoder cost about ten microseconds a frame, this screen about one. It
reads only the first frame's header and checks, in order: a MAVLink marker, the length the
header declares, the signature flag (when the link requires signing), a message id the dialect
knows, and the checksum (with the message's CRC_EXTRA, as the decoder would). What passes is
parsed by pymavlink as before; what fails is dropped with the reason. :func:`target_system`
reads the addressee of a frame without decoding it (as MAVLink routers do), so frames for
another system are dropped without decoding as well. (A "frame" here is a MAVLink frame, the
bytes of one message on the wire; the module is named for what it does, screening datagrams.)
"""

from __future__ import annotations

import re
import struct

from pymavlink import mavutil

MARKER_V1 = 0xFE
MARKER_V2 = 0xFD
HEADER_V1 = 6
HEADER_V2 = 10
SIGNATURE_BLOCK = 13
IFLAG_SIGNED = 0x01

_CRC_EXTRA: dict[int, int] = {
    msg_id: cls.crc_extra for msg_id, cls in mavutil.mavlink.mavlink_map.items()
}


def _target_system_offset(cls) -> int | None:
    """Byte offset of ``target_system`` in the wire payload of message class ``cls`` (fields in
    wire order, as its struct format lists them), or None when it has none."""
    names = cls.ordered_fieldnames
    tokens = re.findall(r"(\d*)([a-zA-Z?])", cls.unpacker.format.lstrip("<"))
    if "target_system" not in names or len(tokens) != len(names):
        return None
    offset = 0
    for name, (count, code) in zip(names, tokens, strict=True):
        if name == "target_system":
            return offset
        offset += struct.calcsize(f"<{count}{code}")
    return None


_TARGET_OFFSET: dict[int, int] = {
    msg_id: off
    for msg_id, cls in mavutil.mavlink.mavlink_map.items()
    if (off := _target_system_offset(cls)) is not None
}


def screen_datagram(data: bytes, signing: bool) -> str | None:
    """Why the first frame of ``data`` cannot be an acceptable message, or None (parse it).

    Reasons: "not MAVLink" (no marker, or shorter than any frame), "truncated" (shorter than
    the frame's declared length), "unknown flags" (MAVLink 2 incompatibility flags other than
    signed), "unsigned" (``signing`` and the frame carries no signature), "unknown message id",
    "bad CRC"."""
    n = len(data)
    if n < HEADER_V1 + 2 or data[0] not in (MARKER_V1, MARKER_V2):
        return "not MAVLink"
    if data[0] == MARKER_V2:
        if n < HEADER_V2 + 2:
            return "truncated"
        flags = data[2]
        if flags & ~IFLAG_SIGNED:
            return "unknown flags"
        signed = bool(flags & IFLAG_SIGNED)
        end = HEADER_V2 + data[1]
        msg_id = data[7] | data[8] << 8 | data[9] << 16
    else:
        signed = False
        end = HEADER_V1 + data[1]
        msg_id = data[5]
    if n < end + 2 + (SIGNATURE_BLOCK if signed else 0):
        return "truncated"
    if signing and not signed:
        return "unsigned"
    crc_extra = _CRC_EXTRA.get(msg_id)
    if crc_extra is None:
        return "unknown message id"
    crc = mavutil.x25crc(data[1:end])
    crc.accumulate(bytes((crc_extra,)))
    if crc.crc != data[end] | data[end + 1] << 8:
        return "bad CRC"
    return None


def frame_length(data: bytes) -> int:
    """The length of a screened datagram's first frame, signature included."""
    if data[0] == MARKER_V2:
        return HEADER_V2 + data[1] + 2 + (SIGNATURE_BLOCK if data[2] & IFLAG_SIGNED else 0)
    return HEADER_V1 + data[1] + 2


def target_system(data: bytes) -> int | None:
    """The system a screened datagram's first frame is addressed to, read from the payload
    without decoding: None when the message has no ``target_system`` field, 0 (broadcast) when
    MAVLink 2 trimmed the byte away as a trailing zero."""
    if data[0] == MARKER_V2:
        msg_id, header = data[7] | data[8] << 8 | data[9] << 16, HEADER_V2
    else:
        msg_id, header = data[5], HEADER_V1
    offset = _TARGET_OFFSET.get(msg_id)
    if offset is None:
        return None
    return data[header + offset] if offset < data[1] else 0
