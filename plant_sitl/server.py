"""The simulated vehicle behind MAVLink 2 endpoints, behaving like a PX4 SITL vehicle.

The server owns the clock: physics advances in integer microsecond ticks and every message it
sends carries that simulated time. Three timing modes: real time (deadlines on the wall clock,
never ``sleep(dt)``, so no drift), faster than real time (the same deadlines scaled by a speed
factor) and lockstep (the physics waits for the actuator target answering the last HIGHRES_IMU
sample). The MAVLink mapping is DESIGN.md's: SET_ACTUATOR_CONTROL_TARGET group 0 drives the
motors while armed in OFFBOARD; the rest of the vehicle (modes, arming, streams, failsafe) is
the small state machine below.
"""

from __future__ import annotations

import contextlib
import math
import platform
import select
import socket
import struct
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TextIO

import numpy as np

from plant_sitl.autopilot import BuiltinAutopilot
from plant_sitl.rotation import rotation_matrix
from quadlink import px4
from quadlink.actuators import controls_from_thrust_torque, thrust_torque_from_controls
from quadlink.logs import TRUTH_LOG_COLUMNS
from quadlink.mav import RxCounts, mavlink, mavutil, parse_datagram
from quadlink.quat import q_mavlink_from_xyzw
from quadlink.signing import SignatureGuard

FLOWN_MODES: frozenset[tuple[int, int]] = frozenset(
    {
        (px4.MAIN_MANUAL, 0),
        (px4.MAIN_POSCTL, 0),
        (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER),
        (px4.MAIN_AUTO, px4.SUB_AUTO_LAND),
        (px4.MAIN_OFFBOARD, 0),
    }
)
"""The PX4 modes this vehicle flies; a request for any other is refused."""

CAPABILITY_SET_ACTUATOR_TARGET = 1024
"""AUTOPILOT_VERSION capability bit 10, MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET until the
message was deprecated (RESERVED3 in today's common.xml): this vehicle does take the message."""

MAX_MESSAGES_PER_POLL = 1000
"""Accepted messages handled per link per poll; with POLL_BUDGET_S for everything, junk
included, a flood cannot stall the physics."""

RECEIVE_BUFFER_BYTES = 1 << 20
"""Socket receive buffer asked for on UDP links: traffic is handled once per physics tick, so
the socket holds what arrives in between, and bursts of junk must not push a genuine target
out (about 1,500 small datagrams; Linux grants at most net.core.rmem_max)."""

POLL_BUDGET_S = 0.0005
"""Least wall time one poll may spend handling messages."""

MAX_LAG_S = 0.002
"""How far (wall s) the real-time physics may fall behind its schedule and still catch up.
Further behind (the host did not run the vehicle: a loaded or slow machine), the schedule slips:
simulated time pauses for the missed wall time instead of being run off in a burst, as a
simulator whose host cannot keep up slows down. A burst would turn the host's scheduling delay
into vehicle-time actuation delay (the controller's answers to the burst's samples arrive after
the burst), which no real vehicle has and which the paper's gains tolerate only up to ~20 ms;
with the slip the vehicle-time delay is the link's and the offboard's, within MAX_LAG_S.
Slips are counted (exit summary, ``--stats`` ``slips`` and ``slipped_s``)."""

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


REJECTION_REPORT_S = 1.0
"""At most one STATUSTEXT about rejected traffic per this much simulated time."""

FORCE_DISARM_MAGIC = 21196.0
"""MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm in the air (as PX4)."""

HOME_LAT_DEG = 47.397742
HOME_LON_DEG = 8.545594
HOME_ALT_M = 488.0
"""Geodetic home of the local NED origin (PX4 SITL's default), for GLOBAL_POSITION_INT."""
EARTH_RADIUS_M = 6_378_137.0

STREAMS: dict[str, int] = {
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    "EXTENDED_SYS_STATE": mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "ATTITUDE_QUATERNION": mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "GLOBAL_POSITION_INT": mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "ACTUATOR_CONTROL_TARGET": mavlink.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
    "HIGHRES_IMU": mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
}
"""Streamed messages by name, in the order they are sent within a tick: HIGHRES_IMU last, since
it is the offboard's control trigger and the lockstep's sample."""

DEFAULT_RATES_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "ATTITUDE": 10.0,
    "ATTITUDE_QUATERNION": 100.0,
    "LOCAL_POSITION_NED": 100.0,
    "GLOBAL_POSITION_INT": 5.0,
    "ACTUATOR_CONTROL_TARGET": 10.0,
    "HIGHRES_IMU": 100.0,
}
"""Default stream rates of every link (the control rate for the three the offboard flies on)."""


def euler_from_q(q_xyzw: Sequence[float]) -> tuple[float, float, float]:
    """Z-Y-X (roll, pitch, yaw) in rad of a scalar-last quaternion, for the ATTITUDE message."""
    R = rotation_matrix(q_xyzw)
    roll = math.atan2(R[2, 1], R[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def geodetic_from_ned(p_ned: Sequence[float]) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_m AMSL) of a local NED point, flat-earth about the home point."""
    lat = HOME_LAT_DEG + math.degrees(float(p_ned[0]) / EARTH_RADIUS_M)
    lon = HOME_LON_DEG + math.degrees(
        float(p_ned[1]) / (EARTH_RADIUS_M * math.cos(math.radians(HOME_LAT_DEG)))
    )
    return lat, lon, HOME_ALT_M - float(p_ned[2])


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


DEFAULT_LINKS = ("udpin:0.0.0.0:14580@127.0.0.1:14540", "udpin:0.0.0.0:18570@127.0.0.1:14550")
"""PX4 SITL's ports: offboard/API link and ground-station link."""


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
        signing_key: bytes | None = None,
        link_id: int = 0,
    ) -> None:
        base, push = parse_link_url(url)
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
        self.guard = (
            None if signing_key is None else SignatureGuard(self.conn, signing_key, link_id)
        )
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
        self.interval_us[msg_id] = ticks * self.tick_us
        self.next_due_us.setdefault(msg_id, 0)
        return ticks * self.tick_us

    def due(self, msg_id: int, now_us: int) -> bool:
        """True (and reschedule) when ``msg_id`` is due at ``now_us``."""
        nxt = self.next_due_us.get(msg_id)
        if nxt is None or now_us < nxt:
            return False
        interval = self.interval_us[msg_id]
        nxt += interval
        self.next_due_us[msg_id] = nxt if nxt > now_us else now_us + interval
        return True

    def close(self) -> None:
        """Close the socket."""
        self.conn.close()


def interval_us_from_hz(rate_hz: float) -> int:
    """Message interval in µs of a rate in Hz; 0 Hz (or less) disables the stream."""
    if not math.isfinite(rate_hz):
        raise ValueError(f"stream rate must be finite, got {rate_hz}")
    return 0 if rate_hz <= 0 else round(1e6 / rate_hz)


@dataclass
class TimingStats:
    """Wall-clock figures measured by the vehicle: sample-to-target latency (from sending a
    HIGHRES_IMU to the arrival of the actuator target stamped with it, by the kernel's receive
    stamp where there is one), intervals between the arrivals of successive answered targets
    (their deviation from the median is the jitter), the tick lateness, and the simulated /
    wall time spent in lockstep. Times are ``time.time()`` seconds."""

    latencies_s: list[float] = field(default_factory=list)
    tick_late_s: list[float] = field(default_factory=list)
    target_intervals_s: list[float] = field(default_factory=list)
    lockstep_sim_s: float = 0.0
    lockstep_wall_s: float = 0.0
    slips: int = 0
    slipped_s: float = 0.0
    _last_arrival_s: float | None = None

    def target_arrived(self, now_s: float, sample_sent_s: float) -> None:
        """Record one actuator target answering the latest sample."""
        self.latencies_s.append(now_s - sample_sent_s)
        if self._last_arrival_s is not None:
            self.target_intervals_s.append(now_s - self._last_arrival_s)
        self._last_arrival_s = now_s

    def to_dict(self) -> dict[str, float | int | None]:
        """Percentiles (ms) and the lockstep speed, for ``--stats``."""

        def pct(values: list[float], q: float) -> float | None:
            return float(np.percentile(values, q) * 1e3) if values else None

        iv = self.target_intervals_s
        period = float(np.median(iv)) if iv else None
        dev = [abs(x - period) for x in iv] if period is not None else []
        return {
            "targets": len(self.latencies_s),
            "latency_median_ms": pct(self.latencies_s, 50),
            "latency_p99_ms": pct(self.latencies_s, 99),
            "period_median_ms": None if period is None else period * 1e3,
            "jitter_p99_ms": pct(dev, 99),
            "period_max_ms": pct(iv, 100),
            "period_mean_ms": float(np.mean(iv) * 1e3) if iv else None,
            "tick_late_p99_ms": pct(self.tick_late_s, 99),
            "slips": self.slips,
            "slipped_s": self.slipped_s,
            "lockstep_sim_s": self.lockstep_sim_s,
            "lockstep_wall_s": self.lockstep_wall_s,
            "lockstep_speed": (
                self.lockstep_sim_s / self.lockstep_wall_s if self.lockstep_wall_s > 0 else None
            ),
        }


@dataclass(frozen=True)
class ServerConfig:
    """Timing, streams and failsafe of the vehicle server."""

    links: tuple[str, ...] = DEFAULT_LINKS
    physics_hz: float = 1000.0
    rates_hz: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_RATES_HZ))
    speed: float = 1.0
    lockstep: bool = False
    lockstep_wait_s: float = 1.0
    offboard_timeout_s: float = 0.5
    failsafe: str = "land"
    landed_disarm_s: float = 0.5
    duration_s: float | None = None
    system_id: int = 1
    component_id: int = mavlink.MAV_COMP_ID_AUTOPILOT1
    signing_key: bytes | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.physics_hz) and self.physics_hz > 0):
            raise ValueError(f"physics rate must be > 0 Hz, got {self.physics_hz}")
        if (1e6 / self.physics_hz) != round(1e6 / self.physics_hz):
            raise ValueError(
                f"physics rate {self.physics_hz} Hz gives no whole number of µs per tick: "
                "use e.g. 1000, 500 or 2000 Hz"
            )
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise ValueError(f"--speed must be > 0, got {self.speed}")
        if self.failsafe not in ("land", "kill"):
            raise ValueError(f"unknown failsafe {self.failsafe!r}: use 'land' or 'kill'")
        if not self.offboard_timeout_s > 0:
            raise ValueError(f"offboard timeout must be > 0 s, got {self.offboard_timeout_s}")
        if not self.links:
            raise ValueError("the vehicle needs at least one MAVLink link")
        unknown = sorted(set(self.rates_hz) - set(STREAMS))
        if unknown:
            raise ValueError(
                f"unknown stream(s) {', '.join(unknown)}; streamable: {', '.join(STREAMS)}"
            )


class VehicleServer:
    """The vehicle: dynamics + sensors behind MAVLink links, flight modes, arming, failsafe.

    ``quad`` is a ``plant_sitl.dynamics.Quadrotor``, ``sensors`` a ``SensorModel``, ``vehicle``
    the truth ``VehicleModel`` (its maxima de-normalise the actuator targets)."""

    def __init__(
        self,
        quad,
        sensors,
        vehicle,
        config: ServerConfig,
        truth_log: TextIO | None = None,
        log: Callable[[str], None] | None = None,
    ) -> None:
        self.quad = quad
        self.sensors = sensors
        self.vehicle = vehicle
        self.config = config
        self.tick_us = round(1e6 / config.physics_hz)
        self.thrust_max_n = float(vehicle.thrust_max_n)
        self.torque_max_nm = np.asarray(vehicle.torque_max_nm, dtype=float)
        self.autopilot = BuiltinAutopilot(
            vehicle.mass_kg, vehicle.inertia_kg_m2, self.thrust_max_n, self.torque_max_nm
        )
        self._log = log or (lambda text: print(f"plant-sitl: {text}", file=sys.stderr, flush=True))
        self.links = [
            Link(
                u,
                config.system_id,
                config.component_id,
                config.rates_hz,
                self.tick_us,
                config.signing_key,
                link_id=i,
            )
            for i, u in enumerate(config.links)
        ]
        self.truth_log = truth_log
        if truth_log is not None:
            truth_log.write(",".join(TRUTH_LOG_COLUMNS) + "\n")
        self.now_us = 0
        self.armed = False
        self.mode = (px4.MAIN_POSCTL, 0)
        self.failsafe_active = False
        self.last_target_us: int | None = None
        self.thrust_n = 0.0
        self.torque_nm = np.zeros(3)
        self._ground_since_us: int | None = None
        self._truth_cache = quad.truth()
        self._truth_tick_us = 0
        self._sample = None
        self._sample_tick_us = -1
        self._stop = False
        self._refusal_reported_us = -(10**12)
        self._rejection_reported_us = -(10**12)
        self._rejections_reported: list[dict[str, int]] = [{} for _ in self.links]
        self._suppressed_reports = 0
        self.lockstep_dropouts = 0
        self.timing = TimingStats()
        self._imu_just_sent = False
        self._apply_motors()

    # --- state -------------------------------------------------------------------------------
    @property
    def mode_name(self) -> str:
        """Readable PX4 mode name."""
        return px4.MODE_NAMES[self.mode]

    @property
    def custom_mode(self) -> int:
        """HEARTBEAT custom_mode of the current mode."""
        return px4.custom_mode(*self.mode)

    @property
    def on_ground(self) -> bool:
        """Whether the vehicle rests on the ground (truth)."""
        return bool(self._truth().on_ground)

    def offboard_signal_ok(self) -> bool:
        """A valid actuator target arrived within the offboard timeout (simulated time)."""
        if self.last_target_us is None:
            return False
        return (self.now_us - self.last_target_us) * 1e-6 <= self.config.offboard_timeout_s

    def stop(self) -> None:
        """Ask the run loop to return (signal-safe)."""
        self._stop = True

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT on every link and a line on stderr."""
        self._log(text)
        data = text.encode("ascii", "replace")[:50]
        for link in self.links:
            link.conn.mav.statustext_send(severity, data)

    def _set_armed(self, armed: bool, why: str) -> None:
        if armed == self.armed:
            return
        self.armed = armed
        if not armed:
            self.thrust_n, self.torque_nm = 0.0, np.zeros(3)
            self.failsafe_active = False
        self._ground_since_us = None
        self._apply_motors()
        self.statustext(mavlink.MAV_SEVERITY_INFO, f"{'Armed' if armed else 'Disarmed'}: {why}")
        self._send_heartbeats()

    def _set_mode(self, mode: tuple[int, int], why: str) -> None:
        if mode == self.mode:
            return
        self.mode = mode
        if mode[0] != px4.MAIN_OFFBOARD:
            est = self._sensor_sample()
            self.autopilot.engage(mode == (px4.MAIN_AUTO, px4.SUB_AUTO_LAND), est.p_ned, est.q)
        self.statustext(mavlink.MAV_SEVERITY_INFO, f"Mode {self.mode_name}: {why}")
        self._send_heartbeats()

    def _apply_motors(self) -> None:
        if self.armed:
            self.quad.set_command(self.thrust_n, self.torque_nm)
        else:
            self.quad.set_command(0.0, np.zeros(3))

    # --- command handling ---------------------------------------------------------------------
    def _ack(self, link: Link, msg, command: int, result: int) -> None:
        link.conn.mav.command_ack_send(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )

    def _deny(self, link: Link, msg, command: int, text: str) -> None:
        self.statustext(mavlink.MAV_SEVERITY_WARNING, text)
        self._ack(link, msg, command, mavlink.MAV_RESULT_DENIED)

    def _arm_refusal(self) -> str | None:
        if self.failsafe_active:
            return "Arming denied: failsafe active"
        if not self.on_ground:
            return "Arming denied: not on the ground"
        if self.mode == (px4.MAIN_AUTO, px4.SUB_AUTO_LAND):
            return "Arming denied: mode AUTO.LAND"
        if self.mode[0] == px4.MAIN_OFFBOARD and not self.offboard_signal_ok():
            return "Arming denied: no offboard actuator target"
        return None

    def _mode_refusal(self, mode: tuple[int, int]) -> str | None:
        if mode not in FLOWN_MODES:
            return f"Mode ({mode[0]},{mode[1]}) not supported"
        if mode[0] == px4.MAIN_OFFBOARD and not self.offboard_signal_ok():
            return "Offboard denied: stream actuator targets first"
        if self.failsafe_active and mode != (px4.MAIN_AUTO, px4.SUB_AUTO_LAND):
            return "Mode change denied: failsafe active"
        return None

    def _command_long(self, link: Link, msg) -> None:
        cmd = msg.command
        if msg.target_system not in (0, self.config.system_id):
            link.rx.wrong_target += 1
            return
        if not all(math.isfinite(p) for p in (msg.param1, msg.param2, msg.param3)):
            self._report_rejection(f"Command {cmd} denied: param1-3 must be finite")
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_DENIED)
            return
        if cmd == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 >= 0.5:
                refusal = None if self.armed else self._arm_refusal()
                if refusal:
                    self._deny(link, msg, cmd, refusal)
                    return
                self._set_armed(True, f"by {msg.get_srcSystem()}/{msg.get_srcComponent()}")
            else:
                if self.armed and not self.on_ground and msg.param2 != FORCE_DISARM_MAGIC:
                    self._deny(link, msg, cmd, "Disarm denied: flying (force: param2=21196)")
                    return
                self._set_armed(False, f"by {msg.get_srcSystem()}/{msg.get_srcComponent()}")
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
        elif cmd == mavlink.MAV_CMD_DO_SET_MODE:
            if not int(msg.param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                self._deny(link, msg, cmd, "Mode denied: only PX4 custom modes")
                return
            mode = (int(msg.param2), int(msg.param3) if int(msg.param2) == px4.MAIN_AUTO else 0)
            self._request_mode(link, msg, cmd, mode)
        elif cmd == mavlink.MAV_CMD_NAV_LAND:
            self._request_mode(link, msg, cmd, (px4.MAIN_AUTO, px4.SUB_AUTO_LAND))
        elif cmd == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            self._set_message_interval(link, msg, int(msg.param1), msg.param2)
        elif cmd == mavlink.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = int(msg.param1)
            link.conn.mav.message_interval_send(msg_id, link.interval_us.get(msg_id, -1))
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
        elif cmd == mavlink.MAV_CMD_REQUEST_MESSAGE:
            ok = self._send(link, int(msg.param1))
            self._ack(
                link,
                msg,
                cmd,
                mavlink.MAV_RESULT_ACCEPTED if ok else mavlink.MAV_RESULT_UNSUPPORTED,
            )
        elif cmd == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._send(link, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)
        else:
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_UNSUPPORTED)

    def _request_mode(self, link: Link, msg, cmd: int | None, mode: tuple[int, int]) -> None:
        refusal = self._mode_refusal(mode)
        if refusal:
            if cmd is None:
                self.statustext(mavlink.MAV_SEVERITY_WARNING, refusal)
            else:
                self._deny(link, msg, cmd, refusal)
            return
        self._set_mode(mode, f"by {msg.get_srcSystem()}/{msg.get_srcComponent()}")
        if cmd is not None:
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _set_message_interval(self, link: Link, msg, msg_id: int, interval: float) -> None:
        cmd = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
        if msg_id not in STREAMS.values():
            self._ack(link, msg, cmd, mavlink.MAV_RESULT_UNSUPPORTED)
            return
        if interval == 0:
            name = next(n for n, i in STREAMS.items() if i == msg_id)
            link.set_interval(msg_id, interval_us_from_hz(self.config.rates_hz.get(name, 0.0)))
        elif interval < 0:
            link.set_interval(msg_id, 0)
        else:
            link.set_interval(msg_id, int(interval))
        self._ack(link, msg, cmd, mavlink.MAV_RESULT_ACCEPTED)

    def _actuator_target(self, link: Link, msg) -> None:
        if msg.target_system not in (0, self.config.system_id):
            link.rx.wrong_target += 1
            return
        if msg.time_usec == link.last_imu_stamp_us:
            self.timing.target_arrived(link.rx_wall_s, link.last_imu_wall_s)
        if link.awaiting_stamp_us is not None and msg.time_usec >= link.awaiting_stamp_us:
            link.awaiting_stamp_us = None
        if (
            not link.lockstep_partner
            and self.config.lockstep
            and link.last_imu_stamp_us is not None
            and msg.time_usec == link.last_imu_stamp_us
        ):
            link.lockstep_partner = True
            self._log(f"lockstep partner on {link.url}")
        try:
            if msg.group_mlx != 0:
                raise ValueError(f"group {msg.group_mlx} not supported (only group 0)")
            thrust_n, torque_nm = thrust_torque_from_controls(
                msg.controls, self.thrust_max_n, self.torque_max_nm
            )
        except ValueError as exc:
            link.stats.targets_refused += 1
            if self.now_us - self._refusal_reported_us >= 1_000_000:
                self._refusal_reported_us = self.now_us
                self.statustext(mavlink.MAV_SEVERITY_WARNING, f"Actuator target refused: {exc}")
            return
        self.last_target_us = self.now_us
        if self.armed and self.mode[0] == px4.MAIN_OFFBOARD and not self.failsafe_active:
            self.thrust_n, self.torque_nm = thrust_n, torque_nm
            self._apply_motors()
            link.stats.targets_applied += 1
        else:
            link.stats.targets_ignored += 1

    def handle(self, link: Link, msg) -> None:
        """React to one received message."""
        link.stats.received += 1
        kind = msg.get_type()
        if kind == "SET_ACTUATOR_CONTROL_TARGET":
            self._actuator_target(link, msg)
        elif kind == "COMMAND_LONG":
            self._command_long(link, msg)
        elif kind == "SET_MODE":
            if msg.target_system in (0, self.config.system_id):
                main, sub = px4.modes_from_custom_mode(msg.custom_mode)
                self._request_mode(link, msg, None, (main, sub if main == px4.MAIN_AUTO else 0))
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:  # a request: answer with the vehicle clock in ns, as PX4 does
                link.conn.mav.timesync_send(self.now_us * 1000, msg.ts1)
        elif kind == "MISSION_REQUEST_LIST":
            link.conn.mav.mission_count_send(msg.get_srcSystem(), msg.get_srcComponent(), 0)

    # --- telemetry ----------------------------------------------------------------------------
    def _truth(self):
        """The true state at the current tick (computed at most once per tick)."""
        if self._truth_tick_us != self.now_us:
            self._truth_cache = self.quad.truth()
            self._truth_tick_us = self.now_us
        return self._truth_cache

    def _sensor_sample(self):
        if self._sample_tick_us != self.now_us:
            self._sample = self.sensors.sample(self._truth())
            self._sample_tick_us = self.now_us
        return self._sample

    def _landed_state(self) -> int:
        if self.on_ground:
            return mavlink.MAV_LANDED_STATE_ON_GROUND
        if self.mode == (px4.MAIN_AUTO, px4.SUB_AUTO_LAND):
            return mavlink.MAV_LANDED_STATE_LANDING
        return mavlink.MAV_LANDED_STATE_IN_AIR

    def _heartbeat(self, link: Link) -> None:
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if self.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        if self.failsafe_active:
            status = mavlink.MAV_STATE_CRITICAL
        else:
            status = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
        link.conn.mav.heartbeat_send(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, self.custom_mode, status
        )

    def _send_heartbeats(self) -> None:
        for link in self.links:
            self._heartbeat(link)

    def _send(self, link: Link, msg_id: int) -> bool:
        """Send one message of type ``msg_id`` on ``link``; False when it is not one we send."""
        mav = link.conn.mav
        t_ms = self.now_us // 1000
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            self._heartbeat(link)
        elif msg_id == mavlink.MAVLINK_MSG_ID_HIGHRES_IMU:
            s = self._sensor_sample()
            g, a = s.gyro_rad_s, s.accel_m_s2
            mav.highres_imu_send(
                self.now_us,
                a[0],
                a[1],
                a[2],
                g[0],
                g[1],
                g[2],
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0b111111,
            )
            link.last_imu_stamp_us = self.now_us
            if link.lockstep_partner:
                link.awaiting_stamp_us = self.now_us
        elif msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION:
            s = self._sensor_sample()
            w, x, y, z = q_mavlink_from_xyzw(s.q)
            g = s.gyro_rad_s
            mav.attitude_quaternion_send(t_ms, w, x, y, z, g[0], g[1], g[2])
        elif msg_id == mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED:
            s = self._sensor_sample()
            p, v = s.p_ned, s.v_ned
            mav.local_position_ned_send(t_ms, p[0], p[1], p[2], v[0], v[1], v[2])
        elif msg_id == mavlink.MAVLINK_MSG_ID_ATTITUDE:
            s = self._sensor_sample()
            roll, pitch, yaw = euler_from_q(s.q)
            g = s.gyro_rad_s
            mav.attitude_send(t_ms, roll, pitch, yaw, g[0], g[1], g[2])
        elif msg_id == mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT:
            s = self._sensor_sample()
            lat, lon, alt = geodetic_from_ned(s.p_ned)
            yaw = euler_from_q(s.q)[2]
            v = s.v_ned
            mav.global_position_int_send(
                t_ms,
                round(lat * 1e7),
                round(lon * 1e7),
                round(alt * 1000),
                round(-s.p_ned[2] * 1000),
                round(v[0] * 100),
                round(v[1] * 100),
                round(v[2] * 100),
                round(math.degrees(yaw) % 360 * 100),
            )
        elif msg_id == mavlink.MAVLINK_MSG_ID_SYS_STATUS:
            sensors = (
                mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
                | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | mavlink.MAV_SYS_STATUS_SENSOR_VISION_POSITION
            )
            # No geofence, and nothing breached: its health bit says so (ground stations that
            # read the bit alone would otherwise announce a breach).
            health = sensors | mavlink.MAV_SYS_STATUS_GEOFENCE
            refused = sum(lk.stats.targets_refused for lk in self.links)
            dropped = sum(sum(lk.rejected().values()) for lk in self.links)
            mav.sys_status_send(
                sensors, sensors, health, 0, 65535, -1, -1, 0, min(dropped, 65535),
                min(refused, 65535), 0, 0, 0,
            )  # fmt: skip
        elif msg_id == mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE:
            mav.extended_sys_state_send(mavlink.MAV_VTOL_STATE_MC, self._landed_state())
        elif msg_id == mavlink.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET:
            controls = controls_from_thrust_torque(
                self.thrust_n if self.armed else 0.0,
                self.torque_nm if self.armed else np.zeros(3),
                self.thrust_max_n,
                self.torque_max_nm,
            )
            mav.actuator_control_target_send(self.now_us, 0, controls)
        elif msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            caps = (
                mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | CAPABILITY_SET_ACTUATOR_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            )
            version = (0 << 24) | (1 << 16) | (0 << 8) | mavlink.FIRMWARE_VERSION_TYPE_DEV
            mav.autopilot_version_send(
                caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, self.config.system_id
            )
        elif msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            mav.home_position_send(
                round(HOME_LAT_DEG * 1e7),
                round(HOME_LON_DEG * 1e7),
                round(HOME_ALT_M * 1000),
                0.0,
                0.0,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                self.now_us,
            )
        else:
            return False
        return True

    def _emit_streams(self) -> None:
        imu_sent = False
        for link in self.links:
            imu = False
            for msg_id in STREAMS.values():
                if link.due(msg_id, self.now_us):
                    self._send(link, msg_id)
                    imu |= msg_id == mavlink.MAVLINK_MSG_ID_HIGHRES_IMU
            if imu:  # the sample leaves now: the log is written while the offboard computes
                link.buffer.flush()
                link.last_imu_wall_s = time.time()
                imu_sent = True
        self._imu_just_sent = imu_sent
        if imu_sent and self.truth_log is not None:
            self._write_truth()

    def _write_truth(self) -> None:
        s = self._truth()
        thrust = self.thrust_n if self.armed else 0.0
        tau = self.torque_nm if self.armed else np.zeros(3)
        motors = self.quad.motor_targets_n
        values = [self.now_us * 1e-6, *s.p_ned, *s.v_ned, *s.q, *s.w_body, thrust, *tau, *motors]
        row = ",".join(f"{v:.9g}" for v in values)
        self.truth_log.write(f"{row},{int(self.armed)},{int(self.on_ground)}\n")

    # --- physics and supervision --------------------------------------------------------------
    def _supervise(self) -> None:
        """Failsafe on offboard loss, built-in modes, land detection (once per tick)."""
        if not self.armed:
            return
        if self.mode[0] == px4.MAIN_OFFBOARD and not self.offboard_signal_ok():
            lost = self.config.offboard_timeout_s
            if self.config.failsafe == "kill":
                self.statustext(
                    mavlink.MAV_SEVERITY_CRITICAL,
                    f"Failsafe: no offboard target {lost:.2f} s, kill",
                )
                self._set_armed(False, "failsafe kill")
                return
            self.failsafe_active = True
            self.statustext(
                mavlink.MAV_SEVERITY_CRITICAL, f"Failsafe: no offboard target {lost:.2f} s, land"
            )
            self._set_mode((px4.MAIN_AUTO, px4.SUB_AUTO_LAND), "offboard lost")
        if self.mode[0] != px4.MAIN_OFFBOARD:
            landing = self.mode == (px4.MAIN_AUTO, px4.SUB_AUTO_LAND)
            if self.on_ground and not landing:
                self.thrust_n, self.torque_nm = 0.0, np.zeros(3)
            else:
                s = self._sensor_sample()
                self.thrust_n, self.torque_nm = self.autopilot.update(
                    s.p_ned, s.v_ned, s.q, s.gyro_rad_s
                )
            self._apply_motors()
            if landing:
                if not self.on_ground:
                    self._ground_since_us = None
                elif self._ground_since_us is None:
                    self._ground_since_us = self.now_us
                elif (self.now_us - self._ground_since_us) * 1e-6 >= self.config.landed_disarm_s:
                    self._set_armed(False, "landed")

    def _ticks_to_next_message(self) -> int:
        due = [min(lk.next_due_us.values()) for lk in self.links if lk.next_due_us]
        if not due:
            return 1
        return max(1, -(-(min(due) - self.now_us) // self.tick_us))

    def tick(self, max_ticks: int = 1) -> int:
        """Advance the physics, then supervise and send what is due; returns the ticks run.

        With ``max_ticks`` > 1 (lockstep) the physics runs straight to the next due message when
        nothing needs supervising at every tick (disarmed, or in OFFBOARD: the command cannot
        change before the next sample); the built-in modes always run tick by tick."""
        n = 1
        if max_ticks > 1 and (not self.armed or self.mode[0] == px4.MAIN_OFFBOARD):
            n = min(max_ticks, self._ticks_to_next_message())
        self.quad.advance(n * self.tick_us * 1e-6)
        self.now_us += n * self.tick_us
        self._supervise()
        if (self.now_us - self._rejection_reported_us) * 1e-6 >= REJECTION_REPORT_S:
            self._report_rejected_traffic()
        self._emit_streams()
        self.flush()
        return n

    def flush(self) -> None:
        """Send every link's queued packets."""
        for link in self.links:
            link.buffer.flush()

    def poll(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` (wall) for traffic and handle it; True if any came.

        Handling stops at ``timeout_s`` (at least POLL_BUDGET_S) after the wait began: under a
        flood the physics tick stays on time and the excess waits in the socket (where the
        kernel drops what does not fit)."""
        fds = [lk.fd for lk in self.links]
        budget_end = time.perf_counter() + max(timeout_s, POLL_BUDGET_S)
        buffered = any(lk.buffered for lk in self.links)  # frames the socket would not show
        try:
            ready, _, _ = select.select(fds, [], [], 0.0 if buffered else max(timeout_s, 0.0))
        except InterruptedError:
            return False
        got = False
        for link in self.links:
            if link.fd not in ready and not link.buffered:
                continue
            for _ in range(MAX_MESSAGES_PER_POLL):
                msg = link.recv_msg(budget_end)
                if msg is None:
                    break
                got = True
                try:
                    self.handle(link, msg)
                except (ValueError, TypeError, OverflowError) as exc:
                    self._report_rejection(f"{msg.get_type()} ignored: {exc}")
        self.flush()
        return got

    def _report_rejection(self, text: str) -> None:
        """A STATUSTEXT about refused input, at most one per REJECTION_REPORT_S (the others are
        counted and mentioned in the next)."""
        if (self.now_us - self._rejection_reported_us) * 1e-6 < REJECTION_REPORT_S:
            self._suppressed_reports += 1
            return
        self._rejection_reported_us = self.now_us
        if self._suppressed_reports:
            text = f"{text} (+{self._suppressed_reports} more)"
            self._suppressed_reports = 0
        self.statustext(mavlink.MAV_SEVERITY_WARNING, text)

    def _report_rejected_traffic(self) -> None:
        """Once per REJECTION_REPORT_S: what each link refused since the last report."""
        for i, link in enumerate(self.links):
            now = link.rejected()
            before = self._rejections_reported[i]
            new = {k: v - before.get(k, 0) for k, v in now.items() if v > before.get(k, 0)}
            if new:
                self._rejections_reported[i] = now
                detail = ", ".join(f"{v} {k}" for k, v in new.items())
                self._report_rejection(f"Link {i} dropped {detail}")

    def _awaiting(self) -> list[Link]:
        return [lk for lk in self.links if lk.awaiting_stamp_us is not None]

    def run(self) -> None:
        """Run until :meth:`stop` is called or ``duration_s`` of simulated time has passed.

        In real time (or scaled) the vehicle sleeps to each tick's deadline, then handles
        everything that arrived meanwhile, then advances the physics: a target acts from a tick
        boundary either way, and the vehicle wakes once per tick however many datagrams come
        (a flood costs their parsing, not a wake-up each). Arrival times for the statistics
        are the kernel's receive stamps, not the time of handling."""
        cfg = self.config
        tick_wall_s = self.tick_us * 1e-6 / cfg.speed
        end_us = None if cfg.duration_s is None else round(cfg.duration_s * 1e6)
        self._emit_streams()
        self.flush()
        t0 = time.perf_counter()
        k = 0  # ticks since the wall-clock anchor t0
        while not self._stop and (end_us is None or self.now_us < end_us):
            if cfg.lockstep and any(lk.lockstep_partner for lk in self.links):
                t_start = time.perf_counter()
                answered = self._lockstep_wait() if self._awaiting() else True
                left = 1 << 30 if end_us is None else (end_us - self.now_us) // self.tick_us
                n = self.tick(max_ticks=max(1, left))
                t0, k = time.perf_counter(), 0
                if answered:
                    self.timing.lockstep_sim_s += n * self.tick_us * 1e-6
                    self.timing.lockstep_wall_s += t0 - t_start
                continue
            deadline = t0 + (k + 1) * tick_wall_s
            remaining = deadline - time.perf_counter()
            if remaining > 0:
                time.sleep(remaining)
            late = time.perf_counter() - deadline
            self.poll(0.0)
            if self.tick() and self._imu_just_sent:
                self.timing.tick_late_s.append(late)
            k += 1
            behind = time.perf_counter() - (t0 + k * tick_wall_s)
            if behind > MAX_LAG_S:
                self.timing.slips += 1
                self.timing.slipped_s += behind
                t0, k = time.perf_counter(), 0

    def _lockstep_wait(self) -> bool:
        """Handle traffic until every partner answered its last sample (True); a partner silent
        for ``lockstep_wait_s`` (wall) is dropped and the clock falls back to the wall clock
        (False)."""
        self.poll(0.0)
        deadline = time.perf_counter() + self.config.lockstep_wait_s
        while self._awaiting() and not self._stop:
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                for link in self._awaiting():
                    link.lockstep_partner = False
                    link.awaiting_stamp_us = None
                    self.lockstep_dropouts += 1
                    self._log(
                        f"lockstep partner on {link.url} silent for "
                        f"{self.config.lockstep_wait_s:g} s: running on the wall clock"
                    )
                return False
            self.poll(remaining)
        return True

    def summary(self) -> str:
        """One line of counters for the end of a run."""
        parts = [f"t={self.now_us * 1e-6:.3f} s"]
        for link in self.links:
            st = link.stats
            rejected = ", ".join(f"{k} {v}" for k, v in link.rejected().items())
            parts.append(
                f"{link.url}: rx {st.received}, targets applied {st.targets_applied}, "
                f"ignored {st.targets_ignored}, refused {st.targets_refused}; dropped {rejected}"
            )
        tm = self.timing
        parts.append(
            f"slips {tm.slips} ({tm.slipped_s:.3f} s not simulated), "
            f"lockstep dropouts {self.lockstep_dropouts}"
        )
        return "; ".join(parts)

    def close(self) -> None:
        """Close every link."""
        for link in self.links:
            link.close()
