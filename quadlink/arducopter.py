"""ArduCopter's flight modes as they travel in HEARTBEAT ``custom_mode`` and MAV_CMD_DO_SET_MODE.

ArduCopter puts its mode number (``Mode::Number`` in ArduCopter's ``mode.h``) in
``custom_mode`` as it is, and takes it in MAV_CMD_DO_SET_MODE param2 with param1's
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED set. The vehicle uses this table to say which mode it is in,
the offboard and the tools to read it (MAVProxy and QGroundControl have the same table).
"""

from __future__ import annotations

STABILIZE = 0
ACRO = 1
ALT_HOLD = 2
AUTO = 3
GUIDED = 4
LOITER = 5
RTL = 6
CIRCLE = 7
LAND = 9
DRIFT = 11
SPORT = 13
FLIP = 14
AUTOTUNE = 15
POSHOLD = 16
BRAKE = 17
THROW = 18
AVOID_ADSB = 19
GUIDED_NOGPS = 20
SMART_RTL = 21
FLOWHOLD = 22
FOLLOW = 23
ZIGZAG = 24
SYSTEMID = 25
AUTOROTATE = 26
AUTO_RTL = 27
TURTLE = 28

MODE_NAMES: dict[int, str] = {
    STABILIZE: "STABILIZE",
    ACRO: "ACRO",
    ALT_HOLD: "ALT_HOLD",
    AUTO: "AUTO",
    GUIDED: "GUIDED",
    LOITER: "LOITER",
    RTL: "RTL",
    CIRCLE: "CIRCLE",
    LAND: "LAND",
    DRIFT: "DRIFT",
    SPORT: "SPORT",
    FLIP: "FLIP",
    AUTOTUNE: "AUTOTUNE",
    POSHOLD: "POSHOLD",
    BRAKE: "BRAKE",
    THROW: "THROW",
    AVOID_ADSB: "AVOID_ADSB",
    GUIDED_NOGPS: "GUIDED_NOGPS",
    SMART_RTL: "SMART_RTL",
    FLOWHOLD: "FLOWHOLD",
    FOLLOW: "FOLLOW",
    ZIGZAG: "ZIGZAG",
    SYSTEMID: "SYSTEMID",
    AUTOROTATE: "AUTOROTATE",
    AUTO_RTL: "AUTO_RTL",
    TURTLE: "TURTLE",
}
"""ArduCopter's mode numbers by name."""

GUIDED_MODES = frozenset({GUIDED, GUIDED_NOGPS})
"""The modes in which ArduCopter takes an offboard computer's setpoints."""


def mode_name(custom_mode: int) -> str:
    """Readable ArduCopter mode name ("GUIDED", "LAND", ...) of a ``custom_mode``."""
    return MODE_NAMES.get(int(custom_mode), f"MODE({int(custom_mode)})")
