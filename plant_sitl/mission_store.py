"""What the vehicle holds of the mission protocol: its mission, its fence and its rally points.

Pure values, no I/O. Each list is a tuple of :class:`MissionItem`, index = sequence number, as
the last complete upload left it (a partial write replaces a range). The mission protocol
(``plant_sitl.mission_protocol``) writes it, the mission and the fence read it. ArduPilot keeps
home as item 0 of the mission; that item is stored here like any other.
"""

from __future__ import annotations

from dataclasses import dataclass

from quadlink.mav import mavlink

MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
MISSION_TYPES = (MISSION, FENCE, RALLY)
"""The mission types a vehicle stores (MAV_MISSION_TYPE_ALL is a request, not a list)."""


@dataclass(frozen=True)
class MissionItem:
    """One item of a mission, fence or rally list, as MISSION_ITEM_INT means it.

    ``x`` and ``y`` are latitude and longitude in degrees in a global frame (MISSION_ITEM_INT's
    integers over 1e7, exact) and north and east in metres in a local one; ``z`` is the altitude
    in metres the frame says (AMSL, above home, above terrain) or down in a local NED frame.
    """

    command: int
    frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    autocontinue: bool = True


class MissionStore:
    """The vehicle's three lists, and a count of how often each changed."""

    def __init__(self) -> None:
        self._items: dict[int, tuple[MissionItem, ...]] = {t: () for t in MISSION_TYPES}
        self._changes: dict[int, int] = dict.fromkeys(MISSION_TYPES, 0)

    def items(self, mission_type: int) -> tuple[MissionItem, ...]:
        """The list of ``mission_type`` (MISSION, FENCE or RALLY).

        Raises
        ------
        KeyError
            For any other mission type.
        """
        return self._items[mission_type]

    def changes(self, mission_type: int) -> int:
        """How many times the list of ``mission_type`` was replaced (0: never)."""
        return self._changes[mission_type]

    def replace(self, mission_type: int, items: tuple[MissionItem, ...]) -> None:
        """Make ``items`` the list of ``mission_type``.

        Raises
        ------
        KeyError
            For a mission type that is not stored.
        """
        if mission_type not in self._items:
            raise KeyError(f"mission type {mission_type} is not stored")
        self._items[mission_type] = tuple(items)
        self._changes[mission_type] += 1
