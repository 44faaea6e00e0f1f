"""``offboard``: fly a mission with the paper's controller over MAVLink."""

from __future__ import annotations

import argparse
import contextlib
import gc
import math
import signal
import socket
import sys
import time
from collections.abc import Sequence

from offboard.controllers import CONTROLLERS
from offboard.estimation import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES, offboard_estimator
from offboard.link import ExpectedVehicle, LinkError, VehicleLink
from offboard.missions import MISSIONS, get_mission
from offboard.nominal_vehicle import load_vehicle
from offboard.outputs import CHOICES
from offboard.runner import FlightError, OffboardConfig, OffboardRunner
from offboard.sequencer import HAND_BACKS
from quadlink.durable import DurableLog
from quadlink.sched import DEFAULT_NICE, set_nice
from quadlink.signing import TIMESTAMP_SUFFIX, SigningSession


def _param(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"--param wants NAME=VALUE, got {text!r}")
    try:
        return name.strip(), float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--param {text!r}: {value!r} is not a number") from None


def build_parser() -> argparse.ArgumentParser:
    """The command-line options."""
    p = argparse.ArgumentParser(
        prog="offboard",
        description="Offboard controller: connects to a MAVLink vehicle, takes OFFBOARD, arms, "
        "flies a mission with the paper's controller, lands and disarms.",
    )
    p.add_argument(
        "--connect",
        default="udpin:127.0.0.1:14540",
        metavar="URL",
        help="vehicle endpoint, pymavlink URL (default udpin:127.0.0.1:14540: loopback only; "
        "udpin:0.0.0.0:14540 hears vehicles on every interface)",
    )
    p.add_argument(
        "--vehicle-sysid",
        type=_system_id,
        metavar="N",
        help="lock onto the vehicle with this MAVLink system id only (default: the first "
        "vehicle heard); others are refused and named",
    )
    p.add_argument(
        "--vehicle-address",
        type=_address,
        metavar="HOST[:PORT]",
        help="UDP links: lock onto a vehicle sending from this address only",
    )
    p.add_argument("--mission", choices=sorted(MISSIONS), default="paper", help="(default paper)")
    p.add_argument(
        "--param",
        type=_param,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="mission parameter, e.g. altitude_m=1.5, hold_s=5, t_end_s=20 (repeatable)",
    )
    p.add_argument("--vehicle", metavar="FILE", help="nominal vehicle TOML (default AR.Drone 2.0)")
    p.add_argument("--rate-hz", type=float, default=100.0, help="control rate (default 100)")
    p.add_argument(
        "--heartbeat-timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="give up when no vehicle heartbeat comes within S seconds (default 10)",
    )
    p.add_argument(
        "--telemetry-timeout",
        type=float,
        default=1.0,
        metavar="S",
        help="stop commanding and exit when samples stop for S wall seconds (default 1)",
    )
    p.add_argument(
        "--estimator",
        choices=ESTIMATOR_NAMES,
        default=DEFAULT_ESTIMATOR,
        help="what gives the controller w, w_dot and v_dot from the IMU: ekf (default, filterpy "
        "EKF on the rigid-body model), px4 (PX4-style filtered gyro derivative), fd (finite "
        "difference)",
    )
    p.add_argument(
        "--latency-ms",
        type=_latency_ms,
        default=None,
        metavar="MS|auto",
        help="latency compensation: the delay from a sensor sample to its actuator target "
        "acting on the vehicle (both link directions), rounded to control periods; the state "
        "is predicted that far ahead with the nominal model. 'auto' (default) measures it "
        "with TIMESYNC before arming; 0 turns it off. The paper's gains tolerate about 20 ms "
        "without it",
    )
    p.add_argument(
        "--hand-back",
        choices=HAND_BACKS,
        default="auto",
        help="at the mission's end: none (the offboard lands and disarms), hold (the vehicle "
        "is switched to AUTO.LOITER and flies on), land (to AUTO.LAND: it lands and disarms by "
        "itself); auto (default): none from the ground, hold for a vehicle that was already "
        "flying when the offboard started (it is taken over where it is, without a take-off)",
    )
    p.add_argument(
        "--output",
        choices=CHOICES,
        default="actuators",
        help="what answers each sample: auto (the best the vehicle takes, from its heartbeat "
        "and AUTOPILOT_VERSION, said at start), actuators (default, the paper's full controller: "
        "SET_ACTUATOR_CONTROL_TARGET, PX4 <= 1.13 and plant-sitl), attitude (SET_ATTITUDE_TARGET:"
        " the paper's q_d, omega_d and thrust; the vehicle's attitude loop flies it), rates "
        "(SET_ATTITUDE_TARGET body rates from the paper's attitude error, and thrust)",
    )
    p.add_argument(
        "--controller",
        choices=CONTROLLERS,
        default="lyapunov",
        help="the controller flown: lyapunov (default, the paper's), se3 (Lee et al. 2010), "
        "px4 (PX4's cascade), indi (cascaded INDI); the same as quad-sim --controller",
    )
    p.add_argument(
        "--disturbance-ff",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="feed the EKF's estimate of the external acceleration (a load, wind, a thrust "
        "loss) forward in the paper's position loop (default on; --no-disturbance-ff: the "
        "paper's law exactly)",
    )
    p.add_argument(
        "--thrust-estimate",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="attitude and rate outputs: estimate the thrust scale in flight from the "
        "accelerometer, seeded by the vehicle's hover thrust parameter (default on; "
        "--no-thrust-estimate: the parameter's scale throughout)",
    )
    p.add_argument("--log", metavar="FILE", help="CSV of what was flown (vehicle time)")
    p.add_argument("--tlog", metavar="FILE", help=".tlog of the raw MAVLink traffic")
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing: 32-byte secret shared with the vehicle (quad-keygen FILE); "
        f"the last timestamp used is kept in FILE{TIMESTAMP_SUFFIX}",
    )
    p.add_argument(
        "--nice",
        type=int,
        default=DEFAULT_NICE,
        help=f"scheduling priority asked for, -20..19 (default {DEFAULT_NICE}: the control loop "
        "answers on time on a loaded host; needs root or CAP_SYS_NICE, else it says so and "
        "flies on)",
    )
    return p


class TerminatedError(Exception):
    """SIGTERM: stop commanding at once (the vehicle's failsafe takes over), close the logs."""


def _latency_ms(text: str) -> float | None:
    """``--latency-ms``: milliseconds, or 'auto' (None: measure)."""
    if text == "auto":
        return None
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"want milliseconds or 'auto', got {text!r}") from None
    if not (math.isfinite(value) and 0.0 <= value <= 500.0):
        raise argparse.ArgumentTypeError(f"want 0 to 500 ms or 'auto', got {text!r}")
    return value


def _system_id(text: str) -> int:
    """``--vehicle-sysid``: 1..255."""
    if not text.isdigit() or not 1 <= int(text) <= 255:
        raise argparse.ArgumentTypeError(f"want a MAVLink system id 1-255, got {text!r}")
    return int(text)


def _address(text: str) -> tuple[str, int | None]:
    """``--vehicle-address``: HOST or HOST:PORT, the host resolved to its IPv4 address."""
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = text, ""
    if sep and not (port.isdigit() and 0 < int(port) < 65536):
        raise argparse.ArgumentTypeError(f"want HOST or HOST:PORT (port 1-65535), got {text!r}")
    try:
        ip = socket.gethostbyname(host)
    except (OSError, UnicodeError):
        raise argparse.ArgumentTypeError(f"cannot resolve host {host!r} of {text!r}") from None
    return ip, int(port) if port else None


def _terminate(*_) -> None:
    raise TerminatedError


def _rejections(link: VehicleLink, runner: OffboardRunner) -> str:
    """What the offboard refused during the flight, for the exit message."""
    parts = [
        f"bad {link.rx.bad_frames}, wrong target {link.rx.wrong_target}, "
        f"other vehicles' heartbeats {link.refused_heartbeats}"
    ]
    if link.guard is not None:
        g = link.guard
        parts.append(f"unsigned {g.unsigned}, forged {g.forged}, replayed {g.replayed}")
    parts.append(f"stamp jumps {runner.assembler.rejected_stamps}")
    parts.append(f"estimator fallbacks {runner.report.estimator_fallbacks}")
    c = runner.controller
    parts.append(f"controller rejected {c.rejected_inputs}, numerical faults {c.numerical_faults}")
    return "dropped " + ", ".join(parts)


def _ending(runner: OffboardRunner) -> str:
    """How the flight ended, for the exit line."""
    hand_back = runner.sequencer.hand_back
    if hand_back == "none":
        return "landed and disarmed"
    return f"handed back in {'AUTO.LOITER' if hand_back == 'hold' else 'AUTO.LAND'}"


def _close_signing(signing: SigningSession) -> None:
    if problem := signing.close():
        print(f"offboard: warning: {problem}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Fly; 0 on a clean landing and disarm, 1 on a flight failure, 2 on bad options."""
    args = build_parser().parse_args(argv)
    try:
        mission = get_mission(args.mission, **dict(args.param))
        vehicle = load_vehicle(args.vehicle)
        estimator = offboard_estimator(args.estimator, vehicle, args.rate_hz)
        signing = SigningSession.from_key_file(args.signing_key) if args.signing_key else None
        config = OffboardConfig(
            connect_url=args.connect,
            rate_hz=args.rate_hz,
            heartbeat_timeout_s=args.heartbeat_timeout,
            telemetry_timeout_s=args.telemetry_timeout,
            latency_s=None if args.latency_ms is None else args.latency_ms / 1000.0,
            hand_back=args.hand_back,
            output=args.output,
            controller=args.controller,
            disturbance_feedforward=args.disturbance_ff,
            thrust_estimate=args.thrust_estimate,
        )
        priority = set_nice(args.nice)
    except (ValueError, OSError, TypeError) as exc:
        print(f"offboard: {exc}", file=sys.stderr)
        return 2
    print(f"offboard: {priority}", file=sys.stderr, flush=True)
    with contextlib.ExitStack() as stack:
        try:
            log_file = stack.enter_context(DurableLog(args.log)) if args.log else None
            expect = ExpectedVehicle(args.vehicle_sysid, args.vehicle_address)
            link = VehicleLink(args.connect, tlog_path=args.tlog, signing=signing, expect=expect)
        except (OSError, LinkError) as exc:
            print(f"offboard: {exc}", file=sys.stderr)
            return 2
        stack.callback(link.close)
        if signing is not None:
            stack.callback(_close_signing, signing)
        runner = OffboardRunner(link, mission, vehicle, config, estimator, log_file=log_file)
        signal.signal(signal.SIGINT, lambda *_: runner.request_abort())
        signal.signal(signal.SIGTERM, _terminate)
        gc.freeze()  # start-up objects out of the collector's way: shorter pauses
        wall0, cpu0 = time.perf_counter(), time.process_time()
        stack.callback(lambda: print(f"offboard: {_rejections(link, runner)}", file=sys.stderr))
        try:
            report = runner.run()
        except (FlightError, LinkError) as exc:
            print(f"offboard: error: {exc}", file=sys.stderr)
            return 1
        except TerminatedError:
            print("offboard: terminated (SIGTERM): stopped commanding, logs closed",
                  file=sys.stderr)  # fmt: skip
            return 1
        print(
            f"offboard: done: {report.samples} samples, {report.targets_sent} targets, "
            f"vehicle time {report.t_first_s:.2f}-{report.t_last_s:.2f} s; {_ending(runner)} "
            f"(cpu {time.process_time() - cpu0:.3f} s in {time.perf_counter() - wall0:.3f} s)",
            file=sys.stderr,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
