"""``quad-bench``: timing figures, printed, never asserted.

Each benchmark is a named function returning ``{figure name: value}``; the names say the unit.
Add a benchmark by appending ``(name, function)`` to ``BENCHMARKS``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from offboard.control import LyapunovController, Reference, State
from offboard.missions import paper_mission
from offboard.nominal_vehicle import PAPER_VEHICLE
from plant_sitl.dynamics import Perturbations, Quadrotor
from plant_sitl.sensors import SensorNoise
from plant_sitl.true_vehicle import GRAVITY_M_S2, load_vehicle_model
from tools.bench_campaign import CAMPAIGN_BENCHMARKS
from tools.bench_estimators import BENCHMARKS as ESTIMATOR_BENCHMARKS
from tools.bench_mavlink import BENCHMARKS as MAVLINK_BENCHMARKS
from tools.bench_reliability import BENCHMARKS as RELIABILITY_BENCHMARKS
from tools.sim_estimators import build_estimator
from tools.simulation import get_case, run_case, simulate

Figures = dict[str, float]


class _Recorder:
    """Wraps a controller and keeps every (t, State, Reference) it is asked to fly."""

    def __init__(self, ctrl: LyapunovController) -> None:
        self.ctrl = ctrl
        self.calls: list[tuple[float, State, Reference]] = []

    def update(self, t: float, state: State, ref: Reference):
        self.calls.append((t, state, ref))
        return self.ctrl.update(t, state, ref)

    def diagnostics(self):
        return self.ctrl.diagnostics()


def _flight_inputs() -> list[tuple[float, State, Reference]]:
    """The controller inputs of a noisy paper flight (take-off, climb, figure-8)."""
    recorder = _Recorder(LyapunovController())
    case = get_case("noise")
    truth = load_vehicle_model()
    simulate(paper_mission(), truth, None, case.plant_perturbations(),
             SensorNoise.from_vehicle(truth), controller=recorder)  # type: ignore[arg-type]  # fmt: skip
    return recorder.calls


def bench_controller() -> Figures:
    """LyapunovController.update on the states of a real flight, replayed in order."""
    calls = _flight_inputs()
    ctrl = LyapunovController()
    for t, state, ref in calls[:200]:  # warm-up
        ctrl.update(t, state, ref)
    ctrl.reset()
    times = np.empty(len(calls))
    clock = time.perf_counter_ns
    for i, (t, state, ref) in enumerate(calls):
        t0 = clock()
        ctrl.update(t, state, ref)
        times[i] = clock() - t0
    us = times / 1e3
    return {
        "calls": float(len(calls)),
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "max_us": float(np.max(us)),
    }


def _plant_step_us(perturbations: Perturbations, seconds: float = 2.0) -> float:
    vehicle = load_vehicle_model()
    quad = Quadrotor(vehicle, perturbations, physics_hz=1000.0, p0_ned=(0.0, 0.0, -1.5))
    mass = vehicle.mass_kg * perturbations.mass_scale + perturbations.slung_load_kg
    quad.set_command(mass * GRAVITY_M_S2, (0.0, 0.0, 0.0))
    quad.advance(0.1)
    t0 = time.perf_counter()
    quad.advance(seconds)
    return (time.perf_counter() - t0) / (seconds * 1000.0) * 1e6


def bench_plant() -> Figures:
    """One 1 kHz RK4 plant step in hover, without and with the 50 g slung load."""
    return {
        "nominal_us_per_step": _plant_step_us(Perturbations()),
        "slung50_us_per_step": _plant_step_us(Perturbations(slung_load_kg=0.05)),
    }


def bench_flight() -> Figures:
    """A whole in-process paper flight (35.3 s simulated, 100 Hz control, 1 kHz plant):
    accelerometer v_dot and model w_dot (the API default), then with the EKF in the loop
    (the ``quad-sim`` default)."""
    out: Figures = {}
    truth = load_vehicle_model()
    runs = (("nominal", None), ("slung50", None), ("nominal", "ekf"), ("noise", "ekf"))
    for name, estimator_name in runs:
        estimator = (None if estimator_name is None
                     else build_estimator(estimator_name, truth, PAPER_VEHICLE, 100.0))  # fmt: skip
        result = run_case(get_case(name), truth_vehicle=truth, estimator=estimator)
        label = name if estimator_name is None else f"{name}_{estimator_name}"
        out[f"{label}_sim_s_per_wall_s"] = result.speedup
        out[f"{label}_us_per_control_step"] = result.wall_s / result.log.t_s.size * 1e6
    return out


BENCHMARKS: list[tuple[str, Callable[[], Figures]]] = [
    ("controller", bench_controller),
    ("plant", bench_plant),
    ("flight", bench_flight),
    *ESTIMATOR_BENCHMARKS,
    *MAVLINK_BENCHMARKS,
    *RELIABILITY_BENCHMARKS,
    *CAMPAIGN_BENCHMARKS,
]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``quad-bench``."""
    names = [name for name, _ in BENCHMARKS]
    ap = argparse.ArgumentParser(prog="quad-bench", description="Print timing figures.")
    ap.add_argument("--only", choices=names, action="append",
                    help="run only this benchmark (repeatable)")  # fmt: skip
    ap.add_argument("--json", type=Path, metavar="FILE", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    selected = [(n, f) for n, f in BENCHMARKS if not args.only or n in args.only]
    results: dict[str, Figures] = {}
    for name, fn in selected:
        figures = fn()
        results[name] = figures
        for key, value in figures.items():
            print(f"{name:<12} {key:<32} {value:12.2f}", flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"benchmarks": results}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
