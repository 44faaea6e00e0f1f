"""How fast the streams the offboard flies on really come: counted on the vehicle's own time
stamps (so a loaded host, lockstep or ``--speed`` change nothing), before arming.

Pure: :class:`StreamMeter` is fed each message's type and stamp; the sequencer
(``offboard.sequencer``) judges the :class:`StreamReport` it gives.

Why the offboard refuses, rather than flies, when HIGHRES_IMU never comes (an ArduPilot build
for a board with 1 MB of flash leaves it out: ``GCS_config.h``,
``AP_MAVLINK_MSG_HIGHRES_IMU_ENABLED``): the vehicle's RAW_IMU and SCALED_IMU
(``GCS_Common.cpp``, ``send_raw_imu``/``send_scaled_imu``) carry int16 milli-g and mrad/s, a
resolution of 0.0098 m/s² and 0.001 rad/s, and are stamped when the message is sent, not when
the IMU sampled: the offboard's controller differentiates the body rates (the disturbance
estimate's w_dot), where a 1 mrad/s step at 100 Hz is 0.1 rad/s² of noise, and it times its
estimator and its latency probe on the sample's stamp, which would then carry the send loop's
jitter. A clear refusal before anything spins is safer than a flight on those.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

CHECKED = ("ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "HIGHRES_IMU")
"""The streams the offboard flies on, whose rates are checked before arming."""
IMU_ALTERNATIVES = ("RAW_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3")
"""IMU messages of lower resolution a vehicle may send instead of HIGHRES_IMU (named in the
refusal when they come)."""
MIN_RATE_FRACTION = 0.8
"""A stream counts as "at the rate asked" from this fraction of it up (a sample or two of
jitter over the measurement, a vehicle whose loop rounds the interval)."""


def vehicle_stamp_s(msg) -> float | None:
    """The vehicle time (s) a message carries (``time_usec`` or ``time_boot_ms``), or None."""
    usec = getattr(msg, "time_usec", None)
    if usec is not None:
        return int(usec) * 1e-6
    ms = getattr(msg, "time_boot_ms", None)
    return None if ms is None else int(ms) * 1e-3


class StreamMeter:
    """Counts each message type and the vehicle-time span of its stamps since :meth:`restart`."""

    def __init__(self) -> None:
        self._first: dict[str, float] = {}
        self._last: dict[str, float] = {}
        self._count: dict[str, int] = {}

    def restart(self) -> None:
        """Forget what came (a stream's rate was just changed)."""
        self._first.clear()
        self._last.clear()
        self._count.clear()

    def add(self, kind: str, stamp_s: float) -> None:
        """One message of type ``kind`` stamped ``stamp_s`` (vehicle s). A stamp going back
        (a vehicle reboot) restarts that type's count."""
        last = self._last.get(kind)
        if last is None or stamp_s < last:
            self._first[kind] = stamp_s
            self._count[kind] = 0
        self._last[kind] = stamp_s
        self._count[kind] += 1

    def span_s(self, kinds: tuple[str, ...] = CHECKED) -> float:
        """The shortest vehicle-time span (s) any of ``kinds`` was measured over (0 when one
        has not come twice)."""
        spans = [self._last.get(k, 0.0) - self._first.get(k, 0.0) for k in kinds]
        return min(spans) if spans else 0.0

    def rate_hz(self, kind: str) -> float | None:
        """Messages per vehicle second of ``kind``; None when it has not come twice."""
        n = self._count.get(kind, 0)
        span = self._last.get(kind, 0.0) - self._first.get(kind, 0.0)
        return (n - 1) / span if n >= 2 and span > 0 else None

    def seen(self, kinds: tuple[str, ...]) -> tuple[str, ...]:
        """Those of ``kinds`` that came at least once."""
        return tuple(k for k in kinds if self._count.get(k, 0) > 0)


@dataclass(frozen=True)
class StreamReport:
    """What was asked of the streams and what came.

    Parameters
    ----------
    asked_hz : float
        The rate asked for each of ``CHECKED`` (the control rate).
    measured_hz : dict of str to float or None
        Each checked stream's measured rate (vehicle time), None when it did not come twice.
    answers : dict of str to str
        The vehicle's answer (MAV_RESULT name) to the rate asked, by message name.
    window_s : float
        The vehicle time (s) the rates were measured over.
    alternatives : tuple of str
        Lower-resolution IMU messages that came (``IMU_ALTERNATIVES``).
    """

    asked_hz: float
    measured_hz: dict[str, float | None]
    answers: dict[str, str] = field(default_factory=dict)
    window_s: float = 0.0
    alternatives: tuple[str, ...] = ()

    def too_slow(self) -> list[str]:
        """The checked streams below ``MIN_RATE_FRACTION`` of the rate asked (or absent)."""
        floor = MIN_RATE_FRACTION * self.asked_hz
        return [k for k in CHECKED if not (self.measured_hz.get(k) or 0.0) >= floor]

    def describe(self) -> str:
        """``ATTITUDE_QUATERNION 100.0 Hz, ...`` of the measured rates."""
        parts = []
        for k in CHECKED:
            hz = self.measured_hz.get(k)
            parts.append(f"{k} {'none' if hz is None or not math.isfinite(hz) else f'{hz:.1f} Hz'}")
        return ", ".join(parts)

    def answer(self, kind: str) -> str:
        """The vehicle's answer to the rate asked for ``kind`` ("no answer yet" without one)."""
        return self.answers.get(kind, "no answer yet")
