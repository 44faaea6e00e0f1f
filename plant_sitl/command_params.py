"""MAVLink command parameters as the common message set defines them (pure, no I/O).

COMMAND_LONG and COMMAND_INT carry the same commands; both become a :class:`Command` of seven
float parameters. NaN is MAVLink's "unused / keep the current value / use the default", and
clients send it routinely (MAVSDK fills every parameter it does not set with NaN), so NaN is
accepted wherever the command's definition allows the parameter to be left out and refused
only where it is required (``REQUIRED``). Infinity means nothing in any command and is
refused wherever it appears. COMMAND_INT's ``x``/``y`` (params 5/6) use INT32_MAX for
"unused"; in global frames they are degrees * 1e7, in local frames metres * 1e4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from quadlink.mav import mavlink

INT32_MAX = 2**31 - 1

REQUIRED: dict[int, tuple[int, ...]] = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: (1,),  # param1 arm; param2 force code may be NaN
    mavlink.MAV_CMD_DO_SET_MODE: (1,),  # base mode; custom mode/sub mode NaN: 0
    mavlink.MAV_CMD_NAV_LAND: (),  # all optional: land here, heading kept
    mavlink.MAV_CMD_NAV_TAKEOFF: (),  # altitude NaN: the default take-off altitude
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: (),
    mavlink.MAV_CMD_DO_REPOSITION: (),  # lat/lon NaN: here; altitude NaN: the current one
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: (1, 2),  # message id, interval
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: (1,),
    mavlink.MAV_CMD_REQUEST_MESSAGE: (1,),  # message id; params 2-7 message-specific
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: (),
    mavlink.MAV_CMD_DO_FENCE_ENABLE: (1,),  # ArduPilot: 0 off, 1 on, 2 floor off
    mavlink.MAV_CMD_MISSION_START: (),  # first/last item NaN: from the current one to the end
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: (1,),  # the item
    mavlink.MAV_CMD_CONDITION_YAW: (1,),  # angle; rate NaN: the slew limit; direction NaN: cw
    mavlink.MAV_CMD_DO_CHANGE_SPEED: (),  # speed NaN: each firmware's answer to none
    mavlink.MAV_CMD_DO_ORBIT: (),  # each NaN: the orbit's current (or default) value
}
"""The commands the vehicle carries out, with the (1-based) parameters that must be given."""

_GLOBAL_FRAMES = frozenset(
    getattr(mavlink, name)
    for name in dir(mavlink)
    if name.startswith("MAV_FRAME_GLOBAL") and isinstance(getattr(mavlink, name), int)
)


@dataclass(frozen=True)
class Command:
    """One command, whichever message carried it; ``params`` are param1..param7 (NaN: not
    given); ``frame`` is COMMAND_INT's (None for COMMAND_LONG)."""

    command: int
    params: tuple[float, ...]
    frame: int | None = None

    def param(self, index: int, default: float) -> float:
        """Parameter ``index`` (1-7), or ``default`` when it is NaN (not given)."""
        value = self.params[index - 1]
        return default if math.isnan(value) else value

    def given(self, index: int) -> bool:
        """Whether parameter ``index`` (1-7) carries a value (is not NaN)."""
        return not math.isnan(self.params[index - 1])


def from_command_long(msg) -> Command:
    """The command of a COMMAND_LONG."""
    params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
    return Command(int(msg.command), tuple(float(p) for p in params))


def from_command_int(msg) -> Command:
    """The command of a COMMAND_INT, ``x``/``y`` scaled back to degrees (global frames) or
    metres (local frames), INT32_MAX to NaN."""
    scale = 1e-7 if msg.frame in _GLOBAL_FRAMES else 1e-4
    xy = tuple(math.nan if v == INT32_MAX else v * scale for v in (msg.x, msg.y))
    params = (msg.param1, msg.param2, msg.param3, msg.param4, *xy, msg.z)
    return Command(int(msg.command), tuple(float(p) for p in params), int(msg.frame))


def invalid_reason(cmd: Command) -> str | None:
    """Why the parameters of a supported command are invalid (None: they are not): an
    infinite parameter anywhere, or NaN in a required one."""
    for i, value in enumerate(cmd.params, start=1):
        if math.isinf(value):
            return f"param{i} is infinite"
    for i in REQUIRED.get(cmd.command, ()):
        if math.isnan(cmd.params[i - 1]):
            return f"param{i} is required"
    return None
