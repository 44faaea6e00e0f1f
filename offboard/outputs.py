"""What the offboard sends each sample, by ``--output`` (pure, no I/O).

* ``actuators`` (default): the paper's full controller, thrust and body torques as a
  SET_ACTUATOR_CONTROL_TARGET (PX4 <= 1.13, plant-sitl).
* ``attitude``: the paper's desired attitude q_d (Eq. 34's thrust direction and the reference
  heading) with its rates omega_d as feed-forward, and the position loop's thrust, as a
  SET_ATTITUDE_TARGET: the vehicle's own attitude loop does the rest.
* ``rates``: body rates omega_cmd = omega_d - 2 K_ATT sgn(q4e) e_q (e_q, q4e: the paper's
  attitude error, Eq. 37; a proportional attitude loop on the error quaternion whose
  feed-forward is the paper's omega_d) and the thrust, as a SET_ATTITUDE_TARGET with the
  attitude ignored: the vehicle's own rate loop does the rest.

Thrust travels normalised as PX4 and ArduPilot (GUID_OPTIONS bit 3) take it: the fraction of
the maximum collective thrust, clipped to [0, 1]. The maximum is the nominal mass's weight over
the vehicle's hover thrust parameter where it has one (``offboard.prepare``), else the nominal
vehicle file's ``thrust_max_n``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from offboard.control.vec import rotation_from_quat
from quadlink import px4_release
from quadlink.mav import mavlink
from quadlink.px4_release import CAPABILITY_SET_ACTUATOR_TARGET

OUTPUTS = ("actuators", "attitude", "rates")
CHOICES = ("auto", *OUTPUTS)
"""``--output`` values: ``auto`` picks the best output the vehicle takes (:func:`choose_output`)."""
K_ATT_PER_S = 6.0
"""Gain of the ``rates`` output's attitude loop (1/s): a third of the bandwidth of the rate loop
it commands (plant-sitl's: 2 zeta omega = 19 1/s), so that the two loops stay apart."""


ATTITUDE_READERS = ("px4", "ardupilot")
"""How a vehicle reads an attitude with body rates in SET_ATTITUDE_TARGET (:func:`reader_of`)."""
BEST_SETPOINT_OUTPUT = {"px4": "attitude", "ardupilot": "attitude"}
"""What ``--output auto`` flies where actuator targets are not taken, by reader: the output with
the lower lockstep RMSE on the paper's scenario (``quad-demo --output X [--px4-version 1.14 |
--autopilot ardupilot]``, docs/conformance.md). On both the attitude output tracks better than
the rate output, which closes the attitude loop here at the offboard's rate (PX4 3.33 against
6.36 mm, ArduCopter 5.64 against 6.44), PX4's without the roll and pitch feed-forward it does
not take."""
ROLL_PITCH_RATE_IGNORE = 0b011
ATTITUDE_IGNORE = 0b1000_0000


@dataclass(frozen=True)
class AttitudeOutput:
    """One SET_ATTITUDE_TARGET: attitude (None: rates only), body rates (rad/s, FRD), thrust
    as a fraction of the maximum, and the ``type_mask`` that says which of them count."""

    q_xyzw: tuple[float, float, float, float] | None
    w_body_rad_s: tuple[float, float, float]
    thrust: float
    type_mask: int = 0


def reader_of(autopilot: int) -> str:
    """``"ardupilot"`` for ArduPilot, else ``"px4"`` (PX4 and vehicles that say nothing: the
    form every reader takes)."""
    return "ardupilot" if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA else "px4"


def attitude_output(
    output: str,
    thrust_n: float,
    thrust_max_n: float,
    q_d: np.ndarray,
    omega_d: np.ndarray,
    e_q: np.ndarray,
    q4e: float,
    reader: str = "px4",
) -> AttitudeOutput:
    """The SET_ATTITUDE_TARGET of the ``attitude`` or ``rates`` output for one controller
    step (module docstring), in the form the vehicle's firmware handles well.

    The attitude output to PX4 (``reader`` "px4") carries q_d with the roll and pitch rates
    ignored and, in the yaw rate field, the desired rate about NED down, ``(R(q_d) omega_d)_z``:
    PX4 (1.13 to 1.16, ``quadlink.px4_release``) adds that field to its attitude loop as
    ``yaw_sp_move_rate`` about NED down, and with roll and pitch rates given it also publishes
    them raw as a second rate setpoint, which its rate loop then flies between attitude updates
    without the attitude error. ArduCopter (``"ardupilot"``) takes all three body rates as the
    attitude loop's feed-forward: type_mask 0 with omega_d.

    Parameters
    ----------
    output : str
        "attitude" or "rates".
    thrust_n : float
        The controller's collective thrust (N).
    thrust_max_n : float
        The thrust that normalises it (N): the fraction sent is clipped to [0, 1].
    q_d : numpy.ndarray
        The desired attitude, scalar last (body FRD to NED).
    omega_d : numpy.ndarray
        The desired body rates (rad/s).
    e_q, q4e : numpy.ndarray, float
        The attitude error's vector and scalar parts (Eq. 37), for the ``rates`` output.
    reader : str
        How the vehicle reads the message, one of ``ATTITUDE_READERS``.

    Returns
    -------
    AttitudeOutput
        What to send.

    Raises
    ------
    ValueError
        An unknown output or reader, or body rates that are not finite.
    """
    if reader not in ATTITUDE_READERS:
        raise ValueError(f"reader must be one of {', '.join(ATTITUDE_READERS)}, not {reader!r}")
    thrust = min(max(float(thrust_n) / float(thrust_max_n), 0.0), 1.0)
    w_d = tuple(float(c) for c in omega_d)
    if output == "attitude":
        q = tuple(float(c) for c in q_d)
        if reader == "ardupilot":
            return AttitudeOutput(q, w_d, thrust, 0)
        R = rotation_from_quat(q)  # row-major: its last row is NED down in the body frame
        yaw_rate_ned = R[6] * w_d[0] + R[7] * w_d[1] + R[8] * w_d[2]
        return AttitudeOutput(q, (0.0, 0.0, yaw_rate_ned), thrust, ROLL_PITCH_RATE_IGNORE)
    if output != "rates":
        raise ValueError(f"output must be one of {', '.join(OUTPUTS[1:])}, not {output!r}")
    sign = 1.0 if q4e >= 0.0 else -1.0
    w = tuple(w_d[i] - 2.0 * K_ATT_PER_S * sign * float(e_q[i]) for i in range(3))
    if not all(math.isfinite(c) for c in w):
        raise ValueError(f"body rates {w} are not finite")
    return AttitudeOutput(None, w, thrust, ATTITUDE_IGNORE)


_VERSION_TYPES = {0: "dev", 64: "alpha", 128: "beta", 192: "rc", 255: "release"}


def firmware_name(autopilot: int, version) -> str:
    """The firmware and release a vehicle says it runs ("PX4 1.14.3 release", "ArduPilot
    4.5.7 release", "PX4, release not given"), from its HEARTBEAT's ``autopilot`` and its
    AUTOPILOT_VERSION (None: none came); ``flight_sw_version`` as PX4's
    ``px4_firmware_version`` and ArduPilot's ``AP_FWVersion`` pack it."""
    names = {mavlink.MAV_AUTOPILOT_PX4: "PX4", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot"}
    name = names.get(autopilot, f"autopilot {autopilot}")
    if version is None:
        return f"{name}, no AUTOPILOT_VERSION"
    release = px4_release.release_of(version.flight_sw_version)
    if release is None:
        return f"{name}, release not given"
    kind = _VERSION_TYPES.get(int(version.flight_sw_version) & 0xFF, "type unknown")
    return f"{name} {'.'.join(str(c) for c in release)} {kind}"


def takes_actuator_targets(autopilot: int, version) -> tuple[bool | None, str]:
    """Whether a vehicle takes SET_ACTUATOR_CONTROL_TARGET (None: it cannot be told), and why
    we think so, from its HEARTBEAT's ``autopilot`` and its AUTOPILOT_VERSION (None: it did not
    answer).

    ArduPilot never takes them. For PX4 the release decides (``quadlink.px4_release``: 1.14
    still sets capability bit 10 but has no handler any more); the capability bit only where
    the vehicle gives no release."""
    caps = None if version is None else int(version.capabilities)
    if autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
        return False, "ArduPilot takes no actuator targets (SET_ACTUATOR_CONTROL_TARGET)"
    release = None if version is None else px4_release.release_of(version.flight_sw_version)
    if autopilot == mavlink.MAV_AUTOPILOT_PX4 and release is not None:
        text = "PX4 " + ".".join(str(c) for c in release)
        if release[:2] >= px4_release.FIRST_WITHOUT_ACTUATOR_TARGETS:
            return False, f"{text}: PX4 removed actuator targets from OFFBOARD in 1.14"
        return True, f"{text} takes actuator targets in OFFBOARD (PX4 before 1.14)"
    if caps is None:
        return None, "no AUTOPILOT_VERSION: cannot tell whether it takes actuator targets"
    if caps & CAPABILITY_SET_ACTUATOR_TARGET:
        return True, "its AUTOPILOT_VERSION gives no release and says it takes actuator targets"
    return False, "its AUTOPILOT_VERSION gives no release and lacks the actuator-target capability"


def choose_output(requested: str, autopilot: int, version) -> tuple[str, str]:
    """``(output, why)`` for ``--output requested`` on this vehicle (see
    :func:`takes_actuator_targets`): ``auto`` is the paper's full controller where actuator
    targets are known to be taken, else the output that tracks best on that firmware
    (:data:`BEST_SETPOINT_OUTPUT`). ValueError, naming ``--output attitude``, when actuator
    targets are asked for and would not be taken; asked for where it cannot be told, they are
    tried (the vehicle's refusal or a take-off without motor response stops the flight).

    Parameters
    ----------
    requested : str
        The ``--output`` asked for, one of ``CHOICES``.
    autopilot : int
        The vehicle HEARTBEAT's ``autopilot``.
    version : AUTOPILOT_VERSION message or None
        The vehicle's answer to the version request (None: none came).

    Returns
    -------
    tuple of str
        The output flown and the reason, for the start-up line.

    Raises
    ------
    ValueError
        An unknown output, or actuator targets on a vehicle that does not take them.
    """
    if requested not in CHOICES:
        raise ValueError(f"output must be one of {', '.join(CHOICES)}, not {requested!r}")
    takes, why = takes_actuator_targets(autopilot, version)
    if requested == "auto":
        if takes:
            return "actuators", why
        best = BEST_SETPOINT_OUTPUT[reader_of(autopilot)]
        return best, f"{why}; {best} tracks best on {reader_of(autopilot)} (docs/conformance.md)"
    if requested == "actuators" and takes is False:
        raise ValueError(
            f"{why}: the vehicle would not take the paper's actuator targets. Fly it with "
            "--output attitude (or --output rates); nothing was armed"
        )
    return requested, why


_REFUSAL_WORDS = ("refused", "denied", "not supported", "unsupported", "rejected", "ignored")


def refuses_actuator_targets(text: str) -> bool:
    """Whether a vehicle's STATUSTEXT says it refuses actuator targets (plant-sitl as PX4 >=
    1.14: "Actuator target refused: ..."; any text naming actuator targets and a refusal)."""
    low = text.lower()
    names = "actuator target" in low or "actuator_control" in low or "actuator control" in low
    return names and any(word in low for word in _REFUSAL_WORDS)
