"""The vehicle's own built-in flight modes: hold position and controlled descent (AUTO.LAND).

They fly when the offboard has no control (offboard loss, a ground station asking for HOLD or
LAND), from the vehicle's own sensor estimate, like PX4's position controller: a velocity loop
over a thrust-vector attitude loop. Pure math, no I/O. Not the paper's controller on purpose:
the failsafe must not share a bug with the controller it backs up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant_sitl.rotation import rotation_matrix, yaw_from_quat
from plant_sitl.vehicle_model import GRAVITY_M_S2


@dataclass(frozen=True)
class FailsafeGains:
    """Gains and limits of the built-in modes (SI units)."""

    k_p_per_s: float = 1.0  # horizontal position -> velocity demand
    k_v_per_s: float = 2.5  # velocity error -> acceleration demand
    a_max_m_s2: float = 3.0  # acceleration demand bound
    tilt_max_rad: float = 0.35
    omega_att_rad_s: float = 12.0  # attitude loop natural frequency
    zeta_att: float = 0.8
    descent_rate_m_s: float = 0.7
    v_xy_max_m_s: float = 2.0


class BuiltinAutopilot:
    """Position hold or controlled descent with heading hold.

    ``mass_kg`` and ``inertia_kg_m2`` are the vehicle's own (the plant knows what it is)."""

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
        self._p_hold = np.zeros(3)
        self._yaw_hold = 0.0

    def engage(self, landing: bool, p_ned: np.ndarray, q: np.ndarray) -> None:
        """Start holding (``landing`` False) or descending (True) from the current estimate."""
        self.landing = bool(landing)
        self._p_hold = np.array(p_ned, dtype=float)
        self._yaw_hold = yaw_from_quat(q)

    def update(
        self, p_ned: np.ndarray, v_ned: np.ndarray, q: np.ndarray, w_body: np.ndarray
    ) -> tuple[float, np.ndarray]:
        """``(thrust_n, torque_nm)`` for the current estimate."""
        g = self.gains
        v_des = g.k_p_per_s * (self._p_hold - p_ned)
        n_xy = float(np.hypot(v_des[0], v_des[1]))
        if n_xy > g.v_xy_max_m_s:
            v_des[:2] *= g.v_xy_max_m_s / n_xy
        v_des[2] = g.descent_rate_m_s if self.landing else float(np.clip(v_des[2], -1.0, 1.0))
        a_des = np.clip(g.k_v_per_s * (v_des - v_ned), -g.a_max_m_s2, g.a_max_m_s2)
        # Thrust vector along -b3: f = m (a - g e3); bound its tilt from the vertical.
        f_ned = self.mass_kg * (a_des - np.array([0.0, 0.0, GRAVITY_M_S2]))
        f_up = max(-f_ned[2], 0.1 * self.mass_kg * GRAVITY_M_S2)
        f_xy = f_ned[:2]
        xy_max = f_up * np.tan(g.tilt_max_rad)
        n = float(np.hypot(*f_xy))
        if n > xy_max:
            f_xy = f_xy * (xy_max / n)
        f_ned = np.array([f_xy[0], f_xy[1], -f_up])
        b3_d = -f_ned / np.linalg.norm(f_ned)
        c = np.array([np.cos(self._yaw_hold), np.sin(self._yaw_hold), 0.0])
        b2_d = np.cross(b3_d, c)
        b2_d /= np.linalg.norm(b2_d)
        R_d = np.column_stack([np.cross(b2_d, b3_d), b2_d, b3_d])
        R = rotation_matrix(q)
        thrust_n = float(np.clip(-f_ned @ R[:, 2], 0.0, self.thrust_max_n))
        E = 0.5 * (R_d.T @ R - R.T @ R_d)
        e_R = np.array([E[2, 1], E[0, 2], E[1, 0]])
        wn = g.omega_att_rad_s
        alpha = -(wn * wn) * e_R - 2.0 * g.zeta_att * wn * np.asarray(w_body, dtype=float)
        torque_nm = np.clip(self.J @ alpha, -self.torque_max_nm, self.torque_max_nm)
        return thrust_n, torque_nm
