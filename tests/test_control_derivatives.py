"""The analytic derivatives of the position loop against central differences of the functions
themselves, along smooth trajectories whose state and reference are consistent in time.

``position_control`` returns u_t (Eq. 27), theta = g e3 - p_d'' and their first and second time
derivatives, which omega_d and omega_d_dot (Eqs. 35-36, Lemma 2) are built from. Here the vehicle
flies analytic p(t) with R(t) = Rot(a, alpha(t)) Rot(b, beta(t)) (so the body rate w(t) and its
derivative are analytic too), the reference p_d(t) is analytic to snap, eta(t) is the integral
of e_p, and every derivative the function returns is compared with the difference quotient of
its own outputs at t ± h. A sign error anywhere (the -w x u* term of d/dt u* included) fails.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from offboard.control import PAPER_GAINS, lqr_gains
from offboard.control.desired import desired_attitude, frame_with_rates, normalize_with_rates
from offboard.control.position import GRAVITY_M_S2, position_control

MASS_KG = 0.5
T_MAX_N = 12.0
TILT_MAX = math.radians(45.0)
THETA3_MIN = 0.2 * GRAVITY_M_S2
H = 1e-4  # difference step (s)
TIMES = (0.0, 0.37, 1.1, 2.45, 3.9, 5.2)


def _sines(t: float, n: int, terms) -> float:
    """n-th time derivative of sum(a sin(w t + phi)); n = -1 is an antiderivative."""
    return sum(a * w**n * math.sin(w * t + phi + n * math.pi / 2) for a, w, phi in terms)


class Signal:
    """A smooth 3-vector: c + t² acc / 2 + per-axis sums of sines, with any derivative."""

    def __init__(self, terms, c=(0.0, 0.0, 0.0), acc=(0.0, 0.0, 0.0)):
        self.terms, self.c, self.acc = terms, np.array(c), np.array(acc)

    def __call__(self, t: float, n: int = 0) -> np.ndarray:
        out = np.array([_sines(t, n, axis) for axis in self.terms])
        c, acc = self.c, self.acc
        poly = {-1: t * c + t**3 / 6 * acc, 0: c + t * t / 2 * acc, 1: t * acc, 2: acc}
        return out + poly.get(n, np.zeros(3))


def _skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


class Flight:
    """A consistent (state, reference) trajectory: p = p_d + e, eta' = e, R' = R [w x]."""

    AXIS_A = np.array([0.0, 0.0, 1.0])
    AXIS_B = np.array([1.0, -0.6, 0.3]) / np.linalg.norm([1.0, -0.6, 0.3])

    def __init__(self, ref: Signal, err: Signal, eta0=(0.05, -0.1, 0.02), theta3_min=THETA3_MIN):
        self.ref, self.err, self.eta0 = ref, err, np.array(eta0)
        self.theta3_min = theta3_min  # the limit position_control is called with
        self.alpha = [(0.7, 0.8, 0.0)]  # about e3, plus a constant 0.3 rad
        self.beta = [(0.5, 1.4, 0.3)]  # about AXIS_B, plus a constant 0.2 rad

    def rotation(self, t: float) -> np.ndarray:
        alpha = 0.3 + _sines(t, 0, self.alpha)
        beta = 0.2 + _sines(t, 0, self.beta)
        Ra = Rotation.from_rotvec(alpha * self.AXIS_A).as_matrix()
        Rb = Rotation.from_rotvec(beta * self.AXIS_B).as_matrix()
        return Ra @ Rb, Rb

    def rates(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """w = alpha' Rb^T a + beta' b and its derivative."""
        _, Rb = self.rotation(t)
        a1, a2 = _sines(t, 1, self.alpha), _sines(t, 2, self.alpha)
        b1, b2 = _sines(t, 1, self.beta), _sines(t, 2, self.beta)
        c = Rb.T @ self.AXIS_A
        w = a1 * c + b1 * self.AXIS_B
        w_dot = a2 * c - a1 * b1 * np.cross(self.AXIS_B, c) + b2 * self.AXIS_B
        return w, w_dot

    def inputs(self, t: float) -> dict:
        R, _ = self.rotation(t)
        w, w_dot = self.rates(t)
        e = self.err
        return dict(
            R=tuple(R.reshape(9)),
            w=tuple(w),
            w_dot=tuple(w_dot),
            e_p=tuple(e(t)),
            e_v_ned=tuple(e(t, 1)),
            eta=tuple(self.eta0 + e(t, -1)),
            a_ned=tuple(self.ref(t, 2) + e(t, 2)),
            jerk_ned=tuple(self.ref(t, 3) + e(t, 3)),
            a_d=tuple(self.ref(t, 2)),
            jerk_d=tuple(self.ref(t, 3)),
            snap_d=tuple(self.ref(t, 4)),
        )


ERR = Signal(
    [[(0.25, 1.1, 0.3)], [(-0.2, 0.7, 1.2), (0.05, 3.0, 0.0)], [(0.15, 1.9, -0.8)]]
)  # fmt: skip
FIGURE = Signal(
    [[(0.8, 0.9, 0.1), (0.2, 2.1, 1.0)], [(0.5, 1.3, -0.4)], [(0.3, 1.7, 0.5)]], c=(0, 0, -1)
)  # fmt: skip
# A reference falling faster than (1 - 0.2) g: theta_3 is held at theta3_min, |theta| is about
# 2 m/s², and a smaller error keeps u* within the tilt limit.
DIVE = Signal([[(0.1, 1.2, 0.0)], [(0.06, 0.8, 1.0)], [(0.05, 2.0, 0.2)]], acc=(0.0, 0.0, 8.6))
ERR_DIVE = Signal([[(0.04, 1.1, 0.3)], [(-0.03, 0.7, 1.2)], [(0.05, 1.9, -0.8)]])
# Nearly free fall with a lower limit theta3_min = 0.5 m/s² (a Limits option): |theta| and the
# root s of Eq. 33 are below 1 m/s².
FREEFALL = Signal(DIVE.terms, acc=(0.0, 0.0, 9.6))
ERR_FREEFALL = Signal([[(a / 4, w, p) for a, w, p in axis] for axis in ERR_DIVE.terms])


def _gain_sets():
    g = lqr_gains(PAPER_GAINS)
    paper = [tuple(np.asarray(k, dtype=float).reshape(9)) for k in (g.K_p, g.K_v, g.K_eta)]
    # Dense matrices (any will do for the identities): index slips in the products show up.
    rng = np.random.default_rng(11)
    dense = [tuple((np.asarray(k) + rng.normal(scale=0.8, size=(3, 3))).reshape(9))
             for k in (g.K_p, g.K_v, g.K_eta)]  # fmt: skip
    return {"paper": paper, "dense": dense}


GAINS = _gain_sets()
FLIGHTS = {
    "figure": Flight(FIGURE, ERR),
    "dive": Flight(DIVE, ERR_DIVE),
    "freefall": Flight(FREEFALL, ERR_FREEFALL, theta3_min=0.5),
}


def _position(flight: Flight, gains, t: float, tilt_max: float = TILT_MAX):
    K_p, K_v, K_eta = gains
    return position_control(
        K_p, K_v, K_eta, **flight.inputs(t), mass_kg=MASS_KG, thrust_max_n=T_MAX_N,
        tilt_max_rad=tilt_max, theta3_min=flight.theta3_min,
    )  # fmt: skip


def _fd(f, t: float):
    """Central first difference and second difference of a vector function of time."""
    fp, f0, fm = (np.array(f(t + H)), np.array(f(t)), np.array(f(t - H)))
    return (fp - fm) / (2 * H), (fp - 2 * f0 + fm) / (H * H)


def test_the_flight_is_consistent():
    """The fixture itself: R' = R [w x], w_dot = dw/dt, eta' = e_p, e_v = e_p', and so on."""
    fl = Flight(FIGURE, ERR)
    for t in TIMES:
        R = fl.rotation(t)[0]
        R_dot = (fl.rotation(t + H)[0] - fl.rotation(t - H)[0]) / (2 * H)
        w, w_dot = fl.rates(t)
        np.testing.assert_allclose(R.T @ R_dot, _skew(w), atol=1e-7)
        np.testing.assert_allclose((fl.rates(t + H)[0] - fl.rates(t - H)[0]) / (2 * H), w_dot,
                                   atol=1e-7)  # fmt: skip
        for sig in (FIGURE, ERR, DIVE, ERR_DIVE, FREEFALL, ERR_FREEFALL):
            for n in range(-1, 4):
                fd = (sig(t + H, n) - sig(t - H, n)) / (2 * H)
                np.testing.assert_allclose(fd, sig(t, n + 1), atol=1e-6)
        assert np.linalg.norm(w) > 0.3  # the rotation terms matter


@pytest.mark.parametrize("gains", ["paper", "dense"])
@pytest.mark.parametrize("ref", list(FLIGHTS))
def test_u_t_and_theta_derivatives_match_differences(gains, ref):
    fl = FLIGHTS[ref]
    K = GAINS[gains]
    for t in TIMES:
        out = _position(fl, K, t)
        assert not out.tilt_saturated  # the clip's factor is held constant: tested below
        held = out.theta[2] == fl.theta3_min
        assert held == (ref != "figure")
        d1, d2 = _fd(lambda s: _position(fl, K, s).u_t, t)
        np.testing.assert_allclose(out.u_t_d, d1, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(out.u_t_dd, d2, rtol=1e-5, atol=2e-5)
        dd = (np.array(_position(fl, K, t + H).u_t_d) - _position(fl, K, t - H).u_t_d) / (2 * H)
        np.testing.assert_allclose(out.u_t_dd, dd, rtol=1e-6, atol=1e-6)
        d1, d2 = _fd(lambda s: _position(fl, K, s).theta, t)
        np.testing.assert_allclose(out.theta_d, d1, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(out.theta_dd, d2, rtol=1e-5, atol=2e-5)
        # the terms are not negligible: a wrong sign would be far outside the tolerances
        assert np.linalg.norm(out.u_t_d[:2]) > 0.02 and np.linalg.norm(out.u_t_dd[:2]) > 0.02


@pytest.mark.parametrize("gains", ["paper", "dense"])
def test_the_rotation_terms_of_u_star_rate_are_needed(gains):
    """d/dt u* = -w x u* + R^T a_fb': dropping or flipping -w x u* changes u_t' by far more than
    the tolerance above (so the test above would see it)."""
    fl = Flight(FIGURE, ERR)
    for t in TIMES:
        inp = fl.inputs(t)
        R = np.reshape(inp["R"], (3, 3))
        K_p, K_v, K_eta = (np.reshape(k, (3, 3)) for k in GAINS[gains])
        u = R.T @ -(K_p @ inp["e_p"] + K_v @ inp["e_v_ned"] + K_eta @ inp["eta"])
        assert np.linalg.norm(np.cross(inp["w"], u)[:2]) > 1e-3


@pytest.mark.parametrize("gains", ["paper", "dense"])
@pytest.mark.parametrize("ref", list(FLIGHTS))
def test_values_match_eqs_10_27_33(gains, ref):
    """u* = R^T a_fb, a_fb = -(K_p e_p + K_v R e_v + K_eta eta); u_t = (u1, u2, s), s the + root
    of Eq. 33; T = m (s - u3); theta = g e3 - p_d'' with theta_3 >= theta3_min. The dive asks for
    less than 1 N and the free fall for s < 1 m/s²: neither is a limit."""
    fl = FLIGHTS[ref]
    thrusts, roots = [], []
    for t in TIMES:
        inp = fl.inputs(t)
        out = _position(fl, GAINS[gains], t)
        R = np.reshape(inp["R"], (3, 3))
        K_p, K_v, K_eta = (np.reshape(k, (3, 3)) for k in GAINS[gains])
        u = R.T @ -(K_p @ inp["e_p"] + K_v @ inp["e_v_ned"] + K_eta @ inp["eta"])
        theta = np.array([0.0, 0.0, GRAVITY_M_S2]) - inp["a_d"]
        theta[2] = max(theta[2], fl.theta3_min)
        np.testing.assert_allclose(out.theta, theta, rtol=1e-13)
        s = math.sqrt(theta @ theta - u[0] ** 2 - u[1] ** 2)
        np.testing.assert_allclose(out.u_t, [u[0], u[1], s], rtol=1e-12, atol=1e-12)
        assert np.linalg.norm(out.u_t) == pytest.approx(np.linalg.norm(theta), rel=1e-12)
        assert out.thrust_n == pytest.approx(MASS_KG * (s - u[2]), rel=1e-12)
        assert not out.tilt_saturated and out.thrust_saturated is False
        thrusts.append(out.thrust_n)
        roots.append(s)
    if ref == "dive":
        assert min(thrusts) < 1.0
    if ref == "freefall":
        assert max(roots) < 1.0


def _offset(err: Signal, dx: float, dy: float) -> Signal:
    return Signal(err.terms, c=(dx, dy, 0.0))


def test_tilt_clip_scales_u_star_and_its_rates_with_a_held_factor():
    """Beyond tilt_max the horizontal part of u* is scaled radially to sin(tilt_max) |theta|, its
    derivatives by the same factor k held constant, and s = sqrt(|theta|² - k² |u*_h|²) is
    differentiated with k held too (position.py says so)."""
    fl = Flight(FIGURE, _offset(ERR, -0.5, 0.3))
    K = GAINS["paper"]
    tilt, free_tilt = math.radians(10.0), math.radians(89.0)
    for t in TIMES:
        out = _position(fl, K, t, tilt_max=tilt)
        free = _position(fl, K, t, tilt_max=free_tilt)
        assert out.tilt_saturated and not free.tilt_saturated
        theta = np.array(out.theta)
        h = np.array(free.u_t[:2])
        k = math.sin(tilt) * np.linalg.norm(theta) / np.linalg.norm(h)
        assert 0.1 < k < 0.9
        np.testing.assert_allclose(out.u_t[:2], k * h, rtol=1e-12)
        assert out.u_t[2] == pytest.approx(math.cos(tilt) * np.linalg.norm(theta), rel=1e-12)
        np.testing.assert_allclose(out.u_t_d[:2], k * np.array(free.u_t_d[:2]), rtol=1e-12)
        np.testing.assert_allclose(out.u_t_dd[:2], k * np.array(free.u_t_dd[:2]), rtol=1e-12)

        def s_held(s, k=k):
            f = _position(fl, K, s, tilt_max=free_tilt)
            return [math.sqrt(np.dot(f.theta, f.theta) - k * k * np.dot(f.u_t[:2], f.u_t[:2]))]

        d1, d2 = _fd(s_held, t)
        assert out.u_t_d[2] == pytest.approx(d1[0], rel=1e-6, abs=1e-6)
        assert out.u_t_dd[2] == pytest.approx(d2[0], rel=1e-5, abs=2e-5)
        np.testing.assert_allclose(out.theta_d, free.theta_d)
        np.testing.assert_allclose(out.theta_dd, free.theta_dd)


def test_thrust_clip_leaves_u_t_alone():
    """T = m (s - u3) is clipped to [0, T_max]; u_t (hence R_d) does not depend on u3."""
    K = GAINS["paper"]
    for dz, clipped in ((-6.0, 0.0), (6.0, T_MAX_N)):  # far above / below the reference
        fl = Flight(FIGURE, Signal(ERR.terms, c=(0.0, 0.0, dz)))
        for t in TIMES[:3]:
            out = _position(fl, K, t)
            assert out.thrust_saturated and out.thrust_n == clipped
            base = _position(Flight(FIGURE, ERR, eta0=fl.eta0), K, t)
            assert not base.thrust_saturated and 0.0 < base.thrust_n < T_MAX_N


def _yaw(t: float, n: int) -> float:
    terms = [(0.6, 0.9, 0.2), (0.2, 2.3, -1.0)]
    return (0.4 + 0.3 * t if n == 0 else 0.3 if n == 1 else 0.0) + _sines(t, n, terms)


@pytest.mark.parametrize("ref", ["figure", "dive"])
def test_omega_d_is_the_rate_of_R_d_along_the_flight(ref):
    """The chain position_control -> desired_attitude (Eqs. 27-36, Lemma 2) along the flight:
    R_d^T R_d' = [omega_d x] and omega_d_dot = d/dt omega_d."""
    fl = FLIGHTS[ref]
    K = GAINS["dense"]

    def chain(t):
        p = _position(fl, K, t)
        R_d, w_d, w_d_dot, _ = desired_attitude(
            p.u_t, p.u_t_d, p.u_t_dd, p.theta, p.theta_d, p.theta_dd, _yaw(t, 0), _yaw(t, 1),
            _yaw(t, 2),
        )  # fmt: skip
        return np.reshape(R_d, (3, 3)), np.array(w_d), np.array(w_d_dot)

    for t in TIMES:
        R_d, w_d, w_d_dot = chain(t)
        W = R_d.T @ (chain(t + H)[0] - chain(t - H)[0]) / (2 * H)
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], w_d, atol=1e-6)
        np.testing.assert_allclose((chain(t + H)[1] - chain(t - H)[1]) / (2 * H), w_d_dot,
                                   atol=1e-5)  # fmt: skip
        assert np.linalg.norm(w_d) > 0.1 and np.linalg.norm(w_d_dot) > 0.1


def test_frame_with_rates_for_any_h():
    """frame_with_rates on its own, with an h that is not horizontal and moves (the controller's
    two uses, e1 and d_psi, have h_3 = 0, which hides the z terms): R e3 = n, R orthonormal,
    R^T R' = [w x] and w' = dw/dt by differences."""
    a = Signal([[(0.7, 1.1, 0.2)], [(0.5, 0.8, 1.0)], [(0.3, 1.6, -0.5)]], c=(0.2, -0.3, 1.0))
    hv = Signal([[(0.4, 0.9, 0.0)], [(0.3, 1.7, 0.4)], [(0.5, 1.2, 1.1)]], c=(1.0, 0.2, 0.6))

    def frame(t):
        n, n_d, n_dd = normalize_with_rates(tuple(a(t)), tuple(a(t, 1)), tuple(a(t, 2)))
        R, w, w_dot = frame_with_rates(n, n_d, n_dd, tuple(hv(t)), tuple(hv(t, 1)),
                                       tuple(hv(t, 2)))  # fmt: skip
        return np.reshape(R, (3, 3)), np.array(w), np.array(w_dot), np.array(n)

    for t in TIMES:
        R, w, w_dot, n = frame(t)
        np.testing.assert_allclose(R @ [0, 0, 1], n, atol=1e-12)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        y = R[:, 1]
        assert abs(y @ hv(t)) < 1e-12  # y = n x h / |n x h| is perpendicular to h
        W = R.T @ (frame(t + H)[0] - frame(t - H)[0]) / (2 * H)
        np.testing.assert_allclose([W[2, 1], W[0, 2], W[1, 0]], w, atol=1e-6)
        np.testing.assert_allclose((frame(t + H)[1] - frame(t - H)[1]) / (2 * H), w_dot, atol=1e-5)
        assert np.linalg.norm(w) > 0.1
