"""The simulated vehicle (pure math): rigid body, motors, mixer, ground, drag, slung load, sensors.

The MAVLink server is built on this API; the plant never imports the offboard side.
"""

from plant_sitl.dynamics import (
    NO_PERTURBATIONS,
    PAPER_INERTIA_SCALES,
    PAPER_MIXER_BIAS_N,
    PAPER_SLUNG_LOADS_KG,
    Perturbations,
    Quadrotor,
    TruthState,
)
from plant_sitl.mixer import mix, mixer_matrix, unmix
from plant_sitl.sensors import SensorModel, SensorNoise, SensorSample
from plant_sitl.true_vehicle import GRAVITY_M_S2, VehicleModel, load_vehicle_model

__all__ = [
    "GRAVITY_M_S2",
    "NO_PERTURBATIONS",
    "PAPER_INERTIA_SCALES",
    "PAPER_MIXER_BIAS_N",
    "PAPER_SLUNG_LOADS_KG",
    "Perturbations",
    "Quadrotor",
    "SensorModel",
    "SensorNoise",
    "SensorSample",
    "TruthState",
    "VehicleModel",
    "load_vehicle_model",
    "mix",
    "mixer_matrix",
    "unmix",
]
