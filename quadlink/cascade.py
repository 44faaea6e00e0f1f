"""PX4's multicopter cascade, pure: position P, velocity PID, tilt-prioritised attitude P, rate PID.

One implementation of what a PX4 does with an OFFBOARD setpoint, for whoever needs it: the
offboard's PX4-style baseline (``offboard.baselines.px4``) and the simulated vehicle's own
loops. The structure is PX4's ``PositionControl``, ``AttitudeControl`` and ``RateControl``
(written here from their documented behaviour, in this project's frames: NED, body FRD,
scalar-last quaternions, SI units; the gains in SI where PX4 normalises by the hover thrust):

    v_sp = k_p (p_sp - p) + v_ff                       position P, speed bounded
    a_sp = k_v e_v + k_i int(e_v) - k_d a + a_ff       velocity PID, e_v = v_sp - v
    f = m (a_sp - g e3)                                the thrust vector, N; the climb first:
                                                       tilt and thrust bounded, the integral
                                                       not grown into what the bounds cut
    q_d = q(b3_d = -f/|f|, yaw_sp)
    w_sp = k_att * 2 vec(q^-1 q_d') + R^T e3 yaw_rate  attitude P after Brescianini and
                                                       D'Andrea (2013): the thrust axis first,
                                                       the heading weighted by ``yaw_weight``
    tau = J (k_w e_w + k_wi int(e_w) - k_wd w_dot)     rate PID, e_w = w_sp - w, integral
                                                       frozen on a saturated axis

Brescianini, Hehn, D'Andrea, "Nonlinear quadrocopter attitude control", ETH Zurich technical
report, 2013: the reduced attitude (the shortest rotation taking the current thrust axis to
the desired one) is tracked first, the remaining rotation about the thrust axis scaled by a
weight in [0, 1], because roll and pitch act on the thrust direction at once while yaw authority
is the weakest.

Gains by pole placement (:meth:`CascadeGains.from_poles`): a P loop around a PI loop around a
double integrator has the characteristic polynomial s^3 + k_v s^2 + (k_v k_p + k_i) s + k_i k_p,
the same for position/velocity and attitude/rate (small angles); placing its roots at a damped
pair (omega, zeta) and a real pole p gives k_v = 2 zeta omega + p and k_p the larger root of
k_v k_p^2 - (omega^2 + 2 zeta omega p) k_p + omega^2 p = 0, k_i = omega^2 p / k_p.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

GRAVITY_M_S2 = 9.81
_E3 = np.array([0.0, 0.0, 1.0])


def _triple(x) -> tuple[float, float, float]:
    a = np.broadcast_to(np.asarray(x, dtype=float), (3,))
    return (float(a[0]), float(a[1]), float(a[2]))


def cascade_pi_gains(omega_rad_s: float, zeta: float, pole_rad_s: float) -> tuple[float, ...]:
    """``(k_outer, k_inner, k_inner_i)`` of a P loop around a PI loop around a double integrator
    whose closed loop has roots at ``omega`` and ``zeta`` and at ``-pole`` (module docstring).
    Raises ValueError where no real gains place them (the integrator pole too fast)."""
    if min(omega_rad_s, zeta, pole_rad_s) <= 0.0:
        raise ValueError("omega, zeta and the integrator pole must be positive")
    k_in = 2.0 * zeta * omega_rad_s + pole_rad_s
    b = omega_rad_s**2 + 2.0 * zeta * omega_rad_s * pole_rad_s
    disc = b * b - 4.0 * k_in * omega_rad_s**2 * pole_rad_s
    if disc < 0.0:
        raise ValueError(
            f"no P-PI gains place a pole at {pole_rad_s} rad/s with omega {omega_rad_s} rad/s "
            f"and zeta {zeta}: choose a slower integrator pole"
        )
    k_out = (b + math.sqrt(disc)) / (2.0 * k_in)
    return k_out, k_in, omega_rad_s**2 * pole_rad_s / k_out


@dataclass(frozen=True)
class CascadeGains:
    """Gains and limits of the cascade (SI; PX4's parameter in brackets). Per-axis tuples are
    (x, y, z) for the position loops (x and y share PX4's XY parameters) and (roll, pitch,
    yaw) for the attitude and rate loops."""

    pos_p_per_s: tuple[float, float, float] = (0.95, 0.95, 1.0)  # [MPC_XY_P, MPC_Z_P]
    vel_p_per_s: tuple[float, float, float] = (1.8, 1.8, 4.0)  # [MPC_XY/Z_VEL_P_ACC]
    vel_i_per_s2: tuple[float, float, float] = (0.4, 0.4, 2.0)  # [MPC_XY/Z_VEL_I_ACC]
    vel_d: tuple[float, float, float] = (0.2, 0.2, 0.0)  # [MPC_XY/Z_VEL_D_ACC]
    v_xy_max_m_s: float = 12.0  # [MPC_XY_VEL_MAX]
    v_up_max_m_s: float = 3.0  # [MPC_Z_VEL_MAX_UP]
    v_down_max_m_s: float = 1.5  # [MPC_Z_VEL_MAX_DN]
    a_xy_max_m_s2: float = math.inf  # horizontal acceleration demand bound [MPC_ACC_HOR]
    a_z_max_m_s2: float = math.inf  # vertical acceleration demand bound [MPC_ACC_UP/DOWN_MAX]
    tilt_max_rad: float = math.radians(45.0)  # [MPC_TILTMAX_AIR, in degrees there]
    thrust_min_frac: float = 0.1  # least thrust, as a fraction of the weight [MPC_THR_MIN]
    att_p_per_s: tuple[float, float, float] = (6.5, 6.5, 2.8)  # [MC_ROLL_P, MC_PITCH_P, MC_YAW_P]
    yaw_weight: float = 0.4  # [MC_YAW_WEIGHT]
    rate_max_rad_s: tuple[float, float, float] = (3.84, 3.84, 3.49)  # [MC_ROLLRATE_MAX, ...]
    rate_p_per_s: tuple[float, float, float] = (20.0, 20.0, 10.0)  # [MC_ROLLRATE_P, ...]
    rate_i_per_s2: tuple[float, float, float] = (40.0, 40.0, 20.0)  # [MC_ROLLRATE_I, ...]
    rate_d: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [MC_ROLLRATE_D, ...]
    rate_int_max_rad_s2: tuple[float, float, float] = (30.0, 30.0, 30.0)  # [MC_RR_INT_LIM, ...]

    def __post_init__(self) -> None:
        for name in ("pos_p_per_s", "vel_p_per_s", "vel_i_per_s2", "vel_d", "att_p_per_s",
                     "rate_max_rad_s", "rate_p_per_s", "rate_i_per_s2", "rate_d",
                     "rate_int_max_rad_s2"):  # fmt: skip
            value = _triple(getattr(self, name))
            if not all(math.isfinite(v) and v >= 0.0 for v in value):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
            object.__setattr__(self, name, value)
        if not 0.0 <= self.yaw_weight <= 1.0:
            raise ValueError(f"yaw_weight must be in [0, 1], got {self.yaw_weight}")
        if not 0.0 < self.tilt_max_rad < math.pi / 2:
            raise ValueError(f"tilt_max_rad must be in (0, pi/2), got {self.tilt_max_rad}")

    @classmethod
    def from_poles(
        cls,
        omega_x_rad_s: float,
        zeta_x: float,
        pole_x_rad_s: float,
        omega_R_rad_s: float,
        zeta_R: float,
        pole_R_rad_s: float,
        **limits,
    ) -> CascadeGains:
        """Gains that place the position and attitude loops' poles (module docstring); the
        derivative gains zero, ``limits`` the other fields."""
        k_p, k_v, k_i = cascade_pi_gains(omega_x_rad_s, zeta_x, pole_x_rad_s)
        k_att, k_w, k_wi = cascade_pi_gains(omega_R_rad_s, zeta_R, pole_R_rad_s)
        return cls(pos_p_per_s=(k_p,) * 3, vel_p_per_s=(k_v,) * 3, vel_i_per_s2=(k_i,) * 3,
                   vel_d=(0.0,) * 3, att_p_per_s=(k_att,) * 3, rate_p_per_s=(k_w,) * 3,
                   rate_i_per_s2=(k_wi,) * 3, rate_d=(0.0,) * 3, **limits)  # fmt: skip


# --- quaternions, scalar last, body FRD to NED ------------------------------------------------
def q_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a b`` of scalar-last quaternions (``b`` applied first)."""
    av, aw, bv, bw = a[:3], a[3], b[:3], b[3]
    v = aw * bv + bw * av + np.cross(av, bv)
    return np.array([v[0], v[1], v[2], aw * bw - av @ bv])


def q_conjugate(q: np.ndarray) -> np.ndarray:
    """The inverse of a unit scalar-last quaternion."""
    return np.array([-q[0], -q[1], -q[2], q[3]])


def rotation_of(q: np.ndarray) -> np.ndarray:
    """Body-to-NED rotation matrix of a scalar-last quaternion (normalised here)."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


def q_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The shortest rotation taking unit vector ``u`` to unit vector ``v`` (scalar last); about
    an axis normal to ``u`` when they are opposite."""
    c = float(u @ v)
    if c < -1.0 + 1e-9:
        axis = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return np.array([axis[0], axis[1], axis[2], 0.0])
    xyz = np.cross(u, v)
    q = np.array([xyz[0], xyz[1], xyz[2], 1.0 + c])
    return q / np.linalg.norm(q)


def attitude_of_thrust(f_ned: np.ndarray, yaw_rad: float) -> np.ndarray:
    """The attitude (scalar last) whose -b3 points along the thrust vector ``f_ned`` and whose
    heading is ``yaw_rad``: b2 normal to b3 and to the heading's direction."""
    b3 = -f_ned / np.linalg.norm(f_ned)
    b2 = np.cross(b3, [math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    b2 /= np.linalg.norm(b2)
    R = np.column_stack([np.cross(b2, b3), b2, b3])
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    if w > 0.1:
        q = np.array([(R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w),
                      (R[1, 0] - R[0, 1]) / (4 * w), w])  # fmt: skip
    else:  # near a half turn: from the largest diagonal element
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(max(0.0, 1.0 + R[i, i] - R[j, j] - R[k, k])) * 2.0
        q = np.zeros(4)
        q[i], q[j], q[k] = s / 4.0, (R[j, i] + R[i, j]) / s, (R[k, i] + R[i, k]) / s
        q[3] = (R[k, j] - R[j, k]) / s
    return q / np.linalg.norm(q)


# --- the loops ----------------------------------------------------------------------------------
@dataclass
class PositionControl:
    """Position P and velocity PID to a thrust vector (module docstring), with the integral's
    anti-windup; ``mass_kg`` and ``thrust_max_n`` the vehicle's."""

    gains: CascadeGains
    mass_kg: float
    thrust_max_n: float
    v_int_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """The velocity integral (acceleration, m/s², NED)."""

    def reset(self) -> None:
        """Forget the integral (a new flight, or a mode the loop did not fly)."""
        self.v_int_m_s2 = np.zeros(3)

    def velocity_setpoint(self, p_sp: np.ndarray, v_ff: np.ndarray, p_ned: np.ndarray):
        """v_sp = k_p (p_sp - p) + v_ff, bounded; a NaN position component is not held (its
        velocity is the demand) and a NaN velocity is no feed-forward."""
        g = self.gains
        err = np.where(np.isnan(p_sp), 0.0, p_sp - p_ned)
        v_sp = np.asarray(g.pos_p_per_s) * err + np.nan_to_num(v_ff)
        n_xy = math.hypot(v_sp[0], v_sp[1])
        if n_xy > g.v_xy_max_m_s:
            v_sp[:2] *= g.v_xy_max_m_s / n_xy
        v_sp[2] = min(max(v_sp[2], -g.v_up_max_m_s), g.v_down_max_m_s)
        return v_sp

    def update(
        self,
        dt_s: float,
        p_sp: np.ndarray,
        v_ff: np.ndarray,
        a_ff: np.ndarray,
        p_ned: np.ndarray,
        v_ned: np.ndarray,
        a_ned: np.ndarray | None = None,
    ) -> np.ndarray:
        """The thrust vector ``f_ned`` (N; the thrust is its norm, along -b3) for the setpoint,
        NaN components as :meth:`velocity_setpoint` (a NaN ``a_ff`` is no feed-forward);
        ``a_ned`` the measured acceleration for the D term (None: no D term)."""
        g, m = self.gains, self.mass_kg
        p_sp, p_ned = np.asarray(p_sp, dtype=float), np.asarray(p_ned, dtype=float)
        v_ned = np.asarray(v_ned, dtype=float)
        e_v = self.velocity_setpoint(p_sp, np.asarray(v_ff, dtype=float), p_ned) - v_ned
        a_sp = np.asarray(g.vel_p_per_s) * e_v + self.v_int_m_s2
        a_sp = a_sp + np.nan_to_num(np.asarray(a_ff, dtype=float))
        if a_ned is not None:
            a_sp = a_sp - np.asarray(g.vel_d) * np.asarray(a_ned, dtype=float)
        n_xy = math.hypot(a_sp[0], a_sp[1])
        if n_xy > g.a_xy_max_m_s2:
            a_sp[:2] *= g.a_xy_max_m_s2 / n_xy
        a_sp[2] = min(max(a_sp[2], -g.a_z_max_m_s2), g.a_z_max_m_s2)
        f_ned = self._limited(m * (a_sp - GRAVITY_M_S2 * _E3))
        self._integrate(dt_s, e_v, a_sp, f_ned / m + GRAVITY_M_S2 * _E3)
        return f_ned

    def _limited(self, f_ned: np.ndarray) -> np.ndarray:
        """The climb first: the upward thrust within [thrust_min, thrust_max], then the
        horizontal within the tilt bound and what the maximum thrust leaves."""
        g = self.gains
        weight = self.mass_kg * GRAVITY_M_S2
        f_up = min(max(-f_ned[2], g.thrust_min_frac * weight), self.thrust_max_n)
        xy_max = min(f_up * math.tan(g.tilt_max_rad),
                     math.sqrt(max(self.thrust_max_n**2 - f_up**2, 0.0)))  # fmt: skip
        f_xy = f_ned[:2].copy()
        n = math.hypot(f_xy[0], f_xy[1])
        if n > xy_max:
            f_xy *= xy_max / n
        return np.array([f_xy[0], f_xy[1], -f_up])

    def _integrate(self, dt_s: float, e_v: np.ndarray, a_sp: np.ndarray, a_lim: np.ndarray):
        """Velocity integral with anti-windup by conditional integration: no component grows
        while a bound cuts the demand in the direction its error pushes (PX4 back-calculates
        horizontally instead; clamping cannot drive the integral away from the push it holds);
        the whole bounded by g."""
        d = np.asarray(self.gains.vel_i_per_s2) * e_v
        d[(a_sp - a_lim) * e_v > 1e-12] = 0.0
        self.v_int_m_s2 = np.clip(self.v_int_m_s2 + d * dt_s, -GRAVITY_M_S2, GRAVITY_M_S2)


@dataclass
class AttitudeControl:
    """Tilt-prioritised quaternion attitude P to a body-rate setpoint (module docstring)."""

    gains: CascadeGains

    def rate_setpoint(
        self, q: np.ndarray, q_sp: np.ndarray, yaw_rate_ff_rad_s: float = 0.0
    ) -> np.ndarray:
        """``w_sp`` (rad/s, body FRD) turning attitude ``q`` towards ``q_sp`` (scalar last): the
        thrust axis at the full gain, the heading's share weighted by ``yaw_weight``; plus a
        heading rate ``yaw_rate_ff_rad_s`` about NED down, bounded per axis."""
        g = self.gains
        q = np.asarray(q, dtype=float) / np.linalg.norm(q)
        q_sp = np.asarray(q_sp, dtype=float) / np.linalg.norm(q_sp)
        R = rotation_of(q)
        z_now, z_sp = R[:, 2], rotation_of(q_sp)[:, 2]
        q_red = q_multiply(q_between(z_now, z_sp), q)  # the thrust axis turned, heading kept
        q_mix = q_multiply(q_conjugate(q_red), q_sp)  # what is left: about the thrust axis
        if q_mix[3] < 0.0:
            q_mix = -q_mix
        angle = 2.0 * math.atan2(q_mix[2], q_mix[3]) * g.yaw_weight
        q_goal = q_multiply(q_red, np.array([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]))
        q_err = q_multiply(q_conjugate(q), q_goal)
        if q_err[3] < 0.0:
            q_err = -q_err
        w_sp = np.asarray(g.att_p_per_s) * 2.0 * q_err[:3]
        w_sp = w_sp + R[2, :] * yaw_rate_ff_rad_s  # NED down in the body frame
        rate_max = np.asarray(g.rate_max_rad_s)
        return np.clip(w_sp, -rate_max, rate_max)


@dataclass
class RateControl:
    """Body-rate PID to a torque (module docstring): ``inertia_kg_m2`` the principal inertia,
    ``torque_max_nm`` the mixer's bound per axis."""

    gains: CascadeGains
    inertia_kg_m2: np.ndarray
    torque_max_nm: np.ndarray
    w_int_rad_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    """The rate integral (angular acceleration, rad/s², body FRD)."""

    def __post_init__(self) -> None:
        self.inertia_kg_m2 = np.asarray(self.inertia_kg_m2, dtype=float).reshape(3)
        self.torque_max_nm = np.asarray(self.torque_max_nm, dtype=float).reshape(3)

    def reset(self) -> None:
        """Forget the integral."""
        self.w_int_rad_s2 = np.zeros(3)

    def update(
        self,
        dt_s: float,
        w_sp: np.ndarray,
        w_body: np.ndarray,
        w_dot_body: np.ndarray | None = None,
    ) -> tuple[np.ndarray, bool]:
        """``(torque_nm, saturated)`` for the rate setpoint; ``w_dot_body`` the measured
        angular acceleration for the D term (None: none). The integral does not grow on an
        axis whose torque is at its bound in the error's direction (PX4's saturation flags)."""
        g = self.gains
        e_w = np.asarray(w_sp, dtype=float) - np.asarray(w_body, dtype=float)
        alpha = np.asarray(g.rate_p_per_s) * e_w + self.w_int_rad_s2
        if w_dot_body is not None:
            alpha = alpha - np.asarray(g.rate_d) * np.asarray(w_dot_body, dtype=float)
        torque = self.inertia_kg_m2 * alpha
        limited = np.clip(torque, -self.torque_max_nm, self.torque_max_nm)
        pushing = (torque - limited) * e_w > 0.0
        d = np.where(pushing, 0.0, np.asarray(g.rate_i_per_s2) * e_w) * dt_s
        lim = np.asarray(g.rate_int_max_rad_s2)
        self.w_int_rad_s2 = np.clip(self.w_int_rad_s2 + d, -lim, lim)
        return limited, bool(np.any(limited != torque))
