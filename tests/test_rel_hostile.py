"""The hostile-traffic generator makes what it says (checked with pymavlink's decoder), stays
on loopback and within its bounds; mavtail with a signing key shows only authentic frames."""

from __future__ import annotations

import math
import socket
import subprocess
import sys
import threading
import time

import pytest

from quadlink.mav import mavlink
from tools.demo import wait_for_text
from tools.hostile import KINDS, FrameFactory, flood, main
from tools.keygen import write_key


def _decode(frame: bytes) -> list:
    mav = mavlink.MAVLink(None)
    mav.robust_parsing = True
    return mav.parse_buffer(frame) or []


def _types(kind: str, n: int = 40) -> list[list[str]]:
    f = FrameFactory(seed=3)
    return [[m.get_type() for m in _decode(KINDS[kind](f))] for _ in range(n)]


def test_each_kind_is_what_it_claims():
    known = set(mavlink.mavlink_map[i].msgname for i in mavlink.mavlink_map)
    assert all(set(t) <= {"BAD_DATA"} for t in _types("bad_crc") + _types("truncated"))
    assert all(not (set(t) & known) for t in _types("random"))
    assert all(t and all(x.startswith("UNKNOWN_") for x in t) for t in _types("unknown_id"))
    f = FrameFactory(seed=4)
    for _ in range(40):
        (msg,) = _decode(f.nan())
        c = msg.controls[:4]
        assert not all(math.isfinite(x) for x in c) or not all(-1 <= x <= 1 for x in c[:3]) or \
            not 0 <= c[3] <= 1  # fmt: skip
        (msg,) = _decode(f.wrong_target())
        assert msg.target_system == 42
        frame = f.bad_signature()
        assert frame[2] & mavlink.MAVLINK_IFLAG_SIGNED
    assert set(KINDS) == {"random", "truncated", "bad_crc", "unknown_id", "nan", "wrong_target",
                          "bad_signature"}  # fmt: skip


def test_flood_is_bounded_and_stays_on_loopback(capsys):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(("127.0.0.1", 0))
        sent = flood(sink.getsockname(), ("random", "nan"), rate_pps=20_000, duration_s=5.0,
                     max_packets=500)  # fmt: skip
    assert sum(sent.values()) == 500 and set(sent) == {"random", "nan"}
    stop = threading.Event()
    threading.Timer(0.2, stop.set).start()
    t0 = time.monotonic()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sink:
        sink.bind(("127.0.0.1", 0))
        flood(sink.getsockname(), ("random",), rate_pps=1000, duration_s=10.0, stop=stop)
    assert time.monotonic() - t0 < 5.0  # the event, not the duration, ended it
    with pytest.raises(ValueError, match="not on loopback"):
        flood(("192.168.1.10", 14580))
    with pytest.raises(ValueError, match="unknown kind"):
        flood(("127.0.0.1", 9), ("sparkles",))
    with pytest.raises(ValueError, match="duration"):
        flood(("127.0.0.1", 9), duration_s=3600)
    assert main(["10.1.2.3:14580"]) == 2
    assert "not on loopback" in capsys.readouterr().err


def test_mavtail_with_the_key_sees_the_vehicle_and_with_another_sees_nothing(
    tmp_path, spawn, ports
):
    key, other = tmp_path / "key", tmp_path / "other"
    write_key(key)
    write_key(other)
    plant = spawn("plant_sitl", ["--mavlink", f"udpin:127.0.0.1:{ports[0]}@127.0.0.1:{ports[1]}",
                                 "--signing-key", str(key)], "plant")  # fmt: skip
    # its links are bound and it streams from here on: a cold start (numba compiling) takes
    # tens of seconds, which mavtail's 1.5 s of listening must not have to cover
    wait_for_text(plant.out_path, "listening on", 180, plant)

    def tail(key_file) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "tools.mavtail", f"udpin:127.0.0.1:{ports[1]}", "--once",
             "--json", "--duration", "1.5", "--signing-key", str(key_file)],
            capture_output=True, text=True, timeout=180,  # a failure bound (slow start-up)
        )  # fmt: skip

    good = tail(key)
    assert good.returncode == 0, good.stderr
    assert "HIGHRES_IMU" in good.stdout
    bad = tail(other)
    assert bad.returncode == 1
    assert "forged" in bad.stderr and "no MAVLink traffic" in bad.stderr
