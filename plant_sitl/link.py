"""The vehicle's MAVLink links: one endpoint each, with its own stream schedule and counters.

A ``Link`` wraps a pymavlink connection (``udpin:HOST:PORT@PUSH_HOST:PUSH_PORT`` binds and pushes,
as PX4 SITL), collects what one tick sends into one datagram, and receives through
``quadlink.mav.parse_datagram`` (screen, addressee, signature, then the parser) with the
kernel's arrival stamp of each datagram where Linux gives one. ``receive`` serves every link
within a wall-time budget; ``RejectionReports`` turns what the links refused into rate-limited
reports.
"""

from __future__ import annotations

import contextlib
import ipaddress
import math
import platform
import select
import socket
import struct
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from plant_sitl.stream_modes import split_mode
from plant_sitl.streams import STREAMS
from quadlink.mav import RxCounts, mavutil, parse_datagram
from quadlink.signing import SignatureGuard, SigningSession

MAX_MESSAGES_PER_POLL = 1000
"""Accepted messages handled per link per poll; with POLL_BUDGET_S for everything, junk
included, a flood cannot stall the physics."""

RECEIVE_BUFFER_BYTES = 1 << 20
"""Socket receive buffer asked for on UDP links: traffic is handled once per physics tick, so
the socket holds what arrives in between, and bursts of junk must not push a genuine target
out (about 1,500 small datagrams; Linux grants at most net.core.rmem_max)."""

POLL_BUDGET_S = 0.0005
"""Least wall time one poll may spend handling messages."""


_OWN_SOCKET_ABI = ("alpha", "mips", "parisc", "sparc")  # Linux ports with other option numbers
SO_TIMESTAMPNS = (
    35 if sys.platform == "linux" and not platform.machine().startswith(_OWN_SOCKET_ABI) else None
)
"""Linux's socket option (asm-generic value; Python does not export it) that stamps every
received datagram with the kernel's arrival time, CLOCK_REALTIME, in a ``struct timespec``."""

SO_RXQ_OVFL = None if SO_TIMESTAMPNS is None else 40
"""Linux's socket option that hands, with each datagram, how many the kernel dropped so far
because the receive queue was full (a uint32)."""

_TIMESPEC = struct.Struct("@ll")
_DROPS = struct.Struct("@I")
_ANCILLARY_SPACE = socket.CMSG_SPACE(_TIMESPEC.size) + socket.CMSG_SPACE(_DROPS.size)


def enable_kernel_rx_stamps(sock: socket.socket) -> bool:
    """Ask the kernel to stamp each datagram ``sock`` receives, and to report the datagrams it
    drops on a full queue; False where it cannot (then the arrival is the time the vehicle
    reads it, later by up to a physics tick, and drops are not known)."""
    if SO_TIMESTAMPNS is None:
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    with contextlib.suppress(OSError):
        sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
    return True


def parse_link_url(url: str) -> tuple[str, tuple[str, int] | None]:
    """Split ``udpin:HOST:PORT@PUSH_HOST:PUSH_PORT`` into the pymavlink URL and the push address.

    Without ``@`` the URL is passed to pymavlink unchanged (``udpin:``, ``udpout:``, ``tcp:``...).
    With it, the link binds HOST:PORT, sends to PUSH_HOST:PUSH_PORT from the start, and also
    answers whoever talks to it (PX4 SITL's behaviour)."""
    if "@" not in url:
        return url, None
    base, push = url.rsplit("@", 1)
    if not base.startswith("udpin:"):
        raise ValueError(f"link {url!r}: a push address (@HOST:PORT) needs a udpin: URL")
    host, sep, port = push.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"link {url!r}: push address must be HOST:PORT, got {push!r}")
    return base, (host, int(port))


DEFAULT_LISTEN_ADDRESS = "127.0.0.1"
"""Where the default links listen: loopback only. PX4 SITL listens on every interface; a
simulated vehicle on a laptop should not be flyable from the whole network by default."""


def default_links(
    listen_address: str = DEFAULT_LISTEN_ADDRESS, instance: int = 0
) -> tuple[str, ...]:
    """PX4 SITL's ports for vehicle ``instance`` (PX4's ``-i``), listening on
    ``listen_address``: the offboard/API link (binds 14580+i, pushes to 127.0.0.1:14540+i;
    PX4's onboard mode) and the ground-station link (binds 18570+i, pushes to
    127.0.0.1:14550; NORMAL mode and PX4 SITL's overrides: ``plant_sitl.stream_modes``)."""
    return (
        f"udpin:{listen_address}:{14580 + instance}@127.0.0.1:{14540 + instance}#mode=onboard",
        f"udpin:{listen_address}:{18570 + instance}@127.0.0.1:14550#mode=gcs",
    )


DEFAULT_LINKS = default_links()


def ardupilot_links(
    listen_address: str = DEFAULT_LISTEN_ADDRESS, instance: int = 0
) -> tuple[str, ...]:
    """ArduPilot SITL's ports for vehicle ``instance`` (its ``-I``: ports + 10 N): SERIAL0 as a
    TCP server on 5760 (one client at a time, as ArduPilot's) and UDP out to 127.0.0.1:14550
    (where ``sim_vehicle.py``'s MAVProxy sends ground stations)."""
    return (
        f"tcpin:{listen_address}:{5760 + 10 * instance}",
        f"udpout:127.0.0.1:{14550 + 10 * instance}",
    )


def exposure(address: tuple) -> str:
    """How reachable a bound socket address is, said plainly for the start-up line."""
    host = address[0]
    if host in ("", "0.0.0.0", "::"):
        return "EVERY interface: anyone on the network can command this vehicle"
    try:
        loopback = ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False
    return "loopback only" if loopback else f"the network of {host}"


@dataclass
class LinkStats:
    """Per-link counters."""

    received: int = 0
    targets_applied: int = 0
    targets_ignored: int = 0
    targets_refused: int = 0
    queue_full: int = 0


class DatagramBuffer:
    """Collects the packets pymavlink writes during one tick and sends them as one datagram
    (as PX4 does): one wake-up of the receiver per sample instead of one per message."""

    MAX_BYTES = 1200  # stay under a typical MTU

    def __init__(self, conn) -> None:
        self._conn = conn
        self._chunks: list[bytes] = []
        self._size = 0

    def write(self, buf: bytes) -> None:
        """Queue one packet; flushes first when the datagram would grow past MAX_BYTES."""
        if self._size + len(buf) > self.MAX_BYTES:
            self.flush()
        self._chunks.append(bytes(buf))
        self._size += len(buf)

    def flush(self) -> None:
        """Send what is queued, if anything."""
        if self._chunks:
            self._conn.write(b"".join(self._chunks))
            self._chunks.clear()
            self._size = 0


class Link:
    """One MAVLink endpoint of the vehicle, with its own stream intervals (as PX4 instances)."""

    def __init__(
        self,
        url: str,
        system_id: int,
        component_id: int,
        rates_hz: dict[str, float],
        tick_us: int,
        signing: SigningSession | None = None,
        link_id: int = 0,
    ) -> None:
        base, push = parse_link_url(split_mode(url)[0])
        try:
            self.conn = mavutil.mavlink_connection(
                base, source_system=system_id, source_component=component_id, input=True
            )
        except (OSError, OverflowError) as exc:
            raise OSError(
                f"cannot open MAVLink link {url!r}: {exc} (give udpin:HOST:PORT[@HOST:PORT], "
                "udpout:HOST:PORT, tcpin:HOST:PORT or a serial device)"
            ) from exc
        if push is not None:
            port = self.conn
            if hasattr(port, "clients"):
                port.clients.add(push)
                port.clients_last_alive[push] = time.time()
            else:
                port.last_address = push
        self.url = url
        self.system_id = system_id
        self.guard = None if signing is None else SignatureGuard(self.conn, signing, link_id)
        self.buffer = DatagramBuffer(self.conn)
        self._kernel_stamps = False
        if isinstance(self.conn, mavutil.mavudp):
            self.conn.mav.file = self.buffer
            self._kernel_stamps = enable_kernel_rx_stamps(self.conn.port)
            with contextlib.suppress(OSError):  # the kernel caps it at net.core.rmem_max
                self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        self.rx_wall_s = 0.0
        self.rx = RxCounts()
        self._pending: deque = deque()
        self.tick_us = tick_us
        self.interval_us: dict[int, int] = {}
        self.next_due_us: dict[int, int] = {}
        self.group_rates_hz: dict[int, float] = {}
        """ArduPilot's stream-group rates (Hz) on this link, as REQUEST_DATA_STREAM set them."""
        for name, hz in rates_hz.items():
            self.set_interval(STREAMS[name], interval_us_from_hz(hz))
        self.stats = LinkStats()
        self.lockstep_partner = False
        self.awaiting_stamp_us: int | None = None
        self.last_imu_stamp_us: int | None = None
        self.last_imu_wall_s = 0.0

    @property
    def fd(self) -> int | None:
        """The socket's file descriptor, for select()."""
        return self.conn.fd

    @property
    def buffered(self) -> bool:
        """True when frames of an already received datagram may still wait in the parser."""
        return bool(self._pending)

    def recv_msg(self, deadline_s: float = math.inf):
        """The next acceptable message, or None when nothing (more) is waiting or the
        ``time.perf_counter()`` deadline has passed.

        On UDP each datagram goes through ``quadlink.mav.parse_datagram`` on its own (screen,
        addressee, signature, then the parser); what it refuses is counted here (``rx``; the
        signature guard counts its own) and skipped, so junk costs a receive and a screen."""
        conn = self.conn
        if not isinstance(conn, mavutil.mavudp):
            while time.perf_counter() <= deadline_s:
                self.rx_wall_s = time.time()
                msg = conn.recv_msg()
                if msg is None or self.rx.count(msg, self.guard):
                    return msg
            return None
        while True:
            while self._pending:  # the rest of the last datagram
                msg = self._pending.popleft()
                if self.rx.count(msg, self.guard):
                    return msg
            if time.perf_counter() > deadline_s:
                return None
            try:
                data, addr = self._recv(conn.port)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                return None
            self._pending.extend(parse_datagram(conn, data, addr, self.guard, self.system_id))

    def _recv(self, sock: socket.socket) -> tuple[bytes, object]:
        """One datagram and its sender; sets ``rx_wall_s`` to when it reached the socket (the
        kernel's stamp where there is one, else now), on the ``time.time()`` clock."""
        if not self._kernel_stamps:
            data, addr = sock.recvfrom(65535)
            self.rx_wall_s = time.time()
            return data, addr
        data, ancdata, _flags, addr = sock.recvmsg(65535, _ANCILLARY_SPACE)
        stamped = False
        for level, kind, cdata in ancdata:
            if level != socket.SOL_SOCKET:
                continue
            if kind == SO_TIMESTAMPNS and len(cdata) >= _TIMESPEC.size:
                sec, nsec = _TIMESPEC.unpack_from(cdata)
                self.rx_wall_s = sec + nsec * 1e-9
                stamped = True
            elif kind == SO_RXQ_OVFL and len(cdata) >= _DROPS.size:
                self.stats.queue_full = _DROPS.unpack_from(cdata)[0]  # a running total
        if not stamped:
            self.rx_wall_s = time.time()
        return data, addr

    def rejected(self) -> dict[str, int]:
        """Counts of refused traffic by reason."""
        out = {"bad": self.rx.bad_frames, "wrong target": self.rx.wrong_target}
        if self._kernel_stamps:  # datagrams the kernel dropped on a full receive queue
            out["queue full"] = self.stats.queue_full
        if self.guard is not None:
            out.update(unsigned=self.guard.unsigned, forged=self.guard.forged,
                       replayed=self.guard.replayed)  # fmt: skip
        return out

    def set_interval(self, msg_id: int, interval_us: int) -> int:
        """Stream ``msg_id`` every ``interval_us`` (0 disables); returns the interval in force,
        rounded to a whole number of physics ticks."""
        if interval_us <= 0:
            self.interval_us.pop(msg_id, None)
            self.next_due_us.pop(msg_id, None)
            return 0
        ticks = max(1, round(interval_us / self.tick_us))
        interval = ticks * self.tick_us
        self.interval_us[msg_id] = interval
        # a changed rate keeps the stream on its new interval's grid from t = 0: streams asked
        # at one rate go out together (the IMU sample with the position it is joined with),
        # whenever the request came (lockstep flights repeat exactly)
        due = self.next_due_us.get(msg_id, 0)
        self.next_due_us[msg_id] = -(-due // interval) * interval
        return interval

    def due(self, msg_id: int, now_us: int) -> bool:
        """True (and reschedule) when ``msg_id`` is due at ``now_us``."""
        nxt = self.next_due_us.get(msg_id)
        if nxt is None or now_us < nxt:
            return False
        interval = self.interval_us[msg_id]
        nxt += interval
        self.next_due_us[msg_id] = nxt if nxt > now_us else now_us + interval
        return True

    def describe_socket(self) -> str:
        """Where the link's socket is bound (read back from the socket) and how reachable
        that is, or where it sends for links that bind nothing."""
        conn = self.conn
        if isinstance(conn, mavutil.mavudp) and not conn.udp_server:
            return f"sends to {conn.destination_addr[0]}:{conn.destination_addr[1]}"
        if isinstance(conn, mavutil.mavtcp):
            return f"connected to {conn.destination_addr[0]}:{conn.destination_addr[1]}"
        sock = conn.listen if isinstance(conn, mavutil.mavtcpin) else getattr(conn, "port", None)
        if not isinstance(sock, socket.socket):
            return "a serial device"
        bound = sock.getsockname()
        return f"listening on {bound[0]}:{bound[1]}, {exposure(bound)}"

    def close(self) -> None:
        """Close the socket."""
        self.conn.close()


def interval_us_from_hz(rate_hz: float) -> int:
    """Message interval in µs of a rate in Hz; 0 Hz (or less) disables the stream."""
    if not math.isfinite(rate_hz):
        raise ValueError(f"stream rate must be finite, got {rate_hz}")
    return 0 if rate_hz <= 0 else round(1e6 / rate_hz)


def receive(
    links: Sequence[Link], timeout_s: float, handle: Callable[[Link, object], None]
) -> bool:
    """Wait up to ``timeout_s`` (wall) for traffic on ``links`` and pass each accepted message
    to ``handle(link, msg)``; True if any came.

    Handling stops at ``timeout_s`` (at least POLL_BUDGET_S) after the wait began, and after
    MAX_MESSAGES_PER_POLL messages per link: under a flood the physics tick stays on time and
    the excess waits in the socket (where the kernel drops what does not fit)."""
    fds = [lk.fd for lk in links]
    budget_end = time.perf_counter() + max(timeout_s, POLL_BUDGET_S)
    buffered = any(lk.buffered for lk in links)  # frames the socket would not show
    try:
        ready, _, _ = select.select(fds, [], [], 0.0 if buffered else max(timeout_s, 0.0))
    except InterruptedError:
        return False
    got = False
    for link in links:
        if link.fd not in ready and not link.buffered:
            continue
        for _ in range(MAX_MESSAGES_PER_POLL):
            msg = link.recv_msg(budget_end)
            if msg is None:
                break
            got = True
            handle(link, msg)
    return got


REJECTION_REPORT_S = 1.0
"""At most one STATUSTEXT about rejected traffic per this much simulated time."""


class RejectionReports:
    """The texts of reports about refused input, at most one per REJECTION_REPORT_S of
    simulated time (the others are counted and mentioned in the next)."""

    def __init__(self, n_links: int) -> None:
        self._reported_us = -(10**12)
        self._suppressed = 0
        self._counts: list[dict[str, int]] = [{} for _ in range(n_links)]

    def due(self, now_us: int) -> bool:
        """True when a report may go out at ``now_us``."""
        return (now_us - self._reported_us) * 1e-6 >= REJECTION_REPORT_S

    def text(self, now_us: int, text: str) -> str | None:
        """``text`` to send now (with the count of those held back since the last), or None
        when one went out less than REJECTION_REPORT_S ago."""
        if not self.due(now_us):
            self._suppressed += 1
            return None
        self._reported_us = now_us
        if self._suppressed:
            text = f"{text} (+{self._suppressed} more)"
            self._suppressed = 0
        return text

    def link_texts(self, now_us: int, links: Sequence[Link]) -> list[str]:
        """What each link refused since its last report, one text per link that did."""
        out = []
        for i, link in enumerate(links):
            now = link.rejected()
            before = self._counts[i]
            new = {k: v - before.get(k, 0) for k, v in now.items() if v > before.get(k, 0)}
            if new:
                self._counts[i] = now
                detail = ", ".join(f"{v} {k}" for k, v in new.items())
                text = self.text(now_us, f"Link {i} dropped {detail}")
                if text is not None:
                    out.append(text)
        return out
