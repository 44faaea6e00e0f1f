"""MAVLink FTP (FILE_TRANSFER_PROTOCOL) answered as a vehicle with no files (pure, no I/O).

PX4 sets the FTP capability in AUTOPILOT_VERSION (``quadlink.px4_release``) and serves its file
system over it (``src/modules/mavlink/mavlink_ftp.cpp``, ``MavlinkFTP::_process_request``).
plant-sitl announces the capability as the release does, so clients that try FTP (a ground
station's parameter or metadata download) get an answer instead of a time-out: session resets
and terminations are acknowledged, a directory listing or a file opened for reading is not
found, reads and writes find no session, anything else is an unknown command. Each client
then falls back to the message protocols, as it does on a vehicle without the files it asked
for.
"""

from __future__ import annotations

import struct

PAYLOAD_BYTES = 251
HEADER = struct.Struct("<HBBBBBBI")
"""seq_number, session, opcode, size, req_opcode, burst_complete, padding, offset."""

OP_TERMINATE_SESSION = 1
OP_RESET_SESSIONS = 2
OP_ACK = 128
OP_NAK = 129
ERR_FAIL = 1
ERR_INVALID_SESSION = 4
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_NOT_FOUND = 10

_NOT_FOUND = {3, 4, 11, 14}
"""ListDirectory, OpenFileRO, OpenFileWO, CalcFileCRC32: there is no such path."""
_NO_SESSION = {5, 7, 12, 15}
"""ReadFile, WriteFile, TruncateFile, BurstReadFile: no file was opened."""
_REFUSED = {6, 8, 9, 10, 13}
"""CreateFile, RemoveFile, CreateDirectory, RemoveDirectory, Rename: nothing can be written."""


def reply(payload: bytes | list[int]) -> bytes | None:
    """The answer payload (251 bytes) to a request payload, or None for what is no request
    (an ACK or NAK, or a payload too short for the header)."""
    data = bytes(payload)
    if len(data) < HEADER.size:
        return None
    seq, session, opcode, *_ = HEADER.unpack_from(data)
    if opcode in (OP_ACK, OP_NAK):
        return None
    if opcode in (OP_TERMINATE_SESSION, OP_RESET_SESSIONS):
        answer, size, body = OP_ACK, 0, b""
    else:
        if opcode in _NOT_FOUND:
            error = ERR_FILE_NOT_FOUND
        elif opcode in _NO_SESSION:
            error = ERR_INVALID_SESSION
        elif opcode in _REFUSED:
            error = ERR_FAIL
        else:
            error = ERR_UNKNOWN_COMMAND
        answer, size, body = OP_NAK, 1, bytes([error])
    head = HEADER.pack((seq + 1) & 0xFFFF, session, answer, size, opcode, 0, 0, 0)
    return (head + body).ljust(PAYLOAD_BYTES, b"\0")
