"""Property tests: for any finite state and reference, update() gives a finite command within the
vehicle's thrust and torque limits — upside down, at q_d^T q near 0, with wild references."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from offboard.control import LyapunovController, Reference, State
from offboard.vehicle import PAPER_VEHICLE

T_MAX = PAPER_VEHICLE.thrust_max_n
TAU_MAX = PAPER_VEHICLE.torque_max_nm


def vec(scale):
    f = st.floats(-scale, scale, allow_nan=False, allow_infinity=False)
    return st.tuples(f, f, f).map(np.array)


quats = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(
    lambda q: sum(x * x for x in q) > 1e-3
)
magnitudes = st.sampled_from([1e-3, 1.0, 10.0, 1e3, 1e6])


def check(cmd):
    assert math.isfinite(cmd.thrust_n) and 0.0 <= cmd.thrust_n <= T_MAX
    assert np.all(np.isfinite(cmd.torque_nm))
    assert np.all(np.abs(cmd.torque_nm) <= TAU_MAX + 1e-12)


@settings(max_examples=300, deadline=None)
@given(
    p=vec(1e3), v=vec(1e2), q=quats, w=vec(1e2), scale=magnitudes,
    pd=vec(1e3), vd=vec(1e2), ad=vec(50.0), jd=vec(1e3), sd=vec(1e4),
    yaw=st.floats(-10, 10), yr=st.floats(-50, 50), ya=st.floats(-500, 500),
    v_dot=st.one_of(st.none(), vec(1e2)), w_dot=st.one_of(st.none(), vec(1e3)),
    steps=st.integers(1, 3),
)  # fmt: skip
def test_update_is_finite_and_within_limits(
    p, v, q, w, scale, pd, vd, ad, jd, sd, yaw, yr, ya, v_dot, w_dot, steps
):
    ctrl = LyapunovController()
    ref = Reference(p=pd, v=vd, a=ad, jerk=jd, snap=sd, yaw=yaw, yaw_rate=yr, yaw_acc=ya)
    state = State(p_ned=p, v_body=v * scale / 10, q=q, w_body=w, v_dot_body=v_dot, w_dot_body=w_dot)
    for k in range(steps):
        check(ctrl.update(0.01 * k, state, ref))


@settings(max_examples=200, deadline=None)
@given(axis=vec(1.0).filter(lambda a: np.linalg.norm(a) > 1e-3), angle=st.floats(-0.2, 0.2))
def test_near_orthogonal_q_d_and_upside_down(axis, angle):
    """The vehicle is rotated by about pi from the hover attitude the reference asks for, so
    q_d^T q is near 0 (det Sigma = q4e near 0, DESIGN.md item 1)."""
    q = Rotation.from_rotvec(axis / np.linalg.norm(axis) * (math.pi + angle)).as_quat()
    ctrl = LyapunovController()
    state = State(p_ned=[0, 0, -1], v_body=np.zeros(3), q=q, w_body=np.zeros(3))
    for k in range(3):
        cmd = ctrl.update(0.01 * k, state, Reference(p=[0, 0, -1]))
        check(cmd)
    assert abs(ctrl.diagnostics().q4e) < 0.2
