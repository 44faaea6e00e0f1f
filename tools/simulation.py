"""The in-process simulation: fly a mission in one process (plant + sensors + the paper's
controller) and score it against the plant's true state. ``quad-sim`` (``tools.sim``) is its
command line.

The loop runs at the control rate with a zero-order hold between control steps: read the
truth, sample the sensors, turn the sample into an ``offboard.telemetry.Telemetry`` and fly it
through ``offboard.step.FlightStep``, the step the ``offboard`` process flies (the State:
velocity rotated to body, the estimator's w, w_dot and v_dot, or the raw sensors when there is
none or it fails; the latency prediction; the command), hold the command while the plant
integrates one control period. Everything is logged against the plant's TRUE state
(``tools.metrics``).

The controller always assumes the NOMINAL vehicle (``offboard/vehicles``); the plant flies the
TRUTH one (``plant_sitl/vehicles``) with the case's perturbations.

``delay_s`` (``--delay-ms``) models the sample-to-actuation delay of a real link: the command
computed from the sample taken at t_k starts acting on the plant at t_k + delay, rounded to a
whole physics step (the plant holds the previous command until then); the sample itself is not
delayed, and the estimator is given the last command computed, as the offboard process does.
``latency_s`` (``--latency-ms``) turns on the offboard's Smith predictor (``offboard.predictor``,
as ``offboard --latency-ms``): the controller flies the state predicted that far ahead, rounded
to whole control periods, through the commands still on their way.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from offboard.control import LyapunovController
from offboard.control.controller import Limits
from offboard.controllers import uses_external_force
from offboard.missions import Mission, get_mission
from offboard.nominal_vehicle import PAPER_VEHICLE, NominalVehicle
from offboard.step import FlightStep
from offboard.telemetry import Telemetry
from plant_sitl.dynamics import PAPER_MIXER_BIAS_N, Perturbations, Quadrotor
from plant_sitl.sensors import SensorModel, SensorNoise
from plant_sitl.true_vehicle import VehicleModel, load_vehicle_model
from tools.metrics import TRANSIENT_S, FlightMetrics, flight_metrics
from tools.sim_estimators import (
    DEFAULT_ESTIMATOR,
    TRUTH_ESTIMATOR,
    TruthEstimator,
    build_estimator,
)

if TYPE_CHECKING:
    from estimators.common import Estimator

__all__ = [
    "DEFAULT_ESTIMATOR",
    "MAX_DELAY_S",
    "PAPER_SUITE",
    "SLUNG_ALTITUDE_OFFSET_M",
    "SLUNG_TAKEOFF_ALTITUDE_OFFSET_M",
    "SUITES",
    "TRUTH_ESTIMATOR",
    "Case",
    "CaseResult",
    "FlightLog",
    "format_table",
    "get_case",
    "metrics_of",
    "run_case",
    "simulate",
]

SLUNG_ALTITUDE_OFFSET_M = 0.5
"""Slung-load cases raise the figure-8 by 0.5 m and start hovering at its start point with the
load hanging at rest (``airborne_start``), as the paper's simulation has the pendulum attached
from the start (Sec. 5.1.1). The 0.5 m keeps 0.3 m between load and ground at the curve's
lowest point (altitude 1.30 m, cable 1 m), so the load never touches the ground, even during the
sag before the integrator has taken up its weight.

Why not take off from the ground with it: the 1 m cable lifts the load only when the climb
passes 1 m, 2.3 s before the figure-8 starts (``quad-sim --design-report``), so its weight (10 %
of the vehicle's) arrives as a step there and the slow position integral (Table 1: z pole at
-0.18 rad/s, a 5.5 s time constant) needs most of the lap to take it up. That is the paper's
experiment (Sec. 5.2.1, figure-8 raised 0.3 m), flown as
``slung50_takeoff``: reported, but not held to the paper's simulated figures."""

MAX_DELAY_S = 0.5
"""Largest ``delay_s`` and ``latency_s`` accepted (the offboard's ``--latency-ms`` limit)."""

SLUNG_TAKEOFF_ALTITUDE_OFFSET_M = 0.3
"""The paper's experiment raised the figure-8 by 0.3 m for its slung loads (Sec. 5.2.1)."""


EVENT_S = 20.0
"""When the gust and the thrust loss of the suite strike: mid-way through the figure-8."""


@dataclass(frozen=True)
class Case:
    """One named simulation case: plant perturbations, sensor noise on/off, mission changes.

    ``perturbations`` holds keyword arguments of ``plant_sitl.dynamics.Perturbations``.
    """

    name: str
    description: str
    perturbations: Mapping[str, object] = field(default_factory=dict)
    noise: bool = False
    altitude_offset_m: float = 0.0
    airborne_start: bool = False

    def plant_perturbations(self) -> Perturbations:
        return Perturbations(**self.perturbations)


PAPER_SUITE: tuple[Case, ...] = (
    Case("nominal", "truth = nominal vehicle, perfect sensors"),
    Case("noise", "sensor noise and biases of the vehicle file", noise=True),
    Case("inertia+30", "true inertia 1.3 J", {"inertia_scale": 1.3}),
    Case("inertia-30", "true inertia 0.7 J", {"inertia_scale": 0.7}),
    Case("slung21", "21 g load on a 1 m cable, hanging from the start (hover), figure-8 raised "
         "0.5 m", {"slung_load_kg": 0.021}, altitude_offset_m=SLUNG_ALTITUDE_OFFSET_M,
         airborne_start=True),
    Case("slung49", "49 g load on a 1 m cable, hanging from the start (hover), figure-8 raised "
         "0.5 m", {"slung_load_kg": 0.049}, altitude_offset_m=SLUNG_ALTITUDE_OFFSET_M,
         airborne_start=True),
    Case("slung50", "50 g load on a 1 m cable, hanging from the start (hover), figure-8 raised "
         "0.5 m", {"slung_load_kg": 0.050}, altitude_offset_m=SLUNG_ALTITUDE_OFFSET_M,
         airborne_start=True),
    Case("slung50_takeoff", "50 g load resting on the ground at take-off (the paper's "
         "experiment), figure-8 raised 0.3 m", {"slung_load_kg": 0.050},
         altitude_offset_m=SLUNG_TAKEOFF_ALTITUDE_OFFSET_M),
    Case("mixer_bias", "constant bias on the motor allocation (Eq. 64)",
         {"mixer_bias_n": PAPER_MIXER_BIAS_N}),
    Case("combined", "noise + inertia 1.3 J + mixer bias + 50 g load as slung50",
         {"inertia_scale": 1.3, "mixer_bias_n": PAPER_MIXER_BIAS_N, "slung_load_kg": 0.050},
         noise=True, altitude_offset_m=SLUNG_ALTITUDE_OFFSET_M, airborne_start=True),
    Case("drag", "rotor and body drag of the vehicle file", {"drag": True}),
    Case("wind", "a steady 3 m/s wind from the west (through the drag model)",
         {"wind_ned_m_s": (0.0, 3.0, 0.0)}),
    Case("gust", "a 3 m/s (1 - cos) gust from the west over 2 s at 20 s (drag model)",
         {"drag": True, "gust_ned_m_s": (0.0, 3.0, 0.0), "gust_start_s": EVENT_S,
          "gust_duration_s": 2.0}),
    Case("thrust_loss20", "every motor gives 20 % less thrust from 20 s on",
         {"thrust_loss": 0.2, "thrust_loss_start_s": EVENT_S}),
)  # fmt: skip
SUITES: dict[str, tuple[Case, ...]] = {"paper": PAPER_SUITE}


def get_case(name: str, suite: Sequence[Case] = PAPER_SUITE) -> Case:
    """The case called ``name``; ValueError listing the valid names otherwise."""
    for case in suite:
        if case.name == name:
            return case
    raise ValueError(f"unknown case {name!r}; valid: {', '.join(c.name for c in suite)}")


@dataclass(frozen=True)
class FlightLog:
    """Per control step k (time ``t_s[k]``): the TRUE state at t_k, the reference at t_k and the
    command computed at t_k and held until t_k+1. Arrays have N rows."""

    t_s: np.ndarray  # (N,)
    p_ned: np.ndarray  # (N, 3) true position
    v_ned: np.ndarray  # (N, 3) true NED velocity
    q: np.ndarray  # (N, 4) true attitude, scalar last
    w_body: np.ndarray  # (N, 3) true body rates
    p_ref_ned: np.ndarray  # (N, 3)
    v_ref_ned: np.ndarray  # (N, 3)
    yaw_ref_rad: np.ndarray  # (N,)
    q_d: np.ndarray  # (N, 4) controller's desired attitude (identity while inactive)
    thrust_n: np.ndarray  # (N,) command
    torque_nm: np.ndarray  # (N, 3) command
    motor_target_n: np.ndarray  # (N, 4) clipped motor set-points acting from t_k (with a
    #   delay, those of an earlier command)
    motor_saturated: np.ndarray  # (N,) any set-point at 0 or at T_i,max
    ctrl_saturated: np.ndarray  # (N,) the controller clipped something
    active: np.ndarray  # (N,) motors running
    load_p_ned: np.ndarray | None  # (N, 3) slung-load position, None without a load
    w_dot_body: np.ndarray | None = None  # (N, 3) true angular acceleration
    w_dot_est_body: np.ndarray | None = None  # (N, 3) w_dot given to the controller, NaN if none


@dataclass(frozen=True)
class CaseResult:
    """A flown case: its log, metrics and how long it took."""

    case: Case
    mission: Mission
    log: FlightLog
    metrics: FlightMetrics
    wall_s: float

    @property
    def speedup(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.mission.t_end_s / self.wall_s if self.wall_s > 0 else math.inf

    def to_dict(self) -> dict:
        out = {"name": self.case.name, "mission": self.mission.name}
        out.update(self.metrics.to_dict())
        out.update(sim_s=self.mission.t_end_s, wall_s=self.wall_s, speedup=self.speedup)
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in out.items()}  # fmt: skip


def simulate(
    mission: Mission,
    truth_vehicle: VehicleModel | None = None,
    nominal_vehicle: NominalVehicle | None = None,
    perturbations: Perturbations | None = None,
    noise: SensorNoise | None = None,
    seed: int = 0,
    rate_hz: float = 100.0,
    physics_hz: float = 1000.0,
    estimator: Estimator | str | None = None,
    controller: LyapunovController | None = None,
    delay_s: float = 0.0,
    latency_s: float = 0.0,
) -> FlightLog:
    """Fly ``mission`` from t = 0 to its end in one process and return the log.

    Each control step samples the sensors, builds an ``offboard.telemetry.Telemetry`` from the
    sample and flies it through ``offboard.step.FlightStep``, as the ``offboard`` process does
    (module docstring).

    Parameters
    ----------
    mission : Mission
        The reference (NED position in m, yaw in rad, vehicle time in s) and when the motors
        run; flown from t = 0 s to ``mission.t_end_s``.
    truth_vehicle : VehicleModel, optional
        The plant's TRUE vehicle (``plant_sitl/vehicles``); None: the paper's AR.Drone 2.0.
    nominal_vehicle : NominalVehicle, optional
        The vehicle the controller assumes (``offboard/vehicles``); None: the paper's.
    perturbations : Perturbations, optional
        Differences of the plant from its vehicle file (inertia and mass scales, mixer bias in
        N, slung load in kg, drag); None: none.
    noise : SensorNoise, optional
        Per-sample white-noise standard deviations and constant biases of the sensors (SI
        units, position and velocity NED, gyro and accelerometer body FRD); None: perfect
        sensors.
    seed : int
        Seed of the sensor noise; the same seed flies the same flight.
    rate_hz : float
        Control rate, Hz (> 0): one sample and one command per period.
    physics_hz : float
        The plant's RK4 integration rate, Hz (>= ``rate_hz``).
    estimator : Estimator or str, optional
        What gives the controller w (rad/s), w_dot (rad/s²) and v_dot (m/s²), body FRD (see
        ``estimators.common``): an Estimator, fed every sample and the last command computed;
        ``"truth"`` (or a ``tools.sim_estimators.TruthEstimator``) the plant's true values
        (diagnosis only); None the raw sensors (v_dot from the accelerometer, w_dot left to the
        controller's model).
    controller : LyapunovController, optional
        Replaces the default ``LyapunovController(nominal_vehicle, rate_hz=rate_hz)`` (other
        gains or limits); pass a fresh or reset one.
    delay_s : float
        Sample-to-actuation delay, s (0 to ``MAX_DELAY_S``): the command computed from the
        sample at t_k acts from t_k + ``delay_s``, rounded to a whole physics step (0: at once,
        the zero-order hold of the control period).
    latency_s : float
        The offboard's latency compensation, s (0 to ``MAX_DELAY_S``): the controller flies the
        state predicted that far ahead, rounded to whole control periods (0: off).

    Returns
    -------
    FlightLog
        One row per control step, from t = 0 s to the first step at or after the mission's
        end: the plant's TRUE state (NED position m, NED velocity m/s, scalar-last quaternion
        body FRD to NED, body rates rad/s), the reference, the command (thrust N along -z body,
        torque N·m body FRD) and what the controller was given.

    Raises
    ------
    ValueError
        For a rate, delay or latency out of range, or ``physics_hz`` below ``rate_hz``.
    """
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
    for label, value in (("delay_s", delay_s), ("latency_s", latency_s)):
        if not (math.isfinite(value) and 0.0 <= value <= MAX_DELAY_S):
            raise ValueError(f"{label} must be between 0 and {MAX_DELAY_S} s, got {value}")
    if not physics_hz >= rate_hz:
        raise ValueError(
            f"physics_hz ({physics_hz}) must be at least the control rate rate_hz ({rate_hz}): "
            "the plant integrates at least one step per control period"
        )
    if isinstance(estimator, str):
        if estimator != TRUTH_ESTIMATOR:
            raise ValueError(
                f"estimator {estimator!r}: simulate takes an Estimator, {TRUTH_ESTIMATOR!r} or "
                "None (run_case and tools.sim_estimators.build_estimator build one by name)"
            )
        estimator = TruthEstimator()
    truth_feed = estimator if isinstance(estimator, TruthEstimator) else None
    truth_vehicle = truth_vehicle or load_vehicle_model()
    if mission.airborne_start:
        start = mission.reference(0.0)
        quad = Quadrotor(truth_vehicle, perturbations or Perturbations(), physics_hz,
                         p0_ned=start.p, yaw0_rad=start.yaw)  # fmt: skip
    else:
        quad = Quadrotor(truth_vehicle, perturbations or Perturbations(), physics_hz)
    sensors = SensorModel(noise or SensorNoise.none(), seed)
    ctrl = controller or LyapunovController(nominal_vehicle, rate_hz=rate_hz)
    dt = 1.0 / rate_hz
    n = math.ceil(mission.t_end_s * rate_hz - 1e-9) + 1  # last sample at or after t_end_s
    t_log = np.empty(n)
    p, v, w = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    q, q_d = np.empty((n, 4)), np.empty((n, 4))
    p_ref, v_ref, yaw_ref = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    thrust, torque = np.zeros(n), np.zeros((n, 3))
    motors = np.zeros((n, 4))
    ctrl_sat, active = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    has_load = quad.perturbations.slung_load_kg > 0.0
    load = np.empty((n, 3)) if has_load else None
    w_dot_true, w_dot_est = np.empty((n, 3)), np.full((n, 3), np.nan)
    identity_q = np.array([0.0, 0.0, 0.0, 1.0])
    delay_steps = round(delay_s * physics_hz)
    steps_per_period = physics_hz / rate_hz
    on_the_way: deque[tuple[int, float, np.ndarray]] = deque()  # (acting step, thrust, torque)
    step_now = 0  # the plant's step while delayed (whole steps since t = 0)
    # the offboard's flight step; the prediction integrates the controller's own vehicle (a
    # stand-in controller without one flies without prediction only)
    step = FlightStep(ctrl, getattr(ctrl, "vehicle", None), rate_hz, estimator, latency_s)
    for k in range(n):
        tr = quad.truth()
        sample = sensors.sample(tr)
        t = tr.t_s
        if mission.active(t):
            tel = Telemetry(round(t * 1e6), t, sample.p_ned, sample.v_ned, sample.q,
                            sample.gyro_rad_s, sample.accel_m_s2)  # fmt: skip
            if truth_feed is not None:
                truth_feed.observe(tr)
            out = step.fly(t, tel, mission)
            ref, cmd = out.reference, out.command
            if out.state.w_dot_body is not None:
                w_dot_est[k] = out.state.w_dot_body
            ctrl_sat[k] = cmd.saturated
            active[k] = True
            q_d[k] = ctrl.diagnostics().q_d
        else:
            ref, cmd = mission.reference(t), step.idle()
            q_d[k] = identity_q
        cmd_thrust, cmd_torque = cmd.thrust_n, cmd.torque_nm
        if delay_steps == 0:
            quad.set_command(cmd_thrust, cmd_torque)
        else:
            on_the_way.append((round(k * steps_per_period) + delay_steps, cmd_thrust, cmd_torque))
        t_log[k] = t
        p[k], v[k], q[k], w[k] = tr.p_ned, tr.v_ned, tr.q, tr.w_body
        p_ref[k], v_ref[k], yaw_ref[k] = ref.p, ref.v, ref.yaw
        thrust[k], torque[k] = cmd_thrust, cmd_torque
        motors[k] = quad.motor_targets_n
        if load is not None:
            load[k] = tr.load_p_ned
        w_dot_true[k] = tr.w_dot_body
        if k == n - 1:
            break
        if delay_steps == 0:
            quad.advance(dt)
            continue
        step_next = round((k + 1) * steps_per_period)
        while on_the_way and on_the_way[0][0] <= step_next:
            acting, thrust_n, torque_nm = on_the_way.popleft()
            quad.advance((acting - step_now) / physics_hz)
            step_now = acting
            quad.set_command(thrust_n, torque_nm)
        quad.advance((step_next - step_now) / physics_hz)
        step_now = step_next
    t_max = truth_vehicle.motor_thrust_max_n
    motor_sat = np.any((motors <= 0.0) | (motors >= t_max), axis=1)
    return FlightLog(t_log, p, v, q, w, p_ref, v_ref, yaw_ref, q_d, thrust, torque, motors,
                     motor_sat, ctrl_sat, active, load, w_dot_true, w_dot_est)  # fmt: skip


def metrics_of(log: FlightLog, mission: Mission, transient_s: float = TRANSIENT_S) -> FlightMetrics:
    """``tools.metrics.flight_metrics`` applied to a log."""
    return flight_metrics(
        log.t_s, log.p_ned, log.p_ref_ned, log.q, log.q_d, log.thrust_n, log.torque_nm,
        log.active, log.motor_saturated, log.ctrl_saturated, mission.t_track_s, transient_s,
    )  # fmt: skip


def run_case(
    case: Case,
    mission_name: str = "paper",
    t_end_s: float | None = None,
    truth_vehicle: VehicleModel | None = None,
    nominal_vehicle: NominalVehicle | None = None,
    seed: int = 0,
    rate_hz: float = 100.0,
    physics_hz: float = 1000.0,
    estimator: Estimator | str | None = DEFAULT_ESTIMATOR,
    delay_s: float = 0.0,
    latency_s: float = 0.0,
    limits: Limits | None = None,
    controller=None,
) -> CaseResult:
    """Fly one case of a suite and score it against the plant's true state.

    Parameters
    ----------
    case : Case
        The case (plant perturbations, sensor noise on or off, mission changes), e.g.
        ``get_case("nominal")``.
    mission_name : str
        A mission of ``offboard.missions.MISSIONS`` (``paper``, ``hover``, ``figure8``).
    t_end_s : float, optional
        End of the flight, s of simulated time; None: the mission's (35.3 s for ``paper``).
    truth_vehicle : VehicleModel, optional
        The plant's TRUE vehicle; None: the paper's AR.Drone 2.0 (``plant_sitl/vehicles``).
        Its ``[sensors]`` table gives the noise of noisy cases and the estimators' tuning.
    nominal_vehicle : NominalVehicle, optional
        The vehicle the controller and the estimator assume; None: the paper's.
    seed : int
        Seed of the sensor noise.
    rate_hz : float
        Control (and IMU) rate, Hz.
    physics_hz : float
        The plant's integration rate, Hz.
    estimator : Estimator or str, optional
        A name of ``tools.sim_estimators.SIM_ESTIMATORS`` (``ekf``, the default, ``px4``,
        ``fd``, ``truth``: a fresh one is built for the flight, with the external-force filter
        only if the controller uses it), an Estimator, or None for the raw sensors (v_dot from
        the accelerometer, w_dot from the controller's model).
    delay_s, latency_s : float
        Sample-to-actuation delay and latency compensation, s, as in :func:`simulate`.
    limits : Limits, optional
        Replaces the controller's default ``Limits`` (e.g. ``eta_gate_m_s``, m/s).
    controller : optional
        Another controller with ``LyapunovController``'s ``update`` and ``diagnostics`` (a
        baseline of ``offboard.baselines``); None: the paper's.

    Returns
    -------
    CaseResult
        The case, the mission flown, the log (:func:`simulate`), the metrics
        (``tools.metrics.FlightMetrics``: errors in m against the TRUE position, in the scoring
        window from ``TRANSIENT_S`` s after the figure-8's start) and the wall time, s.
    """
    truth_vehicle = truth_vehicle or load_vehicle_model()
    if controller is None and limits is not None:
        controller = LyapunovController(nominal_vehicle, rate_hz=rate_hz, limits=limits)
    if isinstance(estimator, str):
        estimator = build_estimator(estimator, truth_vehicle, nominal_vehicle or PAPER_VEHICLE,
                                    rate_hz, uses_external_force(controller))  # fmt: skip
    params: dict[str, float | bool] = {"altitude_offset_m": case.altitude_offset_m}
    if case.airborne_start:
        params["airborne_start"] = True
    if t_end_s is not None:
        params["t_end_s"] = t_end_s
    mission = get_mission(mission_name, **params)
    noise = SensorNoise.from_vehicle(truth_vehicle) if case.noise else SensorNoise.none()
    t0 = time.perf_counter()
    log = simulate(mission, truth_vehicle, nominal_vehicle, case.plant_perturbations(), noise,
                   seed, rate_hz, physics_hz, estimator, controller, delay_s,
                   latency_s)  # fmt: skip
    wall = time.perf_counter() - t0
    return CaseResult(case, mission, log, metrics_of(log, mission), wall)


def _settle_text(r: CaseResult) -> str:
    return "never" if r.metrics.settle_s is None else f"{r.metrics.settle_s:.2f}"


def _torque_text(r: CaseResult) -> str:
    m = r.metrics
    return "/".join(f"{1e3 * x:.1f}" for x in (m.peak_torque_x_nm, m.peak_torque_y_nm,
                                                m.peak_torque_z_nm))  # fmt: skip


_TABLE_COLUMNS = (
    ("rmse_mm", lambda r: f"{1e3 * r.metrics.rmse_m:.2f}"),
    ("max_mm", lambda r: f"{1e3 * r.metrics.max_err_m:.2f}"),
    ("settle_s", _settle_text),
    ("steady_mm", lambda r: f"{1e3 * r.metrics.steady_err_m:.2f}"),
    ("att_deg", lambda r: f"{r.metrics.att_err_rmse_deg:.3f}"),
    ("T_max_N", lambda r: f"{r.metrics.peak_thrust_n:.2f}"),
    ("tau_max_mNm", _torque_text),
    ("motor_sat_s", lambda r: f"{r.metrics.motor_sat_s:.2f}"),
    ("x_realtime", lambda r: f"{r.speedup:.1f}"),
)
_CELL_WIDTHS = (8, 8, 8, 9, 7, 7, 17, 11, 10)
_NAME_WIDTH = max(len(c.name) for c in PAPER_SUITE)


def format_table(results: Sequence[CaseResult], header: bool = True) -> str:
    """The metrics table, one row per case (fixed widths, so rows can be printed one by one)."""
    lines = []
    if header:
        cells = (f"{h:>{w}}" for (h, _), w in zip(_TABLE_COLUMNS, _CELL_WIDTHS, strict=True))
        lines.append(" ".join([f"{'case':<{_NAME_WIDTH}}", *cells]))
    for r in results:
        cells = (f"{fn(r):>{w}}" for (_, fn), w in zip(_TABLE_COLUMNS, _CELL_WIDTHS, strict=True))
        lines.append(" ".join([f"{r.case.name:<{_NAME_WIDTH}}", *cells]))
    return "\n".join(lines)
