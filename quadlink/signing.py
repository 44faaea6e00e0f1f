"""MAVLink 2 signing for the vehicle's links, with a guard against pymavlink's timestamp lock-out.

pymavlink's ``MAVLink.check_signature`` stores the frame's timestamp for its (link id, system,
component) stream before it compares the signature, so one forged frame stamped far in the future
makes every later genuine frame of that stream look like a replay. :class:`SignatureGuard` checks
the signature first and hands only authentic frames to pymavlink's own check (which then does the
replay test and records the timestamp). The vehicle (``plant_sitl``) and the offboard both use
it, as a vehicle and a ground station share the MAVLink library.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import stat

KEY_BYTES = 32
SIGNATURE_BYTES = 6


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


def signature_valid(secret_key: bytes, msgbuf: bytes) -> bool:
    """Whether the last 6 bytes of a signed frame are its SHA-256 signature under the key."""
    digest = hashlib.sha256(secret_key + bytes(msgbuf[:-SIGNATURE_BYTES])).digest()
    return hmac.compare_digest(digest[:SIGNATURE_BYTES], bytes(msgbuf[-SIGNATURE_BYTES:]))


class SignatureGuard:
    """Signing on one pymavlink ``MAVLink`` object: signs what it sends, accepts only frames
    whose signature verifies and whose timestamp is newer than the last authentic one.

    Counters: ``forged`` (bad signature), ``replayed`` (authentic but old timestamp),
    ``unsigned`` (no signature at all). Rejected frames come out of pymavlink as BAD_DATA."""

    def __init__(self, conn, secret_key: bytes, link_id: int = 0) -> None:
        if len(secret_key) != KEY_BYTES:
            raise ValueError(f"signing key must be {KEY_BYTES} bytes, got {len(secret_key)}")
        self.forged = 0
        self.replayed = 0
        self.unsigned = 0
        self._failed = False
        self._verified = b""
        conn.setup_signing(
            secret_key, sign_outgoing=True, allow_unsigned_callback=self._unsigned, link_id=link_id
        )
        self._key = secret_key
        self._pymavlink_check = conn.mav.check_signature
        conn.mav.check_signature = self._check

    def authentic(self, frame: bytes) -> bool:
        """Whether one whole signed frame carries a valid signature (counted as forged if not),
        for checking before the frame is decoded: a flood of forged frames then costs a hash
        each, not a decode. (The replay check stays with pymavlink, after decoding.)"""
        if signature_valid(self._key, frame):
            self._verified = bytes(frame)  # the decoder's check need not hash it again
            return True
        self.forged += 1
        return False

    def _check(self, msgbuf, src_system: int, src_component: int) -> bool:
        self._failed = True
        verified, self._verified = self._verified, b""
        if bytes(msgbuf) != verified and not signature_valid(self._key, msgbuf):
            self.forged += 1
            return False
        if not self._pymavlink_check(msgbuf, src_system, src_component):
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
