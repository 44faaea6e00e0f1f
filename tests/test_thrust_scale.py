"""The offboard's in-flight thrust scale estimate (``offboard.thrust_scale``) and ArduCopter's
angle boost pre-compensation, as pure functions; the plant's motor curve, its firmware
compensation, the angle boost and the hover thrust learning (``plant_sitl.motors``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.thrust_scale import (
    SCALE_BOUNDS,
    ThrustScaleEstimator,
    boost_precompensated,
    cos_tilt_of,
)
from plant_sitl.autopilot import AttitudeSetpoint, BuiltinAutopilot
from plant_sitl.guided import GuidedFlight, GuidedSettings
from plant_sitl.motors import (
    HOVER_LIMITS,
    HoverThrustLearner,
    MotorModel,
    angle_boost,
    inverse_curve,
    relative_thrust,
)

MASS_KG, G = 0.5, 9.81


def _fly(est: ThrustScaleEstimator, true_max_n: float, thrusts, dt_s=0.01, airborne=True,
         curve=None):  # fmt: skip
    """Feed the estimator the specific force a vehicle of true maximum ``true_max_n`` (and net
    curve ``curve``, default linear) makes at each thrust."""
    for t in thrusts:
        rel = t if curve is None else curve(t)
        est.update(dt_s, t, -true_max_n * rel / MASS_KG, airborne)
    return est.thrust_max_n


@pytest.mark.parametrize("truth_over_seed", [0.7, 1.3, 1.0 / 0.7, 1.0 / 1.3])
def test_the_estimate_converges_to_the_true_scale_from_a_wrong_seed(truth_over_seed):
    seed = 12.0
    est = ThrustScaleEstimator(seed, MASS_KG)
    true_max = seed * truth_over_seed
    hover = MASS_KG * G / true_max
    rng = np.random.default_rng(0)
    thrusts = hover * (1.0 + 0.1 * np.sin(np.arange(1000) * 0.05)) + rng.normal(0, 0.002, 1000)
    assert _fly(est, true_max, thrusts) == pytest.approx(true_max, rel=1e-3)  # 10 s
    assert est.fused_s == pytest.approx(10.0)


def test_it_takes_about_its_time_constant_and_starts_at_the_seed():
    est = ThrustScaleEstimator(12.0, MASS_KG, time_constant_s=1.0)
    assert est.thrust_max_n == 12.0
    hover = MASS_KG * G / 9.0
    after_1s = _fly(est, 9.0, [hover] * 100)
    assert 9.0 < after_1s < 12.0 - 0.4 * 3.0  # more than 40 % of the way in one time constant
    assert _fly(est, 9.0, [hover] * 900) == pytest.approx(9.0, rel=2e-3)


def test_ground_idle_saturated_and_non_finite_samples_are_not_fused():
    est = ThrustScaleEstimator(12.0, MASS_KG)
    est.update(0.01, 0.3, -G, airborne=False)  # on the ground: the ground holds it
    est.update(0.01, 0.02, -3.0, airborne=True)  # idle
    est.update(0.01, 1.0, -30.0, airborne=True)  # clipped at full thrust
    est.update(0.01, 0.4, math.nan, airborne=True)
    est.update(0.0, 0.4, -5.0, airborne=True)  # no time
    assert est.thrust_max_n == 12.0 and est.fused_s == 0.0


def test_held_on_the_ground_asking_for_more_than_its_weight_it_comes_down_to_lift_off():
    """A seed 30 % too high (17.1 N for 12 N): asked for 1.3 m g the vehicle gets 0.91 m g and
    stays down; the estimate falls toward m g / T until what is asked lifts it, well within
    the 1.5 s of the take-off's no-response check, and not below the truth. Asking for less
    than the weight says nothing."""
    est = ThrustScaleEstimator(12.0 / 0.7, MASS_KG)
    assert est.update(0.01, 0.2, -G, airborne=False, grounded=True) == 12.0 / 0.7  # 0.69 m g
    held_s = 0.0
    while 12.0 * (t := 1.3 * MASS_KG * G / est.thrust_max_n) <= MASS_KG * G and held_s < 1.5:
        est.update(0.01, t, -G, airborne=False, grounded=True)  # t: what the controller sends
        held_s += 0.01
    assert held_s < 0.5 and est.fused_s == 0.0
    assert 12.0 <= est.thrust_max_n < 12.0 / 0.7


def test_the_estimate_stays_within_its_bounds():
    est = ThrustScaleEstimator(12.0, MASS_KG)
    assert _fly(est, 100.0, [0.2] * 2000) == pytest.approx(12.0 * SCALE_BOUNDS[1])
    est = ThrustScaleEstimator(12.0, MASS_KG)
    assert _fly(est, 1.0, [0.5] * 2000) == pytest.approx(12.0 * SCALE_BOUNDS[0])


def test_with_a_quadratic_net_curve_it_finds_the_secant_at_the_thrust_flown():
    """PX4 with THR_MDL_FAC 0 on motors whose thrust grows with the square of the command:
    at hover (T = sqrt(m g / T_max)) the scale that normalises hover right is m g / T."""
    est = ThrustScaleEstimator(12.0, MASS_KG)
    hover = math.sqrt(MASS_KG * G / 12.0)
    found = _fly(est, 12.0, [hover] * 1500, curve=lambda t: t * t)
    assert found == pytest.approx(MASS_KG * G / hover, rel=1e-3)


def test_angle_boost_precompensation_inverts_arducopters_boost():
    for tilt_deg in (0.0, 10.0, 30.0, 60.0, 80.0):
        c = math.cos(math.radians(tilt_deg))
        assert angle_boost(boost_precompensated(0.4, c), c) == pytest.approx(0.4)
    half = math.sin(math.radians(15.0))  # 30 degrees about x
    assert cos_tilt_of((half, 0.0, 0.0, math.cos(math.radians(15.0)))) == pytest.approx(
        math.cos(math.radians(30.0))
    )


# --- the plant's side ----------------------------------------------------------------------------
def test_arducopters_angle_boost_as_get_throttle_boosted():
    assert angle_boost(0.4, 1.0) == 0.4
    assert angle_boost(0.4, 0.5) == pytest.approx(0.8)
    assert angle_boost(0.4, 0.05) == pytest.approx(0.4 * 0.5 / 0.1)  # inverted factor, 10x cap
    assert angle_boost(0.4, -0.5) == 0.0  # upside down: no thrust


@pytest.mark.parametrize("k", [-1.0, -0.3, 0.3, 0.65, 1.0])
def test_the_firmware_inverse_is_the_curves_inverse(k):
    for t in np.linspace(0.0, 1.0, 21):
        assert relative_thrust(inverse_curve(float(t), k), k) == pytest.approx(t, abs=1e-12)


def test_matching_curves_are_exactly_linear_and_the_defaults_match():
    for flavour in ("px4", "ardupilot"):
        model = MotorModel.default(flavour)
        assert model.linear
        assert all(model.thrust_fraction(t) == t for t in (0.0, 0.123, 0.4087, 1.0))
    assert MotorModel.default("ardupilot").true_curve == 0.65
    assert MotorModel.default("px4").true_curve == 0.0


def test_px4_quadratic_motors_without_thr_mdl_fac_give_the_square():
    model = MotorModel(1.0, "px4", thr_mdl_fac=0.0)
    assert model.thrust_fraction(0.5) == pytest.approx(0.25)
    assert MotorModel(1.0, "px4", thr_mdl_fac=1.0).thrust_fraction(0.5) == pytest.approx(0.5)


def test_arducopter_actuator_spans_spin_min_to_spin_max():
    model = MotorModel(0.65, "ardupilot")
    assert model.command(0.0) == pytest.approx(0.15) and model.command(1.0) == pytest.approx(0.95)
    quad = MotorModel(1.0, "ardupilot")  # expo 0.65 against quadratic motors
    r = inverse_curve(0.4, 0.65)
    assert quad.thrust_fraction(0.4) == pytest.approx(r * r)


def test_hover_thrust_learning_as_update_throttle_hover():
    learner = HoverThrustLearner(0.3)
    for _ in range(1000):  # 10 s at 100 Hz: one time constant
        learner.update(0.5, 0.01, False, 0.0, 0.0, 0.0)
    assert learner.value == pytest.approx(0.5 - 0.2 * math.exp(-1.0), abs=2e-3)
    before = learner.value
    learner.update(0.6, 0.01, False, 0.7, 0.0, 0.0)  # climbing
    learner.update(0.6, 0.01, False, 0.0, math.radians(6.0), 0.0)  # banked
    learner.update(0.6, 0.01, True, 0.0, 0.0, 0.0)  # landed
    assert learner.value == before
    for _ in range(10000):
        learner.update(0.9, 0.01, False, 0.0, 0.0, 0.0)
    assert learner.value == HOVER_LIMITS[1]
    off = HoverThrustLearner(0.3, learn=0)
    off.update(0.5, 0.01, False, 0.0, 0.0, 0.0)
    assert off.value == 0.3


def test_guided_boosts_a_thrust_as_thrust_unless_atc_angle_boost_is_0():
    """ModeGuided::angle_control_run: set_throttle_out(thrust, true, ...); tilted 60 degrees
    the vehicle applies twice the thrust it was given."""
    inertia = np.array([2.2e-3, 2.9e-3, 5.3e-3])
    half = math.radians(30.0)
    q = np.array([math.sin(half), 0.0, 0.0, math.cos(half)])  # 60 degrees of roll
    sp = AttitudeSetpoint(0.3, tuple(q), (0.0, 0.0, 0.0))
    thrusts = {}
    for boost in (1, 0):
        loops = BuiltinAutopilot(0.5, inertia, 12.0, np.array([0.5, 0.5, 0.1]))
        flight = GuidedFlight(loops, settings=GuidedSettings(options=8, angle_boost=boost))
        flight.offboard_target(sp, now_us=0)
        thrusts[boost], _, _ = flight.fly_guided(np.zeros(3), np.zeros(3), q, np.zeros(3), 0.004,
                                                 1000, False)  # fmt: skip
    assert thrusts[0] == pytest.approx(0.3 * 12.0)
    assert thrusts[1] == pytest.approx(2.0 * 0.3 * 12.0)
