"""``quad-campaign``: a campaign's flights on every core or on a Dask cluster, stored as they land.

Storage (``DIR``): every finished flight is written at once as its own one-row Parquet file,
``DIR/parts/flight-NNNNNNN.parquet`` (written to a temporary name, then renamed: a kill never
leaves half a row), so nothing finished is lost whatever is killed: the campaign process, a
worker, the cluster. ``DIR/flights.parquet`` (all rows, by flight) and ``DIR/summary.json``
are made from the parts every ``MERGE_EVERY_S`` while flights land, and at the end.
``DIR/campaign.toml`` keeps the campaign flown; ``--resume`` flies only the flights without a
part, and only for the same campaign.

Executors: local by default (``concurrent.futures.ProcessPoolExecutor``, ``--workers`` processes,
every core by default), or ``--scheduler tcp://HOST:PORT``, a Dask ``distributed`` cluster
(started by ``dask scheduler`` and ``dask worker tcp://HOST:PORT``). A flight's row depends on
the campaign and its index alone (``tools.campaign``), so rows are identical, flight for
flight, whatever the executor and the number of workers, but for ``wall_s``.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from tools.campaign import CampaignSpec, fly

CONNECT_TIMEOUT_S = 20.0
"""Seconds to reach a Dask scheduler before giving up."""
MERGE_EVERY_S = 10.0
"""Wall seconds between rebuilds of flights.parquet and summary.json while flights land."""
METRICS = ("rmse_m", "max_err_m", "settle_s", "max_tilt_deg")
PERCENTILES = (5, 50, 95, 99)
WORST_SHOWN = 5


class CampaignStore:
    """A campaign's directory (module docstring)."""

    def __init__(self, out_dir: str | Path) -> None:
        self.dir = Path(out_dir)
        self.parts = self.dir / "parts"

    def prepare(self, spec_text: str, resume: bool) -> None:
        """Create the directory for ``spec_text``; with ``resume`` it must hold the same
        campaign; without, it must not hold one yet (ValueError saying what to do)."""
        self.parts.mkdir(parents=True, exist_ok=True)
        kept = self.dir / "campaign.toml"
        if kept.exists():
            if not resume:
                raise ValueError(f"{self.dir} already holds a campaign: --resume to finish it, "
                                 "or another --out")  # fmt: skip
            if kept.read_text() != spec_text:
                raise ValueError(f"{self.dir} holds another campaign ({kept}): --resume flies "
                                 "the same file only")  # fmt: skip
            return
        if resume and any(self.parts.iterdir()):
            raise ValueError(f"{self.dir} has flights but no campaign.toml: not resumable")
        tmp = kept.with_suffix(".tmp")
        tmp.write_text(spec_text)
        os.replace(tmp, kept)

    def done(self) -> set[int]:
        """The flights that have a part."""
        return {int(p.stem.split("-")[1]) for p in self.parts.glob("flight-*.parquet")}

    def write(self, row: dict) -> None:
        """One finished flight, atomically."""
        path = self.parts / f"flight-{int(row['flight']):07d}.parquet"
        tmp = path.with_name(path.name + ".tmp")
        pq.write_table(pa.Table.from_pylist([row]), tmp)
        os.replace(tmp, path)

    def rows(self) -> list[dict]:
        """Every finished flight's row, by flight."""
        tables = [pq.read_table(p) for p in sorted(self.parts.glob("flight-*.parquet"))]
        return pa.concat_tables(tables).to_pylist() if tables else []

    def merge(self, command: str, rows: list[dict] | None = None) -> dict:
        """Rebuild flights.parquet and summary.json from ``rows`` (None: read the parts);
        returns the summary."""
        rows = self.rows() if rows is None else sorted(rows, key=lambda r: r["flight"])
        if rows:
            tmp = self.dir / "flights.parquet.tmp"
            pq.write_table(pa.Table.from_pylist(rows), tmp)
            os.replace(tmp, self.dir / "flights.parquet")
        summary = summarize(rows, command)
        tmp = self.dir / "summary.json.tmp"
        tmp.write_text(json.dumps(summary, indent=2))
        os.replace(tmp, self.dir / "summary.json")
        return summary


def summarize(rows: list[dict], command: str) -> dict:
    """Percentiles of the metrics over the flights that did not crash, the failure rate, and
    the worst flights (largest RMSE, crashed first) with the command that replays each."""
    ok = [r for r in rows if not r["crashed"]]
    stats = {}
    for name in METRICS:
        values = np.array([r[name] for r in ok], dtype=float)
        values = values[np.isfinite(values)]
        stats[name] = {f"p{p}": (float(np.percentile(values, p)) if len(values) else None)
                       for p in PERCENTILES}  # fmt: skip
    worst = sorted(rows, key=lambda r: (not r["crashed"], -_finite_or(r["rmse_m"], math.inf)))
    return {
        "flights": len(rows),
        "crashed": len(rows) - len(ok),
        "failure_rate": (len(rows) - len(ok)) / len(rows) if rows else None,
        "metrics": stats,
        "worst": [
            {
                "flight": r["flight"],
                "rmse_m": r["rmse_m"],
                "crashed": r["crashed"],
                "why": r["why"],
                "replay": f"{command} --only {r['flight']}",
            }
            for r in worst[:WORST_SHOWN]
        ],
    }


def _finite_or(value, default: float) -> float:
    return float(value) if value is not None and math.isfinite(value) else default


def format_summary(summary: dict) -> str:
    """The summary as the lines quad-campaign prints."""
    n, crashed = summary["flights"], summary["crashed"]
    lines = [f"{n} flights, {crashed} crashed ({100 * (summary['failure_rate'] or 0):.1f} %)"]
    for name, pct in summary["metrics"].items():
        cells = "  ".join(f"{k} {_fmt(v, name)}" for k, v in pct.items())
        lines.append(f"  {name:<13} {cells}")
    lines.append("worst flights:")
    for w in summary["worst"]:
        what = f"crashed: {w['why']}" if w["crashed"] else f"rmse {_fmt(w['rmse_m'], 'rmse_m')}"
        lines.append(f"  flight {w['flight']}: {what}; replay: {w['replay']}")
    return "\n".join(lines)


def _fmt(value, name: str) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value * 1000:.2f} mm" if name.endswith("_m") else f"{value:.2f}"


# --- executors ---------------------------------------------------------------------------------
def local_rows(spec: CampaignSpec, flights: list[int], workers: int) -> Iterator[dict]:
    """The flights' rows as they finish, on ``workers`` local processes."""
    if workers == 1:
        for i in flights:
            yield fly(spec, i)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(fly, spec, i) for i in flights]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            for future in futures:
                future.cancel()


def dask_rows(spec: CampaignSpec, flights: list[int], scheduler: str) -> Iterator[dict]:
    """The flights' rows as they finish, on the Dask cluster at ``scheduler``."""
    from distributed import Client
    from distributed import as_completed as dask_completed

    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise OSError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    with client:
        futures = client.map(fly, [spec] * len(flights), flights, pure=False)
        for future in dask_completed(futures):
            yield future.result()


class Progress:
    """One line on stderr: flights done, rate, an ETA from the rate so far."""

    def __init__(self, total: int, already: int, say: Callable[[str], None]) -> None:
        self.total, self.already, self.say = total, already, say
        self.t0 = time.monotonic()
        self.n = 0
        self._last = -math.inf

    def step(self, row: dict) -> None:
        self.n += 1
        now = time.monotonic()
        if now - self._last < 1.0 and self.n + self.already < self.total:
            return
        self._last = now
        rate = self.n / max(now - self.t0, 1e-9)
        left = self.total - self.already - self.n
        eta = left / rate if rate > 0 else math.inf
        done = self.already + self.n
        bar = "#" * int(30 * done / self.total)
        self.say(f"[{bar:<30}] {done}/{self.total} flights, {rate:.2f}/s, ETA {eta:.0f} s")


def run_campaign(
    spec: CampaignSpec,
    spec_text: str,
    store: CampaignStore,
    rows: Callable[[CampaignSpec, list[int]], Iterable[dict]],
    resume: bool,
    command: str,
    say: Callable[[str], None],
) -> dict:
    """Fly every flight not yet stored, storing each as it lands; returns the summary."""
    store.prepare(spec_text, resume)
    done = store.done()
    todo = [i for i in range(spec.flights) if i not in done]
    landed = store.rows() if done else []  # kept in memory: the merges read no file
    if done:
        say(f"resuming: {len(done)} flights done, {len(todo)} to fly")
    progress = Progress(spec.flights, spec.flights - len(todo), say)
    last_merge = time.monotonic()
    for row in rows(spec, todo):
        store.write(row)
        landed.append(row)
        progress.step(row)
        if time.monotonic() - last_merge >= MERGE_EVERY_S:
            store.merge(command, landed)
            last_merge = time.monotonic()
    return store.merge(command, landed)
