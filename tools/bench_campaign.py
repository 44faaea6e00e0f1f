"""``quad-bench --only campaign``: what a campaign costs per core, against one flight alone.

One paper flight with the EKF, in this process (as ``quad-sim``); then the same campaign of
``FLIGHTS`` such flights (the nominal vehicle; each flight its own noise seed) on one and on two
local workers (``tools.campaign_run.local_rows``): simulated seconds per wall second per core.
The ratios, in one run, say what the process pool costs and how the cost scales with cores.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from tools.campaign import CampaignSpec, fly
from tools.campaign_run import local_rows

Figures = dict[str, float]
FLIGHTS = 4


def _campaign_speed(spec: CampaignSpec, workers: int) -> float:
    t0 = time.perf_counter()
    sim_s = sum(float(row["sim_s"]) for row in local_rows(spec, list(range(FLIGHTS)), workers))
    return sim_s / (time.perf_counter() - t0) / workers


def bench_campaign() -> Figures:
    """Simulated s per wall s: one flight alone, and per core in a campaign of 1 and 2 workers."""
    spec = CampaignSpec(mission="paper", flights=FLIGHTS, seed=0, estimator="ekf")
    t0 = time.perf_counter()
    single = float(fly(spec, 0)["sim_s"]) / (time.perf_counter() - t0)
    one = _campaign_speed(spec, 1)
    two = _campaign_speed(spec, 2)
    return {
        "single_sim_s_per_wall_s": single,
        "1_worker_sim_s_per_wall_s_core": one,
        "2_workers_sim_s_per_wall_s_core": two,
        "2_workers_over_single": two / single,
    }


CAMPAIGN_BENCHMARKS: list[tuple[str, Callable[[], Figures]]] = [("campaign", bench_campaign)]
