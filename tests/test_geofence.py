"""The geofence's pure parts: zones from a fence list, the upload check, each firmware's breach
check, action and pre-arm check (``plant_sitl.geofence``, ``plant_sitl.fence_failsafe``)."""

from __future__ import annotations

import math

import pytest

from plant_sitl import geofence as gf
from plant_sitl import streams
from plant_sitl.arducopter import ArduCopterCommander
from plant_sitl.commander import Commander, Engaged, ModeChanged, Notice
from plant_sitl.fence_failsafe import (
    ALT_MAX,
    CIRCLE,
    POLYGON,
    ArduCopterFence,
    ArduFenceSettings,
    FenceView,
    Px4FenceSettings,
    Px4Geofence,
    fence_names,
)
from plant_sitl.mission_store import FENCE, MissionItem, MissionStore
from quadlink import arducopter as ac
from quadlink import px4
from quadlink.mav import mavlink

ORIGIN = (47.397742, 8.545594, 488.0)
M_PER_DEG_LAT = math.radians(1.0) * gf.EARTH_RADIUS_M
M_PER_DEG_LON = M_PER_DEG_LAT * math.cos(math.radians(ORIGIN[0]))


def at(north_m: float, east_m: float) -> tuple[float, float]:
    """Latitude and longitude this far from the origin."""
    return ORIGIN[0] + north_m / M_PER_DEG_LAT, ORIGIN[1] + east_m / M_PER_DEG_LON


def polygon(corners_ne_m, inclusion=True) -> list[MissionItem]:
    """The items of a polygon, each vertex carrying the count (as MAVSDK and QGC send them)."""
    cmd = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    if not inclusion:
        cmd = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
    n = len(corners_ne_m)
    return [MissionItem(cmd, param1=n, x=at(*c)[0], y=at(*c)[1]) for c in corners_ne_m]


def circle(center_ne_m, radius_m, inclusion=True) -> MissionItem:
    cmd = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
    if not inclusion:
        cmd = mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
    lat, lon = at(*center_ne_m)
    return MissionItem(cmd, param1=radius_m, x=lat, y=lon)


SQUARE = [(-5.0, -5.0), (-5.0, 5.0), (5.0, 5.0), (5.0, -5.0)]


def view(n=0.0, e=0.0, up=2.0, on_ground=False, landing=False) -> FenceView:
    return FenceView((n, e, -up), (0.0, 0.0, 0.0), on_ground, landing)


class Lists:
    """A vehicle's lists with a fence in them."""

    def __init__(self, items=()):
        self.store = MissionStore()
        if items:
            self.store.replace(FENCE, tuple(items))

    def items(self, t):
        return self.store.items(t)

    def changes(self, t):
        return self.store.changes(t)


def test_the_constants_are_mavlinks_and_the_plants():
    assert gf.EARTH_RADIUS_M == streams.EARTH_RADIUS_M
    assert gf.FENCE_LIST == mavlink.MAV_MISSION_TYPE_FENCE == FENCE
    assert (gf.RETURN_POINT, gf.POLYGON_INCLUSION, gf.POLYGON_EXCLUSION) == (
        mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT,
        mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    )
    assert (gf.CIRCLE_INCLUSION, gf.CIRCLE_EXCLUSION) == (
        mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    )
    assert {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    } == gf.GLOBAL_FRAMES
    assert (gf.MISSION_ACCEPTED, gf.MISSION_ERROR, gf.MISSION_UNSUPPORTED_FRAME) == (
        mavlink.MAV_MISSION_ACCEPTED,
        mavlink.MAV_MISSION_ERROR,
        mavlink.MAV_MISSION_UNSUPPORTED_FRAME,
    )
    assert gf.MISSION_UNSUPPORTED == mavlink.MAV_MISSION_UNSUPPORTED


def test_a_polygon_given_in_latitude_and_longitude_holds_the_points_inside_it():
    fence = gf.load_fence(polygon(SQUARE), ORIGIN)
    (zone,) = fence.zones
    assert zone.inclusion and not zone.is_circle
    assert zone.vertices_ne_m[2] == pytest.approx((5.0, 5.0), abs=1e-6)
    assert not fence.breached(0.0, 0.0) and not fence.breached(4.9, -4.9)
    assert fence.breached(5.1, 0.0) and fence.breached(0.0, -5.1) and fence.breached(-20.0, 0.0)
    assert fence.distance_outside_m(8.0, 0.0) == pytest.approx(3.0, abs=1e-6)
    assert fence.distance_outside_m(0.0, 0.0) == pytest.approx(-5.0, abs=1e-6)


def test_a_concave_polygon_excludes_its_notch():
    l_shape = [(0.0, 0.0), (0.0, 10.0), (4.0, 10.0), (4.0, 4.0), (10.0, 4.0), (10.0, 0.0)]
    fence = gf.load_fence(polygon(l_shape), ORIGIN)
    assert not fence.breached(2.0, 8.0) and not fence.breached(8.0, 2.0)
    assert fence.breached(8.0, 8.0)  # the notch


def test_circles_and_exclusions_all_have_to_allow_the_point():
    items = [*polygon(SQUARE), circle((0.0, 3.0), 1.0, inclusion=False)]
    fence = gf.load_fence(items, ORIGIN)
    assert not fence.breached(0.0, 0.0)
    assert fence.breached(0.0, 3.0)  # inside the excluded circle
    assert not fence.breached(0.0, 4.2)
    disc = gf.load_fence([circle((0.0, 0.0), 3.0)], ORIGIN)
    assert not disc.breached(2.99, 0.0) and disc.breached(3.01, 0.0)
    assert disc.zones[0].is_circle and disc.zones[0].radius_m == 3.0
    hole = gf.load_fence(polygon([(1, 1), (1, 2), (2, 2), (2, 1)], inclusion=False), ORIGIN)
    assert hole.breached(1.5, 1.5) and not hole.breached(0.0, 0.0)


def test_a_return_point_is_kept_and_is_no_zone():
    ret = MissionItem(mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT, x=at(2.0, 1.0)[0], y=at(2.0, 1.0)[1])
    fence = gf.load_fence([*polygon(SQUARE), ret], ORIGIN)
    assert len(fence.zones) == 1
    assert fence.return_point_ne_m == pytest.approx((2.0, 1.0), abs=1e-6)


def test_px4_refuses_too_few_vertices_and_unknown_frames_or_commands():
    ok = gf.check_upload(polygon(SQUARE), ardupilot=False)
    assert ok.ok and ok.notices == ()
    bad = gf.check_upload(polygon(SQUARE[:2]), ardupilot=False)
    assert bad.result == mavlink.MAV_MISSION_ERROR
    assert bad.notices == (("warning", "Fence: too few vertices"),)
    local = [MissionItem(gf.POLYGON_INCLUSION, frame=mavlink.MAV_FRAME_LOCAL_NED, param1=3)] * 3
    assert gf.check_upload(local, ardupilot=False).result == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    wp = [MissionItem(mavlink.MAV_CMD_NAV_WAYPOINT)]
    assert gf.check_upload(wp, ardupilot=False).result == mavlink.MAV_MISSION_UNSUPPORTED
    mixed = polygon(SQUARE)[:3] + polygon(SQUARE[:3])  # a 4-vertex polygon cut short
    assert gf.check_upload(mixed, ardupilot=False).result == mavlink.MAV_MISSION_ERROR


@pytest.mark.parametrize(
    ("items", "text", "level"),
    [
        (polygon(SQUARE[:2]), "Invalid vertex count (2)", "warning"),
        (polygon(SQUARE)[:3], "Incorrect item count", "info"),
        (polygon(SQUARE)[:2] + polygon(SQUARE, inclusion=False)[:2],
         "Received incorrect vertex type (want=98 got=97)", "warning"),
        (polygon(SQUARE)[:2] + polygon(SQUARE[:3]), "Unexpected vertex count want=4 got=3",
         "warning"),
        ([*polygon(SQUARE)[:2], circle((0, 0), 3.0)], "Received incorrect type (want=98 got=92)",
         "warning"),
        ([circle((0, 0), 0.0)], "Non-positive circle radius", "warning"),
        ([MissionItem(gf.RETURN_POINT, x=ORIGIN[0], y=ORIGIN[1])] * 2, "Multiple return points",
         "warning"),
        ([MissionItem(gf.CIRCLE_INCLUSION, param1=5.0, x=91.0, y=0.0)], "Bad lat or lon",
         "warning"),
    ],
)  # fmt: skip
def test_ardupilot_refuses_a_fence_as_its_loader_validates_it(items, text, level):
    upload = gf.check_upload(items, ardupilot=True)
    assert upload.result == mavlink.MAV_MISSION_ERROR
    assert upload.notices == ((level, text), ("warning", "Fence validation failed"))


def test_ardupilot_takes_polygons_circles_and_one_return_point():
    ret = MissionItem(gf.RETURN_POINT, x=ORIGIN[0], y=ORIGIN[1])
    items = [*polygon(SQUARE), circle((0, 0), 20.0), *polygon(SQUARE[:3], inclusion=False), ret]
    assert gf.check_upload(items, ardupilot=True).ok


def test_fence_names_are_ardupilots():
    assert fence_names(CIRCLE) == "Circle fence"
    assert fence_names(ALT_MAX | POLYGON) == "Max Alt and Polygon fences"
    assert fence_names(ALT_MAX | CIRCLE | POLYGON) == "Max Alt, Circle and Polygon fences"


# --- PX4 ---------------------------------------------------------------------------------------
def px4_fence(items=(), framework=False, **settings) -> tuple[Px4Geofence, Lists]:
    fence = Px4Geofence(ORIGIN, framework)
    fence.settings = Px4FenceSettings(**settings)
    return fence, Lists(items)


def test_px4_holds_on_a_breach_once_and_again_only_after_coming_back():
    fence, lists = px4_fence(polygon(SQUARE))
    cmd = Commander()
    cmd.armed, cmd.mode = True, (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)
    assert fence.supervise(0, lists, lambda: view(0.0, 0.0), cmd) == ()
    events = fence.supervise(200_000, lists, lambda: view(6.0, 0.0), cmd)
    assert events[0] == Notice("critical", "Geofence violation: approaching or outside geofence")
    assert events[1] == Engaged((px4.MAIN_AUTO, px4.SUB_AUTO_LOITER))  # hold here, not the goal
    assert fence.supervise(400_000, lists, lambda: view(7.0, 0.0), cmd) == ()  # reported once
    assert fence.supervise(600_000, lists, lambda: view(0.0, 0.0), cmd) == ()
    assert fence.supervise(800_000, lists, lambda: view(6.0, 0.0), cmd)  # a new breach


def test_px4_checks_every_200_ms_and_only_armed():
    fence, lists = px4_fence(polygon(SQUARE), action=3)
    cmd = Commander()
    assert fence.supervise(0, lists, lambda: view(6.0, 0.0, 0.0, True), cmd) == ()  # disarmed
    cmd.armed = True
    assert fence.supervise(1_000, lists, lambda: view(6.0, 0.0), cmd)
    cmd.mode = (px4.MAIN_POSCTL, 0)
    assert fence.supervise(201_000, lists, lambda: view(0.0, 0.0), cmd) == ()  # back inside
    assert fence.supervise(300_000, lists, lambda: view(8.0, 0.0), cmd) == ()  # not yet due
    events = fence.supervise(401_000, lists, lambda: view(8.0, 0.0), cmd)
    assert ModeChanged((px4.MAIN_AUTO, px4.SUB_AUTO_RTL), "geofence breached") in events


@pytest.mark.parametrize(
    ("action", "mode"),
    [(2, (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)), (3, Commander.RTL), (5, Commander.LAND)],
)
def test_px4_gf_action_picks_the_mode_and_1_14_says_failsafe_activated(action, mode):
    for framework in (False, True):
        fence, lists = px4_fence(max_hor_dist_m=10.0, action=action, framework=framework)
        cmd = Commander()
        cmd.armed = True
        events = fence.supervise(0, lists, lambda: view(10.0, 0.0), cmd)
        texts = [e.text for e in events if isinstance(e, Notice)]
        assert texts[0] == "Geofence violation: exceeding maximum distance to Home"
        assert ("Failsafe activated" in texts) == framework
        assert cmd.mode == mode


def test_px4_warning_says_only_none_says_nothing_and_terminate_disarms():
    fence, lists = px4_fence(max_ver_dist_m=5.0, action=1)
    cmd = Commander()
    cmd.armed = True
    events = fence.supervise(0, lists, lambda: view(up=5.0), cmd)
    assert events == (
        Notice("critical", "Geofence violation: exceeding maximum altitude above Home"),
    )
    fence, lists = px4_fence(max_ver_dist_m=5.0, action=0)
    assert fence.supervise(0, lists, lambda: view(up=50.0), cmd) == ()
    assert fence.arm_refusal(view(up=50.0)) is None
    fence, lists = px4_fence(max_ver_dist_m=5.0, action=4)
    events = fence.supervise(0, lists, lambda: view(up=6.0), cmd)
    assert Notice("critical", "Geofence violation! Flight terminated") in events
    assert not cmd.armed


def test_px4_drops_a_zone_without_home_and_refuses_to_arm_outside():
    far = [(20.0, 20.0), (20.0, 30.0), (30.0, 30.0), (30.0, 20.0)]
    fence, lists = px4_fence([*polygon(far), *polygon(SQUARE)])
    events = fence.supervise(0, lists, lambda: view(on_ground=True), Commander())
    assert events == (Notice("critical", "Geofence invalid, doesn't contain Home position"),)
    assert len(fence.fence.zones) == 1
    assert fence.arm_refusal(view(0.0, 0.0, 0.0, True)) is None
    assert fence.arm_refusal(view(6.0, 0.0, 0.0, True)) == (
        "Geofence violation: approaching or outside geofence"
    )


def test_px4_drops_a_zone_the_flying_vehicle_is_outside_of():
    around_home = [(-30, -30), (-30, 30), (30, 30), (30, -30)]
    fence, lists = px4_fence([*polygon(around_home), circle((0.0, 0.0), 3.0)])
    cmd = Commander()
    cmd.armed = True
    events = fence.supervise(0, lists, lambda: view(5.0, 0.0), cmd)
    assert (
        Notice("critical", "Geofence invalid, doesn't contain current vehicle position") in events
    )
    assert len(fence.fence.zones) == 1 and cmd.mode != Commander.RTL


# --- ArduCopter --------------------------------------------------------------------------------
def ap_fence(items=(), **settings) -> tuple[ArduCopterFence, Lists]:
    fence = ArduCopterFence(ORIGIN)
    fence.settings = ArduFenceSettings(**{"enable": 1, **settings})
    return fence, Lists(items)


def guided_copter() -> ArduCopterCommander:
    cmd = ArduCopterCommander()
    cmd.request_mode(ac.GUIDED, 0, "test")
    cmd.armed = True
    return cmd


def test_arducopter_circle_fence_rtl_then_cleared():
    fence, lists = ap_fence(radius_m=10.0)
    cmd = guided_copter()
    assert fence.supervise(0, lists, lambda: view(9.0, 0.0), cmd) == ()
    events = fence.supervise(40_000, lists, lambda: view(10.0, 0.0), cmd)
    assert events[0] == Notice("notice", "Circle fence breached")
    assert cmd.mode == ac.RTL and isinstance(events[1], ModeChanged)
    assert fence.supervise(80_000, lists, lambda: view(12.0, 0.0), cmd) == ()
    cleared = fence.supervise(120_000, lists, lambda: view(5.0, 0.0), cmd)
    assert cleared == (Notice("notice", "Fence breach cleared"),)


def test_arducopter_breaches_again_20_m_further_out():
    fence, lists = ap_fence(alt_max_m=10.0, action=0)
    cmd = guided_copter()
    assert fence.supervise(0, lists, lambda: view(up=10.0), cmd)[0].text == "Max Alt fence breached"
    assert fence.supervise(40_000, lists, lambda: view(up=29.0), cmd) == ()
    assert fence.supervise(80_000, lists, lambda: view(up=30.0), cmd)  # the backup fence
    assert cmd.mode == ac.GUIDED  # report only


@pytest.mark.parametrize(
    ("action", "mode", "refused"),
    [(1, ac.RTL, 0), (2, ac.LAND, 0), (3, ac.RTL, 1), (4, ac.BRAKE, 0), (5, ac.LAND, 1)],
)
def test_arducopter_fence_action_tries_its_modes_in_turn(action, mode, refused):
    fence, lists = ap_fence(polygon(SQUARE), action=action)
    cmd = guided_copter()
    events = fence.supervise(0, lists, lambda: view(6.0, 0.0), cmd)
    assert events[0] == Notice("notice", "Polygon fence breached")
    failed = [e for e in events[1:] if isinstance(e, Notice)]
    assert len(failed) == refused  # SmartRTL is not flown here: the next one is
    if refused:
        assert failed[0].text.startswith("Mode change to SMART_RTL failed")
    assert cmd.mode == mode


def test_arducopter_lands_far_out_and_disarms_on_the_ground():
    fence, lists = ap_fence(radius_m=10.0)
    cmd = guided_copter()
    fence.supervise(0, lists, lambda: view(111.0, 0.0), cmd)
    assert cmd.mode == ac.LAND
    fence, lists = ap_fence(radius_m=10.0)
    cmd = guided_copter()
    events = fence.supervise(0, lists, lambda: view(12.0, 0.0, 0.0, on_ground=True), cmd)
    assert not cmd.armed and not any(isinstance(e, Notice) for e in events)


def test_arducopter_does_nothing_disabled_and_the_floor_waits_for_its_altitude():
    fence, lists = ap_fence(radius_m=10.0, enable=0)
    cmd = guided_copter()
    assert fence.supervise(0, lists, lambda: view(50.0, 0.0), cmd) == ()
    fence, lists = ap_fence(type_mask=8, alt_min_m=3.0, margin_m=1.0)
    assert fence.supervise(0, lists, lambda: view(up=2.0), cmd) == ()  # below, not yet armed
    assert fence.supervise(40_000, lists, lambda: view(up=4.5), cmd) == ()  # armed at 4 m
    events = fence.supervise(80_000, lists, lambda: view(up=2.9), cmd)
    assert events[0] == Notice("notice", "Min Alt fence breached")


def test_arducopter_pre_arm_checks():
    fence, _ = ap_fence(type_mask=POLYGON)
    assert fence.arm_refusal(view(on_ground=True)) == "PreArm: Fences enabled, but none selected"
    fence, _ = ap_fence(radius_m=1.0)
    assert fence.arm_refusal(view(on_ground=True)) == (
        "PreArm: Circle FENCE_MARGIN is greater than FENCE_RADIUS"
    )
    fence, _ = ap_fence(alt_max_m=3.0, margin_m=7.0)
    assert fence.arm_refusal(view(on_ground=True)) == "PreArm: FENCE_MARGIN too big"
    fence, lists = ap_fence(polygon([(2, 2), (2, 4), (4, 4), (4, 2)]))
    fence.supervise(0, lists, lambda: view(on_ground=True), ArduCopterCommander())
    assert fence.arm_refusal(view(0, 0, 0, on_ground=True)) == (
        "PreArm: Vehicle breaching Polygon fence"
    )
    fence, _ = ap_fence()
    assert fence.arm_refusal(view(on_ground=True)) is None
    fence.set_enabled(False)
    assert fence.arm_refusal(view(50.0, 500.0, 0.0, True)) is None


def test_do_fence_enable_as_arducopter_answers_it():
    fence, lists = ap_fence(type_mask=POLYGON, enable=0)
    assert not fence.enable_command(1)  # nothing present: FAILED
    fence.supervise(0, lists, lambda: view(), ArduCopterCommander())
    assert fence.enable_command(0) and not fence.settings.enable
    fence, _ = ap_fence(enable=0)
    assert fence.enable_command(1) and fence.settings.enable == 1
    assert fence.enable_command(2) and not fence.enable_command(3)


def test_arducopter_sys_status_geofence_bits():
    fence, lists = ap_fence(radius_m=10.0, enable=0)
    assert fence.sys_status_geofence() == (True, False, True)  # the circle is configured
    fence.set_enabled(True)
    assert fence.sys_status_geofence() == (True, True, True)
    fence.supervise(0, lists, lambda: view(12.0, 0.0), guided_copter())
    assert fence.sys_status_geofence() == (True, True, False)  # breached
    fence, _ = ap_fence(type_mask=POLYGON, action=0)
    assert fence.sys_status_geofence() == (False, False, True)  # nothing to check
