"""PNG plots of a simulated flight, laid out like the paper's Figs. 5-8 (matplotlib, Agg).

Per case: ``<case>_path3d.png`` (3-D path vs reference, Fig. 5), ``<case>_xyz.png`` (x, y, z
vs time, Fig. 7), ``<case>_errors.png`` (position errors and attitude error, Fig. 8),
``<case>_actuation.png`` (thrust and torques, Fig. 6). Altitude is plotted as -z (up).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from tools.metrics import attitude_error_rad

if TYPE_CHECKING:
    from tools.simulation import CaseResult


def _mark_track(ax, result: CaseResult) -> None:
    ax.axvline(result.mission.t_track_s, color="0.6", lw=0.8, ls="--")


def plot_case(result: CaseResult, out_dir: Path) -> list[Path]:
    """Write the four PNGs of one case into ``out_dir`` (created) and return their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    log, name = result.log, result.case.name
    t = log.t_s
    fly = log.active
    paths: list[Path] = []

    def save(fig, suffix: str) -> None:
        path = out_dir / f"{name}_{suffix}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    fig = plt.figure(figsize=(7, 5.5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(log.p_ref_ned[:, 0], log.p_ref_ned[:, 1], -log.p_ref_ned[:, 2], "r-", lw=1.0,
            label="reference")  # fmt: skip
    ax.plot(log.p_ned[fly, 0], log.p_ned[fly, 1], -log.p_ned[fly, 2], "k-", lw=0.8,
            label="vehicle (true)")  # fmt: skip
    if log.load_p_ned is not None:
        ax.plot(log.load_p_ned[fly, 0], log.load_p_ned[fly, 1], -log.load_p_ned[fly, 2],
                color="tab:blue", lw=0.6, label="slung load")  # fmt: skip
    ax.set_xlabel("x north (m)")
    ax.set_ylabel("y east (m)")
    ax.set_zlabel("altitude -z (m)")
    ax.set_title(f"{name}: spatial trajectory")
    ax.legend(loc="upper left", fontsize=8)
    save(fig, "path3d")

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    labels = ("x (m)", "y (m)", "altitude -z (m)")
    signs = (1.0, 1.0, -1.0)
    for i, ax in enumerate(axes):
        ax.plot(t, signs[i] * log.p_ref_ned[:, i], "r-", lw=1.0, label="reference")
        ax.plot(t, signs[i] * log.p_ned[:, i], "k-", lw=0.8, label="vehicle (true)")
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
        _mark_track(ax, result)
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"{name}: position vs time")
    axes[-1].set_xlabel("t (s)")
    save(fig, "xyz")

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    err = log.p_ned - log.p_ref_ned
    for i, lab in enumerate(("e_x", "e_y", "e_z")):
        axes[0].plot(t, 1e3 * err[:, i], lw=0.8, label=lab)
    axes[0].plot(t, 1e3 * np.linalg.norm(err, axis=1), "k-", lw=0.8, label="|e_p|")
    axes[0].set_ylabel("position error (mm)")
    axes[0].legend(fontsize=8, ncol=4)
    axes[0].set_title(f"{name}: errors (true state - reference)")
    att = np.where(fly, np.degrees(attitude_error_rad(log.q, log.q_d)), np.nan)
    axes[1].plot(t, att, "k-", lw=0.8)
    axes[1].set_ylabel("attitude error vs q_d (deg)")
    axes[1].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        _mark_track(ax, result)
    save(fig, "errors")

    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    axes[0].plot(t, log.thrust_n, "k-", lw=0.8)
    axes[0].set_ylabel("thrust T (N)")
    axes[0].set_title(f"{name}: actuation (commands)")
    for i, lab in enumerate(("tau_x (N·m)", "tau_y (N·m)", "tau_z (N·m)")):
        axes[i + 1].plot(t, log.torque_nm[:, i], "k-", lw=0.8)
        axes[i + 1].set_ylabel(lab)
    axes[-1].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        _mark_track(ax, result)
    save(fig, "actuation")
    return paths
