"""The vehicle's own flight control loops: PX4's cascade, in small (pure math, no I/O).

position -> velocity -> acceleration -> thrust vector and attitude -> body rates -> torque, as
PX4's ``PositionControl`` and ``AttitudeControl``: a P position loop into a P velocity loop
with feed-forwards, a thrust vector with a bounded tilt, and a PD attitude loop (its D term
being the body-rate loop). They fly the built-in modes (hold, take-off, return, descent) and
the OFFBOARD setpoints PX4 takes from MAVLink (position/velocity/acceleration targets, an
attitude with thrust, body rates with thrust), from the vehicle's own sensor estimate. Not the
paper's controller on purpose: the failsafe must not share a bug with the controller it backs
up. Gains and limits are :class:`FailsafeGains`, exposed as parameters under PX4's names
(``plant_sitl.params``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from plant_sitl.rotation import rotation_matrix, yaw_from_quat
from plant_sitl.vehicle_model import GRAVITY_M_S2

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
    """SET_ATTITUDE_TARGET as PX4 takes it: a scalar-last attitude (body FRD to NED), or body
    rates when ``q`` is None; normalised collective thrust in [0, 1]."""

    thrust: float
    q: tuple[float, float, float, float] | None = None
    w_body_rad_s: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass
class _Heading:
    yaw_rad: float = 0.0


class BuiltinAutopilot:
    """The loops; ``mass_kg`` and ``inertia_kg_m2`` are the vehicle's own (the plant knows what
    it is). :meth:`engage` / :meth:`update` fly a hold or a descent from where the vehicle is;
    :meth:`track` any :class:`Setpoint`, :meth:`track_attitude` an :class:`AttitudeSetpoint`."""

    def __init__(
        self,
        mass_kg: float,
        inertia_kg_m2: np.ndarray,
        thrust_max_n: float,
        torque_max_nm: np.ndarray,
        gains: FailsafeGains | None = None,
    ) -> None:
        self.mass_kg = float(mass_kg)
        self.J = np.diag(np.asarray(inertia_kg_m2, dtype=float).reshape(3))
        self.thrust_max_n = float(thrust_max_n)
        self.torque_max_nm = np.asarray(torque_max_nm, dtype=float).reshape(3)
        self.gains = gains or FailsafeGains()
        self.landing = True
        self.setpoint = Setpoint()
        self._heading = _Heading()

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
        """Eq. of PX4's position loop: v = k_p (p_sp - p) + v_ff, bounded (horizontal norm,
        climb and descent rates)."""
        g = self.gains
        p_sp, v_ff = np.array(sp.p_ned, dtype=float), np.array(sp.v_ned, dtype=float)
        err = np.where(np.isnan(p_sp), 0.0, p_sp - np.asarray(p_ned, dtype=float))
        v_des = g.k_p_per_s * err + np.nan_to_num(v_ff)
        n_xy = float(np.hypot(v_des[0], v_des[1]))
        if n_xy > g.v_xy_max_m_s:
            v_des[:2] *= g.v_xy_max_m_s / n_xy
        v_des[2] = float(np.clip(v_des[2], -g.v_up_max_m_s, g.v_down_max_m_s))
        return v_des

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
        g = self.gains
        v_des = self.velocity_demand(sp, p_ned)
        a_ff = np.nan_to_num(np.array(sp.a_ned, dtype=float))
        a_des = np.clip(
            g.k_v_per_s * (v_des - np.asarray(v_ned, dtype=float)) + a_ff,
            -g.a_max_m_s2,
            g.a_max_m_s2,
        )
        yaw_rate = sp.yaw_rate_rad_s if math.isfinite(sp.yaw_rate_rad_s) else 0.0
        if math.isfinite(sp.yaw_rad):
            yaw_d = sp.yaw_rad
        else:
            self._heading.yaw_rad += yaw_rate * dt_s
            yaw_d = self._heading.yaw_rad
        thrust_n, R_d = self._thrust_vector(a_des, yaw_d, q)
        return thrust_n, self._attitude(R_d, q, w_body, np.array([0.0, 0.0, yaw_rate]))

    def track_attitude(
        self, sp: AttitudeSetpoint, q: np.ndarray, w_body: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """``(thrust_n, torque_nm)`` for an attitude (with body-rate feed-forward) or, with
        ``sp.q`` None, a body-rate setpoint; thrust = ``sp.thrust`` * maximum thrust."""
        thrust_n = float(np.clip(sp.thrust, 0.0, 1.0)) * self.thrust_max_n
        w_d = np.asarray(sp.w_body_rad_s, dtype=float)
        if sp.q is None:
            g = self.gains
            k_rate = 2.0 * g.zeta_att * g.omega_att_rad_s
            alpha = k_rate * (w_d - np.asarray(w_body, dtype=float))
            return thrust_n, np.clip(self.J @ alpha, -self.torque_max_nm, self.torque_max_nm)
        return thrust_n, self._attitude(rotation_matrix(np.asarray(sp.q)), q, w_body, w_d)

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

    def _thrust_vector(
        self, a_des: np.ndarray, yaw_d: float, q: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """Thrust along -b3: f = m (a - g e3), its tilt bounded; returns the thrust projected on
        the current body axis and the desired attitude with heading ``yaw_d``."""
        g = self.gains
        f_ned = self.mass_kg * (a_des - np.array([0.0, 0.0, GRAVITY_M_S2]))
        f_up = max(-f_ned[2], 0.1 * self.mass_kg * GRAVITY_M_S2)
        f_xy = f_ned[:2]
        xy_max = f_up * np.tan(g.tilt_max_rad)
        n = float(np.hypot(*f_xy))
        if n > xy_max:
            f_xy = f_xy * (xy_max / n)
        f_ned = np.array([f_xy[0], f_xy[1], -f_up])
        b3_d = -f_ned / np.linalg.norm(f_ned)
        c = np.array([np.cos(yaw_d), np.sin(yaw_d), 0.0])
        b2_d = np.cross(b3_d, c)
        b2_d /= np.linalg.norm(b2_d)
        R_d = np.column_stack([np.cross(b2_d, b3_d), b2_d, b3_d])
        R = rotation_matrix(q)
        thrust_n = float(np.clip(-f_ned @ R[:, 2], 0.0, self.thrust_max_n))
        return thrust_n, R_d

    def _attitude(
        self, R_d: np.ndarray, q: np.ndarray, w_body: np.ndarray, w_ff: np.ndarray
    ) -> np.ndarray:
        """PD attitude loop on SO(3) with a body-rate feed-forward: torque = J alpha."""
        g = self.gains
        R = rotation_matrix(q)
        E = 0.5 * (R_d.T @ R - R.T @ R_d)
        e_R = np.array([E[2, 1], E[0, 2], E[1, 0]])
        wn = g.omega_att_rad_s
        w = np.asarray(w_body, dtype=float)
        alpha = -(wn * wn) * e_R - 2.0 * g.zeta_att * wn * (w - w_ff)
        return np.clip(self.J @ alpha, -self.torque_max_nm, self.torque_max_nm)
