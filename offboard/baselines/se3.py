"""The geometric tracking controller on SE(3) of Lee, Leok and McClamroch (2010), a baseline.

T. Lee, M. Leok, N. H. McClamroch, "Geometric tracking control of a quadrotor UAV on SE(3)",
49th IEEE Conference on Decision and Control, 2010, Eqs. (15)-(19). Their frames are ours
(NED inertial, e3 down; FRD body, thrust along -b3), so the law carries over as written:

    e_x = x - x_d,  e_v = v - v_d
    A = -k_x e_x - k_v e_v - m g e3 + m a_d,   f = -A . R e3                      (15)
    b3_d = -A / |A|,  b2_d = b3_d x b1_c / |b3_d x b1_c|,  R_d = [b2_d x b3_d, b2_d, b3_d]
    e_R = vee(R_d^T R - R^T R_d) / 2,  e_W = W - R^T R_d W_d                       (10, 11)
    M = -k_R e_R - k_W e_W + W x J W - J (hat(W) R^T R_d W_d - R^T R_d W_d_dot)     (16)

with b1_c = (cos psi_d, sin psi_d, 0). W_d and W_d_dot are those of the flat reference
(R_d of the reference alone, the error terms' derivatives neglected, as implementations do):
differentiated numerically over +-H_S of its Taylor expansion in jerk, snap and the yaw's
derivatives. No integral action (the 2010 law has none).

Tuning (``SE3Gains``), by pole placement on the error dynamics the law makes linear: position
m e_x'' = -k_x e_x - k_v e_v, so k_x = m omega_x^2, k_v = 2 zeta_x omega_x m; attitude (small
errors) J e_R'' = -k_R e_R - k_W e_W, so k_R = J omega_R^2, k_W = 2 zeta_R omega_R J, per axis.
omega_x = 3 rad/s, zeta_x = 0.9; omega_R = 15 rad/s, zeta_R = 0.8: the attitude loop five times
faster than the position loop, within the AR.Drone's torque (the paper's gains put the
position poles near 1-3 rad/s). Lee et al.'s own gains, per unit of their vehicle's mass and
inertia (m = 4.34 kg, J = diag(0.082, 0.0845, 0.1377): k_x = 16 m, k_v = 5.6 m, k_R = 8.81,
k_W = 2.54), fly the paper's figure-8 at 179 mm RMSE here: their attitude loop, damped at
zeta 1.5, has a pole at 2.4 rad/s, slower than their 4 rad/s position loop.
Pure: numpy in, numpy out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offboard.control.types import Command, Reference, State
from quadlink.cascade import rotation_of as rotation_from_q

GRAVITY_M_S2 = 9.81
E3 = np.array([0.0, 0.0, 1.0])
H_S = 1e-3
"""Half-step (s) of the reference's numerical derivatives."""
LEE_INERTIA_KG_M2 = (0.082, 0.0845, 0.1377)
__all__ = ["SE3Controller", "SE3Gains", "desired_rotation", "q_from_rotation", "rotation_from_q"]


@dataclass(frozen=True)
class SE3Gains:
    """The closed-loop poles the gains place (module docstring): natural frequencies (rad/s)
    and damping of the position and attitude error dynamics."""

    omega_x_rad_s: float = 3.0
    zeta_x: float = 0.9
    omega_R_rad_s: float = 15.0
    zeta_R: float = 0.8

    @classmethod
    def lee_2010(cls) -> SE3Gains:
        """Lee et al.'s published gains, normalised by their vehicle's mass and inertia (roll
        axis; module docstring)."""
        w_x, w_R = math.sqrt(16.0), math.sqrt(8.81 / LEE_INERTIA_KG_M2[0])
        return cls(w_x, 5.6 / (2 * w_x), w_R, 2.54 / LEE_INERTIA_KG_M2[0] / (2 * w_R))


@dataclass(frozen=True)
class SE3Diagnostics:
    """The last update's desired attitude (scalar last) and rates, for logs."""

    q_d: np.ndarray
    omega_d: np.ndarray


@dataclass(frozen=True)
class _AttitudeErrors:
    f: float
    R_d: np.ndarray
    W_d: np.ndarray
    W_d_dot: np.ndarray
    RtRd: np.ndarray
    e_R: np.ndarray
    e_W: np.ndarray


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _vee(S: np.ndarray) -> np.ndarray:
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def q_from_rotation(R: np.ndarray) -> np.ndarray:
    """Scalar-last quaternion of a rotation matrix (w >= 0)."""
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = math.copysign(
        math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0, R[2, 1] - R[1, 2]
    )
    y = math.copysign(
        math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0, R[0, 2] - R[2, 0]
    )
    z = math.copysign(
        math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0, R[1, 0] - R[0, 1]
    )
    return np.array([x, y, z, w])


def desired_rotation(A: np.ndarray, yaw: float) -> np.ndarray:
    """R_d of Eq. (15)'s thrust vector ``A`` (N, NED) and the heading ``yaw``."""
    b3 = -A / np.linalg.norm(A)
    b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    b2 = np.cross(b3, b1c)
    b2 /= np.linalg.norm(b2)
    return np.column_stack([np.cross(b2, b3), b2, b3])


class SE3Controller:
    """Lee et al.'s geometric controller for ``vehicle`` (a ``NominalVehicle``); the same
    ``update(t, State, Reference) -> Command`` as ``LyapunovController``."""

    def __init__(self, vehicle, rate_hz: float = 100.0, gains: SE3Gains | None = None) -> None:
        self.vehicle = vehicle
        self.rate_hz = rate_hz
        g = gains or SE3Gains()
        self.m = float(vehicle.mass_kg)
        J = np.asarray(vehicle.inertia_kg_m2, dtype=float)
        self.J = np.diag(J)
        self.k_x = self.m * g.omega_x_rad_s**2
        self.k_v = 2.0 * g.zeta_x * g.omega_x_rad_s * self.m
        self.k_R = J * g.omega_R_rad_s**2
        self.k_W = 2.0 * g.zeta_R * g.omega_R_rad_s * J
        self.thrust_max_n = float(vehicle.thrust_max_n)
        self.torque_max_nm = np.asarray(vehicle.torque_max_nm, dtype=float)
        self._diag = SE3Diagnostics(np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(3))

    def _reference_rotation(self, ref: Reference, h: float) -> np.ndarray:
        """R_d of the flat reference alone at t + h (Taylor in jerk, snap, yaw rates)."""
        a = ref.a + ref.jerk * h + ref.snap * (h * h / 2.0)
        yaw = ref.yaw + ref.yaw_rate * h + ref.yaw_acc * (h * h / 2.0)
        return desired_rotation(self.m * a - self.m * GRAVITY_M_S2 * E3, yaw)

    def _reference_rates(self, ref: Reference) -> tuple[np.ndarray, np.ndarray]:
        """W_d and W_d_dot of the flat reference, central differences over +-H_S."""
        R = [self._reference_rotation(ref, k * H_S) for k in (-1, 0, 1)]
        w_minus = _vee(R[0].T @ R[1] - np.eye(3)) / H_S
        w_plus = _vee(R[1].T @ R[2] - np.eye(3)) / H_S
        return (w_minus + w_plus) / 2.0, (w_plus - w_minus) / H_S

    def update(self, t: float, state: State, ref: Reference) -> Command:
        """One control step (Eqs. (15)-(16), module docstring); thrust within [0, T_max] and
        torques within the mixer's maxima, ``saturated`` when clipped."""
        R = rotation_from_q(state.q)
        W = state.w_body
        e_x, e_v = state.p_ned - ref.p, R @ state.v_body - ref.v
        A = -self.k_x * e_x - self.k_v * e_v - self.m * GRAVITY_M_S2 * E3 + self.m * ref.a
        att = self._attitude_errors(A, R, W, ref)
        M = (-self.k_R * att.e_R - self.k_W * att.e_W + np.cross(W, self.J @ W)
             - self.J @ (_hat(W) @ att.RtRd @ att.W_d - att.RtRd @ att.W_d_dot))  # fmt: skip
        return self._command(att, M)

    def _attitude_errors(self, A: np.ndarray, R: np.ndarray, W: np.ndarray, ref: Reference):
        """Eq. (15)'s thrust and R_d for the thrust vector ``A``, the reference's rates, and
        the errors of Eqs. (10)-(11)."""
        R_d = desired_rotation(A, ref.yaw)
        W_d, W_d_dot = self._reference_rates(ref)
        RtRd = R.T @ R_d
        return _AttitudeErrors(
            f=float(-A @ (R @ E3)), R_d=R_d, W_d=W_d, W_d_dot=W_d_dot, RtRd=RtRd,
            e_R=_vee(R_d.T @ R - R.T @ R_d) / 2.0, e_W=W - RtRd @ W_d,
        )  # fmt: skip

    def _command(self, att: _AttitudeErrors, M: np.ndarray) -> Command:
        """The thrust and torque within the vehicle's limits; the diagnostics kept."""
        thrust = min(max(att.f, 0.0), self.thrust_max_n)
        torque = np.clip(M, -self.torque_max_nm, self.torque_max_nm)
        saturated = thrust != att.f or bool(np.any(torque != M))
        self._diag = SE3Diagnostics(q_from_rotation(att.R_d), att.W_d)
        return Command(thrust, torque, saturated)

    def diagnostics(self) -> SE3Diagnostics:
        """The last update's desired attitude and rates."""
        return self._diag
