"""What the simulated vehicle does differently from the nominal one, and the air it flies in.

The paper's perturbations (Sec. 5.1: inertia, slung load, mixer bias) and the ones a campaign or
a comparison adds (mass, drag, wind and a gust, a thrust loss). Pure: numbers in, numbers out.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def finite_values(name: str, values: Sequence[float], size: int) -> list[float]:
    """``values`` as ``size`` floats; ValueError naming ``name`` if they are not that."""
    try:
        if type(values) is np.ndarray and values.dtype == np.float64 and values.ndim == 1:
            out = values.tolist()  # the common case (a command's array), without a loop
        else:
            out = [float(v) for v in values]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must list {size} numbers, got {values!r}") from exc
    if len(out) != size or not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name} must list {size} finite numbers, got {values!r}")
    return out


@dataclass(frozen=True)
class Perturbations:
    """Differences between the simulated vehicle and the nominal one (paper Sec. 5.1), and the
    air.

    ``wind_ned_m_s``: the air's steady velocity (m/s, NED); ``gust_ned_m_s``: the peak of a
    (1 - cos) gust added to it from ``gust_start_s`` over ``gust_duration_s`` (the shape of the
    certification standards' discrete gust). Wind pushes through the vehicle file's drag model,
    on the velocity relative to the air, so either switches drag on. ``thrust_loss``: the
    fraction of every motor's thrust lost from ``thrust_loss_start_s`` on (a battery sagging, a
    damaged propeller set; the commands and the motor limits stay as they were).
    ``com_offset_m``: where the centre of mass sits from the rotors' centre, in the rotor plane
    (m, body FRD x and y): the thrust then turns the body by T (y, -x, 0) N·m. ``motor_lag_scale``:
    the true motor time constant over the vehicle file's. ``cable_length_scale``: the slung
    load's cable over the vehicle file's.
    """

    inertia_scale: float = 1.0
    mass_scale: float = 1.0
    mixer_bias_n: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    slung_load_kg: float = 0.0
    drag: bool = False
    load_ground_contact: bool = True
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_start_s: float = 0.0
    gust_duration_s: float = 1.0
    thrust_loss: float = 0.0
    thrust_loss_start_s: float = 0.0
    com_offset_m: tuple[float, float] = (0.0, 0.0)
    motor_lag_scale: float = 1.0
    cable_length_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("inertia_scale", "mass_scale", "gust_duration_s", "cable_length_scale"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0 (1.0 = nominal), got {value}")
            object.__setattr__(self, name, value)
        load = float(self.slung_load_kg)
        if not (math.isfinite(load) and load >= 0.0):
            raise ValueError(f"slung_load_kg must be finite and >= 0 (0 = no load), got {load}")
        object.__setattr__(self, "slung_load_kg", load)
        bias = tuple(finite_values("mixer_bias_n", self.mixer_bias_n, 4))
        object.__setattr__(self, "mixer_bias_n", bias)
        for name in ("wind_ned_m_s", "gust_ned_m_s"):
            object.__setattr__(self, name, tuple(finite_values(name, getattr(self, name), 3)))
        offset = tuple(finite_values("com_offset_m", self.com_offset_m, 2))
        object.__setattr__(self, "com_offset_m", offset)
        lag = float(self.motor_lag_scale)
        if not (math.isfinite(lag) and lag >= 0.0):
            raise ValueError(f"motor_lag_scale must be finite and >= 0 (1.0 = nominal), got {lag}")
        object.__setattr__(self, "motor_lag_scale", lag)
        for name in ("gust_start_s", "thrust_loss_start_s"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0 (s of simulated time)")
            object.__setattr__(self, name, value)
        loss = float(self.thrust_loss)
        if not (math.isfinite(loss) and 0.0 <= loss < 1.0):
            raise ValueError(f"thrust_loss must be in [0, 1) (0.2 = 20 % lost), got {loss}")
        object.__setattr__(self, "thrust_loss", loss)
        for name in ("drag", "load_ground_contact"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")

    @property
    def windy(self) -> bool:
        """Whether the air moves at some time."""
        return any(self.wind_ned_m_s) or any(self.gust_ned_m_s)

    def wind_at(self, t_s: float) -> tuple[float, float, float]:
        """The air's velocity at ``t_s`` (m/s, NED): the steady wind plus the gust."""
        wx, wy, wz = self.wind_ned_m_s
        t = t_s - self.gust_start_s
        if 0.0 <= t <= self.gust_duration_s and any(self.gust_ned_m_s):
            k = 0.5 * (1.0 - math.cos(2.0 * math.pi * t / self.gust_duration_s))
            gx, gy, gz = self.gust_ned_m_s
            return (wx + k * gx, wy + k * gy, wz + k * gz)
        return (wx, wy, wz)

    def thrust_efficiency_at(self, t_s: float) -> float:
        """The fraction of each motor's thrust that acts at ``t_s``."""
        return 1.0 - self.thrust_loss if t_s >= self.thrust_loss_start_s else 1.0


NO_PERTURBATIONS = Perturbations()
