"""The offboard's flight sequence as a pure state machine: no MAVLink, no sockets, no clock.

The runner (``offboard.runner``) feeds it what happened (a sample's stamp, a decoded heartbeat,
the vehicle's answer to a command, the wall time after each receive) and carries out the actions
it returns, in order: queue a command (:class:`Send`), drop the queued ones
(:class:`ClearCommands`), set the streams (:class:`ConfigureStreams`), start the mission clock
(:class:`StartMission`), tell the operator (:class:`Say`), give up (:class:`Fail`).

The phases (:class:`Phase`) and what moves the flight from one to the next:

- WAIT_VEHICLE: until a vehicle heartbeat; then the streams are set to the control rate.
- PRE_ARM_STREAM: zero actuator targets answer every sample, until the stream has run
  ``prearm_stream_s`` (vehicle time), every command is answered, the streams came at the rate
  asked (``stream_check_hz``: :meth:`FlightSequencer.on_stream_report`) and the latency is
  known; then OFFBOARD and arming are asked for, in that order.
- REQUEST_OFFBOARD, ARMING: waiting for the vehicle to accept each (a refusal fails the flight).
- FLYING: armed; the mission's clock runs from the sample before the arming ACK. The vehicle
  disarming or leaving OFFBOARD fails the flight.
- LANDING: the first Ctrl-C while the motors run: a landing from where the vehicle is; when
  its motors stop, the Ctrl-C still stands and the vehicle is disarmed at once.
- MOTORS_OFF: past the mission's ``t_motors_off_s``; once the vehicle says it is on the ground,
  or after ``landed_wait_s``, it is disarmed.
- DISARMING: disarm asked for (end of the mission, or Ctrl-C while the motors are off; a second
  Ctrl-C while they run forces it); done when a heartbeat says disarmed, failed after
  ``disarm_timeout_s`` of wall time.
- HANDING_BACK: with a hand-back (``hand_back`` "hold" or "land"), at the mission's end the
  vehicle is asked for AUTO.LOITER or AUTO.LAND instead of the offboard's own landing; done
  when it accepts (it flies on by itself).
- DONE, FAILED: the end.

A vehicle already armed when found (flying, e.g. after a ground station's take-off) is taken
over where it is: no arming, no take-off; the mission is :func:`~offboard.missions.from_hover`
of the one asked for, its clock starting at the first sample, and OFFBOARD is asked for after
the pre-arm stream (the stream already flies the hold, so the switch is seamless). Its default
hand-back is "hold": the vehicle is given back as it was found.

Whatever the phase, the flight fails when samples stop for ``telemetry_timeout_s`` of wall time,
and any refused command fails it.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from offboard.missions import Mission, from_hover, with_landing
from offboard.streamcheck import StreamReport


class FlightError(RuntimeError):
    """The flight could not go on; the message says why."""


class Phase(enum.Enum):
    """Where the flight is (module docstring)."""

    WAIT_VEHICLE = "wait vehicle"
    PRE_ARM_STREAM = "pre-arm stream"
    REQUEST_OFFBOARD = "request OFFBOARD"
    ARMING = "arming"
    FLYING = "flying"
    LANDING = "landing"
    MOTORS_OFF = "motors off"
    DISARMING = "disarming"
    HANDING_BACK = "handing back"
    DONE = "done"
    FAILED = "failed"


class Request(enum.Enum):
    """The commands the sequencer asks for; the value is what the messages call them."""

    STREAM_RATE = "stream rate"
    OFFBOARD = "OFFBOARD mode"
    ARM = "arming"
    DISARM = "disarming"
    FORCED_DISARM = "forced disarm"
    HOLD = "AUTO.LOITER mode"
    LAND = "AUTO.LAND mode"


@dataclass(frozen=True)
class Send:
    """Queue ``request`` behind the commands already queued."""

    request: Request


@dataclass(frozen=True)
class ClearCommands:
    """Drop every queued command and the one waiting for its answer."""


@dataclass(frozen=True)
class ConfigureStreams:
    """Set the telemetry streams to the control rate (one :attr:`Request.STREAM_RATE` each)."""


@dataclass(frozen=True)
class StartMission:
    """Armed: the mission's t = 0 is the sample at vehicle time ``t_s``."""

    t_s: float


@dataclass(frozen=True)
class Say:
    """Tell the operator ``text``."""

    text: str


@dataclass(frozen=True)
class Fail:
    """The flight cannot go on, because of ``reason``."""

    reason: str


Action = Send | ClearCommands | ConfigureStreams | StartMission | Say | Fail


class SampleStep(NamedTuple):
    """What :meth:`FlightSequencer.on_sample` decided for one sample."""

    t_mission_s: float | None
    """Mission time (s) of the sample; None before arming."""
    active: bool
    """True when the controller flies this sample (else the motors get zero)."""
    actions: list[Action]


_FLIGHT = (Phase.FLYING, Phase.LANDING, Phase.MOTORS_OFF)

REFUSAL_HINTS: dict[Request, str] = {
    Request.STREAM_RATE: "it cannot stream that message at that rate: use a lower control rate "
    "or a firmware that streams it",
    Request.OFFBOARD: "it takes OFFBOARD (ArduCopter: GUIDED) only with setpoints arriving "
    "(PX4: within COM_OF_LOSS_T) and a valid position estimate: check the link, the output "
    "(--output) and the vehicle's messages",
    Request.ARM: "it arms only on the ground, in a mode that allows arming, with its pre-arm "
    "checks passed: read its messages (a ground station lists them)",
    Request.DISARM: "it disarms only once landed: land it first, or press Ctrl-C twice for a "
    "forced disarm",
    Request.FORCED_DISARM: "not even forced: use the ground station's kill switch",
    Request.HOLD: "switch its mode from a ground station",
    Request.LAND: "switch its mode from a ground station",
}
"""What to do about each refused request (``FlightSequencer.on_command_answer``)."""
_RESULT_MEANS = {
    "MAV_RESULT_TEMPORARILY_REJECTED": "not in its present state",
    "MAV_RESULT_UNSUPPORTED": "it does not support the command",
    "MAV_RESULT_FAILED": "it tried and failed",
    "MAV_RESULT_DENIED": "it will not do it",
}

HAND_BACKS = ("auto", "none", "hold", "land")
"""What may happen at the mission's end (``FlightSequencer`` ``hand_back``)."""
"""Armed in OFFBOARD, no disarm asked for: the vehicle must stay so."""


class FlightSequencer:
    """The flight sequence of ``mission`` (``with_landing`` of it is flown; module docstring).

    Parameters
    ----------
    mission : Mission
        The mission without its landing.
    prearm_stream_s : float
        Vehicle time (s) of zero targets streamed before OFFBOARD is asked for.
    landed_wait_s : float
        Vehicle time (s) after the motors stop after which the vehicle is disarmed even
        without its saying it is on the ground.
    telemetry_timeout_s, disarm_timeout_s : float
        Wall time (s) without samples, and from the disarm request to a disarmed heartbeat,
        after which the flight fails.
    hand_back : str
        The mission's end: "none" (the offboard lands and disarms), "hold" or "land" (the
        vehicle is switched to AUTO.LOITER or AUTO.LAND and flies on by itself), "auto"
        ("none" from the ground, "hold" for a vehicle taken over in flight).
    stream_check_hz : float or None
        The rate (Hz) the streams were asked at: OFFBOARD waits for a
        :meth:`on_stream_report` saying they come at about it. None: not checked.
    """

    def __init__(
        self,
        mission: Mission,
        *,
        prearm_stream_s: float = 0.5,
        landed_wait_s: float = 1.0,
        telemetry_timeout_s: float = 1.0,
        disarm_timeout_s: float = 5.0,
        hand_back: str = "auto",
        stream_check_hz: float | None = None,
    ) -> None:
        if hand_back not in HAND_BACKS:
            raise ValueError(f"hand_back must be one of {', '.join(HAND_BACKS)}, not {hand_back!r}")
        self.requested_mission = mission
        self.base_mission = mission
        self.mission = with_landing(mission)
        self.hand_back = hand_back
        self.takeover = False
        self.prearm_stream_s = prearm_stream_s
        self.landed_wait_s = landed_wait_s
        self.telemetry_timeout_s = telemetry_timeout_s
        self.disarm_timeout_s = disarm_timeout_s
        self.phase = Phase.WAIT_VEHICLE
        self.stream_check_hz = stream_check_hz
        self.streams_ok = stream_check_hz is None
        """True once the streams came at the rate asked (or when they are not checked)."""
        self.stream_since_us: int | None = None
        """Stamp (µs) of the first sample answered."""
        self.t0_us: int | None = None
        """Stamp (µs) of the mission's t = 0 (the last sample before the arming ACK)."""
        self.aborts = 0
        self.landed = False
        self.last_text = ""
        self.abandoned: str | None = None
        """Why the flight was given up on the ground (it fails once disarmed)."""
        self._last_sample: tuple[int, float] | None = None
        self._landing_from_abort = False
        self._motors_off_since_us: int | None = None
        self._disarm_since_s: float | None = None

    @property
    def disarm_requested(self) -> bool:
        """True once a disarm has been asked for."""
        return self.phase in (Phase.DISARMING, Phase.DONE)

    def mission_time_s(self, stamp_us: int) -> float | None:
        """Mission time (s) at ``stamp_us``, None before arming. From the integer stamps: the
        same flight gives the same decisions whatever the vehicle's clock read when it started
        (float differences of large times would not)."""
        return None if self.t0_us is None else (stamp_us - self.t0_us) * 1e-6

    def _fail(self, reason: str) -> list[Action]:
        self.phase = Phase.FAILED
        return [Fail(reason)]

    def _request_disarm(self) -> list[Action]:
        if self.disarm_requested:
            return []
        self.phase = Phase.DISARMING
        return [Send(Request.DISARM)]

    # --- inputs -------------------------------------------------------------------------------
    def on_vehicle_found(self, armed: bool = False) -> list[Action]:
        """The vehicle's first heartbeat (``armed``: it already flies): set its streams, then
        stream targets (zero ones; for a vehicle taken over, the hold where it is)."""
        self.phase = Phase.PRE_ARM_STREAM
        self.takeover = armed
        if self.hand_back == "auto":
            self.hand_back = "hold" if armed else "none"
        if self.hand_back != "none":
            self.mission = self.base_mission
        actions: list[Action] = [ConfigureStreams()]
        if armed:
            actions.append(Say("the vehicle is armed: taking it over where it flies, no take-off"))
        return actions

    def request_abort(self) -> None:
        """Ctrl-C (signal handler: only counts; the next sample acts on it)."""
        self.aborts += 1

    def on_status_text(self, text: str) -> list[Action]:
        """The vehicle's STATUSTEXT: shown, and kept to explain a refusal."""
        self.last_text = text
        return [Say(f"vehicle: {text}")]

    def on_landed_state(self, on_ground: bool) -> None:
        """EXTENDED_SYS_STATE's landed state."""
        self.landed = on_ground

    def on_heartbeat(self, armed: bool, in_offboard: bool, mode: str) -> list[Action]:
        """A vehicle heartbeat: ``armed``, whether its mode is OFFBOARD, the mode's name."""
        if self.phase in _FLIGHT:
            if not armed:
                why = "failsafe or another client"
                return self._fail(f"the vehicle disarmed during the flight ({why})")
            if not in_offboard:
                return self._fail(
                    f"the vehicle left OFFBOARD during the flight for {mode}; the offboard "
                    "stops commanding, so it stays there (it would return to OFFBOARD only if "
                    "setpoints came back)"
                )
        if self.disarm_requested and not armed:
            if self.abandoned is not None:
                return self._fail(self.abandoned)
            self.phase = Phase.DONE
        return []

    def on_no_response(self, reason: str) -> list[Action]:
        """The vehicle did not respond to the targets on the ground (``offboard.response``):
        the motors get zero, it is disarmed, and then the flight fails with ``reason``."""
        if self.phase is not Phase.FLYING:
            return []
        self.abandoned = f"{reason} (disarmed on the ground)"
        return [Say(f"{reason}; disarming"), *self._request_disarm()]

    def on_command_answer(
        self, request: Request, accepted: bool, what: str, result: str
    ) -> list[Action]:
        """The vehicle's final answer to a command (``what``: its description, ``result``: the
        MAV_RESULT's name). A refusal fails the flight, with the result, what it means, the
        vehicle's last STATUSTEXT and what to do (:data:`REFUSAL_HINTS`)."""
        if not accepted:
            means = _RESULT_MEANS.get(result)
            why = f" ({means})" if means else ""
            said = f"; the vehicle said: {self.last_text!r}" if self.last_text else ""
            if request is Request.STREAM_RATE:
                return self._fail(_stream_refused(what, f"{result}{why}{said}"))
            hint = REFUSAL_HINTS.get(request, "read the vehicle's messages")
            return self._fail(f"the vehicle refused {what}: {result}{why}{said}; {hint}")
        if request in (Request.HOLD, Request.LAND) and self.phase is Phase.HANDING_BACK:
            self.phase = Phase.DONE
            return [Say(f"handed back: the vehicle flies on in {request.value.split()[0]}")]
        if request is Request.OFFBOARD and self.phase is Phase.REQUEST_OFFBOARD:
            if self.takeover:
                self.phase = Phase.FLYING
                return [Say(f"in OFFBOARD: flying {self.mission.name}")]
            self.phase = Phase.ARMING
        elif request is Request.ARM and self._last_sample is not None:
            # armed: the mission's clock starts (even if a Ctrl-C already asked for a disarm)
            self.t0_us, t0_s = self._last_sample
            if self.phase in (Phase.REQUEST_OFFBOARD, Phase.ARMING):
                self.phase = Phase.FLYING
            text = f"armed in OFFBOARD at vehicle t = {t0_s:.3f} s: flying {self.mission.name}"
            return [StartMission(t0_s), Say(text)]
        return []

    def on_sample(
        self, stamp_us: int, t_s: float, p_ned: np.ndarray, yaw_rad: float = 0.0
    ) -> SampleStep:
        """A new sample (stamps increase), before its target is computed: Ctrl-C is handled and
        the step says whether the controller flies it. ``p_ned`` (m) is where a landing after
        Ctrl-C starts from, and with ``yaw_rad`` where a take-over starts."""
        self._last_sample = (stamp_us, t_s)
        actions: list[Action] = []
        if self.takeover and self.t0_us is None:
            actions += self._take_over(stamp_us, t_s, p_ned, yaw_rad)
        t_m = self.mission_time_s(stamp_us)
        actions += self._on_abort(t_m, p_ned) if self.aborts else []
        active = t_m is not None and self.mission.active(t_m) and not self.disarm_requested
        return SampleStep(t_m, active, actions)

    def _take_over(self, stamp_us: int, t_s: float, p_ned, yaw_rad: float) -> list[Action]:
        """The first sample of a vehicle taken over: the mission starts here, from here."""
        self.base_mission = from_hover(self.requested_mission, p_ned, yaw_rad)
        self.mission = (
            self.base_mission if self.hand_back != "none" else with_landing(self.base_mission)
        )
        self.t0_us = stamp_us
        where = np.round(np.asarray(p_ned, dtype=float), 2).tolist()
        return [
            StartMission(t_s),
            Say(f"mission clock starts at {where} m, vehicle t = {t_s:.3f} s"),
        ]

    def _on_abort(self, t_m: float | None, p_ned: np.ndarray) -> list[Action]:
        """Ctrl-C: with the motors off, disarm; the first while they run, land from ``p_ned``;
        another while they run, force the disarm (again at every sample until disarmed)."""
        if t_m is None or not self.mission.active(t_m):
            return [Say("interrupted: disarming"), *self._request_disarm()]
        if self.aborts == 1:
            if self._landing_from_abort:
                return []
            self._landing_from_abort = True
            yaw = self.mission.reference(t_m).yaw
            self.mission = with_landing(self.base_mission, t_land_s=t_m, p_from_ned=p_ned, yaw=yaw)
            if self.phase is Phase.FLYING:
                self.phase = Phase.LANDING
            return [Say(f"interrupted: landing from {np.round(p_ned, 2).tolist()} m")]
        self.phase = Phase.DISARMING
        forced = [ClearCommands(), Send(Request.FORCED_DISARM)]
        return [Say("interrupted again: forced disarm"), *forced]

    def after_target(
        self, stamp_us: int, commands_idle: bool, latency_known: Callable[[int], bool]
    ) -> list[Action]:
        """After the sample's target went out: the pre-arm stream and the end of the landing.
        ``commands_idle``: no command queued or waiting for its answer. ``latency_known(stamp)``
        is asked only once everything else allows OFFBOARD (it may settle the measurement)."""
        if self.stream_since_us is None:
            self.stream_since_us = stamp_us
        actions: list[Action] = []
        if (
            self.phase is Phase.PRE_ARM_STREAM
            and not self.aborts
            and commands_idle
            and (stamp_us - self.stream_since_us) * 1e-6 >= self.prearm_stream_s
            and self.streams_ok
            and latency_known(stamp_us)
        ):
            self.phase = Phase.REQUEST_OFFBOARD
            actions += [Send(Request.OFFBOARD)] if self.takeover else [
                Send(Request.OFFBOARD), Send(Request.ARM)]  # fmt: skip
        t_m = self.mission_time_s(stamp_us)
        if (
            t_m is not None
            and self.hand_back != "none"
            and self.phase is Phase.FLYING
            and t_m >= self.mission.t_end_s
        ):
            self.phase = Phase.HANDING_BACK
            actions.append(Send(Request.HOLD if self.hand_back == "hold" else Request.LAND))
        if t_m is not None and t_m >= self.mission.t_motors_off_s:
            if self.phase is Phase.FLYING:
                self.phase = Phase.MOTORS_OFF
            if self._motors_off_since_us is None:
                self._motors_off_since_us = stamp_us
            waited = (stamp_us - self._motors_off_since_us) * 1e-6
            if self.landed or waited >= self.landed_wait_s:
                actions += self._request_disarm()
        return actions

    def on_stream_report(self, report: StreamReport) -> list[Action]:
        """The streams measured after every rate asked was answered (before OFFBOARD): go on
        when each checked one comes at about the rate asked, else fail (nothing is armed)."""
        if self.streams_ok or self.phase is not Phase.PRE_ARM_STREAM:
            return []
        slow = report.too_slow()
        over = f"over {report.window_s:.2f} s of vehicle time"
        if not slow:
            self.streams_ok = True
            return [Say(f"streams {over}: {report.describe()} (asked {report.asked_hz:g} Hz)")]
        answers = ", ".join(f"{k} {report.answer(k)}" for k in slow)
        return self._fail(
            f"the vehicle sends {', '.join(slow)} below the {report.asked_hz:g} Hz asked "
            f"(measured {over}: {report.describe()}; its answers: {answers}): nothing was "
            "armed. Ask for a rate the vehicle gives (--rate-hz; PX4 sends HIGHRES_IMU at most "
            "at IMU_INTEG_RATE, 200 Hz by default; ArduCopter at most 0.8 x SCHED_LOOP_RATE), "
            "or free the link's bandwidth"
        )

    def on_wall_clock(
        self, now_s: float, since_sample_s: float, streams: StreamReport | None = None
    ) -> list[Action]:
        """After each receive: the wall time (s), how long since the last sample (s), and, to
        explain a vehicle that never sent one, the ``streams`` measured so far."""
        if since_sample_s > self.telemetry_timeout_s and self._last_sample is None and streams:
            return self._fail(_no_imu(streams, since_sample_s))
        if since_sample_s > self.telemetry_timeout_s:
            return self._fail(
                f"no telemetry from the vehicle for {self.telemetry_timeout_s:g} s: stopped "
                "commanding (the vehicle's failsafe takes over)"
            )
        if self.disarm_requested and self._disarm_since_s is None:
            self._disarm_since_s = now_s
        since = self._disarm_since_s
        if since is not None and now_s - since > self.disarm_timeout_s:
            return self._fail("the vehicle did not report disarmed after the landing")
        return []


_NO_HIGHRES_IMU = (
    "HIGHRES_IMU is the offboard's control sample; an ArduPilot build for a board with 1 MB of "
    "flash (HAL_PROGRAM_SIZE_LIMIT_KB <= 1024) leaves it out, and its RAW_IMU/SCALED_IMU "
    "(int16 mG and mrad/s, stamped when sent, not when sampled) are not flown on "
    "(offboard.streamcheck says why): use a board with more flash, or PX4"
)


def _stream_refused(what: str, answer: str) -> str:
    """A refused stream rate (``answer``: the result, what it means, the vehicle's text), said
    with what to do (HIGHRES_IMU: ``_NO_HIGHRES_IMU``)."""
    text = f"the vehicle refused {what}: {answer}; nothing was armed"
    if what.startswith("HIGHRES_IMU"):
        return f"{text}. {_NO_HIGHRES_IMU}"
    return f"{text}. {REFUSAL_HINTS[Request.STREAM_RATE]}"


def _no_imu(streams: StreamReport, waited_s: float) -> str:
    """A vehicle that answered the rates but sent no HIGHRES_IMU (no sample ever came)."""
    others = f"; it sends {', '.join(streams.alternatives)} instead" if streams.alternatives else ""
    return (
        f"no HIGHRES_IMU came in {waited_s:.1f} s (asked at {streams.asked_hz:g} Hz, the "
        f"vehicle answered {streams.answer('HIGHRES_IMU')}; measured: {streams.describe()}"
        f"{others}): nothing was armed. {_NO_HIGHRES_IMU}"
    )
