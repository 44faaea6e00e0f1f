"""``quad-sim``: the command line of the in-process simulation (``tools.simulation``).

Parses the options, flies the cases with ``tools.simulation.run_case``, prints the metrics
table, and writes the JSON and the plots; ``--design-report`` prints
``tools.design_report.design_report`` and ``--estimator-report`` the angular-acceleration
report of ``tools.estimator_report``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from offboard.control.controller import Limits, LyapunovController
from offboard.controllers import CONTROLLERS, build_controller, uses_external_force
from offboard.missions import MISSIONS, get_mission
from offboard.nominal_vehicle import NominalVehicle, load_vehicle
from plant_sitl.true_vehicle import VehicleModel, load_vehicle_model
from tools.design_report import design_report
from tools.estimator_report import estimator_report, format_report, plot_report
from tools.metrics import TRANSIENT_S
from tools.sim_estimators import DEFAULT_ESTIMATOR, SIM_ESTIMATORS, TRUTH_ESTIMATOR, build_estimator
from tools.simulation import MAX_DELAY_S, PAPER_SUITE, SUITES, format_table, get_case, run_case


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def _delay_ms(text: str) -> float:
    """A delay in ms on the command line, returned in s."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of ms, got {text!r}") from None
    if not (math.isfinite(value) and 0.0 <= value <= 1e3 * MAX_DELAY_S):
        raise argparse.ArgumentTypeError(
            f"expected between 0 and {1e3 * MAX_DELAY_S:g} ms, got {text!r}"
        )
    return value * 1e-3


def _gate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a speed in m/s, got {text!r}") from None
    if math.isnan(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"expected a speed > 0 m/s or inf, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The ``quad-sim`` command line."""
    case_names = [c.name for c in PAPER_SUITE]
    ap = argparse.ArgumentParser(
        prog="quad-sim",
        description="Fly the paper's controller against the simulated vehicle in one process "
        "and report tracking metrics measured against the true state.",
    )
    ap.add_argument(
        "--mission",
        choices=sorted(MISSIONS),
        default="paper",
        help="reference to fly (default: paper, take-off then Eq. 65 figure-8)",
    )
    which = ap.add_mutually_exclusive_group()
    which.add_argument(
        "--case",
        choices=case_names,
        default="nominal",
        help="one case of the paper suite (default: nominal)",
    )
    which.add_argument("--suite", choices=sorted(SUITES), help="fly every case of a suite")
    ap.add_argument(
        "--duration",
        type=_positive_float,
        metavar="S",
        help="end of the flight in s of simulated time (default: the mission's, "
        "35.3 s for paper/figure8)",
    )
    ap.add_argument(
        "--rate-hz", type=_positive_float, default=100.0, help="control rate (default 100)"
    )
    ap.add_argument(
        "--physics-hz",
        type=_positive_float,
        default=1000.0,
        help="plant integration rate (default 1000)",
    )
    ap.add_argument("--seed", type=int, default=0, help="sensor-noise seed (default 0)")
    ap.add_argument(
        "--vehicle",
        type=Path,
        metavar="FILE",
        help="TRUTH vehicle file for the plant (default plant_sitl/vehicles/ardrone2.toml)",
    )
    ap.add_argument(
        "--nominal",
        type=Path,
        metavar="FILE",
        help="NOMINAL vehicle file for the controller (default offboard/vehicles/ardrone2.toml)",
    )
    ap.add_argument(
        "--delay-ms",
        dest="delay_s",
        type=_delay_ms,
        default=0.0,
        metavar="MS",
        help="sample-to-actuation delay: the command computed from a sensor sample acts MS "
        "later on the plant (rounded to the physics step; default 0: at once)",
    )
    ap.add_argument(
        "--latency-ms",
        dest="latency_s",
        type=_delay_ms,
        default=0.0,
        metavar="MS",
        help="latency compensation as offboard --latency-ms: the controller flies the state "
        "predicted MS ahead (rounded to control periods) through the commands on their way "
        "(default 0: off)",
    )
    ap.add_argument(
        "--eta-gate",
        type=_gate,
        default=Limits().eta_gate_m_s,
        metavar="M_S",
        help="the position integral (Eq. 7) runs only while |e_v| is below M_S (default "
        f"{Limits().eta_gate_m_s:g} m/s; inf: always, the paper's law as written)",
    )
    ap.add_argument(
        "--disturbance-ff",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="feed the EKF's external-acceleration estimate forward in the position loop "
        "(default on; --no-disturbance-ff: the paper's law exactly)",
    )
    ap.add_argument("--json", type=Path, metavar="FILE", help="write the metrics as JSON")
    ap.add_argument(
        "--out",
        type=Path,
        default=Path("out"),
        metavar="DIR",
        help="directory for the PNG plots (default out/)",
    )
    ap.add_argument("--no-plots", action="store_true", help="do not draw plots")
    ap.add_argument(
        "--design-report",
        action="store_true",
        help="print the design figures no flight measures (LQR poles, Eq. 60, motor margins, "
        "the mission's reference) and exit without flying",
    )
    ap.add_argument(
        "--estimator",
        choices=SIM_ESTIMATORS,
        default=DEFAULT_ESTIMATOR,
        help="what gives the controller w, w_dot and v_dot: ekf (default), px4 (PX4-style "
        "filtered gyro derivative), fd (finite difference), truth (the plant's, diagnosis only)",
    )
    ap.add_argument(
        "--controller",
        choices=sorted(CONTROLLERS),
        default="lyapunov",
        help="the controller flown: lyapunov (default, the paper's), se3 (Lee et al. 2010), "
        "indi (cascaded INDI on the estimator's accelerations); quad-compare flies them all",
    )
    ap.add_argument(
        "--estimator-report",
        action="store_true",
        help="after the flights, fly the (first) case again with every estimator shadowing the "
        "one in the loop and print their angular-acceleration error against truth (RMSE, lag)",
    )
    return ap  # fmt: skip


def _load_vehicles(ap, args) -> tuple[VehicleModel, NominalVehicle]:
    try:
        return load_vehicle_model(args.vehicle), load_vehicle(args.nominal)
    except (OSError, ValueError) as exc:
        ap.error(str(exc))
        raise  # unreachable: ap.error exits


def _check_output_dir(ap, option: str, directory: Path) -> None:
    """Fail before flying when an output directory cannot be created or written."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        ap.error(f"{option}: cannot create directory {directory}: {exc.strerror}")
    if not os.access(directory, os.W_OK):
        ap.error(f"{option}: directory {directory} is not writable; choose another path")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``quad-sim``."""
    ap = build_parser()
    args = ap.parse_args(argv)
    truth, nominal = _load_vehicles(ap, args)
    if args.design_report:
        print(design_report(truth, nominal))
        return 0
    if args.json:
        if args.json.is_dir():
            ap.error(f"--json {args.json} is a directory; give a file name")
        _check_output_dir(ap, "--json", args.json.parent)
    if not args.no_plots:
        _check_output_dir(ap, "--out", args.out)
    cases = SUITES[args.suite] if args.suite else (get_case(args.case),)
    try:
        get_mission(args.mission, t_end_s=args.duration)
    except ValueError as exc:
        ap.error(f"--duration: {exc}")
    limits = None
    if args.eta_gate != Limits().eta_gate_m_s:
        limits = Limits(eta_gate_m_s=args.eta_gate)
    paper_options = limits is not None or args.estimator_report or not args.disturbance_ff
    if args.controller != "lyapunov" and paper_options:
        ap.error("--eta-gate, --no-disturbance-ff and --estimator-report are the paper's "
                 "controller's")  # fmt: skip
    if args.estimator_report and args.estimator == TRUTH_ESTIMATOR:
        ap.error("--estimator-report needs a real estimator in the loop, not truth")
    if args.estimator_report and (args.delay_s or args.latency_s or limits is not None):
        ap.error("--estimator-report flies without --delay-ms, --latency-ms and --eta-gate")
    results = []
    for case in cases:
        try:
            controller = None
            if args.controller != "lyapunov":
                controller = build_controller(args.controller, nominal, args.rate_hz)
            elif not args.disturbance_ff:
                controller = LyapunovController(nominal, rate_hz=args.rate_hz, limits=limits,
                                                disturbance_feedforward=False)  # fmt: skip
            estimator = build_estimator(args.estimator, truth, nominal, args.rate_hz,
                                        uses_external_force(controller))  # fmt: skip
            result = run_case(case, args.mission, args.duration, truth, nominal, args.seed,
                              args.rate_hz, args.physics_hz, estimator, args.delay_s,
                              args.latency_s, limits, controller)  # fmt: skip
        except ValueError as exc:
            ap.error(f"case {case.name}: {exc}")
        results.append(result)
        print(format_table([result], header=len(results) == 1), flush=True)
    if args.json:
        doc = {
            "settings": {"mission": args.mission, "controller": args.controller,
                         "rate_hz": args.rate_hz,
                         "physics_hz": args.physics_hz, "seed": args.seed,
                         "transient_s": TRANSIENT_S, "estimator": args.estimator,
                         "delay_s": args.delay_s, "latency_s": args.latency_s,
                         "disturbance_ff": args.disturbance_ff,
                         "eta_gate_m_s": None if math.isinf(args.eta_gate) else args.eta_gate},
            "cases": [r.to_dict() for r in results],
        }  # fmt: skip
        args.json.write_text(json.dumps(doc, indent=2) + "\n")
    if not args.no_plots:
        from tools.plots import plot_case

        for r in results:
            for path in plot_case(r, args.out):
                print(f"wrote {path}")
    if args.estimator_report:
        report = estimator_report(args.estimator, cases[0].name, args.duration, truth, nominal,
                                  args.seed, args.rate_hz, mission_name=args.mission)  # fmt: skip
        print(format_report(report))
        if not args.no_plots:
            print(f"wrote {plot_report(report, args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
