"""Flight metrics: pure functions on logged arrays, measured against the plant's TRUE state.

Definitions (every time in s of simulated time, every error the Euclidean norm of
``p_true - p_d`` in m unless named per axis):

- scoring window: from ``t_track_s + transient_s`` to the end of the flight; ``transient_s``
  defaults to 3 s, the transient the paper claims ("convergence to the path occurs within 3 s").
- ``rmse_m``, ``rmse_x_m``/``_y_m``/``_z_m``, ``max_err_m``: RMS / max position error in the window.
- ``max_err_track_m``: max error from ``t_track_s`` on (the transient included).
- ``settle_s``: time after ``t_track_s`` from which the error stays within ``settle_tol_m``
  (10 cm) until the end; None when it is outside at the last sample.
- ``steady_err_m``: mean error over the last ``steady_window_s`` (5 s) of the flight.
- ``att_err_rmse_deg``: RMS, over the window while the motors run, of the angle between the
  true attitude and the controller's desired attitude q_d (2 acos |q_d* ⊗ q|_w).
- ``max_tilt_deg``: largest angle between body z and NED z while the motors run.
- ``peak_thrust_n``, ``peak_torque_{x,y,z}_nm``: largest commanded thrust and |torque| per axis
  while the motors run (take-off included).
- ``motor_sat_s``: time with at least one motor set-point at 0 or at its maximum while the
  motors run; ``ctrl_sat_s``: time the controller reported one of its own limits active.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

TRANSIENT_S = 3.0
SETTLE_TOL_M = 0.10
STEADY_WINDOW_S = 5.0


def position_error_m(p_ned: np.ndarray, p_ref_ned: np.ndarray) -> np.ndarray:
    """Per-sample Euclidean position error (m) of (N, 3) arrays."""
    return np.linalg.norm(np.asarray(p_ned) - np.asarray(p_ref_ned), axis=1)


def rms(x: np.ndarray) -> float:
    """Root mean square of a 1-D array (NaN when empty)."""
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def settle_time_s(t_s: np.ndarray, err_m: np.ndarray, t0_s: float, tol_m: float) -> float | None:
    """Time after ``t0_s`` from which ``err_m`` stays ≤ ``tol_m`` to the end; None if it never
    does (the last sample is outside), 0 if it is inside from ``t0_s`` on."""
    t_s, err_m = np.asarray(t_s), np.asarray(err_m)
    sel = t_s >= t0_s
    t, e = t_s[sel], err_m[sel]
    if t.size == 0:
        raise ValueError(f"no samples after t0_s={t0_s}: the flight ends before tracking starts")
    outside = np.flatnonzero(e > tol_m)
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == t.size - 1:
        return None
    return float(t[last + 1] - t0_s)


def duration_s(t_s: np.ndarray, flags: np.ndarray) -> float:
    """Total time (s) during which ``flags`` is true, each sample counting until the next."""
    t_s = np.asarray(t_s, dtype=float)
    if t_s.size < 2:
        return 0.0
    dt = np.diff(t_s)
    return float(np.sum(dt[np.asarray(flags, dtype=bool)[:-1]]))


def attitude_error_rad(q: np.ndarray, q_d: np.ndarray) -> np.ndarray:
    """Rotation angle between (N, 4) scalar-last unit quaternions, 2 acos |<q_d, q>|."""
    dot = np.abs(np.sum(np.asarray(q) * np.asarray(q_d), axis=1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def tilt_rad(q: np.ndarray) -> np.ndarray:
    """Angle between body z and NED z, from R(q)[2, 2] = 1 - 2 (qx² + qy²)."""
    q = np.asarray(q)
    r33 = 1.0 - 2.0 * (q[:, 0] ** 2 + q[:, 1] ** 2)
    return np.arccos(np.clip(r33, -1.0, 1.0))


@dataclass(frozen=True)
class FlightMetrics:
    """One row of the metrics table (see the module docstring for every definition)."""

    rmse_m: float
    rmse_x_m: float
    rmse_y_m: float
    rmse_z_m: float
    max_err_m: float
    max_err_track_m: float
    settle_s: float | None
    steady_err_m: float
    att_err_rmse_deg: float
    max_tilt_deg: float
    peak_thrust_n: float
    peak_torque_x_nm: float
    peak_torque_y_nm: float
    peak_torque_z_nm: float
    motor_sat_s: float
    ctrl_sat_s: float

    def to_dict(self) -> dict[str, float | None]:
        return asdict(self)


def flight_metrics(
    t_s: np.ndarray,
    p_ned: np.ndarray,
    p_ref_ned: np.ndarray,
    q: np.ndarray,
    q_d: np.ndarray,
    thrust_n: np.ndarray,
    torque_nm: np.ndarray,
    active: np.ndarray,
    motor_saturated: np.ndarray,
    ctrl_saturated: np.ndarray,
    t_track_s: float,
    transient_s: float = TRANSIENT_S,
    settle_tol_m: float = SETTLE_TOL_M,
    steady_window_s: float = STEADY_WINDOW_S,
) -> FlightMetrics:
    """All metrics of one flight from its logged arrays (N samples; see module docstring)."""
    t_s = np.asarray(t_s, dtype=float)
    if t_s.ndim != 1 or t_s.size < 2:
        raise ValueError("need a flight log of at least 2 samples")
    active = np.asarray(active, dtype=bool)
    diff = np.asarray(p_ned) - np.asarray(p_ref_ned)
    err = np.linalg.norm(diff, axis=1)
    window = t_s >= t_track_s + transient_s
    if not np.any(window):
        raise ValueError(
            f"the flight ends at {t_s[-1]:.2f} s, before the scoring window starts at "
            f"{t_track_s + transient_s:.2f} s (t_track + transient): fly longer"
        )
    track = t_s >= t_track_s
    steady = t_s >= t_s[-1] - steady_window_s
    flying = window & active
    att = np.degrees(attitude_error_rad(q[flying], q_d[flying]))
    tilt = np.degrees(tilt_rad(q[active])) if np.any(active) else np.zeros(1)
    thrust = np.asarray(thrust_n)[active] if np.any(active) else np.zeros(1)
    torque = np.abs(np.asarray(torque_nm)[active]) if np.any(active) else np.zeros((1, 3))
    return FlightMetrics(
        rmse_m=rms(err[window]),
        rmse_x_m=rms(diff[window, 0]),
        rmse_y_m=rms(diff[window, 1]),
        rmse_z_m=rms(diff[window, 2]),
        max_err_m=float(np.max(err[window])),
        max_err_track_m=float(np.max(err[track])),
        settle_s=settle_time_s(t_s, err, t_track_s, settle_tol_m),
        steady_err_m=float(np.mean(err[steady])),
        att_err_rmse_deg=rms(att),
        max_tilt_deg=float(np.max(tilt)),
        peak_thrust_n=float(np.max(thrust)),
        peak_torque_x_nm=float(np.max(torque[:, 0])),
        peak_torque_y_nm=float(np.max(torque[:, 1])),
        peak_torque_z_nm=float(np.max(torque[:, 2])),
        motor_sat_s=duration_s(t_s, np.asarray(motor_saturated, dtype=bool) & active),
        ctrl_sat_s=duration_s(t_s, np.asarray(ctrl_saturated, dtype=bool) & active),
    )
