"""Timing figures of the MAVLink loop (two processes on loopback UDP), printed, never asserted.

Each function flies ``plant-sitl`` + ``offboard`` with :func:`tools.demo.fly_loopback` and
returns ``{figure: value}``; the plant measures latency, period and lockstep speed on its own
wall clock (``plant-sitl --stats``), the offboard prints its CPU time when it is done.
"""

from __future__ import annotations

import json
import re
import tempfile
from collections.abc import Callable

from tools.demo import LoopbackRun, fly_loopback

Figures = dict[str, float]

REALTIME_HOVER = {"altitude_m": 1.0, "hold_s": 8.0, "t_takeoff_s": 0.5, "climb_s": 2.0}


def _stats(run: LoopbackRun) -> dict:
    if run.offboard_rc != 0:
        raise RuntimeError(f"benchmark flight failed:\n{run.output()}")
    return json.loads(run.stats.read_text())


def offboard_cpu(run: LoopbackRun) -> tuple[float, float]:
    """CPU and wall seconds of the offboard process, from its exit line."""
    m = re.search(r"cpu ([\d.]+) s in ([\d.]+) s", run.offboard_out.read_text())
    if m is None:
        raise RuntimeError(f"the offboard printed no CPU figure:\n{run.output()}")
    return float(m.group(1)), float(m.group(2))


def bench_lockstep_speed() -> Figures:
    """The paper's scenario in --lockstep at 100 Hz control, 1 kHz physics."""
    with tempfile.TemporaryDirectory() as tmp:
        run = fly_loopback(tmp, "paper", plant_args=["--lockstep"], timeout_s=300)
        st = _stats(run)
    return {
        "lockstep_sim_s_per_wall_s": st["lockstep_speed"],
        "lockstep_step_median_ms": st["period_median_ms"],
        "lockstep_latency_median_ms": st["latency_median_ms"],
        "whole_demo_wall_s": run.wall_s,
    }


def _realtime(rate_hz: float) -> Figures:
    with tempfile.TemporaryDirectory() as tmp:
        plant = ["--speed", "1", "--imu-rate", str(max(200.0, rate_hz))]  # PX4's IMU_INTEG_RATE
        run = fly_loopback(tmp, "hover", REALTIME_HOVER, plant_args=plant,
                           offboard_args=["--rate-hz", str(rate_hz)], timeout_s=120)  # fmt: skip
        st = _stats(run)
        off_cpu, off_wall = offboard_cpu(run)
    tag = f"{rate_hz:g}hz"
    return {
        f"rt{tag}_latency_median_ms": st["latency_median_ms"],
        f"rt{tag}_latency_p99_ms": st["latency_p99_ms"],
        f"rt{tag}_period_median_ms": st["period_median_ms"],
        f"rt{tag}_jitter_p99_ms": st["jitter_p99_ms"],
        f"rt{tag}_sim_s_per_wall_s": st["sim_s"] / st["wall_s"],
        f"rt{tag}_plant_cpu_pct": 100.0 * st["cpu_s"] / st["wall_s"],
        f"rt{tag}_offboard_cpu_pct": 100.0 * off_cpu / off_wall,
    }


def bench_realtime_100hz() -> Figures:
    """Real time, 100 Hz control: sample-to-target latency, period jitter, CPU per process."""
    return _realtime(100.0)


def bench_realtime_250hz() -> Figures:
    """Real time, 250 Hz control (streams set to 250 Hz by the offboard)."""
    return _realtime(250.0)


BENCHMARKS: list[tuple[str, Callable[[], Figures]]] = [
    ("mavlink_lockstep", bench_lockstep_speed),
    ("mavlink_realtime_100hz", bench_realtime_100hz),
    ("mavlink_realtime_250hz", bench_realtime_250hz),
]


def main() -> int:
    """Run every benchmark of this file and print its figures."""
    for name, fn in BENCHMARKS:
        figures = fn()
        print(name, json.dumps({k: round(v, 3) for k, v in figures.items()}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
