"""``quad-demo``: the paper's scenario over real MAVLink on loopback.

Starts ``plant-sitl`` and ``offboard`` as two processes on free UDP ports, flies the mission,
stops both, then scores the flight from the plant's TRUTH log against the reference the
offboard flew (its ``--log``), with the metrics and plots of the in-process ``quad-sim``.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from offboard.missions import MISSIONS, Mission, get_mission
from offboard.outputs import CHOICES
from plant_sitl.true_vehicle import load_vehicle_model
from tools.metrics import TRANSIENT_S
from tools.netutil import (
    START_UP_WAIT_S,
    free_tcp_port,
    free_udp_ports,
    python_module_command,
    stop_process,
)
from tools.simulation import Case, CaseResult, FlightLog, format_table, metrics_of


@dataclass(frozen=True)
class LoopbackRun:
    """The outcome of one two-process flight: exit codes, file paths, wall time."""

    plant_rc: int
    offboard_rc: int
    truth_log: Path
    flight_log: Path
    tlog: Path
    plant_out: Path
    offboard_out: Path
    stats: Path
    wall_s: float
    gcs_url: str | None

    def output(self) -> str:
        """Both processes' console output, for error messages."""
        return (
            f"--- plant-sitl ---\n{self.plant_out.read_text()}"
            f"--- offboard ---\n{self.offboard_out.read_text()}"
        )


def plant_links(ports: Sequence[int]) -> list[str]:
    """``--mavlink`` URLs: offboard link (bind ports[0], push ports[1]) and ground-station link
    (bind ports[2], push ports[3]), PX4 SITL's layout on other ports."""
    return [
        f"udpin:127.0.0.1:{ports[0]}@127.0.0.1:{ports[1]}",
        f"udpin:127.0.0.1:{ports[2]}@127.0.0.1:{ports[3]}",
    ]


def ardupilot_links(tcp_port: int, ports: Sequence[int]) -> list[str]:
    """``--mavlink`` URLs of ``--autopilot ardupilot`` as ArduPilot SITL lays them out, on other
    ports: SERIAL0 a TCP server on ``tcp_port`` (the offboard's), UDP out to ports[3] (the
    ground station's)."""
    return [f"tcpin:127.0.0.1:{tcp_port}", f"udpout:127.0.0.1:{ports[3]}"]


def start_plant(
    workdir: Path, ports: Sequence[int], args: Sequence[str], links: Sequence[str] | None = None
) -> subprocess.Popen:
    """``plant-sitl`` on the loopback ports (or ``links``), truth log and console output in
    ``workdir``."""
    cmd = ["--truth-log", str(workdir / "truth.csv"), "--stats", str(workdir / "plant_stats.json"),
           *args]  # fmt: skip
    for url in links or plant_links(ports):
        cmd += ["--mavlink", url]
    with open(workdir / "plant.out", "w") as out:  # the child keeps its own copy
        return subprocess.Popen(
            python_module_command("plant_sitl", cmd), stdout=out, stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
        )  # fmt: skip


def fly_loopback(
    workdir: str | Path,
    mission: str = "paper",
    mission_params: dict[str, float] | None = None,
    plant_args: Sequence[str] = ("--lockstep",),
    offboard_args: Sequence[str] = (),
    timeout_s: float = 300.0,
    autopilot: str = "px4",
) -> LoopbackRun:
    """Fly ``mission`` with ``plant-sitl`` and ``offboard`` as separate processes on free
    loopback ports; both are stopped (and reaped) whatever happens. ``autopilot`` "ardupilot":
    the plant behaves as ArduCopter on ArduPilot SITL's link layout (the offboard connects to
    its TCP server once it listens)."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    ports = free_udp_ports(4)
    links = plant_links(ports)
    connect = f"udpin:127.0.0.1:{ports[1]}"
    if autopilot == "ardupilot":
        tcp_port = free_tcp_port()
        links = ardupilot_links(tcp_port, ports)
        connect = f"tcp:127.0.0.1:{tcp_port}"
        plant_args = [*plant_args, "--autopilot", "ardupilot"]
    params = [f"--param={k}={v}" for k, v in (mission_params or {}).items()]
    off_cmd = python_module_command(
        "offboard",
        [f"--connect={connect}", f"--mission={mission}", *params,
         "--log", str(workdir / "flown.csv"), "--tlog", str(workdir / "flight.tlog"),
         f"--heartbeat-timeout={START_UP_WAIT_S:g}", *offboard_args],
    )  # fmt: skip
    t0 = time.perf_counter()
    plant = start_plant(workdir, ports, plant_args, links)
    try:
        if autopilot == "ardupilot":
            wait_for_text(workdir / "plant.out", "listening on", START_UP_WAIT_S, plant)
        with open(workdir / "offboard.out", "w") as out:
            offboard = subprocess.Popen(
                off_cmd, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL
            )
            try:
                offboard_rc = offboard.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                offboard_rc = stop_process(offboard)
            finally:
                stop_process(offboard)
    finally:
        plant_rc = stop_process(plant)
    wall = time.perf_counter() - t0
    return LoopbackRun(
        plant_rc, offboard_rc, workdir / "truth.csv", workdir / "flown.csv",
        workdir / "flight.tlog", workdir / "plant.out", workdir / "offboard.out",
        workdir / "plant_stats.json", wall, links[1],
    )  # fmt: skip


def wait_for_text(path: Path, text: str, timeout_s: float, proc: subprocess.Popen) -> None:
    """Wait until ``text`` appears in the file ``path`` written by ``proc`` (RuntimeError when
    ``proc`` exits first or ``timeout_s`` passes)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and text in path.read_text():
            return
        if proc.poll() is not None:
            raise RuntimeError(f"{path.name}: the process exited before saying {text!r}")
        time.sleep(0.05)
    raise RuntimeError(f"{path.name}: no {text!r} within {timeout_s:g} s")


def link_summary(stats: dict) -> str:
    """One line of the plant's own timing figures (``plant-sitl --stats``)."""
    parts = [f"MAVLink loop: {stats['targets']} samples answered"]
    if stats.get("latency_median_ms") is not None:
        parts.append(
            f"sample-to-target latency median {stats['latency_median_ms']:.2f} ms, "
            f"p99 {stats['latency_p99_ms']:.2f} ms"
        )
    if stats.get("lockstep_speed"):
        parts.append(f"lockstep {stats['lockstep_speed']:.1f} simulated s per wall s")
    return "; ".join(parts)


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """A CSV log with a header as float columns by name."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"log {path} not found: did the flight start?")
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            raise ValueError(f"log {path} is empty")
        rows = [r for r in reader if len(r) == len(header)]
    data = np.array(rows, dtype=float).reshape(-1, len(header))
    return {name: data[:, i] for i, name in enumerate(header)}


def _cols(d: dict[str, np.ndarray], names: Sequence[str], idx: np.ndarray) -> np.ndarray:
    return np.column_stack([d[n][idx] for n in names])


def flight_log_from_logs(
    truth: dict[str, np.ndarray],
    flown: dict[str, np.ndarray],
    t_end_s: float,
    motor_thrust_max_n: float,
) -> FlightLog:
    """Join the plant's truth log and the offboard's log on the sample stamp into a FlightLog
    in mission time, up to mission time ``t_end_s`` (the scored flight, landing excluded)."""
    truth_us = np.round(truth["t_s"] * 1e6).astype(np.int64)
    flown_us = np.round(flown["t_s"] * 1e6).astype(np.int64)
    keep = flown["t_mission_s"] <= t_end_s + 1e-9
    common, i_truth, i_flown = np.intersect1d(truth_us, flown_us[keep], return_indices=True)
    if common.size < 2:
        raise ValueError("the truth log and the flight log share fewer than 2 samples")
    i_flown = np.flatnonzero(keep)[i_flown]
    motors = _cols(truth, ["m1_n", "m2_n", "m3_n", "m4_n"], i_truth)
    return FlightLog(
        t_s=flown["t_mission_s"][i_flown],
        p_ned=_cols(truth, ["x_m", "y_m", "z_m"], i_truth),
        v_ned=_cols(truth, ["vx_m_s", "vy_m_s", "vz_m_s"], i_truth),
        q=_cols(truth, ["qx", "qy", "qz", "qw"], i_truth),
        w_body=_cols(truth, ["wx_rad_s", "wy_rad_s", "wz_rad_s"], i_truth),
        p_ref_ned=_cols(flown, ["ref_x_m", "ref_y_m", "ref_z_m"], i_flown),
        v_ref_ned=_cols(flown, ["ref_vx_m_s", "ref_vy_m_s", "ref_vz_m_s"], i_flown),
        yaw_ref_rad=flown["ref_yaw_rad"][i_flown],
        q_d=_cols(flown, ["qd_x", "qd_y", "qd_z", "qd_w"], i_flown),
        thrust_n=flown["thrust_n"][i_flown],
        torque_nm=_cols(flown, ["tau_x_nm", "tau_y_nm", "tau_z_nm"], i_flown),
        motor_target_n=motors,
        motor_saturated=np.any((motors <= 0.0) | (motors >= motor_thrust_max_n), axis=1),
        ctrl_saturated=flown["saturated"][i_flown] > 0.5,
        active=flown["active"][i_flown] > 0.5,
        load_p_ned=None,
    )


REFERENCE_COLUMNS = ("ref_x_m", "ref_y_m", "ref_z_m", "ref_vx_m_s", "ref_vy_m_s", "ref_vz_m_s",
                     "ref_yaw_rad")  # fmt: skip
"""The reference the offboard logs (``offboard.runner.LOG_COLUMNS``): position, velocity, yaw."""
LOG_RTOL = 1e-8
"""The offboard's log has 9 significant digits (``%.9g``): a value read back is within 5e-9 of
the one computed, relative (twice that is allowed)."""
LOG_ATOL = 1e-12


def check_flown_reference(
    flown: dict[str, np.ndarray], mission: Mission, t_until_s: float | None = None
) -> int:
    """Raise ValueError unless the reference the offboard logged is ``mission``'s (position,
    velocity and yaw at each logged mission time up to ``t_until_s``, default the mission's end)
    to the precision of the log; returns how many rows were checked.

    The logged mission times are whole microseconds (the offboard takes them from the samples'
    integer stamps), so rounding them to the microsecond gives back the times the offboard
    evaluated its reference at. A run scored against its own log would otherwise score a wrong
    mission (other parameters, a shifted clock, a wrong yaw) as if it were the right one."""
    t_until = mission.t_end_s if t_until_s is None else t_until_s
    t_m = np.round(flown["t_mission_s"] * 1e6) * 1e-6
    rows = np.flatnonzero(t_m <= t_until + 1e-9)
    if rows.size == 0:
        raise ValueError(f"the flight log has no row up to mission time {t_until:g} s")
    refs = [mission.reference(float(t_m[i])) for i in rows]
    expected = np.array([[*r.p, *r.v, r.yaw] for r in refs], dtype=float)
    logged = np.column_stack([flown[c][rows] for c in REFERENCE_COLUMNS])
    off = np.abs(logged - expected) > LOG_ATOL + LOG_RTOL * np.abs(expected)
    if np.any(off):
        i, j = np.argwhere(off)[0]
        raise ValueError(
            f"the flight log's reference is not that of mission {mission.name!r}: at mission time "
            f"{t_m[rows[i]]:.6f} s {REFERENCE_COLUMNS[j]} is {logged[i, j]:.9g}, the mission "
            f"gives {expected[i, j]:.9g} ({int(off.sum())} values of {off.size} differ)"
        )
    return int(rows.size)


def score_run(run: LoopbackRun, mission: Mission, case: Case, motor_thrust_max_n: float,
              transient_s: float = TRANSIENT_S) -> CaseResult:  # fmt: skip
    """Metrics of a loopback flight, from the truth log against the flown reference, once that
    reference is checked to be ``mission``'s (:func:`check_flown_reference`: ValueError if not)."""
    flown = read_csv(run.flight_log)
    check_flown_reference(flown, mission)
    log = flight_log_from_logs(read_csv(run.truth_log), flown, mission.t_end_s, motor_thrust_max_n)
    return CaseResult(case, mission, log, metrics_of(log, mission, transient_s), run.wall_s)


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        if not sep:
            raise ValueError
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--param wants NAME=NUMBER, got {text!r}") from None


def build_parser() -> argparse.ArgumentParser:
    """The command-line options."""
    p = argparse.ArgumentParser(
        prog="quad-demo",
        description="Fly the paper's scenario with plant-sitl and offboard as two processes "
        "talking MAVLink over loopback UDP, then print the tracking table from the truth log.",
    )
    p.add_argument("--mission", choices=sorted(MISSIONS), default="paper")
    p.add_argument("--param", type=_param, action="append", default=[], metavar="NAME=VALUE",
                   help="mission parameter (repeatable), e.g. t_end_s=20")  # fmt: skip
    timing = p.add_mutually_exclusive_group()
    timing.add_argument("--realtime", action="store_true", help="real time instead of lockstep")
    timing.add_argument("--speed", type=float, metavar="X", help="X times real time")
    p.add_argument("--noise", action="store_true", help="sensor noise and biases")
    p.add_argument("--mass-scale", type=float, default=1.0)
    p.add_argument("--inertia-scale", type=float, default=1.0)
    p.add_argument("--slung-load", type=float, default=0.0, metavar="KG")
    p.add_argument("--out", type=Path, default=Path("out/demo"), metavar="DIR",
                   help="logs, tlog and plots (default out/demo)")  # fmt: skip
    p.add_argument("--output", choices=CHOICES, default="actuators",
                   help="the offboard's output (offboard --output; default actuators)")  # fmt: skip
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4",
                   help="the plant behaves as PX4 (default; UDP) or ArduCopter (plant-sitl "
                   "--autopilot ardupilot; TCP as ArduPilot SITL)")  # fmt: skip
    p.add_argument("--px4-version", metavar="X.Y",
                   help="the PX4 release the plant behaves as (plant-sitl --px4-version; "
                   "default its own, 1.13)")  # fmt: skip
    p.add_argument("--motor-curve", type=float, metavar="K",
                   help="plant-sitl --motor-curve: the true motors' thrust curve")  # fmt: skip
    p.add_argument("--hover-thrust", type=float, metavar="X",
                   help="plant-sitl --hover-thrust (MPC_THR_HOVER, MOT_THST_HOVER)")  # fmt: skip
    p.add_argument("--thrust-estimate", action=argparse.BooleanOptionalAction, default=True,
                   help="offboard --thrust-estimate: the thrust scale estimated in flight "
                   "(default on; --no-thrust-estimate: the hover parameter's alone)")  # fmt: skip
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--timeout", type=float, default=600.0, help="wall seconds (default 600)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Fly, score, plot; 0 when both processes ended cleanly."""
    args = build_parser().parse_args(argv)
    params = dict(args.param)
    try:
        mission = get_mission(args.mission, **params)
    except (ValueError, TypeError) as exc:
        print(f"quad-demo: {exc}", file=sys.stderr)
        return 2
    if args.realtime:
        plant_args = ["--speed", "1"]
    elif args.speed is not None:
        plant_args = ["--speed", str(args.speed)]
    else:
        plant_args = ["--lockstep"]
    if args.noise:
        plant_args += ["--noise", "--bias"]
    plant_args += ["--mass-scale", str(args.mass_scale), "--inertia-scale",
                   str(args.inertia_scale), "--slung-load", str(args.slung_load)]  # fmt: skip
    if args.px4_version is not None and args.autopilot != "px4":
        print("quad-demo: --px4-version is for --autopilot px4", file=sys.stderr)
        return 2
    for flag, value in (("--px4-version", args.px4_version), ("--motor-curve", args.motor_curve),
                        ("--hover-thrust", args.hover_thrust)):  # fmt: skip
        if value is not None:
            plant_args += [flag, str(value)]
    offboard_args = [f"--output={args.output}"]
    if not args.thrust_estimate:
        offboard_args.append("--no-thrust-estimate")
    timing = "lockstep" if plant_args[0] == "--lockstep" else f"{plant_args[1]}x real time"
    print(f"quad-demo: flying {mission.name} over MAVLink ({timing}, output {args.output}, "
          f"{args.autopilot}); logs in {args.out}")  # fmt: skip
    run = fly_loopback(args.out, args.mission, params, plant_args, offboard_args,
                       timeout_s=args.timeout, autopilot=args.autopilot)  # fmt: skip
    if run.offboard_rc != 0:
        print(run.output(), file=sys.stderr)
        print(f"quad-demo: the offboard failed (exit {run.offboard_rc})", file=sys.stderr)
        return 1
    perturb = {"mass_scale": args.mass_scale, "inertia_scale": args.inertia_scale,
               "slung_load_kg": args.slung_load}  # fmt: skip
    over = "TCP" if args.autopilot == "ardupilot" else "UDP"
    case = Case("loopback", f"plant-sitl + offboard over {over}", perturb, noise=args.noise)
    try:
        result = score_run(run, mission, case, load_vehicle_model().motor_thrust_max_n)
    except ValueError as exc:
        print(f"quad-demo: cannot score the flight: {exc}", file=sys.stderr)
        return 1
    print(format_table([result]))
    for line in run.offboard_out.read_text().splitlines():
        if "thrust normalised by" in line or "thrust scale" in line:
            print(line)
    print(f"wall {run.wall_s:.1f} s for {mission.t_end_s:.1f} s of flight (landing excluded, "
          "x_realtime counts the start-up of both processes)")  # fmt: skip
    print(link_summary(json.loads(run.stats.read_text())))
    print(f"truth log {run.truth_log}, flight log {run.flight_log}, tlog {run.tlog}")
    if not args.no_plots:
        from tools.plots import plot_case

        for path in plot_case(result, args.out):
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
