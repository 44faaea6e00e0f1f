"""Scheduling priority for the processes that keep time: the simulated vehicle's clock and the
offboard control loop.

Both wake a hundred to a thousand times a second for a fraction of a millisecond each. On a
loaded host, Linux's fair scheduler may let such a process wait several milliseconds behind
CPU-bound ones after every wake-up; the wait becomes actuation delay in the loop, and the
paper's gains tolerate only about 20 ms of delay in all. Flight stacks on Linux ask for a
higher priority for their control loops for this reason (PX4 runs its modules with real-time
priorities where allowed). We lower the nice value instead of asking for a real-time policy:
under CFS a niced-down process still shares the CPU, so a bug cannot lock up the machine.
"""

from __future__ import annotations

import os
import threading

DEFAULT_NICE = -10
"""The nice value the vehicle and the offboard ask for by default (``--nice``): weight about
ten times that of a default process, so it runs soon after it wakes under load."""


def set_nice(nice: int) -> str:
    """Set this process's nice value to ``nice`` (-20 to 19) and say what happened.

    Lowering it needs root or CAP_SYS_NICE; when refused the process runs on at its current
    value and the returned line says so (never an error: the loop still works, with timing at
    the mercy of the host's load). Call it before starting threads: they inherit the value."""
    if not -20 <= nice <= 19:
        raise ValueError(f"nice must be between -20 and 19, got {nice}")
    current = os.getpriority(os.PRIO_PROCESS, 0)
    if nice == current:
        return f"scheduling priority nice {current}"
    try:
        os.setpriority(os.PRIO_PROCESS, 0, nice)
    except PermissionError:
        return (
            f"scheduling priority nice {current}: nice {nice} not permitted (needs root or "
            "CAP_SYS_NICE), so the loop's timing depends on the host's load"
        )
    return f"scheduling priority nice {nice}"


def set_thread_nice(nice: int) -> str:
    """Set the calling thread's nice value (Linux keeps one per thread) and say what happened,
    as :func:`set_nice` does for the process: for a thread that keeps time inside a process
    that does not, such as the link emulator of ``tools.linkproxy`` inside a test."""
    if not -20 <= nice <= 19:
        raise ValueError(f"nice must be between -20 and 19, got {nice}")
    tid = threading.get_native_id()
    try:
        os.setpriority(os.PRIO_PROCESS, tid, nice)
    except PermissionError:
        current = os.getpriority(os.PRIO_PROCESS, tid)
        return f"thread priority nice {current}: nice {nice} not permitted"
    return f"thread priority nice {nice}"
