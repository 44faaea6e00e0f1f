"""The geofence a vehicle was sent: its zones, the upload check, and the geometry (pure, no I/O).

A fence list (MAV_MISSION_TYPE_FENCE, ``plant_sitl.mission_store``) holds inclusion and
exclusion polygons (MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION / _EXCLUSION, one item per
vertex, param1 the polygon's vertex count on each), inclusion and exclusion circles
(MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION, param1 the radius in metres) and at most one
return point (MAV_CMD_NAV_FENCE_RETURN_POINT). :func:`check_upload` says whether a list is taken
as each firmware decides it when the upload completes; :func:`load_fence` turns a taken list into
:class:`Zone` values in metres north and east of the vehicle's NED origin, and :meth:`Zone.inside`
tests a point against one.

* PX4 (``src/modules/mavlink/mavlink_mission.cpp``,
  ``MavlinkMissionManager::handle_mission_item_both`` and ``parse_mavlink_mission_item``): a
  polygon vertex whose count is below 3 fails the upload with MAV_MISSION_ERROR (the firmware
  says "Fence: too few vertices" on its console only); a frame other than the four global ones
  answers MAV_MISSION_UNSUPPORTED_FRAME, a command with no fence meaning MAV_MISSION_UNSUPPORTED
  (plant-sitl says why; PX4 only logs it). PX4 does not check that a polygon's vertices agree
  on the count (``Geofence::_updateFence`` takes the first vertex's count and skips that many
  items); plant-sitl refuses such a list, as ArduPilot does.
* ArduPilot (``libraries/AC_Fence/AC_PolyFence_loader.cpp``,
  ``AC_PolyFence_loader::validate_fence``, called by ``write_fence`` from
  ``MissionItemProtocol_Fence::complete``, which answers MAV_MISSION_ERROR when it fails):
  fewer than 3 vertices "Invalid vertex count (N)", a vertex of the other polygon type inside a
  polygon "Received incorrect vertex type (want=A got=B)" (the loader's AC_PolyFenceType
  numbers), another count "Unexpected vertex count want=A got=B", a circle or return point
  inside a polygon "Received incorrect type (want=A got=B)", a radius not above 0 "Non-positive
  circle radius", a second return point "Multiple return points", a latitude or longitude out
  of range "Bad lat or lon", a polygon cut short "Incorrect item count"; then "Fence validation
  failed".

Geometry: the same flat earth as the plant's GLOBAL_POSITION_INT (``plant_sitl.streams``), so
north and east are linear in latitude and longitude and PX4's point-in-polygon test in degrees
(``Geofence::insidePolygon``, PNPOLY) gives the same answer in metres. A circle contains a point
strictly inside its radius (``Geofence::insideCircle``: d² < r²).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

EARTH_RADIUS_M = 6_378_137.0
"""The plant's flat-earth radius (``plant_sitl.streams.EARTH_RADIUS_M``; a test holds them
equal)."""

FENCE_LIST = 1
"""MAV_MISSION_TYPE_FENCE, the mission type of the fence list."""

RETURN_POINT = 5000
POLYGON_INCLUSION = 5001
POLYGON_EXCLUSION = 5002
CIRCLE_INCLUSION = 5003
CIRCLE_EXCLUSION = 5004
"""MAV_CMD_NAV_FENCE_* (a test holds them to pymavlink's)."""
FENCE_COMMANDS = frozenset(
    {RETURN_POINT, POLYGON_INCLUSION, POLYGON_EXCLUSION, CIRCLE_INCLUSION, CIRCLE_EXCLUSION}
)
GLOBAL_FRAMES = frozenset({0, 3, 5, 6})
"""MAV_FRAME_GLOBAL, _GLOBAL_RELATIVE_ALT, _GLOBAL_INT, _GLOBAL_RELATIVE_ALT_INT: the frames PX4's
``parse_mavlink_mission_item`` reads a fence item in (ArduPilot's fence reads no frame)."""

MISSION_ACCEPTED = 0
MISSION_ERROR = 1
MISSION_UNSUPPORTED_FRAME = 2
MISSION_UNSUPPORTED = 3
"""MAV_MISSION_RESULT values (a test holds them to pymavlink's)."""

_AP_TYPE = {
    POLYGON_INCLUSION: 98,
    POLYGON_EXCLUSION: 97,
    RETURN_POINT: 95,
    CIRCLE_EXCLUSION: 93,
    CIRCLE_INCLUSION: 92,
}
"""ArduPilot 4.5's AC_PolyFenceType of each command (``AC_PolyFence_loader.h``), in its texts."""


class FenceItem(Protocol):
    """What the fence reads of a stored item (``plant_sitl.mission_store.MissionItem``)."""

    @property
    def command(self) -> int: ...

    @property
    def frame(self) -> int: ...

    @property
    def param1(self) -> float: ...

    @property
    def x(self) -> float: ...  # latitude, degrees

    @property
    def y(self) -> float: ...  # longitude, degrees

    @property
    def z(self) -> float: ...


@dataclass(frozen=True)
class Zone:
    """One inclusion or exclusion area: a polygon (``vertices_ne_m``) or a circle
    (``center_ne_m`` and ``radius_m``), in metres north and east of the NED origin."""

    inclusion: bool
    vertices_ne_m: tuple[tuple[float, float], ...] = ()
    center_ne_m: tuple[float, float] | None = None
    radius_m: float = 0.0

    @property
    def is_circle(self) -> bool:
        """True for a circle, False for a polygon."""
        return self.center_ne_m is not None

    def inside(self, north_m: float, east_m: float) -> bool:
        """Whether the point is within the area (for an exclusion zone too: within the area it
        excludes)."""
        if self.center_ne_m is not None:
            dn, de = north_m - self.center_ne_m[0], east_m - self.center_ne_m[1]
            return dn * dn + de * de < self.radius_m * self.radius_m
        return inside_polygon(self.vertices_ne_m, north_m, east_m)

    def allows(self, north_m: float, east_m: float) -> bool:
        """Whether the point is where this zone lets the vehicle be."""
        return self.inside(north_m, east_m) == self.inclusion

    def distance_outside_m(self, north_m: float, east_m: float) -> float:
        """How far the point is on the wrong side of the zone's edge (m; <= 0 where allowed)."""
        if self.center_ne_m is not None:
            d = math.hypot(north_m - self.center_ne_m[0], east_m - self.center_ne_m[1])
            edge = d - self.radius_m
        else:
            edge = _distance_to_edges(self.vertices_ne_m, north_m, east_m)
            if self.inside(north_m, east_m):
                edge = -edge
        return edge if self.inclusion else -edge


@dataclass(frozen=True)
class Fence:
    """The zones of a fence list, and its return point (north, east m; None: none given)."""

    zones: tuple[Zone, ...] = ()
    return_point_ne_m: tuple[float, float] | None = None

    def breached(self, north_m: float, east_m: float) -> bool:
        """True when any zone does not allow the point (every one must: PX4's
        ``Geofence::isInsidePolygonOrCircle``, ArduPilot's ``AC_PolyFence_loader::breached``)."""
        return not all(z.allows(north_m, east_m) for z in self.zones)

    def distance_outside_m(self, north_m: float, east_m: float) -> float:
        """The largest distance outside a zone (m; -inf without zones)."""
        return max((z.distance_outside_m(north_m, east_m) for z in self.zones), default=-math.inf)

    def without(self, zone: Zone) -> Fence:
        """The fence with ``zone`` dropped (PX4 drops a zone that fails its load checks)."""
        return Fence(tuple(z for z in self.zones if z is not zone), self.return_point_ne_m)


@dataclass(frozen=True)
class Upload:
    """The firmware's answer to a complete fence list: the MISSION_ACK result and what it says,
    ``(level, text)`` with level "info" or "warning"."""

    result: int
    notices: tuple[tuple[str, str], ...] = ()

    @property
    def ok(self) -> bool:
        """True when the list is taken."""
        return self.result == MISSION_ACCEPTED


def ne_from_geodetic(
    lat_deg: float, lon_deg: float, origin: Sequence[float]
) -> tuple[float, float]:
    """North and east of a geodetic point from ``origin``, on the plant's flat earth.

    Parameters
    ----------
    lat_deg, lon_deg : float
        The point, degrees.
    origin : sequence of float
        (lat_deg, lon_deg, ...) of the NED origin.

    Returns
    -------
    tuple of float
        (north_m, east_m).
    """
    lat0, lon0 = float(origin[0]), float(origin[1])
    north = math.radians(lat_deg - lat0) * EARTH_RADIUS_M
    east = math.radians(lon_deg - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return north, east


def inside_polygon(vertices: Sequence[tuple[float, float]], north_m: float, east_m: float) -> bool:
    """Whether a point is inside a polygon: PNPOLY (W. R. Franklin), crossing the edges as
    ``Geofence::insidePolygon`` does; not for self-intersecting polygons.

    Parameters
    ----------
    vertices : sequence of (north_m, east_m)
        The polygon, in order (closed implicitly).
    north_m, east_m : float
        The point.

    Returns
    -------
    bool
        True inside (fewer than 3 vertices: never).
    """
    inside = False
    n = len(vertices)
    for i in range(n):
        ni, ei = vertices[i]
        nj, ej = vertices[i - 1]
        if (ei >= east_m) != (ej >= east_m) and north_m <= (nj - ni) * (east_m - ei) / (
            ej - ei
        ) + ni:
            inside = not inside
    return inside


def _distance_to_edges(vertices: Sequence[tuple[float, float]], n: float, e: float) -> float:
    best = math.inf
    for i in range(len(vertices)):
        (n1, e1), (n2, e2) = vertices[i - 1], vertices[i]
        dn, de = n2 - n1, e2 - e1
        length2 = dn * dn + de * de
        t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((n - n1) * dn + (e - e1) * de) / length2))
        best = min(best, math.hypot(n - (n1 + t * dn), e - (e1 + t * de)))
    return best


def check_upload(items: Sequence[FenceItem], ardupilot: bool) -> Upload:
    """Whether a complete fence list is taken, as the firmware decides (module docstring).

    Parameters
    ----------
    items : sequence of FenceItem
        The list, in sequence order.
    ardupilot : bool
        ArduPilot's rules (``AC_PolyFence_loader::validate_fence``), else PX4's.

    Returns
    -------
    Upload
        MISSION_ACCEPTED, or the refusal and the firmware's words.
    """
    for item in items:
        if item.command not in FENCE_COMMANDS:
            return Upload(MISSION_UNSUPPORTED, (("warning", f"Fence: command {item.command} is "
                                                "not a fence item"),))  # fmt: skip
        if not ardupilot and item.frame not in GLOBAL_FRAMES:
            return Upload(MISSION_UNSUPPORTED_FRAME, (("warning", f"Fence: frame {item.frame} "
                                                      "not supported"),))  # fmt: skip
    problem = _ardupilot_problem(items) if ardupilot else _px4_problem(items)
    if problem is None:
        return Upload(MISSION_ACCEPTED)
    notices = (problem, ("warning", "Fence validation failed")) if ardupilot else (problem,)
    return Upload(MISSION_ERROR, notices)


def _px4_problem(items: Sequence[FenceItem]) -> tuple[str, str] | None:
    for item in items:
        if item.command in (POLYGON_INCLUSION, POLYGON_EXCLUSION) and _count(item) < 3:
            return "warning", "Fence: too few vertices"
    return _polygon_problem(items)


def _polygon_problem(items: Sequence[FenceItem]) -> tuple[str, str] | None:
    """plant-sitl's own check for PX4: a polygon's vertices agree on their type and count."""
    i = 0
    while i < len(items):
        item = items[i]
        if item.command not in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            i += 1
            continue
        count = _count(item)
        run = items[i : i + count]
        if len(run) < count or any(v.command != item.command or _count(v) != count for v in run):
            return "warning", f"Fence: polygon at item {i} does not have {count} matching vertices"
        i += count
    return None


def _ardupilot_problem(items: Sequence[FenceItem]) -> tuple[str, str] | None:
    expecting, left, count, seen_return = None, 0, 0, False
    for item in items:
        cmd = item.command
        if cmd in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            if _count(item) < 3:
                return "warning", f"Invalid vertex count ({_count(item)})"
            if left == 0:
                expecting, left, count = cmd, _count(item), _count(item)
            elif cmd != expecting:
                return "warning", (f"Received incorrect vertex type (want={_AP_TYPE[expecting]} "
                                   f"got={_AP_TYPE[cmd]})")  # fmt: skip
            elif _count(item) != count:
                return "warning", f"Unexpected vertex count want={count} got={_count(item)}"
            left -= 1
        else:
            if left:
                return "warning", (f"Received incorrect type (want={_AP_TYPE[expecting]} "
                                   f"got={_AP_TYPE[cmd]})")  # fmt: skip
            if cmd in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION) and not item.param1 > 0:
                return "warning", "Non-positive circle radius"
            if cmd == RETURN_POINT:
                if seen_return:
                    return "warning", "Multiple return points"
                seen_return = True
        if not (abs(item.x) <= 90.0 and abs(item.y) <= 180.0):
            return "warning", "Bad lat or lon"
    if left:
        return "info", "Incorrect item count"
    return None


def _count(item: FenceItem) -> int:
    """A vertex's polygon count (PX4 rounds param1: ``(uint16_t)(param1 + 0.5f)``)."""
    p = item.param1
    return int(p + 0.5) if math.isfinite(p) and p >= 0 else 0


def load_fence(items: Sequence[FenceItem], origin: Sequence[float]) -> Fence:
    """The zones of a fence list :func:`check_upload` took.

    Parameters
    ----------
    items : sequence of FenceItem
        The list, in sequence order.
    origin : sequence of float
        (lat_deg, lon_deg, alt_m) of the NED origin the zones are placed about.

    Returns
    -------
    Fence
        Its zones (a polygon cut short keeps the vertices there are) and return point.
    """
    zones: list[Zone] = []
    ret = None
    i = 0
    while i < len(items):
        item = items[i]
        cmd = item.command
        if cmd in (POLYGON_INCLUSION, POLYGON_EXCLUSION):
            run = items[i : i + _count(item)]
            vertices = tuple(ne_from_geodetic(v.x, v.y, origin) for v in run)
            zones.append(Zone(cmd == POLYGON_INCLUSION, vertices_ne_m=vertices))
            i += max(1, len(run))
            continue
        if cmd in (CIRCLE_INCLUSION, CIRCLE_EXCLUSION):
            center = ne_from_geodetic(item.x, item.y, origin)
            zones.append(Zone(cmd == CIRCLE_INCLUSION, center_ne_m=center, radius_m=item.param1))
        elif cmd == RETURN_POINT:
            ret = ne_from_geodetic(item.x, item.y, origin)
        i += 1
    return Fence(tuple(zones), ret)
