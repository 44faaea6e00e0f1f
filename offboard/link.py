"""The offboard's MAVLink edge: unit and frame conversions (one function each way) and a thin
I/O wrapper around a pymavlink connection.

Everything MAVLink-shaped stops here: the rest of the offboard sees SI values in the frames of
``docs/conventions.md`` (NED, FRD body, scalar-last quaternions), each sample as an
``offboard.telemetry.Telemetry`` that :class:`TelemetryAssembler` builds.
"""

from __future__ import annotations

import os
import select
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from offboard.telemetry import Telemetry
from quadlink.mav import RxCounts, mavlink, mavutil, recv_datagram
from quadlink.quat import q_xyzw_from_mavlink
from quadlink.signing import SignatureGuard, SigningSession
from quadlink.tlog import TlogWriter

MAX_STAMP_JUMP_S = 10.0
"""A HIGHRES_IMU stamped further than this ahead of the last accepted one is refused: the
vehicle's clock runs continuously, and a garbled or forged stamp far in the future would make
the estimator integrate over the whole gap (and every later genuine sample look stale)."""


class TelemetryAssembler:
    """Joins the latest LOCAL_POSITION_NED and ATTITUDE_QUATERNION with each HIGHRES_IMU.

    The IMU sample is the control trigger: the plant sends it last in a tick. Samples stamped
    more than ``MAX_STAMP_JUMP_S`` after the previous one are counted in ``rejected_stamps``
    and dropped."""

    def __init__(self) -> None:
        self._p_ned: np.ndarray | None = None
        self._v_ned: np.ndarray | None = None
        self._q: np.ndarray | None = None
        self._last_stamp_us: int | None = None
        self.rejected_stamps = 0

    def add(self, msg) -> Telemetry | None:
        """Feed one decoded message; returns a Telemetry when it completes a sample."""
        kind = msg.get_type()
        if kind == "LOCAL_POSITION_NED":
            self._p_ned = np.array([msg.x, msg.y, msg.z], dtype=float)
            self._v_ned = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
        elif kind == "ATTITUDE_QUATERNION":
            self._q = q_xyzw_from_mavlink((msg.q1, msg.q2, msg.q3, msg.q4))
        elif kind == "HIGHRES_IMU" and self._q is not None and self._p_ned is not None:
            stamp = int(msg.time_usec)
            last = self._last_stamp_us
            if last is not None and stamp - last > MAX_STAMP_JUMP_S * 1e6:
                self.rejected_stamps += 1
                return None
            self._last_stamp_us = stamp if last is None else max(last, stamp)
            return Telemetry(
                stamp_us=int(msg.time_usec),
                t_s=msg.time_usec * 1e-6,
                p_ned=self._p_ned,
                v_ned=self._v_ned,
                q=self._q,
                gyro_rad_s=np.array([msg.xgyro, msg.ygyro, msg.zgyro], dtype=float),
                accel_m_s2=np.array([msg.xacc, msg.yacc, msg.zacc], dtype=float),
            )
        return None


MAX_REFUSED_LISTED = 8
"""Distinct refused vehicles (system, component, address) named; more are only counted, so
that heartbeats from many forged ids cannot grow the list or the log."""

MIN_DRAIN_S = 0.01
"""Least wall time one :meth:`VehicleLink.receive` call may spend draining the socket."""


class LinkError(RuntimeError):
    """The MAVLink endpoint could not be opened or did not answer."""


@dataclass(frozen=True)
class ExpectedVehicle:
    """Which vehicle the offboard may lock onto: a system id and/or a UDP address (host, and
    port or None for any); None accepts any (the first vehicle heard)."""

    system_id: int | None = None
    address: tuple[str, int | None] | None = None

    def mismatch(self, system_id: int, sender: tuple | None) -> str | None:
        """Why a vehicle heartbeat from ``system_id`` at ``sender`` is not the expected one
        (None when it is)."""
        where = "" if sender is None else f" at {sender[0]}:{sender[1]}"
        if self.system_id is not None and system_id != self.system_id:
            return f"vehicle system {system_id}{where} (expected system {self.system_id})"
        if self.address is not None:
            host, port = self.address
            if sender is None or sender[0] != host or port not in (None, sender[1]):
                return f"vehicle system {system_id}{where} (expected address {self})"
        return None

    def __str__(self) -> str:
        parts = []
        if self.system_id is not None:
            parts.append(f"system {self.system_id}")
        if self.address is not None:
            host, port = self.address
            parts.append(host if port is None else f"{host}:{port}")
        return ", ".join(parts) or "any vehicle"


class VehicleLink:
    """A pymavlink connection to one vehicle: receive, send commands, send actuator targets."""

    def __init__(
        self,
        url: str,
        source_system: int = 1,
        source_component: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER,
        tlog_path: str | os.PathLike | None = None,
        signing: SigningSession | None = None,
        expect: ExpectedVehicle | None = None,
    ) -> None:
        try:
            self.conn = mavutil.mavlink_connection(
                url, source_system=source_system, source_component=source_component
            )
        except (OSError, ValueError, OverflowError) as exc:
            raise LinkError(
                f"cannot open MAVLink endpoint {url!r}: {exc} (give a pymavlink URL such as "
                "udpin:127.0.0.1:14540, udpout:HOST:PORT or tcp:HOST:PORT)"
            ) from exc
        self.expect = expect or ExpectedVehicle()
        if self.expect.address is not None and not isinstance(self.conn, mavutil.mavudp):
            self.conn.close()
            raise LinkError(f"--vehicle-address needs a UDP link, not {url!r}")
        self.url = url
        self.target_system = 0
        self.target_component = 0
        self.source_system = source_system
        self.guard = None if signing is None else SignatureGuard(self.conn, signing)
        self.rx = RxCounts()
        self.vehicle_address: tuple[str, int] | None = None
        self.refused: dict[tuple, str] = {}
        self.refused_heartbeats = 0
        self._tlog = TlogWriter(tlog_path) if tlog_path is not None else None
        if self._tlog is not None:
            self.conn.mav.set_send_callback(self._log_sent)

    def _log_sent(self, msg) -> None:
        self._tlog.write(msg.get_msgbuf())

    def close(self) -> None:
        """Close the socket and the tlog."""
        self.conn.close()
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None

    def receive(self, timeout_s: float) -> Iterator:
        """The messages available within ``timeout_s`` (wall time) of waiting for the first,
        yielded as they are decoded (so a sample can be answered before the socket is drained).

        On UDP, draining stops after ``max(timeout_s, MIN_DRAIN_S)`` even if more keeps
        coming, at a datagram boundary, so that a flood faster than it can be read cannot keep
        the caller from its other duties (its heartbeat, its timeouts); the rest waits in the
        socket. A stream link is drained until empty (pymavlink buffers what it read, which
        the socket's readiness would not show)."""
        fd = self.conn.fd
        if fd is not None:
            ready, _, _ = select.select([fd], [], [], max(timeout_s, 0.0))
            if not ready:
                return
        udp = isinstance(self.conn, mavutil.mavudp)
        drain_until = time.monotonic() + max(timeout_s, MIN_DRAIN_S)
        while not udp or time.monotonic() < drain_until:
            msgs = recv_datagram(self.conn, self.guard, self.source_system)
            if msgs is None:
                return
            for msg in msgs:
                if not self.rx.count(msg, self.guard):
                    continue
                if self._tlog is not None:
                    self._tlog.write(msg.get_msgbuf())
                yield msg

    def wait_heartbeat(
        self,
        timeout_s: float,
        on_message: Callable[[object], None] | None = None,
        on_refused: Callable[[str], None] | None = None,
    ) -> object:
        """Wait for the HEARTBEAT of the expected vehicle (``expect``) and lock onto its
        system and component ids and, on UDP, its address.

        Sends this component's heartbeat once a second meanwhile, so that an endpoint which
        only answers whoever talks to it (``udpout:`` to the vehicle's port) starts sending.
        A vehicle that is not the expected one is refused: said once to ``on_refused``, kept
        in ``refused``, and named in the error if the expected one never comes."""
        deadline = time.monotonic() + timeout_s
        next_beat = time.monotonic()
        while time.monotonic() < deadline:
            if time.monotonic() >= next_beat:
                self.send_heartbeat()
                next_beat += 1.0
            for msg in self.receive(min(0.1, deadline - time.monotonic())):
                if on_message is not None:
                    on_message(msg)
                if msg.get_type() != "HEARTBEAT" or not self.conn.probably_vehicle_heartbeat(msg):
                    continue
                sender = getattr(self.conn, "last_address", None)
                why = self.expect.mismatch(msg.get_srcSystem(), sender)
                if why is None:
                    self.target_system = msg.get_srcSystem()
                    self.target_component = msg.get_srcComponent()
                    self._listen_only_to_vehicle()
                    return msg
                self.refused_heartbeats += 1
                seen = (msg.get_srcSystem(), msg.get_srcComponent(), sender)
                if seen not in self.refused and len(self.refused) < MAX_REFUSED_LISTED:
                    self.refused[seen] = why
                    if on_refused is not None:
                        on_refused(why)
        if self.refused:
            raise LinkError(
                f"no heartbeat of the expected vehicle ({self.expect}) on {self.url} within "
                f"{timeout_s:g} s; refused: {'; '.join(self.refused.values())}"
            )
        raise LinkError(
            f"no vehicle heartbeat on {self.url} within {timeout_s:g} s: is the vehicle running "
            "and sending to this address? (plant-sitl pushes to 127.0.0.1:14540 by default)"
        )

    def exchange(
        self,
        send: Callable[[int], None],
        answers: Callable[[object], bool],
        timeout_s: float,
        tries: int = 3,
    ) -> tuple[object, list]:
        """Ask the vehicle something: ``send(attempt)`` up to ``tries`` times within
        ``timeout_s`` until a message of the vehicle ``answers``; returns it (None: no answer)
        and every other message that arrived meanwhile, in order, for the caller to handle
        (samples included)."""
        deadline = time.monotonic() + timeout_s
        others: list = []
        for attempt in range(tries):
            send(attempt)
            until = min(deadline, time.monotonic() + timeout_s / tries)
            while time.monotonic() < until:
                for msg in self.receive(min(0.1, max(until - time.monotonic(), 0.0))):
                    if self.is_from_vehicle(msg) and answers(msg):
                        return msg, others
                    others.append(msg)
        return None, others

    def request_autopilot_version(self, timeout_s: float, tries: int = 3) -> tuple[object, list]:
        """The vehicle's AUTOPILOT_VERSION (REQUEST_MESSAGE; None if it does not answer) and
        the messages that came meanwhile (:meth:`exchange`)."""
        return self.exchange(
            lambda attempt: self.send_command(
                mavlink.MAV_CMD_REQUEST_MESSAGE,
                (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,),
                attempt,
            ),
            lambda msg: msg.get_type() == "AUTOPILOT_VERSION",
            timeout_s,
            tries,
        )

    def read_param(self, name: str, timeout_s: float, tries: int = 3) -> tuple[object, list]:
        """The vehicle's PARAM_VALUE of ``name`` (PARAM_REQUEST_READ; None: no answer, e.g. the
        vehicle has no such parameter) and the messages that came meanwhile."""
        raw = name.encode("ascii")
        return self.exchange(
            lambda _: self.conn.mav.param_request_read_send(
                self.target_system, self.target_component, raw, -1
            ),
            lambda msg: msg.get_type() == "PARAM_VALUE" and _param_name(msg) == name,
            timeout_s,
            tries,
        )

    def write_param(
        self, name: str, field: float, kind: int, timeout_s: float, tries: int = 3
    ) -> tuple[object, list]:
        """PARAM_SET ``name`` to the float ``field`` (already encoded as the vehicle wants) of
        MAV_PARAM_TYPE ``kind``; returns the vehicle's PARAM_VALUE echo (None: no answer) and
        the messages that came meanwhile."""
        raw = name.encode("ascii")
        return self.exchange(
            lambda _: self.conn.mav.param_set_send(
                self.target_system, self.target_component, raw, field, kind
            ),
            lambda msg: msg.get_type() == "PARAM_VALUE" and _param_name(msg) == name,
            timeout_s,
            tries,
        )

    def _listen_only_to_vehicle(self) -> None:
        """On UDP, connect the socket to the address the vehicle's heartbeat came from: the
        kernel then drops datagrams from anyone else before they cost this process anything
        (a flood on the offboard's port included), and only the vehicle is answered. A vehicle
        that comes back from another address is not heard: the offboard stops on its telemetry
        timeout, as for any lost vehicle."""
        conn = self.conn
        addr = getattr(conn, "last_address", None)
        if not isinstance(conn, mavutil.mavudp) or addr is None:
            return
        try:
            conn.port.connect(addr)
        except OSError:
            return
        if conn.udp_server:
            conn.clients = {addr}
            conn.clients_last_alive = {addr: time.time()}
        self.vehicle_address = addr

    def is_from_vehicle(self, msg) -> bool:
        """True when ``msg`` comes from the vehicle this link locked onto."""
        return (
            msg.get_srcSystem() == self.target_system
            and msg.get_srcComponent() == self.target_component
        )

    def send_command(self, command: int, params: Sequence[float], confirmation: int = 0) -> None:
        """Send a COMMAND_LONG to the vehicle (params padded to 7)."""
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(
            self.target_system, self.target_component, command, confirmation, *p
        )

    def send_actuator_target(self, stamp_us: int, controls: Sequence[float]) -> None:
        """SET_ACTUATOR_CONTROL_TARGET, group 0, stamped with the sensor sample it answers."""
        self.conn.mav.set_actuator_control_target_send(
            int(stamp_us), 0, self.target_system, self.target_component, list(controls)
        )

    def send_attitude_target(
        self,
        stamp_us: int,
        q_xyzw: Sequence[float] | None,
        w_body_rad_s: Sequence[float],
        thrust: float,
        type_mask: int,
    ) -> None:
        """SET_ATTITUDE_TARGET: attitude (scalar last, body FRD to NED; None: identity, for a
        ``type_mask`` that ignores it), body rates and normalised collective thrust, as
        ``type_mask`` says (``offboard.outputs``); ``time_boot_ms`` is the answered sample's
        stamp (lockstep vehicles match it)."""
        x, y, z, w = (0.0, 0.0, 0.0, 1.0) if q_xyzw is None else (float(c) for c in q_xyzw)
        self.conn.mav.set_attitude_target_send(
            int(stamp_us) // 1000, self.target_system, self.target_component, int(type_mask),
            [w, x, y, z], *(float(c) for c in w_body_rad_s), float(thrust),
        )  # fmt: skip

    def send_timesync(self, tc1_ns: int, ts1_ns: int) -> None:
        """A TIMESYNC (``tc1`` 0: a request the vehicle answers with its clock)."""
        self.conn.mav.timesync_send(int(tc1_ns), int(ts1_ns))

    def send_heartbeat(self) -> None:
        """This component's own HEARTBEAT (an onboard computer)."""
        self.conn.mav.heartbeat_send(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
            mavlink.MAV_AUTOPILOT_INVALID,
            0,
            0,
            mavlink.MAV_STATE_ACTIVE,
        )


def _param_name(msg) -> str:
    raw = msg.param_id
    text = raw.decode("ascii", "replace") if isinstance(raw, bytes) else str(raw)
    return text.split("\x00", 1)[0]
