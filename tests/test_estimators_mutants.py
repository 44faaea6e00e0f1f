"""Tests that close holes mutation testing showed in ``estimators/ekf.py`` (README "Mutation
testing"): the EKF step by step against an independent numpy version of the equations its
docstrings give (prediction with sub-steps and the motor lag, process noise, innovation gate,
Joseph update, re-anchoring, resets, the specific-force filter, the outputs), and the small
functions and validations one by one."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy.stats import chi2

from estimators.actuators import Mixer, MixerGeometry, MotorLag
from estimators.ekf import (
    MAX_PREDICT_S,
    EkfEstimator,
    EkfTuning,
    _nis3,
    angular_acceleration_model,
)

J_TILTED = np.array(
    [[0.0027, 0.0001, -0.00005], [0.0001, 0.0029, 0.00002], [-0.00005, 0.00002, 0.0053]]
)
MASS = 0.5
RATE_HZ = 100.0
TUNING = EkfTuning(0.007, 0.04)
TAU_M = 0.01
MIXER = MixerGeometry(0.08, 0.016, 2.0)
G = 9.81


def skew(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def rot(q):
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])  # fmt: skip


# --- small functions ---------------------------------------------------------------------------


def test_eq4_model_is_J_inverse_of_tau_minus_w_cross_J_w():
    rng = np.random.default_rng(2)
    J_inv = np.linalg.inv(J_TILTED)
    for _ in range(10):
        w, tau = rng.normal(scale=3.0, size=3), rng.normal(scale=0.02, size=3)
        expected = J_inv @ (tau - np.cross(w, J_TILTED @ w))
        got = angular_acceleration_model(w, tau, J_TILTED, J_inv)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_nis3_is_the_normalised_innovation_squared():
    rng = np.random.default_rng(3)
    for _ in range(20):
        A = rng.normal(size=(3, 3))
        S = A @ A.T + 0.1 * np.eye(3)  # symmetric positive definite, dense
        y = rng.normal(size=3)
        assert _nis3(tuple(y), S.tolist()) == pytest.approx(y @ np.linalg.solve(S, y), rel=1e-10)


def test_tuning_intensities_and_gate():
    t = EkfTuning(0.01, 0.05, model_error_rad_s2=0.7, model_error_time_s=3.0,
                  inertia_error=0.2, inertia_error_time_s=8.0, force_error_m_s2=0.3,
                  force_error_time_s=4.0, gate_false_alarm=1e-4)  # fmt: skip
    assert t.q_d == pytest.approx(2 * 0.7**2 / 3.0, rel=1e-14)
    assert t.q_k == pytest.approx(2 * 0.2**2 / 8.0, rel=1e-14)
    assert t.q_b == pytest.approx(2 * 0.3**2 / 4.0, rel=1e-14)
    assert t.gate_nis == pytest.approx(chi2.isf(1e-4, 3), rel=1e-14)
    d = EkfTuning(0.007, 0.04)  # the documented defaults
    assert (d.model_error_rad_s2, d.model_error_time_s, d.inertia_error,
            d.inertia_error_time_s, d.force_error_m_s2, d.force_error_time_s,
            d.gate_false_alarm, d.reset_after_samples, d.reanchor_after_s) == (
        0.5, 2.0, 0.3, 10.0, 0.2, 5.0, 1e-6, 2, 0.05)  # fmt: skip


POSITIVE = ["gyro_noise_rad_s", "accel_noise_m_s2", "model_error_rad_s2", "model_error_time_s",
            "inertia_error", "inertia_error_time_s", "force_error_m_s2", "force_error_time_s",
            "reanchor_after_s"]  # fmt: skip


@pytest.mark.parametrize("name", POSITIVE)
@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf])
def test_tuning_refuses_non_positive_or_non_finite(name, bad):
    kw = {"gyro_noise_rad_s": 0.007, "accel_noise_m_s2": 0.04, name: bad}
    with pytest.raises(ValueError, match=f"EkfTuning.{name} must be finite and > 0"):
        EkfTuning(**kw)


def test_tuning_refuses_bad_counts_and_probabilities():
    for bad in (0, -1, 1.5, "2"):
        with pytest.raises(ValueError, match="reset_after_samples must be an integer >= 1"):
            EkfTuning(0.007, 0.04, reset_after_samples=bad)
    assert EkfTuning(0.007, 0.04, reset_after_samples=1).reset_after_samples == 1
    for bad in (0.0, 1.0, -0.1, 1.1):
        with pytest.raises(ValueError, match="gate_false_alarm must be in"):
            EkfTuning(0.007, 0.04, gate_false_alarm=bad)
    assert EkfTuning(0.007, 0.04, gate_false_alarm=0.5).gate_false_alarm == 0.5


def test_inertia_and_mass_are_checked():
    with pytest.raises(ValueError, match="finite 3x3"):
        EkfEstimator(np.full((3, 3), np.nan), MASS, RATE_HZ, TUNING)
    skewed = J_TILTED.copy()
    skewed[0, 1] += 1e-3
    spd = r"^J must be symmetric positive definite: pass the nominal vehicle's J$"
    with pytest.raises(ValueError, match=spd):
        EkfEstimator(skewed, MASS, RATE_HZ, TUNING)
    with pytest.raises(ValueError, match=spd):
        EkfEstimator(np.diag([0.003, 0.0, 0.005]), MASS, RATE_HZ, TUNING)
    for bad in (0.0, -0.5, math.nan, math.inf):
        with pytest.raises(ValueError, match="mass_kg must be finite and > 0"):
            EkfEstimator(J_TILTED, bad, RATE_HZ, TUNING)
    EkfEstimator(J_TILTED.tolist(), MASS, RATE_HZ, TUNING)  # any array-like


# --- the filter, step by step, against numpy ----------------------------------------------------


class ReferenceEkf:
    """The EKF of ekf.py's docstrings written out in numpy (mixer and lag from actuators.py)."""

    def __init__(self, J, tuning, mixer, tau_m=TAU_M, rate_hz=RATE_HZ):
        self.J, self.J_inv, self.t, self.rate_hz = J, np.linalg.inv(J), tuning, rate_hz
        self.mixer, self.lag = Mixer(mixer), MotorLag(tau_m)
        self.r, self.ra = tuning.gyro_noise_rad_s**2, tuning.accel_noise_m_s2**2
        self.x, self.P = np.zeros(9), np.eye(9)
        self.b, self.Pb = np.zeros(3), 0.0
        self.u_act = np.zeros(4)
        self.gyro_ok = self.accel_ok = self.fault = False
        self.gyro_gated = self.accel_gated = 0
        self.t_last = None
        self.q, self.v = np.array([0.0, 0, 0, 1]), np.zeros(3)
        self.counts = dict(samples=0, rejected_gyro=0, rejected_accel=0, gaps=0,
                           out_of_order=0, resets=0, bad_attitude=0)  # fmt: skip
        self.out = (np.zeros(3), np.zeros(3), np.zeros(3))

    def eq4(self, w, tau):
        return self.J_inv @ (tau - np.cross(w, self.J @ w))

    def f_z(self):
        return -self.u_act[0] / MASS

    def init_gyro(self, gyro):
        t = self.t
        self.x = np.r_[gyro, np.zeros(6)]
        self.P = np.diag([self.r] * 3 + [t.model_error_rad_s2**2] * 3 + [t.inertia_error**2] * 3)
        self.gyro_ok, self.gyro_gated = True, 0

    def init_accel(self, accel):
        self.b = accel - [0.0, 0.0, self.f_z()]
        self.Pb, self.accel_ok, self.accel_gated = self.ra, True, 0

    def predict(self, dt, u_cmd):
        n = max(1, math.ceil(dt * self.rate_hz - 1e-9))
        h = dt / n
        q, I3, Z3 = self.t.q_d, np.eye(3), np.zeros((3, 3))
        Q = np.block([
            [q * h**3 / 3 * I3, q * h**2 / 2 * I3, Z3],
            [q * h**2 / 2 * I3, q * h * I3, Z3],
            [Z3, Z3, self.t.q_k * h * I3],
        ])  # fmt: skip
        for _ in range(n):
            u_mean, self.u_act = self.lag.step(self.u_act, u_cmd, h)
            w, d, k = self.x[:3], self.x[3:6], self.x[6:]
            a = self.eq4(w, u_mean[1:])
            A = self.J_inv @ (skew(self.J @ w) - skew(w) @ self.J)  # d(Eq. 4)/dw
            F = np.eye(9)
            F[:3, :3] += h * np.diag(1 + k) @ A
            F[:3, 3:6] = h * I3
            F[:3, 6:] = h * np.diag(a)
            self.x = self.x.copy()
            self.x[:3] = w + h * ((1 + k) * a + d)
            self.P = F @ self.P @ F.T + Q

    def update_gyro(self, gyro):
        H = np.hstack([np.eye(3), np.zeros((3, 6))])
        S = H @ self.P @ H.T + self.r * np.eye(3)
        y = gyro - self.x[:3]
        if y @ np.linalg.solve(S, y) > self.t.gate_nis:
            self.counts["rejected_gyro"] += 1
            self.gyro_gated += 1
            if self.gyro_gated >= self.t.reset_after_samples:
                self.counts["resets"] += 1
                self.init_gyro(gyro)
            return
        self.gyro_gated = 0
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ y
        IKH = np.eye(9) - K @ H
        self.P = IKH @ self.P @ IKH.T + self.r * K @ K.T

    def filter_accel(self, dt, accel):
        self.Pb += self.t.q_b * dt
        if accel is None:
            self.counts["rejected_accel"] += 1
            return
        y = accel - [0.0, 0.0, self.f_z()] - self.b
        S = self.Pb + self.ra
        if y @ y / S > self.t.gate_nis:
            self.counts["rejected_accel"] += 1
            self.accel_gated += 1
            if self.accel_gated >= self.t.reset_after_samples:
                self.counts["resets"] += 1
                self.init_accel(accel)
            return
        self.accel_gated = 0
        K = self.Pb / S
        self.b = self.b + K * y
        self.Pb = (1 - K) * self.Pb

    def update(self, t, gyro, accel, q, v, tau, thrust):
        """One sample; a step whose results are not all finite (estimate or covariance) is a
        fault: one reset counted, both filters restart from the next good sample, a non-finite
        motor state is zeroed, and the previous estimate is returned."""
        last = self.out
        with np.errstate(all="ignore"):
            out = self._step(t, gyro, accel, q, v, tau, thrust)
        self.fault = not (all(np.all(np.isfinite(a)) for a in out) and np.all(np.isfinite(self.P)))
        if self.fault:
            self.counts["resets"] += 1
            self.gyro_ok = self.accel_ok = False
            if not np.all(np.isfinite(self.u_act)):
                self.u_act = np.zeros(4)
            self.out = last
        return self.out

    def _step(self, t, gyro, accel, q, v, tau, thrust):
        ok = lambda a, lim: a if np.all(np.isfinite(a)) and np.max(np.abs(a)) <= lim else None  # noqa: E731
        gyro, accel = ok(np.asarray(gyro), math.radians(4000)), ok(np.asarray(accel), 32 * 9.80665)
        if self.t_last is not None and t <= self.t_last:
            self.counts["out_of_order"] += 1
            return self.out
        dt = 0.0 if self.t_last is None else t - self.t_last
        if dt > 1.5 / self.rate_hz:
            self.counts["gaps"] += 1
        self.t_last = t
        self.counts["samples"] += 1
        u_cmd = self.mixer.applied(np.r_[thrust, tau])
        if self.gyro_ok:
            self.predict(min(dt, MAX_PREDICT_S), u_cmd)
            if dt > self.t.reanchor_after_s and gyro is not None:
                self.x = np.r_[gyro, self.x[3:]]
                self.P[:3, :], self.P[:, :3] = 0.0, 0.0
                self.P[:3, :3] = self.r * np.eye(3)
                self.gyro_gated = 0
            elif gyro is None:
                self.counts["rejected_gyro"] += 1
            else:
                self.update_gyro(gyro)
        else:
            self.u_act = self.lag.step(self.u_act, u_cmd, dt)[1]
            if gyro is not None:
                self.init_gyro(gyro)
            else:
                self.counts["rejected_gyro"] += 1
        if self.accel_ok:
            self.filter_accel(dt, accel)
        elif accel is not None:
            self.init_accel(accel)
        else:
            self.counts["rejected_accel"] += 1
        if np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.any(q):
            self.q, self.v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        else:
            self.counts["bad_attitude"] += 1
        w, d, k = self.x[:3], self.x[3:6], self.x[6:]
        w_dot = (1 + k) * self.eq4(w, self.u_act[1:]) + d
        f = self.b + np.array([0.0, 0.0, self.f_z()])
        v_dot = f - np.cross(w, self.v) + rot(self.q).T @ [0.0, 0.0, G]
        self.out = (w.copy(), w_dot, v_dot)
        return self.out


def _compare(est, ref, sample, k):
    e = est.update(*sample)
    w, w_dot, v_dot = ref.update(*sample)
    if not ref.fault:  # after a fault the filter's state is not used again: it restarts
        np.testing.assert_allclose(est.state, ref.x, rtol=1e-9, atol=1e-12, err_msg=f"x, {k}")
        np.testing.assert_allclose(est.covariance, ref.P, rtol=1e-9, atol=1e-15,
                                   err_msg=f"P, {k}")  # fmt: skip
    np.testing.assert_allclose(e.w_body, w, rtol=1e-9, atol=1e-12, err_msg=f"w, {k}")
    np.testing.assert_allclose(e.w_dot_body, w_dot, rtol=1e-9, atol=1e-9, err_msg=f"{k}")
    np.testing.assert_allclose(e.v_dot_body, v_dot, rtol=1e-9, atol=1e-9, err_msg=f"{k}")
    c = est.counters
    assert {name: getattr(c, name) for name in ref.counts} == ref.counts, k
    return e


def _samples():
    """Regular samples with a moving command (clipped by the motor limits at times), then every
    irregularity the filter handles: a 2.5-period step (sub-steps), a spike, two spikes in a row
    (reset), an accelerometer spike and two in a row, NaN gyro and NaN accelerometer samples, a
    repeated stamp, a bad attitude, a gap that re-anchors followed by a spike, one longer than
    MAX_PREDICT_S, three readings in a row beyond any IMU's range (refused, never gated)."""
    t = 0.0
    events = {
        20: "long_step", 30: "spike", 40: "spike", 41: "spike", 50: "accel_spike",
        60: "accel_spike", 61: "accel_spike", 70: "nan_gyro", 75: "nan_accel", 80: "repeat",
        85: "bad_q", 90: "gap", 91: "spike", 100: "huge_gap", 105: "gap_nan_gyro",
        110: "beyond", 111: "beyond", 112: "beyond",
    }  # fmt: skip
    for k in range(120):
        ev = events.get(k)
        dt = {"long_step": 0.025, "gap": 0.08, "huge_gap": 5.0, "gap_nan_gyro": 0.07}.get(ev, 0.01)
        t = t + (dt if k else 0.0) + 1e-4 * math.sin(3.0 * k)
        if ev == "repeat":
            t -= 0.02
        w = np.array([math.sin(1.3 * t), 0.5 * math.cos(2.1 * t), 0.2 * math.sin(0.7 * t)])
        gyro = w + 0.004 * np.array([math.sin(91.0 * k), math.cos(53.0 * k), math.sin(37.0 * k)])
        accel = np.array([0.1 * math.sin(t), -0.05, -9.0 - math.cos(3.0 * t)])
        if ev == "spike":
            gyro = gyro + 3.0
        if ev in ("nan_gyro", "gap_nan_gyro"):
            gyro = np.array([math.nan, 0.0, 0.0])
        if ev == "accel_spike":
            accel = accel + np.array([0.0, 4.0, 0.0])
        if ev == "nan_accel":
            accel = np.array([0.0, math.inf, 0.0])
        if ev == "beyond":
            gyro, accel = np.array([0.0, 100.0, 0.0]), np.array([400.0, 0.0, 0.0])
        q = np.array([0.1 * math.sin(t), 0.05, 0.02 * math.cos(t), 1.0])
        if ev == "bad_q":
            q = np.zeros(4)
        v_body = np.array([1.0 + math.sin(t), -0.5, 0.2 * t])
        torque = np.array([0.01 * math.sin(4 * t), 0.008 * math.cos(3 * t), 0.001 + 0.002 * t])
        thrust = 5.0 + 4.0 * math.sin(0.5 * t)
        yield t, gyro, accel, q, v_body, torque, thrust
        if ev == "repeat":
            t += 0.02


@pytest.mark.parametrize("mixer", [MIXER, None], ids=["mixer", "no_mixer"])
def test_ekf_step_by_step_equals_the_equations(mixer):
    est = EkfEstimator(J_TILTED, MASS, RATE_HZ, TUNING, TAU_M, mixer)
    ref = ReferenceEkf(J_TILTED, TUNING, mixer)
    for k, sample in enumerate(_samples()):
        e = _compare(est, ref, sample, k)
        assert e.t_s == sample[0] or ref.counts["out_of_order"]
    # every branch was taken
    n = ref.counts
    assert n["resets"] >= 4 and n["rejected_gyro"] >= 5 and n["rejected_accel"] >= 6
    assert n["out_of_order"] == 1 and n["bad_attitude"] == 1 and n["gaps"] >= 4


def test_first_samples_without_gyro_or_accelerometer():
    """Until a good gyro (accelerometer) sample arrives the filter has nothing to start from:
    the sample is counted as rejected and the lagged command still advances."""
    est = EkfEstimator(J_TILTED, MASS, RATE_HZ, TUNING, TAU_M, MIXER)
    ref = ReferenceEkf(J_TILTED, TUNING, MIXER)
    q, v, tau = np.array([0.0, 0, 0, 1]), np.zeros(3), np.array([0.01, 0.0, -0.001])
    nan3 = np.array([math.nan, 0.0, 0.0])
    cases = [(nan3, nan3), (nan3, nan3), (nan3, [0, 0, -9.0]), ([0.1, 0, 0], nan3),
             ([0.1, 0, 0], [0, 0, -9.5])]  # fmt: skip
    for k, (gyro, accel) in enumerate(cases):
        sample = (0.01 * k, np.asarray(gyro, float), np.asarray(accel, float), q, v, tau, 3.0 + k)
        _compare(est, ref, sample, k)
    c = est.counters
    assert c.rejected_gyro == 3 and c.rejected_accel >= 3


def _fault_samples():
    """Spinning at 10 rad/s with a torque command, then: a body velocity whose product with w
    overflows (only v_dot is not finite), an absurd torque (the covariance overflows), and
    +-1.7e308 N·m in a row (the lagged torque itself overflows)."""
    q = np.array([0.02, -0.01, 0.03, 1.0])
    for k in range(40):
        t = 0.01 * k
        gyro = np.array([10.0 + 0.1 * math.sin(5 * t), 0.5, -0.3 + 0.2 * t])
        v_body = np.array([1e308 if k == 10 else 1.0, 1e308 if k == 10 else -0.5, 0.3])
        torque = np.array([0.004 * math.cos(3 * t), -0.003, 0.001])
        if k == 15:
            torque = np.array([1e300, 1e300, -1e300])
        if k in (20, 21):
            torque = np.array([1.7e308 * (-1) ** k, 0.0, 0.0])
        yield t, gyro, np.array([0.1, -0.1, -9.6]), q, v_body, torque, 4.9


@pytest.mark.parametrize("mixer", [MIXER, None], ids=["mixer", "no_mixer"])
def test_faults_return_the_last_estimate_count_one_reset_and_recover(mixer):
    """No warning, no exception, no NaN: a sample whose results are not finite returns the
    previous estimate (the same object), counts one reset, and the filter restarts from the next
    sample (update()'s docstring); a non-finite motor state is zeroed (k = 21 without a mixer),
    a finite one kept."""
    est = EkfEstimator(J_TILTED, MASS, RATE_HZ, TUNING, TAU_M, mixer)
    ref = ReferenceEkf(J_TILTED, TUNING, mixer)
    prev, faults = None, []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for k, sample in enumerate(_fault_samples()):
            resets = est.counters.resets
            e = _compare(est, ref, sample, k)
            assert (e is prev) == ref.fault, k
            if ref.fault:
                faults.append(k)
                assert est.counters.resets == resets + 1
            prev = e
    # the mixer clips the absurd torques; without it the lagged torque stays absurd for a while
    assert faults == ([10, 15, 17, 19, 20, 21] if mixer is None else [10])
    assert abs(e.w_body[0] - 10.0) < 0.1 and np.all(np.isfinite(e.w_dot_body))


def test_a_step_of_exactly_reanchor_after_s_is_filtered_not_reanchored():
    """ "A step longer than reanchor_after_s" re-anchors (EkfTuning): one of exactly that long
    is an ordinary (sub-stepped) prediction and update."""
    tuning = EkfTuning(0.007, 0.04, reanchor_after_s=0.05)
    est = EkfEstimator(J_TILTED, MASS, RATE_HZ, tuning, TAU_M, MIXER)
    ref = ReferenceEkf(J_TILTED, tuning, MIXER)
    q, v, tau = np.array([0.0, 0, 0, 1]), np.zeros(3), np.array([0.01, 0.0, -0.001])
    for k, t in enumerate((0.0, 0.05, 0.125)):  # steps of 0.05 and 0.075 s
        _compare(est, ref, (t, [0.2, -0.1, 0.05 * k], [0.0, 0.0, -9.7], q, v, tau, 5.0), k)
        if k == 1:
            assert est.covariance[0, 3] != 0.0  # filtered: the w-d correlation is kept
    assert est.covariance[0, 3] == 0.0  # re-anchored
    assert est.counters.gaps == 2


def test_defaults_no_lag_no_mixer_and_the_state_before_any_sample():
    est = EkfEstimator(J_TILTED, MASS, RATE_HZ, TUNING)
    np.testing.assert_array_equal(est.state, np.zeros(9))
    assert est.covariance.shape == (9, 9)
    ref = ReferenceEkf(J_TILTED, TUNING, None, tau_m=0.0)
    q, v = np.array([0.0, 0, 0, 1]), np.array([0.5, 0.0, -0.1])
    for k in range(6):
        tau = np.array([0.01 * k, -0.005, 0.002])  # a step each sample: a lag would show
        sample = (0.01 * k, [0.2, -0.1 + 0.01 * k, 0.05], [0.0, 0.1, -9.7], q, v, tau, 3.0 + k)
        _compare(est, ref, sample, k)


def test_a_slow_imu_with_one_second_steps():
    """At 1 Hz a regular step is h = 1 s: the process noise and F are set for it as for any h."""
    est = EkfEstimator(J_TILTED, MASS, 1.0, TUNING, TAU_M, MIXER)
    ref = ReferenceEkf(J_TILTED, TUNING, MIXER, rate_hz=1.0)
    q, v, tau = np.array([0.0, 0, 0, 1]), np.zeros(3), np.array([0.001, 0.0, -0.0005])
    tuning_gap = TUNING.reanchor_after_s
    assert tuning_gap < 1.0  # every step re-anchors; Q and F still shape d and k
    for k in range(4):
        _compare(est, ref, (float(k), [0.2, -0.1, 0.05], [0.0, 0.0, -9.7], q, v, tau, 5.0), k)
    assert est.covariance[3, 3] > TUNING.model_error_rad_s2**2  # grew by q_d h per step
