"""The offboard's attitude and body-rate outputs (pure): what each sends, the thrust scaling,
and that the rate law turns the vehicle towards q_d."""

from __future__ import annotations

import math

import numpy as np
import pytest

from offboard.control.attitude import quaternion_error
from offboard.outputs import K_ATT_PER_S, attitude_output, refuses_actuator_targets

LEVEL = np.array([0.0, 0.0, 0.0, 1.0])


def _about_z(angle: float) -> np.ndarray:
    return np.array([0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)])


def test_attitude_output_sends_q_d_omega_d_and_the_thrust_fraction():
    """To ArduCopter: q_d with all of omega_d as feed-forward (type_mask 0)."""
    out = attitude_output("attitude", 2.5, 10.0, _about_z(0.3), np.array([0.1, 0, 0.2]),
                          np.zeros(3), 1.0, "ardupilot")  # fmt: skip
    assert out.q_xyzw == pytest.approx(tuple(_about_z(0.3))) and out.type_mask == 0
    assert out.w_body_rad_s == pytest.approx((0.1, 0.0, 0.2)) and out.thrust == 0.25
    assert attitude_output("attitude", 12.0, 10.0, LEVEL, np.zeros(3), np.zeros(3), 1).thrust == 1
    assert attitude_output("attitude", -1.0, 10.0, LEVEL, np.zeros(3), np.zeros(3), 1).thrust == 0


def test_attitude_output_to_px4_ignores_roll_and_pitch_rates_and_sends_the_ned_yaw_rate():
    """To PX4: roll and pitch rates ignored (else PX4 also publishes them raw as a rate
    setpoint), the yaw rate field the rate about NED down (PX4's ``yaw_sp_move_rate``)."""
    tilt = 0.4  # q_d rolled: a body yaw rate is partly a rate about NED down
    q_d = np.array([math.sin(tilt / 2), 0.0, 0.0, math.cos(tilt / 2)])
    out = attitude_output("attitude", 2.5, 10.0, q_d, np.array([0.1, 0.3, 0.2]), np.zeros(3), 1.0)
    assert out.type_mask == 0b011 and out.w_body_rad_s[:2] == (0.0, 0.0)
    assert out.w_body_rad_s[2] == pytest.approx(math.sin(tilt) * 0.3 + math.cos(tilt) * 0.2)
    with pytest.raises(ValueError, match="reader must be one of px4, ardupilot"):
        attitude_output("attitude", 1.0, 10.0, LEVEL, np.zeros(3), np.zeros(3), 1.0, "inav")


@pytest.mark.parametrize("yaw_error", [0.2, -0.2])
def test_rate_output_turns_the_vehicle_towards_q_d(yaw_error):
    """The vehicle yawed by ``yaw_error`` past q_d (level): the commanded yaw rate brings it
    back, 2 K_ATT sin(error / 2) in size, with omega_d added."""
    q = _about_z(yaw_error)
    e_q, q4e = quaternion_error(tuple(LEVEL), tuple(q))
    out = attitude_output("rates", 5.0, 10.0, LEVEL, np.array([0.0, 0.0, 0.05]),
                          np.array(e_q), q4e)  # fmt: skip
    assert out.q_xyzw is None
    expected = 0.05 - 2 * K_ATT_PER_S * math.sin(yaw_error / 2)
    assert out.w_body_rad_s[2] == pytest.approx(expected)
    assert np.sign(out.w_body_rad_s[2] - 0.05) == -np.sign(yaw_error)


def test_the_long_way_round_is_not_taken():
    """q and -q are the same attitude: with q4e < 0 the law still turns the short way."""
    q = -_about_z(0.2)
    e_q, q4e = quaternion_error(tuple(LEVEL), tuple(q))
    assert q4e < 0
    out = attitude_output("rates", 5.0, 10.0, LEVEL, np.zeros(3), np.array(e_q), q4e)
    assert out.w_body_rad_s[2] < 0


def test_unknown_output_and_non_finite_rates_are_refused():
    with pytest.raises(ValueError, match="attitude, rates"):
        attitude_output("torques", 1.0, 10.0, LEVEL, np.zeros(3), np.zeros(3), 1.0)
    with pytest.raises(ValueError, match="not finite"):
        attitude_output("rates", 1.0, 10.0, LEVEL, np.array([math.nan, 0, 0]), np.zeros(3), 1.0)


@pytest.mark.parametrize(
    ("text", "refuses"),
    [
        ("Actuator target refused: PX4 >= 1.14 takes no actuator targets in OFFBOARD", True),
        ("SET_ACTUATOR_CONTROL_TARGET not supported", True),
        ("actuator control denied", True),
        ("Setpoint refused: thrust 1.2 outside [0, 1]", False),  # another setpoint
        ("Mode OFFBOARD: by 1/191", False),
        ("Actuator targets applied", False),
    ],
)
def test_a_statustext_refusing_actuator_targets_is_recognised(text, refuses):
    assert refuses_actuator_targets(text) is refuses
