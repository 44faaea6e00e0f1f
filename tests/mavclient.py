"""What the tests that talk to a vehicle with a plain pymavlink client share."""

from __future__ import annotations

import contextlib
import subprocess
import time
from pathlib import Path

import pytest

from quadlink.mav import mavutil
from tools.demo import wait_for_text
from tools.netutil import START_UP_WAIT_S, free_tcp_port, python_module_command, stop_process


def recv(conn, kind: str, timeout_s: float = 3.0, cond=lambda m: True):
    """The next message of type ``kind`` on ``conn`` satisfying ``cond``, or fail the test."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.1)
        if msg is not None and cond(msg):
            return msg
    pytest.fail(f"no {kind} within {timeout_s} s")


def drain(conn) -> None:
    """Read away what queued up while nobody read."""
    while conn.recv_match(blocking=False) is not None:
        pass


def command(conn, cmd, *params, timeout_s: float = 30.0, texts=None, seen=None) -> int:
    """Send a COMMAND_LONG to vehicle 1/1 and return its COMMAND_ACK's result, or fail the
    test; STATUSTEXTs on the way are appended to ``texts``, other messages kept by type in
    ``seen``."""
    drain(conn)
    conn.mav.command_long_send(1, 1, cmd, 0, *(list(params) + [0.0] * (7 - len(params))))
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(blocking=True, timeout=0.1)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == "COMMAND_ACK" and msg.command == cmd:
            return msg.result
        if kind == "STATUSTEXT" and texts is not None:
            texts.append(msg.text)
        elif seen is not None:
            seen[kind] = msg
    pytest.fail(f"no COMMAND_ACK for {cmd} within {timeout_s} s")


@contextlib.contextmanager
def ardupilot_plant(out_path: Path, args: list[str], timeout_s: float = 30.0):
    """plant-sitl as ArduCopter (``args`` added) on a TCP server port, as ArduPilot SITL's
    SERIAL0, and a pymavlink client connected to it once its links are up; both closed at the
    end. Yields the client."""
    port = free_tcp_port()
    with open(out_path, "w") as out:
        proc = subprocess.Popen(
            python_module_command("plant_sitl", ["--autopilot", "ardupilot", *args,
                                                 "--mavlink", f"tcpin:127.0.0.1:{port}"]),
            stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
        )  # fmt: skip
    conn = None
    try:
        wait_for_text(out_path, "listening on", START_UP_WAIT_S, proc)
        conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255)
        assert conn.wait_heartbeat(timeout=timeout_s) is not None, out_path.read_text()
        yield conn
    finally:
        if conn is not None:
            conn.close()
        stop_process(proc, timeout_s=3.0)
