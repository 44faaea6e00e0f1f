"""The nominal vehicle the controller assumes, read from a TOML description file."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class NominalVehicle:
    """Rigid-body and actuator parameters of a quadrotor with the paper's X mixer (Eq. 64), and
    the IMU noise (per-sample standard deviations) the estimators are tuned for."""

    name: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    arm_length_m: float
    c_d_m: float
    motor_thrust_max_n: float
    motor_time_constant_s: float = 0.0
    gyro_noise_rad_s: float = 0.007
    accel_noise_m_s2: float = 0.04

    def __post_init__(self) -> None:
        values = (
            self.mass_kg,
            *self.inertia_kg_m2,
            self.arm_length_m,
            self.c_d_m,
            self.motor_thrust_max_n,
            self.gyro_noise_rad_s,
            self.accel_noise_m_s2,
        )
        if not all(math.isfinite(v) and v > 0 for v in values):
            raise ValueError(f"vehicle {self.name!r}: every parameter must be finite and > 0")
        if not (math.isfinite(self.motor_time_constant_s) and self.motor_time_constant_s >= 0):
            raise ValueError(f"vehicle {self.name!r}: motor_time_constant_s must be >= 0")

    @property
    def J(self) -> np.ndarray:
        """Inertia matrix (kg·m²)."""
        return np.diag(self.inertia_kg_m2)

    @property
    def thrust_max_n(self) -> float:
        """T_max = 4 T_i,max (DESIGN.md, MAVLink mapping)."""
        return 4.0 * self.motor_thrust_max_n

    @property
    def torque_max_nm(self) -> np.ndarray:
        """(tau_x,max, tau_y,max, tau_z,max) = (2 l, 2 l, 2 c_d) T_i,max."""
        t = self.motor_thrust_max_n
        return np.array([2 * self.arm_length_m * t, 2 * self.arm_length_m * t, 2 * self.c_d_m * t])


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


PAPER_VEHICLE = load_vehicle()
