"""Reliability figures, printed, never asserted: the plant's control-period jitter and the
tracking of the paper's scenario while its offboard link takes a flood of junk datagrams.

Each function flies ``plant-sitl`` + ``offboard`` in real time with
:func:`tools.faultrun.fly_with_faults` and returns ``{figure: value}``. The jitter is the
plant's own figure (``plant-sitl --stats``: deviation of the intervals between the arrivals of
answered actuator targets from their median, p99, kernel receive stamps); the RMSE is scored
from the truth log after the figure-8's transient, as ``quad-demo`` does, so it compares with
the paper's nominal bound (5 mm).
"""

from __future__ import annotations

import json
import re
import tempfile
import threading
import time
from collections.abc import Callable

from offboard.missions import get_mission
from plant_sitl.true_vehicle import load_vehicle_model
from tools.bench_mavlink import offboard_cpu
from tools.demo import score_run
from tools.faultrun import Flight, fly_with_faults
from tools.hostile import KINDS, flood
from tools.keygen import write_key
from tools.linkproxy import LinkFaults
from tools.simulation import get_case

Figures = dict[str, float]

MISSION = "paper"
FLOOD_PPS = 20_000.0
MAX_FLOOD_S = 50.0


def _paper_flight(flood_pps: float | None, signed: bool, at: str = "plant") -> Figures:
    sent: dict[str, float] = {}
    landed = threading.Event()
    # Unsigned, a frame signed with another key is a valid command (pymavlink checks nothing
    # without a key): not junk, so only the signed flight gets it.
    kinds = tuple(k for k in KINDS if signed or k != "bad_signature")

    def junk(f: Flight) -> None:
        if not f.wait_airborne(0.2, 120):
            return
        t0 = time.perf_counter()
        target = ("127.0.0.1", f.ports.plant if at == "plant" else f.ports.offboard)
        most = int(flood_pps * MAX_FLOOD_S)
        stopper = threading.Thread(target=lambda: (f.offboard.wait(), landed.set()), daemon=True)
        stopper.start()
        counts = flood(target, kinds, flood_pps, MAX_FLOOD_S, max_packets=most, seed=7,
                       stop=landed)  # fmt: skip
        sent["packets"] = float(sum(counts.values()))
        sent["pps"] = sent["packets"] / (time.perf_counter() - t0)

    mission = get_mission(MISSION)
    with tempfile.TemporaryDirectory() as tmp:
        key_args: list[str] = []
        if signed:
            write_key(f"{tmp}/key")
            key_args = ["--signing-key", f"{tmp}/key"]
        run = fly_with_faults(tmp, MISSION, plant_args=key_args, offboard_args=key_args,
                              during=junk if flood_pps else None, timeout_s=150)  # fmt: skip
        if run.offboard_rc != 0:
            raise RuntimeError(f"benchmark flight failed:\n{run.output()}")
        st = json.loads(run.stats.read_text())
        result = score_run(run, mission, get_case("nominal"),
                           load_vehicle_model().motor_thrust_max_n)  # fmt: skip
        off_cpu, off_wall = offboard_cpu(run)
        # datagrams the kernel dropped on the plant's full receive queue (Linux; -1: not known)
        dropped = re.search(r"queue full (\d+)", run.plant_out.read_text())
        queue_full = int(dropped.group(1)) if dropped else -1
    tag = ("flood" if flood_pps else "quiet") + ("_signed" if signed else "")
    tag += "_at_offboard" if at != "plant" else ""
    figures = {
        f"{tag}_jitter_p99_ms": st["jitter_p99_ms"],
        f"{tag}_period_max_ms": st["period_max_ms"],
        f"{tag}_tick_late_p99_ms": st["tick_late_p99_ms"],
        f"{tag}_latency_p99_ms": st["latency_p99_ms"],
        f"{tag}_plant_cpu_pct": 100.0 * st["cpu_s"] / st["wall_s"],
        f"{tag}_offboard_cpu_pct": 100.0 * off_cpu / off_wall,
        f"{tag}_plant_queue_full": float(queue_full),
        f"{tag}_rmse_mm": 1e3 * result.metrics.rmse_m,
        f"{tag}_max_err_mm": 1e3 * result.metrics.max_err_m,
    }
    if flood_pps:
        figures[f"{tag}_packets_sent"] = sent.get("packets", 0.0)
        figures[f"{tag}_pps_achieved"] = sent.get("pps", 0.0)
    return figures


def bench_flood_jitter() -> Figures:
    """The paper's scenario in real time with 20,000 junk datagrams/s (every hostile kind of
    ``tools.hostile``) on the plant's offboard link from take-off to landing, against the same
    flight without the flood; unsigned and with MAVLink 2 signing on both processes; and the
    same flood on the offboard's socket instead (unsigned)."""
    return {
        **_paper_flight(None, signed=False),
        **_paper_flight(FLOOD_PPS, signed=False),
        **_paper_flight(FLOOD_PPS, signed=True),
        **_paper_flight(FLOOD_PPS, signed=False, at="offboard"),
    }


LOSSY_FIG8 = {"t_takeoff_s": 0.5, "t_figure8_s": 6.0, "laps": 0.4, "extra_s": 0.5}
"""The short figure-8 of the lossy-link test (tests/test_rel_mavlink.py)."""


def _lossy_flight(latency: str) -> Figures:
    faults = LinkFaults(loss=0.05, delay_s=0.020, jitter_s=0.005)
    with tempfile.TemporaryDirectory() as tmp:
        run = fly_with_faults(tmp, "figure8", LOSSY_FIG8, offboard_args=["--latency-ms", latency],
                              to_offboard=faults, to_vehicle=faults, seed=11,
                              timeout_s=300)  # fmt: skip
        said = re.search(r"sample-to-actuation delay ([\d.]+) ms", run.offboard_out.read_text())
        try:  # a diverging flight may end in the failsafe: score what was flown all the same
            result = score_run(run, get_mission("figure8", **LOSSY_FIG8), get_case("nominal"),
                               load_vehicle_model().motor_thrust_max_n)  # fmt: skip
        except (ValueError, KeyError, IndexError, FileNotFoundError) as exc:
            raise RuntimeError(f"lossy-link flight left nothing to score ({exc}):\n"
                               f"{run.output()}") from exc  # fmt: skip
    tag = "compensated" if latency == "auto" else "uncompensated"
    return {
        f"{tag}_offboard_exit": float(run.offboard_rc),
        f"{tag}_measured_delay_ms": float(said.group(1)) if said else float("nan"),
        f"{tag}_rmse_mm": 1e3 * result.metrics.rmse_m,
        f"{tag}_max_err_mm": 1e3 * result.metrics.max_err_m,
        f"{tag}_max_tilt_deg": result.metrics.max_tilt_deg,
    }


def bench_lossy_link() -> Figures:
    """The short figure-8 over a seeded lossy link (5 % loss, 20 ms ± 5 ms each way), with
    the default latency compensation (measured with TIMESYNC before arming) and without it
    (``--latency-ms 0``): the README's two-process latency figures."""
    return {**_lossy_flight("auto"), **_lossy_flight("0")}


BENCHMARKS: list[tuple[str, Callable[[], Figures]]] = [
    ("reliability_flood", bench_flood_jitter),
    ("reliability_lossy_link", bench_lossy_link),
]
