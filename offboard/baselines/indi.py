"""An incremental (INDI) controller, a baseline that flies on the EKF's acceleration estimates.

Cascaded incremental nonlinear dynamic inversion after E. J. J. Smeur, G. C. H. E. de Croon,
Q. Chu, "Cascaded incremental nonlinear dynamic inversion for MAV disturbance rejection",
Control Engineering Practice 73 (2018), and, for the attitude, Smeur, Chu, de Croon, "Adaptive
incremental nonlinear dynamic inversion for attitude control of micro air vehicles", JGCD 39
(2016). Instead of the model's forces and torques, each loop asks for the change from what acts
now that turns the measured acceleration into the one it wants:

    a_ref = a_d - (k_x e_x + k_v e_v) / m                     (the outer loop, as SE(3)'s)
    A = -T_0 R e3 + m (a_ref - a_meas)                        (the thrust vector, N, NED)
    R_d, f from A and the heading as in the SE(3) law (``offboard.baselines.se3``)
    alpha_ref = J^-1 (-k_R e_R - k_W e_W) + W_d_dot           (the angular acceleration)
    tau = tau_0 + J (alpha_ref - w_dot_meas)

where T_0 and tau_0 are the last thrust and torque commanded (the actuators taken as having
reached them: the loop's one-sample delay is not synchronised, a known approximation) and
a_meas, w_dot_meas the state's ``v_dot_body`` and ``w_dot_body`` (the EKF's). Whatever force or
torque the model lacks (a load, a mixer bias, drag) is in the measurement, so it is taken up
at once, without an integrator. Without those estimates it falls back to SE(3)'s model-based
law. The gains are SE(3)'s (``SE3Gains``, pole placement), the same closed loop in the
nominal case. Pure: numpy in, numpy out.
"""

from __future__ import annotations

import numpy as np

from offboard.baselines.se3 import E3, GRAVITY_M_S2, SE3Controller, _hat, rotation_from_q
from offboard.control.types import Command, Reference, State


class INDIController(SE3Controller):
    """Cascaded INDI for ``vehicle`` (module docstring); ``LyapunovController``'s API."""

    def __init__(self, vehicle, rate_hz: float = 100.0, gains=None) -> None:
        super().__init__(vehicle, rate_hz, gains)
        self._thrust_0 = self.m * GRAVITY_M_S2
        self._tau_0 = np.zeros(3)

    def update(self, t: float, state: State, ref: Reference) -> Command:
        """One step; incremental where the state carries v_dot_body and w_dot_body."""
        if state.v_dot_body is None or state.w_dot_body is None:
            cmd = super().update(t, state, ref)
        else:
            cmd = self._incremental(state, ref)
        self._thrust_0, self._tau_0 = cmd.thrust_n, np.asarray(cmd.torque_nm, dtype=float)
        return cmd

    def _incremental(self, state: State, ref: Reference) -> Command:
        R = rotation_from_q(state.q)
        W = state.w_body
        a_meas = R @ (state.v_dot_body + np.cross(W, state.v_body))
        e_x, e_v = state.p_ned - ref.p, R @ state.v_body - ref.v
        a_ref = ref.a - (self.k_x * e_x + self.k_v * e_v) / self.m
        A = -self._thrust_0 * (R @ E3) + self.m * (a_ref - a_meas)
        if A[2] > -0.1 * self.m * GRAVITY_M_S2:  # never ask to push down, nor for nothing
            A[2] = -0.1 * self.m * GRAVITY_M_S2
        att = self._attitude_errors(A, R, W, ref)
        alpha_ref = (-self.k_R * att.e_R - self.k_W * att.e_W) / np.diag(self.J)
        alpha_ref = alpha_ref + att.RtRd @ att.W_d_dot - _hat(W) @ att.RtRd @ att.W_d
        return self._command(att, self._tau_0 + self.J @ (alpha_ref - state.w_dot_body))
