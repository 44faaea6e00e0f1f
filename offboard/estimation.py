"""The estimator of a flight, set up once for both loops: the ``offboard`` process and the
in-process simulation (``tools.sim_estimators``) build their ``EstimatorSetup`` here.

What differs between the two is only where the sensor noise and motor-lag figures come from,
and each caller says it: the offboard takes its nominal vehicle file's (:func:`offboard_estimator`),
the simulation the true vehicle file's ``[sensors]`` table and motor time constant (the filter
is tuned for the sensors the vehicle carries). Pure: no I/O.
"""

from __future__ import annotations

from estimators.actuators import MixerGeometry
from estimators.common import Estimator
from estimators.registry import DEFAULT_ESTIMATOR, ESTIMATOR_NAMES, EstimatorSetup, make_estimator
from offboard.control.vehicle import NominalVehicle

__all__ = ["DEFAULT_ESTIMATOR", "ESTIMATOR_NAMES", "estimator_setup", "offboard_estimator"]


def estimator_setup(
    vehicle: NominalVehicle,
    imu_rate_hz: float,
    *,
    gyro_noise_rad_s: float,
    accel_noise_m_s2: float,
    velocity_noise_m_s: float,
    motor_time_constant_s: float,
    external_force: bool = True,
) -> EstimatorSetup:
    """The estimators' parameters: the nominal ``vehicle``'s inertia, mass and mixer, with the
    noise and motor-lag figures given.

    Parameters
    ----------
    vehicle : NominalVehicle
        The vehicle the controller assumes: inertia (kg·m², body FRD), mass (kg), arm length
        and drag-to-thrust ratio (m) and motor maximum (N) of its mixer.
    imu_rate_hz : float
        The IMU samples' rate (Hz), the control rate.
    gyro_noise_rad_s, accel_noise_m_s2, velocity_noise_m_s : float
        Per-sample noise standard deviations of the gyro (rad/s), the accelerometer (m/s²) and
        the NED velocity (m/s) the filters are tuned for.
    motor_time_constant_s : float
        The motors' first-order time constant (s; 0: thrust follows the command at once).
    external_force : bool
        Whether the EKF also estimates the external acceleration (``EstimatorSetup``).

    Returns
    -------
    EstimatorSetup
        For ``estimators.registry.make_estimator``.

    Raises
    ------
    ValueError
        A figure not finite or out of range (``EstimatorSetup``).
    """
    return EstimatorSetup(
        J=vehicle.J,
        mass_kg=vehicle.mass_kg,
        imu_rate_hz=imu_rate_hz,
        gyro_noise_rad_s=gyro_noise_rad_s,
        accel_noise_m_s2=accel_noise_m_s2,
        motor_time_constant_s=motor_time_constant_s,
        mixer=MixerGeometry(vehicle.arm_length_m, vehicle.c_d_m, vehicle.motor_thrust_max_n),
        velocity_noise_m_s=velocity_noise_m_s,
        external_force=external_force,
    )


def offboard_estimator(name: str, vehicle: NominalVehicle, imu_rate_hz: float) -> Estimator:
    """A fresh estimator ``name`` (``ekf``, ``px4`` or ``fd``) for the ``offboard`` process:
    everything from the nominal ``vehicle`` (its description file's ``[sensors]`` noise and
    ``motor_time_constant_s``, the offboard knowing nothing else of the vehicle), at the
    HIGHRES_IMU rate the offboard asks for (Hz), with the external-force filter.

    Raises
    ------
    ValueError
        An unknown ``name``, or figures out of range.
    """
    setup = estimator_setup(
        vehicle,
        imu_rate_hz,
        gyro_noise_rad_s=vehicle.gyro_noise_rad_s,
        accel_noise_m_s2=vehicle.accel_noise_m_s2,
        velocity_noise_m_s=vehicle.velocity_noise_m_s,
        motor_time_constant_s=vehicle.motor_time_constant_s,
    )
    return make_estimator(name, setup)
