"""The vehicle's own flight control loops: PX4's cascade (``quadlink.cascade``), flown.

position -> velocity -> acceleration -> thrust vector and attitude -> body rates -> torque, as
PX4's ``PositionControl``, ``AttitudeControl`` and ``RateControl``: the one implementation the
offboard's PX4-style baseline flies too (``offboard.baselines.px4``). They fly the built-in
modes (hold, take-off, return, descent) and the OFFBOARD setpoints PX4 takes from MAVLink
(position/velocity/acceleration targets, an attitude with thrust, body rates with thrust), from
the vehicle's own sensor estimate. Not the paper's controller on purpose: the failsafe must not
share a bug with the controller it backs up. Gains and limits are :class:`FailsafeGains`,
exposed as parameters under PX4's names (``plant_sitl.params``): a P position loop into a P
velocity loop, and an attitude loop given as a natural frequency and damping, which
:func:`cascade_gains` turns into the cascade's attitude P and rate P (no integrators: the
vehicle flies its own model, and its holds must not wind up on the ground).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant_sitl.rotation import rotation_matrix, yaw_from_quat
from plant_sitl.vehicle_model import GRAVITY_M_S2
from quadlink.cascade import (
    AttitudeControl,
    CascadeGains,
    PositionControl,
    RateControl,
    attitude_of_thrust,
)

_NAN3 = (math.nan, math.nan, math.nan)


@dataclass(frozen=True)
class FailsafeGains:
    """Gains and limits of the built-in loops (SI units; PX4's parameter in brackets)."""

    k_p_per_s: float = 1.0  # position -> velocity [MPC_XY_P, MPC_Z_P]
    k_v_per_s: float = 2.5  # velocity error -> acceleration [MPC_XY_VEL_P_ACC]
    a_max_m_s2: float = 3.0  # acceleration demand bound [MPC_ACC_HOR]
    tilt_max_rad: float = 0.35  # [MPC_TILTMAX_AIR, in degrees there]
    omega_att_rad_s: float = 12.0  # attitude loop natural frequency
    zeta_att: float = 0.8  # attitude loop damping (the rate loop's gain with the above)
    descent_rate_m_s: float = 0.7  # [MPC_LAND_SPEED]
    v_xy_max_m_s: float = 2.0  # [MPC_XY_VEL_MAX]
    v_up_max_m_s: float = 1.0  # [MPC_Z_VEL_MAX_UP]
    v_down_max_m_s: float = 1.0  # [MPC_Z_VEL_MAX_DN]


RATE_MAX_RAD_S = 20.0
"""The rate setpoint's bound, rad/s (PX4's MC_*RATE_MAX, above anything the loops ask here)."""


def cascade_gains(g: FailsafeGains) -> CascadeGains:
    """The cascade's gains for the built-in loops: position P ``k_p``, velocity P ``k_v``,
    acceleration within ``a_max`` per axis, the tilt bound; the attitude P and rate P that make
    the small-angle attitude loop J e'' = -k_rate (e' + k_att e) the second-order one of
    ``omega_att`` and ``zeta_att`` (k_rate = 2 zeta omega, k_att = omega / (2 zeta)), the
    heading at the full gain; no integrators, no derivative terms. ``a_max`` bounds the
    horizontal demand's norm (PX4's MPC_ACC_HOR) and the vertical one."""
    k_rate = 2.0 * g.zeta_att * g.omega_att_rad_s
    k_att = g.omega_att_rad_s / (2.0 * g.zeta_att)
    return CascadeGains(
        pos_p_per_s=(g.k_p_per_s,) * 3, vel_p_per_s=(g.k_v_per_s,) * 3, vel_i_per_s2=(0.0,) * 3,
        vel_d=(0.0,) * 3, v_xy_max_m_s=g.v_xy_max_m_s, v_up_max_m_s=g.v_up_max_m_s,
        v_down_max_m_s=g.v_down_max_m_s, a_xy_max_m_s2=g.a_max_m_s2,
        a_z_max_m_s2=g.a_max_m_s2, tilt_max_rad=g.tilt_max_rad, att_p_per_s=(k_att,) * 3,
        yaw_weight=1.0, rate_max_rad_s=(RATE_MAX_RAD_S,) * 3, rate_p_per_s=(k_rate,) * 3,
        rate_i_per_s2=(0.0,) * 3, rate_d=(0.0,) * 3,
    )  # fmt: skip


@dataclass(frozen=True)
class Setpoint:
    """What the position loops track, NED, SI. A NaN position component is not held (the
    velocity there is the demand); NaN velocity and acceleration components are zero
    feed-forward; ``yaw_rad`` NaN keeps the heading the loops were engaged with, turning it
    at ``yaw_rate_rad_s``."""

    p_ned: tuple[float, float, float] = _NAN3
    v_ned: tuple[float, float, float] = _NAN3
    a_ned: tuple[float, float, float] = _NAN3
    yaw_rad: float = math.nan
    yaw_rate_rad_s: float = 0.0


@dataclass(frozen=True)
class AttitudeSetpoint:
    """An attitude or body-rate setpoint for the loops: a scalar-last attitude (body FRD to
    NED) with body-rate feed-forward ``w_body_rad_s`` (ArduCopter's) and a heading-rate
    feed-forward about NED down ``yaw_rate_rad_s`` (PX4's ``yaw_sp_move_rate``); or, with ``q``
    None, the body rates ``w_body_rad_s`` alone (a NaN axis holds its measured rate, as PX4's
    rate loop); normalised collective thrust in [0, 1]."""

    thrust: float
    q: tuple[float, float, float, float] | None = None
    w_body_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rate_rad_s: float = 0.0


@dataclass
class _Heading:
    yaw_rad: float = 0.0


class BuiltinAutopilot:
    """The loops; ``mass_kg`` and ``inertia_kg_m2`` are the vehicle's own (the plant knows what
    it is). :meth:`engage` / :meth:`update` fly a hold or a descent from where the vehicle is;
    :meth:`track` any :class:`Setpoint`, :meth:`track_attitude` an :class:`AttitudeSetpoint`.
    ``gains`` may be replaced at any time (a PARAM_SET): the cascade follows."""

    def __init__(
        self,
        mass_kg: float,
        inertia_kg_m2: np.ndarray,
        thrust_max_n: float,
        torque_max_nm: np.ndarray,
        gains: FailsafeGains | None = None,
    ) -> None:
        self.mass_kg = float(mass_kg)
        self.inertia_kg_m2 = np.asarray(inertia_kg_m2, dtype=float).reshape(3)
        self.thrust_max_n = float(thrust_max_n)
        self.torque_max_nm = np.asarray(torque_max_nm, dtype=float).reshape(3)
        self.gains = gains or FailsafeGains()
        self.landing = True
        self.setpoint = Setpoint()
        self._heading = _Heading()
        self._built_for: FailsafeGains | None = None

    def _loops(self) -> tuple[PositionControl, AttitudeControl, RateControl]:
        """The cascade for the current gains (rebuilt when they were replaced)."""
        if self._built_for is not self.gains:
            c = cascade_gains(self.gains)
            self._position = PositionControl(c, self.mass_kg, self.thrust_max_n)
            self._attitude = AttitudeControl(c)
            self._rates = RateControl(c, self.inertia_kg_m2, self.torque_max_nm)
            self._built_for = self.gains
        return self._position, self._attitude, self._rates

    # --- the built-in hold and descent ---------------------------------------------------------
    def engage(self, landing: bool, p_ned: np.ndarray, q: np.ndarray) -> None:
        """Start holding (``landing`` False) or descending (True) from the current estimate."""
        self.landing = bool(landing)
        x, y, z = (float(c) for c in p_ned)
        self.hold_heading(yaw_from_quat(q))
        if landing:
            self.setpoint = Setpoint((x, y, math.nan), (0.0, 0.0, self.gains.descent_rate_m_s))
        else:
            self.setpoint = Setpoint((x, y, z))

    def hold_heading(self, yaw_rad: float) -> None:
        """The heading a setpoint without a yaw keeps (turned by its yaw rate)."""
        self._heading = _Heading(float(yaw_rad))

    def update(
        self, p_ned: np.ndarray, v_ned: np.ndarray, q: np.ndarray, w_body: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """``(thrust_n, torque_nm)`` flying the engaged setpoint."""
        return self.track(self.setpoint, p_ned, v_ned, q, w_body)

    # --- the cascade ---------------------------------------------------------------------------
    def velocity_demand(self, sp: Setpoint, p_ned: np.ndarray) -> np.ndarray:
        """PX4's position loop: v = k_p (p_sp - p) + v_ff, bounded (horizontal norm, climb and
        descent rates); NaN components as :class:`Setpoint` says."""
        position, _, _ = self._loops()
        return position.velocity_setpoint(np.array(sp.p_ned, dtype=float),
                                          np.array(sp.v_ned, dtype=float),
                                          np.asarray(p_ned, dtype=float))  # fmt: skip

    def track(
        self,
        sp: Setpoint,
        p_ned: np.ndarray,
        v_ned: np.ndarray,
        q: np.ndarray,
        w_body: np.ndarray,
        dt_s: float = 0.0,
    ) -> tuple[float, np.ndarray]:
        """``(thrust_n, torque_nm)`` tracking a position/velocity/acceleration setpoint; a
        setpoint without a yaw turns the held heading by its yaw rate over ``dt_s``."""
        position, attitude, rates = self._loops()
        f_ned = position.update(dt_s, np.array(sp.p_ned, dtype=float),
                                np.array(sp.v_ned, dtype=float), np.array(sp.a_ned, dtype=float),
                                np.asarray(p_ned, dtype=float),
                                np.asarray(v_ned, dtype=float))  # fmt: skip
        yaw_rate = sp.yaw_rate_rad_s if math.isfinite(sp.yaw_rate_rad_s) else 0.0
        if math.isfinite(sp.yaw_rad):
            yaw_d = sp.yaw_rad
        else:
            self._heading.yaw_rad += yaw_rate * dt_s
            yaw_d = self._heading.yaw_rad
        q_d = attitude_of_thrust(f_ned, yaw_d)
        w_sp = attitude.rate_setpoint(np.asarray(q, dtype=float), q_d, yaw_rate)
        torque, _ = rates.update(dt_s, w_sp, np.asarray(w_body, dtype=float))
        R = rotation_matrix(q)
        thrust_n = float(np.clip(-f_ned @ R[:, 2], 0.0, self.thrust_max_n))
        return thrust_n, torque

    def track_attitude(
        self, sp: AttitudeSetpoint, q: np.ndarray, w_body: np.ndarray, dt_s: float = 0.0
    ) -> tuple[float, np.ndarray]:
        """``(thrust_n, torque_nm)`` for an attitude (the attitude loop's rates, plus its
        heading-rate and body-rate feed-forwards) or, with ``sp.q`` None, a body-rate setpoint
        (NaN axes: the measured rate); thrust = ``sp.thrust`` * maximum thrust."""
        _, attitude, rates = self._loops()
        thrust_n = float(np.clip(sp.thrust, 0.0, 1.0)) * self.thrust_max_n
        w_body = np.asarray(w_body, dtype=float)
        w_sp = np.asarray(sp.w_body_rad_s, dtype=float)
        w_sp = np.where(np.isnan(w_sp), w_body, w_sp)
        if sp.q is not None:
            w_sp = w_sp + attitude.rate_setpoint(np.asarray(q, dtype=float),
                                                 np.asarray(sp.q, dtype=float),
                                                 sp.yaw_rate_rad_s)  # fmt: skip
        torque, _ = rates.update(dt_s, w_sp, w_body)
        return thrust_n, torque

    def track_climb(
        self,
        q_d: tuple[float, float, float, float] | None,
        w_ff: tuple[float, float, float],
        climb_m_s: float,
        v_ned: np.ndarray,
        q: np.ndarray,
        w_body: np.ndarray,
    ) -> tuple[float, np.ndarray]:
        """``(thrust_n, torque_nm)`` for an attitude ``q_d`` (None: the body rates ``w_ff``
        alone) with a climb rate instead of a thrust (ArduCopter's SET_ATTITUDE_TARGET without
        GUID_OPTIONS bit 3): the vertical velocity loop sets the thrust, tilt-compensated."""
        g = self.gains
        a_down = g.k_v_per_s * (-float(climb_m_s) - float(v_ned[2]))
        a_down = float(np.clip(a_down, -g.a_max_m_s2, g.a_max_m_s2))
        cos_tilt = max(float(rotation_matrix(q)[2, 2]), 0.5)
        f_up = max(self.mass_kg * (GRAVITY_M_S2 - a_down), 0.1 * self.mass_kg * GRAVITY_M_S2)
        thrust = min(f_up / cos_tilt, self.thrust_max_n) / self.thrust_max_n
        return self.track_attitude(AttitudeSetpoint(thrust, q_d, tuple(w_ff)), q, w_body)
