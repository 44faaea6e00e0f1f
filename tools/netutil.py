"""Loopback plumbing shared by the demo, the benchmarks and the tests: free UDP ports and
child processes that are always cleaned up."""

from __future__ import annotations

import contextlib
import signal
import socket
import subprocess
import sys
from collections.abc import Sequence

START_UP_WAIT_S = 120.0
"""How long a harness lets an offboard it starts beside a plant wait for the plant's first
heartbeat (``--heartbeat-timeout``): both start together, and on a slow or loaded host the
plant's start-up (its imports alone) can take longer than the offboard's default 10 s."""


def free_udp_ports(count: int, host: str = "127.0.0.1") -> list[int]:
    """``count`` distinct UDP ports that are free on ``host`` right now (the OS picks them)."""
    if count < 1:
        raise ValueError(f"free_udp_ports: count must be >= 1, got {count}")
    sockets: list[socket.socket] = []
    try:
        for _ in range(count):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind((host, 0))
            sockets.append(s)
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port that is free on ``host`` right now (the OS picks it)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def python_module_command(module: str, args: Sequence[str]) -> list[str]:
    """The command line that runs ``python -m module args...`` with this interpreter."""
    return [sys.executable, "-m", module, *args]


def stop_process(proc: subprocess.Popen, timeout_s: float = 5.0) -> int:
    """Stop ``proc``: SIGINT (clean shutdown), then SIGTERM, then SIGKILL; returns its code."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        if proc.poll() is not None:
            return proc.returncode
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(sig)
        try:
            return proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            continue
    proc.kill()
    return proc.wait()
