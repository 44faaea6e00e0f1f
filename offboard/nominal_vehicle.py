"""The nominal vehicle the controller assumes, read from a TOML description file.

The description itself (``NominalVehicle``, ``PAPER_VEHICLE``) lives in the pure
``offboard.control.vehicle``; this module reads files into it."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from offboard.control.vehicle import PAPER_VEHICLE, NominalVehicle

__all__ = ["PAPER_VEHICLE", "NominalVehicle", "load_vehicle"]


def _parse(data: dict, origin: str) -> NominalVehicle:
    try:
        v = data["vehicle"]
        sensors = data.get("sensors", {})
        inertia = tuple(float(x) for x in v["inertia_kg_m2"])
        if len(inertia) != 3:
            raise ValueError("inertia_kg_m2 must list 3 values (Jxx, Jyy, Jzz)")
        return NominalVehicle(
            name=str(v.get("name", Path(origin).stem)),
            mass_kg=float(v["mass_kg"]),
            inertia_kg_m2=inertia,  # type: ignore[arg-type]
            arm_length_m=float(v["arm_length_m"]),
            c_d_m=float(v["c_d_m"]),
            motor_thrust_max_n=float(v["motor_thrust_max_n"]),
            motor_time_constant_s=float(v.get("motor_time_constant_s", 0.0)),
            gyro_noise_rad_s=float(sensors.get("gyro_rad_s", 0.007)),
            accel_noise_m_s2=float(sensors.get("accel_m_s2", 0.04)),
            velocity_noise_m_s=float(sensors.get("velocity_m_s", 0.05)),
        )
    except KeyError as exc:
        raise ValueError(f"{origin}: missing key {exc} in the [vehicle] table") from exc
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{origin}: {exc}") from exc


def load_vehicle(path: str | Path | None = None) -> NominalVehicle:
    """Read a vehicle description file; None gives the paper's AR.Drone 2.0."""
    if path is None:
        text = resources.files("offboard").joinpath("vehicles/ardrone2.toml").read_text()
        return _parse(tomllib.loads(text), "ardrone2.toml")
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(
            f"vehicle file {p} not found: pass the path of a TOML file with a [vehicle] table"
        )
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p}: not valid TOML ({exc})") from exc
    return _parse(data, str(p))
