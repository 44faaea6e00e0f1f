"""``.tlog`` files, as MAVProxy and QGroundControl write them and ``mavlogdump.py`` reads them:
each packet preceded by its big-endian 64-bit wall-clock stamp in µs."""

from __future__ import annotations

import os
import struct
import time

from quadlink.durable import DurableLog


class TlogWriter:
    """A tlog of both directions of a link; whole frames, on disk within 0.1 s
    (``quadlink.durable``)."""

    def __init__(self, path: str | os.PathLike) -> None:
        self._file = DurableLog(path)

    def write(self, msgbuf: bytes) -> None:
        """Append one packet stamped with the wall clock."""
        usec = int(time.time() * 1e6) & ~3
        self._file.write(struct.pack(">Q", usec) + bytes(msgbuf))

    def close(self) -> None:
        """Flush and close the file."""
        self._file.close()
