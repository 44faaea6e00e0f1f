"""What the offboard process is told (:class:`OffboardConfig`, from its command line) and what
it reports at the end of a flight (:class:`FlightReport`); ``offboard.runner`` flies with them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from offboard.controllers import CONTROLLERS
from offboard.outputs import CHOICES
from quadlink.mav import mavlink

__all__ = ["FlightReport", "OffboardConfig"]


@dataclass(frozen=True)
class OffboardConfig:
    """What the offboard process needs besides the mission and the vehicle."""

    connect_url: str = "udpin:127.0.0.1:14540"
    rate_hz: float = 100.0
    heartbeat_timeout_s: float = 10.0
    telemetry_timeout_s: float = 1.0
    command_timeout_s: float = 1.0
    command_retries: int = 5
    prearm_stream_s: float = 0.5
    disarm_timeout_s: float = 5.0
    landed_wait_s: float = 1.0
    source_system: int = 1
    source_component: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
    latency_s: float | None = None
    latency_probe_s: float = 2.0
    hand_back: str = "auto"
    output: str = "actuators"
    version_timeout_s: float = 3.0
    controller: str = "lyapunov"
    disturbance_feedforward: bool = True
    thrust_estimate: bool = True

    def __post_init__(self) -> None:
        if self.latency_s is not None and not (
            math.isfinite(self.latency_s) and 0.0 <= self.latency_s <= 0.5
        ):
            raise ValueError(f"latency_s must be between 0 and 0.5 s, got {self.latency_s}")
        if self.output not in CHOICES:
            raise ValueError(f"output must be one of {', '.join(CHOICES)}, not {self.output!r}")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, "
                             f"not {self.controller!r}")  # fmt: skip
        if self.controller != "lyapunov" and not self.disturbance_feedforward:
            raise ValueError("the disturbance feed-forward is the paper's controller's "
                             "(--controller lyapunov)")  # fmt: skip
        for name in ("rate_hz", "heartbeat_timeout_s", "telemetry_timeout_s", "command_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value}")


@dataclass
class FlightReport:
    """What happened, for the exit message."""

    samples: int = 0
    targets_sent: int = 0
    t_first_s: float | None = None
    t_last_s: float | None = None
    t_armed_s: float | None = None
    messages: list[str] = field(default_factory=list)
    estimator_fallbacks: int = 0
