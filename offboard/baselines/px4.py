"""A PX4-style cascade as a baseline: PX4's loops (``quadlink.cascade``) flying the reference.

The structure a PX4 flies, and the simulated vehicle's own loops fly: position P, velocity PID
with anti-windup, the tilt-prioritised quaternion attitude P of Brescianini, Hehn and D'Andrea
(2013), body-rate PID; the reference's velocity and acceleration fed forward into the velocity
and acceleration setpoints, its heading rate into the rate setpoint (as a PX4 takes a
trajectory setpoint: no roll or pitch rate feed-forward). ``quadlink.cascade`` states the math.

Tuning (``PX4_BASELINE_POLES``), by pole placement on the same bandwidths as the SE(3)
baseline (``offboard.baselines.se3``): position loop omega 3 rad/s, zeta 0.9; attitude loop
omega 15 rad/s, zeta 0.8; the integrators add a real pole each, at omega / 6 (0.5 and
2.5 rad/s: a load is taken up in a few seconds, the overshoot a PI adds kept small), which
``CascadeGains.from_poles`` turns into P and PI gains. Limits: 35 degrees of tilt, the
vehicle's thrust and torque. The D terms are zero (the poles above assume none), as PX4's
default for the vertical loop. Pure: numpy in, numpy out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offboard.control.types import Command, Reference, State
from quadlink.cascade import (
    AttitudeControl,
    CascadeGains,
    PositionControl,
    RateControl,
    attitude_of_thrust,
    rotation_of,
)

PX4_BASELINE_POLES = (3.0, 0.9, 0.5, 15.0, 0.8, 2.5)
"""(omega_x, zeta_x, pole_x, omega_R, zeta_R, pole_R) of ``CascadeGains.from_poles``."""


def baseline_gains() -> CascadeGains:
    """The baseline's gains (module docstring)."""
    return CascadeGains.from_poles(*PX4_BASELINE_POLES, tilt_max_rad=math.radians(35.0))


@dataclass(frozen=True)
class PX4Diagnostics:
    """The last update's attitude setpoint (scalar last) and body-rate setpoint."""

    q_d: np.ndarray
    omega_d: np.ndarray


class PX4Controller:
    """The cascade for ``vehicle`` (a ``NominalVehicle``); ``LyapunovController``'s API."""

    def __init__(self, vehicle, rate_hz: float = 100.0, gains: CascadeGains | None = None):
        self.vehicle = vehicle
        self.rate_hz = float(rate_hz)
        self.gains = gains or baseline_gains()
        self.position = PositionControl(self.gains, float(vehicle.mass_kg),
                                        float(vehicle.thrust_max_n))  # fmt: skip
        self.attitude = AttitudeControl(self.gains)
        self.rates = RateControl(self.gains, np.asarray(vehicle.inertia_kg_m2, dtype=float),
                                 np.asarray(vehicle.torque_max_nm, dtype=float))  # fmt: skip
        self._t_last: float | None = None
        self._diag = PX4Diagnostics(np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))

    def _dt(self, t: float) -> float:
        """The step since the last update, within [0, 5 periods] (one period at the first)."""
        period = 1.0 / self.rate_hz
        dt = period if self._t_last is None else min(max(t - self._t_last, 0.0), 5 * period)
        self._t_last = t
        return dt

    def update(self, t: float, state: State, ref: Reference) -> Command:
        """One step of the cascade (module docstring); thrust and torques within the vehicle's
        limits, ``saturated`` when a bound clipped the demand."""
        dt = self._dt(t)
        R = rotation_of(state.q)
        v_ned = R @ state.v_body
        a_ned = None
        if state.v_dot_body is not None:
            a_ned = R @ (state.v_dot_body + np.cross(state.w_body, state.v_body))
        f_ned = self.position.update(dt, ref.p, ref.v, ref.a, state.p_ned, v_ned, a_ned)
        q_d = attitude_of_thrust(f_ned, ref.yaw)
        w_sp = self.attitude.rate_setpoint(state.q, q_d, ref.yaw_rate)
        torque, rate_sat = self.rates.update(dt, w_sp, state.w_body, state.w_dot_body)
        thrust = float(np.linalg.norm(f_ned))
        self._diag = PX4Diagnostics(q_d, w_sp)
        thrust_sat = thrust >= self.position.thrust_max_n
        return Command(thrust, torque, rate_sat or thrust_sat)

    def diagnostics(self) -> PX4Diagnostics:
        """The last update's attitude and rate setpoints."""
        return self._diag
