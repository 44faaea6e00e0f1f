"""``plant-sitl``: the simulated quadrotor as a MAVLink 2 vehicle (PX4 SITL look-alike)."""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import gc
import json
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from plant_sitl.config import AUTOPILOTS
from plant_sitl.dynamics import Perturbations, Quadrotor
from plant_sitl.link import DEFAULT_LINKS, DEFAULT_LISTEN_ADDRESS, ardupilot_links, default_links
from plant_sitl.prearm import GPS_FIXES
from plant_sitl.sensors import SensorModel, SensorNoise
from plant_sitl.server import ServerConfig, VehicleServer
from plant_sitl.streams import HOME_ALT_M, HOME_LAT_DEG, HOME_LON_DEG, STREAMS
from plant_sitl.true_vehicle import load_vehicle_model
from quadlink import px4_release
from quadlink.durable import DurableLog
from quadlink.sched import DEFAULT_NICE, set_nice
from quadlink.signing import TIMESTAMP_SUFFIX, SigningSession


def _rate(text: str) -> tuple[str, float]:
    name, sep, hz = text.partition("=")
    name = name.strip().upper()
    if not sep or name not in STREAMS:
        raise argparse.ArgumentTypeError(
            f"--rate wants NAME=HZ with NAME one of {', '.join(STREAMS)}; got {text!r}"
        )
    try:
        return name, float(hz)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--rate {text!r}: {hz!r} is not a number") from None


def _home(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        lat, lon, alt = (float(x) for x in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--home wants LAT,LON,ALT (degrees, degrees, metres), got {text!r}"
        ) from None
    return lat, lon, alt


def _version(text: str) -> tuple[int, ...]:
    parts = text.split(".")
    if not (2 <= len(parts) <= 3 and all(x.isdigit() and int(x) < 256 for x in parts)):
        raise argparse.ArgumentTypeError(f"--px4-version wants X.Y or X.Y.Z, got {text!r}")
    version = tuple(int(x) for x in parts)
    try:
        px4_release.release(version[:2])
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return version


def _instance(text: str) -> int:
    if not text.isdigit() or int(text) > 254:
        raise argparse.ArgumentTypeError(f"want an instance number 0-254, got {text!r}")
    return int(text)


def _system_id(text: str) -> int:
    if not text.isdigit() or not 1 <= int(text) <= 255:
        raise argparse.ArgumentTypeError(f"want a MAVLink system id 1-255, got {text!r}")
    return int(text)


def build_parser() -> argparse.ArgumentParser:
    """The command-line options."""
    p = argparse.ArgumentParser(
        prog="plant-sitl",
        description="Simulated quadrotor behind MAVLink 2 endpoints, behaving like a PX4 SITL "
        "vehicle (component 1), or an ArduCopter one (--autopilot ardupilot).",
    )
    p.add_argument(
        "--mavlink",
        action="append",
        metavar="URL",
        help="a link, pymavlink URL syntax (udpin:HOST:PORT, udpout:HOST:PORT, tcpin:...); "
        "udpin:HOST:PORT@PUSH_HOST:PUSH_PORT binds and pushes to PUSH from the start; a "
        "#mode=onboard|normal|gcs suffix gives PX4's link mode, whose default streams it sends "
        "(default onboard, as PX4 SITL's API link; gcs: NORMAL plus PX4 SITL's 50 Hz "
        f"overrides). Repeatable; replaces the defaults {' and '.join(DEFAULT_LINKS)}",
    )
    p.add_argument(
        "--listen-address",
        metavar="ADDR",
        help=f"address the default links listen on (default {DEFAULT_LISTEN_ADDRESS}: loopback "
        "only, unlike PX4 SITL; 0.0.0.0 for every interface, which lets anyone on the network "
        "command the vehicle). With --mavlink, give the address in each URL instead",
    )
    p.add_argument(
        "--instance",
        type=_instance,
        default=0,
        metavar="N",
        help="vehicle N of several on one host, as PX4 SITL's -i: the default links bind "
        "14580+N and 18570+N and push to 14540+N and 14550; system id N+1 (default 0)",
    )
    p.add_argument(
        "--system-id",
        type=_system_id,
        metavar="N",
        help="MAVLink system id of the vehicle, 1-255 (PX4's MAV_SYS_ID; default instance+1)",
    )
    p.add_argument(
        "--home",
        type=_home,
        default=(HOME_LAT_DEG, HOME_LON_DEG, HOME_ALT_M),
        metavar="LAT,LON,ALT",
        help="where the vehicle starts: degrees, degrees, metres AMSL (default PX4 SITL's, "
        f"{HOME_LAT_DEG},{HOME_LON_DEG},{HOME_ALT_M:g})",
    )
    p.add_argument(
        "--px4-version",
        type=_version,
        metavar="X.Y[.Z]",
        help="behave as this PX4 release (1.13, 1.14, 1.15 or 1.16; a patch X.Y.Z is what "
        "AUTOPILOT_VERSION then says): what it takes from an offboard (from 1.14 on no actuator "
        "targets), its AUTOPILOT_VERSION, its offboard-loss failsafe (default 1.13, the last "
        "release that takes the paper's actuator targets)",
    )
    p.add_argument("--vehicle", metavar="FILE", help="truth vehicle TOML (default: AR.Drone 2.0)")
    timing = p.add_mutually_exclusive_group()
    timing.add_argument(
        "--lockstep",
        action="store_true",
        help="physics waits for the actuator target answering each HIGHRES_IMU sample",
    )
    timing.add_argument(
        "--speed", type=float, default=1.0, metavar="X", help="X times real time (default 1)"
    )
    p.add_argument("--physics-hz", type=float, default=1000.0, help="physics rate (default 1000)")
    p.add_argument(
        "--rate",
        type=_rate,
        action="append",
        default=[],
        metavar="NAME=HZ",
        help="rate of a stream on every link from the start, over its link mode's default "
        "(0 disables; PX4 sends HIGHRES_IMU at most at --imu-rate). Streams: " + ", ".join(STREAMS),
    )
    p.add_argument(
        "--offboard-timeout",
        type=float,
        default=px4_release.COM_OF_LOSS_T_S,
        metavar="S",
        help="offboard loss after this long (simulated s) without a valid offboard setpoint "
        f"(PX4's COM_OF_LOSS_T, default {px4_release.COM_OF_LOSS_T_S:g})",
    )
    p.add_argument(
        "--failsafe",
        choices=("firmware", "land", "kill"),
        default="firmware",
        help="on offboard loss: what the PX4 release does without RC (default: 1.13 "
        "COM_OBL_ACT, Land; 1.14 on COM_OBL_RC_ACT, Position, holding; back to OFFBOARD when "
        "setpoints return; both settable by PARAM_SET), or plant-sitl's overrides: land "
        "(descend and disarm, no return) or kill (motors off)",
    )
    p.add_argument(
        "--lockstep-wait",
        type=float,
        default=1.0,
        metavar="S",
        help="lockstep: wall seconds to wait for a silent partner before running on the wall "
        "clock again (default 1)",
    )
    p.add_argument("--duration", type=float, metavar="S", help="stop after S simulated seconds")
    p.add_argument("--noise", action="store_true", help="sensor white noise of the vehicle file")
    p.add_argument("--bias", action="store_true", help="sensor biases of the vehicle file")
    p.add_argument("--seed", type=int, default=0, help="sensor noise seed (default 0)")
    p.add_argument("--mass-scale", type=float, default=1.0, help="true mass / file mass")
    p.add_argument("--inertia-scale", type=float, default=1.0, help="true inertia / file inertia")
    p.add_argument("--slung-load", type=float, default=0.0, metavar="KG", help="slung load mass")
    p.add_argument("--drag", action="store_true", help="aerodynamic drag of the vehicle file")
    p.add_argument(
        "--mixer-bias",
        type=float,
        nargs=4,
        default=(0.0, 0.0, 0.0, 0.0),
        metavar="N",
        help="constant thrust error of motors 1-4 (N) added after the Eq. 64 allocation",
    )
    p.add_argument(
        "--motor-curve",
        type=float,
        metavar="K",
        help="true motors' thrust curve: relative thrust K u^2 + (1-K) u of the normalised motor "
        "command u, K in [-1, 1]; the firmware's compensation (PX4 THR_MDL_FAC, default 0; "
        "ArduCopter MOT_THST_EXPO, default 0.65) inverts its own curve. Default: the curve "
        "that compensation makes exactly linear (0 as PX4, 0.65 as ArduCopter)",
    )
    p.add_argument(
        "--hover-thrust",
        type=float,
        metavar="X",
        help="MPC_THR_HOVER (PX4: a setting the vehicle never changes, 0.1-0.8) or "
        "MOT_THST_HOVER's initial value (ArduCopter: then learned in flight, 0.125-0.6875); "
        "default the true hover thrust (weight / maximum thrust)",
    )
    p.add_argument(
        "--truth-log", metavar="FILE", help="CSV of the true state at every HIGHRES_IMU sample"
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing: 32-byte secret (quad-keygen FILE); then only signed, "
        "non-replayed frames are accepted and everything sent is signed. The last timestamp "
        f"used is kept in FILE{TIMESTAMP_SUFFIX} (its folder must be writable)",
    )
    p.add_argument(
        "--stats",
        metavar="FILE",
        help="JSON of timing figures at exit (latency, jitter, lockstep speed, CPU time)",
    )
    p.add_argument(
        "--autopilot",
        choices=AUTOPILOTS,
        default="px4",
        help="behave as this autopilot: px4 (default; PX4's modes, OFFBOARD, parameters) or "
        "ardupilot (ArduCopter's modes, arming, GUIDED with its timeouts and thrust options, "
        "parameters, stream requests; default links TCP 5760 and UDP out to 14550 as "
        "ArduPilot SITL; takes no actuator targets)",
    )
    p.add_argument(
        "--imu-rate",
        type=float,
        default=200.0,
        metavar="HZ",
        help="PX4's IMU_INTEG_RATE: HIGHRES_IMU comes at most this often, whatever is asked "
        "(default 200, PX4's)",
    )
    p.add_argument(
        "--no-highres-imu",
        action="store_true",
        help="with --autopilot ardupilot: a board with 1 MB of flash, whose ArduPilot build "
        "leaves HIGHRES_IMU out (SET_MESSAGE_INTERVAL for it FAILED); RAW_IMU and SCALED_IMU "
        "(mG, mrad/s) remain",
    )
    p.add_argument(
        "--battery-charge",
        type=float,
        default=1.0,
        metavar="FRACTION",
        help="battery charge at start, 0-1 (default 1): below PX4's BAT_CRIT_THR (0.07) or "
        "ArduPilot's BATT_ARM_MAH/BATT_LOW_MAH arming is refused, as the firmware refuses it",
    )
    p.add_argument(
        "--gps-fix",
        choices=tuple(GPS_FIXES),
        default="3d",
        help="the GPS receiver's fix: 3d (default) or none (no fix: no home position, "
        "SYS_STATUS's GPS unhealthy, ArduPilot's EKF without horizontal position, arming "
        "refused where the firmware needs a position)",
    )
    p.add_argument(
        "--nice",
        type=int,
        default=DEFAULT_NICE,
        help=f"scheduling priority asked for, -20..19 (default {DEFAULT_NICE}: the vehicle's "
        "clock keeps time on a loaded host; needs root or CAP_SYS_NICE, else it says so and "
        "runs on)",
    )
    return p


def sensor_noise(vehicle_noise: SensorNoise, noise: bool, bias: bool) -> SensorNoise:
    """The vehicle file's sensor figures with white noise and/or biases switched on."""
    zero = SensorNoise.none()
    keep_noise = {
        f: getattr(vehicle_noise if noise else zero, f)
        for f in ("position_m", "velocity_m_s", "attitude_rad", "gyro_rad_s", "accel_m_s2")
    }
    keep_bias = {
        f: getattr(vehicle_noise if bias else zero, f)
        for f in ("gyro_bias_rad_s", "accel_bias_m_s2")
    }
    return dataclasses.replace(zero, **keep_noise, **keep_bias)


def offboard_loss_line(server: VehicleServer) -> str:
    """What the vehicle does when the offboard stops, for the start-up line."""
    cmd = server.commander
    if server.ardupilot:
        return "no offboard-loss failsafe: GUIDED's GUID_TIMEOUT stops and holds"
    lost = f"offboard loss after {cmd.offboard_timeout_s:g} s"
    if cmd.failsafe != "firmware":
        return f"{lost}: --failsafe {cmd.failsafe} (override)"
    rel = cmd.release
    param = f"{rel.offboard_loss_param} {cmd.offboard_loss_code}, as {rel.name}"
    return f"{lost}: {cmd.offboard_loss_action} ({param}), back to OFFBOARD when setpoints return"


def main(argv: Sequence[str] | None = None) -> int:
    """Run the vehicle until SIGINT/SIGTERM or ``--duration``."""
    args = build_parser().parse_args(argv)
    ardupilot = args.autopilot == "ardupilot"
    rates = dict(args.rate)
    if args.listen_address is not None and args.mavlink:
        print(
            "plant-sitl: --listen-address sets where the default links listen; with --mavlink, "
            "give the address in each URL (udpin:ADDR:PORT)",
            file=sys.stderr,
        )
        return 2
    links = args.mavlink or (ardupilot_links if ardupilot else default_links)(
        args.listen_address or DEFAULT_LISTEN_ADDRESS, args.instance
    )
    try:
        vehicle = load_vehicle_model(args.vehicle)
        perturbations = Perturbations(
            inertia_scale=args.inertia_scale,
            mass_scale=args.mass_scale,
            slung_load_kg=args.slung_load,
            drag=args.drag,
            mixer_bias_n=tuple(args.mixer_bias),
        )
        config = ServerConfig(
            links=tuple(links),
            physics_hz=args.physics_hz,
            rates_hz=rates,
            speed=args.speed,
            lockstep=args.lockstep,
            lockstep_wait_s=args.lockstep_wait,
            offboard_timeout_s=args.offboard_timeout,
            failsafe=args.failsafe,
            duration_s=args.duration,
            system_id=args.instance + 1 if args.system_id is None else args.system_id,
            home=args.home,
            px4_version=args.px4_version,
            autopilot=args.autopilot,
            motor_curve=args.motor_curve,
            hover_thrust=args.hover_thrust,
            highres_imu=not args.no_highres_imu,
            imu_integ_rate_hz=args.imu_rate,
            battery_charge=args.battery_charge,
            gps_fix=args.gps_fix,
        )
        signing = SigningSession.from_key_file(args.signing_key) if args.signing_key else None
        priority = set_nice(args.nice)
        quad = Quadrotor(vehicle, perturbations, physics_hz=args.physics_hz)
        sensors = SensorModel(sensor_noise(vehicle.sensors, args.noise, args.bias), args.seed)
    except (ValueError, OSError) as exc:
        print(f"plant-sitl: {exc}", file=sys.stderr)
        return 2
    with contextlib.ExitStack() as stack:
        truth_log = None
        if args.truth_log:
            try:
                truth_log = stack.enter_context(DurableLog(args.truth_log))
            except OSError as exc:
                print(f"plant-sitl: cannot write the truth log: {exc}", file=sys.stderr)
                return 2
        try:
            server = VehicleServer(
                quad, sensors, vehicle, config, truth_log=truth_log, signing=signing
            )
        except (OSError, ValueError) as exc:
            print(f"plant-sitl: {exc}", file=sys.stderr)
            return 2
        stack.callback(server.close)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: server.stop())
        mode = "lockstep" if args.lockstep else f"{args.speed:g}x real time"
        flavour = "ArduCopter" if ardupilot else config.px4.name
        print(
            f"plant-sitl: {vehicle.name} as {flavour}, system {config.system_id}, on "
            f"{', '.join(config.links)} "
            f"({mode}; {offboard_loss_line(server)}; {priority}"
            f"{'; signed' if signing else ''})",
            file=sys.stderr,
            flush=True,
        )
        for link in server.links:
            print(f"plant-sitl: link {link.url}: {link.describe_socket()}", file=sys.stderr)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        gc.freeze()  # start-up objects out of the collector's way: shorter pauses
        server.run()
        print(f"plant-sitl: stopped: {server.summary()}", file=sys.stderr, flush=True)
        if args.stats:
            stats = server.timing.to_dict()
            stats.update(
                sim_s=server.now_us * 1e-6,
                wall_s=time.perf_counter() - wall0,
                cpu_s=time.process_time() - cpu0,
            )
            Path(args.stats).write_text(json.dumps(stats, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
