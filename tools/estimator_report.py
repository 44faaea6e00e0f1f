"""The angular-acceleration report of ``quad-sim --estimator-report``.

The report flies the paper's noisy case once with one estimator in the loop and runs every
other estimator as a shadow on exactly the same samples and commands, then scores each one's
angular acceleration against the plant's truth: RMSE per axis and lag (the delay that maximises
the cross-correlation with the truth).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from estimators.common import Estimate, Estimator, EstimatorCounters
from estimators.registry import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES, make_estimator
from offboard.nominal_vehicle import NominalVehicle
from plant_sitl.true_vehicle import VehicleModel
from tools.sim_estimators import estimator_setup
from tools.simulation import PAPER_SUITE, get_case, run_case

REPORT_CASE = "noise"
"""The paper's noisy flight (suite case name)."""

MAX_LAG_S = 0.1
"""Cross-correlation lags searched, ± this (s)."""


class ShadowRecorder:
    """Estimator that flies ``primary`` and feeds the same inputs to ``shadows``, recording the
    angular-acceleration estimate of each at every sample."""

    def __init__(self, primary: str, estimators: dict[str, Estimator]) -> None:
        if primary not in estimators:
            raise ValueError(f"primary estimator {primary!r} is not among {list(estimators)}")
        self.primary = primary
        self.estimators = estimators
        self.t_s: list[float] = []
        self.w_dot: dict[str, list[np.ndarray]] = {name: [] for name in estimators}

    @property
    def counters(self) -> EstimatorCounters:
        return self.estimators[self.primary].counters

    def update(
        self,
        t_s: float,
        gyro_rad_s: np.ndarray,
        accel_m_s2: np.ndarray,
        q: np.ndarray,
        v_body: np.ndarray,
        torque_nm: np.ndarray,
        thrust_n: float,
    ) -> Estimate:
        self.t_s.append(float(t_s))
        out = {
            name: est.update(t_s, gyro_rad_s, accel_m_s2, q, v_body, torque_nm, thrust_n)
            for name, est in self.estimators.items()
        }
        for name, e in out.items():
            self.w_dot[name].append(e.w_dot_body)
        return out[self.primary]


@dataclass(frozen=True)
class AccelerationScore:
    """One estimator's angular-acceleration error against truth: RMSE per axis (rad/s²) and
    lag per axis (s, positive when the estimate is late), with its counters."""

    name: str
    rmse_rad_s2: np.ndarray
    lag_s: np.ndarray
    counters: EstimatorCounters

    @property
    def rmse_norm_rad_s2(self) -> float:
        """RMSE of the error vector's norm."""
        return float(np.sqrt(np.sum(self.rmse_rad_s2**2)))


def lag_of(estimate: np.ndarray, truth: np.ndarray, dt_s: float, max_lag_s: float) -> float:
    """Delay (s) of ``estimate`` behind ``truth`` (1-D, same uniform sampling ``dt_s``) that
    maximises their cross-correlation within ``± max_lag_s``, refined between samples by a
    parabola through the peak. The correlation is circular over the Hann-tapered record, so a
    signal compared with itself peaks exactly at zero."""
    n = len(estimate)
    m = max(1, round(max_lag_s / dt_s))
    if n <= 4 * m:
        raise ValueError(f"need more than {4 * m} samples to measure a lag, got {n}")
    taper = np.hanning(n)
    x = (estimate - estimate.mean()) * taper
    y = (truth - truth.mean()) * taper
    size = 2 * n
    corr_all = np.fft.irfft(np.fft.rfft(x, size) * np.conj(np.fft.rfft(y, size)), size)
    lags = np.arange(-m, m + 1)
    corr = corr_all[lags % size]
    i = int(np.argmax(corr))
    frac = 0.0
    if 0 < i < len(lags) - 1:
        a, b, c = corr[i - 1], corr[i], corr[i + 1]
        curv = a - 2.0 * b + c
        if curv < 0.0:
            frac = 0.5 * (a - c) / curv
    return float((lags[i] + frac) * dt_s)


def score(
    name: str,
    t_s: np.ndarray,
    w_dot_est: np.ndarray,
    w_dot_true: np.ndarray,
    t_from_s: float,
    counters: EstimatorCounters,
    max_lag_s: float = MAX_LAG_S,
) -> AccelerationScore:
    """RMSE and lag per axis over the samples at or after ``t_from_s``."""
    keep = t_s >= t_from_s
    if keep.sum() < 2:
        raise ValueError(f"no samples after t = {t_from_s} s to score {name!r}")
    e, tr = w_dot_est[keep], w_dot_true[keep]
    dt = float(np.median(np.diff(t_s[keep])))
    rmse = np.sqrt(np.mean((e - tr) ** 2, axis=0))
    lag = np.array([lag_of(e[:, i], tr[:, i], dt, max_lag_s) for i in range(3)])
    return AccelerationScore(name, rmse, lag, counters)


@dataclass(frozen=True)
class EstimatorReport:
    """Scores of every estimator on one flight, the primary one in the loop."""

    case: str
    primary: str
    t_from_s: float
    scores: tuple[AccelerationScore, ...]
    position_rmse_m: float
    t_s: np.ndarray
    w_dot_true: np.ndarray
    w_dot_est: dict[str, np.ndarray]

    def get(self, name: str) -> AccelerationScore:
        for s in self.scores:
            if s.name == name:
                return s
        raise KeyError(f"no score for estimator {name!r}")


def estimator_report(
    primary: str = DEFAULT_ESTIMATOR,
    case_name: str = REPORT_CASE,
    t_end_s: float | None = None,
    truth_vehicle: VehicleModel | None = None,
    nominal_vehicle: NominalVehicle | None = None,
    seed: int = 0,
    rate_hz: float = 100.0,
    names: Sequence[str] = ESTIMATOR_NAMES,
    mission_name: str = "paper",
) -> EstimatorReport:
    """Fly ``mission_name`` in ``case_name`` of the paper suite with ``primary`` in the loop and
    every estimator of ``names`` on the same data; score them from the start of tracking (the
    figure-8's start for the paper mission)."""
    from offboard.nominal_vehicle import load_vehicle
    from plant_sitl.true_vehicle import load_vehicle_model

    truth_vehicle = truth_vehicle or load_vehicle_model()
    nominal_vehicle = nominal_vehicle or load_vehicle()
    setup = estimator_setup(truth_vehicle, nominal_vehicle, rate_hz)
    names = list(dict.fromkeys([primary, *names]))
    recorder = ShadowRecorder(primary, {n: make_estimator(n, setup) for n in names})
    case = get_case(case_name, PAPER_SUITE)
    result = run_case(case, mission_name, t_end_s, truth_vehicle, nominal_vehicle, seed, rate_hz,
                      estimator=recorder)  # fmt: skip
    log = result.log
    t = np.array(recorder.t_s)
    rows = np.searchsorted(log.t_s, t)
    truth = log.w_dot_body[rows]
    t_from = result.mission.t_track_s
    est = {n: np.array(v) for n, v in recorder.w_dot.items()}
    scores = tuple(
        score(n, t, est[n], truth, t_from, recorder.estimators[n].counters) for n in names
    )
    return EstimatorReport(case_name, primary, t_from, scores, result.metrics.rmse_m, t, truth,
                           est)  # fmt: skip


def format_report(report: EstimatorReport) -> str:
    """The table: one row per estimator."""
    head = (
        f"angular acceleration vs truth, case {report.case}, {report.primary} in the loop "
        f"(position RMSE {1e3 * report.position_rmse_m:.2f} mm), from t = {report.t_from_s:g} s"
    )
    cols = (
        f"{'estimator':<9} {'rmse_x':>8} {'rmse_y':>8} {'rmse_z':>8} {'rmse':>8}"
        f" {'lag_x_ms':>8} {'lag_y_ms':>8} {'lag_z_ms':>8} {'rej_gyro':>8} {'rej_acc':>7}"
        f" {'resets':>6} {'gaps':>5}"
    )
    rows = []
    for s in report.scores:
        c = s.counters
        rows.append(
            f"{s.name:<9} {s.rmse_rad_s2[0]:8.3f} {s.rmse_rad_s2[1]:8.3f} {s.rmse_rad_s2[2]:8.3f}"
            f" {s.rmse_norm_rad_s2:8.3f} {1e3 * s.lag_s[0]:8.1f} {1e3 * s.lag_s[1]:8.1f}"
            f" {1e3 * s.lag_s[2]:8.1f} {c.rejected_gyro:8d} {c.rejected_accel:7d}"
            f" {c.resets:6d} {c.gaps:5d}"
        )
    return "\n".join([head, "(rad/s²; lag > 0: estimate late)", cols, *rows])


def plot_report(report: EstimatorReport, out_dir: Path, window_s: float = 2.0) -> Path:
    """Truth and estimates over ``window_s`` after tracking starts, and the error of each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    t = report.t_s
    sel = (t >= report.t_from_s) & (t <= report.t_from_s + window_s)
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True)
    for i, axis in enumerate("xyz"):
        ax, ax_e = axes[i, 0], axes[i, 1]
        ax.plot(t[sel], report.w_dot_true[sel, i], "k", lw=2, label="truth")
        for name, est in report.w_dot_est.items():
            ax.plot(t[sel], est[sel, i], lw=1, label=name)
            ax_e.plot(t[sel], est[sel, i] - report.w_dot_true[sel, i], lw=1, label=name)
        ax.set_ylabel(f"w_dot_{axis} (rad/s²)")
        ax_e.set_ylabel(f"error {axis} (rad/s²)")
        ax.grid(True)
        ax_e.grid(True)
    axes[0, 0].legend(loc="upper right", fontsize=8)
    axes[0, 1].legend(loc="upper right", fontsize=8)
    axes[2, 0].set_xlabel("t (s)")
    axes[2, 1].set_xlabel("t (s)")
    fig.suptitle(f"angular acceleration, case {report.case}, {report.primary} in the loop")
    fig.tight_layout()
    path = out_dir / f"estimators_{report.case}_{report.primary}.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
