"""Synthetic data for the estimators: a free rigid body spun by known, held torques (Eq. 4).

Used by the tests and the benchmark where no plant is needed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SpinRecord:
    """Samples at ``t_s`` (N,): true ``w_body`` and ``w_dot_body`` (N, 3) just before the command
    changes, and ``torque_nm`` (N, 3), the torque command held over the interval ending at each
    sample."""

    t_s: np.ndarray
    w_body: np.ndarray
    w_dot_body: np.ndarray
    torque_nm: np.ndarray


def _w_dot(J: np.ndarray, J_inv: np.ndarray, w: np.ndarray, tau: np.ndarray) -> np.ndarray:
    return J_inv @ (tau - np.cross(w, J @ w))


def spin_rigid_body(
    J: np.ndarray,
    torque_law: Callable[[float, np.ndarray], np.ndarray],
    duration_s: float,
    rate_hz: float,
    substeps: int = 10,
    motor_time_constant_s: float = 0.0,
    jitter: float = 0.0,
    rng: np.random.Generator | None = None,
) -> SpinRecord:
    """Integrate Eq. 4 with RK4 (``substeps`` per sample); at every sample the torque command for
    the next interval is ``torque_law(t_s, w_body)``, held until the next sample; the torque
    acting follows it with a first-order lag of ``motor_time_constant_s`` (0: at once), solved
    exactly over each sub-step. ``jitter`` > 0 draws each sample interval uniformly within
    ``(1 ± jitter) / rate_hz`` from ``rng`` (irregular sensor stamps)."""
    J = np.asarray(J, dtype=float)
    J_inv = np.linalg.inv(J)
    n = round(duration_s * rate_hz)
    steps = np.full(n, 1.0 / rate_hz)
    if jitter > 0.0:
        if rng is None or not 0.0 < jitter < 1.0:
            raise ValueError("jitter must be in (0, 1) and needs an rng")
        steps *= rng.uniform(1.0 - jitter, 1.0 + jitter, n)
    t = np.concatenate([[0.0], np.cumsum(steps[1:])])
    w = np.zeros(3)
    tau_act = np.zeros(3)
    cmd = np.zeros(3)
    ws, w_dots, taus = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    for k in range(n):
        if k > 0:
            h = (t[k] - t[k - 1]) / substeps
            lag = np.exp(-h / motor_time_constant_s) if motor_time_constant_s > 0 else 0.0
            lag_half = np.sqrt(lag)
            for _ in range(substeps):
                tau_half = cmd + (tau_act - cmd) * lag_half
                tau_end = cmd + (tau_act - cmd) * lag
                k1 = _w_dot(J, J_inv, w, tau_act)
                k2 = _w_dot(J, J_inv, w + 0.5 * h * k1, tau_half)
                k3 = _w_dot(J, J_inv, w + 0.5 * h * k2, tau_half)
                k4 = _w_dot(J, J_inv, w + h * k3, tau_end)
                w = w + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
                tau_act = tau_end
        ws[k], w_dots[k], taus[k] = w, _w_dot(J, J_inv, w, tau_act), cmd
        cmd = np.asarray(torque_law(float(t[k]), w), dtype=float)
    return SpinRecord(t, ws, w_dots, taus)


def manoeuvre_torque_law(
    J: np.ndarray, rng: np.random.Generator, jitter_nm: float
) -> Callable[[float, np.ndarray], np.ndarray]:
    """A torque law that looks like attitude control in flight: a rate damper tracking a few
    slow sinusoidal rate demands (amplitudes of 1 rad/s) plus white torque jitter of
    ``jitter_nm`` (what sensor noise fed through a controller produces)."""
    J = np.asarray(J, dtype=float)
    freqs_hz = np.array([0.4, 0.7, 1.1])
    phases = rng.uniform(0.0, 2.0 * np.pi, 3)
    gain_per_s = 20.0

    def law(t_s: float, w_body: np.ndarray) -> np.ndarray:
        w_ref = np.sin(2.0 * np.pi * freqs_hz * t_s + phases)
        return J @ (gain_per_s * (w_ref - w_body)) + rng.normal(0.0, jitter_nm, 3)

    return law
