"""The motors' thrust curve and the firmware's compensation of it (pure, no I/O).

The vehicle's loops and the offboard's targets ask each motor for a thrust as a fraction ``t``
of its maximum (the "linearised thrust" both firmwares work in). The firmware turns it into a
normalised motor command ``u`` and the true motor turns ``u`` into thrust:

* the true motor (``--motor-curve K``): relative thrust ``K u^2 + (1 - K) u`` of the
  normalised command ``u`` in [0, 1]: for PX4 the fraction between PWM_MIN and PWM_MAX (PX4's
  own model, ``THR_MDL_FAC``'s doc: "rel_thrust = factor * rel_signal^2 + (1-factor) *
  rel_signal"), for ArduCopter the fraction between MOT_SPIN_MIN and MOT_SPIN_MAX (the range
  over which ArduCopter's own curve is defined, ``thrust_to_actuator``): the motors are taken
  to give no thrust at the spin minimum and all of it at the spin maximum;
* PX4 (1.13's ``MultirotorMixer`` and 1.14+'s ``FunctionMotors::updateValues``, both with
  ``THR_MDL_FAC``, default 0): ``u`` is the inverse of the curve ``f u^2 + (1 - f) u = t``;
  1.13's actuator targets are mixed by the same mixer, so the paper's controller's thrust goes
  the same way (:class:`MotorModel`);
* ArduCopter (``AP_Motors_Thrust_Linearization::thrust_to_actuator`` and
  ``apply_thrust_curve_and_volt_scaling``, MOT_THST_EXPO default 0.65, MOT_SPIN_MIN 0.15,
  MOT_SPIN_MAX 0.95, battery scaling off): the actuator is
  ``spin_min + (spin_max - spin_min) r`` with ``r`` the inverse of ``a r^2 + (1 - a) r = t``.

With the true curve equal to the firmware's compensation (PX4: K = THR_MDL_FAC = 0; ArduCopter:
K = MOT_THST_EXPO = 0.65, the defaults) the net curve is linear: the motor gives exactly the
thrust asked for, as before this model existed. ``plant-sitl --motor-curve`` defaults to that.

Also here: ArduCopter's angle boost (``AC_AttitudeControl_Multi::get_throttle_boosted``) and its
hover-thrust learning (``AP_MotorsMulticopter::update_throttle_hover`` as
``Copter::update_throttle_hover`` calls it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

PX4 = "px4"
ARDUPILOT = "ardupilot"
PX4_THR_MDL_FAC = 0.0
"""PX4's THR_MDL_FAC default (``src/lib/mixer_module/motor_params.c``)."""
AC_THST_EXPO = 0.65
"""ArduCopter's MOT_THST_EXPO default (``AP_Motors_Thrust_Linearization.cpp``, non-heli)."""
AC_SPIN_MIN = 0.15
AC_SPIN_MAX = 0.95
"""ArduCopter's MOT_SPIN_MIN and MOT_SPIN_MAX defaults."""


def check_curve(name: str, k: float) -> float:
    """``k`` as a float when it is a thrust curve factor in [-1, 1] (the curve is then
    monotonic on [0, 1]); ValueError naming ``name`` otherwise."""
    k = float(k)
    if not (math.isfinite(k) and -1.0 <= k <= 1.0):
        raise ValueError(f"{name} must be within [-1, 1], got {k}")
    return k


def relative_thrust(u: float, k: float) -> float:
    """The true motor's thrust over its maximum at normalised command ``u`` in [0, 1]:
    ``k u^2 + (1 - k) u``."""
    return k * u * u + (1.0 - k) * u


def inverse_curve(t: float, k: float) -> float:
    """The command ``u`` in [0, 1] with ``k u^2 + (1 - k) u = t`` for ``t`` in [0, 1].

    PX4 ``src/lib/mixer_module/functions/FunctionMotors.hpp`` ``updateValues`` (for t > 0:
    ``-b/(2a) + sqrt(b^2/(4a^2) + t/a)``, a = k, b = 1 - k; linear when k is 0) and ArduPilot
    ``AP_Motors_Thrust_Linearization::apply_thrust_curve_and_volt_scaling`` (``((a - 1) +
    sqrt((1 - a)^2 + 4 a t)) / (2 a)``, the same root; lift_max 1, no battery scaling)."""
    t = min(max(t, 0.0), 1.0)
    if k == 0.0:
        return t
    root = math.sqrt(max((1.0 - k) * (1.0 - k) + 4.0 * k * t, 0.0))
    return min(max(((k - 1.0) + root) / (2.0 * k), 0.0), 1.0)


@dataclass(frozen=True)
class MotorModel:
    """The path of one motor's thrust demand (fraction of its maximum) to its true thrust.

    ``true_curve``: the motor's K (module docstring). ``flavour``: ``"px4"`` or
    ``"ardupilot"``. ``thr_mdl_fac``: PX4's THR_MDL_FAC; ``thst_expo``, ``spin_min``,
    ``spin_max``: ArduCopter's MOT_THST_EXPO, MOT_SPIN_MIN, MOT_SPIN_MAX."""

    true_curve: float
    flavour: str = PX4
    thr_mdl_fac: float = PX4_THR_MDL_FAC
    thst_expo: float = AC_THST_EXPO
    spin_min: float = AC_SPIN_MIN
    spin_max: float = AC_SPIN_MAX

    def __post_init__(self) -> None:
        if self.flavour not in (PX4, ARDUPILOT):
            raise ValueError(f"flavour must be px4 or ardupilot, not {self.flavour!r}")
        check_curve("the true motor curve", self.true_curve)
        check_curve("THR_MDL_FAC", self.thr_mdl_fac)
        check_curve("MOT_THST_EXPO", self.thst_expo)
        if not 0.0 <= self.spin_min < self.spin_max <= 1.0:
            raise ValueError(f"need 0 <= MOT_SPIN_MIN < MOT_SPIN_MAX <= 1, got "
                             f"{self.spin_min}, {self.spin_max}")  # fmt: skip

    @classmethod
    def default(cls, flavour: str, true_curve: float | None = None) -> MotorModel:
        """The firmware's defaults, with the true curve given (None: the one its default
        compensation linearises exactly: PX4 0, ArduCopter 0.65)."""
        if true_curve is None:
            true_curve = PX4_THR_MDL_FAC if flavour == PX4 else AC_THST_EXPO
        return cls(float(true_curve), flavour)

    @property
    def compensation(self) -> float:
        """The curve factor the firmware inverts (THR_MDL_FAC or MOT_THST_EXPO)."""
        return self.thr_mdl_fac if self.flavour == PX4 else self.thst_expo

    @property
    def linear(self) -> bool:
        """True when the net curve is exactly linear (the firmware inverts the true curve)."""
        return self.compensation == self.true_curve

    def command(self, demand: float) -> float:
        """The firmware's output for a thrust demand in [0, 1]: PX4 the fraction between
        PWM_MIN and PWM_MAX; ArduCopter the actuator (``thrust_to_actuator``: between
        MOT_SPIN_MIN and MOT_SPIN_MAX)."""
        u = inverse_curve(demand, self.compensation)
        if self.flavour == PX4:
            return u
        return self.spin_min + (self.spin_max - self.spin_min) * u

    def thrust_fraction(self, demand: float) -> float:
        """The true thrust, as a fraction of the motor's maximum, for a demand in [0, 1]."""
        if self.linear:
            return min(max(demand, 0.0), 1.0)
        u = self.command(demand)
        if self.flavour == ARDUPILOT:
            u = (u - self.spin_min) / (self.spin_max - self.spin_min)
        return relative_thrust(min(max(u, 0.0), 1.0), self.true_curve)


def angle_boost(thrust: float, cos_tilt: float) -> float:
    """ArduCopter's throttle with angle boost (``AC_AttitudeControl_Multi::get_throttle_boosted``):
    ``thrust * constrain(10 cos_tilt, 0, 1) / constrain(cos_tilt, 0.1, 1)``, ``cos_tilt`` the
    cosine of the body's tilt (cos roll cos pitch, the same as cos of ``_thrust_angle``). The
    mixer clips the result to [0, 1]."""
    inverted_factor = min(max(10.0 * cos_tilt, 0.0), 1.0)
    return thrust * inverted_factor / min(max(cos_tilt, 0.1), 1.0)


PX4_HOVER_RANGE = (0.1, 0.8)
"""MPC_THR_HOVER's range (``multicopter_position_control_params.c``)."""
HOVER_TC_S = 10.0
"""``AP_MOTORS_THST_HOVER_TC``: the hover-thrust learning's time constant (s)."""
HOVER_LIMITS = (0.125, 0.6875)
"""``AP_MOTORS_THST_HOVER_MIN`` and ``_MAX``: the learned hover thrust stays within."""
LEARN_MAX_CLIMB_M_S = 0.6
LEARN_MAX_TILT_RAD = math.radians(5.0)
"""``Copter::update_throttle_hover``: it learns only below 0.6 m/s vertically and 5 degrees of
roll and pitch."""


class HoverThrustLearner:
    """ArduCopter's MOT_THST_HOVER, learned in flight (MOT_HOVER_LEARN 2, its default).

    ``ArduCopter/Attitude.cpp`` ``Copter::update_throttle_hover``: armed, not landed, a throttle
    above 0, ``|vel_D| < 0.6 m/s``, roll and pitch within 5 degrees; then
    ``AP_MotorsMulticopter::update_throttle_hover``: ``hover += dt / (dt + 10 s) (throttle -
    hover)``, within [0.125, 0.6875]. ``value`` is the parameter a PARAM read gives."""

    def __init__(self, initial: float, learn: int = 2) -> None:
        self.value = float(initial)
        self.learn = int(learn)

    def update(self, throttle: float, dt_s: float, landed: bool, v_down_m_s: float,
               roll_rad: float, pitch_rad: float) -> float:  # fmt: skip
        """One step of ``dt_s`` with the throttle the motors were given; returns the value."""
        if self.learn == 0 or landed or throttle <= 0.0 or dt_s <= 0.0:
            return self.value
        if abs(v_down_m_s) >= LEARN_MAX_CLIMB_M_S:
            return self.value
        if abs(roll_rad) >= LEARN_MAX_TILT_RAD or abs(pitch_rad) >= LEARN_MAX_TILT_RAD:
            return self.value
        step = dt_s / (dt_s + HOVER_TC_S) * (throttle - self.value)
        self.value = min(max(self.value + step, HOVER_LIMITS[0]), HOVER_LIMITS[1])
        return self.value
