"""The simulated ("truth") vehicle's description: rigid body, motors, drag, slung load and
sensor noise, validated; no file behind it (``plant_sitl.true_vehicle`` reads files into it).
``plant_sitl.sensors`` draws samples with the noise described here."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadlink.actuators import Airframe

GRAVITY_M_S2 = 9.81


def _vec3(name: str, value) -> tuple[float, float, float]:
    try:
        out = tuple(float(v) for v in value)
    except TypeError as exc:
        raise ValueError(f"{name} must list 3 numbers, got {value!r}") from exc
    if len(out) != 3 or not all(math.isfinite(v) for v in out):
        raise ValueError(f"{name} must list 3 finite numbers, got {value!r}")
    return out  # type: ignore[return-value]


@dataclass(frozen=True)
class SensorNoise:
    """White-noise standard deviations (per sample) and constant biases of the sensor set."""

    position_m: float = 0.0
    velocity_m_s: float = 0.0
    attitude_rad: float = 0.0
    gyro_rad_s: float = 0.0
    accel_m_s2: float = 0.0
    gyro_bias_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias_m_s2: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("position_m", "velocity_m_s", "attitude_rad", "gyro_rad_s", "accel_m_s2"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"sensor noise {name} must be finite and >= 0, got {value}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "gyro_bias_rad_s", _vec3("gyro_bias_rad_s", self.gyro_bias_rad_s))
        object.__setattr__(self, "accel_bias_m_s2", _vec3("accel_bias_m_s2", self.accel_bias_m_s2))

    @classmethod
    def none(cls) -> SensorNoise:
        """Perfect sensors: no noise, no bias."""
        return cls()

    @classmethod
    def from_vehicle(cls, vehicle: VehicleModel) -> SensorNoise:
        """The figures of the vehicle file's [sensors] table."""
        return vehicle.sensors

    @property
    def sigmas(self) -> np.ndarray:
        """The 15 per-channel standard deviations: p, v, attitude, gyro, accel (3 each)."""
        per_sensor = (
            self.position_m,
            self.velocity_m_s,
            self.attitude_rad,
            self.gyro_rad_s,
            self.accel_m_s2,
        )
        return np.repeat(np.array(per_sensor), 3)

    @property
    def is_perfect(self) -> bool:
        """True when samples equal the truth exactly."""
        return not (np.any(self.sigmas) or any(self.gyro_bias_rad_s) or any(self.accel_bias_m_s2))


def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number, got {value!r}")
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number, got {value!r}") from exc
    ok = math.isfinite(value) and (value >= 0.0 if allow_zero else value > 0.0)
    if not ok:
        raise ValueError(
            f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}, got {value}"
        )
    return value


def _triple(name: str, value, allow_zero: bool = False) -> tuple[float, float, float]:
    if isinstance(value, str | bytes) or not hasattr(value, "__len__") or len(value) != 3:
        raise ValueError(f"{name} must list 3 numbers, got {value!r}")
    return tuple(_positive(f"{name}[{i}]", v, allow_zero) for i, v in enumerate(value))  # type: ignore[return-value]


@dataclass(frozen=True)
class DragModel:
    """Aerodynamic drag in body FRD: F = -d * v_body - c |v_body| v_body, per axis."""

    rotor_linear_n_s_m: tuple[float, float, float]
    body_quadratic_n_s2_m2: tuple[float, float, float]

    def __post_init__(self) -> None:
        for name in ("rotor_linear_n_s_m", "body_quadratic_n_s2_m2"):
            object.__setattr__(self, name, _triple(name, getattr(self, name), allow_zero=True))


@dataclass(frozen=True)
class SlungLoadModel:
    """Elastic cable of the slung load and friction of the load on the ground."""

    cable_length_m: float
    cable_stiffness_n_m: float
    cable_damping_n_s_m: float
    ground_friction: float
    ground_friction_speed_m_s: float

    def __post_init__(self) -> None:
        for name in ("cable_length_m", "cable_stiffness_n_m", "ground_friction_speed_m_s"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        for name in ("cable_damping_n_s_m", "ground_friction"):
            object.__setattr__(self, name, _positive(name, getattr(self, name), allow_zero=True))


@dataclass(frozen=True)
class VehicleModel(Airframe):
    """Rigid body, motors (Eq. 64 mixer with per-motor limit and lag), drag, load and sensors."""

    motor_time_constant_s: float
    drag: DragModel
    slung_load: SlungLoadModel
    sensors: SensorNoise

    def __post_init__(self) -> None:
        for name in ("mass_kg", "arm_length_m", "c_d_m", "motor_thrust_max_n"):
            object.__setattr__(self, name, _positive(name, getattr(self, name)))
        object.__setattr__(self, "inertia_kg_m2", _triple("inertia_kg_m2", self.inertia_kg_m2))
        object.__setattr__(
            self,
            "motor_time_constant_s",
            _positive("motor_time_constant_s", self.motor_time_constant_s, allow_zero=True),
        )

    @property
    def J(self) -> np.ndarray:
        """Inertia matrix (kg·m²), body FRD."""
        return np.diag(self.inertia_kg_m2)

    @property
    def hover_thrust_n(self) -> float:
        """Collective thrust m g that holds the vehicle in hover."""
        return self.mass_kg * GRAVITY_M_S2
