"""The offboard's flight sequencer on its own: every phase change, every failure, every Ctrl-C
path, with stamps and wall times made up (no sockets, no processes, no clock)."""

from __future__ import annotations

import numpy as np
import pytest

from offboard.missions import get_mission, with_landing
from offboard.response import MotorResponseCheck
from offboard.sequencer import (
    REFUSAL_HINTS,
    ClearCommands,
    ConfigureStreams,
    Fail,
    FlightSequencer,
    Phase,
    Request,
    Say,
    Send,
    StartMission,
)
from offboard.streamcheck import StreamReport

HOVER = get_mission("hover")  # take-off at 2 s; with its landing the motors stop at 22.25 s
T_OFF_S = with_landing(HOVER).t_motors_off_s
T0_US = 7_000_000  # the vehicle's clock when the offboard's first sample comes
PERIOD_US = 10_000
STAYS = (
    "the offboard stops commanding, so it stays there (it would return to OFFBOARD only if "
    "setpoints came back)"
)
P_AIR = np.array([0.1, -0.2, -0.9])


def _known(_stamp_us: int) -> bool:
    return True


def _sample(seq: FlightSequencer, stamp_us: int, idle: bool = True, latency=_known):
    """One sample through both halves: (step, actions after the target)."""
    step = seq.on_sample(stamp_us, stamp_us * 1e-6, P_AIR)
    return step, seq.after_target(stamp_us, idle, latency)


def _streaming(**kwargs) -> FlightSequencer:
    seq = FlightSequencer(HOVER, **kwargs)
    assert seq.phase is Phase.WAIT_VEHICLE
    assert seq.on_vehicle_found() == [ConfigureStreams()]
    assert seq.phase is Phase.PRE_ARM_STREAM
    return seq


def _requested() -> tuple[FlightSequencer, int]:
    """Streamed 0.5 s: OFFBOARD and arming asked for; returns the last stamp."""
    seq = _streaming()
    stamp = T0_US
    while seq.phase is Phase.PRE_ARM_STREAM:
        _sample(seq, stamp)
        stamp += PERIOD_US
    return seq, stamp - PERIOD_US


def _flying() -> tuple[FlightSequencer, int]:
    """Armed: returns the sequencer and the stamp of the mission's t = 0."""
    seq, stamp = _requested()
    seq.on_command_answer(Request.OFFBOARD, True, "OFFBOARD mode", "MAV_RESULT_ACCEPTED")
    seq.on_command_answer(Request.ARM, True, "arming", "MAV_RESULT_ACCEPTED")
    assert seq.phase is Phase.FLYING
    return seq, stamp


def _at(t0_us: int, t_m: float) -> int:
    return t0_us + round(t_m * 1e6)


# --- pre-arm stream ---------------------------------------------------------------------------
def test_offboard_and_arming_are_asked_for_after_the_prearm_stream_in_that_order():
    seq = _streaming(prearm_stream_s=0.5)
    _, actions = _sample(seq, T0_US)
    assert actions == [] and seq.stream_since_us == T0_US
    _, actions = _sample(seq, T0_US + 490_000)
    assert actions == [] and seq.phase is Phase.PRE_ARM_STREAM
    _, actions = _sample(seq, T0_US + 500_000)  # exactly prearm_stream_s
    assert actions == [Send(Request.OFFBOARD), Send(Request.ARM)]
    assert seq.phase is Phase.REQUEST_OFFBOARD
    _, actions = _sample(seq, T0_US + 510_000)
    assert actions == []  # asked once


def test_the_prearm_stream_waits_for_every_command_to_be_answered():
    seq = _streaming()
    _sample(seq, T0_US)
    _, actions = _sample(seq, T0_US + 800_000, idle=False)
    assert actions == [] and seq.phase is Phase.PRE_ARM_STREAM
    _, actions = _sample(seq, T0_US + 810_000, idle=True)
    assert actions == [Send(Request.OFFBOARD), Send(Request.ARM)]


def test_a_ctrl_c_during_the_sample_that_would_ask_for_offboard_stops_it():
    seq = _streaming()
    _sample(seq, T0_US)
    seq.on_sample(T0_US + 500_000, 0.0, P_AIR)
    seq.request_abort()  # the signal lands between the two halves of the sample
    assert seq.after_target(T0_US + 500_000, True, _known) == []
    assert seq.phase is Phase.PRE_ARM_STREAM


def test_the_latency_is_asked_only_when_all_else_allows_offboard_and_blocks_until_known():
    asked: list[int] = []

    def latency(stamp_us: int) -> bool:
        asked.append(stamp_us)
        return stamp_us >= T0_US + 700_000

    seq = _streaming()
    _sample(seq, T0_US, latency=latency)
    _sample(seq, T0_US + 400_000, latency=latency)  # stream too short
    _sample(seq, T0_US + 600_000, idle=False, latency=latency)  # a command out
    assert asked == []
    _, actions = _sample(seq, T0_US + 650_000, latency=latency)
    assert asked == [T0_US + 650_000] and actions == []
    _, actions = _sample(seq, T0_US + 700_000, latency=latency)
    assert actions == [Send(Request.OFFBOARD), Send(Request.ARM)]


def test_nothing_is_controlled_before_arming():
    seq = _streaming()
    step, _ = _sample(seq, T0_US)
    assert step.t_mission_s is None and not step.active and step.actions == []


def test_heartbeats_before_arming_fail_nothing():
    seq, _ = _requested()
    assert seq.on_heartbeat(False, False, "POSCTL") == []
    assert seq.phase is Phase.REQUEST_OFFBOARD


# --- OFFBOARD and arming ----------------------------------------------------------------------
def test_accepted_offboard_then_arming_start_the_mission_at_the_last_sample():
    seq, stamp = _requested()
    assert seq.on_command_answer(Request.OFFBOARD, True, "OFFBOARD mode", "ACCEPTED") == []
    assert seq.phase is Phase.ARMING and seq.t0_us is None
    actions = seq.on_command_answer(Request.ARM, True, "arming", "ACCEPTED")
    t_s = stamp * 1e-6
    assert actions == [
        StartMission(t_s),
        Say(f"armed in OFFBOARD at vehicle t = {t_s:.3f} s: flying hover+land"),
    ]
    assert seq.phase is Phase.FLYING and seq.t0_us == stamp
    assert seq.mission_time_s(stamp + 1_230_000) == pytest.approx(1.23)


def test_stream_rate_answers_move_no_phase():
    seq = _streaming()
    assert seq.on_command_answer(Request.STREAM_RATE, True, "HIGHRES_IMU at 100 Hz", "OK") == []
    assert seq.phase is Phase.PRE_ARM_STREAM


@pytest.mark.parametrize("request_", list(Request))
def test_a_refused_command_fails_the_flight_with_the_vehicles_last_text(request_):
    seq, _ = _requested()
    assert seq.on_status_text("Arming denied: throttle") == [
        Say("vehicle: Arming denied: throttle")
    ]
    actions = seq.on_command_answer(request_, False, "arming", "MAV_RESULT_TEMPORARILY_REJECTED")
    before = "nothing was armed. " if request_ is Request.STREAM_RATE else ""  # before OFFBOARD
    assert actions == [
        Fail("the vehicle refused arming: MAV_RESULT_TEMPORARILY_REJECTED (not in its present "
             "state); the vehicle said: 'Arming denied: throttle'; " + before
             + REFUSAL_HINTS[request_])
    ]  # fmt: skip
    assert seq.phase is Phase.FAILED


def test_a_refusal_without_any_text_says_only_the_result():
    seq = _streaming()
    actions = seq.on_command_answer(
        Request.STREAM_RATE, False, "X at 100 Hz", "MAV_RESULT_UNSUPPORTED"
    )
    assert actions == [
        Fail("the vehicle refused X at 100 Hz: MAV_RESULT_UNSUPPORTED (it does not support the "
             "command); nothing was armed. " + REFUSAL_HINTS[Request.STREAM_RATE])
    ]  # fmt: skip


# --- flying -----------------------------------------------------------------------------------
def test_the_controller_flies_from_take_off_to_motors_off():
    seq, t0 = _flying()
    assert not seq.on_sample(_at(t0, 1.99), 0.0, P_AIR).active
    step = seq.on_sample(_at(t0, 2.0), 0.0, P_AIR)
    assert step.active and step.t_mission_s == pytest.approx(2.0)
    assert seq.on_sample(_at(t0, T_OFF_S - 0.01), 0.0, P_AIR).active
    assert not seq.on_sample(_at(t0, T_OFF_S), 0.0, P_AIR).active


def test_flying_a_disarmed_heartbeat_fails():
    seq, _ = _flying()
    assert seq.on_heartbeat(True, True, "OFFBOARD") == []
    actions = seq.on_heartbeat(False, True, "OFFBOARD")
    assert actions == [Fail("the vehicle disarmed during the flight (failsafe or another client)")]
    assert seq.phase is Phase.FAILED


def test_flying_leaving_offboard_fails_and_names_the_mode():
    seq, _ = _flying()
    mode = "POSCTL (PX4 1.14's offboard-loss fallback, COM_OBL_RC_ACT 0: it holds position)"
    actions = seq.on_heartbeat(True, False, mode)
    assert actions == [Fail(f"the vehicle left OFFBOARD during the flight for {mode}; " + STAYS)]
    assert seq.phase is Phase.FAILED


def test_motors_off_then_disarm_after_landed_wait_without_a_landed_state():
    seq, t0 = _flying()
    _, actions = _sample(seq, _at(t0, T_OFF_S - 0.01))
    assert actions == [] and seq.phase is Phase.FLYING
    _, actions = _sample(seq, _at(t0, T_OFF_S))
    assert actions == [] and seq.phase is Phase.MOTORS_OFF
    _, actions = _sample(seq, _at(t0, T_OFF_S + 0.99))
    assert actions == []
    _, actions = _sample(seq, _at(t0, T_OFF_S + 1.0))  # landed_wait_s
    assert actions == [Send(Request.DISARM)] and seq.phase is Phase.DISARMING
    _, actions = _sample(seq, _at(t0, T_OFF_S + 1.01))
    assert actions == []  # asked once


def test_motors_off_a_landed_vehicle_is_disarmed_at_once():
    seq, t0 = _flying()
    seq.on_landed_state(True)
    _sample(seq, _at(t0, T_OFF_S - 0.01))
    assert seq.phase is Phase.FLYING  # on the ground before motors off: nothing yet
    _, actions = _sample(seq, _at(t0, T_OFF_S))
    assert actions == [Send(Request.DISARM)] and seq.phase is Phase.DISARMING


def test_motors_off_still_fails_on_leaving_offboard():
    seq, t0 = _flying()
    _sample(seq, _at(t0, T_OFF_S))
    assert seq.phase is Phase.MOTORS_OFF
    assert seq.on_heartbeat(True, False, "LAND") == [
        Fail("the vehicle left OFFBOARD during the flight for LAND; " + STAYS)
    ]


def test_disarming_ends_on_a_disarmed_heartbeat_and_mode_changes_no_longer_fail():
    seq, t0 = _flying()
    seq.on_landed_state(True)
    _sample(seq, _at(t0, T_OFF_S))
    assert seq.disarm_requested
    assert seq.on_heartbeat(True, False, "LAND") == [] and seq.phase is Phase.DISARMING
    assert seq.on_heartbeat(False, False, "LAND") == [] and seq.phase is Phase.DONE
    _, actions = _sample(seq, _at(t0, T_OFF_S + 2.0))
    assert seq.disarm_requested and actions == []  # done: never asked again


# --- Ctrl-C -----------------------------------------------------------------------------------
def test_ctrl_c_before_arming_disarms_and_never_asks_for_offboard():
    seq = _streaming()
    _sample(seq, T0_US)
    seq.request_abort()
    step, actions = _sample(seq, T0_US + 600_000)
    assert step.actions == [Say("interrupted: disarming"), Send(Request.DISARM)]
    assert actions == [] and seq.phase is Phase.DISARMING
    step, _ = _sample(seq, T0_US + 610_000)
    assert step.actions == [Say("interrupted: disarming")]  # said again, asked once
    assert seq.on_heartbeat(False, False, "POSCTL") == [] and seq.phase is Phase.DONE


def test_ctrl_c_while_the_motors_run_lands_from_where_the_vehicle_is():
    seq, t0 = _flying()
    seq.request_abort()
    stamp = _at(t0, 5.0)
    step = seq.on_sample(stamp, 0.0, P_AIR)
    assert step.actions == [Say("interrupted: landing from [0.1, -0.2, -0.9] m")]
    assert step.active and seq.phase is Phase.LANDING
    assert np.allclose(seq.mission.reference(5.0).p, P_AIR)
    assert seq.mission.t_motors_off_s < T_OFF_S
    t_off = seq.mission.t_motors_off_s
    assert seq.on_sample(stamp + PERIOD_US, 0.0, P_AIR).actions == []  # once
    assert seq.on_heartbeat(False, True, "OFFBOARD")[0].reason.startswith("the vehicle disarmed")
    assert seq.mission.t_motors_off_s == t_off


def test_ctrl_c_landing_ends_in_a_disarm_at_motors_off():
    seq, t0 = _flying()
    seq.request_abort()
    seq.on_sample(_at(t0, 5.0), 0.0, P_AIR)
    t_off = seq.mission.t_motors_off_s
    step, actions = _sample(seq, _at(t0, t_off))
    assert not step.active and seq.phase is Phase.DISARMING
    assert step.actions == [Say("interrupted: disarming"), Send(Request.DISARM)]
    assert actions == []


def test_a_second_ctrl_c_while_the_motors_run_forces_the_disarm_at_every_sample():
    seq, t0 = _flying()
    seq.request_abort()
    seq.on_sample(_at(t0, 5.0), 0.0, P_AIR)
    seq.request_abort()
    forced = [Say("interrupted again: forced disarm"), ClearCommands(),
              Send(Request.FORCED_DISARM)]  # fmt: skip
    step = seq.on_sample(_at(t0, 5.01), 0.0, P_AIR)
    assert step.actions == forced and not step.active and seq.phase is Phase.DISARMING
    assert seq.on_sample(_at(t0, 5.02), 0.0, P_AIR).actions == forced
    assert seq.on_heartbeat(False, True, "OFFBOARD") == [] and seq.phase is Phase.DONE


def test_ctrl_c_before_take_off_disarms():
    seq, t0 = _flying()
    seq.request_abort()
    step = seq.on_sample(_at(t0, 1.0), 0.0, P_AIR)
    assert step.actions == [Say("interrupted: disarming"), Send(Request.DISARM)]
    assert seq.phase is Phase.DISARMING


def test_arming_acked_after_ctrl_c_starts_the_clock_but_does_not_fly():
    seq, stamp = _requested()
    seq.request_abort()
    seq.on_sample(stamp + PERIOD_US, 0.0, P_AIR)
    assert seq.phase is Phase.DISARMING
    seq.on_command_answer(Request.OFFBOARD, True, "OFFBOARD mode", "ACCEPTED")
    actions = seq.on_command_answer(Request.ARM, True, "arming", "ACCEPTED")
    assert isinstance(actions[0], StartMission) and seq.phase is Phase.DISARMING
    assert seq.t0_us == stamp + PERIOD_US
    assert not seq.on_sample(_at(seq.t0_us, 3.0), 0.0, P_AIR).active
    assert seq.on_heartbeat(True, False, "POSCTL") == []  # not flying: no failure
    assert seq.on_heartbeat(False, False, "POSCTL") == [] and seq.phase is Phase.DONE


# --- wall-clock watchdogs ---------------------------------------------------------------------
def test_samples_stopping_for_telemetry_timeout_fails_in_any_phase():
    seq = _streaming(telemetry_timeout_s=1.0)
    assert seq.on_wall_clock(100.0, 1.0) == []  # exactly the timeout: not yet
    assert seq.on_wall_clock(100.0, 1.01) == [
        Fail(
            "no telemetry from the vehicle for 1 s: stopped commanding (the vehicle's failsafe "
            "takes over)"
        )
    ]
    assert seq.phase is Phase.FAILED


def test_no_disarmed_heartbeat_within_disarm_timeout_fails():
    seq, t0 = _flying()
    assert seq.on_wall_clock(50.0, 0.0) == []  # not disarming: no timer
    seq.on_landed_state(True)
    _sample(seq, _at(t0, T_OFF_S))
    assert seq.on_wall_clock(60.0, 0.0) == []  # the timer starts here
    assert seq.on_wall_clock(65.0, 0.0) == []  # exactly disarm_timeout_s
    assert seq.on_wall_clock(65.01, 0.0) == [
        Fail("the vehicle did not report disarmed after the landing")
    ]


def test_a_disarmed_vehicle_in_time_is_done():
    seq, t0 = _flying()
    seq.on_landed_state(True)
    _sample(seq, _at(t0, T_OFF_S))
    seq.on_wall_clock(60.0, 0.0)
    seq.on_heartbeat(False, True, "OFFBOARD")
    assert seq.phase is Phase.DONE


# --- no motor response ------------------------------------------------------------------------
def test_the_motor_response_check_counts_only_thrust_above_the_weight_and_a_rise_ends_it():
    check = MotorResponseCheck(weight_n=5.0, window_s=1.5, rise_m=0.05, thrust_ratio=1.1)
    assert check.update(0.0, 0.0, 9.0) is None  # the first sample: where it armed
    t = 0.0
    for _ in range(100):  # 1 s at the weight: not pushing
        t += 0.01
        assert check.update(t, 0.0, 5.4) is None
    pushed, reason = 0.0, None
    while reason is None and pushed < 3.0:  # pushing, 1 cm up: not left the ground
        t, pushed = t + 0.01, pushed + 0.01
        reason = check.update(t, -0.01, 6.0)
    assert 1.49 < pushed < 1.52  # the window, not the second at the weight
    assert reason.startswith("no motor response: 1.5 s")
    assert check.done and check.update(t + 0.01, 0.0, 6.0) is None  # said once
    risen = MotorResponseCheck(weight_n=5.0)
    risen.update(0.0, 0.0, 9.0)
    assert risen.update(0.01, -0.06, 9.0) is None and risen.done  # it flies: never checked again
    assert risen.update(5.0, 0.0, 9.0) is None


def test_no_response_disarms_on_the_ground_and_then_fails():
    seq, t0 = _flying()
    actions = seq.on_no_response("no motor response: 1.5 s")
    assert actions == [Say("no motor response: 1.5 s; disarming"), Send(Request.DISARM)]
    assert seq.phase is Phase.DISARMING
    assert seq.on_sample(_at(t0, 3.0), 3.0, np.zeros(3)).active is False  # motors at zero
    assert seq.on_heartbeat(False, True, "OFFBOARD") == [
        Fail("no motor response: 1.5 s (disarmed on the ground)")
    ]
    assert seq.phase is Phase.FAILED
    assert _streaming().on_no_response("x") == []  # not flying: nothing


def _report(imu_hz, answers=None, alternatives=()):
    measured = {"ATTITUDE_QUATERNION": 100.0, "LOCAL_POSITION_NED": 99.0, "HIGHRES_IMU": imu_hz}
    return StreamReport(100.0, measured, answers or {}, 0.5, alternatives)


def test_offboard_waits_for_the_streams_at_the_rate_asked_and_says_what_came():
    seq = _streaming(stream_check_hz=100.0)
    stamp = T0_US
    for _ in range(100):  # 1 s of samples: no OFFBOARD without a stream report
        seq.on_sample(stamp, stamp * 1e-6, np.zeros(3))
        assert seq.after_target(stamp, True, lambda _s: True) == []
        stamp += 10_000
    assert seq.on_stream_report(_report(100.0)) == [
        Say("streams over 0.50 s of vehicle time: ATTITUDE_QUATERNION 100.0 Hz, "
            "LOCAL_POSITION_NED 99.0 Hz, HIGHRES_IMU 100.0 Hz (asked 100 Hz)")
    ]  # fmt: skip
    assert Send(Request.OFFBOARD) in seq.after_target(stamp, True, lambda _s: True)


def test_a_stream_below_the_rate_asked_fails_before_arming_naming_it():
    seq = _streaming(stream_check_hz=100.0)
    (fail,) = seq.on_stream_report(_report(50.0, {"HIGHRES_IMU": "MAV_RESULT_ACCEPTED"}))
    assert isinstance(fail, Fail) and seq.phase is Phase.FAILED
    assert "HIGHRES_IMU below the 100 Hz asked" in fail.reason
    assert "HIGHRES_IMU 50.0 Hz" in fail.reason and "HIGHRES_IMU MAV_RESULT_ACCEPTED" in fail.reason
    assert "nothing was armed" in fail.reason


def test_no_highres_imu_is_refused_with_what_the_vehicle_said_and_sends():
    seq = _streaming(stream_check_hz=100.0)
    (fail,) = seq.on_command_answer(
        Request.STREAM_RATE, False, "HIGHRES_IMU at 100 Hz", "MAV_RESULT_FAILED"
    )
    assert "refused HIGHRES_IMU at 100 Hz: MAV_RESULT_FAILED" in fail.reason
    assert "1 MB of flash" in fail.reason and "RAW_IMU" in fail.reason
    seq = _streaming(stream_check_hz=100.0)
    report = _report(None, {"HIGHRES_IMU": "MAV_RESULT_ACCEPTED"}, ("RAW_IMU",))
    assert seq.on_wall_clock(0.0, 0.5, report) == []
    (fail,) = seq.on_wall_clock(0.0, 1.5, report)
    assert fail.reason.startswith("no HIGHRES_IMU came in 1.5 s (asked at 100 Hz, the vehicle "
                                  "answered MAV_RESULT_ACCEPTED")  # fmt: skip
    assert "HIGHRES_IMU none" in fail.reason and "it sends RAW_IMU instead" in fail.reason
