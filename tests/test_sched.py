"""The scheduling priority the vehicle and the offboard ask for (quadlink.sched)."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from quadlink.sched import DEFAULT_NICE, set_nice
from tools.linkproxy import LinkProxy
from tools.netutil import free_udp_ports


def _in_child(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)  # fmt: skip
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_the_value_asked_for_is_set_and_said():
    line = _in_child(
        "import os; from quadlink.sched import set_nice; "
        "said = set_nice(5); print(os.getpriority(os.PRIO_PROCESS, 0), said)"
    )
    assert line == "5 scheduling priority nice 5"


@pytest.mark.skipif(not hasattr(os, "setuid") or os.geteuid() != 0, reason="needs root to drop")
def test_a_refused_priority_is_said_and_the_process_runs_on():
    """Root drops to nobody, then asks for nice -10. The module is imported first: a checkout
    in a folder only root can read (a ``mktemp -d``, ``/root``) is not importable as nobody,
    and what is tested is the refusal, not the import."""
    line = _in_child(
        "import os; from quadlink.sched import set_nice; os.setuid(65534); "
        "said = set_nice(-10); print(os.getpriority(os.PRIO_PROCESS, 0), '|', said)"
    )
    value, said = line.split(" | ")
    assert value == "0" and "nice -10 not permitted" in said and "CAP_SYS_NICE" in said


def test_out_of_range_is_refused_and_both_processes_exit_2():
    with pytest.raises(ValueError, match="between -20 and 19"):
        set_nice(20)
    for module in ("plant_sitl", "offboard"):
        out = subprocess.run([sys.executable, "-m", module, "--nice", "-21"], capture_output=True,
                             text=True, timeout=60)  # fmt: skip
        assert out.returncode == 2 and "between -20 and 19" in out.stderr, out.stderr


def test_a_thread_gets_its_own_nice_and_the_rest_of_the_process_keeps_its_own():
    line = _in_child(
        "import os, threading; from quadlink.sched import set_thread_nice\n"
        "out = []\n"
        "def work():\n"
        "    out.append(set_thread_nice(7))\n"
        "    out.append(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()))\n"
        "t = threading.Thread(target=work); t.start(); t.join()\n"
        "print(out[0], '|', out[1], '|', os.getpriority(os.PRIO_PROCESS, 0))"
    )
    assert line == "thread priority nice 7 | 7 | 0"


def test_the_link_emulator_forwards_at_the_loops_priority():
    offboard, listen = free_udp_ports(2)
    with LinkProxy(("127.0.0.1", listen), ("127.0.0.1", offboard)) as proxy:
        deadline = time.monotonic() + 30.0
        while not proxy.priority and time.monotonic() < deadline:
            time.sleep(0.02)
    expected = f"nice {DEFAULT_NICE}" if os.geteuid() == 0 else "not permitted"
    assert expected in proxy.priority, proxy.priority
