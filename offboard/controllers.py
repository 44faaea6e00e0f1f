"""The controllers the offboard and the in-process tools fly, by name (``--controller``).

``lyapunov`` is the paper's (``offboard.control``); the others are the baselines of
``offboard.baselines``, flown behind :class:`Guarded`, which gives them the paper's
controller's promise to the code around it: a non-finite input or command never goes out (the
previous command does, and it is counted). Pure: no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from offboard.baselines.indi import INDIController
from offboard.baselines.px4 import PX4Controller
from offboard.baselines.se3 import SE3Controller
from offboard.control import Command, LyapunovController, Reference, State
from offboard.control.attitude import quaternion_error
from offboard.control.position import GRAVITY_M_S2

BASELINES: dict[str, Callable[..., object]] = {
    "se3": SE3Controller,
    "indi": INDIController,
    "px4": PX4Controller,
}
"""Name -> baseline class, each built as ``cls(nominal_vehicle, rate_hz=...)``."""

CONTROLLERS = ("lyapunov", *BASELINES)
"""Every name ``build_controller`` takes; ``lyapunov``, the paper's, is the default."""


@dataclass(frozen=True)
class BaselineDiagnostics:
    """A baseline's last desired attitude (scalar last) and rates, with the paper's attitude
    error of the state against it (``e_q``, ``q4e``: conventions notes 1-2), which the offboard's
    body-rate output needs."""

    q_d: np.ndarray
    omega_d: np.ndarray
    e_q: np.ndarray
    q4e: float


def _finite(*arrays) -> bool:
    return all(np.all(np.isfinite(a)) for a in arrays if a is not None)


class Guarded:
    """A baseline controller whose non-finite inputs or commands (or a numerical error inside
    it) are answered with the previous command, counted as ``LyapunovController`` counts them
    (``rejected_inputs``, ``numerical_faults``)."""

    def __init__(self, inner, name: str) -> None:
        self.inner = inner
        self.name = name
        self.vehicle = inner.vehicle
        self.rejected_inputs = 0
        self.numerical_faults = 0
        self._last = Command(float(inner.vehicle.mass_kg) * GRAVITY_M_S2, np.zeros(3), False)
        self._q = np.array([0.0, 0.0, 0.0, 1.0])

    def update(self, t: float, state: State, ref: Reference) -> Command:
        """The baseline's step, or the previous command (module docstring)."""
        if not (math.isfinite(t) and _finite(state.p_ned, state.v_body, state.q, state.w_body,
                                              state.v_dot_body, state.w_dot_body, ref.p, ref.v,
                                              ref.a, ref.jerk, ref.snap)
                and math.isfinite(ref.yaw + ref.yaw_rate + ref.yaw_acc)
                and float(np.linalg.norm(state.q)) > 1e-6):  # fmt: skip
            self.rejected_inputs += 1
            return self._last
        try:
            cmd = self.inner.update(t, state, ref)
        except (ArithmeticError, ValueError, np.linalg.LinAlgError):
            cmd = None
        if cmd is None or not (math.isfinite(cmd.thrust_n) and _finite(cmd.torque_nm)):
            self.numerical_faults += 1
            return self._last
        self._last = cmd
        self._q = state.q / np.linalg.norm(state.q)
        return cmd

    def diagnostics(self) -> BaselineDiagnostics:
        """The baseline's last desired attitude and rates, and the attitude error."""
        d = self.inner.diagnostics()
        q_d = np.asarray(d.q_d, dtype=float)
        e_q, q4e = quaternion_error(tuple(q_d.tolist()), tuple(self._q.tolist()))
        return BaselineDiagnostics(q_d, np.asarray(d.omega_d, dtype=float), np.array(e_q), q4e)


def build_controller(
    name: str, nominal_vehicle, rate_hz: float, disturbance_feedforward: bool = True
):
    """A fresh controller ``name`` (one of CONTROLLERS) for ``nominal_vehicle``;
    ``disturbance_feedforward`` is the paper's controller's (``LyapunovController``)."""
    if name == "lyapunov":
        return LyapunovController(nominal_vehicle, rate_hz=rate_hz,
                                  disturbance_feedforward=disturbance_feedforward)  # fmt: skip
    if name not in BASELINES:
        raise ValueError(f"unknown controller {name!r}: choose one of {', '.join(CONTROLLERS)}")
    return Guarded(BASELINES[name](nominal_vehicle, rate_hz=rate_hz), name)


def uses_external_force(controller: object) -> bool:
    """Whether ``controller`` may fly the external-acceleration estimate (``State.a_ext_ned``),
    so that an estimator for it must give one: False only for the controllers known not to,
    the paper's with its disturbance feed-forward off and the guarded baselines; any other (a
    wrapper such as ``quad-compare``'s timer, a controller of the user's, or None, the default
    controller: the paper's with its feed-forward) is given it
    (``estimators.registry.EstimatorSetup.external_force``)."""
    if isinstance(controller, LyapunovController):
        return controller.disturbance_feedforward
    return not isinstance(controller, Guarded)
