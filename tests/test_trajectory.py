"""Trajectories: analytic derivatives against finite differences, Eq. 65 values, joins, yaw."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from offboard.trajectory import (
    SMOOTHERSTEP_PEAK_RATE,
    Figure8,
    Hover,
    Piecewise,
    SmoothMove,
    SmoothStop,
    heading_and_rates,
    smootherstep,
    wrap_angle,
)

H = 1e-4


def _central(f, t: float, h: float = H) -> np.ndarray:
    return (np.asarray(f(t + h)) - np.asarray(f(t - h))) / (2 * h)


def _check_chain(traj, t: float, rtol: float = 1e-5, atol: float = 1e-7, h: float = H) -> None:
    """Each derivative equals the finite difference of the one below it."""
    chain = ("p", "v", "a", "jerk", "snap")
    for lower, upper in itertools.pairwise(chain):
        fd = _central(lambda s, name=lower: getattr(traj(s), name), t, h)
        np.testing.assert_allclose(
            getattr(traj(t), upper),
            fd,
            rtol=rtol,
            atol=atol,
            err_msg=f"d/dt {lower} != {upper} at t={t}",
        )
    unwrapped_rate = _central(lambda s: np.unwrap([traj(t - h).yaw, traj(s).yaw])[1], t, h)
    np.testing.assert_allclose(traj(t).yaw_rate, unwrapped_rate, rtol=rtol, atol=atol)
    np.testing.assert_allclose(
        traj(t).yaw_acc, _central(lambda s: traj(s).yaw_rate, t, h), rtol=rtol, atol=atol
    )


@pytest.mark.parametrize("t", [10.0, 11.3, 15.0, 20.67, 26.0, 31.33, 40.0, 55.5])
def test_figure8_derivatives_match_finite_differences(t):
    _check_chain(Figure8(), t)


def test_figure8_eq65_values():
    f = Figure8()
    start = f(10.0)
    np.testing.assert_allclose(start.p, [0.0, 0.0, 1 / 3 - 1.13], atol=1e-12)
    np.testing.assert_allclose(start.v, [0.0, 3 * math.pi / 16, 0.0], atol=1e-12)
    assert start.yaw == pytest.approx(math.pi / 2)
    # A quarter of the x period after the start: cos(3πτ/32) = 0 and sin(3πτ/16) = 0.
    quarter = f(10.0 + 16.0 / 3.0)
    np.testing.assert_allclose(quarter.p, [-2.0, 0.0, -1.13], atol=1e-12)
    # τ = 8/3: 3πτ/32 = π/4, so x = 2 cos(π/4) - 2, y = sin(π/2), z = cos(π/4)/3 - 1.13.
    eighth = f(10.0 + 8.0 / 3.0)
    c = math.cos(math.pi / 4)
    np.testing.assert_allclose(eighth.p, [2 * c - 2.0, 1.0, c / 3 - 1.13], atol=1e-12)
    # Full lap closes the curve.
    np.testing.assert_allclose(f(10.0 + 64.0 / 3.0).p, start.p, atol=1e-12)


def test_figure8_yaw_is_eq65_formula():
    f = Figure8()
    for t in np.linspace(10.0, 40.0, 97):
        r = f(float(t))
        v1, v2 = r.v[0], r.v[1]
        paper = 2.0 * math.atan2(math.hypot(v1, v2) - v1, v2)
        assert wrap_angle(paper) == pytest.approx(r.yaw, abs=1e-9)
        assert -math.pi < r.yaw <= math.pi


def test_figure8_altitude_offset_raises_curve():
    base, raised = Figure8(), Figure8(altitude_offset_m=0.3)
    for t in (10.0, 17.0, 25.0):
        np.testing.assert_allclose(raised(t).p - base(t).p, [0.0, 0.0, -0.3], atol=1e-12)
        np.testing.assert_allclose(raised(t).v, base(t).v)


def test_figure8_parameters():
    f = Figure8(t0_s=3.0, centre_ned=(1.0, 2.0, -3.0), amplitude_m=(0.5, 0.7, 0.2), period_s=8.0)
    _check_chain(f, 4.1)
    np.testing.assert_allclose(f(3.0).p, [1.5, 2.0, -2.8], atol=1e-12)
    np.testing.assert_allclose(f(5.0).p, [1.0, 2.0, -3.0], atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"period_s": 0.0}, "period_s"),
        ({"centre_ned": (0.0, 1.0)}, "centre_ned"),
        ({"amplitude_m": (1.0, float("nan"), 0.0)}, "amplitude_m"),
        ({"altitude_offset_m": float("inf")}, "altitude_offset_m"),
    ],
)
def test_figure8_rejects_bad_parameters(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Figure8(**kwargs)


def test_heading_guard_at_zero_speed():
    yaw, rate, acc = heading_and_rates((0.0, 0.0), (1.0, 2.0), (3.0, 4.0))
    assert (rate, acc) == (0.0, 0.0)
    assert math.isfinite(yaw)


def test_wrap_angle_range():
    assert wrap_angle(-math.pi) == math.pi
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-7.0) == pytest.approx(-7.0 + 2 * math.pi)


@given(st.floats(-50.0, 50.0, allow_nan=False))
@settings(max_examples=200, deadline=None)
def test_wrap_angle_property(a):
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert math.cos(w) == pytest.approx(math.cos(a), abs=1e-9)
    assert math.sin(w) == pytest.approx(math.sin(a), abs=1e-9)


def test_smootherstep_ends_and_peak():
    assert smootherstep(0.0) == (0.0,) * 5
    assert smootherstep(1.0) == (1.0, 0.0, 0.0, 0.0, 0.0)
    for x in (1e-9, 1 - 1e-9):
        assert all(abs(d) < 1e-4 for d in smootherstep(x)[1:])
    assert smootherstep(0.5)[0] == pytest.approx(0.5)
    assert smootherstep(0.5)[1] == pytest.approx(SMOOTHERSTEP_PEAK_RATE)
    xs = np.linspace(0, 1, 1001)
    assert max(smootherstep(float(x))[1] for x in xs) == pytest.approx(SMOOTHERSTEP_PEAK_RATE)


def test_smooth_move_derivatives_and_rest_ends():
    m = SmoothMove(2.0, 10.0, [0, 0, 0], [1.0, -0.5, -0.8], 0.0, math.pi / 2)
    for t in (2.5, 4.0, 6.0, 7.7, 9.5):
        _check_chain(m, t)
    for t in (0.0, 2.0, 10.0, 12.0):
        r = m(t)
        for name in ("v", "a", "jerk", "snap"):
            np.testing.assert_allclose(getattr(r, name), 0.0, atol=1e-12)
        assert r.yaw_rate == 0.0 and r.yaw_acc == 0.0
    np.testing.assert_allclose(m(1.0).p, [0, 0, 0])
    np.testing.assert_allclose(m(11.0).p, [1.0, -0.5, -0.8])
    assert m(11.0).yaw == pytest.approx(math.pi / 2)


@given(
    st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6),
    st.floats(-3.1, 3.1),
    st.floats(-3.1, 3.1),
    st.floats(2.0, 10.0),
    st.floats(0.02, 0.98),
)
@settings(max_examples=40, deadline=None)
def test_smooth_move_derivatives_property(ends, yaw0, yaw1, duration, x):
    m = SmoothMove(1.0, 1.0 + duration, ends[:3], ends[3:], yaw0, yaw1)
    _check_chain(m, 1.0 + x * duration, rtol=1e-4, atol=1e-6, h=1e-5)
    assert abs(m(1.0 + duration).yaw - wrap_angle(yaw1)) < 1e-9


def test_smooth_move_yaw_takes_shortest_way_across_pi():
    m = SmoothMove(0.0, 4.0, [0, 0, 0], [0, 0, -1], yaw0=3.0, yaw1=-3.0)
    yaws = np.unwrap([m(float(t)).yaw for t in np.linspace(0, 4, 201)])
    assert yaws[-1] - yaws[0] == pytest.approx(2 * math.pi - 6.0)
    assert np.all(np.diff(yaws) >= -1e-12)
    _check_chain(m, 2.0)


def test_smooth_move_rejects_bad_times():
    with pytest.raises(ValueError, match="t1_s > t0_s"):
        SmoothMove(5.0, 5.0, [0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match="p1_ned"):
        SmoothMove(0.0, 1.0, [0, 0, 0], [1, 1])


def test_hover_is_constant():
    h = Hover([1.0, 2.0, -3.0], yaw=4.0)
    r = h(123.0)
    np.testing.assert_allclose(r.p, [1.0, 2.0, -3.0])
    assert r.yaw == pytest.approx(4.0 - 2 * math.pi)
    for name in ("v", "a", "jerk", "snap"):
        np.testing.assert_allclose(getattr(r, name), 0.0)
    r.p[0] = 99.0
    assert h(0.0).p[0] == 1.0


def test_piecewise_selects_segments_and_joins_continuously():
    p1 = [0.0, 0.0, -1.0]
    move = SmoothMove(2.0, 6.0, [0, 0, 0], p1, 0.0, 1.0)
    pw = Piecewise([(0.0, Hover([0, 0, 0])), (2.0, move), (6.0, Hover(p1, 1.0))])
    assert pw.segment_at(-1.0) is pw.segments[0][1]
    assert pw.segment_at(2.0) is move
    assert pw.segment_at(5.99) is move
    for t_join in (2.0, 6.0):
        before, after = pw(t_join - 1e-9), pw(t_join)
        for name in ("p", "v", "a", "jerk", "snap"):
            np.testing.assert_allclose(getattr(before, name), getattr(after, name), atol=1e-7)
        assert before.yaw == pytest.approx(after.yaw, abs=1e-7)
    longer = pw.then(8.0, Hover([1, 1, -1]))
    assert longer.start_times_s == (0.0, 2.0, 6.0, 8.0)
    assert pw.until(6.0).start_times_s == (0.0, 2.0)


@pytest.mark.parametrize(
    "segments, match",
    [
        ([], "at least one"),
        ([(1.0, Hover([0, 0, 0])), (1.0, Hover([0, 0, 0]))], "strictly increase"),
        ([(0.0, 3.0)], "not a trajectory"),
    ],
)
def test_piecewise_rejects_bad_segments(segments, match):
    with pytest.raises((ValueError, TypeError), match=match):
        Piecewise(segments)


def test_smooth_stop_continues_figure8_and_comes_to_rest():
    f = Figure8()
    t0 = 35.0
    stop = SmoothStop(t0, 3.0, f(t0))
    start = stop(t0)
    for name in ("p", "v", "a", "jerk", "snap"):
        np.testing.assert_allclose(getattr(start, name), getattr(f(t0), name), atol=1e-12)
    assert start.yaw == pytest.approx(f(t0).yaw)
    assert start.yaw_rate == pytest.approx(f(t0).yaw_rate)
    assert start.yaw_acc == pytest.approx(f(t0).yaw_acc)
    for t in (35.3, 36.0, 36.9, 37.7):
        _check_chain(stop, t)
    for t in (38.0 - 1e-9, 38.0, 40.0):
        end = stop(t)
        np.testing.assert_allclose(end.p, stop.end_ned, atol=1e-9)
        for name in ("v", "a", "jerk", "snap"):
            np.testing.assert_allclose(getattr(end, name), 0.0, atol=1e-6)
        assert end.yaw == pytest.approx(stop.yaw_end)
        assert abs(end.yaw_rate) < 1e-6


def test_smooth_stop_rejects_bad_duration():
    with pytest.raises(ValueError, match="duration_s"):
        SmoothStop(0.0, 0.0, Figure8()(10.0))
