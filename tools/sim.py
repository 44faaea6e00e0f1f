"""``quad-sim``: fly a mission in one process (plant + sensors + the paper's controller).

The loop runs at the control rate with a zero-order hold between control steps: read the
truth, sample the sensors, build the controller's State from the sample (velocity rotated to
body, v_dot from the accelerometer), compute the command, hold it while the plant integrates
one control period. Everything is logged against the plant's TRUE state (``tools.metrics``).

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

import argparse
import json
import math
import os
import sys
import time
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from estimators.kinematics import v_body_from_ned, v_dot_body_from_imu
from offboard.control import LyapunovController, State
from offboard.control.controller import Limits
from offboard.missions import MISSIONS, Mission, get_mission
from offboard.nominal_vehicle import PAPER_VEHICLE, NominalVehicle, load_vehicle
from offboard.predictor import predict_state
from plant_sitl.dynamics import PAPER_MIXER_BIAS_N, Perturbations, Quadrotor
from plant_sitl.sensors import SensorModel, SensorNoise
from plant_sitl.true_vehicle import VehicleModel, load_vehicle_model
from tools.metrics import TRANSIENT_S, FlightMetrics, flight_metrics

if TYPE_CHECKING:
    from estimators.common import Estimator

DEFAULT_ESTIMATOR = "ekf"
"""The estimator ``quad-sim`` and ``run_case`` put in the loop unless told otherwise."""

TRUTH_ESTIMATOR = "truth"
"""``estimator`` value that feeds the controller the plant's true w, w_dot and v_dot."""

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
    """Fly ``mission`` from t = 0 to its end and return the log.

    ``noise`` None means perfect sensors. With ``estimator`` (see ``estimators.common``) the
    State carries its w, w_dot and v_dot estimates; ``"truth"`` gives the controller the plant's
    true values instead (diagnosis only); None takes v_dot from the accelerometer and leaves
    w_dot to the controller's model. ``controller`` replaces the default
    ``LyapunovController(nominal_vehicle, rate_hz=rate_hz)`` (other gains or limits); pass a
    fresh or reset one.

    ``delay_s``: the command computed from the sample at t_k acts from t_k + delay_s, rounded
    to a whole physics step (0: at once, the zero-order hold of the control period).
    ``latency_s``: the offboard's latency compensation, predicting that far ahead (rounded to
    whole control periods; 0: off). See the module's docstring.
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
    zero3 = np.zeros(3)
    cmd_thrust, cmd_torque = 0.0, zero3
    delay_steps = round(delay_s * physics_hz)
    steps_per_period = physics_hz / rate_hz
    on_the_way: deque[tuple[int, float, np.ndarray]] = deque()  # (acting step, thrust, torque)
    step_now = 0  # the plant's step while delayed (whole steps since t = 0)
    n_ahead = round(latency_s * rate_hz)
    nominal = ctrl.vehicle if n_ahead else None
    zero_cmd = (0.0, (0.0, 0.0, 0.0))
    in_flight = deque([zero_cmd] * (n_ahead + 1), maxlen=n_ahead + 1) if n_ahead else None
    for k in range(n):
        tr = quad.truth()
        sample = sensors.sample(tr)
        t = tr.t_s
        ref = mission.reference(t)
        if mission.active(t):
            q_m, gyro = sample.q, sample.gyro_rad_s
            v_b = v_body_from_ned(q_m, sample.v_ned)
            if estimator is None:
                v_dot, w_dot = v_dot_body_from_imu(sample.accel_m_s2, gyro, v_b, q_m), None
            elif estimator == TRUTH_ESTIMATOR:
                gyro, v_dot, w_dot = tr.w_body, tr.v_dot_body, tr.w_dot_body
            else:
                est = estimator.update(t, gyro, sample.accel_m_s2, q_m, v_b, cmd_torque,
                                       cmd_thrust)  # fmt: skip
                gyro, v_dot, w_dot = est.w_body, est.v_dot_body, est.w_dot_body
            if w_dot is not None:
                w_dot_est[k] = w_dot
            if in_flight is None:
                cmd = ctrl.update(t, State(sample.p_ned, v_b, q_m, gyro, v_dot, w_dot), ref)
            else:
                cmd = _update_ahead(ctrl, mission, in_flight, dt, nominal, t, sample.p_ned,
                                    sample.v_ned, q_m, gyro)  # fmt: skip
            cmd_thrust, cmd_torque = cmd.thrust_n, cmd.torque_nm
            ctrl_sat[k] = cmd.saturated
            active[k] = True
            q_d[k] = ctrl.diagnostics().q_d
        else:
            cmd_thrust, cmd_torque = 0.0, zero3
            q_d[k] = identity_q
        if in_flight is not None:
            in_flight.append((float(cmd_thrust), tuple(float(x) for x in cmd_torque)))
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


def _update_ahead(ctrl, mission, in_flight, period_s, vehicle, t, p_ned, v_ned, q, w_body):
    """The offboard's latency compensation (``OffboardRunner._update_ahead``): control the state
    predicted where the commands on their way will have taken the vehicle when this one acts,
    for the reference of that time. ``in_flight`` holds the last commands sent, oldest first:
    the oldest acts now, the others are on their way."""
    applied, *commands = in_flight
    p, v, q_a, w = predict_state(
        (tuple(p_ned.tolist()), tuple(v_ned.tolist()), tuple(q.tolist()), tuple(w_body.tolist())),
        commands, period_s, vehicle, applied,
    )  # fmt: skip
    t_ahead = t + len(commands) * period_s
    ahead = State(p, v_body_from_ned(np.array(q_a), np.array(v)), q_a, w)
    return ctrl.update(t_ahead, ahead, mission.reference(t_ahead))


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
) -> CaseResult:
    """Fly one case of a suite and score it. ``estimator``: a name (``ekf``, the default, ``px4``,
    ``fd``, ``truth``; a fresh one is built for the flight), an Estimator, or None for the raw
    sensors (v_dot from the accelerometer, w_dot from the controller's model). ``delay_s`` and
    ``latency_s`` as in ``simulate``; ``limits`` replaces the controller's default Limits."""
    truth_vehicle = truth_vehicle or load_vehicle_model()
    if isinstance(estimator, str):
        from tools.estimator_report import build_estimator

        estimator = build_estimator(estimator, truth_vehicle, nominal_vehicle or PAPER_VEHICLE,
                                    rate_hz)  # fmt: skip
    params: dict[str, float | bool] = {"altitude_offset_m": case.altitude_offset_m}
    if case.airborne_start:
        params["airborne_start"] = True
    if t_end_s is not None:
        params["t_end_s"] = t_end_s
    mission = get_mission(mission_name, **params)
    noise = SensorNoise.from_vehicle(truth_vehicle) if case.noise else SensorNoise.none()
    controller = None
    if limits is not None:
        controller = LyapunovController(nominal_vehicle, rate_hz=rate_hz, limits=limits)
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


def _slowest_poles(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> tuple[float, float, float]:
    """Per axis (x, y, z) of a loop of three decoupled 3-state axes, its slowest closed-loop
    pole's real part (rad/s)."""
    poles = []
    for i in range(3):
        idx = [i, 3 + i, 6 + i]
        a_cl = A[np.ix_(idx, idx)] - np.outer(B[idx, i], K[i, idx])
        poles.append(float(np.linalg.eigvals(a_cl).real.max()))
    return poles[0], poles[1], poles[2]


def _bisect(holds, lo: float, hi: float, steps: int = 20) -> float:
    """The boundary in [lo, hi] where ``holds`` changes (geometric bisection; lo and hi on
    either side)."""
    want_lo = holds(lo)
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        if holds(mid) == want_lo:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


def design_report(truth: VehicleModel | None = None, nominal: NominalVehicle | None = None) -> str:
    """The figures of the controller's design that no flight measures: the LQR loops' slowest
    poles (Table 1 gains), Eq. 60's verdict and where it would hold, the vehicle's motor margins
    and the paper mission's reference at the figure-8's start."""
    from dataclasses import replace

    from offboard.control.gains import PAPER_GAINS, attitude_system, lqr_gains, position_system
    from offboard.control.stability import stability_conditions

    truth = truth or load_vehicle_model()
    nominal = nominal or PAPER_VEHICLE
    g = lqr_gains()
    pos = _slowest_poles(*position_system(), np.hstack([g.K_p, g.K_v, g.K_eta]))
    att = _slowest_poles(*attitude_system(), np.hstack([g.K_xq, g.K_xw, g.K_eqi]))
    lines = ["controller design (Table 1 gains, DESIGN.md item 4)"]
    for name, poles in (("position", pos), ("attitude", att)):
        text = ", ".join(
            f"{a} {p:.3f} rad/s ({-1.0 / p:.1f} s)" for a, p in zip("xyz", poles, strict=True)
        )
        lines.append(f"  {name} loop, slowest pole per axis: {text}")
    lines.append(f"  {stability_conditions().verdict()}")
    r_p_max = _bisect(lambda r: stability_conditions(replace(PAPER_GAINS, R_p=r)).holds,
                      1e-3, PAPER_GAINS.R_p)  # fmt: skip

    def with_q_q(q: float) -> bool:
        q_q = tuple(max(q, x) for x in PAPER_GAINS.Q_q)
        return stability_conditions(replace(PAPER_GAINS, Q_q=q_q)).holds

    q_q_min = _bisect(with_q_q, min(PAPER_GAINS.Q_q), 1e12)
    lines.append(f"  Eq. 60 holds with the rest of Table 1 for R_p <= {r_p_max:.3g} "
                 f"(Table 1: {PAPER_GAINS.R_p:g}) or min(Q_q) >= {q_q_min:.3g} "
                 f"(Table 1: {min(PAPER_GAINS.Q_q):.3g})")  # fmt: skip
    hover = nominal.mass_kg * 9.81 / 4.0
    bias = ", ".join(f"{100.0 * b / hover:.1f} %" for b in PAPER_MIXER_BIAS_N)
    lines.append(f"vehicle: hover thrust per motor {hover:.3f} N; motor limit "
                 f"{nominal.motor_thrust_max_n:g} N = {nominal.motor_thrust_max_n / hover:.2f} "
                 f"times it; PAPER_MIXER_BIAS_N {PAPER_MIXER_BIAS_N} N = {bias} of it")  # fmt: skip
    paper = get_mission("paper")
    start = paper.reference(paper.t_track_s)
    lines.append(f"paper mission: figure-8 from {paper.t_track_s:g} s at "
                 f"{np.round(start.p, 3).tolist()} m, reference speed stepping from 0 to "
                 f"{np.linalg.norm(start.v):.3f} m/s there; ends at "
                 f"{paper.t_end_s:.2f} s")  # fmt: skip
    takeoff = get_mission("paper", altitude_offset_m=SLUNG_TAKEOFF_ALTITUDE_OFFSET_M)
    cable = truth.slung_load.cable_length_m
    t = np.arange(0.0, takeoff.t_track_s, 0.001)
    alt = np.array([-takeoff.reference(x).p[2] for x in t])
    t_lift = float(t[np.argmax(alt >= cable)])
    lines.append(f"slung50_takeoff: the reference climb reaches the cable's length ({cable:g} m) "
                 f"at {t_lift:.2f} s, {takeoff.t_track_s - t_lift:.2f} s before the "
                 "figure-8")  # fmt: skip
    return "\n".join(lines)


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
    from tools.estimator_report import SIM_ESTIMATORS

    ap.add_argument(
        "--estimator",
        choices=SIM_ESTIMATORS,
        default=DEFAULT_ESTIMATOR,
        help="what gives the controller w, w_dot and v_dot: ekf (default), px4 (PX4-style "
        "filtered gyro derivative), fd (finite difference), truth (the plant's, diagnosis only)",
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
    from tools.estimator_report import build_estimator

    limits = None
    if args.eta_gate != Limits().eta_gate_m_s:
        limits = Limits(eta_gate_m_s=args.eta_gate)
    if args.estimator_report and args.estimator == TRUTH_ESTIMATOR:
        ap.error("--estimator-report needs a real estimator in the loop, not truth")
    if args.estimator_report and (args.delay_s or args.latency_s or limits is not None):
        ap.error("--estimator-report flies without --delay-ms, --latency-ms and --eta-gate")
    results = []
    for case in cases:
        try:
            estimator = build_estimator(args.estimator, truth, nominal, args.rate_hz)
            result = run_case(case, args.mission, args.duration, truth, nominal, args.seed,
                              args.rate_hz, args.physics_hz, estimator, args.delay_s,
                              args.latency_s, limits)  # fmt: skip
        except ValueError as exc:
            ap.error(f"case {case.name}: {exc}")
        results.append(result)
        print(format_table([result], header=len(results) == 1), flush=True)
    if args.json:
        doc = {
            "settings": {"mission": args.mission, "rate_hz": args.rate_hz,
                         "physics_hz": args.physics_hz, "seed": args.seed,
                         "transient_s": TRANSIENT_S, "estimator": args.estimator,
                         "delay_s": args.delay_s, "latency_s": args.latency_s,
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
        from tools.estimator_report import estimator_report, format_report, plot_report

        report = estimator_report(args.estimator, cases[0].name, args.duration, truth, nominal,
                                  args.seed, args.rate_hz, mission_name=args.mission)  # fmt: skip
        print(format_report(report))
        if not args.no_plots:
            print(f"wrote {plot_report(report, args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
