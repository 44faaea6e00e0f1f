"""A lossy UDP link between the vehicle and the offboard process, for tests and demos.

Topology (loopback only)::

    plant-sitl  --push-->  [vehicle side, bound]  proxy  [offboard side]  --> offboard (udpin)
                <--------  answers the vehicle's last address    <-------- replies to the proxy

Each direction has its own seeded faults (:class:`LinkFaults`): independent loss, a delay with
uniform jitter, duplication, and reordering (a held-back packet is overtaken by the next ones),
plus outages (wall-clock windows during which nothing passes). The same seed gives the same
decisions for the same packet sequence.
"""

from __future__ import annotations

import argparse
import heapq
import ipaddress
import random
import select
import signal
import socket
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from quadlink.sched import DEFAULT_NICE, set_thread_nice


@dataclass(frozen=True)
class LinkFaults:
    """Faults of one direction: probabilities in [0, 1], times in seconds (wall clock)."""

    loss: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_hold_s: float = 0.005

    def __post_init__(self) -> None:
        for name in ("loss", "duplicate", "reorder"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be a probability in [0, 1], got {value}")
        for name in ("delay_s", "jitter_s", "reorder_hold_s"):
            value = getattr(self, name)
            if not (value >= 0.0 and value < 60.0):
                raise ValueError(f"{name} must lie in [0, 60) s, got {value}")
        if self.jitter_s > self.delay_s:
            raise ValueError(
                f"jitter {self.jitter_s} s exceeds the delay {self.delay_s} s: a packet cannot "
                "leave before it arrived (raise the delay or lower the jitter)"
            )


@dataclass
class DirectionStats:
    """What one direction did with the datagrams it received."""

    received: int = 0
    dropped: int = 0
    outage_dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    forwarded: int = 0


@dataclass
class _Direction:
    faults: LinkFaults
    rng: random.Random
    stats: DirectionStats = field(default_factory=DirectionStats)

    def schedule(self, now_s: float) -> list[float]:
        """Departure times (empty: dropped) for one datagram arriving at ``now_s``."""
        f = self.faults
        self.stats.received += 1
        if self.rng.random() < f.loss:
            self.stats.dropped += 1
            return []
        copies = 1
        if self.rng.random() < f.duplicate:
            copies = 2
            self.stats.duplicated += 1
        times = []
        for _ in range(copies):
            t = now_s + f.delay_s + self.rng.uniform(-f.jitter_s, f.jitter_s)
            if self.rng.random() < f.reorder:
                t += f.reorder_hold_s
                self.stats.reordered += 1
            times.append(t)
        return times


def loopback_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` with a loopback HOST (ValueError otherwise: this tool stays on 127.0.0.0/8)."""
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) < 65536:
        raise ValueError(f"address must be HOST:PORT, got {text!r}")
    host = "127.0.0.1" if host in ("", "localhost") else host
    try:
        ok = ipaddress.ip_address(host).is_loopback
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f"address {text!r} is not on loopback: only 127.x.x.x is allowed")
    return host, int(port)


class LinkProxy:
    """Forwards datagrams between a vehicle-side socket and an offboard address, with faults.

    ``vehicle_bind`` is where the plant pushes its traffic; ``offboard_addr`` is where the
    offboard listens. Start with :meth:`start` (a daemon thread) or run :meth:`serve` in the
    foreground; :meth:`close` stops it and closes both sockets."""

    def __init__(
        self,
        vehicle_bind: tuple[str, int],
        offboard_addr: tuple[str, int],
        to_offboard: LinkFaults = LinkFaults(),
        to_vehicle: LinkFaults = LinkFaults(),
        seed: int = 0,
        outages: Sequence[tuple[float, float]] = (),
    ) -> None:
        loopback_address(f"{vehicle_bind[0]}:{vehicle_bind[1]}")
        loopback_address(f"{offboard_addr[0]}:{offboard_addr[1]}")
        for start, length in outages:
            if not (start >= 0 and length > 0):
                raise ValueError(f"outage ({start}, {length}): want start >= 0 s, length > 0 s")
        self.offboard_addr = offboard_addr
        self.vehicle_addr: tuple[str, int] | None = None
        self._vehicle_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._offboard_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._vehicle_sock.bind(vehicle_bind)
            self._offboard_sock.bind((offboard_addr[0], 0))
        except OSError as exc:
            self.close()
            raise OSError(f"linkproxy: cannot bind {vehicle_bind}: {exc}") from exc
        master = random.Random(seed)
        self.up = _Direction(to_offboard, random.Random(master.getrandbits(64)))
        self.down = _Direction(to_vehicle, random.Random(master.getrandbits(64)))
        self._outages = [(float(s), float(s) + float(n)) for s, n in outages]
        self._forced_outage = False
        self._queue: list[tuple[float, int, bool, bytes]] = []
        self._seq = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.priority = ""
        self._t0 = time.monotonic()

    @property
    def vehicle_side(self) -> tuple[str, int]:
        """The bound vehicle-side address (give it to plant-sitl as its push address)."""
        return self._vehicle_sock.getsockname()

    def set_outage(self, active: bool) -> None:
        """Cut (True) or restore (False) both directions now, besides the scheduled outages."""
        self._forced_outage = active

    def in_outage(self, now_s: float | None = None) -> bool:
        """Whether nothing passes at ``now_s`` (monotonic clock; default now)."""
        t = (time.monotonic() if now_s is None else now_s) - self._t0
        return self._forced_outage or any(a <= t < b for a, b in self._outages)

    def _receive(self, sock: socket.socket, to_offboard: bool, now_s: float) -> None:
        direction = self.up if to_offboard else self.down
        while True:
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ICMP port unreachable reported on a later recv
            if to_offboard:
                self.vehicle_addr = addr
            if self.in_outage(now_s):
                direction.stats.received += 1
                direction.stats.outage_dropped += 1
                continue
            for t in direction.schedule(now_s):
                heapq.heappush(self._queue, (t, self._seq, to_offboard, data))
                self._seq += 1

    def _send_due(self, now_s: float) -> None:
        while self._queue and self._queue[0][0] <= now_s:
            _, _, to_offboard, data = heapq.heappop(self._queue)
            if to_offboard:
                sock, addr, stats = self._offboard_sock, self.offboard_addr, self.up.stats
            else:
                sock, addr, stats = self._vehicle_sock, self.vehicle_addr, self.down.stats
            if addr is None:
                continue
            try:
                sock.sendto(data, addr)
                stats.forwarded += 1
            except OSError:
                continue  # the other end is not there (yet): the datagram is lost, as on a link

    def serve(self, duration_s: float | None = None) -> None:
        """Forward until :meth:`close` (or ``duration_s`` of wall time).

        The forwarding thread asks for the priority the vehicle and the offboard run at
        (``quadlink.sched``): an emulated network must not add the host's scheduling delays to
        the delay it was told to emulate (``priority`` says whether it got it)."""
        self.priority = set_thread_nice(DEFAULT_NICE)
        for sock in (self._vehicle_sock, self._offboard_sock):
            sock.setblocking(False)
        end = None if duration_s is None else time.monotonic() + duration_s
        socks = [self._vehicle_sock, self._offboard_sock]
        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            now = time.monotonic()
            timeout = 0.05
            if self._queue:
                timeout = min(timeout, max(0.0, self._queue[0][0] - now))
            try:
                ready, _, _ = select.select(socks, [], [], timeout)
            except (OSError, ValueError):
                return  # sockets closed under us
            now = time.monotonic()
            if self._vehicle_sock in ready:
                self._receive(self._vehicle_sock, True, now)
            if self._offboard_sock in ready:
                self._receive(self._offboard_sock, False, now)
            self._send_due(time.monotonic())

    def start(self) -> LinkProxy:
        """Run :meth:`serve` in a daemon thread; returns self."""
        self._thread = threading.Thread(target=self.serve, name="linkproxy", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop forwarding and close both sockets."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self._vehicle_sock.close()
        self._offboard_sock.close()

    def __enter__(self) -> LinkProxy:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def summary(self) -> str:
        """One line per direction of what happened to the datagrams."""

        def line(name: str, s: DirectionStats) -> str:
            return (
                f"{name}: rx {s.received}, forwarded {s.forwarded}, lost {s.dropped}, "
                f"outage {s.outage_dropped}, duplicated {s.duplicated}, reordered {s.reordered}"
            )

        up, down = (
            line("vehicle->offboard", self.up.stats),
            line("offboard->vehicle", self.down.stats),
        )
        return f"{up}; {down}"


def _outage(text: str) -> tuple[float, float]:
    start, sep, length = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return float(start), float(length)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--outage wants START:SECONDS, got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    """The command-line options."""
    p = argparse.ArgumentParser(
        prog="quad-linkproxy",
        description="Lossy UDP link on loopback between plant-sitl and offboard: loss, delay, "
        "jitter, duplication, reordering and outages, seeded. Point plant-sitl's push address "
        "at --listen and run offboard with --connect udpin:HOST:PORT of --forward.",
    )
    p.add_argument(
        "--listen",
        default="127.0.0.1:14540",
        metavar="HOST:PORT",
        help="vehicle side: bind here; plant-sitl pushes here (default 127.0.0.1:14540)",
    )
    p.add_argument(
        "--forward",
        default="127.0.0.1:14541",
        metavar="HOST:PORT",
        help="offboard side: forward to the offboard here (default 127.0.0.1:14541)",
    )
    p.add_argument("--loss", type=float, default=0.0, help="loss probability per datagram")
    p.add_argument("--delay-ms", type=float, default=0.0, help="one-way delay (ms)")
    p.add_argument("--jitter-ms", type=float, default=0.0, help="uniform ± jitter (ms)")
    p.add_argument("--duplicate", type=float, default=0.0, help="duplication probability")
    p.add_argument(
        "--reorder",
        type=float,
        default=0.0,
        help="probability a datagram is held back --reorder-hold-ms so that later ones overtake it",
    )
    p.add_argument("--reorder-hold-ms", type=float, default=5.0, help="(default 5)")
    p.add_argument(
        "--outage",
        type=_outage,
        action="append",
        default=[],
        metavar="START:SECONDS",
        help="cut both ways from START for SECONDS (wall, since start; repeatable)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S wall seconds")
    return p  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    """Run the proxy until Ctrl-C/SIGTERM (or --duration); 2 on bad options."""
    args = build_parser().parse_args(argv)
    try:
        faults = LinkFaults(
            loss=args.loss,
            delay_s=args.delay_ms * 1e-3,
            jitter_s=args.jitter_ms * 1e-3,
            duplicate=args.duplicate,
            reorder=args.reorder,
            reorder_hold_s=args.reorder_hold_ms * 1e-3,
        )
        proxy = LinkProxy(
            loopback_address(args.listen),
            loopback_address(args.forward),
            faults,
            faults,
            seed=args.seed,
            outages=args.outage,
        )
    except (ValueError, OSError) as exc:
        print(f"quad-linkproxy: {exc}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: proxy._stop.set())
    print(f"quad-linkproxy: {args.listen} <-> {args.forward}", file=sys.stderr, flush=True)
    try:
        proxy.serve(args.duration)
    except KeyboardInterrupt:
        pass
    finally:
        summary = proxy.summary()
        proxy.close()
    print(f"quad-linkproxy: {summary}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
