"""The mission flown (plant_sitl.mission_exec), step by step without a vehicle: the vehicle is
put where the setpoint says (an ideal follower), so what is tested is the mission's logic:
acceptance, holds, take-off, jumps and their repeat counts, speed changes, the hand-over."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_sitl.mission_exec import (
    CONDITION_YAW,
    DO_CHANGE_SPEED,
    DO_JUMP,
    LAND,
    NAV_LAND,
    NAV_LOITER_TIME,
    NAV_RETURN_TO_LAUNCH,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    RTL,
    CurrentChanged,
    MissionRun,
    MissionSettings,
    Reached,
    Said,
    Step,
    steps_from_items,
)
from plant_sitl.mission_store import MissionItem

DT_S = 0.1
SETTINGS = MissionSettings(acceptance_radius_m=0.5, alt_acceptance_m=0.2, cruise_m_s=2.0)


def fly(run: MissionRun, p_ned, max_steps: int = 2000, speed_m_s: float = 2.0):
    """Follow the setpoints (at most ``speed_m_s``) until the run hands over or finishes;
    returns the hand-over, the final position and the events."""
    p = np.array(p_ned, dtype=float)
    events = []
    for _ in range(max_steps):
        sp, handover = run.setpoint(p, DT_S)
        events += run.events
        run.events = []
        if handover is not None or run.finished:
            return handover, p, events
        goal = np.array(sp.p_ned)
        step = goal - p
        dist = float(np.linalg.norm(step))
        if dist > 0:
            p = p + step * min(1.0, speed_m_s * DT_S / dist)
    pytest.fail("the mission never ended")


def reached(events):
    return [e.seq for e in events if isinstance(e, Reached)]


def wp(seq, n, e, d=-2.0, hold_s=0.0, cmd=NAV_WAYPOINT):
    return Step(seq, cmd, (n, e, d), param1=hold_s)


def test_waypoints_in_order_then_loiter_at_the_end():
    run = MissionRun([wp(0, 0, 0), wp(1, 3, 0), wp(2, 3, 3)], SETTINGS, ardupilot=False)
    run.engage(np.array([0.0, 0.0, -2.0]), 0.0, on_ground=False)
    handover, p, events = fly(run, [0.0, 0.0, -2.0])
    assert handover is None and run.finished
    assert reached(events) == [0, 1, 2]
    assert np.allclose(p[:2], [3, 3], atol=0.5)
    assert Said("info", "Mission finished, loitering") in events
    assert CurrentChanged(2, finished=True) in events


def test_hold_time_is_flown_at_the_waypoint():
    run = MissionRun([wp(0, 0, 0, hold_s=1.0), wp(1, 1, 0)], SETTINGS, ardupilot=False)
    run.engage(np.array([0.0, 0.0, -2.0]), 0.0, on_ground=False)
    t_reached = None
    p = np.array([0.0, 0.0, -2.0])
    for _ in range(100):
        run.setpoint(p, DT_S)
        if any(isinstance(e, Reached) for e in run.events):
            t_reached = run.time_s
            break
    assert t_reached == pytest.approx(1.0 + DT_S, abs=1.5 * DT_S)


def test_px4_climbs_first_from_the_ground_and_ardupilot_flies_its_takeoff():
    run = MissionRun([wp(0, 0, 0, d=-3.0)], SETTINGS, ardupilot=False)
    run.engage(np.zeros(3), 0.0, on_ground=True)
    sp, _ = run.setpoint(np.zeros(3), DT_S)
    assert sp.p_ned[2] == pytest.approx(-3.0)  # the first waypoint's altitude, above 2.5 m
    steps = [wp(0, 0, 0, d=0.0), Step(1, NAV_TAKEOFF, (math.nan, math.nan, -2.0)), wp(2, 2, 0)]
    run = MissionRun(steps, SETTINGS, ardupilot=True)  # item 0 is home: not flown
    run.engage(np.zeros(3), 0.0, on_ground=True)
    assert run.current == 1
    _, _, events = fly(run, np.zeros(3))
    assert reached(events) == [1, 2]
    assert Said("info", "Mission: 1 Takeoff") in events
    assert Said("info", "Reached command #2") in events


def test_do_jump_repeats_then_goes_on():
    steps = [wp(0, 0, 0), wp(1, 1, 0), Step(2, DO_JUMP, None, param1=0, param2=2), wp(3, 2, 0)]
    run = MissionRun(steps, SETTINGS, ardupilot=False)
    run.engage(np.array([0.0, 0.0, -2.0]), 0.0, on_ground=False)
    _, _, events = fly(run, [0.0, 0.0, -2.0])
    assert reached(events) == [0, 1, 0, 1, 0, 1, 3]


def test_change_speed_moves_the_carrot_and_yaw_turns():
    steps = [Step(0, DO_CHANGE_SPEED, None, param2=1.0), wp(1, 10, 0),
             Step(2, CONDITION_YAW, None, param1=90.0, param4=0.0), wp(3, 10, 0)]  # fmt: skip
    run = MissionRun(steps, SETTINGS, ardupilot=False, k_p_per_s=1.0)
    run.engage(np.array([0.0, 0.0, -2.0]), 0.0, on_ground=False)
    sp, _ = run.setpoint(np.array([0.0, 0.0, -2.0]), DT_S)
    assert run.speed_m_s == 1.0
    assert sp.p_ned[0] == pytest.approx(1.0)  # 1 m/s over k_p 1/s: 1 m ahead
    _, _, events = fly(run, [0.0, 0.0, -2.0])
    assert reached(events) == [1, 3]
    assert sp.yaw_rad == pytest.approx(0.0) and run._yaw == pytest.approx(math.pi / 2)


def test_rtl_and_land_hand_the_vehicle_over():
    run = MissionRun([wp(0, 1, 0), Step(1, NAV_RETURN_TO_LAUNCH, None)], SETTINGS, False)
    run.engage(np.array([0.0, 0.0, -2.0]), 0.0, on_ground=False)
    handover, _, events = fly(run, [0.0, 0.0, -2.0])
    assert handover == RTL and run.finished and reached(events) == [0, 1]
    steps = [wp(0, 2, 0), Step(1, NAV_LAND, (math.nan, math.nan, 0.0))]
    run = MissionRun(steps, SETTINGS, False)
    run.engage(np.array([0.0, 0.0, -2.0]), 0.0, on_ground=False)
    handover, p, _ = fly(run, [0.0, 0.0, -2.0])
    assert handover == LAND and p[0] == pytest.approx(2.0, abs=0.3)  # where the waypoint was


def test_loiter_time_holds_and_steps_from_items():
    home = (47.0, 8.0, 400.0)

    def ned_of(lat, lon, alt):
        return np.array([(lat - home[0]) * 111_000.0, (lon - home[1]) * 75_000.0, home[2] - alt])

    items = [MissionItem(NAV_LOITER_TIME, 6, param1=0.5, x=47.0, y=8.0, z=2.0),
             MissionItem(NAV_LAND, 6, x=0.0, y=0.0, z=0.0),
             MissionItem(DO_CHANGE_SPEED, 2, param2=3.0, z=math.nan)]  # fmt: skip
    steps = steps_from_items(items, ned_of, home_alt_amsl=home[2])
    assert steps[0].target_ned == pytest.approx((0.0, 0.0, -2.0))
    assert math.isnan(steps[1].target_ned[0]) and steps[1].target_ned[2] == pytest.approx(0.0)
    assert steps[2].target_ned is None
    run = MissionRun(steps[:1], SETTINGS, False)
    run.engage(np.array([0.0, 0.0, -2.0]), 0.0, on_ground=False)
    _, _, events = fly(run, [0.0, 0.0, -2.0])
    assert reached(events) == [0] and run.time_s >= 0.5
