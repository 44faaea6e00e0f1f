"""Desired attitude, angular velocity and angular acceleration from the position loop:
R_d of Eqs. 27-34 and omega_d, omega_d_dot of Eqs. 35-36 (Lemma 2).

All functions take and return plain float tuples (see ``vec``); vectors carry their first and
second time derivatives as separate arguments.
"""

from __future__ import annotations

import math

from .vec import Mat3, Vec3, cross, dot, from_columns, matmul, matvec, sub

E1: Vec3 = (1.0, 0.0, 0.0)
ZERO: Vec3 = (0.0, 0.0, 0.0)


def normalize_with_rates(a: Vec3, a_d: Vec3, a_dd: Vec3) -> tuple[Vec3, Vec3, Vec3]:
    """n = a/|a| and its first two time derivatives (d/dt (a/|a|) and d²/dt² (a/|a|) of Eq. 35).

    With r = |a|: n' = (a' - r' n)/r, n'' = (a'' - r'' n - 2 r' n')/r, r' = n.a' and
    r'' = n'.a' + n.a''.
    """
    r = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    inv = 1.0 / r
    n = (a[0] * inv, a[1] * inv, a[2] * inv)
    r_d = n[0] * a_d[0] + n[1] * a_d[1] + n[2] * a_d[2]
    n_d = ((a_d[0] - r_d * n[0]) * inv, (a_d[1] - r_d * n[1]) * inv, (a_d[2] - r_d * n[2]) * inv)
    r_dd = dot(n_d, a_d) + dot(n, a_dd)
    n_dd = (
        (a_dd[0] - r_dd * n[0] - 2.0 * r_d * n_d[0]) * inv,
        (a_dd[1] - r_dd * n[1] - 2.0 * r_d * n_d[1]) * inv,
        (a_dd[2] - r_dd * n[2] - 2.0 * r_d * n_d[2]) * inv,
    )
    return n, n_d, n_dd


def frame_with_rates(
    n: Vec3, n_d: Vec3, n_dd: Vec3, h: Vec3, h_d: Vec3, h_dd: Vec3
) -> tuple[Mat3, Vec3, Vec3]:
    """The rotation R = [x y n] of Eqs. 29 and 31, with y = n x h / |n x h| and x = y x n, and its
    body angular velocity w (R^T R' = [w x]) and acceleration w'.

    ``n`` is a unit vector with its derivatives; ``h`` fixes the free rotation about ``n`` (b_d for
    R_1, d_psi for R_2). From r_i . r_j' = -[w x]_ij: w_x = -n'.y, w_y = n'.x, w_z = -x.y', which
    for R_1 are Eq. 35's -W R_1^T d/dt(u_t/|u_t|) and the third component omega_13 = -b_1^T b_2'.
    """
    c = cross(n, h)
    c_d = (
        n_d[1] * h[2] - n_d[2] * h[1] + n[1] * h_d[2] - n[2] * h_d[1],
        n_d[2] * h[0] - n_d[0] * h[2] + n[2] * h_d[0] - n[0] * h_d[2],
        n_d[0] * h[1] - n_d[1] * h[0] + n[0] * h_d[1] - n[1] * h_d[0],
    )
    a = cross(n_dd, h)
    b = cross(n_d, h_d)
    e = cross(n, h_dd)
    c_dd = (a[0] + 2.0 * b[0] + e[0], a[1] + 2.0 * b[1] + e[1], a[2] + 2.0 * b[2] + e[2])
    y, y_d, y_dd = normalize_with_rates(c, c_d, c_dd)
    x = cross(y, n)
    u = cross(y_d, n)
    v = cross(y, n_d)
    x_d = (u[0] + v[0], u[1] + v[1], u[2] + v[2])
    w = (-dot(n_d, y), dot(n_d, x), -dot(x, y_d))
    w_dot = (
        -(dot(n_dd, y) + dot(n_d, y_d)),
        dot(n_dd, x) + dot(n_d, x_d),
        -(dot(x_d, y_d) + dot(x, y_dd)),
    )
    return from_columns(x, y, n), w, w_dot


def desired_attitude(
    u_t: Vec3,
    u_t_d: Vec3,
    u_t_dd: Vec3,
    theta: Vec3,
    theta_d: Vec3,
    theta_dd: Vec3,
    yaw: float,
    yaw_rate: float,
    yaw_acc: float,
) -> tuple[Mat3, Vec3, Vec3, Mat3]:
    """R_d = R_2 R_1^T (Eq. 34) with omega_d = R_1 (w_2 - w_1) (Eq. 36) and
    omega_d' = R_1 (w_2' - w_1') + R_1 [w_1 x] (w_2 - w_1) (Lemma 2).

    R_1 e_3 = u_t/|u_t| with b_d = e_1 (Eqs. 28-29); R_2 e_3 = theta/|theta| with
    d_psi = (cos psi_d, sin psi_d, 0) (Eqs. 30-31). Returns (R_d, omega_d, omega_d_dot, R_1).
    conventions note 5: Eq. 36's R_1 is right, Appendix B's R_1^T is not.
    """
    n1, n1_d, n1_dd = normalize_with_rates(u_t, u_t_d, u_t_dd)
    R1, w1, w1_dot = frame_with_rates(n1, n1_d, n1_dd, E1, ZERO, ZERO)
    n2, n2_d, n2_dd = normalize_with_rates(theta, theta_d, theta_dd)
    cy, sy = math.cos(yaw), math.sin(yaw)
    d_psi = (cy, sy, 0.0)
    d_psi_d = (-sy * yaw_rate, cy * yaw_rate, 0.0)
    d_psi_dd = (
        -sy * yaw_acc - cy * yaw_rate * yaw_rate,
        cy * yaw_acc - sy * yaw_rate * yaw_rate,
        0.0,
    )
    R2, w2, w2_dot = frame_with_rates(n2, n2_d, n2_dd, d_psi, d_psi_d, d_psi_dd)
    R_d = matmul(R2, (R1[0], R1[3], R1[6], R1[1], R1[4], R1[7], R1[2], R1[5], R1[8]))
    dw = sub(w2, w1)
    omega_d = matvec(R1, dw)
    c = cross(w1, dw)
    dw_dot = sub(w2_dot, w1_dot)
    omega_d_dot = matvec(R1, (dw_dot[0] + c[0], dw_dot[1] + c[1], dw_dot[2] + c[2]))
    return R_d, omega_d, omega_d_dot, R1
