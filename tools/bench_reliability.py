"""Reliability figures, printed, never asserted: the plant's control-period jitter and the
tracking of a figure-8 while its offboard link takes a flood of junk datagrams.

Each function flies ``plant-sitl`` + ``offboard`` in real time with
:func:`tools.faultrun.fly_with_faults` and returns ``{figure: value}``. The jitter is the
plant's own figure (``plant-sitl --stats``: deviation of the intervals between answered
actuator targets from their median, p99); the RMSE is scored from the truth log after the
figure-8's transient, as ``quad-demo`` does.
"""

from __future__ import annotations

import json
import tempfile
import time
from collections.abc import Callable

from offboard.missions import get_mission
from plant_sitl.vehicle import load_vehicle_model
from tools.demo import score_run
from tools.faultrun import Flight, fly_with_faults
from tools.hostile import KINDS, flood
from tools.keygen import write_key
from tools.sim import get_case

Figures = dict[str, float]

FIG8 = {"t_takeoff_s": 0.5, "t_figure8_s": 6.0, "laps": 0.5, "extra_s": 1.0}
FLOOD_PPS = 20_000.0
FLOOD_S = 20.0


def _figure8(flood_pps: float | None, signed: bool) -> Figures:
    sent: dict[str, float] = {}
    # Unsigned, a frame signed with another key is a valid command (pymavlink checks nothing
    # without a key): not junk, so only the signed flight gets it.
    kinds = tuple(k for k in KINDS if signed or k != "bad_signature")

    def junk(f: Flight) -> None:
        if not f.wait_airborne(0.2, 30):
            return
        t0 = time.perf_counter()
        target = ("127.0.0.1", f.ports.plant)
        most = int(flood_pps * FLOOD_S)
        counts = flood(target, kinds, flood_pps, FLOOD_S, max_packets=most, seed=7)
        sent["packets"] = float(sum(counts.values()))
        sent["pps"] = sent["packets"] / (time.perf_counter() - t0)

    with tempfile.TemporaryDirectory() as tmp:
        key_args: list[str] = []
        if signed:
            write_key(f"{tmp}/key")
            key_args = ["--signing-key", f"{tmp}/key"]
        run = fly_with_faults(tmp, "figure8", FIG8, plant_args=key_args, offboard_args=key_args,
                              during=junk if flood_pps else None, timeout_s=120)  # fmt: skip
        if run.offboard_rc != 0:
            raise RuntimeError(f"benchmark flight failed:\n{run.output()}")
        st = json.loads(run.stats.read_text())
        result = score_run(run, get_mission("figure8", **FIG8), get_case("nominal"),
                           load_vehicle_model().motor_thrust_max_n)  # fmt: skip
    tag = ("flood" if flood_pps else "quiet") + ("_signed" if signed else "")
    figures = {
        f"{tag}_jitter_p99_ms": st["jitter_p99_ms"],
        f"{tag}_period_max_ms": st["period_max_ms"],
        f"{tag}_tick_late_p99_ms": st["tick_late_p99_ms"],
        f"{tag}_latency_p99_ms": st["latency_p99_ms"],
        f"{tag}_rmse_mm": 1e3 * result.metrics.rmse_m,
        f"{tag}_max_err_mm": 1e3 * result.metrics.max_err_m,
    }
    if flood_pps:
        figures[f"{tag}_packets_sent"] = sent.get("packets", 0.0)
        figures[f"{tag}_pps_achieved"] = sent.get("pps", 0.0)
    return figures


def bench_flood_jitter() -> Figures:
    """Figure-8 in real time with 20,000 junk datagrams/s (every hostile kind of
    ``tools.hostile``) on the plant's offboard link for 20 s, against the same flight without
    the flood; unsigned and with MAVLink 2 signing on both processes."""
    return {
        **_figure8(None, signed=False),
        **_figure8(FLOOD_PPS, signed=False),
        **_figure8(FLOOD_PPS, signed=True),
    }


BENCHMARKS: list[tuple[str, Callable[[], Figures]]] = [
    ("reliability_flood", bench_flood_jitter),
]
