"""The vehicle's commander, in process: every arming, mode, failsafe and landing rule."""

from __future__ import annotations

import pytest

from plant_sitl.commander import (
    AUTO_LAND,
    FLOWN_MODES,
    FORCE_DISARM_MAGIC,
    POSCTL,
    ArmingChanged,
    BuiltinCommand,
    Commander,
    Decision,
    LandedState,
    ModeChanged,
    Notice,
)
from plant_sitl.navigator import takeoff_altitude
from quadlink import px4, px4_release

OFFBOARD = (px4.MAIN_OFFBOARD, 0)
LOITER = (px4.MAIN_AUTO, px4.SUB_AUTO_LOITER)
MANUAL = (px4.MAIN_MANUAL, 0)
TIMEOUT_US = 1_000_000  # the default offboard timeout, PX4's COM_OF_LOSS_T 1 s
T0 = 10_000_000  # any start time, µs


def armed_in_offboard(failsafe: str = "land", t_us: int = T0, release=None) -> Commander:
    """Armed on the ground in OFFBOARD with a target at ``t_us``."""
    cmd = Commander(failsafe=failsafe, release=release)
    assert cmd.target_received(t_us) is False  # disarmed: keeps the signal alive only
    assert cmd.request_mode(OFFBOARD, t_us, "1/191").ok
    assert cmd.request_arm(t_us, True, "1/191").ok
    assert cmd.armed and cmd.mode == OFFBOARD
    return cmd


def in_failsafe_landing() -> Commander:
    """Offboard signal lost in the air: AUTO.LAND with the failsafe active."""
    cmd = armed_in_offboard()
    cmd.check_offboard_signal(T0 + TIMEOUT_US + 1)
    assert cmd.failsafe_active and cmd.mode == AUTO_LAND
    return cmd


# --- the start -------------------------------------------------------------------------------
def test_starts_disarmed_in_posctl_without_failsafe_or_signal():
    cmd = Commander()
    assert (cmd.armed, cmd.mode, cmd.failsafe_active) == (False, POSCTL, False)
    assert cmd.mode_name == "POSCTL"
    assert not cmd.offboard_signal_ok(0)


def test_refuses_an_unknown_failsafe_and_a_non_positive_timeout():
    with pytest.raises(ValueError, match="failsafe"):
        Commander(failsafe="hover")
    with pytest.raises(ValueError, match="timeout"):
        Commander(offboard_timeout_s=0.0)


def test_event_texts_are_the_operator_messages():
    assert ArmingChanged(True, "by 1/2").text == "Armed: by 1/2"
    assert ArmingChanged(False, "landed").text == "Disarmed: landed"
    assert ModeChanged(AUTO_LAND, "offboard lost").text == "Mode AUTO.LAND: offboard lost"
    assert Decision().ok and not Decision("no").ok


# --- arming ----------------------------------------------------------------------------------
def test_arms_on_the_ground_in_posctl_and_says_by_whom():
    cmd = Commander()
    decision = cmd.request_arm(T0, True, "255/190")
    assert decision == Decision(None, (ArmingChanged(True, "by 255/190"),))
    assert cmd.armed


def test_arming_is_refused_in_the_air():
    cmd = Commander()
    decision = cmd.request_arm(T0, False, "255/190")
    assert decision == Decision("Arming denied: not on the ground")
    assert not cmd.armed


def test_arming_is_refused_in_auto_land():
    cmd = Commander()
    assert cmd.request_mode(AUTO_LAND, T0, "255/190").ok
    assert cmd.request_arm(T0, True, "255/190") == Decision("Arming denied: mode AUTO.LAND")
    assert not cmd.armed


def test_arming_in_offboard_needs_a_recent_target():
    cmd = Commander()
    cmd.target_received(T0)
    assert cmd.request_mode(OFFBOARD, T0, "1/191").ok
    late = cmd.request_arm(T0 + TIMEOUT_US + 1, True, "1/191")
    assert late == Decision("Arming denied: no offboard setpoint") and not cmd.armed
    assert cmd.request_arm(T0 + TIMEOUT_US, True, "1/191").ok and cmd.armed


def test_arming_is_refused_while_the_failsafe_is_active():
    cmd = in_failsafe_landing()
    # checked before the mode (AUTO.LAND would refuse too, with another reason)
    assert cmd.arm_refusal(T0 + TIMEOUT_US + 1, True) == "Arming denied: failsafe active"


def test_arming_when_armed_is_accepted_and_changes_nothing():
    cmd = Commander()
    cmd.request_arm(T0, True, "a")
    assert cmd.request_arm(T0, False, "b") == Decision()  # in the air, still fine: no change
    assert cmd.armed


# --- disarming -------------------------------------------------------------------------------
def test_disarms_on_the_ground():
    cmd = Commander()
    cmd.request_arm(T0, True, "a")
    assert cmd.request_disarm(True, "255/190") == Decision(
        None, (ArmingChanged(False, "by 255/190"),)
    )
    assert not cmd.armed


def test_disarming_in_the_air_needs_the_force_magic():
    cmd = Commander()
    cmd.request_arm(T0, True, "a")
    refused = Decision("Disarm denied: flying (force: param2=21196)")
    assert cmd.request_disarm(False, "b") == refused and cmd.armed
    assert cmd.request_disarm(False, "b", FORCE_DISARM_MAGIC - 1) == refused and cmd.armed
    assert FORCE_DISARM_MAGIC == 21196.0
    forced = cmd.request_disarm(False, "b", FORCE_DISARM_MAGIC)
    assert forced == Decision(None, (ArmingChanged(False, "by b"),)) and not cmd.armed


def test_disarming_when_disarmed_is_accepted_and_changes_nothing():
    cmd = Commander()
    assert cmd.request_disarm(False, "a") == Decision()


def test_disarming_ends_the_failsafe():
    cmd = in_failsafe_landing()
    assert cmd.request_disarm(False, "b", FORCE_DISARM_MAGIC).ok
    assert not cmd.failsafe_active
    assert cmd.request_mode(POSCTL, T0 + TIMEOUT_US + 2, "b").ok


# --- modes -----------------------------------------------------------------------------------
def test_only_the_flown_modes_are_accepted():
    takeoff, rtl = (px4.MAIN_AUTO, px4.SUB_AUTO_TAKEOFF), (px4.MAIN_AUTO, px4.SUB_AUTO_RTL)
    mission = (px4.MAIN_AUTO, px4.SUB_AUTO_MISSION)
    orbit = (px4.MAIN_POSCTL, px4.SUB_POSCTL_ORBIT)
    expected = {MANUAL, POSCTL, orbit, takeoff, LOITER, mission, rtl, AUTO_LAND, OFFBOARD}
    assert expected == FLOWN_MODES
    cmd = Commander()
    no_mission = "Switching to Mission is currently not available"  # without a valid mission
    assert cmd.request_mode(mission, T0, "a") == Decision(no_mission)
    for mode in ((px4.MAIN_ALTCTL, 0), (8, 0)):
        assert cmd.request_mode(mode, T0, "a") == Decision(
            f"Mode ({mode[0]},{mode[1]}) not supported"
        )
        assert cmd.mode == POSCTL
    for mode in (MANUAL, LOITER, takeoff, rtl, AUTO_LAND, POSCTL):
        decision = cmd.request_mode(mode, T0, "255/190")
        assert decision == Decision(None, (ModeChanged(mode, "by 255/190"),))
        assert cmd.mode == mode


def test_offboard_needs_a_recent_target():
    cmd = Commander()
    refused = Decision("Switching to Offboard is currently not available")
    assert cmd.request_mode(OFFBOARD, T0, "a") == refused  # never had one
    cmd.target_received(T0)
    assert cmd.request_mode(OFFBOARD, T0 + TIMEOUT_US + 1, "a") == refused  # stale
    assert cmd.request_mode(OFFBOARD, T0 + TIMEOUT_US, "a").ok and cmd.mode == OFFBOARD


def test_during_the_failsafe_only_auto_land_is_accepted():
    cmd = in_failsafe_landing()
    t = T0 + TIMEOUT_US + 2
    denied = Decision("Mode change denied: failsafe active")
    for mode in (POSCTL, LOITER, MANUAL):
        assert cmd.request_mode(mode, t, "a") == denied
    cmd.target_received(t)  # a fresh target does not end it either
    assert cmd.request_mode(OFFBOARD, t, "a") == denied
    assert cmd.mode == AUTO_LAND
    assert cmd.request_mode(AUTO_LAND, t, "a") == Decision()  # accepted, already in it


def test_asking_for_the_current_mode_is_accepted_and_changes_nothing():
    cmd = Commander()
    assert cmd.request_mode(POSCTL, T0, "a") == Decision()


# --- actuator targets ------------------------------------------------------------------------
def test_a_target_drives_the_motors_only_armed_in_offboard_without_failsafe():
    cmd = Commander()
    assert cmd.target_received(T0) is False  # disarmed
    assert cmd.request_arm(T0, True, "a").ok
    assert cmd.target_received(T0) is False  # armed in POSCTL
    assert cmd.request_mode(OFFBOARD, T0, "a").ok
    assert cmd.target_received(T0) is True
    assert cmd.request_disarm(True, "a").ok
    assert cmd.target_received(T0) is False  # disarmed in OFFBOARD
    cmd = in_failsafe_landing()
    assert cmd.target_received(T0 + TIMEOUT_US + 2) is False


def test_every_valid_target_keeps_the_offboard_signal_alive():
    cmd = Commander()
    assert not cmd.offboard_signal_ok(T0)
    cmd.target_received(T0)  # ignored (disarmed), still counts as signal
    assert cmd.last_target_us == T0
    assert cmd.offboard_signal_ok(T0 + TIMEOUT_US)
    assert not cmd.offboard_signal_ok(T0 + TIMEOUT_US + 1)
    cmd.target_received(T0 + TIMEOUT_US + 1)
    assert cmd.offboard_signal_ok(T0 + 2 * TIMEOUT_US)


# --- the offboard-loss failsafe --------------------------------------------------------------
def test_offboard_loss_lands_with_the_failsafe_active():
    cmd = armed_in_offboard()
    assert cmd.check_offboard_signal(T0 + TIMEOUT_US) == ()  # still within the timeout
    events = cmd.check_offboard_signal(T0 + TIMEOUT_US + 1)
    assert events == (
        Notice("critical", "Failsafe: no offboard target 1.00 s, land"),
        ModeChanged(AUTO_LAND, "offboard lost"),
    )
    assert (cmd.armed, cmd.mode, cmd.failsafe_active) == (True, AUTO_LAND, True)
    assert cmd.check_offboard_signal(T0 + 2 * TIMEOUT_US) == ()  # once


def test_offboard_loss_with_kill_disarms():
    cmd = armed_in_offboard(failsafe="kill")
    events = cmd.check_offboard_signal(T0 + TIMEOUT_US + 1)
    assert events == (
        Notice("critical", "Failsafe: no offboard target 1.00 s, kill"),
        ArmingChanged(False, "failsafe kill"),
    )
    assert (cmd.armed, cmd.mode, cmd.failsafe_active) == (False, OFFBOARD, False)


def test_the_timeout_is_the_configured_one():
    cmd = Commander(offboard_timeout_s=0.3, failsafe="land")
    cmd.target_received(T0)
    cmd.request_mode(OFFBOARD, T0, "a")
    cmd.request_arm(T0, True, "a")
    assert cmd.check_offboard_signal(T0 + 300_000) == ()
    events = cmd.check_offboard_signal(T0 + 300_001)
    assert events[0] == Notice("critical", "Failsafe: no offboard target 0.30 s, land")


def test_no_failsafe_disarmed_or_outside_offboard():
    cmd = Commander()
    assert cmd.check_offboard_signal(T0) == ()  # disarmed, no signal ever
    cmd.target_received(T0)
    cmd.request_mode(OFFBOARD, T0, "a")
    assert cmd.check_offboard_signal(T0 + 10 * TIMEOUT_US) == ()  # disarmed in OFFBOARD
    assert cmd.mode == OFFBOARD and not cmd.failsafe_active
    cmd = armed_in_offboard()
    cmd.request_mode(POSCTL, T0, "a")
    assert cmd.check_offboard_signal(T0 + 10 * TIMEOUT_US) == ()  # the built-in modes fly
    assert not cmd.failsafe_active and cmd.mode == POSCTL


def test_firmware_failsafe_is_the_releases_and_returns_to_offboard_with_setpoints():
    """1.13 (COM_OBL_ACT 0): AUTO.LAND; 1.14+ (COM_OBL_RC_ACT 0): POSCTL; the mode asked for
    stays OFFBOARD, so the vehicle goes back to it when a setpoint comes again."""
    lost = T0 + TIMEOUT_US + 1
    cases = [((1, 13), AUTO_LAND, "land (PX4 1.13.3 COM_OBL_ACT 0)"),
             ((1, 14), POSCTL, "position (PX4 1.14.3 COM_OBL_RC_ACT 0)")]  # fmt: skip
    for version, mode, text in cases:
        cmd = armed_in_offboard("firmware", release=px4_release.release(version))
        events = cmd.check_offboard_signal(lost)
        assert events == (Notice("critical", f"Failsafe: no offboard target 1.00 s, {text}"),
                          ModeChanged(mode, "offboard lost"))  # fmt: skip
        assert cmd.in_failsafe and not cmd.failsafe_active and cmd.armed
        assert cmd.check_offboard_signal(lost + 1) == ()
        cmd.target_received(lost + 2)
        assert cmd.check_offboard_signal(lost + 2)[-1] == ModeChanged(
            OFFBOARD, "offboard signal back"
        )
        assert cmd.offboard_flying and not cmd.in_failsafe


def test_a_mode_asked_for_in_the_fallback_ends_the_return_to_offboard():
    cmd = armed_in_offboard("firmware", release=px4_release.release((1, 15)))
    cmd.check_offboard_signal(T0 + TIMEOUT_US + 1)
    assert cmd.mode == POSCTL and cmd.request_mode(POSCTL, T0 + TIMEOUT_US + 2, "a").ok
    cmd.target_received(T0 + TIMEOUT_US + 3)
    assert cmd.check_offboard_signal(T0 + TIMEOUT_US + 3) == () and cmd.mode == POSCTL


def test_offboard_loss_parameter_values_map_to_modes_or_motors_off():
    cmd = armed_in_offboard("land", release=px4_release.release((1, 16)))
    cmd.set_offboard_loss_code(3)  # Return; a parameter set replaces the override
    assert cmd.failsafe == "firmware" and cmd.offboard_loss_action == "return"
    cmd.check_offboard_signal(T0 + TIMEOUT_US + 1)
    assert cmd.mode == (px4.MAIN_AUTO, px4.SUB_AUTO_RTL)
    cmd = armed_in_offboard("firmware", release=px4_release.release((1, 13)))
    cmd.set_offboard_loss_code(4)  # Lockdown
    assert cmd.check_offboard_signal(T0 + TIMEOUT_US + 1)[-1] == ArmingChanged(
        False, "failsafe lockdown"
    )
    with pytest.raises(ValueError, match="COM_OBL_ACT 7 is not emulated"):
        cmd.set_offboard_loss_code(7)


# --- built-in modes --------------------------------------------------------------------------
def test_the_built_in_modes_fly_only_armed_outside_offboard():
    cmd = Commander()
    assert cmd.builtin_command(False) is None and not cmd.builtin_flying  # disarmed
    cmd = armed_in_offboard()
    assert cmd.builtin_command(False) is None and not cmd.builtin_flying  # the offboard flies
    cmd.request_mode(LOITER, T0, "a")
    assert cmd.builtin_flying and cmd.builtin_command(False) is BuiltinCommand.FLY


def test_on_the_ground_the_motors_idle_except_when_landing():
    cmd = Commander()
    cmd.request_arm(T0, True, "a")
    assert cmd.builtin_command(True) is BuiltinCommand.IDLE  # armed in POSCTL on the ground
    assert cmd.builtin_command(False) is BuiltinCommand.FLY
    cmd.request_mode(AUTO_LAND, T0, "a")
    assert cmd.builtin_command(True) is BuiltinCommand.FLY  # the descent runs to the disarm


# --- land detection and the automatic disarm -------------------------------------------------
def landing() -> Commander:
    cmd = Commander()
    cmd.request_arm(T0, True, "a")
    cmd.request_mode(AUTO_LAND, T0, "a")
    return cmd


def test_landed_in_auto_land_disarms_after_half_a_second_on_the_ground():
    cmd = landing()
    assert cmd.check_landing(T0, False) == ()
    assert cmd.check_landing(T0 + 1000, True) == ()  # touchdown: the timer starts
    assert cmd.check_landing(T0 + 1000 + 499_999, True) == ()
    assert cmd.armed
    assert cmd.check_landing(T0 + 1000 + 500_000, True) == (ArmingChanged(False, "landed"),)
    assert not cmd.armed


def test_the_landed_timer_restarts_when_the_vehicle_leaves_the_ground():
    cmd = landing()
    cmd.check_landing(T0, True)
    cmd.check_landing(T0 + 400_000, False)  # bounced
    cmd.check_landing(T0 + 450_000, True)
    assert cmd.check_landing(T0 + 900_000, True) == () and cmd.armed
    assert cmd.check_landing(T0 + 950_000, True) == (ArmingChanged(False, "landed"),)


def test_the_landed_disarm_time_is_the_configured_one():
    cmd = Commander(landed_disarm_s=2.0)
    cmd.request_arm(T0, True, "a")
    cmd.request_mode(AUTO_LAND, T0, "a")
    cmd.check_landing(T0, True)
    assert cmd.check_landing(T0 + 1_999_999, True) == ()
    assert cmd.check_landing(T0 + 2_000_000, True) == (ArmingChanged(False, "landed"),)


def test_no_automatic_disarm_outside_auto_land_or_disarmed():
    cmd = Commander()
    cmd.request_arm(T0, True, "a")
    for t in (T0, T0 + 10_000_000):  # armed in POSCTL on the ground for 10 s
        assert cmd.check_landing(t, True) == ()
    assert cmd.armed
    cmd = Commander()
    cmd.request_mode(AUTO_LAND, T0, "a")
    for t in (T0, T0 + 10_000_000):
        assert cmd.check_landing(t, True) == ()


def test_the_failsafe_landing_ends_disarmed_and_out_of_failsafe():
    cmd = in_failsafe_landing()
    t = T0 + TIMEOUT_US + 1
    cmd.check_landing(t, True)
    assert cmd.check_landing(t + 500_000, True) == (ArmingChanged(False, "landed"),)
    assert not cmd.armed and not cmd.failsafe_active
    assert cmd.request_mode(POSCTL, t + 500_000, "a").ok  # and may fly again


def test_landed_state_for_extended_sys_state():
    cmd = Commander()
    assert cmd.landed_state(True) is LandedState.ON_GROUND
    assert cmd.landed_state(False) is LandedState.IN_AIR
    cmd.request_mode(AUTO_LAND, T0, "a")
    assert cmd.landed_state(False) is LandedState.LANDING
    assert cmd.landed_state(True) is LandedState.ON_GROUND


def test_mode_names_are_px4s():
    cmd = armed_in_offboard()
    assert cmd.mode_name == "OFFBOARD"
    cmd.check_offboard_signal(T0 + TIMEOUT_US + 1)
    assert cmd.mode_name == "AUTO.LAND"


# --- NAV_TAKEOFF's altitude (navigator.takeoff_altitude) -------------------------------------
def test_takeoff_altitude_as_each_release_picks_it():
    """1.13/1.14 raise a low one to here + MIS_TAKEOFF_ALT; 1.15+ fly it, not below here."""
    here = 100.0
    assert takeoff_altitude(90.0, here, 2.5, True) == (
        102.5,
        [("critical", "Using minimum takeoff altitude: 2.50 m")],
    )
    assert takeoff_altitude(102.45, here, 2.5, True) == (102.5, [])  # within 0.1 m: no word
    assert takeoff_altitude(None, here, 2.5, True) == (
        102.5,
        [("info", "Using minimum takeoff altitude: 2.50 m")],
    )
    assert takeoff_altitude(90.0, here, 2.5, False) == (
        100.0,
        [("critical", "Already higher than takeoff altitude")],
    )
    assert takeoff_altitude(101.0, here, 2.5, False) == (101.0, [])
    assert takeoff_altitude(None, here, 2.5, False) == (
        102.5,
        [("info", "Using default takeoff altitude: 2.5 m")],
    )
    with pytest.raises(ValueError, match="MIS_TAKEOFF_ALT"):
        takeoff_altitude(101.0, here, -1.0, False)
