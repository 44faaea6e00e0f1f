"""The offboard's command client with the vehicle's real COMMAND_ACKs: frames encoded and parsed
by pymavlink (``quadlink.mav``), the client's sends recorded, wall times made up; no socket."""

from __future__ import annotations

import pytest

from offboard.commands import (
    MAV_COMMANDS,
    STREAM_IDS,
    CommandClient,
    describe_mode,
    is_offboard_mode,
    mav_commands,
    mode_name,
    stream_rate_commands,
)
from offboard.sequencer import FlightError, Request
from quadlink import arducopter, px4
from quadlink.mav import mavlink

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = mavlink.MAV_CMD_DO_SET_MODE


class _Vehicle:
    """Encodes COMMAND_ACKs as the vehicle (1/1) sends them and parses them back."""

    def __init__(self) -> None:
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.rx = mavlink.MAVLink(None)

    def ack(self, command: int, result: int):
        frame = self.mav.command_ack_encode(command, result, 0, 0, 1, 191).pack(self.mav)
        msgs = self.rx.parse_buffer(bytes(frame))
        assert len(msgs) == 1 and msgs[0].get_type() == "COMMAND_ACK"
        return msgs[0]


@pytest.fixture
def vehicle() -> _Vehicle:
    return _Vehicle()


def _client(timeout_s: float = 1.0, retries: int = 2):
    sent: list[tuple[int, tuple[float, ...], int]] = []
    client = CommandClient(lambda c, p, n: sent.append((c, p, n)), timeout_s, retries)
    return client, sent


def test_nothing_leaves_before_service_then_one_command_at_a_time(vehicle):
    client, sent = _client()
    assert client.idle
    client.submit(SET_MODE, (1, 6, 0), "OFFBOARD mode", Request.OFFBOARD)
    client.submit(ARM, (1.0,), "arming", Request.ARM)
    assert sent == [] and not client.idle
    client.service(10.0)
    assert sent == [(SET_MODE, (1, 6, 0), 0)]
    client.service(10.5)
    assert len(sent) == 1  # arming waits for the answer to OFFBOARD
    answer = client.on_ack(vehicle.ack(SET_MODE, mavlink.MAV_RESULT_ACCEPTED))
    assert answer.accepted and answer.request.tag is Request.OFFBOARD
    assert answer.request.what == "OFFBOARD mode" and answer.result_name == "MAV_RESULT_ACCEPTED"
    assert not client.idle
    client.service(10.6)
    assert sent[-1] == (ARM, (1.0,), 0)
    assert client.on_ack(vehicle.ack(ARM, mavlink.MAV_RESULT_ACCEPTED)).request.tag is Request.ARM
    assert client.idle


def test_unanswered_commands_are_sent_again_after_the_timeout_then_fail():
    client, sent = _client(timeout_s=1.0, retries=2)
    client.submit(ARM, (1.0,), "arming")
    client.service(0.0)
    client.service(0.99)
    assert [n for *_, n in sent] == [0]
    client.service(1.0)  # exactly timeout_s
    client.service(2.0)
    assert [n for *_, n in sent] == [0, 1, 2]  # confirmation counts the tries
    client.service(2.99)
    with pytest.raises(FlightError, match=r"no COMMAND_ACK for arming after 3 tries"):
        client.service(3.0)
    assert len(sent) == 3


def test_in_progress_is_not_an_answer_and_the_timer_runs_on(vehicle):
    client, sent = _client(timeout_s=1.0)
    client.submit(ARM, (1.0,), "arming")
    client.service(0.0)
    assert client.on_ack(vehicle.ack(ARM, mavlink.MAV_RESULT_IN_PROGRESS)) is None
    assert client.pending is not None
    client.service(1.0)
    assert [n for *_, n in sent] == [0, 1]
    assert client.on_ack(vehicle.ack(ARM, mavlink.MAV_RESULT_ACCEPTED)).accepted


def test_acks_for_another_command_or_none_in_flight_are_ignored(vehicle):
    client, _ = _client()
    assert client.on_ack(vehicle.ack(ARM, mavlink.MAV_RESULT_ACCEPTED)) is None  # nothing out
    client.submit(ARM, (1.0,), "arming")
    client.service(0.0)
    assert client.on_ack(vehicle.ack(SET_MODE, mavlink.MAV_RESULT_ACCEPTED)) is None
    assert client.pending is not None and client.pending.command == ARM


@pytest.mark.parametrize(
    "result",
    [mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED,
     mavlink.MAV_RESULT_UNSUPPORTED, mavlink.MAV_RESULT_FAILED],
)  # fmt: skip
def test_a_refusal_is_a_final_answer_with_its_name(vehicle, result):
    client, _ = _client()
    client.submit(ARM, (1.0,), "arming", Request.ARM)
    client.service(0.0)
    answer = client.on_ack(vehicle.ack(ARM, result))
    assert not answer.accepted and answer.result == result
    assert answer.result_name == mavlink.enums["MAV_RESULT"][result].name
    assert client.idle


def test_a_result_pymavlink_does_not_know_is_named_by_number(vehicle):
    client, _ = _client()
    client.submit(ARM, (1.0,), "arming")
    client.service(0.0)
    answer = client.on_ack(vehicle.ack(ARM, 200))
    assert not answer.accepted and answer.result_name == "MAV_RESULT 200"


def test_clear_drops_the_queue_and_the_command_in_flight(vehicle):
    client, sent = _client()
    client.submit(ARM, (1.0,), "arming")
    client.submit(ARM, (0.0,), "disarming")
    client.service(0.0)
    client.clear()
    assert client.idle
    assert client.on_ack(vehicle.ack(ARM, mavlink.MAV_RESULT_ACCEPTED)) is None  # late answer
    client.submit(ARM, (0.0, 21196.0), "forced disarm")
    client.service(0.1)  # a new command leaves at once, whatever the old one's timer said
    assert sent[-1] == (ARM, (0.0, 21196.0), 0)


def test_the_sequencers_requests_as_command_longs():
    assert MAV_COMMANDS[Request.OFFBOARD] == (
        SET_MODE,
        (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, px4.MAIN_OFFBOARD, 0),
    )
    assert MAV_COMMANDS[Request.ARM] == (ARM, (1.0,))
    assert MAV_COMMANDS[Request.DISARM] == (ARM, (0.0,))
    assert MAV_COMMANDS[Request.FORCED_DISARM] == (ARM, (0.0, 21196.0))
    assert set(MAV_COMMANDS) == set(Request) - {Request.STREAM_RATE}


def test_stream_rates_set_every_stream_to_the_control_rate():
    commands = stream_rate_commands(100.0)
    flown, state = commands[: len(STREAM_IDS)], commands[len(STREAM_IDS) :]
    assert [c[1][0] for c in flown] == list(STREAM_IDS)
    assert all(c[0] == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL for c in commands)
    assert all(c[1][1] == 10_000 for c in flown)  # µs
    assert commands[2][2] == "HIGHRES_IMU at 100 Hz"
    assert stream_rate_commands(250.0)[0][1][1] == 4_000
    # the landed state at 1 Hz whatever the control rate (ArduPilot sends it only on request)
    assert state == [
        (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1e6),
         "EXTENDED_SYS_STATE at 1 Hz")
    ]  # fmt: skip


def test_arducopter_modes_stand_in_for_px4s():
    px4_table = mav_commands(mavlink.MAV_AUTOPILOT_PX4)
    ac_table = mav_commands(mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA)
    custom = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert px4_table[Request.OFFBOARD] == (
        SET_MODE,
        (custom, px4.MAIN_OFFBOARD, 0),
        "OFFBOARD mode",
    )
    assert ac_table[Request.OFFBOARD] == (SET_MODE, (custom, arducopter.GUIDED), "GUIDED mode")
    assert ac_table[Request.HOLD] == (SET_MODE, (custom, arducopter.LOITER), "LOITER mode")
    assert ac_table[Request.LAND] == (SET_MODE, (custom, arducopter.LAND), "LAND mode")
    for request in (Request.ARM, Request.DISARM, Request.FORCED_DISARM):
        assert ac_table[request] == px4_table[request]  # arming is the same command
    ardupilot, px4_ap = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_AUTOPILOT_PX4
    assert is_offboard_mode(ardupilot, arducopter.GUIDED)
    assert is_offboard_mode(ardupilot, arducopter.GUIDED_NOGPS)
    assert not is_offboard_mode(ardupilot, arducopter.LOITER)
    assert not is_offboard_mode(ardupilot, px4.custom_mode(px4.MAIN_OFFBOARD))
    assert is_offboard_mode(px4_ap, px4.custom_mode(px4.MAIN_OFFBOARD))
    assert not is_offboard_mode(px4_ap, arducopter.GUIDED)
    assert mode_name(ardupilot, 20) == "GUIDED_NOGPS" and mode_name(ardupilot, 99) == "MODE(99)"
    assert mode_name(px4_ap, px4.custom_mode(px4.MAIN_AUTO, px4.SUB_AUTO_LAND)) == "AUTO.LAND"


def test_modes_are_described_with_what_the_vehicle_does_and_each_releases_fallback():
    pos, land = px4.custom_mode(px4.MAIN_POSCTL), px4.custom_mode(px4.MAIN_AUTO, px4.SUB_AUTO_LAND)
    PX4 = mavlink.MAV_AUTOPILOT_PX4
    assert describe_mode(PX4, pos, (1, 14, 3)) == (
        "POSCTL (PX4 1.14's offboard-loss fallback, COM_OBL_RC_ACT 0: it holds position)"
    )
    assert describe_mode(PX4, land, (1, 13, 3)) == (
        "AUTO.LAND (PX4 1.13's offboard-loss fallback, COM_OBL_ACT 0: it lands and disarms)"
    )
    assert describe_mode(PX4, pos, (1, 13, 3)) == "POSCTL (it holds position)"
    assert describe_mode(PX4, pos) == "POSCTL (it holds position)"  # release unknown
    assert describe_mode(PX4, px4.custom_mode(px4.MAIN_MANUAL)) == "MANUAL"
    ardu = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert describe_mode(ardu, arducopter.LAND) == "LAND (it lands and disarms)"
