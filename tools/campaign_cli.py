"""The ``quad-campaign`` command line (``tools.campaign`` flies, ``tools.campaign_run`` runs).

quad-campaign --example > robust.toml
quad-campaign robust.toml --out out/robust              # every core
quad-campaign robust.toml --out out/robust --resume     # after a Ctrl-C or a kill
quad-campaign robust.toml --out out/robust --scheduler tcp://10.0.0.5:8786
quad-campaign robust.toml --only 17                     # one flight again, alone
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import signal
import sys
from collections.abc import Sequence
from pathlib import Path

from tools.campaign import PARAMETERS, fly, load_spec
from tools.campaign_run import CampaignStore, dask_rows, format_summary, local_rows, run_campaign

EXAMPLE = """\
# A robustness campaign for quad-campaign (TOML). Every flight flies [campaign].mission with
# parameters drawn from the distributions of [parameters]; flight i's draws come from
# (seed, i) alone, so `quad-campaign FILE --only I` flies it again, by itself.

[campaign]
mission = "paper"      # paper, hover or figure8 (offboard --mission)
flights = 100          # --flights N overrides it
seed = 1
estimator = "ekf"      # ekf, px4, fd, truth, or none (raw sensors)
controller = "lyapunov"  # lyapunov (the paper's), se3, px4 or indi (quad-compare's baselines)
disturbance_ff = true  # the paper's controller's external-force feed-forward; false: its law
# mission_params = { altitude_offset_m = 0.5 }   # the mission's own parameters

# Each parameter: { fixed = X }, { uniform = [LOW, HIGH] }, { normal = [MEAN, STD] } or
# { choice = [A, B, ...] }; a bare number is fixed. Not named: the nominal value.
[parameters]
inertia_scale = { uniform = [0.7, 1.3] }   # the paper's +-30 %
mass_scale = { fixed = 1.0 }
slung_load_kg = { uniform = [0.0, 0.05] }  # 0-50 g on the 1 m cable
mixer_bias_1_n = { normal = [0.0, 0.02] }  # N, each motor its own draw
mixer_bias_2_n = { normal = [0.0, 0.02] }
mixer_bias_3_n = { normal = [0.0, 0.02] }
mixer_bias_4_n = { normal = [0.0, 0.02] }
noise_scale = { choice = [0.0, 1.0] }      # sensor white noise x the vehicle file's
imu_bias_scale = { fixed = 0.0 }           # gyro and accelerometer biases x the vehicle file's
drag = { fixed = 0 }                       # 1: the vehicle file's drag model
wind_north_m_s = { fixed = 0.0 }           # steady wind, m/s (pushes through the drag model)
wind_east_m_s = { uniform = [-2.0, 2.0] }
gust_north_m_s = { fixed = 0.0 }           # peak of a (1 - cos) gust, m/s ...
gust_east_m_s = { normal = [0.0, 1.5] }
gust_start_s = { uniform = [12.0, 30.0] }  # ... starting then (mission time, s) ...
gust_duration_s = { fixed = 2.0 }          # ... and lasting this long
thrust_loss = { fixed = 0.0 }              # fraction of every motor's thrust lost ...
thrust_loss_start_s = { fixed = 20.0 }     # ... from this mission time on
com_offset_x_m = { normal = [0.0, 0.005] }  # centre of mass off the rotors' centre, m
com_offset_y_m = { normal = [0.0, 0.005] }
motor_lag_scale = { uniform = [0.5, 2.0] }  # true motor time constant / the vehicle file's
cable_length_scale = { fixed = 1.0 }        # slung-load cable / the vehicle file's 1 m
rate_hz = { fixed = 100 }
delay_ms = { uniform = [0.0, 10.0] }       # sample-to-actuation delay, uncompensated
"""


def build_parser() -> argparse.ArgumentParser:
    """The command-line options."""
    p = argparse.ArgumentParser(
        prog="quad-campaign",
        description="Fly a robustness campaign (thousands of perturbed flights) on every core "
        "or on a Dask cluster; one Parquet row per flight.",
        epilog="parameters: " + "; ".join(f"{n} ({d})" for n, (_, d) in PARAMETERS.items()),
    )
    p.add_argument("file", nargs="?", type=Path, help="the campaign file (TOML)")
    p.add_argument("--example", action="store_true", help="print a commented campaign file")
    p.add_argument("--out", type=Path, metavar="DIR", help="results directory")
    p.add_argument("--flights", type=int, metavar="N", help="override the file's flights")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: every core)")  # fmt: skip
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="run on this Dask distributed scheduler instead of locally")  # fmt: skip
    p.add_argument("--resume", action="store_true",
                   help="finish the campaign in --out, flying only what is missing")  # fmt: skip
    p.add_argument("--only", type=int, metavar="I", help="fly flight I alone and print its row")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--no-plots", action="store_true", help="no PNG plots")
    return p


def _interrupt(*_) -> None:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command; 0 when the campaign completed (crashed flights included)."""
    args = build_parser().parse_args(argv)
    # Ctrl-C and a kill stop it cleanly (what is done kept, --resume said), also when it was
    # started where SIGINT is ignored (a background job of a script, a CI runner)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _interrupt)
    if args.example:
        print(EXAMPLE, end="")
        return 0
    if args.file is None:
        print("quad-campaign: give a campaign FILE (quad-campaign --example prints one)",
              file=sys.stderr)  # fmt: skip
        return 2
    try:
        spec = load_spec(args.file)
        if args.flights is not None:
            spec = spec.with_flights(args.flights)
        spec_text = args.file.read_text() + f"\n# flights flown: {spec.flights}\n"
    except (OSError, ValueError) as exc:
        print(f"quad-campaign: {exc}", file=sys.stderr)
        return 2
    if args.only is not None:
        if not 0 <= args.only < spec.flights:
            print(f"quad-campaign: --only {args.only}: flights are 0..{spec.flights - 1}",
                  file=sys.stderr)  # fmt: skip
            return 2
        print(json.dumps(fly(spec, args.only), indent=2))
        return 0
    if args.out is None:
        print("quad-campaign: give --out DIR for the results", file=sys.stderr)
        return 2
    if args.workers is not None and args.workers < 1:
        print(f"quad-campaign: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return 2
    workers = args.workers or os.cpu_count() or 1
    if args.scheduler:
        rows = lambda s, todo: dask_rows(s, todo, args.scheduler)  # noqa: E731
        where = f"the Dask cluster at {args.scheduler}"
    else:
        rows = lambda s, todo: local_rows(s, todo, workers)  # noqa: E731
        where = f"{workers} local worker{'s' if workers > 1 else ''}"
    command = f"quad-campaign {shlex.quote(str(args.file))} --flights {spec.flights}"
    say = lambda text: print(f"quad-campaign: {text}", file=sys.stderr, flush=True)  # noqa: E731
    say(f"{spec.flights} flights of {spec.mission} on {where}; results in {args.out}")
    store = CampaignStore(args.out)
    try:
        summary = run_campaign(spec, spec_text, store, rows, args.resume, command, say)
    except ValueError as exc:
        say(str(exc))
        return 2
    except OSError as exc:  # a scheduler that cannot be reached, a directory that cannot be written
        say(f"{exc}; the flights done are kept in {args.out}, --resume finishes it")
        return 1
    except KeyboardInterrupt:
        store.merge(command)
        say(f"interrupted: the flights done are kept in {args.out}; --resume finishes it")
        return 130
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    if not args.no_plots:
        from tools.campaign_plots import plot_campaign

        for path in plot_campaign(store.rows(), spec, args.out / "plots"):
            say(f"plot {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
