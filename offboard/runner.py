"""The offboard flight: connect, configure the streams, stream set-points, take OFFBOARD, arm,
fly a mission with the paper's controller on the vehicle's time stamps, land, disarm.

Event driven: every HIGHRES_IMU sample (joined with the latest position and attitude) is
answered by exactly one actuator target computed from it, stamped with its ``time_usec``; the
flight sequence advances between samples, one command in flight at a time. Nothing is ever
re-sent from a timer: when samples stop, commanding stops and the vehicle's failsafe takes over.

The rooms: ``offboard.sequencer`` decides the flight (pure), ``offboard.commands`` carries its
commands, ``offboard.latency`` measures the link's delay, ``offboard.step`` turns each sample
into its command (estimator, prediction over that delay, controller: the step ``quad-sim``
flies too), ``offboard.flightlog`` writes the log; this module joins them to the link.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import replace
from typing import TYPE_CHECKING, TextIO

from offboard.commands import (
    CommandClient,
    describe_mode,
    is_offboard_mode,
    mav_commands,
    mode_name,
    px4_version_of,
    stream_rate_commands,
)
from offboard.config import FlightReport, OffboardConfig
from offboard.control import Command, Reference, State
from offboard.control.position import GRAVITY_M_S2
from offboard.controllers import build_controller
from offboard.flightlog import FlightLog
from offboard.latency import PROBE_SETTLE_S, LatencyCompensation, LatencyProbe
from offboard.link import TelemetryAssembler, VehicleLink
from offboard.missions import Mission
from offboard.nominal_vehicle import NominalVehicle
from offboard.outputs import (
    ATTITUDE_IGNORE,
    AttitudeOutput,
    attitude_output,
    choose_output,
    firmware_name,
    reader_of,
    refuses_actuator_targets,
)
from offboard.prepare import angle_boost_on, ensure_thrust_as_thrust, thrust_scale
from offboard.response import MotorResponseCheck
from offboard.sequencer import (
    Action,
    ClearCommands,
    ConfigureStreams,
    Fail,
    FlightError,
    FlightSequencer,
    Phase,
    Request,
    Say,
    Send,
    StartMission,
)
from offboard.step import FlightStep
from offboard.streamcheck import (
    CHECKED,
    IMU_ALTERNATIVES,
    StreamMeter,
    StreamReport,
    vehicle_stamp_s,
)
from offboard.telemetry import Telemetry
from offboard.thrust_scale import ThrustFeed, ThrustScaleEstimator
from quadlink.actuators import controls_from_thrust_torque
from quadlink.mav import mavlink
from quadlink.quat import yaw_from_q_xyzw

if TYPE_CHECKING:
    from estimators.common import Estimator

__all__ = ["PROBE_SETTLE_S", "FlightError", "FlightReport", "OffboardConfig", "OffboardRunner"]

_BEFORE_ARMING = (Phase.WAIT_VEHICLE, Phase.PRE_ARM_STREAM)
"""Phases before OFFBOARD and arming are asked for: only zero targets have been sent."""
COMMAND_WITHOUT_SAMPLES_S = 0.1
"""Wall time without samples after which commands (and their retries) are sent from the loop
rather than with the next sample's actuator target."""


class OffboardRunner:
    """The offboard process's flight: ``mission`` flown over ``link`` with the paper's controller.

    Parameters
    ----------
    link : VehicleLink
        The MAVLink connection to the vehicle (not yet locked onto one: :meth:`run` waits for
        its heartbeat).
    mission : Mission
        What to fly, without its landing (``offboard.missions.with_landing`` is appended).
        Mission time t = 0 is the last sample before the arming ACK; positions NED (m) from the
        vehicle's local origin, yaw (rad) about NED down.
    vehicle : NominalVehicle
        The controller's nominal vehicle: mass (kg), inertia (kg·m², body FRD), actuator maxima
        (thrust N, torques N·m) that scale the actuator targets.
    config : OffboardConfig
        Rates (Hz), timeouts (s, wall time unless said otherwise), latency compensation.
    estimator : Estimator, optional
        Gives the controller w, w_dot (rad/s, rad/s², body FRD) and v_dot (m/s², body) from the
        IMU; None: the gyro and the accelerometer as they come.
    log_file : file, optional
        Text file for the flight log (``offboard.flightlog``), one row per sample once armed.
    say : callable, optional
        Where the operator's messages go (default: stderr, ``offboard:`` first).

    Notes
    -----
    :meth:`run` flies and returns a :class:`FlightReport`; :meth:`request_abort` (Ctrl-C) may
    be called from a signal handler. ``report``, ``controller`` and ``assembler`` hold the
    counts the exit message gives.
    """

    def __init__(
        self,
        link: VehicleLink,
        mission: Mission,
        vehicle: NominalVehicle,
        config: OffboardConfig,
        estimator: Estimator | None = None,
        log_file: TextIO | None = None,
        say: Callable[[str], None] | None = None,
    ) -> None:
        self.link = link
        self.vehicle = vehicle
        self.config = config
        self.estimator = estimator
        self.sequencer = FlightSequencer(
            mission,
            prearm_stream_s=config.prearm_stream_s,
            landed_wait_s=config.landed_wait_s,
            telemetry_timeout_s=config.telemetry_timeout_s,
            disarm_timeout_s=config.disarm_timeout_s,
            hand_back=config.hand_back,
            stream_check_hz=config.rate_hz,
        )
        self.commands = CommandClient(
            link.send_command, config.command_timeout_s, config.command_retries
        )
        self.controller = build_controller(config.controller, vehicle, config.rate_hz,
                                           config.disturbance_feedforward)  # fmt: skip
        self.step = FlightStep(self.controller, vehicle, config.rate_hz, estimator)
        """Sample -> State -> prediction -> command (``offboard.step``, as ``quad-sim``)."""
        give_up_s = config.prearm_stream_s + config.latency_probe_s
        self.latency = LatencyCompensation(self.step.ahead, config.latency_s, give_up_s)
        self.assembler = TelemetryAssembler()
        self.report = FlightReport()
        self._say = say or (lambda text: print(f"offboard: {text}", file=sys.stderr, flush=True))
        self.flight_log = FlightLog(log_file) if log_file is not None else None
        self._last_stamp_us = -1
        self._heartbeat_wall_s = -math.inf
        self.output = config.output if config.output != "auto" else "actuators"
        """The output flown (``offboard.outputs``): set from the vehicle once it is found."""
        self.thrust: ThrustFeed | None = None
        """The attitude and rate outputs' thrust scale and boost (``offboard.thrust_scale``;
        set from the vehicle before take-off; None with actuator targets)."""
        self.autopilot = mavlink.MAV_AUTOPILOT_PX4
        """The vehicle's HEARTBEAT ``autopilot``: its modes (``offboard.commands``)."""
        self.mav_commands = mav_commands(self.autopilot)
        self.px4_version: tuple[int, int, int] | None = None
        """The PX4 release AUTOPILOT_VERSION gave (None: none, or not PX4): names its modes."""
        self.response = MotorResponseCheck(vehicle.mass_kg * GRAVITY_M_S2)
        """The take-off's no-response check (``offboard.response``)."""
        self.stream_meter = StreamMeter()
        """The rates the streams come at (``offboard.streamcheck``), from the last rate set."""
        self._stream_answers: dict[str, str] = {}

    @property
    def latency_compensated_s(self) -> float:
        """The delay (s) the controller predicts for (whole control periods; 0: none)."""
        return self.latency.compensated_s

    # the latency probe's state, as the runner's (tests drive them)
    @property
    def _probe(self) -> LatencyProbe | None:
        return self.latency.probe

    @property
    def _stream_since_us(self) -> int | None:
        return self.sequencer.stream_since_us

    @_stream_since_us.setter
    def _stream_since_us(self, stamp_us: int | None) -> None:
        self.sequencer.stream_since_us = stamp_us

    def _latency_known(self, stamp_us: int) -> bool:
        """True once the latency is set: given, or measured (``offboard.latency``) over at most
        ``latency_probe_s`` of streaming after the pre-arm stream."""
        waited_s = (stamp_us - self.sequencer.stream_since_us) * 1e-6
        return self.latency.known(waited_s, self._say)

    def request_abort(self) -> None:
        """Ctrl-C: first land from where the vehicle is, then (again) disarm at once."""
        self.sequencer.request_abort()

    # --- the sequencer's actions --------------------------------------------------------------
    def _act(self, actions: Iterable[Action]) -> None:
        for action in actions:
            match action:
                case Say(text):
                    self._say(text)
                case Send(request):
                    self.commands.submit(*self.mav_commands[request], request)
                case ClearCommands():
                    self.commands.clear()
                case ConfigureStreams():
                    for command in stream_rate_commands(self.config.rate_hz):
                        self.commands.submit(*command, Request.STREAM_RATE)
                case StartMission(t_s):
                    self.report.t_armed_s = t_s
                case Fail(reason):
                    raise FlightError(reason)

    # --- receive ------------------------------------------------------------------------------
    def _on_message(self, msg) -> Telemetry | None:
        if not self.link.is_from_vehicle(msg):
            return None
        kind = msg.get_type()
        seq = self.sequencer
        if kind == "COMMAND_ACK":
            answer = self.commands.on_ack(msg)
            if answer is not None:
                p = answer.request
                if p.tag is Request.STREAM_RATE:
                    self._stream_rate_answered(p, answer)
                self._act(seq.on_command_answer(p.tag, answer.accepted, p.what, answer.result_name))
        elif kind == "HEARTBEAT":
            armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            in_offboard = is_offboard_mode(self.autopilot, msg.custom_mode)
            mode = describe_mode(self.autopilot, msg.custom_mode, self.px4_version)
            self._act(seq.on_heartbeat(armed, in_offboard, mode))
        elif kind == "EXTENDED_SYS_STATE":
            seq.on_landed_state(msg.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND)
        elif kind == "STATUSTEXT":
            self._act(seq.on_status_text(msg.text))
            if (self.output == "actuators" and seq.phase in _BEFORE_ARMING
                    and refuses_actuator_targets(msg.text)):  # fmt: skip
                raise FlightError(
                    f"the vehicle refuses the actuator targets ({msg.text!r}): fly it with "
                    "--output attitude (or --output rates); nothing was armed"
                )
        elif kind == "TIMESYNC":
            self.latency.on_timesync(msg.tc1, msg.ts1)
        else:
            if kind in CHECKED or kind in IMU_ALTERNATIVES:
                stamp_s = vehicle_stamp_s(msg)
                if stamp_s is not None:
                    self.stream_meter.add(kind, stamp_s)
            return self.assembler.add(msg)
        return None

    # --- the streams' rates -------------------------------------------------------------------
    def _stream_rate_answered(self, request, answer) -> None:
        """A rate asked was answered: kept for the report; the count starts again (the rate
        changes from now on)."""
        msg_id = int(request.params[0])
        entry = mavlink.mavlink_map.get(msg_id)
        self._stream_answers[entry.msgname if entry else str(msg_id)] = answer.result_name
        if answer.accepted:
            self.stream_meter.restart()

    def stream_report(self) -> StreamReport:
        """What was asked of the streams, what the vehicle answered, what came."""
        meter = self.stream_meter
        return StreamReport(
            self.config.rate_hz,
            {k: meter.rate_hz(k) for k in CHECKED},
            dict(self._stream_answers),
            meter.span_s(),
            meter.seen(IMU_ALTERNATIVES),
        )

    def _check_streams(self) -> None:
        """Once every rate asked is answered and the streams ran ``prearm_stream_s`` (vehicle
        time) since: the sequencer judges their rates (before OFFBOARD is asked for)."""
        seq = self.sequencer
        if seq.streams_ok or seq.phase is not Phase.PRE_ARM_STREAM or not self.commands.idle:
            return
        if self.stream_meter.span_s() >= self.config.prearm_stream_s:
            self._act(seq.on_stream_report(self.stream_report()))

    # --- one sample, one target ---------------------------------------------------------------
    def _on_sample(self, tel: Telemetry) -> None:
        if tel.stamp_us <= self._last_stamp_us:
            return
        self._last_stamp_us = tel.stamp_us
        rep = self.report
        rep.samples += 1
        rep.t_last_s = tel.t_s
        if rep.t_first_s is None:
            rep.t_first_s = tel.t_s
        # Commands leave just before the target answering this sample: in lockstep the vehicle
        # handles them before its clock moves on, so a flight repeats sample for sample.
        self.commands.service(time.monotonic())
        step = self.sequencer.on_sample(tel.stamp_us, tel.t_s, tel.p_ned, yaw_from_q_xyzw(tel.q))
        self._act(step.actions)
        t_m, active, mission = step.t_mission_s, step.active, self.sequencer.mission
        ref: Reference | None = None
        state: State | None = None
        if active:
            out = self.step.fly(t_m, tel, mission)
            state, ref, cmd = out.state, out.reference, out.command
            if self.estimator is not None and state.w_dot_body is None:
                rep.estimator_fallbacks += 1
            if not self.sequencer.takeover and (why := self._response_check(tel, cmd)):
                self._act(self.sequencer.on_no_response(self._no_response_text(why)))
        else:
            cmd = self.step.idle()
        if self.latency.asks(tel.stamp_us, self.sequencer.stream_since_us):
            # just before the target, so that it is handled when the target is (lockstep too)
            self.link.send_timesync(0, LatencyProbe.ts1_for(tel.stamp_us))
        self._send_target(tel, cmd, active)
        rep.targets_sent += 1
        if self.flight_log is not None and t_m is not None:
            q_d = self.controller.diagnostics().q_d if active else None
            ref = ref or mission.reference(t_m)
            self.flight_log.write(tel, t_m, active, ref, state, q_d, cmd)
        self._check_streams()
        idle = self.commands.idle
        self._act(self.sequencer.after_target(tel.stamp_us, idle, self._latency_known))

    def _response_check(self, tel: Telemetry, cmd: Command) -> str | None:
        return self.response.update(tel.t_s, float(tel.p_ned[2]), cmd.thrust_n)

    def _no_response_text(self, why: str) -> str:
        if self.output == "actuators":
            return (
                f"{why}: does it take the arming but not the actuator targets (then fly it with "
                "--output attitude), or is it far heavier than the nominal vehicle?"
            )
        return f"{why} (output {self.output}): is it far heavier than the nominal vehicle?"

    def _send_target(self, tel: Telemetry, cmd: Command, active: bool) -> None:
        """The sample's answer in the ``--output`` chosen (``offboard.outputs``)."""
        v = self.vehicle
        if self.output == "actuators":
            controls = controls_from_thrust_torque(
                cmd.thrust_n, cmd.torque_nm, v.thrust_max_n, v.torque_max_nm
            )
            self.link.send_actuator_target(tel.stamp_us, controls)
            return
        if active:
            d = self.controller.diagnostics()
            feed = self.thrust
            scale_n = feed.scale_n(tel.t_s, float(tel.p_ned[2]), float(tel.v_ned[2]),
                                   float(tel.accel_m_s2[2]), self.sequencer.landed)  # fmt: skip
            out = attitude_output(self.output, cmd.thrust_n, scale_n, d.q_d, d.omega_d, d.e_q,
                                  d.q4e, reader_of(self.autopilot))  # fmt: skip
        else:  # motors off: zero thrust, level, still
            level = None if self.output == "rates" else (0.0, 0.0, 0.0, 1.0)
            out = AttitudeOutput(
                level, (0.0, 0.0, 0.0), 0.0, ATTITUDE_IGNORE if level is None else 0
            )
        out = replace(out, thrust=self.thrust.sent(out.thrust, tel.q))
        self.link.send_attitude_target(tel.stamp_us, out.q_xyzw, out.w_body_rad_s, out.thrust,
                                       out.type_mask)  # fmt: skip

    def _prepare(self, autopilot: int, version) -> list:
        """The attitude and rate outputs' thrust scale, and ArduCopter's GUID_OPTIONS
        (``offboard.prepare``); returns the messages that came meanwhile."""
        if self.output == "actuators":
            return []
        timeout_s = self.config.version_timeout_s
        scale, early = thrust_scale(self.link, autopilot, version, self.vehicle.mass_kg,
                                    self.vehicle.thrust_max_n, timeout_s)  # fmt: skip
        self._say(f"thrust normalised by {scale.thrust_max_n:.3f} N, from {scale.source}")
        from_param = scale.source.startswith("the vehicle's ")
        source = (scale.source.removeprefix("the vehicle's ").rsplit(" ", 1)[0]
                  if from_param else "the nominal vehicle file")  # fmt: skip
        estimator = None
        if self.config.thrust_estimate:
            estimator = ThrustScaleEstimator(scale.thrust_max_n, self.vehicle.mass_kg)
            self._say("thrust scale estimated in flight from the accelerometer (seeded by that)")
        boost = False
        if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            early += ensure_thrust_as_thrust(self.link, version, timeout_s, self._say)
            boost, why, more = angle_boost_on(self.link, version, timeout_s)
            early += more
            self._say(f"{why}: thrust sent times cos(tilt), as the vehicle divides it by that"
                      if boost else f"{why}: no angle boost")  # fmt: skip
        self.thrust = ThrustFeed(scale.thrust_max_n, source, estimator, boost)
        return early

    # --- main loop ----------------------------------------------------------------------------
    def run(self) -> FlightReport:
        """Fly.

        Returns
        -------
        FlightReport
            On a clean landing and disarm.

        Raises
        ------
        FlightError
            The flight failed (refused or unanswered command, vehicle disarmed or out of
            OFFBOARD in flight, telemetry lost, no disarm after the landing).
        LinkError
            No vehicle heartbeat within ``heartbeat_timeout_s``, or the link broke.
        """
        cfg = self.config
        seq = self.sequencer
        self._say(f"waiting for a vehicle heartbeat on {cfg.connect_url} ({self.link.expect})")
        hb = self.link.wait_heartbeat(
            cfg.heartbeat_timeout_s, on_refused=lambda why: self._say(f"refused {why}")
        )
        where = self.link.vehicle_address
        self.autopilot = hb.autopilot
        self.mav_commands = mav_commands(hb.autopilot)
        self._say(
            f"vehicle {self.link.target_system}/{self.link.target_component} found"
            f"{'' if where is None else f' at {where[0]}:{where[1]}'} "
            f"({autopilot_name(hb.autopilot)}, mode {mode_name(hb.autopilot, hb.custom_mode)})"
        )
        version, early = self.link.request_autopilot_version(cfg.version_timeout_s)
        self._say(f"firmware: {firmware_name(hb.autopilot, version)}")
        self.px4_version = px4_version_of(hb.autopilot, version)
        try:
            self.output, why = choose_output(cfg.output, hb.autopilot, version)
        except ValueError as exc:
            raise FlightError(str(exc)) from None
        self._say(f"output {self.output}: {why}")
        early += self._prepare(hb.autopilot, version)
        self._act(seq.on_vehicle_found(bool(hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)))
        latest = None  # what came while the version was asked for: all handled, but only
        for msg in early:  # the newest sample answered (older ones are stale: answering them
            tel = self._on_message(msg)  # now would make the latency probe measure the wait)
            if tel is not None:
                latest = tel
        if latest is not None:
            self._on_sample(latest)
        last_sample_wall = time.monotonic()
        while seq.phase is not Phase.DONE:
            now = time.monotonic()
            if now - self._heartbeat_wall_s >= 1.0:
                self.link.send_heartbeat()
                self._heartbeat_wall_s = now
            if now - last_sample_wall > COMMAND_WITHOUT_SAMPLES_S:
                self.commands.service(now)
            got_sample = False
            for msg in self.link.receive(0.05):
                tel = self._on_message(msg)
                if tel is not None:
                    self._on_sample(tel)
                    got_sample = True
                if seq.phase is Phase.DONE:
                    break
            now = time.monotonic()
            if got_sample:
                last_sample_wall = now
            self._act(seq.on_wall_clock(now, now - last_sample_wall, self.stream_report()))
        if self.thrust is not None:
            self._say(self.thrust.report())
        return self.report


def autopilot_name(autopilot: int) -> str:
    """A HEARTBEAT ``autopilot`` said plainly ("PX4", "ArduPilot", or its number)."""
    names = {mavlink.MAV_AUTOPILOT_PX4: "PX4", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot"}
    return names.get(autopilot, f"autopilot {autopilot}")
