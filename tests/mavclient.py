"""What the tests that talk to a vehicle with a plain pymavlink client share."""

from __future__ import annotations

import time

import pytest


def recv(conn, kind: str, timeout_s: float = 3.0, cond=lambda m: True):
    """The next message of type ``kind`` on ``conn`` satisfying ``cond``, or fail the test."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=kind, blocking=True, timeout=0.1)
        if msg is not None and cond(msg):
            return msg
    pytest.fail(f"no {kind} within {timeout_s} s")
