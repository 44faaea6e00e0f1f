"""MAVSDK-Python 3.x, the gRPC binding most published examples are written for, beside MAVSDK 4.

MAVSDK-Python 3.17.4 is published twice: as ``mavsdk`` (whose name now belongs to MAVSDK 4, the
native binding the other client tests use) and as ``mavsdk-grpc``, the same code under the import
name ``mavsdk_grpc``. The test extra installs both bindings side by side; the example scripts
(``tests/clients_mavsdk3/``) are MAVSDK-Python's examples with ``from mavsdk_grpc import System``
for ``from mavsdk import System``. Each script runs as its own process (it starts its own
mavsdk_server) and prints one JSON line of what it saw, last.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPTS = Path(__file__).with_name("clients_mavsdk3")


def run(script: str, args: list[str], timeout_s: float) -> dict:
    """Run ``tests/clients_mavsdk3/<script>`` and return what it printed.

    The script runs in a session of its own, killed with everything it started (its
    mavsdk_server) when it ends or overruns.

    Parameters
    ----------
    script : str
        File name in ``tests/clients_mavsdk3``.
    args : list of str
        Its command-line arguments (ports, targets).
    timeout_s : float
        Longest it may run.

    Returns
    -------
    dict
        The JSON object of its last output line.

    Raises
    ------
    pytest.fail.Exception
        When it overruns, exits non-zero or prints no JSON last; the message holds its output.
    """
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, str(SCRIPTS / script), *args], stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True, env=env,
        start_new_session=True,
    )  # fmt: skip
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        pytest.fail(f"{script} did not finish within {timeout_s:g} s:\n{out}")
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    lines = out.strip().splitlines()
    if proc.returncode != 0 or not lines:
        pytest.fail(f"{script} exited with {proc.returncode}:\n{out}")
    try:
        return json.loads(lines[-1])
    except json.JSONDecodeError:
        pytest.fail(f"{script} printed no result last:\n{out}")
