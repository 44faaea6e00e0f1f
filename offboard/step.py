"""One flight step, the same for both loops: a sensor sample to the State (through the
estimator), optionally predicted ahead over the link's delay, to the controller's command.

The ``offboard`` process (``offboard.runner``, one step per HIGHRES_IMU sample) and the
in-process simulation (``tools.simulation.simulate``, one step per control period) both fly
:class:`FlightStep`, so a MAVLink flight and an in-process flight of the same case run the same
code from the sample on. What stays each caller's: where the sample comes from (the MAVLink
edge, the plant's sensor model), when the motors run (the flight sequencer, the mission), and
where the command goes (an actuator or attitude target, the plant's motors).

Latency compensation (a Smith predictor, ``offboard.predictor``): with a sample-to-actuation
delay of n control periods, the targets already sent decide where the vehicle will be when this
one acts; the step keeps them (:class:`InFlight`), predicts the state there with the nominal
model and controls it for the reference of that time.

Pure: no socket, clock or file; the caller hands in the sample, the time and the mission.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from estimators.kinematics import v_body_from_ned
from offboard.control import Command, Reference, State
from offboard.control.vehicle import NominalVehicle
from offboard.inputs import state_from_telemetry
from offboard.predictor import predict_state
from offboard.telemetry import Telemetry

if TYPE_CHECKING:
    from estimators.common import Estimator

__all__ = ["FlightStep", "InFlight", "StepOutput"]

InFlightTarget = tuple[float, tuple[float, float, float]]
"""A target as the predictor takes it: (thrust N, torque N·m body FRD)."""

_ZERO_TARGET: InFlightTarget = (0.0, (0.0, 0.0, 0.0))


class Controller(Protocol):
    """What the step needs of a controller (``offboard.controllers``)."""

    def update(self, t: float, state: State, ref: Reference) -> Command: ...


class References(Protocol):
    """What the step needs of a mission (``offboard.missions.Mission``)."""

    def reference(self, t_s: float) -> Reference: ...


class InFlight:
    """The targets sent that have not acted yet, for the latency compensation.

    Parameters
    ----------
    rate_hz : float
        The control rate (Hz): the delay is rounded to whole control periods.
    latency_s : float
        The delay to predict over (s); 0: none (``targets`` None).
    """

    def __init__(self, rate_hz: float, latency_s: float = 0.0) -> None:
        self.rate_hz = rate_hz
        self.targets: deque[InFlightTarget] | None = None
        """Targets in order, oldest (acting now) first; None: no prediction."""
        self.compensated_s = 0.0
        """The delay predicted for (s), a whole number of control periods."""
        self.compensate(latency_s)

    def compensate(self, latency_s: float) -> None:
        """Predict ``latency_s`` (s) ahead, rounded to whole control periods (0: off); the
        targets on their way start as zero thrust and torque."""
        n_ahead = round(latency_s * self.rate_hz)
        self.targets = (deque([_ZERO_TARGET] * (n_ahead + 1), maxlen=n_ahead + 1)
                        if n_ahead > 0 else None)  # fmt: skip
        self.compensated_s = n_ahead / self.rate_hz

    def sent(self, thrust_n: float, torque_nm: Sequence[float]) -> None:
        """A target (thrust N, torque N·m body FRD) went out: kept while predicting."""
        if self.targets is not None:
            self.targets.append((float(thrust_n), tuple(float(x) for x in torque_nm)))


@dataclass(frozen=True)
class StepOutput:
    """What one flown step gives: the State the estimator made of the sample (not the
    predicted one), the reference at the step's time and the command."""

    state: State
    reference: Reference
    command: Command


class FlightStep:
    """Sample -> State -> optional prediction -> command, with the step's memory: the
    estimator, the last command (fed back to the estimator) and the targets in flight.

    Parameters
    ----------
    controller : Controller
        The controller flown (``offboard.controllers.build_controller`` or a
        ``LyapunovController``), with ``update(t, state, ref)``.
    vehicle : NominalVehicle or None
        The nominal vehicle the prediction integrates (mass kg, inertia kg·m², motor time
        constant s): the controller's; None only for a step that never predicts.
    rate_hz : float
        The control rate (Hz): one sample, one command per period.
    estimator : Estimator, optional
        Gives w, w_dot and v_dot from the IMU (``offboard.inputs.state_from_telemetry``); None:
        the raw sensors.
    latency_s : float
        The delay to predict over from the start (s; 0: none; :attr:`ahead` changes it).

    Raises
    ------
    ValueError
        A delay to predict over without a ``vehicle``.
    """

    def __init__(
        self,
        controller: Controller,
        vehicle: NominalVehicle | None,
        rate_hz: float,
        estimator: Estimator | None = None,
        latency_s: float = 0.0,
    ) -> None:
        if vehicle is None and round(latency_s * rate_hz) > 0:
            raise ValueError("latency compensation needs the nominal vehicle to predict with")
        self.controller = controller
        self.vehicle = vehicle
        self.estimator = estimator
        self.period_s = 1.0 / rate_hz
        self.ahead = InFlight(rate_hz, latency_s)
        """The targets in flight and the delay compensated (``offboard.latency`` sets it once
        measured)."""
        self.last_cmd: Command | None = None
        """The last command that went out (None before the first)."""

    def fly(self, t_s: float, tel: Telemetry, mission: References) -> StepOutput:
        """One step with the motors running: the command answering ``tel``, which goes out.

        Parameters
        ----------
        t_s : float
            The mission's time of the sample (s): the controller's clock and the reference's.
        tel : Telemetry
            The sample (SI units, NED, body FRD).
        mission : References
            Gives the reference at a time (s), with ``reference``.

        Returns
        -------
        StepOutput
            The State from the sample, the reference at ``t_s`` and the command (thrust N along
            -z body, torque N·m body FRD).
        """
        state = state_from_telemetry(tel, self.estimator, self.last_cmd)
        ref = mission.reference(t_s)
        targets = self.ahead.targets
        if targets is None:
            cmd = self.controller.update(t_s, state, ref)
        else:
            cmd = self._update_ahead(t_s, tel, state, targets, mission)
        self._went_out(cmd)
        return StepOutput(state, ref, cmd)

    def idle(self) -> Command:
        """One step with the motors off: the zero command, which goes out."""
        cmd = Command(0.0, np.zeros(3), False)
        self._went_out(cmd)
        return cmd

    def _went_out(self, cmd: Command) -> None:
        self.ahead.sent(cmd.thrust_n, cmd.torque_nm)
        self.last_cmd = cmd

    def _update_ahead(
        self,
        t_s: float,
        tel: Telemetry,
        state: State,
        targets: deque[InFlightTarget],
        mission: References,
    ) -> Command:
        """Control the state predicted where the targets already sent will have taken the
        vehicle when this one acts, for the reference of that time."""
        if self.vehicle is None:
            raise ValueError("latency compensation needs the nominal vehicle to predict with")
        applied, *coming = targets  # the oldest acts now, the others are on their way
        p, v_ned, q, w = predict_state(
            (tuple(state.p_ned.tolist()), tuple(tel.v_ned.tolist()), tuple(state.q.tolist()),
             tuple(state.w_body.tolist())),
            coming, self.period_s, self.vehicle, applied,
        )  # fmt: skip
        t_ahead = t_s + len(coming) * self.period_s
        ahead = State(p, v_body_from_ned(np.array(q), np.array(v_ned)), q, w,
                      a_ext_ned=state.a_ext_ned)  # the push taken as lasting  # fmt: skip
        return self.controller.update(t_ahead, ahead, mission.reference(t_ahead))
