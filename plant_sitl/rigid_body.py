"""The plant's time step compiled: the derivative of Eqs. 1-4 with motors, drag and the slung
load, and the RK4 steps over it (``plant_sitl.dynamics`` states the model).

Numba compiles these kernels to machine code when this module is first imported (their
signatures are given, so it happens at import, never in the middle of a real-time loop) and
caches them beside this file (``cache=True``): later imports load them in a fraction of a
second. The flight's constants travel in one float array (``params``, the ``P_*`` indices)
and the state in another, in the order of ``Quadrotor``: p, v (NED), q (scalar last), w (body),
then the load's p and v (NED) when there is one. Without fast-math the compiled arithmetic is
IEEE's, operation for operation the plain-Python model this replaced, so a flight gives the
same figures bit for bit.

Why compiled: a paper flight is 35 300 steps of four derivatives each; in Python floats that
was a fifth of a simulated flight's time, compiled it is a few per cent (``quad-bench --only
plant``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import boolean, float64, int64, njit, types, void

_VEC = float64[::1]

P_H = 0
P_G = 1
P_INV_M = 2
P_JX, P_JY, P_JZ = 3, 4, 5
P_DYZ, P_DZX, P_DXY = 6, 7, 8  # Eq. 4's gyroscopic coefficients
P_ARM = 9
P_CD = 10
P_LAG_HALF, P_LAG_FULL = 11, 12
P_COM_X, P_COM_Y = 13, 14
P_DRAG = 15  # 1.0: drag on
P_D_LIN = 16  # 16-18: rotor linear drag per body axis, N s/m
P_D_QUAD = 19  # 19-21: body quadratic drag per body axis, N s²/m²
P_LOAD_KG = 22
P_CABLE_M, P_CABLE_K, P_CABLE_C = 23, 24, 25
P_MU, P_V_EPS = 26, 27
P_LOAD_GROUND = 28  # 1.0: the load has a ground
N_PARAMS = 29


@njit(void(_VEC, float64, _VEC, _VEC), cache=True)
def mix(m: np.ndarray, efficiency: float, params: np.ndarray, out: np.ndarray) -> None:
    """Eq. 64 on the motor thrusts ``m`` (N) times the fraction ``efficiency`` that acts:
    ``out`` = (T, tau_x, tau_y, tau_z)."""
    m1, m2, m3, m4 = m[0], m[1], m[2], m[3]
    lm = params[P_ARM]
    out[0] = efficiency * (m1 + m2 + m3 + m4)
    out[1] = efficiency * (lm * (m1 - m2 - m3 + m4))
    out[2] = efficiency * (lm * (m3 + m4 - m1 - m2))
    out[3] = efficiency * (params[P_CD] * (m1 - m2 + m3 - m4))


@njit(void(_VEC, _VEC, boolean, boolean, _VEC, float64, _VEC, _VEC, _VEC), cache=True)
def derivative(
    s: np.ndarray,
    u: np.ndarray,
    fixed: bool,
    load_contact: bool,
    k: np.ndarray,
    c: float,
    params: np.ndarray,
    wind: np.ndarray,
    out: np.ndarray,
) -> None:
    """``out`` = the time derivative at the state ``s + c k`` (an RK4 stage) under the thrust
    and torques ``u``: Eqs. 1-4 in NED velocity form, the cable and the load. ``fixed``: held on
    the ground (zero motion); ``load_contact``: the load rests on the ground."""
    T, tx, ty, tz = u[0], u[1], u[2], u[3]
    vx, vy, vz = s[3] + c * k[3], s[4] + c * k[4], s[5] + c * k[5]
    qx, qy = s[6] + c * k[6], s[7] + c * k[7]
    qz, qw = s[8] + c * k[8], s[9] + c * k[9]
    wx, wy, wz = s[10] + c * k[10], s[11] + c * k[11], s[12] + c * k[12]
    g = params[P_G]
    # third column of R(q): body z axis in NED
    r13 = 2.0 * (qx * qz + qy * qw)
    r23 = 2.0 * (qy * qz - qx * qw)
    r33 = 1.0 - 2.0 * (qx * qx + qy * qy)
    fx = fy = fz = 0.0  # external non-gravitational force, NED
    if params[P_DRAG] != 0.0:
        r11 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r12 = 2.0 * (qx * qy - qz * qw)
        r21 = 2.0 * (qx * qy + qz * qw)
        r22 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r31 = 2.0 * (qx * qz - qy * qw)
        r32 = 2.0 * (qy * qz + qx * qw)
        rx, ry, rz = vx - wind[0], vy - wind[1], vz - wind[2]
        ux = r11 * rx + r21 * ry + r31 * rz  # air-relative velocity, body
        uy = r12 * rx + r22 * ry + r32 * rz
        uz = r13 * rx + r23 * ry + r33 * rz
        speed = math.sqrt(ux * ux + uy * uy + uz * uz)
        bx = -(params[P_D_LIN] + params[P_D_QUAD] * speed) * ux
        by = -(params[P_D_LIN + 1] + params[P_D_QUAD + 1] * speed) * uy
        bz = -(params[P_D_LIN + 2] + params[P_D_QUAD + 2] * speed) * uz
        fx = r11 * bx + r12 * by + r13 * bz
        fy = r21 * bx + r22 * by + r23 * bz
        fz = r31 * bx + r32 * by + r33 * bz
    m_load = params[P_LOAD_KG]
    if m_load > 0.0:
        px, py, pz = s[0] + c * k[0], s[1] + c * k[1], s[2] + c * k[2]
        lx, ly, lz = s[13] + c * k[13], s[14] + c * k[14], s[15] + c * k[15]
        lvx, lvy, lvz = s[16] + c * k[16], s[17] + c * k[17], s[18] + c * k[18]
        dx, dy, dz = lx - px, ly - py, lz - pz
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        cx = cy = cz = 0.0  # cable force on the vehicle, NED
        if length > params[P_CABLE_M]:
            rate = (dx * (lvx - vx) + dy * (lvy - vy) + dz * (lvz - vz)) / length
            tension = params[P_CABLE_K] * (length - params[P_CABLE_M]) + params[P_CABLE_C] * rate
            if tension > 0.0:
                per_m = tension / length
                cx, cy, cz = per_m * dx, per_m * dy, per_m * dz
        inv_ml = 1.0 / m_load
        alx, aly, alz = -cx * inv_ml, -cy * inv_ml, g - cz * inv_ml
        if load_contact and alz > 0.0:
            normal = alz  # ground reaction per unit load mass
            alz = 0.0
            vh = math.sqrt(lvx * lvx + lvy * lvy)
            v_eps = params[P_V_EPS]
            friction = params[P_MU] * normal / (vh if vh > v_eps else v_eps)
            alx -= friction * lvx
            aly -= friction * lvy
        fx += cx
        fy += cy
        fz += cz
        out[13], out[14], out[15] = lvx, lvy, lvz
        out[16], out[17], out[18] = alx, aly, alz
    if fixed:
        out[:13] = 0.0
        return
    inv_m = params[P_INV_M]
    a = -T * inv_m
    out[0], out[1], out[2] = vx, vy, vz
    out[3] = a * r13 + fx * inv_m
    out[4] = a * r23 + fy * inv_m
    out[5] = a * r33 + g + fz * inv_m
    out[6] = 0.5 * (qw * wx + qy * wz - qz * wy)
    out[7] = 0.5 * (qw * wy + qz * wx - qx * wz)
    out[8] = 0.5 * (qw * wz + qx * wy - qy * wx)
    out[9] = -0.5 * (qx * wx + qy * wy + qz * wz)
    # the thrust's arm about the centre of mass turns the body by T (y, -x, 0)
    out[10] = (tx + params[P_COM_Y] * T + params[P_DYZ] * wy * wz) / params[P_JX]
    out[11] = (ty - params[P_COM_X] * T + params[P_DZX] * wz * wx) / params[P_JY]
    out[12] = (tz + params[P_DXY] * wx * wy) / params[P_JZ]


@njit(
    types.Tuple((int64, boolean, boolean))(
        _VEC, _VEC, _VEC, int64, boolean, _VEC, float64[:, ::1], _VEC
    ),
    cache=True,
)
def rk4_steps(
    s: np.ndarray,
    motor: np.ndarray,
    target: np.ndarray,
    n: int,
    on_ground: bool,
    params: np.ndarray,
    wind: np.ndarray,
    efficiency: np.ndarray,
) -> tuple[int, bool, bool]:
    """Up to ``n`` RK4 steps of ``params[P_H]`` s holding the motor set-points ``target``,
    updating the state ``s`` and the motor thrusts ``motor`` in place. Step i takes the air's
    velocity ``wind[i]`` and the thrust fraction ``efficiency[i]`` (or their only row).

    The motor lag is solved exactly over the step and taken at the stage times; a vehicle on
    the ground lifts off in the first step whose end-of-step net force points up; the load
    stops at its ground. Returns (steps done, on the ground, touched down): the steps stop
    after one that took the vehicle below z = 0, for the caller to land it."""
    h = params[P_H]
    a_half, a_full = params[P_LAG_HALF], params[P_LAG_FULL]
    load = params[P_LOAD_KG] > 0.0
    load_ground = params[P_LOAD_GROUND] != 0.0
    size = s.shape[0]
    m0 = np.empty(4)
    m_half = np.empty(4)
    m_end = np.empty(4)
    u0 = np.empty(4)
    u_half = np.empty(4)
    u_end = np.empty(4)
    k1 = np.empty(size)
    k2 = np.empty(size)
    k3 = np.empty(size)
    k4 = np.empty(size)
    zero = np.zeros(size)
    hh = 0.5 * h
    h6 = h / 6.0
    for i in range(n):
        row = min(i, wind.shape[0] - 1)
        air = wind[row]
        e = efficiency[min(i, efficiency.shape[0] - 1)]
        for j in range(4):
            m0[j] = target[j] if a_half == 0.0 else motor[j]  # no lag: thrust jumps
            m_half[j] = target[j] + (m0[j] - target[j]) * a_half
            m_end[j] = target[j] + (m0[j] - target[j]) * a_full
        mix(m0, e, params, u0)
        mix(m_half, e, params, u_half)
        mix(m_end, e, params, u_end)
        load_contact = load and load_ground and s[15] >= 0.0
        fixed = on_ground
        if fixed:
            derivative(s, u_end, False, load_contact, zero, 0.0, params, air, k1)
            if k1[5] < 0.0:
                fixed = on_ground = False
        derivative(s, u0, fixed, load_contact, zero, 0.0, params, air, k1)
        derivative(s, u_half, fixed, load_contact, k1, hh, params, air, k2)
        derivative(s, u_half, fixed, load_contact, k2, hh, params, air, k3)
        derivative(s, u_end, fixed, load_contact, k3, h, params, air, k4)
        for j in range(size):
            s[j] = s[j] + h6 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j])
        qx, qy, qz, qw = s[6], s[7], s[8], s[9]
        norm = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
        s[6], s[7], s[8], s[9] = qx * norm, qy * norm, qz * norm, qw * norm
        if load and load_ground and s[15] > 0.0:
            s[15] = 0.0
            if s[18] > 0.0:
                s[18] = 0.0
        motor[:] = m_end
        if s[2] > 0.0:
            return i + 1, on_ground, True
    return n, on_ground, False
