"""Quaternion attitude tracking law: Eqs. 37-47 with the quaternion integral of Eqs. 61-63.

Pure float-tuple math; see ``vec``. Conventions notes 1-2 are used throughout: e_q is the
vector part of q_d* ⊗ q and q4e = q_d^T q its scalar part, Sigma(e_q) = q4e I + [e_q x] with
det = q4e, and Sigma^-1 Sigma^T = R_tilde = R^T R_d, so Eq. 38 is e_w = w - R_tilde w_d.
"""

from __future__ import annotations

from typing import NamedTuple

from .vec import Mat3, Quat, Vec3, mattmul


class AttitudeOutput(NamedTuple):
    torque_nm: Vec3
    e_q: Vec3
    q4e: float
    e_w: Vec3


def quaternion_error(q_d: Quat, q: Quat) -> tuple[Vec3, float]:
    """e_q = Xi(q_d)^T q (Eq. 37) and q4e = q_d^T q."""
    dx, dy, dz, dw = q_d
    x, y, z, w = q
    e_q = (
        dw * x - w * dx - (dy * z - dz * y),
        dw * y - w * dy - (dz * x - dx * z),
        dw * z - w * dz - (dx * y - dy * x),
    )
    return e_q, dx * x + dy * y + dz * z + dw * w


def sigma_inv_apply(e_q: Vec3, q4e: float, v: Vec3) -> Vec3:
    """Sigma(e_q)^-1 v with Sigma = q4e I + [e_q x]:
    Sigma^-1 = (q4e² I + e_q e_q^T - q4e [e_q x]) / (q4e (q4e² + |e_q|²))."""
    ex, ey, ez = e_q
    a = q4e
    ev = ex * v[0] + ey * v[1] + ez * v[2]
    cx, cy, cz = ey * v[2] - ez * v[1], ez * v[0] - ex * v[2], ex * v[1] - ey * v[0]
    k = 1.0 / (a * (a * a + ex * ex + ey * ey + ez * ez))
    return (
        (a * a * v[0] + ex * ev - a * cx) * k,
        (a * a * v[1] + ey * ev - a * cy) * k,
        (a * a * v[2] + ez * ev - a * cz) * k,
    )


def _mv(M: Mat3, a: Vec3) -> Vec3:
    return (
        M[0] * a[0] + M[1] * a[1] + M[2] * a[2],
        M[3] * a[0] + M[4] * a[1] + M[5] * a[2],
        M[6] * a[0] + M[7] * a[1] + M[8] * a[2],
    )


def attitude_control(
    K_xq: Mat3,
    K_xw: Mat3,
    K_eqi: Mat3,
    J_diag: Vec3,
    q: Quat,
    q_d: Quat,
    R: Mat3,
    R_d: Mat3,
    w: Vec3,
    omega_d: Vec3,
    omega_d_dot: Vec3,
    e_qi: Vec3,
    q4e_min: float,
) -> AttitudeOutput:
    """Torque of Eq. 47 with tau_l replaced by tau_li of Eq. 63.

    tau = J Sigma^-1 (tau_li - Sigma' e_w) + w x J w + J d/dt(R_tilde w_d), where
    tau_li = -K_xq e_q - K_xw Sigma e_w - K_eqi e_qi, d/dt(R_tilde w_d) = -w x R_tilde w_d +
    R_tilde w_d' (conventions note 2), and Sigma' is the exact derivative q4e' I + [e_q' x] with
    e_q' = Sigma e_w / 2 (Eq. 39) and q4e' = -e_q . e_w / 2: the paper's Xi(q_d)^T Xi(q') omits
    the Xi(q_d')^T Xi(q) part. The law is singular at q4e = 0 (det Sigma = q4e); |q4e| is kept
    at least ``q4e_min`` in Sigma^-1, with its sign, so the output stays finite there.
    """
    e_q, q4e = quaternion_error(q_d, q)
    Rt = mattmul(R, R_d)
    wd = _mv(Rt, omega_d)
    e_w = (w[0] - wd[0], w[1] - wd[1], w[2] - wd[2])
    ex, ey, ez = e_q
    x_w = (
        q4e * e_w[0] + ey * e_w[2] - ez * e_w[1],
        q4e * e_w[1] + ez * e_w[0] - ex * e_w[2],
        q4e * e_w[2] + ex * e_w[1] - ey * e_w[0],
    )
    eq_d = (0.5 * x_w[0], 0.5 * x_w[1], 0.5 * x_w[2])
    half_dot = -0.5 * (ex * e_w[0] + ey * e_w[1] + ez * e_w[2])
    sig_d_ew = (
        half_dot * e_w[0] + eq_d[1] * e_w[2] - eq_d[2] * e_w[1],
        half_dot * e_w[1] + eq_d[2] * e_w[0] - eq_d[0] * e_w[2],
        half_dot * e_w[2] + eq_d[0] * e_w[1] - eq_d[1] * e_w[0],
    )
    a = _mv(K_xq, e_q)
    b = _mv(K_xw, x_w)
    c = _mv(K_eqi, e_qi)
    rhs = (
        -a[0] - b[0] - c[0] - sig_d_ew[0],
        -a[1] - b[1] - c[1] - sig_d_ew[1],
        -a[2] - b[2] - c[2] - sig_d_ew[2],
    )
    q4e_safe = q4e
    if abs(q4e) < q4e_min:
        q4e_safe = q4e_min if q4e >= 0.0 else -q4e_min
    tau_n = sigma_inv_apply(e_q, q4e_safe, rhs)
    Rwd = _mv(Rt, omega_d_dot)
    ff = (
        Rwd[0] - (w[1] * wd[2] - w[2] * wd[1]),
        Rwd[1] - (w[2] * wd[0] - w[0] * wd[2]),
        Rwd[2] - (w[0] * wd[1] - w[1] * wd[0]),
    )
    Jx, Jy, Jz = J_diag
    Jw = (Jx * w[0], Jy * w[1], Jz * w[2])
    tau = (
        Jx * (tau_n[0] + ff[0]) + w[1] * Jw[2] - w[2] * Jw[1],
        Jy * (tau_n[1] + ff[1]) + w[2] * Jw[0] - w[0] * Jw[2],
        Jz * (tau_n[2] + ff[2]) + w[0] * Jw[1] - w[1] * Jw[0],
    )
    return AttitudeOutput(tau, e_q, q4e, e_w)
