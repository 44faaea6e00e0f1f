"""Measuring the sample-to-actuation delay before arming, with MAVLink TIMESYNC.

The latency compensation (``offboard.predictor``) needs the delay from a sensor sample to the
moment the actuator target answering it acts, in the vehicle's time. TIMESYNC gives it without
any clock offset to estimate: a request carries ``tc1 = 0`` and a value of our choosing in
``ts1``; the vehicle answers with ``tc1`` = its own clock (ns) when it handled the request and
``ts1`` echoed. PX4 and ArduPilot stamp ``tc1`` with the clock they stamp HIGHRES_IMU with (time
since boot), and so does ``plant-sitl`` (vehicle time). So the offboard puts the sample's stamp
(µs, as ns) in ``ts1`` and sends the request just before the actuator target answering that
sample: ``tc1 - ts1`` is how old the sample was when its answer reached the vehicle. In lockstep
that is zero, over a slow link it is the round trip plus the offboard's computing time.

:class:`LatencyProbe` collects these delays (the median is robust to a late or lost reply) and
says when it has enough. :class:`LatencyCompensation` is the offboard's side of it: when to ask,
when to stop waiting, what to compensate (the flight step, ``offboard.step``, keeps the
targets still on their way to the vehicle).
"""

from __future__ import annotations

import statistics
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from offboard.step import InFlight

MAX_PLAUSIBLE_S = 0.2
"""Delays outside [0, this] are not taken as answers to our requests (a reply to someone
else's, or a vehicle whose TIMESYNC clock is not its sample clock): ignored and counted. It
also caps what is compensated automatically: beyond 20 control periods the nominal-model
prediction is not to be trusted blindly (``--latency-ms`` accepts up to 500 ms by hand)."""

PROBE_SETTLE_S = 0.2
"""Vehicle time of streaming before the latency probe starts (``LatencyCompensation.asks``);
with 20 replies at 100 Hz it is done before the 0.5 s pre-arm stream is."""


@dataclass
class LatencyProbe:
    """Collects TIMESYNC delays until it has ``wanted`` of them."""

    wanted: int = 20
    delays_s: list[float] = field(default_factory=list)
    ignored: int = 0

    def __post_init__(self) -> None:
        if self.wanted < 1:
            raise ValueError(f"wanted must be >= 1, got {self.wanted}")

    @property
    def finished(self) -> bool:
        """True once ``wanted`` delays are in."""
        return len(self.delays_s) >= self.wanted

    @staticmethod
    def ts1_for(sample_stamp_us: int) -> int:
        """The request's ``ts1``: the stamp of the sample it goes out with, in ns."""
        return int(sample_stamp_us) * 1000

    def on_reply(self, tc1_ns: int, ts1_ns: int) -> None:
        """Take one TIMESYNC reply (``tc1`` != 0)."""
        delay_s = (int(tc1_ns) - int(ts1_ns)) * 1e-9
        if 0.0 <= delay_s <= MAX_PLAUSIBLE_S and not self.finished:
            self.delays_s.append(delay_s)
        else:
            self.ignored += 1

    def latency_s(self, least: int = 3) -> float | None:
        """The median delay (s), or None with fewer than ``least`` replies."""
        return statistics.median(self.delays_s) if len(self.delays_s) >= least else None


class LatencyCompensation:
    """How far ahead the offboard predicts: given, or measured before arming.

    Parameters
    ----------
    ahead : InFlight
        The flight step's targets in flight (``offboard.step``): the delay settled is
        compensated there, rounded to whole control periods.
    latency_s : float or None
        The sample-to-actuation delay (s) when given; None: measure it with a
        :class:`LatencyProbe` during the pre-arm stream.
    give_up_s : float
        Vehicle time (s) of streaming after which the measurement settles with the replies in
        (the pre-arm stream plus the probe's allowance).
    """

    def __init__(self, ahead: InFlight, latency_s: float | None, give_up_s: float) -> None:
        self.ahead = ahead
        self.give_up_s = give_up_s
        self.probe = LatencyProbe() if latency_s is None else None
        self.compensate(0.0 if latency_s is None else latency_s)

    @property
    def compensated_s(self) -> float:
        """The delay predicted for (s), a whole number of control periods."""
        return self.ahead.compensated_s

    def compensate(self, latency_s: float) -> None:
        """Predict ``latency_s`` ahead (rounded to whole control periods; 0: off)."""
        self.ahead.compensate(latency_s)

    def asks(self, stamp_us: int, stream_since_us: int | None) -> bool:
        """True when the target answering the sample stamped ``stamp_us`` goes with a TIMESYNC
        request: measuring, and the stream (first sample at ``stream_since_us``) has run
        PROBE_SETTLE_S. The delay is measured on a loop past its first calls (imports,
        allocations, the stream set-up), which on a slow or loaded host answer tens of
        milliseconds late and would be compensated for the whole flight."""
        probe = self.probe
        if probe is None or probe.finished or stream_since_us is None:
            return False
        return (stamp_us - stream_since_us) * 1e-6 >= PROBE_SETTLE_S

    def on_timesync(self, tc1_ns: int, ts1_ns: int) -> None:
        """A TIMESYNC from the vehicle: a reply (``tc1`` != 0) while measuring is taken."""
        if self.probe is not None and tc1_ns != 0:
            self.probe.on_reply(tc1_ns, ts1_ns)

    def known(self, waited_s: float, say: Callable[[str], None]) -> bool:
        """True once the latency is set: given, or measured over at most ``give_up_s`` of
        streaming (``waited_s``, vehicle time); the first True settles it and ``say``s how."""
        probe = self.probe
        if probe is None:
            return True
        if not probe.finished and waited_s < self.give_up_s:
            return False
        self.probe = None
        measured = probe.latency_s()
        if measured is None:
            self.compensate(0.0)
            odd = f", {probe.ignored} on another clock" if probe.ignored else ""
            say(
                f"no TIMESYNC answers from the vehicle ({len(probe.delays_s)} usable in "
                f"{waited_s:.1f} s{odd}): latency compensation off (set it with --latency-ms)"
            )
            return True
        self.compensate(measured)
        what = (
            f"predicting {self.compensated_s * 1e3:g} ms ahead"
            if self.compensated_s > 0
            else "no compensation needed"
        )
        say(
            f"sample-to-actuation delay {measured * 1e3:.1f} ms (median of "
            f"{len(probe.delays_s)} TIMESYNC replies): {what}"
        )
        return True
