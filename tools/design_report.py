"""``quad-sim --design-report``: the figures of the controller's design that no flight measures
(LQR poles, Eq. 60's verdict, motor margins, the paper mission's reference)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from offboard.control.gains import PAPER_GAINS, attitude_system, lqr_gains, position_system
from offboard.control.stability import stability_conditions
from offboard.missions import get_mission
from offboard.nominal_vehicle import PAPER_VEHICLE, NominalVehicle
from plant_sitl.dynamics import PAPER_MIXER_BIAS_N
from plant_sitl.true_vehicle import VehicleModel, load_vehicle_model
from tools.simulation import SLUNG_TAKEOFF_ALTITUDE_OFFSET_M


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
    truth = truth or load_vehicle_model()
    nominal = nominal or PAPER_VEHICLE
    g = lqr_gains()
    pos = _slowest_poles(*position_system(), np.hstack([g.K_p, g.K_v, g.K_eta]))
    att = _slowest_poles(*attitude_system(), np.hstack([g.K_xq, g.K_xw, g.K_eqi]))
    lines = ["controller design (Table 1 gains, conventions note 4)"]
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
