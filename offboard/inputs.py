"""From a sensor sample to the controller's input, the first part of the one flight step
(``offboard.step``) the offboard and the in-process simulation (``tools.simulation``) both fly.
Pure."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from estimators.common import all_finite
from estimators.kinematics import v_body_from_ned, v_dot_body_from_imu
from offboard.control import Command, State
from offboard.telemetry import Telemetry

if TYPE_CHECKING:
    from estimators.common import Estimator


def state_from_telemetry(
    tel: Telemetry, estimator: Estimator | None, last_cmd: Command | None
) -> State:
    """The controller's State from one sample (``offboard.step.FlightStep.fly``): velocity
    rotated to body, rates from the gyro, v_dot from the accelerometer (Eq. 2 rearranged) unless
    an estimator gives w, w_dot and v_dot. When the estimator raises or returns something not
    finite, the sample falls back to the raw sensors (``w_dot_body`` None tells)."""
    v_b = v_body_from_ned(tel.q, tel.v_ned)
    if estimator is not None:
        torque = np.zeros(3) if last_cmd is None else last_cmd.torque_nm
        thrust = 0.0 if last_cmd is None else last_cmd.thrust_n
        try:
            est = estimator.update(
                tel.t_s, tel.gyro_rad_s, tel.accel_m_s2, tel.q, v_b, torque, thrust
            )
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):
            est = None  # a wild sample broke the filter's algebra: fly on the raw sensors
        if est is not None and all_finite(est.w_body, est.v_dot_body, est.w_dot_body):
            a_ext = est.a_ext_ned
            if a_ext is not None and not all_finite(a_ext):
                a_ext = None
            return State(tel.p_ned, v_b, tel.q, est.w_body, est.v_dot_body, est.w_dot_body,
                         a_ext)  # fmt: skip
    v_dot = v_dot_body_from_imu(tel.accel_m_s2, tel.gyro_rad_s, v_b, tel.q)
    return State(tel.p_ned, v_b, tel.q, tel.gyro_rad_s, v_dot, None)
