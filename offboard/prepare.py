"""Before take-off, for the attitude and rate outputs: the thrust scale, and ArduPilot's option.

* The thrust of a SET_ATTITUDE_TARGET is a fraction of the maximum collective thrust. The
  offboard computes thrust in newtons from its nominal vehicle, so it needs that maximum: the
  nominal mass's weight over the vehicle's hover thrust parameter (PX4's MPC_THR_HOVER,
  ArduCopter's MOT_THST_HOVER: both the hover thrust as a fraction of the maximum, learned in
  flight by the vehicle), or, when the vehicle has none, the nominal file's ``thrust_max_n``.
  It says which it used.
* ArduCopter reads that field as a climb rate unless GUID_OPTIONS bit 3 is set. The offboard
  sets the bit (and says so) rather than fly the paper's thrust as a climb rate; the parameter
  stays set (ArduPilot stores it), as any GUIDED thrust client needs it.

Parameters are read as each autopilot sends them: PX4 byte-wise for integers (its
AUTOPILOT_VERSION says PARAM_ENCODE_BYTEWISE), ArduPilot as the float of the value.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from offboard.control.position import GRAVITY_M_S2
from offboard.link import VehicleLink
from offboard.sequencer import FlightError
from quadlink.mav import mavlink

HOVER_THRUST_PARAM = {
    mavlink.MAV_AUTOPILOT_PX4: "MPC_THR_HOVER",
    mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA: "MOT_THST_HOVER",
}
"""The hover thrust parameter (fraction of the maximum thrust) by HEARTBEAT ``autopilot``."""
GUIDED_OPTIONS = "GUID_OPTIONS"
THRUST_AS_THRUST = 8
"""GUID_OPTIONS bit 3: SET_ATTITUDE_TARGET's thrust is thrust, not a climb rate."""
HOVER_RANGE = (0.05, 0.95)
"""A hover thrust outside this is not believed (the nominal file's maximum is used)."""


def param_value(msg, version) -> float:
    """The value a PARAM_VALUE carries: integers byte-wise when the vehicle's AUTOPILOT_VERSION
    says PARAM_ENCODE_BYTEWISE (PX4), else the float as it is (ArduPilot)."""
    bytewise = version is not None and bool(
        version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    )
    if bytewise and msg.param_type == mavlink.MAV_PARAM_TYPE_INT32:
        return float(struct.unpack("<i", struct.pack("<f", msg.param_value))[0])
    return float(msg.param_value)


@dataclass(frozen=True)
class ThrustScale:
    """The maximum collective thrust (N) the attitude and rate outputs normalise by, and
    where it came from."""

    thrust_max_n: float
    source: str


def thrust_scale(
    link: VehicleLink, autopilot: int, version, mass_kg: float, file_thrust_max_n: float,
    timeout_s: float,
) -> tuple[ThrustScale, list]:  # fmt: skip
    """The thrust scale (module docstring) and the messages that came meanwhile."""
    name = HOVER_THRUST_PARAM.get(autopilot)
    if name is None:
        return ThrustScale(file_thrust_max_n, "the nominal vehicle file's thrust_max_n"), []
    msg, others = link.read_param(name, timeout_s)
    if msg is None:
        why = f"the nominal vehicle file's thrust_max_n (the vehicle has no {name})"
        return ThrustScale(file_thrust_max_n, why), others
    hover = param_value(msg, version)
    if not HOVER_RANGE[0] <= hover <= HOVER_RANGE[1]:
        why = f"the nominal vehicle file's thrust_max_n ({name} {hover:g} is not believable)"
        return ThrustScale(file_thrust_max_n, why), others
    thrust_max_n = mass_kg * GRAVITY_M_S2 / hover
    return ThrustScale(thrust_max_n, f"the vehicle's {name} {hover:.4f}"), others


def ensure_thrust_as_thrust(link: VehicleLink, version, timeout_s: float, say) -> list:
    """ArduCopter: set GUID_OPTIONS bit 3 if it is not (module docstring); returns the
    messages that came meanwhile. FlightError when the parameter cannot be read or set."""
    msg, others = link.read_param(GUIDED_OPTIONS, timeout_s)
    if msg is None:
        raise FlightError(
            f"no answer for {GUIDED_OPTIONS}: cannot tell whether the vehicle reads the thrust "
            "as thrust; nothing was armed"
        )
    options = int(param_value(msg, version))
    if options & THRUST_AS_THRUST:
        say(f"{GUIDED_OPTIONS} {options}: SET_ATTITUDE_TARGET thrust is thrust")
        return others
    wanted = options | THRUST_AS_THRUST
    echo, more = link.write_param(GUIDED_OPTIONS, float(wanted), msg.param_type, timeout_s)
    others += more
    if echo is None or int(param_value(echo, version)) != wanted:
        raise FlightError(
            f"could not set {GUIDED_OPTIONS} to {wanted} (bit 3: thrust as thrust); set it on "
            "the vehicle and try again; nothing was armed"
        )
    say(f"set {GUIDED_OPTIONS} {options} -> {wanted}: SET_ATTITUDE_TARGET thrust is thrust, "
        "not a climb rate (it stays set)")  # fmt: skip
    return others


ANGLE_BOOST = "ATC_ANGLE_BOOST"
"""ArduCopter's angle boost switch (AC_AttitudeControl_Multi; default 1): in GUIDED with
GUID_OPTIONS bit 3 it divides the thrust by the cosine of the tilt (``get_throttle_boosted``)."""


def angle_boost_on(link: VehicleLink, version, timeout_s: float) -> tuple[bool, str, list]:
    """ArduCopter: whether it boosts a thrust given as thrust (ATC_ANGLE_BOOST; unread: on, its
    default), why we think so, and the messages that came meanwhile."""
    msg, others = link.read_param(ANGLE_BOOST, timeout_s)
    if msg is None:
        return True, f"no answer for {ANGLE_BOOST}: taken as on (ArduCopter's default 1)", others
    on = int(param_value(msg, version)) != 0
    return on, f"{ANGLE_BOOST} {int(param_value(msg, version))}", others
