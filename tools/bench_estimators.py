"""Estimator timing for ``quad-bench``: ``update`` on the samples of a real noisy flight.

Each benchmark returns ``{figure name: value}`` (the names carry the unit); printed, never
asserted.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import cache

import numpy as np

from estimators.common import Estimate, EstimatorCounters
from estimators.registry import ESTIMATOR_NAMES, make_estimator
from offboard.nominal_vehicle import load_vehicle
from plant_sitl.true_vehicle import load_vehicle_model
from tools.estimator_report import REPORT_CASE
from tools.sim_estimators import estimator_setup
from tools.simulation import get_case, run_case

Figures = dict[str, float]
Inputs = tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]


class _InputRecorder:
    """Flies the EKF and keeps every input it is given."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.calls: list[Inputs] = []

    @property
    def counters(self) -> EstimatorCounters:
        return self.inner.counters

    def update(self, *args) -> Estimate:
        self.calls.append(args)
        return self.inner.update(*args)


@cache
def _flight_inputs() -> tuple[Inputs, ...]:
    """The estimator inputs of the paper's noisy flight with the EKF in the loop."""
    truth, nominal = load_vehicle_model(), load_vehicle()
    setup = estimator_setup(truth, nominal, 100.0)
    recorder = _InputRecorder(make_estimator("ekf", setup))
    run_case(get_case(REPORT_CASE), estimator=recorder)
    return tuple(recorder.calls)


def _bench(name: str) -> Figures:
    calls = _flight_inputs()
    setup = estimator_setup(load_vehicle_model(), load_vehicle(), 100.0)
    warm = make_estimator(name, setup)
    for args in calls[:200]:
        warm.update(*args)
    est = make_estimator(name, setup)
    times = np.empty(len(calls))
    clock = time.perf_counter_ns
    for i, args in enumerate(calls):
        t0 = clock()
        est.update(*args)
        times[i] = clock() - t0
    us = times / 1e3
    return {
        "calls": float(len(calls)),
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "max_us": float(np.max(us)),
    }


def _bench_fn(name: str) -> Callable[[], Figures]:
    def fn() -> Figures:
        return _bench(name)

    fn.__doc__ = f"{name} estimator update on the samples of the noisy paper flight."
    return fn


BENCHMARKS: list[tuple[str, Callable[[], Figures]]] = [
    (f"estimator_{name}", _bench_fn(name)) for name in ESTIMATOR_NAMES
]
