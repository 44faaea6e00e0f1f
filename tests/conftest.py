"""Shared fixtures for the MAVLink tests: free loopback ports and child processes that are
always stopped."""

from __future__ import annotations

import subprocess

import pytest

import quadlink  # noqa: F401  (selects MAVLink 2 before any test module imports pymavlink)
from tools.netutil import free_udp_ports, python_module_command, stop_process


@pytest.fixture
def spawn(tmp_path):
    """Start ``python -m module args`` (output to a file in tmp_path); stopped at teardown.

    Returns a function ``spawn(module, args, name) -> Popen``; ``proc.out_path`` is its log."""
    procs: list[subprocess.Popen] = []
    files = []

    def start(module: str, args: list[str], name: str | None = None) -> subprocess.Popen:
        out_path = tmp_path / f"{name or module}.out"
        out = open(out_path, "w")  # noqa: SIM115
        files.append(out)
        proc = subprocess.Popen(
            python_module_command(module, args), stdout=out, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
        )  # fmt: skip
        proc.out_path = out_path
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        stop_process(proc, timeout_s=3.0)
    for f in files:
        f.close()


@pytest.fixture
def ports():
    """Four free UDP ports on 127.0.0.1."""
    return free_udp_ports(4)
