"""Missions: timing, take-off climb into the figure-8, landing, name lookup."""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.missions import (
    FIGURE8_PERIOD_S,
    MISSIONS,
    PAPER_T_END_S,
    TOUCHDOWN_DEPTH_M,
    figure8_mission,
    get_mission,
    hover_mission,
    landing_segment,
    paper_mission,
    with_landing,
)


def test_paper_mission_timing_and_rest_on_ground():
    m = paper_mission()
    assert (m.t_takeoff_s, m.t_track_s) == (2.0, 10.0)
    assert m.t_end_s == pytest.approx(10.0 + 64.0 / 3.0 + 4.0) == PAPER_T_END_S
    for t in (0.0, 1.0, 1.999):
        assert not m.active(t)
        r = m.reference(t)
        np.testing.assert_allclose(r.p, 0.0)
        np.testing.assert_allclose(r.v, 0.0)
        assert r.yaw == 0.0
    assert m.active(2.0) and m.active(m.t_end_s)


def test_paper_mission_climbs_smoothly_into_figure8_start():
    m = paper_mission()
    arrive = m.reference(10.0 - 1e-9)
    start = m.reference(10.0)
    np.testing.assert_allclose(arrive.p, start.p, atol=1e-9)
    np.testing.assert_allclose(start.p, [0.0, 0.0, 1 / 3 - 1.13], atol=1e-12)
    assert arrive.yaw == pytest.approx(math.pi / 2, abs=1e-9) == start.yaw
    np.testing.assert_allclose(arrive.v, 0.0, atol=1e-9)
    # The climb is monotone, rest-to-rest, and the yaw ramp never steps.
    ts = np.linspace(2.0, 10.0, 801)
    z = np.array([m.reference(float(t)).p[2] for t in ts])
    yaw = np.array([m.reference(float(t)).yaw for t in ts])
    assert np.all(np.diff(z) <= 1e-12)
    assert np.max(np.abs(np.diff(yaw))) < 0.01
    assert max(abs(m.reference(float(t)).yaw_rate) for t in ts) < 0.5


def test_figure8_mission_parameters():
    m = figure8_mission(laps=2.0, extra_s=1.0, altitude_offset_m=0.3)
    assert m.t_end_s == pytest.approx(10.0 + 2 * FIGURE8_PERIOD_S + 1.0)
    assert m.reference(10.0).p[2] == pytest.approx(1 / 3 - 1.13 - 0.3)
    assert paper_mission(altitude_offset_m=0.3).reference(20.0).p[2] == pytest.approx(
        m.reference(20.0).p[2]
    )
    assert paper_mission(t_end_s=14.0).t_end_s == 14.0


def test_figure8_mission_errors():
    with pytest.raises(ValueError, match="after t_takeoff_s"):
        figure8_mission(t_takeoff_s=5.0, t_figure8_s=5.0)
    with pytest.raises(ValueError, match="above the ground"):
        figure8_mission(altitude_offset_m=-1.0)
    with pytest.raises(ValueError, match="t_track_s < t_end_s"):
        paper_mission(t_end_s=9.0)


def test_hover_mission():
    m = hover_mission(altitude_m=1.5, hold_s=5.0, climb_s=3.0)
    assert (m.t_takeoff_s, m.t_track_s, m.t_end_s) == (2.0, 5.0, 10.0)
    np.testing.assert_allclose(m.reference(7.0).p, [0.0, 0.0, -1.5])
    np.testing.assert_allclose(m.reference(5.0 - 1e-9).p, [0.0, 0.0, -1.5], atol=1e-9)
    with pytest.raises(ValueError, match="altitude"):
        hover_mission(altitude_m=-1.0)


def test_landing_segment_reaches_ground_at_rest():
    seg = landing_segment(20.0, [1.0, 2.0, -0.95], 0.5, mean_speed_m_s=0.25)
    assert TOUCHDOWN_DEPTH_M == 0.05
    assert seg.t1_s == pytest.approx(24.0)
    end = seg(24.0)
    np.testing.assert_allclose(end.p, [1.0, 2.0, 0.05])
    np.testing.assert_allclose(end.v, 0.0)
    assert end.yaw == pytest.approx(0.5)
    with pytest.raises(ValueError, match="mean_speed_m_s"):
        landing_segment(0.0, [0, 0, -1], 0.0, mean_speed_m_s=0.0)
    with pytest.raises(ValueError, match="touchdown_depth_m"):
        landing_segment(0.0, [0, 0, -1], 0.0, touchdown_depth_m=-0.1)


def test_with_landing_switches_motors_off_after_touchdown():
    m = with_landing(hover_mission(altitude_m=0.95, hold_s=4.0), mean_speed_m_s=0.5, settle_s=1.0)
    # hover ends at 10 s; 0.95 m + 5 cm below the ground at 0.5 m/s takes 2 s; then 1 s more.
    assert m.t_motors_off_s == pytest.approx(13.0) == m.t_end_s
    assert m.active(12.9) and not m.active(13.0)
    np.testing.assert_allclose(m.reference(10.0).p, [0, 0, -0.95])
    np.testing.assert_allclose(m.reference(12.5).p, [0, 0, TOUCHDOWN_DEPTH_M])
    assert m.name == "hover+land"


def test_with_landing_from_measured_position_mid_figure8():
    base = paper_mission()
    m = with_landing(base, t_land_s=20.0, p_from_ned=[-3.0, 0.5, -1.2], yaw=1.0)
    np.testing.assert_allclose(m.reference(20.0).p, [-3.0, 0.5, -1.2])
    np.testing.assert_allclose(m.reference(19.0).p, base.reference(19.0).p)
    np.testing.assert_allclose(m.reference(m.t_end_s).p, [-3.0, 0.5, TOUCHDOWN_DEPTH_M])
    assert m.reference(25.0).yaw == pytest.approx(1.0)


def test_get_mission_by_name_and_errors():
    assert set(MISSIONS) == {"paper", "hover", "figure8"}
    assert get_mission("hover", altitude_m=2.0).reference(20.0).p[2] == pytest.approx(-2.0)
    assert get_mission("paper").t_end_s == PAPER_T_END_S
    with pytest.raises(ValueError, match="valid names: figure8, hover, paper"):
        get_mission("circle")
    with pytest.raises(ValueError, match=r"no parameter.*altitude_m"):
        get_mission("paper", altitude_m=2.0)


def test_with_landing_stops_a_moving_reference_smoothly():
    base = paper_mission()
    m = with_landing(base, stop_s=3.0)
    t_end = base.t_end_s
    before, after = base.reference(t_end - 1e-9), m.reference(t_end)
    for name in ("p", "v", "a", "jerk", "snap"):
        np.testing.assert_allclose(getattr(after, name), getattr(before, name), atol=1e-6)
    stopped = m.reference(t_end + 3.0)
    np.testing.assert_allclose(stopped.v, 0.0, atol=1e-9)
    assert m.reference(m.t_end_s).p[2] == pytest.approx(TOUCHDOWN_DEPTH_M)
    np.testing.assert_allclose(m.reference(m.t_end_s).p[:2], stopped.p[:2])
    with pytest.raises(ValueError, match="only be given with p_from_ned"):
        with_landing(base, yaw=0.0)


def test_airborne_start_hovers_at_the_figure8_start_with_motors_running():
    from offboard.missions import paper_mission

    m = paper_mission(altitude_offset_m=0.5, airborne_start=True)
    ground = paper_mission(altitude_offset_m=0.5)
    assert m.airborne_start and m.active(0.0) and not ground.active(0.0)
    np.testing.assert_allclose(m.reference(0.0).p, ground.reference(ground.t_track_s).p)
    np.testing.assert_allclose(m.reference(5.0).v, 0.0)
    np.testing.assert_allclose(m.reference(12.0).p, ground.reference(12.0).p)
