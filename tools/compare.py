"""``quad-compare``: every controller through the same missions and perturbations, same seeds.

    quad-compare                          # the paper's suite, the table
    quad-compare --json out/compare.json --out out/compare
    quad-compare --controllers lyapunov,se3 --cases nominal,inertia+30

Each controller flies each case of the suite (``tools.simulation.PAPER_SUITE``) in process,
against the same plant, the same sensor-noise seed and the same EKF, and is scored against the
true state as ``quad-sim`` scores the paper's. One row per (controller, case): RMSE, maximum
error, settling time, control effort (RMS of the torque, and of the thrust's deviation from the
weight), motor saturation time and the median time of one controller update (measured in the
same run, so the controllers compare as ratios). Overlay plots of the paths in ``--out``.
``lyapunov`` is the paper's controller as the offboard flies it by default (with the
disturbance feed-forward), ``paper-law`` the paper's law exactly (``--no-disturbance-ff``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from offboard.controllers import CONTROLLERS, build_controller
from offboard.nominal_vehicle import PAPER_VEHICLE
from tools.simulation import PAPER_SUITE, CaseResult, FlightLog, run_case

PAPER_LAW = "paper-law"
COMPARED = (*CONTROLLERS, PAPER_LAW)
"""What ``--controllers`` takes: the controllers, and the paper's law without the feed-forward."""


def build_compared(name: str):
    """A fresh controller ``name`` (one of COMPARED) for the paper's vehicle at 100 Hz."""
    if name == PAPER_LAW:
        return build_controller("lyapunov", PAPER_VEHICLE, 100.0, disturbance_feedforward=False)
    return build_controller(name, PAPER_VEHICLE, 100.0)


class TimedController:
    """A controller whose every ``update`` is timed (wall µs), otherwise the same."""

    def __init__(self, controller) -> None:
        self.controller = controller
        self.vehicle = controller.vehicle
        self.update_us: list[float] = []

    def update(self, t, state, ref):
        t0 = time.perf_counter()
        cmd = self.controller.update(t, state, ref)
        self.update_us.append((time.perf_counter() - t0) * 1e6)
        return cmd

    def diagnostics(self):
        return self.controller.diagnostics()


def row_of(name: str, result: CaseResult, update_us: list[float]) -> dict:
    """One row of the table for a flown case."""
    m, log = result.metrics, result.log
    active = log.active
    weight = PAPER_VEHICLE.mass_kg * 9.81
    torque_rms = float(np.sqrt(np.mean(np.sum(log.torque_nm[active] ** 2, axis=1))))
    thrust_rms = float(np.sqrt(np.mean((log.thrust_n[active] - weight) ** 2)))
    return {
        "controller": name,
        "case": result.case.name,
        "rmse_m": m.rmse_m,
        "max_err_m": m.max_err_m,
        "settle_s": m.settle_s,
        "torque_rms_nm": torque_rms,
        "thrust_dev_rms_n": thrust_rms,
        "motor_sat_s": m.motor_sat_s,
        "update_us_median": float(np.median(update_us)),
    }


def compare(
    controllers: Sequence[str], cases: Sequence[str], say=print
) -> tuple[list[dict], dict[tuple[str, str], FlightLog]]:
    """Fly every controller through every case; the rows, controller by controller, and the
    logs by (controller, case) for the plots."""
    suite = {c.name: c for c in PAPER_SUITE}
    rows, logs = [], {}
    for case_name in cases:
        for name in controllers:
            timed = TimedController(build_compared(name))
            result = run_case(suite[case_name], controller=timed)
            rows.append(row_of(name, result, timed.update_us))
            logs[(name, case_name)] = result.log
            say(format_row(rows[-1]))
    return rows, logs


def _mm(value) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value * 1000:8.2f}"


def format_row(r: dict) -> str:
    settle = "-" if r["settle_s"] is None else f"{r['settle_s']:.2f}"
    return (f"{r['case']:<16} {r['controller']:<9} {_mm(r['rmse_m'])} {_mm(r['max_err_m'])} "
            f"{settle:>7} {r['torque_rms_nm']:8.4f} {r['thrust_dev_rms_n']:7.3f} "
            f"{r['motor_sat_s']:6.2f} {r['update_us_median']:8.1f}")  # fmt: skip


HEADER = (f"{'case':<16} {'ctrl':<9} {'rmse mm':>8} {'max mm':>8} {'settle':>7} "
          f"{'tau rms':>8} {'dT rms':>7} {'sat s':>6} {'upd us':>8}")  # fmt: skip


def plot_overlays(
    logs: dict[tuple[str, str], FlightLog],
    controllers: Sequence[str],
    cases: Sequence[str],
    out: Path,
) -> list[Path]:
    """One PNG per case: the true paths of every controller (from ``compare``'s logs) over the
    reference, seen from above, and the position error against time (log scale)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for case_name in cases:
        fig, (top, err) = plt.subplots(1, 2, figsize=(11, 4.5))
        for k, name in enumerate(controllers):
            log = logs[(name, case_name)]
            if k == 0:
                top.plot(log.p_ref_ned[:, 1], log.p_ref_ned[:, 0], "k--", lw=1, label="reference")
            top.plot(log.p_ned[:, 1], log.p_ned[:, 0], lw=1, label=name)
            e_mm = 1e3 * np.linalg.norm(log.p_ned - log.p_ref_ned, axis=1)
            err.semilogy(log.t_s, np.maximum(e_mm, 1e-3), lw=1, label=name)
        top.set(xlabel="east, m", ylabel="north, m", title=f"{case_name}: path from above")
        top.axis("equal")
        top.legend(fontsize=8)
        err.set(xlabel="t, s", ylabel="|p - p_ref|, mm", title=f"{case_name}: position error")
        err.grid(True, which="both", lw=0.3)
        path = out / f"{case_name}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def build_parser() -> argparse.ArgumentParser:
    """The command-line options."""
    p = argparse.ArgumentParser(prog="quad-compare", description=__doc__.split("\n\n")[0])
    p.add_argument("--suite", choices=["paper"], default="paper")
    p.add_argument("--controllers", default=",".join(COMPARED),
                   help=f"comma-separated, of {', '.join(COMPARED)} (default all)")  # fmt: skip
    p.add_argument("--cases", help="comma-separated cases of the suite (default all)")
    p.add_argument("--json", type=Path, metavar="FILE", help='write {"rows": [...]} here')
    p.add_argument("--out", type=Path, metavar="DIR", help="overlay plots here")
    p.add_argument("--no-plots", action="store_true")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the comparison; 0 on success, 2 for bad options."""
    args = build_parser().parse_args(argv)
    controllers = [c for c in args.controllers.split(",") if c]
    names = [c.name for c in PAPER_SUITE]
    cases = names if not args.cases else [c for c in args.cases.split(",") if c]
    bad = [c for c in controllers if c not in COMPARED] + [c for c in cases if c not in names]
    if bad:
        print(f"quad-compare: unknown {', '.join(bad)}; controllers: {', '.join(COMPARED)}; "
              f"cases: {', '.join(names)}", file=sys.stderr)  # fmt: skip
        return 2
    print(HEADER)
    rows, logs = compare(controllers, cases)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"rows": rows}, indent=2))
    if args.out and not args.no_plots:
        for path in plot_overlays(logs, controllers, cases, args.out):
            print(f"quad-compare: plot {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
