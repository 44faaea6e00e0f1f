"""The ArduCopter flavour, in process: its commander's rules and GUIDED's setpoints, timeouts,
thrust reading and ground handling (``plant_sitl.arducopter``, ``plant_sitl.guided``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plant_sitl.arducopter import (
    ARMABLE_MODES,
    FLOWN_MODES,
    GUIDED_BEHAVIOUR,
    GUIDED_NOGPS_BEHAVIOUR,
    ArduCopterCommander,
)
from plant_sitl.autopilot import AttitudeSetpoint, BuiltinAutopilot, Setpoint
from plant_sitl.commander import (
    FORCE_DISARM_MAGIC,
    ArmingChanged,
    BuiltinCommand,
    Engaged,
    LandedState,
    ModeChanged,
)
from plant_sitl.guided import GuidedFlight, GuidedSettings, climb_rate_from_thrust
from plant_sitl.navigator import LAND, LOITER, TAKEOFF
from quadlink import arducopter as ac

T0 = 5_000_000
MASS, T_MAX = 0.5, 12.0
HOVER = MASS * 9.81 / T_MAX


def guided_armed() -> ArduCopterCommander:
    cmd = ArduCopterCommander()
    assert cmd.request_mode(ac.GUIDED, T0, "1/191").ok
    assert cmd.request_arm(T0, True, "1/191").ok
    return cmd


# --- the commander ----------------------------------------------------------------------------
def test_boots_disarmed_in_stabilize_and_reports_arducopter_numbers():
    cmd = ArduCopterCommander()
    assert (cmd.armed, cmd.mode, cmd.mode_name, cmd.custom_mode) == (False, 0, "STABILIZE", 0)
    assert cmd.mode_from_custom_mode(4) == ac.GUIDED
    assert cmd.mode_from_command(20.0, 7.0) == ac.GUIDED_NOGPS  # param3 is not used
    assert not cmd.in_offboard and not cmd.autopilot_flying


def test_guided_needs_no_setpoint_stream_and_arms():
    """Unlike PX4's OFFBOARD, GUIDED is entered and armed in with no setpoint ever sent."""
    decision = ArduCopterCommander().request_mode(ac.GUIDED, T0, "1/191")
    assert decision.ok
    assert decision.events == (ModeChanged(GUIDED_BEHAVIOUR, "by 1/191", None, "GUIDED"),)
    assert decision.events[0].text == "Mode GUIDED: by 1/191"
    cmd = guided_armed()
    assert cmd.in_offboard and cmd.offboard_flying and cmd.autopilot_flying
    assert cmd.target_received(T0) is True


@pytest.mark.parametrize("mode", sorted(FLOWN_MODES - ARMABLE_MODES))
def test_modes_that_do_not_allow_arming_refuse_it(mode):
    cmd = ArduCopterCommander()
    cmd.mission_refusal = None  # AUTO: with a mission it can fly
    assert cmd.request_mode(mode, T0, "gcs").ok
    assert cmd.request_arm(T0, True, "gcs").refusal == "Arm: Mode not armable"
    assert not cmd.armed


def test_arming_in_the_air_and_unflown_modes_are_refused():
    cmd = ArduCopterCommander()
    assert cmd.request_arm(T0, False, "gcs").refusal == "Arm: not landed"
    for mode, text in [(ac.AUTO, "Mode change to AUTO failed: init failed"),
                       (ac.ACRO, "Mode change to ACRO failed: not emulated by plant-sitl"),
                       (99, "No such mode 99")]:  # fmt: skip
        assert cmd.request_mode(mode, T0, "gcs").refusal == text  # Copter::set_mode's words
        assert cmd.mode == ac.STABILIZE


def test_disarm_in_the_air_only_forced():
    cmd = guided_armed()
    assert not cmd.request_disarm(False, "gcs").ok
    assert cmd.armed
    assert cmd.request_disarm(False, "gcs", FORCE_DISARM_MAGIC).ok
    assert not cmd.armed


def test_no_offboard_loss_failsafe():
    cmd = guided_armed()
    assert cmd.check_offboard_signal(T0 + 3600 * 10**6) == ()
    assert cmd.mode == ac.GUIDED and not cmd.failsafe_active


def test_takeoff_only_in_guided_armed_on_the_ground_and_stays_in_guided():
    cmd = ArduCopterCommander()
    assert not cmd.request_takeoff(True, 2.0).ok  # disarmed
    cmd = guided_armed()
    assert not cmd.request_takeoff(False, 2.0).ok  # already flying
    decision = cmd.request_takeoff(True, 2.0)
    assert decision.events == (Engaged(TAKEOFF, 2.0),)
    assert cmd.mode == ac.GUIDED and cmd.behaviour == TAKEOFF
    assert cmd.mode_done(LOITER) == (Engaged(LOITER, None),)  # holds, in GUIDED
    assert cmd.mode == ac.GUIDED


def test_rtl_lands_in_rtl_and_land_disarms_after_the_land_detector():
    cmd = guided_armed()
    assert cmd.request_mode(ac.RTL, T0, "gcs").ok
    assert cmd.mode_done(LAND) == (Engaged(LAND, None),)
    assert cmd.mode == ac.RTL and cmd.landed_state(False) is LandedState.LANDING
    assert cmd.check_landing(T0, True) == ()
    assert cmd.check_landing(T0 + 900_000, True) == ()
    assert cmd.check_landing(T0 + 1_000_000, True) == (ArmingChanged(False, "landed"),)


def test_auto_disarm_after_disarm_delay_on_the_ground_unless_taking_off():
    cmd = guided_armed()
    assert cmd.builtin_command(True) is None  # GUIDED flies its own way
    assert cmd.check_landing(T0, True) == ()
    assert cmd.check_landing(T0 + 9_900_000, True) == ()
    assert cmd.check_landing(T0 + 10_000_000, True) == (ArmingChanged(False, "auto disarm"),)
    cmd = guided_armed()
    cmd.request_takeoff(True, 1.0)
    cmd.check_landing(T0, True)
    assert cmd.check_landing(T0 + 60_000_000, True) == ()  # the climb has not lifted it yet
    cmd = guided_armed()
    cmd.disarm_delay_s = 0  # DISARM_DELAY 0: never
    cmd.check_landing(T0, True)
    assert cmd.check_landing(T0 + 60_000_000, True) == ()


def test_hold_modes_idle_on_the_ground_and_fly_in_the_air():
    cmd = ArduCopterCommander()
    assert cmd.request_arm(T0, True, "gcs").ok  # STABILIZE
    assert cmd.builtin_command(True) is BuiltinCommand.IDLE
    assert cmd.builtin_command(False) is BuiltinCommand.FLY
    assert cmd.request_mode(ac.LAND, T0, "gcs").ok
    assert cmd.builtin_command(True) is BuiltinCommand.FLY


# --- GUIDED's setpoints -----------------------------------------------------------------------
def guided_flight(**settings) -> GuidedFlight:
    ap = BuiltinAutopilot(MASS, np.array([2e-3, 2e-3, 4e-3]), T_MAX, np.array([0.2, 0.2, 0.02]))
    flight = GuidedFlight(ap, settings=GuidedSettings(**settings))
    flight.engage(GUIDED_BEHAVIOUR, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))
    return flight


LEVEL = np.array([0.0, 0.0, 0.0, 1.0])
AIR = np.array([0.0, 0.0, -2.0])


def fly(flight, now_us, on_ground=False, v_ned=(0.0, 0.0, 0.0), p_ned=AIR):
    return flight.fly_guided(p_ned, np.array(v_ned), LEVEL, np.zeros(3), 0.004, now_us, on_ground)


def test_climb_rate_reading_of_the_thrust_field():
    s = GuidedSettings(speed_up_m_s=2.5, speed_down_m_s=1.5)
    assert climb_rate_from_thrust(0.5, s) == 0.0
    assert climb_rate_from_thrust(1.0, s) == pytest.approx(2.5)
    assert climb_rate_from_thrust(0.75, s) == pytest.approx(1.25)
    assert climb_rate_from_thrust(0.0, s) == pytest.approx(-1.5)
    assert climb_rate_from_thrust(-3.0, s) == pytest.approx(-1.5)  # clipped as ArduCopter


def test_thrust_as_thrust_only_with_guid_options_bit_3():
    as_thrust = guided_flight(options=8)
    as_climb = guided_flight(options=0)
    sp = AttitudeSetpoint(0.3, None, (0.0, 0.0, 0.0))
    for flight in (as_thrust, as_climb):
        flight.offboard_target(sp, T0)
    thrust_n, _, _ = fly(as_thrust, T0 + 4000)
    assert thrust_n == pytest.approx(0.3 * T_MAX)
    thrust_n, _, _ = fly(as_climb, T0 + 4000)  # 0.3: descend at 0.4 * 1.5 m/s, from rest
    assert thrust_n < MASS * 9.81 and thrust_n != pytest.approx(0.3 * T_MAX)


def test_an_attitude_target_times_out_to_level_and_hold_altitude():
    flight = guided_flight(options=8, timeout_s=3.0)
    tilted = (math.sin(0.1), 0.0, 0.0, math.cos(0.1))
    flight.offboard_target(AttitudeSetpoint(0.9, tilted, (0.0, 0.0, 0.0)), T0)
    fresh, torque_fresh, _ = fly(flight, T0 + 2_900_000)
    assert fresh == pytest.approx(0.9 * T_MAX) and abs(torque_fresh[0]) > 0.0
    stale, torque_stale, _ = fly(flight, T0 + 3_100_000, v_ned=(0.0, 0.0, -1.0))
    assert stale > MASS * 9.81 * 0.5 and stale < 0.9 * T_MAX  # climbing 1 m/s: it brakes
    assert np.allclose(torque_stale, 0.0)  # level, at rest: no torque
    held, _, _ = fly(flight, T0 + 3_200_000)  # at rest: the hover thrust
    assert held == pytest.approx(MASS * 9.81, rel=1e-6)


def test_velocity_targets_time_out_and_stop_where_it_is_position_targets_do_not():
    """ArduCopter's GUID_TIMEOUT: velocity zeroed (brake, then hold where it stopped), a
    position with velocity flown on without the velocity, a position alone kept."""
    flight = guided_flight(timeout_s=3.0)
    flight.offboard_target(Setpoint(v_ned=(1.0, 0.0, 0.0), yaw_rate_rad_s=0.5), T0)
    fly(flight, T0 + 3_100_000, p_ned=np.array([4.0, 1.0, -2.0]), v_ned=(1.0, 0.0, 0.0))
    assert flight.offboard_setpoint.v_ned == (1.0, 0.0, 0.0)  # braking: not replaced yet
    fly(flight, T0 + 3_500_000, p_ned=np.array([4.3, 1.0, -2.0]), v_ned=(0.05, 0.0, 0.0))
    assert flight.offboard_setpoint == Setpoint((4.3, 1.0, -2.0))  # stopped: holds, no yaw rate
    flight.offboard_target(Setpoint((5.0, 0.0, -2.0), (1.0, 0.0, 0.0)), T0)
    fly(flight, T0 + 3_100_000)
    assert flight.offboard_setpoint == Setpoint((5.0, 0.0, -2.0))  # to the position, no ff
    target = Setpoint((1.0, 2.0, -3.0))
    flight.offboard_target(target, T0)
    fly(flight, T0 + 60_000_000)
    assert flight.offboard_setpoint == target


def test_on_the_ground_a_setpoint_that_does_not_climb_keeps_the_motors_idle():
    flight = guided_flight(options=8)
    assert fly(flight, T0, on_ground=True)[0] == 0.0  # no setpoint yet: idle
    flight.offboard_target(AttitudeSetpoint(0.0, None, (0.0, 0.0, 0.0)), T0)
    assert fly(flight, T0 + 4000, on_ground=True)[0] == 0.0
    flight.offboard_target(AttitudeSetpoint(0.6, None, (0.0, 0.0, 0.0)), T0)
    assert fly(flight, T0 + 4000, on_ground=True)[0] == pytest.approx(0.6 * T_MAX)
    climb = guided_flight(options=0)
    climb.offboard_target(AttitudeSetpoint(0.5, None, (0.0, 0.0, 0.0)), T0)  # hold: stays down
    assert fly(climb, T0 + 4000, on_ground=True)[0] == 0.0


def test_guided_nogps_takes_attitude_targets_only_and_a_new_guided_forgets_the_last():
    flight = guided_flight()
    flight.engage(GUIDED_NOGPS_BEHAVIOUR, np.zeros(3), LEVEL)
    assert not flight.takes(Setpoint((0.0, 0.0, -1.0)))
    assert flight.takes(AttitudeSetpoint(0.5))
    flight.offboard_target(AttitudeSetpoint(0.5), T0)
    flight.engage(GUIDED_BEHAVIOUR, np.zeros(3), LEVEL)
    assert flight.offboard_setpoint is None and flight.takes(Setpoint((0.0, 0.0, -1.0)))


def test_the_mode_table_is_the_one_ground_stations_use():
    """quadlink.arducopter's names are pymavlink's (MAVProxy's, QGroundControl's) for every
    number both have."""
    from quadlink.mav import mavutil

    theirs = mavutil.mode_mapping_acm
    assert {n: theirs[n] for n in ac.MODE_NAMES if n in theirs} == {
        n: name for n, name in ac.MODE_NAMES.items() if n in theirs
    }
    assert {ac.GUIDED, ac.GUIDED_NOGPS, ac.LAND, ac.LOITER, ac.RTL, ac.STABILIZE} <= set(theirs)
