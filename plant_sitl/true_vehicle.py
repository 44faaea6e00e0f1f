"""The simulated ("truth") vehicle, read from a TOML description file.

The [vehicle] table uses the keys of the controller's nominal file; [drag], [slung_load] and
[sensors] are the plant's own. ``load_vehicle_model()`` with no path gives the paper's AR.Drone
2.0 (``plant_sitl/vehicles/ardrone2.toml``). The description itself (``VehicleModel``) lives in
the pure ``plant_sitl.vehicle_model``; this module reads files into it.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from plant_sitl.vehicle_model import (
    GRAVITY_M_S2,
    DragModel,
    SensorNoise,
    SlungLoadModel,
    VehicleModel,
)

__all__ = [
    "GRAVITY_M_S2",
    "DragModel",
    "SlungLoadModel",
    "VehicleModel",
    "load_vehicle_model",
    "parse_vehicle_model",
]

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
