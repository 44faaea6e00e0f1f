"""Hostile MAVLink traffic for robustness tests: loopback only, bounded in count and time.

Kinds of datagram (:data:`KINDS`), each built fresh from a seeded generator:

``random``      random bytes (sometimes starting with a MAVLink marker)
``truncated``   a valid frame cut short
``bad_crc``     a valid frame with its checksum flipped
``unknown_id``  a well-formed MAVLink 2 frame of a message id no dialect defines
``nan``         CRC-valid SET_ACTUATOR_CONTROL_TARGET with NaN, inf or out-of-range controls
``wrong_target`` CRC-valid actuator targets and commands for another system
``bad_signature`` a signed frame whose signature is made with another key

:func:`flood` sends them at a given packet rate for a bounded time and count.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import random
import socket
import struct
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable, Sequence

from quadlink.mav import mavlink, mavutil
from tools.linkproxy import loopback_address

UNKNOWN_MSG_ID = 0xFFFF00
"""A 24-bit message id outside every dialect."""

MAX_PACKETS = 2_000_000
MAX_DURATION_S = 60.0
MAX_RATE_PPS = 200_000.0


class _Sink:
    def __init__(self) -> None:
        self.last = b""

    def write(self, buf: bytes) -> None:
        self.last = bytes(buf)


class FrameFactory:
    """Builds hostile datagrams with a seeded generator and pymavlink's own encoder."""

    def __init__(self, seed: int = 0, source_system: int = 1, source_component: int = 191) -> None:
        self.rng = random.Random(seed)
        self._sink = _Sink()
        self._mav = mavlink.MAVLink(self._sink, srcSystem=source_system,
                                    srcComponent=source_component)  # fmt: skip
        self._signer = mavlink.MAVLink(self._sink, srcSystem=source_system,
                                       srcComponent=source_component)  # fmt: skip
        self._signer.signing.secret_key = self.rng.randbytes(32)
        self._signer.signing.sign_outgoing = True
        self._signer.signing.timestamp = self.rng.getrandbits(40)

    def _pack(self, msg, mav=None) -> bytes:
        (mav or self._mav).send(msg)
        return self._sink.last

    def valid(self) -> bytes:
        """A well-formed, harmless frame (a heartbeat or an in-range actuator target)."""
        if self.rng.random() < 0.5:
            return self._pack(mavlink.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3))
        controls = [self.rng.uniform(-1, 1) for _ in range(3)] + [self.rng.random()] + [0.0] * 4
        return self._pack(mavlink.MAVLink_set_actuator_control_target_message(
            self.rng.getrandbits(40), 0, 1, 1, controls))  # fmt: skip

    def random(self) -> bytes:
        """Random bytes, a third of them starting with a MAVLink 1 or 2 marker."""
        data = bytearray(self.rng.randbytes(self.rng.randint(1, 300)))
        if self.rng.random() < 1 / 3:
            data[0] = self.rng.choice((0xFD, 0xFE))
        return bytes(data)

    def truncated(self) -> bytes:
        """A valid frame cut at a random point."""
        frame = self.valid()
        return frame[: self.rng.randint(1, len(frame) - 1)]

    def bad_crc(self) -> bytes:
        """A valid frame with a wrong checksum."""
        frame = bytearray(self.valid())
        frame[-2] ^= self.rng.randint(1, 255)
        return bytes(frame)

    def unknown_id(self) -> bytes:
        """A MAVLink 2 frame (length, header and a checksum) of an id no dialect has."""
        payload = self.rng.randbytes(self.rng.randint(1, 64))
        msg_id = UNKNOWN_MSG_ID + self.rng.randint(0, 255)
        header = struct.pack("<BBBBBBBHB", 0xFD, len(payload), 0, 0, self.rng.getrandbits(8), 1,
                             191, msg_id & 0xFFFF, msg_id >> 16)  # fmt: skip
        crc = mavutil.x25crc(header[1:] + payload)
        return header + payload + struct.pack("<H", crc.crc)

    def nan(self) -> bytes:
        """A CRC-valid actuator target whose controls are NaN, ±inf or out of range."""
        bad = self.rng.choice((math.nan, math.inf, -math.inf, 1e30, -5.0, 3.0))
        controls = [0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0]
        controls[self.rng.randint(0, 3)] = bad
        return self._pack(mavlink.MAVLink_set_actuator_control_target_message(
            self.rng.getrandbits(40), 0, 1, 1, controls))  # fmt: skip

    def wrong_target(self) -> bytes:
        """A CRC-valid arm command or actuator target for system 42."""
        if self.rng.random() < 0.5:
            return self._pack(mavlink.MAVLink_command_long_message(
                42, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0))  # fmt: skip
        return self._pack(mavlink.MAVLink_set_actuator_control_target_message(
            self.rng.getrandbits(40), 0, 42, 1, [0.0, 0.0, 0.0, 1.0, 0, 0, 0, 0]))  # fmt: skip

    def bad_signature(self) -> bytes:
        """A full-thrust actuator target signed with a key nobody else has, stamped far ahead."""
        self._signer.signing.timestamp = max(self._signer.signing.timestamp, 2**47)
        full = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
        msg = mavlink.MAVLink_set_actuator_control_target_message(
            self.rng.getrandbits(40), 0, 1, 1, full
        )
        return self._pack(msg, self._signer)


KINDS: dict[str, Callable[[FrameFactory], bytes]] = {
    "random": FrameFactory.random,
    "truncated": FrameFactory.truncated,
    "bad_crc": FrameFactory.bad_crc,
    "unknown_id": FrameFactory.unknown_id,
    "nan": FrameFactory.nan,
    "wrong_target": FrameFactory.wrong_target,
    "bad_signature": FrameFactory.bad_signature,
}
"""The hostile datagram kinds by name."""


def flood(
    target: tuple[str, int],
    kinds: Sequence[str] = tuple(KINDS),
    rate_pps: float = 1000.0,
    duration_s: float = 1.0,
    max_packets: int = 100_000,
    seed: int = 0,
    factory: FrameFactory | None = None,
    stop: threading.Event | None = None,
) -> Counter:
    """Send hostile datagrams to ``target`` (loopback only) at ``rate_pps`` until ``duration_s``
    (wall), ``max_packets`` or ``stop`` is set; returns how many of each kind were sent.

    Datagrams are built ahead in a pool of at most 4096 and cycled, so the rate is bounded by the
    socket, not by the encoder. The rate is kept on average (bursts of 1 ms)."""
    loopback_address(f"{target[0]}:{target[1]}")
    unknown = [k for k in kinds if k not in KINDS]
    if unknown or not kinds:
        raise ValueError(f"unknown kind(s) {unknown or '(none given)'}; valid: {', '.join(KINDS)}")
    if not (0 < rate_pps <= MAX_RATE_PPS):
        raise ValueError(f"rate must lie in (0, {MAX_RATE_PPS:g}] packets/s, got {rate_pps}")
    if not (0 < duration_s <= MAX_DURATION_S):
        raise ValueError(f"duration must lie in (0, {MAX_DURATION_S:g}] s, got {duration_s}")
    if not (0 < max_packets <= MAX_PACKETS):
        raise ValueError(f"max_packets must lie in (0, {MAX_PACKETS}], got {max_packets}")
    factory = factory or FrameFactory(seed)
    pool_size = min(max_packets, 4096)
    pool = []
    for i in range(pool_size):
        kind = kinds[i % len(kinds)]
        pool.append((kind, KINDS[kind](factory)))
    sent: Counter = Counter()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        t0 = time.perf_counter()
        n = 0
        while n < max_packets:
            now = time.perf_counter() - t0
            if now >= duration_s or (stop is not None and stop.is_set()):
                break
            due = min(max_packets, int(now * rate_pps) + 1)
            while n < due:
                kind, data = pool[n % pool_size]
                with contextlib.suppress(OSError):  # nobody listening: still counts as sent
                    sock.sendto(data, target)
                sent[kind] += 1
                n += 1
            time.sleep(max(0.0, min(0.001, (n / rate_pps) - (time.perf_counter() - t0))))
    finally:
        sock.close()
    return sent


def main(argv: Sequence[str] | None = None) -> int:
    """Flood a loopback port; 2 on bad options."""
    p = argparse.ArgumentParser(
        prog="quad-hostile",
        description="Send hostile MAVLink datagrams to a loopback UDP port (bounded in count "
        "and time) to test that a vehicle or offboard endpoint survives them.",
    )
    p.add_argument("target", help="HOST:PORT on loopback, e.g. 127.0.0.1:14580")
    p.add_argument("--kind", action="append", choices=sorted(KINDS),
                   help="datagram kind (repeatable; default all)")  # fmt: skip
    p.add_argument("--rate", type=float, default=1000.0, help="packets per second (default 1000)")
    p.add_argument("--duration", type=float, default=1.0, help="seconds (default 1)")
    p.add_argument("--max-packets", type=int, default=100_000, help="(default 100000)")
    p.add_argument("--seed", type=int, default=0, help="(default 0)")
    args = p.parse_args(argv)
    try:
        target = loopback_address(args.target)
        sent = flood(target, args.kind or tuple(KINDS), args.rate, args.duration,
                     args.max_packets, args.seed)  # fmt: skip
    except ValueError as exc:
        print(f"quad-hostile: {exc}", file=sys.stderr)
        return 2
    total = sum(sent.values())
    detail = ", ".join(f"{k} {v}" for k, v in sorted(sent.items()))
    print(f"quad-hostile: sent {total} datagrams to {args.target} ({detail})", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
