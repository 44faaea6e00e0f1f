"""The vehicle's clock: real time, faster than real time, or lockstep, and what it measures.

Physics advances in integer microsecond ticks. In real time (``speed`` 1) or scaled, ``Pacer``
holds each tick to a wall-clock deadline counted from an anchor (never ``sleep(dt)``, so no
drift) and lets the schedule slip when the host fell too far behind (``MAX_LAG_S``). In
lockstep the physics waits for the actuator target answering the last HIGHRES_IMU sample of
every partner link (``wait_for_answers``), and a partner found answering its sample
(``target_answered``) becomes one. ``TimingStats`` keeps the wall-clock figures of ``--stats``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from plant_sitl.link import Link

MAX_LAG_S = 0.002
"""How far (wall s) the real-time physics may fall behind its schedule and still catch up.
Further behind (the host did not run the vehicle: a loaded or slow machine), the schedule slips:
simulated time pauses for the missed wall time instead of being run off in a burst, as a
simulator whose host cannot keep up slows down. A burst would turn the host's scheduling delay
into vehicle-time actuation delay (the controller's answers to the burst's samples arrive after
the burst), which no real vehicle has and which the paper's gains tolerate only up to ~20 ms;
with the slip the vehicle-time delay is the link's and the offboard's, within MAX_LAG_S.
Slips are counted (exit summary, ``--stats`` ``slips`` and ``slipped_s``)."""


@dataclass
class TimingStats:
    """Wall-clock figures measured by the vehicle: sample-to-target latency (from sending a
    HIGHRES_IMU to the arrival of the actuator target stamped with it, by the kernel's receive
    stamp where there is one), intervals between the arrivals of successive answered targets
    (their deviation from the median is the jitter), the tick lateness, and the simulated /
    wall time spent in lockstep. Times are ``time.time()`` seconds."""

    latencies_s: list[float] = field(default_factory=list)
    tick_late_s: list[float] = field(default_factory=list)
    target_intervals_s: list[float] = field(default_factory=list)
    lockstep_sim_s: float = 0.0
    lockstep_wall_s: float = 0.0
    slips: int = 0
    slipped_s: float = 0.0
    _last_arrival_s: float | None = None

    def target_arrived(self, now_s: float, sample_sent_s: float) -> None:
        """Record one actuator target answering the latest sample."""
        self.latencies_s.append(now_s - sample_sent_s)
        if self._last_arrival_s is not None:
            self.target_intervals_s.append(now_s - self._last_arrival_s)
        self._last_arrival_s = now_s

    def to_dict(self) -> dict[str, float | int | None]:
        """Percentiles (ms) and the lockstep speed, for ``--stats``."""

        def pct(values: list[float], q: float) -> float | None:
            return float(np.percentile(values, q) * 1e3) if values else None

        iv = self.target_intervals_s
        period = float(np.median(iv)) if iv else None
        dev = [abs(x - period) for x in iv] if period is not None else []
        return {
            "targets": len(self.latencies_s),
            "latency_median_ms": pct(self.latencies_s, 50),
            "latency_p99_ms": pct(self.latencies_s, 99),
            "period_median_ms": None if period is None else period * 1e3,
            "jitter_p99_ms": pct(dev, 99),
            "period_max_ms": pct(iv, 100),
            "period_mean_ms": float(np.mean(iv) * 1e3) if iv else None,
            "tick_late_p99_ms": pct(self.tick_late_s, 99),
            "slips": self.slips,
            "slipped_s": self.slipped_s,
            "lockstep_sim_s": self.lockstep_sim_s,
            "lockstep_wall_s": self.lockstep_wall_s,
            "lockstep_speed": (
                self.lockstep_sim_s / self.lockstep_wall_s if self.lockstep_wall_s > 0 else None
            ),
        }


class Pacer:
    """Wall-clock deadlines of the real-time (or scaled) ticks, ``tick_wall_s`` apart from an
    anchor that moves on a slip (counted in ``timing``) and after lockstep steps."""

    def __init__(self, tick_wall_s: float, timing: TimingStats) -> None:
        self.tick_wall_s = tick_wall_s
        self.timing = timing
        self.restart()

    def restart(self) -> None:
        """Anchor the schedule now."""
        self._t0, self._k = time.perf_counter(), 0

    def wait_for_tick(self) -> float:
        """Sleep until the next tick's deadline; returns how late (wall s) it woke."""
        deadline = self._t0 + (self._k + 1) * self.tick_wall_s
        remaining = deadline - time.perf_counter()
        if remaining > 0:
            time.sleep(remaining)
        return time.perf_counter() - deadline

    def ticked(self) -> None:
        """One tick done: past MAX_LAG_S behind the schedule, slip (re-anchor now)."""
        self._k += 1
        behind = time.perf_counter() - (self._t0 + self._k * self.tick_wall_s)
        if behind > MAX_LAG_S:
            self.timing.slips += 1
            self.timing.slipped_s += behind
            self.restart()

    def lockstep_step(self, t_start: float, sim_s: float, answered: bool) -> None:
        """A lockstep step that began at ``t_start`` (``time.perf_counter()``) ran ``sim_s`` of
        simulated time: re-anchor, and count it when every partner had answered."""
        self.restart()
        if answered:
            self.timing.lockstep_sim_s += sim_s
            self.timing.lockstep_wall_s += self._t0 - t_start


def sample_sent(link: Link, stamp_us: int) -> None:
    """A HIGHRES_IMU stamped ``stamp_us`` went out on ``link``: a lockstep partner owes its
    answer."""
    link.last_imu_stamp_us = stamp_us
    if link.lockstep_partner:
        link.awaiting_stamp_us = stamp_us


def target_answered(link: Link, stamp_us: int, timing: TimingStats, lockstep: bool) -> bool:
    """An actuator target stamped ``stamp_us`` arrived on ``link``: record its latency when it
    answers the last sample, release the lockstep wait it ends; True when the link thereby
    became a lockstep partner (``lockstep``: the vehicle runs in lockstep)."""
    if stamp_us == link.last_imu_stamp_us:
        timing.target_arrived(link.rx_wall_s, link.last_imu_wall_s)
    if link.awaiting_stamp_us is not None and stamp_us >= link.awaiting_stamp_us:
        link.awaiting_stamp_us = None
    if (
        not link.lockstep_partner
        and lockstep
        and link.last_imu_stamp_us is not None
        and stamp_us == link.last_imu_stamp_us
    ):
        link.lockstep_partner = True
        return True
    return False


def awaiting(links: Sequence[Link]) -> list[Link]:
    """The links whose lockstep partner has not answered its last sample yet."""
    return [lk for lk in links if lk.awaiting_stamp_us is not None]


def wait_for_answers(
    links: Sequence[Link],
    poll: Callable[[float], object],
    stopped: Callable[[], bool],
    wait_s: float,
) -> list[Link]:
    """Handle traffic (``poll(timeout_s)``) until every partner answered its last sample or
    ``stopped()``; returns the partners still silent after ``wait_s`` (wall), if any."""
    poll(0.0)
    deadline = time.perf_counter() + wait_s
    while awaiting(links) and not stopped():
        remaining = deadline - time.perf_counter()
        if remaining <= 0:
            return awaiting(links)
        poll(remaining)
    return []
