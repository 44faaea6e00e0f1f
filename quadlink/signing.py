"""MAVLink 2 signing shared by every link of a process: one timestamp, one replay table.

The signing specification (mavlink.io, "Message Signing") asks three things of a system that
signs, which pymavlink leaves to its user:

* **One replay table for all channels.** A frame is fresh when its timestamp is newer than the
  last accepted one of its stream, the stream being (system id, component id, link id) as
  written in the frame. pymavlink keeps that table per connection, so a frame captured on one
  link of a vehicle and replayed on another is fresh there. :class:`SigningSession` holds the
  table once per process, and every :class:`SignatureGuard` (one per link) consults it.
* **Timestamps that never go back.** What a process signs is stamped with 10 µs ticks since
  2015-01-01 UTC, one more on every frame, and never less than before, across its links and
  across restarts, even when the clock steps back or a restart falls in the same tick:
  :class:`TimestampStore` keeps the last one used with the key in a file beside it (raised at
  least every ``SAVE_INTERVAL_S`` and at exit), and a session starts from the larger of the
  clock and that value.
* **Signature before state.** pymavlink's own check records a frame's timestamp before it
  compares the signature, so one forged frame stamped far in the future would make every later
  genuine frame of its stream look like a replay. The guard compares the signature first; only
  authentic frames reach the replay table.

A process is single-threaded in its MAVLink handling (the vehicle's loop, the offboard's loop),
so the session takes no lock; processes sharing a key file share its timestamp file under an
advisory lock.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import stat
import time
from collections.abc import Callable

from quadlink.mav import mavlink

try:
    import fcntl
except ImportError:  # not on Windows: the file is then shared without a lock
    fcntl = None

KEY_BYTES = 32
SIGNATURE_BYTES = 6
MAVLINK_EPOCH_UNIX_S = 1_420_070_400
"""2015-01-01 00:00:00 UTC, the origin of signing timestamps."""
TICKS_PER_S = 100_000
"""Signing timestamps count 10 µs ticks."""
NEW_STREAM_WINDOW_TICKS = 60 * TICKS_PER_S
"""A stream not heard before is accepted only if its first timestamp is at most a minute behind
this process's own (as in pymavlink and the C library)."""
SAVE_INTERVAL_S = 10.0
"""Wall seconds between raises of the stored timestamp while signing (the spec: at least once a
minute)."""
TIMESTAMP_SUFFIX = ".timestamp"


def load_key(path: str | os.PathLike) -> bytes:
    """The 32-byte secret in ``path``; ValueError/FileNotFoundError with what to do otherwise."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise FileNotFoundError(
            f"signing key {os.fspath(path)!r} not found (create one with quad-keygen FILE)"
        ) from None
    if st.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ValueError(
            f"signing key {os.fspath(path)!r} is readable by others "
            f"(mode {stat.S_IMODE(st.st_mode):o}): chmod 600 it"
        )
    with open(path, "rb") as f:
        key = f.read(KEY_BYTES + 1)
    if len(key) != KEY_BYTES:
        raise ValueError(
            f"signing key {os.fspath(path)!r} must hold exactly {KEY_BYTES} bytes, "
            f"got {len(key)}{'+' if len(key) > KEY_BYTES else ''} (make one with quad-keygen FILE)"
        )
    return key


def ticks_from_unix_s(unix_s: float) -> int:
    """The signing timestamp (10 µs ticks since 2015-01-01 UTC) of a Unix time (0 before)."""
    return max(0, int((unix_s - MAVLINK_EPOCH_UNIX_S) * TICKS_PER_S))


def frame_timestamp(frame: bytes) -> tuple[int, int]:
    """(link id, timestamp) of a whole signed MAVLink 2 frame."""
    tail = bytes(frame[-13:-6])
    return tail[0], int.from_bytes(tail[1:], "little")


def signature_valid(secret_key: bytes, msgbuf: bytes) -> bool:
    """Whether the last 6 bytes of a signed frame are its SHA-256 signature under the key."""
    digest = hashlib.sha256(secret_key + bytes(msgbuf[:-SIGNATURE_BYTES])).digest()
    return hmac.compare_digest(digest[:SIGNATURE_BYTES], bytes(msgbuf[-SIGNATURE_BYTES:]))


class TimestampStore:
    """The last signing timestamp used with a key, in a small file (mode 0600) shared by every
    process of this host that signs with the key: read at start, only ever raised, under an
    advisory lock so that two processes cannot lower each other's value."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = os.fspath(path)

    @classmethod
    def beside_key(cls, key_path: str | os.PathLike) -> TimestampStore:
        """The store of the key in ``key_path``: ``KEY_PATH.timestamp``."""
        return cls(os.fspath(key_path) + TIMESTAMP_SUFFIX)

    def load(self) -> int:
        """The stored timestamp (0 when there is none yet)."""
        return self.raise_to(0)

    def raise_to(self, ticks: int) -> int:
        """Store ``ticks`` unless a larger value is stored; returns what is stored after."""
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o600)
        except OSError as exc:
            raise OSError(
                f"cannot keep the signing timestamp in {self.path!r}: {exc.strerror} (the "
                "folder of the key file must be writable: the timestamp that signing must "
                "never repeat is kept there across restarts)"
            ) from None
        try:
            if fcntl is not None:
                fcntl.flock(fd, fcntl.LOCK_EX)
            stored = self._parse(os.pread(fd, 64, 0))
            if ticks > stored:
                os.pwrite(fd, b"%020d\n" % ticks, 0)
                stored = ticks
            return stored
        finally:
            os.close(fd)  # releases the lock

    def _parse(self, data: bytes) -> int:
        text = data.decode("ascii", "replace").strip()
        if not text:
            return 0
        if not text.isdigit():
            raise ValueError(
                f"signing timestamp file {self.path!r} holds {text[:24]!r}, not a timestamp: "
                "it keeps the last MAVLink signing timestamp used with the key; delete it to "
                "start from the clock"
            )
        return int(text)


class SigningSession:
    """One process's signing state for one key, shared by all its links.

    ``timestamp`` (read by pymavlink as it signs each frame, then written back one higher) is
    never less than the clock, than anything signed before, or than the stored value at start;
    ``streams`` is the replay table, (system id, component id, link id) -> last accepted
    timestamp. With a store, the timestamp is kept there every ``SAVE_INTERVAL_S`` and on
    :meth:`close`."""

    def __init__(
        self,
        secret_key: bytes,
        store: TimestampStore | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        if len(secret_key) != KEY_BYTES:
            raise ValueError(f"signing key must be {KEY_BYTES} bytes, got {len(secret_key)}")
        self.secret_key = bytes(secret_key)
        self.streams: dict[tuple[int, int, int], int] = {}
        self._clock = clock
        self._store = store
        self._next = ticks_from_unix_s(clock())
        if store is not None:
            self._next = max(self._next, store.load() + 1)
        self._saved_at_s = clock()
        self.save_error: str | None = None

    @classmethod
    def from_key_file(cls, key_path: str | os.PathLike) -> SigningSession:
        """The key in ``key_path`` with its timestamp kept beside it."""
        session = cls(load_key(key_path), TimestampStore.beside_key(key_path))
        session.save()  # fails now, with its reason, if the folder is not writable
        return session

    @property
    def timestamp(self) -> int:
        """The next timestamp to sign with."""
        now_s = self._clock()
        self._next = max(self._next, ticks_from_unix_s(now_s))
        # abs(): a clock stepped back must not postpone the next save
        if self._store is not None and abs(now_s - self._saved_at_s) >= SAVE_INTERVAL_S:
            try:
                self.save()
            except (OSError, ValueError) as exc:  # signing goes on; close() says it again
                self.save_error = str(exc)
        return self._next

    @timestamp.setter
    def timestamp(self, ticks: int) -> None:
        self._next = max(self._next, int(ticks))

    def fresh(self, frame: bytes, src_system: int, src_component: int) -> bool:
        """Replay test of an authentic frame, recorded when it passes: newer than the last
        accepted frame of its stream, or, for a stream not heard before, at most
        ``NEW_STREAM_WINDOW_TICKS`` behind this process's timestamp."""
        link_id, ticks = frame_timestamp(frame)
        stream = (src_system, src_component, link_id)
        last = self.streams.get(stream)
        if last is None:
            if ticks + NEW_STREAM_WINDOW_TICKS < self.timestamp:
                return False
        elif ticks <= last:
            return False
        self.streams[stream] = ticks
        self.timestamp = ticks  # pymavlink's rule: never sign behind what was accepted
        return True

    def save(self) -> None:
        """Raise the stored timestamp to everything signed so far (no-op without a store)."""
        if self._store is not None:
            self._store.raise_to(self._next)
            self._saved_at_s = self._clock()
            self.save_error = None

    def close(self) -> str | None:
        """Save at exit; what went wrong, as text, if the timestamp could not be kept."""
        try:
            self.save()
        except (OSError, ValueError) as exc:
            self.save_error = str(exc)
        return self.save_error


class _LinkSigning(mavlink.MAVLinkSigning):
    """pymavlink's per-connection signing record, with the timestamp and the replay table of
    the process's session instead of its own."""

    def __init__(self, session: SigningSession, link_id: int, allow_unsigned) -> None:
        self._session = session
        super().__init__()
        self.secret_key = session.secret_key
        self.link_id = link_id
        self.sign_outgoing = True
        self.allow_unsigned_callback = allow_unsigned
        self.stream_timestamps = session.streams

    @property
    def timestamp(self) -> int:
        return self._session.timestamp

    @timestamp.setter
    def timestamp(self, ticks: int) -> None:
        self._session.timestamp = ticks


class SignatureGuard:
    """Signing on one pymavlink connection (one link of the process): signs what it sends with
    the session's timestamp and ``link_id``, accepts only frames whose signature verifies and
    that the session's replay table finds fresh.

    Counters: ``forged`` (bad signature), ``replayed`` (authentic but not newer than its
    stream, on whichever link it was first heard), ``unsigned`` (no signature at all).
    Rejected frames come out of pymavlink as BAD_DATA."""

    def __init__(self, conn, session: SigningSession, link_id: int = 0) -> None:
        if not isinstance(session, SigningSession):
            raise TypeError("SignatureGuard wants the process's SigningSession, not a key")
        self.session = session
        self.forged = 0
        self.replayed = 0
        self.unsigned = 0
        self._failed = False
        self._verified = b""
        conn.mav.signing = _LinkSigning(session, link_id, self._unsigned)
        conn.mav.check_signature = self._check

    def authentic(self, frame: bytes) -> bool:
        """Whether one whole signed frame carries a valid signature (counted as forged if not),
        for checking before the frame is decoded: a flood of forged frames then costs a hash
        each, not a decode. (The replay check follows, after decoding.)"""
        if signature_valid(self.session.secret_key, frame):
            self._verified = bytes(frame)  # the decoder's check need not hash it again
            return True
        self.forged += 1
        return False

    def _check(self, msgbuf, src_system: int, src_component: int) -> bool:
        self._failed = True
        verified, self._verified = self._verified, b""
        frame = bytes(msgbuf)
        if frame != verified and not signature_valid(self.session.secret_key, frame):
            self.forged += 1
            return False
        if not self.session.fresh(frame, src_system, src_component):
            self.replayed += 1
            return False
        self._failed = False
        return True

    def _unsigned(self, mav, msg_id: int) -> bool:
        # pymavlink asks this also for a signed frame that failed _check: not counted twice
        if self._failed:
            self._failed = False
        else:
            self.unsigned += 1
        return False

    @property
    def rejected(self) -> int:
        """All frames refused for signing reasons."""
        return self.forged + self.replayed + self.unsigned
