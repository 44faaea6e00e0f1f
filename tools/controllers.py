"""The controllers the in-process tools fly, by name (``quad-sim --controller``,
``quad-compare``): the paper's and the baselines of ``offboard.baselines``."""

from __future__ import annotations

from collections.abc import Callable

from offboard.baselines.indi import INDIController
from offboard.baselines.px4 import PX4Controller
from offboard.baselines.se3 import SE3Controller
from offboard.control import LyapunovController

CONTROLLERS: dict[str, Callable[..., object]] = {
    "lyapunov": LyapunovController,
    "se3": SE3Controller,
    "indi": INDIController,
    "px4": PX4Controller,
}
"""Name -> class, each built as ``cls(nominal_vehicle, rate_hz=...)``."""


def build_controller(name: str, nominal_vehicle, rate_hz: float):
    """A fresh controller ``name`` (one of CONTROLLERS) for ``nominal_vehicle``."""
    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}: choose one of {', '.join(CONTROLLERS)}")
    return CONTROLLERS[name](nominal_vehicle, rate_hz=rate_hz)
