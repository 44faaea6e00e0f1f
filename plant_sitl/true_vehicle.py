"""The simulated ("truth") vehicle, read from a TOML description file.

The [vehicle] table uses the keys of the controller's nominal file; [drag], [slung_load] and
[sensors] are the plant's own. ``load_vehicle_model()`` with no path gives the paper's AR.Drone
2.0 (``plant_sitl/vehicles/ardrone2.toml``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from plant_sitl.sensors import SensorNoise

GRAVITY_M_S2 = 9.81

_TABLES: dict[str, tuple[str, ...]] = {
    "vehicle": (
        "name",
        "mass_kg",
        "inertia_kg_m2",
        "arm_length_m",
        "c_d_m",
        "motor_thrust_max_n",
        "motor_time_constant_s",
    ),
    "drag": ("rotor_linear_n_s_m", "body_quadratic_n_s2_m2"),
    "slung_load": (
        "cable_length_m",
        "cable_stiffness_n_m",
        "cable_damping_n_s_m",
        "ground_friction",
        "ground_friction_speed_m_s",
    ),
    "sensors": (
        "position_m",
        "velocity_m_s",
        "attitude_rad",
        "gyro_rad_s",
        "accel_m_s2",
        "gyro_bias_rad_s",
        "accel_bias_m_s2",
    ),
}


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
class VehicleModel:
    """Rigid body, motors (Eq. 64 mixer with per-motor limit and lag), drag, load and sensors."""

    name: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    arm_length_m: float
    c_d_m: float
    motor_thrust_max_n: float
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

    @property
    def thrust_max_n(self) -> float:
        """T_max = 4 T_i,max, the MAVLink normalisation of collective thrust."""
        return 4.0 * self.motor_thrust_max_n

    @property
    def torque_max_nm(self) -> np.ndarray:
        """(tau_x,max, tau_y,max, tau_z,max) = (2 l, 2 l, 2 c_d) T_i,max, MAVLink normalisation."""
        t = self.motor_thrust_max_n
        return np.array([2 * self.arm_length_m * t, 2 * self.arm_length_m * t, 2 * self.c_d_m * t])


def parse_vehicle_model(data: dict, origin: str) -> VehicleModel:
    """Build a VehicleModel from parsed TOML ``data``; ``origin`` names the file in errors."""
    hint = "see plant_sitl/vehicles/ardrone2.toml for a complete file"
    for table, keys in _TABLES.items():
        if not isinstance(data.get(table), dict):
            raise ValueError(f"{origin}: missing table [{table}] ({hint})")
        unknown = sorted(set(data[table]) - set(keys))
        if unknown:
            raise ValueError(
                f"{origin}: unknown key(s) {', '.join(unknown)} in [{table}]; "
                f"allowed: {', '.join(keys)}"
            )
        missing = [k for k in keys if k not in data[table]]
        if missing:
            raise ValueError(f"{origin}: missing key(s) {', '.join(missing)} in [{table}] ({hint})")
    unknown_tables = sorted(set(data) - set(_TABLES))
    if unknown_tables:
        raise ValueError(
            f"{origin}: unknown table(s) {', '.join(unknown_tables)}; allowed: {', '.join(_TABLES)}"
        )
    v, d, s, n = (data[t] for t in ("vehicle", "drag", "slung_load", "sensors"))
    try:
        return VehicleModel(
            name=str(v["name"]),
            mass_kg=v["mass_kg"],
            inertia_kg_m2=v["inertia_kg_m2"],
            arm_length_m=v["arm_length_m"],
            c_d_m=v["c_d_m"],
            motor_thrust_max_n=v["motor_thrust_max_n"],
            motor_time_constant_s=v["motor_time_constant_s"],
            drag=DragModel(**d),
            slung_load=SlungLoadModel(**s),
            sensors=SensorNoise(**n),
        )
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{origin}: {exc}") from exc


def load_vehicle_model(path: str | Path | None = None) -> VehicleModel:
    """Read a plant vehicle file; None gives the packaged AR.Drone 2.0."""
    if path is None:
        ref = resources.files("plant_sitl").joinpath("vehicles/ardrone2.toml")
        return parse_vehicle_model(
            tomllib.loads(ref.read_text()), "plant_sitl/vehicles/ardrone2.toml"
        )
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(
            f"vehicle file {p} not found: pass a TOML file with [vehicle], [drag], [slung_load] "
            "and [sensors] tables (plant_sitl/vehicles/ardrone2.toml is an example)"
        )
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p}: not valid TOML ({exc}); fix the syntax at the place shown") from exc
    return parse_vehicle_model(data, str(p))
