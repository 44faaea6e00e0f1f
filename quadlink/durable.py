"""Log files that survive the process being killed: whole records, written out often.

Records (CSV lines, tlog frames) are queued in memory and handed to the kernel with one
``os.write`` per batch at least every ``flush_s`` of wall time, so a process killed with SIGKILL
loses at most the last ``flush_s`` of records; the file is ``fsync``-ed every ``fsync_s`` so an
operating-system crash loses at most that much (the fsync runs on a helper thread, so a slow
disk never stalls the caller's loop). Only whole records are ever queued: a reader
sees complete records, plus at worst one cut short at the very end by a kill during the last
write (the CSV readers of this project skip a short last row; a tlog reader stops at it).
Both processes write their logs (CSV and tlog) with it.
"""

from __future__ import annotations

import os
import threading
import time


class DurableLog:
    """An append-only log file of whole records, flushed every ``flush_s`` (wall clock).

    ``write`` takes ``str`` (text logs; one or more whole lines, as ``csv.writer`` calls it) or
    ``bytes`` (binary logs; one whole frame)."""

    def __init__(self, path: str | os.PathLike, flush_s: float = 0.1, fsync_s: float = 1.0) -> None:
        if not (flush_s >= 0 and fsync_s >= flush_s):
            raise ValueError(f"want 0 <= flush_s <= fsync_s, got {flush_s}, {fsync_s}")
        self.path = os.fspath(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pending: list[bytes] = []
        self._flush_s = flush_s
        self._fsync_s = fsync_s
        self._last_flush = time.monotonic()
        self._last_fsync = self._last_flush
        self._syncer: threading.Thread | None = None
        self.records = 0

    def write(self, record: str | bytes) -> None:
        """Queue one whole record; writes the queue out when ``flush_s`` has passed."""
        if self._fd < 0:
            raise ValueError(f"log {self.path} is closed")
        self._pending.append(record.encode() if isinstance(record, str) else bytes(record))
        self.records += 1
        if time.monotonic() - self._last_flush >= self._flush_s:
            self.flush()

    def flush(self) -> None:
        """Hand every queued record to the kernel now (and fsync when ``fsync_s`` has passed)."""
        now = time.monotonic()
        self._last_flush = now
        if self._pending:
            data = memoryview(b"".join(self._pending))
            self._pending.clear()
            while data:
                data = data[os.write(self._fd, data) :]
        if now - self._last_fsync >= self._fsync_s and not (
            self._syncer and self._syncer.is_alive()
        ):
            self._last_fsync = now
            self._syncer = threading.Thread(target=os.fsync, args=(self._fd,), daemon=True)
            self._syncer.start()

    def close(self) -> None:
        """Write out, fsync and close (idempotent)."""
        if self._fd < 0:
            return
        self.flush()
        if self._syncer is not None:
            self._syncer.join()
        os.fsync(self._fd)
        os.close(self._fd)
        self._fd = -1

    def __enter__(self) -> DurableLog:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
