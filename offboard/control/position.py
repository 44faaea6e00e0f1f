"""Position tracking law in the body frame (Eqs. 5-10, 17), thrust extraction (Eqs. 27, 33) and the
saturation Remark 4 asks for, with the first and second derivatives of u_t that omega_d needs.

Pure float-tuple math; see ``vec``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from .vec import Mat3, Vec3, cross, mattvec

GRAVITY_M_S2 = 9.81
"""Standard gravity (m/s²), along +z NED: the one value the offboard uses (control, prediction)."""


class PositionOutput(NamedTuple):
    """u_t (Eq. 27) with its derivatives, the thrust of Eq. 33 and which limits were active."""

    u_t: Vec3
    u_t_d: Vec3
    u_t_dd: Vec3
    theta: Vec3
    theta_d: Vec3
    theta_dd: Vec3
    thrust_n: float
    tilt_saturated: bool
    thrust_saturated: bool


def _gain3(Kp: Mat3, a: Vec3, Kv: Mat3, b: Vec3, Ke: Mat3, c: Vec3) -> Vec3:
    """-(Kp a + Kv b + Ke c)."""
    return (
        -(Kp[0] * a[0] + Kp[1] * a[1] + Kp[2] * a[2] + Kv[0] * b[0] + Kv[1] * b[1] + Kv[2] * b[2]
          + Ke[0] * c[0] + Ke[1] * c[1] + Ke[2] * c[2]),
        -(Kp[3] * a[0] + Kp[4] * a[1] + Kp[5] * a[2] + Kv[3] * b[0] + Kv[4] * b[1] + Kv[5] * b[2]
          + Ke[3] * c[0] + Ke[4] * c[1] + Ke[5] * c[2]),
        -(Kp[6] * a[0] + Kp[7] * a[1] + Kp[8] * a[2] + Kv[6] * b[0] + Kv[7] * b[1] + Kv[8] * b[2]
          + Ke[6] * c[0] + Ke[7] * c[1] + Ke[8] * c[2]),
    )  # fmt: skip


def position_control(
    K_p: Mat3,
    K_v: Mat3,
    K_eta: Mat3,
    R: Mat3,
    w: Vec3,
    w_dot: Vec3,
    e_p: Vec3,
    e_v_ned: Vec3,
    eta: Vec3,
    a_ned: Vec3,
    jerk_ned: Vec3,
    a_d: Vec3,
    jerk_d: Vec3,
    snap_d: Vec3,
    mass_kg: float,
    thrust_max_n: float,
    tilt_max_rad: float,
    theta3_min: float,
    d_ned: Vec3 = (0.0, 0.0, 0.0),
) -> PositionOutput:
    """u* of Eq. 10, u_t = u* + T/m e3 of Eq. 27 and T of Eq. 33, saturated.

    Eq. 10 with e_v = v - v_d in the body frame reads u* = R^T a_fb, a_fb = -(K_p e_p + K_v R e_v
    + K_eta eta), so ``e_v_ned`` = R e_v. ``a_ned`` and ``jerk_ned`` are the vehicle's inertial
    acceleration and jerk (measured or modelled): d/dt u* = -w x u* + R^T a_fb' and
    d²/dt² u* = -w' x u* - w x u*' - w x (R^T a_fb') + R^T a_fb''.

    Saturation (Remark 4, conventions note 8): the horizontal part (u1, u2) is scaled so that it
    stays within sin(tilt_max) |theta|; then the + root of Eq. 33, s = sqrt(|theta|² - u1² - u2²),
    is real and at least cos(tilt_max) |theta| > 0 (Lemma 1), and T = m (s - u3) is clipped to
    [0, T_max]. u_t = (u1, u2, s) does not depend on u3, so the thrust clip leaves R_d alone.
    The reference's theta = g e3 - p_d'' keeps theta_3 >= theta3_min, so |theta| > 0 always.

    ``d_ned``: an estimate of the external acceleration (m/s², NED: a load, a thrust loss, wind;
    ``LyapunovController``'s disturbance feed-forward), taken as constant: theta = g e3 + d - p_d''
    is what the thrust must balance. Zero gives the paper's law.
    """
    a_fb = _gain3(K_p, e_p, K_v, e_v_ned, K_eta, eta)
    e_a = (a_ned[0] - a_d[0], a_ned[1] - a_d[1], a_ned[2] - a_d[2])
    a_fb_d = _gain3(K_p, e_v_ned, K_v, e_a, K_eta, e_p)
    e_j = (jerk_ned[0] - jerk_d[0], jerk_ned[1] - jerk_d[1], jerk_ned[2] - jerk_d[2])
    a_fb_dd = _gain3(K_p, e_a, K_v, e_j, K_eta, e_v_ned)

    u = mattvec(R, a_fb)
    r1 = mattvec(R, a_fb_d)
    c = cross(w, u)
    u_d = (r1[0] - c[0], r1[1] - c[1], r1[2] - c[2])
    r2 = mattvec(R, a_fb_dd)
    c1 = cross(w_dot, u)
    c2 = cross(w, u_d)
    c3 = cross(w, r1)
    u_dd = (
        r2[0] - c1[0] - c2[0] - c3[0],
        r2[1] - c1[1] - c2[1] - c3[1],
        r2[2] - c1[2] - c2[2] - c3[2],
    )

    theta3 = GRAVITY_M_S2 + d_ned[2] - a_d[2]
    if theta3 >= theta3_min:
        theta = (d_ned[0] - a_d[0], d_ned[1] - a_d[1], theta3)
        theta_d = (-jerk_d[0], -jerk_d[1], -jerk_d[2])
        theta_dd = (-snap_d[0], -snap_d[1], -snap_d[2])
    else:
        theta = (d_ned[0] - a_d[0], d_ned[1] - a_d[1], theta3_min)
        theta_d = (-jerk_d[0], -jerk_d[1], 0.0)
        theta_dd = (-snap_d[0], -snap_d[1], 0.0)
    th2 = theta[0] * theta[0] + theta[1] * theta[1] + theta[2] * theta[2]

    u1, u2 = u[0], u[1]
    u1_d, u2_d, u1_dd, u2_dd = u_d[0], u_d[1], u_dd[0], u_dd[1]
    h2 = u1 * u1 + u2 * u2
    h_max = math.sin(tilt_max_rad) * math.sqrt(th2)
    tilt_saturated = h2 > h_max * h_max
    if tilt_saturated:
        # Radial clip; the derivatives are scaled alike (the clip factor is treated as constant).
        k = h_max / math.sqrt(h2)
        u1, u2, u1_d, u2_d, u1_dd, u2_dd = (k * u1, k * u2, k * u1_d, k * u2_d, k * u1_dd,
                                            k * u2_dd)  # fmt: skip
        h2 = u1 * u1 + u2 * u2
    s = math.sqrt(max(th2 - h2, 0.0))
    s_d = (theta[0] * theta_d[0] + theta[1] * theta_d[1] + theta[2] * theta_d[2]
           - u1 * u1_d - u2 * u2_d) / s  # fmt: skip
    s_dd = (theta_d[0] * theta_d[0] + theta_d[1] * theta_d[1] + theta_d[2] * theta_d[2]
            + theta[0] * theta_dd[0] + theta[1] * theta_dd[1] + theta[2] * theta_dd[2]
            - u1_d * u1_d - u2_d * u2_d - u1 * u1_dd - u2 * u2_dd - s_d * s_d) / s  # fmt: skip

    thrust = mass_kg * (s - u[2])
    thrust_saturated = False
    if thrust > thrust_max_n:
        thrust, thrust_saturated = thrust_max_n, True
    elif thrust < 0.0:
        thrust, thrust_saturated = 0.0, True
    return PositionOutput(
        (u1, u2, s),
        (u1_d, u2_d, s_d),
        (u1_dd, u2_dd, s_dd),
        theta,
        theta_d,
        theta_dd,
        thrust,
        tilt_saturated,
        thrust_saturated,
    )
