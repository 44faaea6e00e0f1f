"""How the client tests wait on what a client reports: one step's time, a poll until something
holds (DroneKit's attributes, updated by its own thread), its asyncio form (MAVSDK's telemetry,
followed by tasks), and the end of those tasks, which says why one died."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Iterable

import pytest

STEP_S = 60.0
"""Each step of a flow (a take-off, a leg) takes seconds here: a machine five times slower,
loaded, has room."""


def until(
    predicate: Callable[[], bool], what: str, timeout_s: float = STEP_S, client: str = "DroneKit"
) -> None:
    """Poll ``predicate`` until it holds; the test fails naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"{client} never saw {what} within {timeout_s:g} s")
        time.sleep(0.1)


async def until_async(
    predicate: Callable[[], bool], what: str, timeout_s: float = STEP_S, client: str = "MAVSDK"
) -> None:
    """:func:`until` for an asyncio client: awaits while ``predicate`` does not hold."""

    async def wait() -> None:
        while not predicate():
            await asyncio.sleep(0.05)

    try:
        await asyncio.wait_for(wait(), timeout_s)
    except TimeoutError:
        pytest.fail(f"{client} never saw {what} within {timeout_s:g} s")


class Latest:
    """The latest value of each telemetry stream followed (attributes set by :func:`follow`)."""

    def __getattr__(self, name: str):
        return None  # not reported yet


async def follow(stream, latest: Latest, attr: str) -> None:
    """Keep ``latest.<attr>`` at the stream's newest value."""
    async for value in stream:
        setattr(latest, attr, value)


async def stop_following(tasks: Iterable[asyncio.Task]) -> None:
    """Cancel the telemetry tasks; raise if one had died on its own (why it died is the
    cause), rather than gathering it away."""
    tasks = list(tasks)
    for task in tasks:
        task.cancel()
    ended = await asyncio.gather(*tasks, return_exceptions=True)
    died = [e for e in ended if isinstance(e, Exception)]  # not the cancellations asked for
    if died:
        raise AssertionError(f"a telemetry subscription died: {died!r}") from died[0]
