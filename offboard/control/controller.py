"""The paper's hierarchical controller: body-frame position loop (Eqs. 5-34) feeding the
quaternion attitude loop (Eqs. 37-63). No I/O: time, state and reference come in, a command
goes out."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .attitude import attitude_control
from .desired import desired_attitude
from .gains import PAPER_GAINS, Gains, LqrGains, lqr_gains
from .position import GRAVITY_M_S2, position_control
from .types import Command, Reference, State
from .vec import Mat3, Quat, Vec3, quat_from_rotation, rotation_from_quat
from .vehicle import PAPER_VEHICLE, NominalVehicle


def _mat(K: np.ndarray) -> Mat3:
    return tuple(float(x) for x in np.asarray(K, dtype=float).reshape(9))  # type: ignore[return-value]


@dataclass(frozen=True)
class Limits:
    """Saturations the paper leaves open (Remark 4, conventions note 8).

    ``tilt_max_rad`` bounds the angle between u_t and body e3 (the R_1 correction);
    ``theta3_min`` keeps g - p_d''_z positive (Lemma 1); ``q4e_min`` keeps Sigma^-1 finite;
    ``eta_max`` and ``e_qi_max`` bound the integrators (anti-windup, with conditional
    integration while a limit is active); ``max_dt_periods`` caps one integration step after a
    gap in the samples.

    ``eta_gate_m_s``: the position integral (Eq. 7) runs only while the velocity error |e_v| is
    below this gate (conditional integration). The integrator is there for constant offsets
    (Remark 5), which leave e_v near zero; its mode is slow (about 8 s with Table 1), so charging
    it during a fast transient, such as the reference velocity step of 0.59 m/s when the
    figure-8 starts (conventions note 10), leaves an error that takes tens of seconds to unwind.
    With Table 1 the nominal RMSE from 3 s after the figure-8's start is about 7 mm without the
    gate and about 4.5 mm with a 0.2 m/s gate. ``math.inf`` gives the paper's law as written.

    ``d_max_m_s2`` and ``d_up_max_m_s2`` bound the external acceleration fed forward (the
    controller's ``disturbance_feedforward``): its norm, and its upward (-z NED) part. On the
    ground the accelerometer reads the ground's reaction as an external push of up to g: fed
    forward, any of it holds the thrust back, delays the lift-off and leaves the position
    integral in another state for the whole lap (a tenth of g up cost the nominal case
    0.015 %); so an upward push is fed forward only up to the dead band's size, and
    one that lasts in flight (a vehicle lighter than its description, an updraft) is left to
    the integral, as in the paper's law. 0.3 g in all covers a 20 % thrust loss or a load of a
    quarter of the vehicle's mass. ``d_engage_m_s2`` and ``d_deadband_m_s2``: the feed engages
    when the norm exceeds the first and lets go when it falls within the second (hysteresis);
    while engaged the norm is shrunk by the band, so that the estimate's noise and what is left
    of the accelerometer's bias are not fed forward, and the position integral takes up what
    the band keeps back. With the paper's vehicle and sensors the estimate's noise is about
    0.02 m/s² per axis: its norm crosses 0.05 m/s² a sixth of the time, which fed forward cost
    the noise case 0.4 %, and 0.12 (5.5 standard deviations) practically never; a load, a
    thrust loss or a wind is ten times that.
    """

    tilt_max_rad: float = math.radians(45.0)
    theta3_min: float = 0.2 * GRAVITY_M_S2
    q4e_min: float = 0.1
    eta_max: float = 2.0
    e_qi_max: float = 0.05
    eta_gate_m_s: float = 0.2
    max_dt_periods: float = 5.0
    d_max_m_s2: float = 0.3 * GRAVITY_M_S2
    d_up_max_m_s2: float = 0.05
    d_engage_m_s2: float = 0.12
    d_deadband_m_s2: float = 0.05


_NO_PUSH: Vec3 = (0.0, 0.0, 0.0)


def bounded_disturbance(a_ext_ned: Vec3, limits: Limits, engaged: bool) -> tuple[Vec3, bool]:
    """The external acceleration fed forward, and whether the feed is now engaged (it was:
    ``engaged``). The upward part is bounded (``Limits.d_up_max_m_s2``); the feed engages above
    ``d_engage_m_s2`` and lets go within ``d_deadband_m_s2``; engaged, the norm is shrunk by
    the band, then bounded by ``d_max_m_s2``, the direction kept."""
    dx, dy, dz = a_ext_ned
    dz = max(dz, -limits.d_up_max_m_s2)
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    band = limits.d_deadband_m_s2
    if n <= band or not (engaged or n > limits.d_engage_m_s2):
        return _NO_PUSH, False
    k = min(n - band, limits.d_max_m_s2) / n
    return (k * dx, k * dy, k * dz), True


@dataclass(frozen=True)
class Diagnostics:
    """Internal signals of the last update, for logs and plots."""

    q_d: np.ndarray
    omega_d: np.ndarray
    omega_d_dot: np.ndarray
    e_q: np.ndarray
    q4e: float
    eta: np.ndarray
    e_qi: np.ndarray
    rejected_inputs: int
    numerical_faults: int
    d_ned: np.ndarray


def _clip(x: float, lim: float) -> float:
    return lim if x > lim else (-lim if x < -lim else x)


def _lift(q: Quat, prev: Quat | None) -> Quat:
    """Path lifting (conventions note 9): the sign of q that is continuous with ``prev``."""
    if prev is not None and q[0] * prev[0] + q[1] * prev[1] + q[2] * prev[2] + q[3] * prev[3] < 0:
        return (-q[0], -q[1], -q[2], -q[3])
    return q


class LyapunovController:
    """Position and attitude tracking with Lyapunov transformations (the paper's controller).

    ``update(t, state, ref)`` returns thrust (N) and body torque (N·m) within the vehicle's
    limits; it never returns NaN or inf. Non-finite inputs are rejected (the previous command is
    returned and ``rejected_inputs`` counts them).

    Parameters
    ----------
    vehicle : NominalVehicle, optional
        The vehicle the controller assumes: mass (kg), inertia (kg·m², body FRD principal
        axes), arm length and drag coefficient (m) and motor maximum (N) giving the thrust and
        torque limits. None: the paper's AR.Drone 2.0 (``PAPER_VEHICLE``).
    gains : Gains, optional
        LQR weights of Eqs. 11 and 62; None: Table 1 (``PAPER_GAINS``).
    rate_hz : float
        Control rate (Hz, > 0): bounds one integration step after a gap in the samples
        (``Limits.max_dt_periods`` periods).
    limits : Limits, optional
        Saturations and integrator bounds (Remark 4); None: the defaults.
    disturbance_feedforward : bool
        Beyond the paper: feed the state's external-acceleration estimate (``State.a_ext_ned``,
        from the EKF: the accelerometer minus the modelled thrust) forward into the position
        loop, theta = g e3 + d - p_d'' (bounded by ``Limits.d_max_m_s2``), so that a load picked
        up, a thrust loss or a steady wind is taken up as fast as the estimate sees it, instead
        of by the slow position integral. False, or a state without the estimate: the paper's
        law exactly.

    Attributes
    ----------
    rejected_inputs, numerical_faults : int
        Updates answered with the previous command: non-finite or degenerate inputs, and
        numerical faults inside the step.

    Notes
    -----
    Algebraic loop (conventions note 6): the second derivative of u_t needs the vehicle's angular
    acceleration, which depends on the torque being computed. It is broken by using
    ``state.w_dot_body`` when given (an estimate), else the model J^-1 (tau_prev - w x J w) with the
    previous step's torque. Likewise the vehicle's jerk uses the previous thrust with its rate
    taken as zero, and the vehicle's acceleration is ``state.v_dot_body`` (accelerometer) when
    given, else the model g e3 - T_prev/m R e3.
    """

    def __init__(
        self,
        vehicle: NominalVehicle | None = None,
        gains: Gains | None = None,
        rate_hz: float = 100.0,
        limits: Limits | None = None,
        disturbance_feedforward: bool = True,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be a positive number, got {rate_hz}")
        self.vehicle = vehicle or PAPER_VEHICLE
        self.gains = gains or PAPER_GAINS
        self.rate_hz = float(rate_hz)
        self.limits = limits or Limits()
        self.disturbance_feedforward = bool(disturbance_feedforward)
        self.lqr: LqrGains = lqr_gains(self.gains)
        L = self.lqr
        self._K = tuple(_mat(k) for k in (L.K_p, L.K_v, L.K_eta, L.K_xq, L.K_xw, L.K_eqi))
        v = self.vehicle
        self._m = v.mass_kg
        self._J = tuple(float(j) for j in v.inertia_kg_m2)
        self._T_max = v.thrust_max_n
        self._tau_max = tuple(float(x) for x in v.torque_max_nm)
        self.reset()

    def reset(self) -> None:
        """Forget integrators, path-lifting memory and the previous command."""
        self._eta: Vec3 = (0.0, 0.0, 0.0)
        self._e_qi: Vec3 = (0.0, 0.0, 0.0)
        self._q_prev: Quat | None = None
        self._qd_prev: Quat | None = None
        self._t_prev: float | None = None
        self._T_prev = self._m * GRAVITY_M_S2
        self._tau_prev: Vec3 = (0.0, 0.0, 0.0)
        self._last = Command(self._T_prev, np.zeros(3), False)
        self._omega_d: Vec3 = (0.0, 0.0, 0.0)
        self._omega_d_dot: Vec3 = (0.0, 0.0, 0.0)
        self._e_q: Vec3 = (0.0, 0.0, 0.0)
        self._q4e = 1.0
        self._d: Vec3 = (0.0, 0.0, 0.0)
        self._d_engaged = False
        self.rejected_inputs = 0
        self.numerical_faults = 0

    def diagnostics(self) -> Diagnostics:
        """Internal signals of the last update."""
        return Diagnostics(
            q_d=np.array(self._qd_prev if self._qd_prev else (0.0, 0.0, 0.0, 1.0)),
            omega_d=np.array(self._omega_d),
            omega_d_dot=np.array(self._omega_d_dot),
            e_q=np.array(self._e_q),
            q4e=self._q4e,
            eta=np.array(self._eta),
            e_qi=np.array(self._e_qi),
            rejected_inputs=self.rejected_inputs,
            numerical_faults=self.numerical_faults,
            d_ned=np.array(self._d),
        )

    def update(self, t: float, state: State, ref: Reference) -> Command:
        """One control step.

        Parameters
        ----------
        t : float
            Time (s) on the vehicle's clock; the integrators step by the time since the last
            accepted update (at most ``Limits.max_dt_periods / rate_hz``; none on the first).
        state : State
            The vehicle: position ``p_ned`` (m, NED), velocity ``v_body`` (m/s, body FRD),
            attitude ``q`` (scalar-last, body to NED; need not be normalised), rates ``w_body``
            (rad/s, FRD), and optionally ``v_dot_body`` (m/s², FRD) and ``w_dot_body``
            (rad/s², FRD); without them the model of the vehicle stands in (class Notes).
        ref : Reference
            The reference at ``t``: position (m, NED) and its derivatives to snap (m/s to
            m/s⁴), yaw (rad, about NED down) and its first two derivatives.

        Returns
        -------
        Command
            ``thrust_n`` (N, along -z body) within [0, T_max], ``torque_nm`` (N·m, body FRD)
            within the mixer's maxima, and whether a limit clipped this step. Always finite:
            on inputs that are not, or a numerical fault, the previous command comes back and
            ``rejected_inputs`` or ``numerical_faults`` counts it.
        """
        p = state.p_ned.tolist()
        v_b = state.v_body.tolist()
        qm = state.q.tolist()
        w = state.w_body.tolist()
        v_dot = None if state.v_dot_body is None else state.v_dot_body.tolist()
        w_dot_m = None if state.w_dot_body is None else state.w_dot_body.tolist()
        d = None
        if self.disturbance_feedforward and state.a_ext_ned is not None:
            d = state.a_ext_ned.tolist()
        p_d, v_d, a_d = ref.p.tolist(), ref.v.tolist(), ref.a.tolist()
        j_d, s_d = ref.jerk.tolist(), ref.snap.tolist()
        values = [t, *p, *v_b, *qm, *w, *p_d, *v_d, *a_d, *j_d, *s_d, ref.yaw, ref.yaw_rate,
                  ref.yaw_acc, *(v_dot or ()), *(w_dot_m or ()), *(d or ())]  # fmt: skip
        qn = math.sqrt(qm[0] * qm[0] + qm[1] * qm[1] + qm[2] * qm[2] + qm[3] * qm[3])
        if not (all(map(math.isfinite, values)) and qn > 1e-6):
            self.rejected_inputs += 1
            return self._last
        try:
            cmd = self._step(t, p, v_b, qm, qn, w, v_dot, w_dot_m, p_d, v_d, a_d, j_d, s_d, ref, d)
        except (ValueError, ZeroDivisionError, OverflowError):
            cmd = None
        if cmd is None:
            self.numerical_faults += 1
            return self._last
        self._last = cmd
        return cmd

    def _step(self, t, p, v_b, qm, qn, w, v_dot, w_dot_m, p_d, v_d, a_d, j_d, s_d, ref, d):
        K_p, K_v, K_eta, K_xq, K_xw, K_eqi = self._K
        m, (Jx, Jy, Jz) = self._m, self._J
        lim = self.limits
        q = _lift((qm[0] / qn, qm[1] / qn, qm[2] / qn, qm[3] / qn), self._q_prev)
        R = rotation_from_quat(q)
        d_ff, d_engaged = (
            (_NO_PUSH, False) if d is None else bounded_disturbance(d, lim, self._d_engaged)
        )

        # Eqs. 5-6: errors; e_v is used as R e_v (inertial), see position_control.
        v_n = (
            R[0] * v_b[0] + R[1] * v_b[1] + R[2] * v_b[2],
            R[3] * v_b[0] + R[4] * v_b[1] + R[5] * v_b[2],
            R[6] * v_b[0] + R[7] * v_b[1] + R[8] * v_b[2],
        )
        e_p = (p[0] - p_d[0], p[1] - p_d[1], p[2] - p_d[2])
        e_vn = (v_n[0] - v_d[0], v_n[1] - v_d[1], v_n[2] - v_d[2])

        T_m = self._T_prev / m
        if v_dot is not None:
            c = (
                v_dot[0] + w[1] * v_b[2] - w[2] * v_b[1],
                v_dot[1] + w[2] * v_b[0] - w[0] * v_b[2],
                v_dot[2] + w[0] * v_b[1] - w[1] * v_b[0],
            )
            a_n = (
                R[0] * c[0] + R[1] * c[1] + R[2] * c[2],
                R[3] * c[0] + R[4] * c[1] + R[5] * c[2],
                R[6] * c[0] + R[7] * c[1] + R[8] * c[2],
            )
        else:
            a_n = (-T_m * R[2], -T_m * R[5], GRAVITY_M_S2 - T_m * R[8])
        # jerk of -T/m R e3 with T' = 0: -T/m R (w x e3), w x e3 = (w_y, -w_x, 0)
        j_n = (
            -T_m * (R[0] * w[1] - R[1] * w[0]),
            -T_m * (R[3] * w[1] - R[4] * w[0]),
            -T_m * (R[6] * w[1] - R[7] * w[0]),
        )
        if w_dot_m is not None:
            w_dot = (w_dot_m[0], w_dot_m[1], w_dot_m[2])
        else:
            tp = self._tau_prev
            w_dot = (
                (tp[0] - (w[1] * Jz * w[2] - w[2] * Jy * w[1])) / Jx,
                (tp[1] - (w[2] * Jx * w[0] - w[0] * Jz * w[2])) / Jy,
                (tp[2] - (w[0] * Jy * w[1] - w[1] * Jx * w[0])) / Jz,
            )

        pos = position_control(
            K_p, K_v, K_eta, R, w, w_dot, e_p, e_vn, self._eta, a_n, j_n,
            a_d, j_d, s_d, m, self._T_max, lim.tilt_max_rad, lim.theta3_min, d_ff,
        )  # fmt: skip
        R_d, omega_d, omega_d_dot, _ = desired_attitude(
            pos.u_t, pos.u_t_d, pos.u_t_dd, pos.theta, pos.theta_d, pos.theta_dd,
            ref.yaw, ref.yaw_rate, ref.yaw_acc,
        )  # fmt: skip
        q_d = _lift(quat_from_rotation(R_d), self._qd_prev)
        att = attitude_control(
            K_xq, K_xw, K_eqi, self._J, q, q_d, R, R_d, w, omega_d, omega_d_dot,
            self._e_qi, lim.q4e_min,
        )  # fmt: skip

        tmx, tmy, tmz = self._tau_max
        tau = (_clip(att.torque_nm[0], tmx), _clip(att.torque_nm[1], tmy),
               _clip(att.torque_nm[2], tmz))  # fmt: skip
        torque_saturated = tau != att.torque_nm
        thrust = pos.thrust_n
        out = (thrust, *tau, *omega_d, *omega_d_dot, *q_d)
        if not all(map(math.isfinite, out)):
            return None

        # Integrators (Eqs. 7 and 61), explicit Euler on the vehicle's clock, frozen while a
        # limit is active (conditional integration) and bounded.
        if self._t_prev is not None:
            dt = min(t - self._t_prev, lim.max_dt_periods / self.rate_hz)
            gate2 = lim.eta_gate_m_s * lim.eta_gate_m_s
            if dt > 0.0:
                if not (pos.tilt_saturated or pos.thrust_saturated) and (
                    e_vn[0] * e_vn[0] + e_vn[1] * e_vn[1] + e_vn[2] * e_vn[2] < gate2
                ):
                    em = lim.eta_max
                    eta = self._eta
                    self._eta = (
                        _clip(eta[0] + e_p[0] * dt, em),
                        _clip(eta[1] + e_p[1] * dt, em),
                        _clip(eta[2] + e_p[2] * dt, em),
                    )
                if not torque_saturated:
                    em = lim.e_qi_max
                    eq, ei = att.e_q, self._e_qi
                    self._e_qi = (
                        _clip(ei[0] + eq[0] * dt, em),
                        _clip(ei[1] + eq[1] * dt, em),
                        _clip(ei[2] + eq[2] * dt, em),
                    )
        if self._t_prev is None or t > self._t_prev:
            self._t_prev = t
        self._q_prev, self._qd_prev = q, q_d
        self._T_prev, self._tau_prev = thrust, tau
        self._omega_d, self._omega_d_dot = omega_d, omega_d_dot
        self._d, self._d_engaged = d_ff, d_engaged
        self._e_q, self._q4e = att.e_q, att.q4e
        return Command(
            thrust,
            np.array(tau),
            pos.tilt_saturated or pos.thrust_saturated or torque_saturated,
        )
