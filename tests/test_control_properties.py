"""Property tests: for any finite state and reference, update() gives a finite command within the
vehicle's thrust and torque limits — upside down, at q_d^T q near 0, with wild references — and
computes it: no input is rejected and no step falls back on the previous command
(``numerical_faults``), which would otherwise pass every limit check unnoticed."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from offboard.control import LyapunovController, Reference, State
from offboard.nominal_vehicle import PAPER_VEHICLE

T_MAX = PAPER_VEHICLE.thrust_max_n
TAU_MAX = PAPER_VEHICLE.torque_max_nm


def vec(scale):
    f = st.floats(-scale, scale, allow_nan=False, allow_infinity=False)
    return st.tuples(f, f, f).map(np.array)


quats = st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(
    lambda q: sum(x * x for x in q) > 1e-3
)
magnitudes = st.sampled_from([1e-3, 1.0, 10.0, 1e3, 1e6])


# One controller for all examples, reset before each (building one solves two Riccati equations,
# about 40 ms; test_reset_is_a_new_controller checks that reset() forgets everything).
CTRL = LyapunovController()


def check(cmd, ctrl):
    assert math.isfinite(cmd.thrust_n) and 0.0 <= cmd.thrust_n <= T_MAX
    assert np.all(np.isfinite(cmd.torque_nm))
    assert np.all(np.abs(cmd.torque_nm) <= TAU_MAX + 1e-12)
    # Finite inputs within these ranges are all computable: a step that raised or produced a
    # non-finite value would return the previous command and count a fault instead.
    assert ctrl.numerical_faults == 0 and ctrl.rejected_inputs == 0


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
    ctrl = CTRL
    ctrl.reset()
    ref = Reference(p=pd, v=vd, a=ad, jerk=jd, snap=sd, yaw=yaw, yaw_rate=yr, yaw_acc=ya)
    state = State(p_ned=p, v_body=v * scale / 10, q=q, w_body=w, v_dot_body=v_dot, w_dot_body=w_dot)
    for k in range(steps):
        check(ctrl.update(0.01 * k, state, ref), ctrl)


@settings(max_examples=200, deadline=None)
@given(axis=vec(1.0).filter(lambda a: np.linalg.norm(a) > 1e-3), angle=st.floats(-0.2, 0.2))
def test_near_orthogonal_q_d_and_upside_down(axis, angle):
    """The vehicle is rotated by about pi from the hover attitude the reference asks for, so
    q_d^T q is near 0 (det Sigma = q4e near 0, conventions note 1)."""
    q = Rotation.from_rotvec(axis / np.linalg.norm(axis) * (math.pi + angle)).as_quat()
    ctrl = CTRL
    ctrl.reset()
    state = State(p_ned=[0, 0, -1], v_body=np.zeros(3), q=q, w_body=np.zeros(3))
    for k in range(3):
        cmd = ctrl.update(0.01 * k, state, Reference(p=[0, 0, -1]))
        check(cmd, ctrl)
    assert abs(ctrl.diagnostics().q4e) < 0.2
    assert ctrl.diagnostics().numerical_faults == 0


def _reference(t):
    c, s = math.cos(t), math.sin(t)
    return Reference(
        p=[0.3 * s, 0.2 * c, -1.0], v=[0.3 * c, -0.2 * s, 0], a=[-0.3 * s, -0.2 * c, 0],
        yaw=0.3 * t, yaw_rate=0.3,
    )  # fmt: skip


def test_reset_is_a_new_controller():
    """After reset() a used controller (integrators charged, path-lifting memory, a previous
    command, counters) gives exactly what a new one gives."""
    rng = np.random.default_rng(5)
    used = LyapunovController()
    nan_state = State(p_ned=[np.nan, 0, 0], v_body=np.zeros(3), q=[0, 0, 0, 1], w_body=np.zeros(3))
    used.update(0.0, nan_state, Reference(p=[0, 0, -1]))
    for k in range(50):
        q = Rotation.from_rotvec(rng.normal(scale=0.05, size=3)).as_quat()
        st_k = State(
            p_ned=[0.5, -0.3, -0.8], v_body=rng.normal(scale=0.02, size=3), q=-q,
            w_body=rng.normal(scale=0.05, size=3),
        )  # fmt: skip
        used.update(0.01 * k, st_k, Reference(p=[0, 0, -1], yaw=0.1))
    d = used.diagnostics()
    assert used.rejected_inputs == 1 and np.all(d.eta != 0) and np.all(d.e_qi != 0)
    used.reset()
    new = LyapunovController()
    for ctrl in (used, new):
        assert ctrl.rejected_inputs == 0 and ctrl.numerical_faults == 0
    q = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_quat()
    for k in range(20):
        state = State(p_ned=[0.1, 0, -0.9], v_body=[0.1, 0, 0], q=q, w_body=[0.1, 0.2, 0])
        a = used.update(5.0 + 0.01 * k, state, _reference(0.01 * k))
        b = new.update(5.0 + 0.01 * k, state, _reference(0.01 * k))
        assert a.thrust_n == b.thrust_n and a.saturated == b.saturated
        np.testing.assert_array_equal(a.torque_nm, b.torque_nm)
        da, db = used.diagnostics(), new.diagnostics()
        for name in ("q_d", "omega_d", "omega_d_dot", "e_q", "eta", "e_qi"):
            np.testing.assert_array_equal(getattr(da, name), getattr(db, name))
        assert da.q4e == db.q4e
