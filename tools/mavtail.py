"""``mavtail``: a live telemetry tail of any MAVLink endpoint.

Per message type: rate (Hz) and the latest values in readable units; per vehicle: armed, mode,
system status, time since its last heartbeat; link health: packets lost (sequence gaps per
sender), bad CRCs. A refreshing table in a terminal, or ``--once`` / ``--json`` for scripts.
It speaks to any MAVLink 2 system, not only ``plant-sitl``: it sends a ground-station
HEARTBEAT once a second so that endpoints which answer whoever talks to them start streaming.
"""

from __future__ import annotations

import argparse
import json
import math
import select
import sys
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

from scipy.spatial.transform import Rotation

from quadlink.mav import mavlink, mavutil, recv_datagram
from quadlink.px4 import mode_name
from quadlink.quat import q_xyzw_from_mavlink
from quadlink.signing import SignatureGuard, SigningSession


def _enum_name(enum: str, value: int) -> str:
    entry = mavlink.enums.get(enum, {}).get(value)
    if entry is None:
        return str(value)
    prefix = {"MAV_TYPE": "MAV_TYPE_", "MAV_AUTOPILOT": "MAV_AUTOPILOT_", "MAV_STATE": "MAV_STATE_",
              "MAV_LANDED_STATE": "MAV_LANDED_STATE_"}.get(enum, "")  # fmt: skip
    return entry.name.removeprefix(prefix)


def euler_deg_from_mavlink_q(q_wxyz: Sequence[float]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in degrees, Z-Y-X, of MAVLink's scalar-first quaternion."""
    q = q_xyzw_from_mavlink(q_wxyz)
    if not (all(math.isfinite(c) for c in q) and any(q)):
        return (math.nan, math.nan, math.nan)
    yaw, pitch, roll = Rotation.from_quat(q).as_euler("ZYX", degrees=True)
    return float(roll), float(pitch), float(yaw)


def readable(msg) -> dict[str, object]:
    """The latest values of a message in readable units (SI, angles in degrees)."""
    kind = msg.get_type()
    r3 = lambda *xs: [round(float(x), 3) for x in xs]  # noqa: E731
    if kind == "HEARTBEAT":
        return heartbeat_state(msg)
    if kind == "LOCAL_POSITION_NED":
        return {"p_ned_m": r3(msg.x, msg.y, msg.z), "v_ned_m_s": r3(msg.vx, msg.vy, msg.vz)}
    if kind == "ATTITUDE_QUATERNION":
        rpy = euler_deg_from_mavlink_q((msg.q1, msg.q2, msg.q3, msg.q4))
        rates = [math.degrees(w) for w in (msg.rollspeed, msg.pitchspeed, msg.yawspeed)]
        return {"roll_pitch_yaw_deg": r3(*rpy), "rates_deg_s": r3(*rates)}
    if kind == "ATTITUDE":
        return {
            "roll_pitch_yaw_deg": r3(*(math.degrees(a) for a in (msg.roll, msg.pitch, msg.yaw)))
        }
    if kind == "HIGHRES_IMU":
        return {
            "accel_m_s2": r3(msg.xacc, msg.yacc, msg.zacc),
            "gyro_rad_s": r3(msg.xgyro, msg.ygyro, msg.zgyro),
            "t_s": round(msg.time_usec * 1e-6, 6),
        }
    if kind in ("SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3"):  # mG and mrad/s on the wire
        g = 9.80665e-3
        return {
            "accel_m_s2": r3(msg.xacc * g, msg.yacc * g, msg.zacc * g),
            "gyro_rad_s": r3(msg.xgyro * 1e-3, msg.ygyro * 1e-3, msg.zgyro * 1e-3),
        }
    if kind in ("SET_ACTUATOR_CONTROL_TARGET", "ACTUATOR_CONTROL_TARGET"):
        return {
            "group": msg.group_mlx,
            "controls": r3(*msg.controls[:4]),
            "t_s": round(msg.time_usec * 1e-6, 6),
        }
    if kind == "GLOBAL_POSITION_INT":
        return {
            "lat_deg": msg.lat * 1e-7,
            "lon_deg": msg.lon * 1e-7,
            "alt_m": msg.alt * 1e-3,
            "rel_alt_m": msg.relative_alt * 1e-3,
        }
    if kind == "EXTENDED_SYS_STATE":
        return {"landed": _enum_name("MAV_LANDED_STATE", msg.landed_state)}
    if kind == "STATUSTEXT":
        return {"text": msg.text, "severity": msg.severity}
    if kind == "COMMAND_ACK":
        return {"command": msg.command, "result": _enum_name("MAV_RESULT", msg.result)}
    values = {}
    for name in msg.get_fieldnames()[:6]:
        v = getattr(msg, name)
        values[name] = round(v, 4) if isinstance(v, float) else v if not isinstance(
            v, bytes | bytearray) else v.hex()  # fmt: skip
    return values  # fmt: skip


def heartbeat_state(msg) -> dict[str, object]:
    """Armed flag, mode name, system status, vehicle type and autopilot of a HEARTBEAT."""
    if msg.autopilot == mavlink.MAV_AUTOPILOT_PX4:
        mode = mode_name(msg.custom_mode)
    else:
        mode = mavutil.mode_string_v10(msg)
    return {
        "armed": bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED),
        "mode": mode,
        "system_status": _enum_name("MAV_STATE", msg.system_status),
        "type": _enum_name("MAV_TYPE", msg.type),
        "autopilot": _enum_name("MAV_AUTOPILOT", msg.autopilot),
    }


@dataclass
class _TypeStats:
    count: int = 0
    first_s: float = math.nan
    last_s: float = math.nan
    recent: deque = field(default_factory=deque)
    latest: dict = field(default_factory=dict)
    source: str = ""
    first_stamp_s: float = math.nan
    last_stamp_s: float = math.nan
    stamped: int = 0


def sender_stamp_s(msg) -> float | None:
    """The sender's own time stamp of ``msg`` (``time_usec`` or ``time_boot_ms``), if any."""
    if (us := getattr(msg, "time_usec", None)) is not None:
        return us * 1e-6
    if (ms := getattr(msg, "time_boot_ms", None)) is not None:
        return ms * 1e-3
    return None


class TelemetryTail:
    """Counts, rates, latest values and link health from a stream of decoded messages."""

    def __init__(self, window_s: float = 2.0, filter_types: Sequence[str] = ()) -> None:
        if not window_s > 0:
            raise ValueError(f"--window must be > 0 s, got {window_s}")
        self.window_s = window_s
        self.filter = {t.upper() for t in filter_types}
        self.types: dict[str, _TypeStats] = {}
        self.vehicles: dict[str, dict] = {}
        self._last_seq: dict[tuple[int, int], int] = {}
        self.packets = 0
        self.lost = 0
        self.bad_crc = 0
        self.bad_data = 0

    def add(self, msg, now_s: float) -> None:
        """Account for one message received at wall time ``now_s``."""
        kind = msg.get_type()
        if kind == "BAD_DATA":
            if "crc" in str(getattr(msg, "reason", "")).lower():
                self.bad_crc += 1
            else:
                self.bad_data += 1
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        seq = msg.get_seq()
        last = self._last_seq.get(src)
        if last is not None:
            self.lost += (seq - last - 1) % 256
        self._last_seq[src] = seq
        self.packets += 1
        if kind == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            state = heartbeat_state(msg)
            state["last_heartbeat_s"] = now_s
            self.vehicles[f"{src[0]}/{src[1]}"] = state
        if self.filter and kind not in self.filter:
            return
        st = self.types.setdefault(kind, _TypeStats())
        st.count += 1
        if st.count == 1:
            st.first_s = now_s
        st.last_s = now_s
        st.recent.append(now_s)
        while st.recent and st.recent[0] < now_s - self.window_s:
            st.recent.popleft()
        st.latest = readable(msg)
        st.source = f"{src[0]}/{src[1]}"
        stamp = sender_stamp_s(msg)
        if stamp is not None and stamp > 0:
            if st.stamped == 0:
                st.first_stamp_s = stamp
            st.last_stamp_s = stamp
            st.stamped += 1

    def sender_rate_hz(self, kind: str) -> float | None:
        """Rate of ``kind`` over the capture by the sender's own clock (None: not stamped).
        Equal to the wall rate when the vehicle keeps real time; a simulator running slower or
        faster than real time (its schedule slipping on a loaded host, ``--speed``) sends at
        its configured rate in its own time, and the two differ by its real-time factor."""
        st = self.types[kind]
        span = st.last_stamp_s - st.first_stamp_s
        return (st.stamped - 1) / span if st.stamped > 1 and span > 0 else None

    def rate_hz(self, kind: str, now_s: float, whole_capture: bool) -> float:
        """Rate of ``kind``: over the whole capture (``--once``) or the sliding window."""
        st = self.types[kind]
        if whole_capture:
            span = st.last_s - st.first_s
            return (st.count - 1) / span if st.count > 1 and span > 0 else 0.0
        recent = [t for t in st.recent if t >= now_s - self.window_s]
        return len(recent) / self.window_s

    def snapshot(self, now_s: float, whole_capture: bool = False) -> dict:
        """Everything as plain data (what ``--json`` prints)."""
        total = self.packets + self.lost
        return {
            "messages": {
                k: {"count": st.count, "rate_hz": round(self.rate_hz(k, now_s, whole_capture), 2),
                    "sender_rate_hz": _rounded(self.sender_rate_hz(k)),
                    "source": st.source, "latest": st.latest}
                for k, st in sorted(self.types.items())
            },
            "vehicles": {
                sid: {**{k: v for k, v in s.items() if k != "last_heartbeat_s"},
                      "since_heartbeat_s": round(now_s - s["last_heartbeat_s"], 2)}
                for sid, s in self.vehicles.items()
            },
            "link": {"packets": self.packets, "lost": self.lost,
                     "loss_pct": round(100.0 * self.lost / total, 2) if total else 0.0,
                     "bad_crc": self.bad_crc, "bad_data": self.bad_data},
        }  # fmt: skip


def _rounded(value: float | None) -> float | None:
    return None if value is None else round(value, 2)


def format_snapshot(snap: dict, url: str) -> str:
    """The snapshot as a text table."""
    lines = [f"mavtail {url}"]
    for sid, v in snap["vehicles"].items():
        lines.append(
            f"vehicle {sid}: {v['type']} {v['autopilot']}  "
            f"{'ARMED' if v['armed'] else 'disarmed'}  mode {v['mode']}  "
            f"status {v['system_status']}  heartbeat {v['since_heartbeat_s']:.1f} s ago"
        )
    link = snap["link"]
    lines.append(
        f"link: {link['packets']} packets, {link['lost']} lost ({link['loss_pct']:.2f} %), "
        f"{link['bad_crc']} bad CRC, {link['bad_data']} bad data"
    )
    lines.append(f"{'message':<28}{'Hz':>8}  {'src':<6} latest")
    for kind, m in snap["messages"].items():
        latest = "  ".join(f"{k}={v}" for k, v in m["latest"].items())
        lines.append(f"{kind:<28}{m['rate_hz']:>8.1f}  {m['source']:<6} {latest}")
    return "\n".join(lines)


ARDUPILOT_STREAM_HZ = 4
"""The rate mavtail asks an ArduPilot for all its stream groups at, as MAVProxy does (its
``streamrate`` 4): ArduPilot sends only heartbeats to a link until a client asks."""


def ask_ardupilot_streams(conn, msg, asked: set[tuple[int, int]]) -> None:
    """On the first heartbeat of an ArduPilot vehicle, ask for all its streams (REQUEST_DATA_STREAM,
    MAV_DATA_STREAM_ALL at ARDUPILOT_STREAM_HZ); ``asked`` holds who was asked."""
    if msg.get_type() != "HEARTBEAT" or msg.autopilot != mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return
    who = (msg.get_srcSystem(), msg.get_srcComponent())
    if who in asked:
        return
    asked.add(who)
    conn.mav.request_data_stream_send(*who, mavlink.MAV_DATA_STREAM_ALL, ARDUPILOT_STREAM_HZ, 1)


def build_parser() -> argparse.ArgumentParser:
    """The command-line options."""
    p = argparse.ArgumentParser(
        prog="mavtail", description="Live telemetry tail of a MAVLink endpoint."
    )
    p.add_argument("url", nargs="?", default="udpin:127.0.0.1:14550",
                   help="pymavlink URL (default udpin:127.0.0.1:14550: loopback only)")  # fmt: skip
    p.add_argument("--once", action="store_true", help="listen --duration seconds, print, exit")
    p.add_argument("--json", action="store_true", help="JSON instead of a table")
    p.add_argument("--filter", action="append", default=[], metavar="TYPE",
                   help="only show this message type (repeatable)")  # fmt: skip
    p.add_argument("--duration", type=float, default=3.0, metavar="S",
                   help="--once: listening time (default 3 s)")  # fmt: skip
    p.add_argument("--window", type=float, default=2.0, metavar="S",
                   help="live rates: sliding window (default 2 s)")  # fmt: skip
    p.add_argument("--refresh", type=float, default=1.0, metavar="S",
                   help="live table refresh period (default 1 s)")  # fmt: skip
    p.add_argument("--signing-key", metavar="FILE",
                   help="MAVLink 2 signing key of the vehicle (quad-keygen FILE): only signed "
                   "frames are shown, the heartbeats sent are signed")  # fmt: skip
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Tail until Ctrl-C (or for ``--duration`` with ``--once``)."""
    args = build_parser().parse_args(argv)
    try:
        tail = TelemetryTail(args.window, args.filter)
        signing = SigningSession.from_key_file(args.signing_key) if args.signing_key else None
    except (OSError, ValueError) as exc:
        print(f"mavtail: {exc}", file=sys.stderr)
        return 2
    try:
        conn = mavutil.mavlink_connection(args.url, source_system=255, source_component=190)
    except (OSError, ValueError, OverflowError) as exc:
        print(f"mavtail: cannot open {args.url!r}: {exc}", file=sys.stderr)
        return 2
    guard = None if signing is None else SignatureGuard(conn, signing)
    start = time.monotonic()
    next_beat = next_print = start
    asked: set[tuple[int, int]] = set()
    try:
        while True:
            now = time.monotonic()
            if args.once and now - start >= args.duration:
                break
            if now >= next_beat:
                conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                        mavlink.MAV_STATE_ACTIVE)  # fmt: skip
                next_beat += 1.0
            if not args.once and now >= next_print:
                snap = tail.snapshot(now)
                text = json.dumps(snap) if args.json else format_snapshot(snap, args.url)
                print(text if args.json else "\x1b[H\x1b[2J" + text, flush=True)
                next_print += args.refresh
            if conn.fd is not None:
                select.select([conn.fd], [], [], 0.05)
            while (msgs := recv_datagram(conn, guard)) is not None:
                for msg in msgs:
                    tail.add(msg, time.monotonic())
                    ask_ardupilot_streams(conn, msg, asked)
    except KeyboardInterrupt:
        pass
    finally:
        conn.close()
        if signing is not None and (problem := signing.close()):
            print(f"mavtail: {problem}", file=sys.stderr)
    if args.once:
        snap = tail.snapshot(time.monotonic(), whole_capture=True)
        snap["url"], snap["duration_s"] = args.url, args.duration
        print(json.dumps(snap, indent=2) if args.json else format_snapshot(snap, args.url))
        if guard is not None and guard.rejected:
            print(f"mavtail: dropped {guard.unsigned} unsigned, {guard.forged} forged, "
                  f"{guard.replayed} replayed frames", file=sys.stderr)  # fmt: skip
        if tail.packets == 0:
            print(f"mavtail: no MAVLink traffic on {args.url} in {args.duration:g} s",
                  file=sys.stderr)  # fmt: skip
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
