"""The offboard flight: connect, configure the streams, stream set-points, take OFFBOARD, arm,
fly a mission with the paper's controller on the vehicle's time stamps, land, disarm.

Event driven: every HIGHRES_IMU sample (joined with the latest position and attitude) is
answered by exactly one actuator target computed from it, stamped with its ``time_usec``; the
flight sequence advances between samples, one command in flight at a time. Nothing is ever
re-sent from a timer: when samples stop, commanding stops and the vehicle's failsafe takes over.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, TextIO

import numpy as np

from estimators.kinematics import v_body_from_ned
from offboard.control import Command, LyapunovController, Reference, State
from offboard.inputs import state_from_telemetry
from offboard.latency import LatencyProbe
from offboard.link import Telemetry, TelemetryAssembler, VehicleLink
from offboard.missions import Mission, with_landing
from offboard.nominal_vehicle import NominalVehicle
from offboard.predictor import predict_state
from quadlink import px4
from quadlink.actuators import controls_from_thrust_torque
from quadlink.logs import FLIGHT_LOG_COLUMNS
from quadlink.mav import mavlink

if TYPE_CHECKING:
    from estimators.common import Estimator

STREAM_IDS = (
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    mavlink.MAVLINK_MSG_ID_HIGHRES_IMU,
)
"""The streams the offboard flies on; it sets each to the control rate."""

COMMAND_WITHOUT_SAMPLES_S = 0.1
"""Wall time without samples after which commands (and their retries) are sent from the loop
rather than with the next sample's actuator target."""


PROBE_SETTLE_S = 0.2
"""Vehicle time of streaming before the latency probe starts (``OffboardRunner._settled``);
with 20 replies at 100 Hz it is done before the 0.5 s pre-arm stream is."""


class FlightError(RuntimeError):
    """The flight could not go on; the message says why."""


@dataclass(frozen=True)
class OffboardConfig:
    """What the offboard process needs besides the mission and the vehicle."""

    connect_url: str = "udpin:0.0.0.0:14540"
    rate_hz: float = 100.0
    heartbeat_timeout_s: float = 10.0
    telemetry_timeout_s: float = 1.0
    command_timeout_s: float = 1.0
    command_retries: int = 5
    prearm_stream_s: float = 0.5
    disarm_timeout_s: float = 5.0
    landed_wait_s: float = 1.0
    source_system: int = 1
    source_component: int = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER
    latency_s: float | None = None
    latency_probe_s: float = 2.0

    def __post_init__(self) -> None:
        if self.latency_s is not None and not (
            math.isfinite(self.latency_s) and 0.0 <= self.latency_s <= 0.5
        ):
            raise ValueError(f"latency_s must be between 0 and 0.5 s, got {self.latency_s}")
        for name in ("rate_hz", "heartbeat_timeout_s", "telemetry_timeout_s", "command_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0, got {value}")


@dataclass
class _Pending:
    command: int
    params: tuple[float, ...]
    what: str
    on_accept: Callable[[], None]
    attempts: int = 0
    sent_wall_s: float = -math.inf


@dataclass
class FlightReport:
    """What happened, for the exit message."""

    samples: int = 0
    targets_sent: int = 0
    t_first_s: float | None = None
    t_last_s: float | None = None
    t_armed_s: float | None = None
    messages: list[str] = field(default_factory=list)
    estimator_fallbacks: int = 0


class OffboardRunner:
    """Fly ``mission`` over ``link`` with ``controller`` (``vehicle`` gives the actuator maxima)."""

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
        self.base_mission = mission
        self.mission = with_landing(mission)
        self.vehicle = vehicle
        self.config = config
        self.estimator = estimator
        self._in_flight: deque[tuple[float, tuple[float, float, float]]] | None = None
        self._probe = LatencyProbe() if config.latency_s is None else None
        self.latency_compensated_s = 0.0
        if config.latency_s is not None:
            self._compensate(config.latency_s)
        self.controller = LyapunovController(vehicle, rate_hz=config.rate_hz)
        self.assembler = TelemetryAssembler()
        self.report = FlightReport()
        self._say = say or (lambda text: print(f"offboard: {text}", file=sys.stderr, flush=True))
        self._writer = None
        if log_file is not None:
            self._writer = csv.writer(log_file)
            self._writer.writerow(FLIGHT_LOG_COLUMNS)
        self._queue: list[_Pending] = []
        self._pending: _Pending | None = None
        self._last_stamp_us = -1
        self._last_cmd: Command | None = None
        self._t0_s: float | None = None  # vehicle time of the mission's t = 0 (armed)
        self._armed = False
        self._t0_us: int | None = None  # the same, as the sample's stamp (µs)
        self._stream_since_us: int | None = None
        self._offboard_requested = False
        self._disarm_requested = False
        self._done = False
        self._abort_requested = 0
        self._last_text = ""
        self._heartbeat_wall_s = -math.inf
        self._landed = False
        self._landing_from_abort = False
        self._motors_off_since_us: int | None = None

    # --- latency ------------------------------------------------------------------------------
    def _compensate(self, latency_s: float) -> None:
        """Predict ``latency_s`` ahead (rounded to whole control periods; 0: off)."""
        n_ahead = round(latency_s * self.config.rate_hz)
        zero = (0.0, (0.0, 0.0, 0.0))
        self._in_flight = deque([zero] * (n_ahead + 1), maxlen=n_ahead + 1) if n_ahead > 0 else None
        self.latency_compensated_s = n_ahead / self.config.rate_hz

    def _settled(self, stamp_us: int) -> bool:
        """True once the stream has run PROBE_SETTLE_S: the delay is measured on a loop past
        its first calls (imports, allocations, the stream set-up), which on a slow or loaded
        host answer tens of milliseconds late and would be compensated for the whole flight."""
        since = self._stream_since_us
        return since is not None and (stamp_us - since) * 1e-6 >= PROBE_SETTLE_S

    def _latency_known(self, stamp_us: int) -> bool:
        """True once the latency is set: given, or measured (``offboard.latency``) over at most
        ``latency_probe_s`` of streaming after the pre-arm stream."""
        probe = self._probe
        if probe is None:
            return True
        waited = (stamp_us - self._stream_since_us) * 1e-6
        give_up_s = self.config.prearm_stream_s + self.config.latency_probe_s
        if not probe.finished and waited < give_up_s:
            return False
        self._probe = None
        measured = probe.latency_s()
        if measured is None:
            self._compensate(0.0)
            odd = f", {probe.ignored} on another clock" if probe.ignored else ""
            self._say(
                f"no TIMESYNC answers from the vehicle ({len(probe.delays_s)} usable in "
                f"{waited:.1f} s{odd}): latency compensation off (set it with --latency-ms)"
            )
            return True
        self._compensate(measured)
        what = (
            f"predicting {self.latency_compensated_s * 1e3:g} ms ahead"
            if self.latency_compensated_s > 0
            else "no compensation needed"
        )
        self._say(
            f"sample-to-actuation delay {measured * 1e3:.1f} ms (median of "
            f"{len(probe.delays_s)} TIMESYNC replies): {what}"
        )
        return True

    # --- commands -----------------------------------------------------------------------------
    def _queue_command(
        self, command: int, params: tuple[float, ...], what: str, on_accept=lambda: None
    ) -> None:
        self._queue.append(_Pending(command, params, what, on_accept))

    def _service_commands(self) -> None:
        now = time.monotonic()
        if self._pending is None and self._queue:
            self._pending = self._queue.pop(0)
        p = self._pending
        if p is None or now - p.sent_wall_s < self.config.command_timeout_s:
            return
        if p.attempts > self.config.command_retries:
            raise FlightError(
                f"no COMMAND_ACK for {p.what} after {p.attempts} tries: is the vehicle "
                "still there? (check the link and the vehicle's console)"
            )
        self.link.send_command(p.command, p.params, confirmation=p.attempts)
        p.attempts += 1
        p.sent_wall_s = now

    def _on_ack(self, msg) -> None:
        p = self._pending
        if p is None or msg.command != p.command:
            return
        if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
            return
        self._pending = None
        if msg.result != mavlink.MAV_RESULT_ACCEPTED:
            result = mavlink.enums["MAV_RESULT"][msg.result].name
            why = f" ({self._last_text})" if self._last_text else ""
            raise FlightError(f"the vehicle refused {p.what}: {result}{why}")
        p.on_accept()

    # --- telemetry ----------------------------------------------------------------------------
    def _on_message(self, msg) -> Telemetry | None:
        if not self.link.is_from_vehicle(msg):
            return None
        kind = msg.get_type()
        if kind == "COMMAND_ACK":
            self._on_ack(msg)
        elif kind == "HEARTBEAT":
            self._on_heartbeat(msg)
        elif kind == "EXTENDED_SYS_STATE":
            self._landed = msg.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
        elif kind == "STATUSTEXT":
            self._last_text = msg.text
            self._say(f"vehicle: {msg.text}")
        elif kind == "TIMESYNC":
            if self._probe is not None and msg.tc1 != 0:
                self._probe.on_reply(msg.tc1, msg.ts1)
        else:
            return self.assembler.add(msg)
        return None

    def _on_heartbeat(self, msg) -> None:
        armed = bool(msg.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        main, _ = px4.modes_from_custom_mode(msg.custom_mode)
        flying = self._t0_s is not None and not self._disarm_requested
        if flying and self._armed and not armed:
            raise FlightError("the vehicle disarmed during the flight (failsafe or another client)")
        if flying and self._offboard_requested and main != px4.MAIN_OFFBOARD:
            now = px4.mode_name(msg.custom_mode)
            raise FlightError(f"the vehicle left OFFBOARD during the flight (now {now})")
        if self._disarm_requested and not armed:
            self._done = True

    # --- flight sequence ----------------------------------------------------------------------
    def _configure(self) -> None:
        interval_us = round(1e6 / self.config.rate_hz)
        for msg_id in STREAM_IDS:
            name = mavlink.mavlink_map[msg_id].msgname
            self._queue_command(
                mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                (msg_id, interval_us),
                f"{name} at {self.config.rate_hz:g} Hz",
            )

    def _request_offboard(self) -> None:
        self._offboard_requested = True
        self._queue_command(
            mavlink.MAV_CMD_DO_SET_MODE,
            (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, px4.MAIN_OFFBOARD, 0),
            "OFFBOARD mode",
        )
        self._queue_command(
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), "arming", on_accept=self._on_armed
        )

    def _on_armed(self) -> None:
        self._armed = True
        self._t0_s = self.report.t_last_s
        self._t0_us = self._last_stamp_us
        self.report.t_armed_s = self._t0_s
        self._say(
            f"armed in OFFBOARD at vehicle t = {self._t0_s:.3f} s: flying {self.mission.name}"
        )

    def _request_disarm(self) -> None:
        if self._disarm_requested:
            return
        self._disarm_requested = True
        self._queue_command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,), "disarming")

    def request_abort(self) -> None:
        """Ctrl-C: first land from where the vehicle is, then (again) disarm at once."""
        self._abort_requested += 1

    def _handle_abort(self, tel: Telemetry, t_m: float | None) -> None:
        if not self._abort_requested:
            return
        if t_m is None or not self.mission.active(t_m):
            self._say("interrupted: disarming")
            self._request_disarm()
        elif self._abort_requested == 1 and self.mission.t_motors_off_s > t_m:
            if not self._landing_from_abort:
                self._landing_from_abort = True
                yaw = self.mission.reference(t_m).yaw
                self.mission = with_landing(
                    self.base_mission, t_land_s=t_m, p_from_ned=tel.p_ned, yaw=yaw
                )
                self._say(f"interrupted: landing from {np.round(tel.p_ned, 2).tolist()} m")
        else:
            self._say("interrupted again: forced disarm")
            self._disarm_requested = True
            self._queue.clear()
            self._pending = None
            self._queue_command(
                mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, 21196.0), "forced disarm"
            )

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
        self._service_commands()
        # times from integer stamps: the same flight gives the same decisions whatever the
        # vehicle's clock read when it started (float differences of large times would not)
        t_m = None if self._t0_us is None else (tel.stamp_us - self._t0_us) * 1e-6
        self._handle_abort(tel, t_m)
        active = t_m is not None and self.mission.active(t_m) and not self._disarm_requested
        ref: Reference | None = None
        if active:
            ref = self.mission.reference(t_m)
            state = state_from_telemetry(tel, self.estimator, self._last_cmd)
            if self.estimator is not None and state.w_dot_body is None:
                rep.estimator_fallbacks += 1
            if self._in_flight is None:
                cmd = self.controller.update(t_m, state, ref)
            else:
                cmd = self._update_ahead(t_m, tel, state)
        else:
            state = None
            cmd = Command(0.0, np.zeros(3), False)
        controls = controls_from_thrust_torque(
            cmd.thrust_n, cmd.torque_nm, self.vehicle.thrust_max_n, self.vehicle.torque_max_nm
        )
        if self._probe is not None and not self._probe.finished and self._settled(tel.stamp_us):
            # just before the target, so that it is handled when the target is (lockstep too)
            self.link.send_timesync(0, LatencyProbe.ts1_for(tel.stamp_us))
        self.link.send_actuator_target(tel.stamp_us, controls)
        if self._in_flight is not None:
            self._in_flight.append((cmd.thrust_n, tuple(cmd.torque_nm.tolist())))
        rep.targets_sent += 1
        self._last_cmd = cmd
        if self._writer is not None and t_m is not None:
            self._log_row(tel, t_m, active, ref, state, cmd)
        if self._stream_since_us is None:
            self._stream_since_us = tel.stamp_us
        if (
            not self._offboard_requested
            and not self._abort_requested
            and self._pending is None
            and not self._queue
            and (tel.stamp_us - self._stream_since_us) * 1e-6 >= self.config.prearm_stream_s
            and self._latency_known(tel.stamp_us)
        ):
            self._request_offboard()
        if t_m is not None and t_m >= self.mission.t_motors_off_s:
            if self._motors_off_since_us is None:
                self._motors_off_since_us = tel.stamp_us
            waited = (tel.stamp_us - self._motors_off_since_us) * 1e-6
            if self._landed or waited >= self.config.landed_wait_s:
                self._request_disarm()

    def _update_ahead(self, t_m: float, tel: Telemetry, state: State) -> Command:
        """Latency compensation (``OffboardConfig.latency_s``, rounded to whole control periods):
        control the state predicted where the targets already sent will have taken the vehicle
        when this one acts, for the reference of that time (see ``offboard.predictor``)."""
        period = 1.0 / self.config.rate_hz
        applied, *commands = self._in_flight  # the oldest acts now, the others are on their way
        p, v_ned, q, w = predict_state(
            (tuple(state.p_ned.tolist()), tuple(tel.v_ned.tolist()), tuple(state.q.tolist()),
             tuple(state.w_body.tolist())),
            commands, period, self.vehicle, applied,
        )  # fmt: skip
        t_ahead = t_m + len(commands) * period
        ahead = State(p, v_body_from_ned(np.array(q), np.array(v_ned)), q, w)
        return self.controller.update(t_ahead, ahead, self.mission.reference(t_ahead))

    def _log_row(self, tel, t_m, active, ref, state, cmd) -> None:
        ref = ref or self.mission.reference(t_m)
        q_d = self.controller.diagnostics().q_d if active else np.array([0.0, 0.0, 0.0, 1.0])
        v_b = state.v_body if state is not None else v_body_from_ned(tel.q, tel.v_ned)
        row = [tel.t_s, t_m, int(active), *ref.p, *ref.v, ref.yaw, *tel.p_ned, *v_b, *tel.q,
               *tel.gyro_rad_s, *q_d, cmd.thrust_n, *cmd.torque_nm, int(cmd.saturated)]  # fmt: skip
        self._writer.writerow(f"{x:.9g}" for x in row)

    # --- main loop ----------------------------------------------------------------------------
    def run(self) -> FlightReport:
        """Fly; returns the report on success, raises FlightError or LinkError otherwise."""
        cfg = self.config
        self._say(f"waiting for a vehicle heartbeat on {cfg.connect_url}")
        hb = self.link.wait_heartbeat(cfg.heartbeat_timeout_s)
        self._say(
            f"vehicle {self.link.target_system}/{self.link.target_component} found "
            f"(autopilot {hb.autopilot}, mode {px4.mode_name(hb.custom_mode)})"
        )
        self._configure()
        last_sample_wall = time.monotonic()
        disarm_wall: float | None = None
        while not self._done:
            now = time.monotonic()
            if now - self._heartbeat_wall_s >= 1.0:
                self.link.send_heartbeat()
                self._heartbeat_wall_s = now
            if now - last_sample_wall > COMMAND_WITHOUT_SAMPLES_S:
                self._service_commands()
            got_sample = False
            for msg in self.link.receive(0.05):
                tel = self._on_message(msg)
                if tel is not None:
                    self._on_sample(tel)
                    got_sample = True
                if self._done:
                    break
            now = time.monotonic()
            if got_sample:
                last_sample_wall = now
            elif now - last_sample_wall > cfg.telemetry_timeout_s:
                raise FlightError(
                    f"no telemetry from the vehicle for {cfg.telemetry_timeout_s:g} s: stopped "
                    "commanding (the vehicle's failsafe takes over)"
                )
            if self._disarm_requested and disarm_wall is None:
                disarm_wall = now
            if disarm_wall is not None and now - disarm_wall > cfg.disarm_timeout_s:
                raise FlightError("the vehicle did not report disarmed after the landing")
        return self.report
