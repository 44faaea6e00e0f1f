"""What the mission protocol (``plant_sitl.mission_protocol``) reads of the vehicle and the
actions it returns for the server to carry out (pure values)."""

from __future__ import annotations

from dataclasses import dataclass

from plant_sitl.mission_store import MissionItem


@dataclass(frozen=True)
class View:
    """What the protocol reads of the vehicle.

    ``home`` is home's latitude and longitude (deg) and altitude (m AMSL): ArduPilot's item 0.
    """

    system_id: int
    component_id: int
    ardupilot: bool
    home: tuple[float, float, float]
    now_us: int


@dataclass(frozen=True)
class Reply:
    """Send ``pymavlink``'s ``<method>_send(*args)`` on link number ``link``."""

    link: int
    method: str
    args: tuple


@dataclass(frozen=True)
class Text:
    """A STATUSTEXT on every link."""

    severity: int
    text: str


@dataclass(frozen=True)
class Store:
    """Make ``items`` the list of ``mission_type``."""

    mission_type: int
    items: tuple[MissionItem, ...]


@dataclass(frozen=True)
class Current:
    """The mission's current item is now ``seq``."""

    seq: int


Action = Reply | Text | Store | Current
