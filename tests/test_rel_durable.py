"""Durable logs: a writer killed with SIGKILL leaves whole records, in order, up to its last
flush; a closed log has everything."""

from __future__ import annotations

import signal
import struct
import subprocess
import sys

import pytest

import quadlink.durable
from quadlink.mav import mavutil

MODULES = [quadlink.durable]

CHILD = r"""
import os, struct, sys, time
from quadlink.mav import mavlink, mavutil
from {module} import DurableLog
kind, path, first = sys.argv[1], sys.argv[2], int(sys.argv[3])
mav = mavutil.mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
log = DurableLog(path, flush_s=0.05)

def record(i):
    if kind == "csv":
        return f"{{i}},{{i * 0.5:.9g}},{{'x' * (i % 40)}}\n"
    frame = mavutil.mavlink.MAVLink_highres_imu_message(i, *([0.0] * 13), 0).pack(mav)
    return struct.pack(">Q", i) + frame

for i in range(first):
    log.write(record(i))
time.sleep(0.1)
log.write(record(first))  # past flush_s: everything so far goes out
print("ready", flush=True)
i = first + 1
while True:  # keep writing until killed
    log.write(record(i))
    i += 1
"""


def _kill_writer(module, kind: str, path, first: int) -> None:
    code = CHILD.format(module=module.__name__)
    proc = subprocess.Popen(
        [sys.executable, "-c", code, kind, str(path), str(first)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        line = proc.stdout.readline()
        assert line.strip() == "ready", proc.stderr.read()
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait(timeout=10)
        proc.stdout.close()
        proc.stderr.close()


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_killed_csv_writer_leaves_whole_rows_in_order(module, tmp_path):
    path = tmp_path / "log.csv"
    _kill_writer(module, "csv", path, 2000)
    text = path.read_text()
    lines = text.split("\n")
    if not text.endswith("\n"):
        lines = lines[:-1]  # a row cut by the kill during the last write: readers skip it
    rows = [ln.split(",") for ln in lines if ln]
    numbers = [int(r[0]) for r in rows]
    assert numbers == list(range(len(numbers)))
    assert len(numbers) >= 2001  # everything written before the last flush
    assert all(len(r) == 3 and float(r[1]) == int(r[0]) * 0.5 for r in rows)


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_killed_tlog_writer_leaves_readable_frames_in_order(module, tmp_path):
    path = tmp_path / "log.tlog"
    _kill_writer(module, "tlog", path, 1000)
    tlog = mavutil.mavlink_connection(str(path))
    stamps = []
    while (msg := tlog.recv_match()) is not None:
        assert msg.get_type() == "HIGHRES_IMU"
        stamps.append(msg.time_usec)
    tlog.close()
    assert stamps == list(range(len(stamps)))
    assert len(stamps) >= 1001


@pytest.mark.parametrize("module", MODULES, ids=lambda m: m.__name__)
def test_closed_log_holds_every_record_and_refuses_more(module, tmp_path):
    path = tmp_path / "log.bin"
    with module.DurableLog(path, flush_s=10.0, fsync_s=10.0) as log:
        for i in range(100):
            log.write(struct.pack(">I", i))
        assert log.records == 100
    data = path.read_bytes()
    assert [struct.unpack(">I", data[i : i + 4])[0] for i in range(0, 400, 4)] == list(range(100))
    log.close()  # twice is fine
    with pytest.raises(ValueError, match="closed"):
        log.write(b"more")
    with pytest.raises(ValueError, match="flush_s"):
        module.DurableLog(tmp_path / "x", flush_s=1.0, fsync_s=0.5)
