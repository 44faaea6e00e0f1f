"""The simulated vehicle behind MAVLink 2 endpoints, behaving like a PX4 SITL vehicle.

The server owns the clock: physics advances in integer microsecond ticks and every message it
sends carries that simulated time. Three timing modes: real time (deadlines on the wall clock,
never ``sleep(dt)``, so no drift), faster than real time (the same deadlines scaled by a speed
factor) and lockstep (the physics waits for the actuator target answering the last HIGHRES_IMU
sample). The actuator interface is docs/conventions.md's: SET_ACTUATOR_CONTROL_TARGET group 0
drives the motors while armed in OFFBOARD.

``VehicleServer`` composes the parts, one job each: ``link`` (endpoints, receiving),
``streams`` (one encoder per message), ``commands`` (what comes in), ``commander`` (arming,
modes, failsafe, land detection: pure rules), ``clock`` (pacing, lockstep, timing figures) and
``flight`` (the vehicle's own loops: ``navigator`` for the built-in modes, ``autopilot`` for
the loops, which also fly OFFBOARD position and attitude setpoints).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable
from typing import TextIO

import numpy as np

from plant_sitl import stream_modes, streams
from plant_sitl.arducopter import ArduCopterCommander
from plant_sitl.autopilot import BuiltinAutopilot
from plant_sitl.battery import Battery
from plant_sitl.clock import Pacer, TimingStats, awaiting, wait_for_answers
from plant_sitl.commander import (
    ArmingChanged,
    BuiltinCommand,
    Commander,
    Engaged,
    Event,
    ModeChanged,
    Notice,
)
from plant_sitl.commands import Commands
from plant_sitl.config import ServerConfig
from plant_sitl.flight import FlightModes
from plant_sitl.guided import GuidedFlight
from plant_sitl.link import (
    Link,
    RejectionReports,
    interval_us_from_hz,
    parse_link_url,
    receive,
)
from plant_sitl.mission_store import MissionStore
from plant_sitl.motors import HoverThrustLearner, MotorModel
from plant_sitl.param_protocol import ParamProtocol
from plant_sitl.streams import (
    STREAMS,
    euler_from_q,
)
from plant_sitl.vehicle_model import GRAVITY_M_S2
from quadlink.logs import TRUTH_LOG_COLUMNS
from quadlink.mav import mavlink
from quadlink.signing import SigningSession

__all__ = ["ServerConfig", "VehicleServer", "euler_from_q", "interval_us_from_hz", "parse_link_url"]
"""The server; and three edge conversions tests/test_mav_link.py reaches through this module
(``from plant_sitl import server``), whose homes are ``plant_sitl.link`` and ``.streams``."""

_SEVERITY = {
    "info": mavlink.MAV_SEVERITY_INFO,
    "warning": mavlink.MAV_SEVERITY_WARNING,
    "critical": mavlink.MAV_SEVERITY_CRITICAL,
}


LOOP_HZ = 250.0
"""Rate of the vehicle's own loops (built-in modes, OFFBOARD position and attitude setpoints),
as PX4 runs its multicopter attitude controller; the physics runs at ``physics_hz`` and the
command is held in between. A tenth of the attitude loop's period at its 12 rad/s bandwidth,
and a quarter of the work of running them at every 1 kHz tick (they are Python)."""


class VehicleServer:
    """The vehicle: dynamics and sensors behind MAVLink links, with modes, arming, failsafe.

    Parameters
    ----------
    quad : plant_sitl.dynamics.Quadrotor
        The simulated rigid body; its physics rate should be ``config.physics_hz``.
    sensors : plant_sitl.sensors.SensorModel
        Turns the truth into what is streamed (NED position and velocity, attitude, body
        FRD rates and specific force), sampled at most once per tick.
    vehicle : plant_sitl.vehicle_model.VehicleModel
        The truth vehicle: its mass and inertia (SI) tune the built-in autopilot, its maximum
        thrust (N) and body torques (N·m) de-normalise the actuator targets.
    config : ServerConfig
        Links, timing, streams and failsafe.
    truth_log : text file or None
        Where a CSV row of the true state (``quadlink.logs.TRUTH_LOG_COLUMNS``: simulated s,
        NED m and m/s, quaternion scalar last, body rad/s, N, N·m) goes at every HIGHRES_IMU.
    log : callable or None
        Takes each operator line (default: stderr, prefixed ``plant-sitl:``).
    signing : quadlink.signing.SigningSession or None
        MAVLink 2 signing, one session for all links (one timestamp, one replay table): then
        only signed, fresh frames are accepted and everything sent is signed.

    Attributes
    ----------
    now_us : int
        Simulated time, µs since start.
    thrust_n, torque_nm : float, numpy.ndarray
        The collective thrust (N) and body FRD torque (N·m) commanded while armed.
    commander : plant_sitl.commander.Commander
        Arming, mode and failsafe state.
    timing : plant_sitl.clock.TimingStats
        Wall-clock figures (latency, jitter, lockstep speed, slips).
    """

    def __init__(
        self,
        quad,
        sensors,
        vehicle,
        config: ServerConfig,
        truth_log: TextIO | None = None,
        log: Callable[[str], None] | None = None,
        signing: SigningSession | None = None,
    ) -> None:
        self.quad = quad
        self.sensors = sensors
        self.vehicle = vehicle
        self.config = config
        self.tick_us = round(1e6 / config.physics_hz)
        self.thrust_max_n = float(vehicle.thrust_max_n)
        self.torque_max_nm = np.asarray(vehicle.torque_max_nm, dtype=float)
        loops = BuiltinAutopilot(
            vehicle.mass_kg, vehicle.inertia_kg_m2, self.thrust_max_n, self.torque_max_nm
        )
        self.ardupilot = config.autopilot == "ardupilot"
        self.flight = GuidedFlight(loops) if self.ardupilot else FlightModes(loops)
        quad.motor_model = MotorModel.default(config.autopilot, config.motor_curve)
        true_hover = vehicle.mass_kg * GRAVITY_M_S2 / self.thrust_max_n
        self.hover = HoverThrustLearner(
            true_hover if config.hover_thrust is None else config.hover_thrust,
            learn=2 if self.ardupilot else 0,
        )
        """MPC_THR_HOVER (PX4: a setting) or MOT_THST_HOVER (ArduCopter: learned in GUIDED,
        ``plant_sitl.motors.HoverThrustLearner``); the vehicle's own loops fly the true hover
        thrust (PX4's converged hover thrust estimate)."""
        self.log = log or (lambda text: print(f"plant-sitl: {text}", file=sys.stderr, flush=True))
        self.streamable = (
            stream_modes.ardupilot_streamable(config.highres_imu)
            if self.ardupilot
            else stream_modes.px4_streamable(config.px4)
        )
        """Names of the streams the firmware emulated has (``plant_sitl.stream_modes``)."""
        self.links = [
            Link(u, config.system_id, config.component_id, self.link_rates_hz(u), self.tick_us,
                 signing, link_id=i)
            for i, u in enumerate(config.links)
        ]  # fmt: skip
        self.signing = signing
        self.truth_log = truth_log
        if truth_log is not None:
            truth_log.write(",".join(TRUTH_LOG_COLUMNS) + "\n")
        self.now_us = 0
        self.commander = (
            ArduCopterCommander()
            if self.ardupilot
            else Commander(
                config.offboard_timeout_s, config.failsafe, config.landed_disarm_s, config.px4
            )
        )
        self.commands = Commands(self)
        self.missions = MissionStore()
        """The mission, fence and rally lists the mission protocol wrote."""
        self._loop_ticks = max(1, round(config.physics_hz / LOOP_HZ))
        self._loop_countdown = 0
        self.battery = Battery()
        self._battery_us = 0
        self._hover_thrust_n = vehicle.mass_kg * GRAVITY_M_S2
        self.params = ParamProtocol(self)
        self.rejections = RejectionReports(len(self.links))
        self.thrust_n = 0.0
        self.torque_nm = np.zeros(3)
        self._truth_cache = quad.truth()
        self._truth_tick_us = 0
        self._sample = None
        self._sample_tick_us = -1
        self._stop = False
        self.lockstep_dropouts = 0
        self.timing = TimingStats()
        self._imu_just_sent = False
        self.apply_motors()

    # --- state -------------------------------------------------------------------------------
    @property
    def on_ground(self) -> bool:
        """Whether the vehicle rests on the ground (truth)."""
        return bool(self.truth().on_ground)

    def truth(self):
        """The true state at the current tick (computed at most once per tick)."""
        if self._truth_tick_us != self.now_us:
            self._truth_cache = self.quad.truth()
            self._truth_tick_us = self.now_us
        return self._truth_cache

    def sensor_sample(self):
        """The sensor sample of the current tick (drawn at most once per tick)."""
        if self._sample_tick_us != self.now_us:
            self._sample = self.sensors.sample(self.truth())
            self._sample_tick_us = self.now_us
        return self._sample

    def battery_now(self) -> Battery:
        """The battery, its charge brought up to now (at the thrust now commanded)."""
        dt_s = (self.now_us - self._battery_us) * 1e-6
        self._battery_us = self.now_us
        load = self.thrust_n / self._hover_thrust_n if self.commander.armed else 0.0
        self.battery.update(load, dt_s)
        return self.battery

    def stop(self) -> None:
        """Ask the run loop to return (signal-safe)."""
        self._stop = True

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT on every link and a line on stderr."""
        self.log(text)
        data = text.encode("ascii", "replace")[:50]
        for link in self.links:
            link.conn.mav.statustext_send(severity, data)

    def report_rejection(self, text: str) -> None:
        """A STATUSTEXT about refused input, rate-limited (``link.RejectionReports``)."""
        text = self.rejections.text(self.now_us, text)
        if text is not None:
            self.statustext(mavlink.MAV_SEVERITY_WARNING, text)

    def execute(self, events: Iterable[Event]) -> None:
        """Carry out the commander's events: messages, motors, heartbeats."""
        for ev in events:
            if isinstance(ev, Notice):
                self.statustext(_SEVERITY[ev.level], ev.text)
                continue
            if isinstance(ev, ArmingChanged):
                if not ev.armed:
                    self.thrust_n, self.torque_nm = 0.0, np.zeros(3)
                else:
                    self.flight.armed_at(self.sensor_sample().p_ned)
                self.apply_motors()
            elif isinstance(ev, ModeChanged | Engaged):
                est = self.sensor_sample()
                self.flight.engage(ev.mode, est.p_ned, est.q, ev.takeoff_alt_m)
                if isinstance(ev, Engaged):
                    continue
            self.statustext(mavlink.MAV_SEVERITY_INFO, ev.text)
            for link in self.links:
                streams.heartbeat(self, link)

    def apply_motors(self) -> None:
        """Command the rigid body: the thrust and torque while armed, nothing disarmed."""
        if self.commander.armed:
            self.quad.set_command(self.thrust_n, self.torque_nm)
        else:
            self.quad.set_command(0.0, np.zeros(3))

    def handle(self, link: Link, msg) -> None:
        """React to one received message (``commands.Commands.handle``)."""
        self.commands.handle(link, msg)

    # --- physics, supervision, telemetry -----------------------------------------------------
    def _supervise(self) -> None:
        """Failsafe on offboard loss, built-in modes, land detection (once per tick)."""
        cmd = self.commander
        if not cmd.armed:
            return
        self.execute(cmd.check_offboard_signal(self.now_us))
        self._loop_countdown -= 1
        loop_due = self._loop_countdown <= 0
        if loop_due:  # the vehicle's own loops run at LOOP_HZ, the command held in between
            self._loop_countdown = self._loop_ticks
        dt_s = self._loop_ticks * self.tick_us * 1e-6
        if cmd.offboard_flying and self.flight.guided:
            self._guided(loop_due, dt_s)
            return
        if cmd.offboard_flying:
            if not loop_due:
                return
            s = self.sensor_sample()
            command = self.flight.offboard(s.p_ned, s.v_ned, s.q, s.gyro_rad_s, dt_s)
            if command is not None:
                self.thrust_n, self.torque_nm = command
                self.apply_motors()
            return
        if not cmd.builtin_flying:
            return
        on_ground = self.on_ground
        if cmd.builtin_command(on_ground) is BuiltinCommand.IDLE:
            self.thrust_n, self.torque_nm = 0.0, np.zeros(3)
        elif loop_due:
            s = self.sensor_sample()
            self.thrust_n, self.torque_nm, done = self.flight.builtin(
                s.p_ned, s.v_ned, s.q, s.gyro_rad_s, dt_s
            )
            if done is not None:
                self.execute(cmd.mode_done(done))
        self.apply_motors()
        self.execute(cmd.check_landing(self.now_us, on_ground))

    def _guided(self, loop_due: bool, dt_s: float) -> None:
        """ArduCopter's GUIDED (``plant_sitl.guided``), and its land detector."""
        on_ground = self.on_ground
        if loop_due:
            s = self.sensor_sample()
            self.thrust_n, self.torque_nm, done = self.flight.fly_guided(
                s.p_ned, s.v_ned, s.q, s.gyro_rad_s, dt_s, self.now_us, on_ground
            )
            if done is not None:
                self.execute(self.commander.mode_done(done))
            self.apply_motors()
            roll, pitch, _ = euler_from_q(s.q)
            self.hover.update(self.thrust_n / self.thrust_max_n, dt_s, on_ground,
                              float(s.v_ned[2]), roll, pitch)  # fmt: skip
        self.execute(self.commander.check_landing(self.now_us, on_ground))

    @property
    def takes_actuator_targets(self) -> bool:
        """False for ArduPilot, which never took them, and for PX4 from 1.14 on, which
        dropped them (``quadlink.px4_release``)."""
        return not self.ardupilot and self.config.px4.takes_actuator_targets

    def mode_rates_hz(self, url: str, table_only: bool = False) -> dict[str, float]:
        """The default stream rates (Hz) of the link on ``url``: its PX4 mode's
        (``URL#mode=NAME``, else ``stream_modes.DEFAULT_URL_MODE``), or ArduPilot's heartbeat.
        ``table_only``: the firmware's mode table alone, without PX4 SITL's ``mavlink stream``
        overrides of the gcs mode (what SET_MESSAGE_INTERVAL's 0 restores)."""
        if self.ardupilot:
            return dict(stream_modes.ARDUPILOT_START_HZ)
        mode = stream_modes.split_mode(url)[1] or stream_modes.DEFAULT_URL_MODE
        if table_only and mode == "gcs":
            mode = "normal"
        return stream_modes.px4_mode_rates(self.config.px4, mode)

    def link_rates_hz(self, url: str) -> dict[str, float]:
        """The rates (Hz) the link on ``url`` starts with: its mode's, then the configured
        overrides (``ServerConfig.rates_hz``), each capped as the firmware caps it.

        Raises
        ------
        ValueError
            An override names a message the firmware emulated does not stream.
        """
        missing = sorted(set(self.config.rates_hz) - self.streamable)
        if missing:
            flavour = "this ArduCopter" if self.ardupilot else self.config.px4.name
            has = ", ".join(n for n in STREAMS if n in self.streamable)
            raise ValueError(f"{flavour} has no {', '.join(missing)} stream; it streams {has}")
        rates = {**self.mode_rates_hz(url), **self.config.rates_hz}
        return {name: self.capped_hz(name, hz) for name, hz in rates.items()}

    def capped_hz(self, name: str, rate_hz: float) -> float:
        """``rate_hz`` of stream ``name`` as the firmware delivers it
        (``stream_modes.capped_interval_us``; 0 stays 0)."""
        interval_us = interval_us_from_hz(rate_hz)
        if interval_us <= 0:
            return 0.0
        imu_hz = self.config.imu_integ_rate_hz
        return 1e6 / stream_modes.capped_interval_us(self.ardupilot, name, interval_us, imu_hz)

    @property
    def loops_flying(self) -> bool:
        """The vehicle's own loops have the motors (built-in modes, or OFFBOARD position and
        attitude setpoints): the physics goes tick by tick (they run at LOOP_HZ)."""
        cmd = self.commander
        return cmd.builtin_flying or (
            cmd.offboard_flying
            and (self.flight.guided or self.flight.offboard_setpoint is not None)
        )

    def _emit_streams(self) -> None:
        self._imu_just_sent = streams.emit_due(self)
        if self._imu_just_sent and self.truth_log is not None:
            self._write_truth()

    def _write_truth(self) -> None:
        s = self.truth()
        armed = self.commander.armed
        thrust = self.thrust_n if armed else 0.0
        tau = self.torque_nm if armed else np.zeros(3)
        motors = self.quad.motor_targets_n
        values = [self.now_us * 1e-6, *s.p_ned, *s.v_ned, *s.q, *s.w_body, thrust, *tau, *motors]
        row = ",".join(f"{v:.9g}" for v in values)
        self.truth_log.write(f"{row},{int(armed)},{int(self.on_ground)}\n")

    def tick(self, max_ticks: int = 1) -> int:
        """Advance the physics, then supervise and send what is due; returns the ticks run.

        With ``max_ticks`` > 1 (lockstep) the physics runs straight to the next due message when
        nothing needs supervising at every tick (disarmed, or in OFFBOARD: the command cannot
        change before the next sample); the built-in modes always run tick by tick."""
        n = 1
        if max_ticks > 1 and not self.loops_flying:
            n = min(max_ticks, streams.ticks_to_next_message(self.links, self.now_us, self.tick_us))
        self.quad.advance(n * self.tick_us * 1e-6)
        self.now_us += n * self.tick_us
        self._supervise()
        if self.rejections.due(self.now_us):
            for text in self.rejections.link_texts(self.now_us, self.links):
                self.statustext(mavlink.MAV_SEVERITY_WARNING, text)
        self._emit_streams()
        self.flush()
        return n

    def flush(self) -> None:
        """Send every link's queued packets."""
        for link in self.links:
            link.buffer.flush()

    def _handle_guarded(self, link: Link, msg) -> None:
        try:
            self.handle(link, msg)
        except (ValueError, TypeError, OverflowError) as exc:
            self.report_rejection(f"{msg.get_type()} ignored: {exc}")

    def poll(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` (wall) for traffic and handle it; True if any came.

        Handling stops at ``timeout_s`` (at least ``link.POLL_BUDGET_S``) after the wait began:
        under a flood the physics tick stays on time and the excess waits in the socket."""
        got = receive(self.links, timeout_s, self._handle_guarded)
        self.flush()
        return got

    # --- the run loop --------------------------------------------------------------------------
    def run(self) -> None:
        """Run until :meth:`stop` is called or ``duration_s`` of simulated time has passed.

        In real time (or scaled) the vehicle sleeps to each tick's deadline, then handles
        everything that arrived meanwhile, then advances the physics: a target acts from a tick
        boundary either way, and the vehicle wakes once per tick however many datagrams come
        (a flood costs their parsing, not a wake-up each). Arrival times for the statistics
        are the kernel's receive stamps, not the time of handling."""
        cfg = self.config
        end_us = None if cfg.duration_s is None else round(cfg.duration_s * 1e6)
        self._emit_streams()
        self.flush()
        pacer = Pacer(self.tick_us * 1e-6 / cfg.speed, self.timing)
        while not self._stop and (end_us is None or self.now_us < end_us):
            if cfg.lockstep and any(lk.lockstep_partner for lk in self.links):
                t_start = time.perf_counter()
                answered = self._lockstep_wait() if awaiting(self.links) else True
                left = 1 << 30 if end_us is None else (end_us - self.now_us) // self.tick_us
                n = self.tick(max_ticks=max(1, left))
                pacer.lockstep_step(t_start, n * self.tick_us * 1e-6, answered)
                continue
            late = pacer.wait_for_tick()
            self.poll(0.0)
            if self.tick() and self._imu_just_sent:
                self.timing.tick_late_s.append(late)
            pacer.ticked()

    def _lockstep_wait(self) -> bool:
        """Handle traffic until every partner answered its last sample (True); a partner silent
        for ``lockstep_wait_s`` (wall) is dropped and the clock falls back to the wall clock
        (False)."""
        wait_s = self.config.lockstep_wait_s
        silent = wait_for_answers(self.links, self.poll, lambda: self._stop, wait_s)
        for link in silent:
            link.lockstep_partner = False
            link.awaiting_stamp_us = None
            self.lockstep_dropouts += 1
            self.log(f"lockstep partner on {link.url} silent for {wait_s:g} s: running on the "
                     "wall clock")  # fmt: skip
        return not silent

    def summary(self) -> str:
        """One line of counters for the end of a run."""
        parts = [f"t={self.now_us * 1e-6:.3f} s"]
        for link in self.links:
            st = link.stats
            rejected = ", ".join(f"{k} {v}" for k, v in link.rejected().items())
            parts.append(
                f"{link.url}: rx {st.received}, targets applied {st.targets_applied}, "
                f"ignored {st.targets_ignored}, refused {st.targets_refused}; dropped {rejected}"
            )
        tm = self.timing
        parts.append(
            f"slips {tm.slips} ({tm.slipped_s:.3f} s not simulated), "
            f"lockstep dropouts {self.lockstep_dropouts}"
        )
        return "; ".join(parts)

    def close(self) -> None:
        """Close every link; keep the signing timestamp (reported if it cannot be)."""
        for link in self.links:
            link.close()
        if self.signing is not None and (problem := self.signing.close()):
            self.log(f"warning: {problem}")
