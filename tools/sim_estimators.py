"""The estimators of the in-process simulation: building one by name (``quad-sim --estimator``).

Both the simulation library (``tools.simulation``) and the estimator report
(``tools.estimator_report``) import this module; it imports neither of them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from estimators.common import Estimate, Estimator, EstimatorCounters
from estimators.registry import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES, EstimatorSetup, make_estimator
from offboard.estimation import estimator_setup as offboard_estimator_setup

if TYPE_CHECKING:
    from offboard.nominal_vehicle import NominalVehicle
    from plant_sitl.dynamics import TruthState
    from plant_sitl.true_vehicle import VehicleModel

__all__ = [
    "DEFAULT_ESTIMATOR",
    "SIM_ESTIMATORS",
    "TRUTH_ESTIMATOR",
    "TruthEstimator",
    "build_estimator",
    "estimator_setup",
]

TRUTH_ESTIMATOR = "truth"
"""``estimator`` value that feeds the controller the plant's true w, w_dot and v_dot."""

SIM_ESTIMATORS = (*ESTIMATOR_NAMES, TRUTH_ESTIMATOR)
"""Choices of ``quad-sim --estimator``."""


class TruthEstimator:
    """An Estimator-shaped feed of the plant's TRUE body rates, angular acceleration and body
    acceleration (``--estimator truth``, diagnosis only: no real vehicle has them).

    The simulation hands it the plant's truth with :meth:`observe` before each sample; its
    :meth:`update` ignores the sensor readings and returns that truth."""

    def __init__(self) -> None:
        self._truth: TruthState | None = None
        self._samples = 0

    def observe(self, truth: TruthState) -> None:
        """The plant's true state at the time of the next sample."""
        self._truth = truth

    def update(
        self,
        t_s: float,
        gyro_rad_s: np.ndarray,
        accel_m_s2: np.ndarray,
        q: np.ndarray,
        v_body: np.ndarray,
        torque_nm: np.ndarray,
        thrust_n: float,
    ) -> Estimate:
        """The observed truth at ``t_s`` (s); the readings and the command are not used."""
        tr = self._truth
        if tr is None or tr.t_s != t_s:
            raise RuntimeError(
                f"TruthEstimator: no truth observed for the sample at t = {t_s} s "
                "(call observe(truth) before each update)"
            )
        self._samples += 1
        return Estimate(tr.t_s, tr.w_body, tr.w_dot_body, tr.v_dot_body)

    @property
    def counters(self) -> EstimatorCounters:
        return EstimatorCounters(samples=self._samples)


def estimator_setup(
    truth_vehicle: VehicleModel,
    nominal_vehicle: NominalVehicle,
    rate_hz: float,
    external_force: bool = True,
) -> EstimatorSetup:
    """Estimator parameters in the simulation: ``offboard.estimation.estimator_setup`` (the
    one the ``offboard`` process uses) with the NOMINAL inertia, mass and mixer, the IMU at the
    control rate, and the noise and motor-lag figures of the TRUE vehicle file (its
    ``[sensors]`` table, whether or not the case switches the noise on, and its motor time
    constant), where the offboard takes its nominal file's; ``external_force`` as in
    ``EstimatorSetup`` (``offboard.controllers.uses_external_force`` says whether a controller
    needs it).

    Parameters
    ----------
    truth_vehicle : VehicleModel
        The plant's vehicle: gives the noise figures and the motor time constant.
    nominal_vehicle : NominalVehicle
        The controller's vehicle: gives the inertia, mass and mixer.
    rate_hz : float
        The IMU (control) rate, Hz.
    external_force : bool
        Whether the EKF estimates the external acceleration too.

    Returns
    -------
    EstimatorSetup
        For ``estimators.registry.make_estimator``.
    """
    sensors = truth_vehicle.sensors
    return offboard_estimator_setup(
        nominal_vehicle,
        rate_hz,
        gyro_noise_rad_s=sensors.gyro_rad_s,
        accel_noise_m_s2=sensors.accel_m_s2,
        velocity_noise_m_s=sensors.velocity_m_s,
        motor_time_constant_s=truth_vehicle.motor_time_constant_s,
        external_force=external_force,
    )


def build_estimator(
    name: str,
    truth_vehicle: VehicleModel,
    nominal_vehicle: NominalVehicle,
    rate_hz: float,
    external_force: bool = True,
) -> Estimator:
    """A fresh estimator ``name`` (one of ``SIM_ESTIMATORS``) for ``tools.simulation.simulate``:
    ``truth`` gives a :class:`TruthEstimator`; ``external_force`` as in ``EstimatorSetup``."""
    if name == TRUTH_ESTIMATOR:
        return TruthEstimator()
    if name not in ESTIMATOR_NAMES:
        raise ValueError(f"unknown estimator {name!r}: choose one of {', '.join(SIM_ESTIMATORS)}")
    setup = estimator_setup(truth_vehicle, nominal_vehicle, rate_hz, external_force)
    return make_estimator(name, setup)
