"""PNG plots of a campaign (matplotlib, Agg): the metrics' distributions, each metric against
each parameter that varied, and the paths of the worst flights, flown again."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from tools.campaign import PARAMETERS, CampaignSpec, flight_log
from tools.campaign_run import METRICS

WORST_PLOTTED = 3


def plot_campaign(rows: list[dict], spec: CampaignSpec, out_dir: Path) -> list[Path]:
    """Write the plots into ``out_dir``; returns their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    ok = [r for r in rows if not r["crashed"]]
    paths = []
    fig, axes = plt.subplots(1, len(METRICS), figsize=(4 * len(METRICS), 3.2))
    for ax, name in zip(axes, METRICS, strict=True):
        values = np.array([r[name] for r in ok], dtype=float)
        ax.hist(values[np.isfinite(values)], bins=30)
        ax.set_xlabel(name)
    axes[0].set_ylabel("flights")
    fig.suptitle(f"{len(rows)} flights, {len(rows) - len(ok)} crashed")
    paths.append(_save(fig, out_dir / "distributions.png"))
    varied = [n for n in PARAMETERS if len({r[n] for r in rows}) > 1]
    if varied and ok:
        fig, axes = plt.subplots(len(METRICS), len(varied), squeeze=False,
                                 figsize=(3 * len(varied), 2.4 * len(METRICS)))  # fmt: skip
        for i, metric in enumerate(METRICS):
            for j, param in enumerate(varied):
                ax = axes[i][j]
                ax.plot([r[param] for r in ok], [r[metric] for r in ok], ".", ms=3)
                if i == len(METRICS) - 1:
                    ax.set_xlabel(param)
                if j == 0:
                    ax.set_ylabel(metric)
        paths.append(_save(fig, out_dir / "metrics_vs_parameters.png"))
    worst = sorted(ok, key=lambda r: -r["rmse_m"])[:WORST_PLOTTED]
    if worst:
        fig, ax = plt.subplots(figsize=(6, 5))
        for k, r in enumerate(worst):
            log, _ = flight_log(spec, int(r["flight"]))
            if k == 0:
                ax.plot(log.p_ref_ned[:, 1], log.p_ref_ned[:, 0], "k--", lw=1, label="reference")
            ax.plot(log.p_ned[:, 1], log.p_ned[:, 0], lw=1,
                    label=f"flight {r['flight']}: {r['rmse_m'] * 1000:.1f} mm")  # fmt: skip
        ax.set_xlabel("east, m")
        ax.set_ylabel("north, m")
        ax.axis("equal")
        ax.legend(fontsize=7)
        paths.append(_save(fig, out_dir / "worst_paths.png"))
    return paths


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
