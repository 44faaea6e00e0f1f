"""Robustness campaigns: a campaign file, each flight's parameters, one flight as one row.

A campaign is a TOML file (``quad-campaign --example`` prints one): the mission, the number of
flights, a seed, the estimator, and a distribution for each perturbation. Flight ``i``'s
parameters are drawn from ``numpy.random.default_rng([seed, i])`` alone, in the file's order,
so any flight is flown again by itself, on any machine, with any number of workers
(``quad-campaign FILE --only I``). :func:`fly` turns one flight into one row of
``flights.parquet``; a flight that raises or diverges is a row with ``crashed`` true and the
reason, never an exception. Execution and storage are ``tools.campaign_run``'s.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from offboard.control import Reference
from offboard.controllers import CONTROLLERS, build_controller, uses_external_force
from offboard.missions import MISSIONS, Mission, get_mission
from offboard.nominal_vehicle import PAPER_VEHICLE
from plant_sitl.dynamics import Perturbations
from plant_sitl.true_vehicle import load_vehicle_model
from plant_sitl.vehicle_model import SensorNoise
from tools.metrics import TRANSIENT_S
from tools.sim_estimators import SIM_ESTIMATORS, build_estimator
from tools.simulation import metrics_of, simulate

PARAMETERS: dict[str, tuple[float, str]] = {
    "inertia_scale": (1.0, "true inertia / nominal"),
    "mass_scale": (1.0, "true mass / nominal"),
    "slung_load_kg": (0.0, "slung load on the 1 m cable, kg"),
    "mixer_bias_1_n": (0.0, "bias on motor 1's thrust (Eq. 64), N"),
    "mixer_bias_2_n": (0.0, "bias on motor 2's thrust, N"),
    "mixer_bias_3_n": (0.0, "bias on motor 3's thrust, N"),
    "mixer_bias_4_n": (0.0, "bias on motor 4's thrust, N"),
    "noise_scale": (0.0, "sensor white noise / the vehicle file's (0: perfect sensors)"),
    "imu_bias_scale": (0.0, "gyro and accelerometer biases / the vehicle file's"),
    "drag": (0.0, "1: the vehicle file's drag model acts (a wind switches it on anyway)"),
    "wind_north_m_s": (0.0, "steady wind towards north, m/s (through the drag model)"),
    "wind_east_m_s": (0.0, "steady wind towards east, m/s"),
    "gust_north_m_s": (0.0, "peak of a (1 - cos) gust towards north, m/s"),
    "gust_east_m_s": (0.0, "peak of the gust towards east, m/s"),
    "gust_start_s": (20.0, "when the gust starts, s of mission time"),
    "gust_duration_s": (2.0, "how long the gust lasts, s"),
    "thrust_loss": (0.0, "fraction of every motor's thrust lost from thrust_loss_start_s on"),
    "thrust_loss_start_s": (0.0, "when the thrust loss strikes, s of mission time"),
    "com_offset_x_m": (0.0, "centre of mass ahead of the rotors' centre, m (body x)"),
    "com_offset_y_m": (0.0, "centre of mass right of the rotors' centre, m (body y)"),
    "motor_lag_scale": (1.0, "true motor time constant / the vehicle file's"),
    "cable_length_scale": (1.0, "slung-load cable length / the vehicle file's (1 m)"),
    "rate_hz": (100.0, "control and IMU rate, Hz"),
    "delay_ms": (0.0, "sample-to-actuation delay, ms (latency compensation off)"),
}
"""Every parameter a campaign may vary, with its value when the file does not name it."""

DISTRIBUTIONS = ("fixed", "uniform", "normal", "choice")
LOST_M = 0.3
"""A flight whose position error exceeds this (m) in the scored window (after the transient)
has crashed: it lost the reference (a tracking error 60 times the paper's 5 mm), diverged, or
never left the ground."""


@dataclass(frozen=True)
class Distribution:
    """How one parameter is drawn: ``kind`` of DISTRIBUTIONS and its arguments."""

    kind: str
    args: tuple[float, ...]

    def draw(self, rng: np.random.Generator) -> float:
        """One value (the generator moves on by exactly one draw, whatever the kind)."""
        u = rng.random()
        if self.kind == "fixed":
            return self.args[0]
        if self.kind == "uniform":
            low, high = self.args
            return low + (high - low) * u
        if self.kind == "choice":
            return self.args[min(int(u * len(self.args)), len(self.args) - 1)]
        mean, std = self.args
        return mean + std * _normal_ppf(u)


def _normal_ppf(u: float) -> float:
    """The standard normal quantile of ``u`` in (0, 1) (one uniform draw per value)."""
    from scipy.special import ndtri

    return float(ndtri(min(max(u, 1e-12), 1.0 - 1e-12)))


def parse_distribution(name: str, spec: object) -> Distribution:
    """``{fixed = 1.0}``, ``{uniform = [lo, hi]}``, ``{normal = [mean, std]}`` or
    ``{choice = [a, b, ...]}`` (a bare number means fixed); ValueError saying what is wrong."""
    if isinstance(spec, bool | int | float):
        spec = {"fixed": spec}
    if not isinstance(spec, Mapping) or len(spec) != 1:
        raise ValueError(f"parameter {name}: give one of {', '.join(DISTRIBUTIONS)}, e.g. "
                         f"{name} = {{ uniform = [0.7, 1.3] }}; got {spec!r}")  # fmt: skip
    ((kind, raw),) = spec.items()
    if kind not in DISTRIBUTIONS:
        raise ValueError(f"parameter {name}: unknown distribution {kind!r} "
                         f"(use {', '.join(DISTRIBUTIONS)})")  # fmt: skip
    values = list(raw) if isinstance(raw, list | tuple) else [raw]
    try:
        args = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"parameter {name}: {kind} wants numbers, got {raw!r}") from None
    if not all(math.isfinite(a) for a in args):
        raise ValueError(f"parameter {name}: {kind} wants finite numbers, got {raw!r}")
    want = {"fixed": 1, "uniform": 2, "normal": 2}.get(kind)
    if want is not None and len(args) != want:
        raise ValueError(f"parameter {name}: {kind} wants {want} number(s), got {raw!r}")
    if kind == "choice" and not args:
        raise ValueError(f"parameter {name}: choice wants at least one value")
    if kind == "uniform" and args[1] < args[0]:
        raise ValueError(f"parameter {name}: uniform wants [low, high] with low <= high")
    if kind == "normal" and args[1] < 0:
        raise ValueError(f"parameter {name}: normal wants [mean, std] with std >= 0")
    return Distribution(kind, args)


@dataclass(frozen=True)
class CampaignSpec:
    """A campaign file, read (see the module docstring and ``quad-campaign --example``)."""

    mission: str = "paper"
    flights: int = 100
    seed: int = 0
    estimator: str = "ekf"
    controller: str = "lyapunov"
    disturbance_ff: bool = True
    mission_params: tuple[tuple[str, float], ...] = ()
    distributions: tuple[tuple[str, Distribution], ...] = ()

    def __post_init__(self) -> None:
        if self.mission not in MISSIONS:
            raise ValueError(f"mission {self.mission!r}: use one of {', '.join(sorted(MISSIONS))}")
        if not (isinstance(self.flights, int) and self.flights >= 1):
            raise ValueError(f"flights must be a whole number >= 1, got {self.flights!r}")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise ValueError(f"seed must be a whole number >= 0, got {self.seed!r}")
        if self.estimator not in (*SIM_ESTIMATORS, "none"):
            raise ValueError(f"estimator {self.estimator!r}: use one of "
                             f"{', '.join((*SIM_ESTIMATORS, 'none'))}")  # fmt: skip
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller {self.controller!r}: use one of "
                             f"{', '.join(CONTROLLERS)}")  # fmt: skip
        if not isinstance(self.disturbance_ff, bool):
            raise ValueError(f"disturbance_ff must be true or false, got {self.disturbance_ff!r}")
        if self.controller != "lyapunov" and not self.disturbance_ff:
            raise ValueError("disturbance_ff = false is the paper's controller's (lyapunov)")
        try:
            mission = self.build_mission()
        except TypeError as exc:
            raise ValueError(f"mission {self.mission!r}: {exc}") from None
        if mission.t_end_s <= mission.t_track_s + TRANSIENT_S:
            raise ValueError(f"mission {self.mission!r} ends at {mission.t_end_s:.2f} s, before "
                             f"its scoring window starts ({mission.t_track_s + TRANSIENT_S:.2f} "
                             "s): fly it longer (mission_params)")  # fmt: skip
        unknown = [n for n, _ in self.distributions if n not in PARAMETERS]
        if unknown:
            raise ValueError(f"unknown parameter(s) {', '.join(unknown)}; a campaign may vary "
                             f"{', '.join(PARAMETERS)}")  # fmt: skip

    def build_mission(self):
        """The mission every flight flies (``offboard.missions.get_mission``)."""
        return get_mission(self.mission, **dict(self.mission_params))

    def shared_mission(self):
        """:meth:`build_mission` built once per process, its references remembered
        (:class:`RememberedTrajectory`): a campaign's flights all ask for the same ones."""
        return _remembered_mission(self.mission, self.mission_params)

    def with_flights(self, flights: int) -> CampaignSpec:
        """The same campaign with another number of flights (``--flights``)."""
        return dataclasses.replace(self, flights=flights)

    def parameters(self, flight: int) -> dict[str, float]:
        """Flight ``flight``'s parameters: drawn from (seed, flight) alone, in the file's
        order; the others at their defaults."""
        rng = np.random.default_rng([self.seed, flight])
        values = {name: default for name, (default, _) in PARAMETERS.items()}
        for name, dist in self.distributions:
            values[name] = float(dist.draw(rng))
        return values


def load_spec(path: str | Path) -> CampaignSpec:
    """Read a campaign file; ValueError (or OSError) saying what is wrong and where."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        why = f"cannot read the campaign file {path}: {exc.strerror}"
        raise ValueError(f"{why} (quad-campaign --example prints one to start from)") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    return spec_from_dict(data, str(path))


def spec_from_dict(data: Mapping, where: str = "campaign") -> CampaignSpec:
    """A CampaignSpec from the parsed TOML tables ``[campaign]`` and ``[parameters]``."""
    unknown = sorted(set(data) - {"campaign", "parameters"})
    if unknown:
        raise ValueError(f"{where}: unknown table(s) {', '.join(unknown)} (use [campaign] and "
                         "[parameters])")  # fmt: skip
    head = dict(data.get("campaign", {}))
    known = {f.name for f in dataclasses.fields(CampaignSpec)} - {"distributions"}
    extra = sorted(set(head) - known)
    if extra:
        raise ValueError(f"{where}: unknown [campaign] key(s) {', '.join(extra)} "
                         f"(use {', '.join(sorted(known))})")  # fmt: skip
    dists = tuple(
        (name, parse_distribution(name, spec)) for name, spec in data.get("parameters", {}).items()
    )
    mission_params = head.pop("mission_params", {})
    if not isinstance(mission_params, Mapping):
        raise ValueError(f"{where}: mission_params must be a table, e.g. {{ t_end_s = 20.0 }}")
    try:
        return CampaignSpec(**head, mission_params=tuple(mission_params.items()),
                            distributions=dists)  # fmt: skip
    except TypeError as exc:
        raise ValueError(f"{where}: {exc}") from None


class RememberedTrajectory:
    """A trajectory that keeps the references it gives, by time, up to ``max_kept`` of them.

    Every flight of a campaign samples its mission at the same times (whole plant steps), and
    a reference costs about as much as the plant's step: computed once per process and shared,
    read-only (its arrays cannot be written), it is the very same value for every flight."""

    def __init__(self, trajectory: Callable[[float], Reference], max_kept: int = 20_000) -> None:
        self._trajectory = trajectory
        self._max_kept = max_kept
        self._kept: dict[float, Reference] = {}

    def __call__(self, t_s: float) -> Reference:
        ref = self._kept.get(t_s)
        if ref is None:
            ref = self._trajectory(t_s)
            for a in (ref.p, ref.v, ref.a, ref.jerk, ref.snap):
                a.setflags(write=False)
            if len(self._kept) < self._max_kept:
                self._kept[t_s] = ref
        return ref


@functools.lru_cache(maxsize=4)  # a long-lived Dask worker flies many campaigns
def _remembered_mission(name: str, params: tuple) -> Mission:
    mission = get_mission(name, **dict(params))
    return dataclasses.replace(mission, trajectory=RememberedTrajectory(mission.trajectory))


def fly(spec: CampaignSpec, flight: int) -> dict[str, object]:
    """Flight ``flight`` of the campaign, as one row: ``flight``, ``seed``, every parameter,
    the metrics against the true state, ``crashed`` and ``why``, ``sim_s``, ``wall_s``."""
    params = spec.parameters(flight)
    row: dict[str, object] = {"flight": flight, "seed": spec.seed, **params}
    t0 = time.perf_counter()
    metrics = {"rmse_m": math.nan, "max_err_m": math.nan, "settle_s": math.nan,
               "max_tilt_deg": math.nan}  # fmt: skip
    crashed, why, sim_s = False, "", 0.0
    try:
        log, mission = flight_log(spec, flight)
        sim_s = float(log.t_s[-1]) if len(log.t_s) else 0.0
        m = metrics_of(log, mission)
        metrics = {"rmse_m": m.rmse_m, "max_err_m": m.max_err_m,
                   "settle_s": math.nan if m.settle_s is None else m.settle_s,
                   "max_tilt_deg": m.max_tilt_deg}  # fmt: skip
        if not all(math.isfinite(metrics[k]) for k in ("rmse_m", "max_err_m", "max_tilt_deg")):
            crashed, why = True, "diverged: a metric is not finite"
        elif metrics["max_err_m"] > LOST_M:
            crashed = True
            why = f"lost the reference: {metrics['max_err_m']:.2f} m from it (> {LOST_M:g} m)"
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        crashed, why = True, f"{type(exc).__name__}: {exc}"
    row.update(metrics)
    row.update({"crashed": crashed, "why": why, "sim_s": sim_s,
                "wall_s": time.perf_counter() - t0})  # fmt: skip
    return row


def flight_log(spec: CampaignSpec, flight: int):
    """``(log, mission)`` of flight ``flight`` (``tools.simulation.simulate``'s log), for plots;
    raises where :func:`fly` records a crash."""
    return _simulate(spec, spec.parameters(flight), noise_seed(spec.seed, flight))


def noise_seed(seed: int, flight: int) -> int:
    """The sensor-noise seed of flight ``flight``: from (seed, flight) alone, as its
    parameters, on a stream of its own."""
    return int(np.random.SeedSequence([seed, flight, 1]).generate_state(1)[0])


def _simulate(spec: CampaignSpec, p: Mapping[str, float], seed: int):
    truth = load_vehicle_model()
    rate_hz = float(p["rate_hz"])
    mission = spec.shared_mission()
    perturbations = Perturbations(
        inertia_scale=p["inertia_scale"],
        mass_scale=p["mass_scale"],
        slung_load_kg=p["slung_load_kg"],
        mixer_bias_n=tuple(p[f"mixer_bias_{k}_n"] for k in range(1, 5)),
        drag=p["drag"] != 0.0,
        wind_ned_m_s=(p["wind_north_m_s"], p["wind_east_m_s"], 0.0),
        gust_ned_m_s=(p["gust_north_m_s"], p["gust_east_m_s"], 0.0),
        gust_start_s=p["gust_start_s"],
        gust_duration_s=p["gust_duration_s"],
        thrust_loss=p["thrust_loss"],
        thrust_loss_start_s=p["thrust_loss_start_s"],
        com_offset_m=(p["com_offset_x_m"], p["com_offset_y_m"]),
        motor_lag_scale=p["motor_lag_scale"],
        cable_length_scale=p["cable_length_scale"],
    )
    noise = scaled_noise(SensorNoise.from_vehicle(truth), p["noise_scale"], p["imu_bias_scale"])
    controller = build_controller(spec.controller, PAPER_VEHICLE, rate_hz, spec.disturbance_ff)
    estimator = None
    if spec.estimator != "none":
        estimator = build_estimator(spec.estimator, truth, PAPER_VEHICLE, rate_hz,
                                    uses_external_force(controller))  # fmt: skip
    log = simulate(mission, truth, None, perturbations, noise, seed=seed, rate_hz=rate_hz,
                   estimator=estimator, controller=controller,
                   delay_s=p["delay_ms"] * 1e-3)  # fmt: skip
    return log, mission


def scaled_noise(noise: SensorNoise, white: float, bias: float) -> SensorNoise:
    """The vehicle file's sensor noise with its white parts times ``white`` and its biases
    times ``bias`` (ValueError for a negative scale)."""
    if not (white >= 0 and bias >= 0):
        raise ValueError(f"noise scales must be >= 0, got {white}, {bias}")
    return SensorNoise(
        position_m=noise.position_m * white,
        velocity_m_s=noise.velocity_m_s * white,
        attitude_rad=noise.attitude_rad * white,
        gyro_rad_s=noise.gyro_rad_s * white,
        accel_m_s2=noise.accel_m_s2 * white,
        gyro_bias_rad_s=tuple(c * bias for c in noise.gyro_bias_rad_s),
        accel_bias_m_s2=tuple(c * bias for c in noise.accel_bias_m_s2),
    )
