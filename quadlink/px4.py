"""PX4's flight modes as they travel in HEARTBEAT ``custom_mode`` and MAV_CMD_DO_SET_MODE.

PX4 packs its main mode into byte 2 of ``custom_mode`` and its sub mode into byte 3
(``px4_custom_mode.h``). The vehicle uses this table to say which mode it is in, the offboard
and the tools to read it.
"""

from __future__ import annotations

MAIN_MANUAL = 1
MAIN_ALTCTL = 2
MAIN_POSCTL = 3
MAIN_AUTO = 4
MAIN_ACRO = 5
MAIN_OFFBOARD = 6
MAIN_STABILIZED = 7

SUB_POSCTL_ORBIT = 1

SUB_AUTO_TAKEOFF = 2
SUB_AUTO_LOITER = 3
SUB_AUTO_MISSION = 4
SUB_AUTO_RTL = 5
SUB_AUTO_LAND = 6

MODE_NAMES: dict[tuple[int, int], str] = {
    (MAIN_MANUAL, 0): "MANUAL",
    (MAIN_ALTCTL, 0): "ALTCTL",
    (MAIN_POSCTL, 0): "POSCTL",
    (MAIN_POSCTL, SUB_POSCTL_ORBIT): "ORBIT",
    (MAIN_AUTO, SUB_AUTO_TAKEOFF): "AUTO.TAKEOFF",
    (MAIN_AUTO, SUB_AUTO_LOITER): "AUTO.LOITER",
    (MAIN_AUTO, SUB_AUTO_MISSION): "AUTO.MISSION",
    (MAIN_AUTO, SUB_AUTO_RTL): "AUTO.RTL",
    (MAIN_AUTO, SUB_AUTO_LAND): "AUTO.LAND",
    (MAIN_ACRO, 0): "ACRO",
    (MAIN_OFFBOARD, 0): "OFFBOARD",
    (MAIN_STABILIZED, 0): "STABILIZED",
}
"""Readable names of PX4's ``(main_mode, sub_mode)`` pairs."""


def custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """PX4's HEARTBEAT ``custom_mode``: main mode in byte 2, sub mode in byte 3."""
    return (int(main_mode) & 0xFF) << 16 | (int(sub_mode) & 0xFF) << 24


def modes_from_custom_mode(custom_mode: int) -> tuple[int, int]:
    """``(main_mode, sub_mode)`` of a PX4 ``custom_mode``."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


def mode_name(custom_mode: int) -> str:
    """Readable PX4 mode name ("OFFBOARD", "AUTO.LAND", ...) of a ``custom_mode``."""
    main, sub = modes_from_custom_mode(custom_mode)
    return MODE_NAMES.get((main, sub), MODE_NAMES.get((main, 0), f"MODE({main},{sub})"))
