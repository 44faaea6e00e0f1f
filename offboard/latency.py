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
says when it has enough.
"""

from __future__ import annotations

import statistics
from dataclasses import dataclass, field

MAX_PLAUSIBLE_S = 0.2
"""Delays outside [0, this] are not taken as answers to our requests (a reply to someone
else's, or a vehicle whose TIMESYNC clock is not its sample clock): ignored and counted. It
also caps what is compensated automatically: beyond 20 control periods the nominal-model
prediction is not to be trusted blindly (``--latency-ms`` accepts up to 500 ms by hand)."""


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
