"""plant-sitl as each PX4 release (``--px4-version``), seen by a plain pymavlink client over real
UDP, against what the firmware's source says (``quadlink.px4_release``); and the offboard's
reading of it (``offboard.outputs.takes_actuator_targets``)."""

from __future__ import annotations

import subprocess

import pytest
from mavclient import recv

from offboard.outputs import choose_output, firmware_name, takes_actuator_targets
from plant_sitl import ftp
from quadlink.mav import mavutil
from tools.netutil import free_udp_ports, python_module_command, stop_process

mavlink = mavutil.mavlink
PX4 = mavlink.MAV_AUTOPILOT_PX4
ARDUPILOT = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
ACTUATOR_BIT = 1024
CAPS_1_13 = 0xECFF  # Mavlink::send_autopilot_capabilities in 1.13 and 1.14 (bit 10 included)
CAPS_1_15 = 0xE8FF  # from 1.15 on: bit 10 dropped


@pytest.fixture
def plant(tmp_path, request):
    """A plant process with ``request.param`` as its extra arguments and a client on its
    offboard-style link."""
    bind, port = free_udp_ports(2)
    out = open(tmp_path / "plant.out", "w")  # noqa: SIM115
    args = ["--mavlink", f"udpin:127.0.0.1:{bind}@127.0.0.1:{port}", *request.param]
    proc = subprocess.Popen(python_module_command("plant_sitl", args), stdout=out,
                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)  # fmt: skip
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    try:
        # a cold numba cache makes the first import slow: the heartbeat is the event waited for
        assert conn.wait_heartbeat(timeout=90) is not None, (tmp_path / "plant.out").read_text()
        yield conn
    finally:
        conn.close()
        stop_process(proc, timeout_s=3.0)
        out.close()


def _version(conn):
    request, version = mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    conn.mav.command_long_send(1, 1, request, 0, version, 0, 0, 0, 0, 0, 0)
    return recv(conn, "AUTOPILOT_VERSION", timeout_s=5.0)


@pytest.mark.parametrize(
    ("plant", "caps", "version"),
    [
        ([], CAPS_1_13, 0x010D03FF),  # the default: 1.13.3
        (["--px4-version", "1.14"], CAPS_1_13, 0x010E03FF),
        (["--px4-version", "1.15.2"], CAPS_1_15, 0x010F02FF),  # the patch asked for is said
        (["--px4-version", "1.16"], CAPS_1_15, 0x011000FF),
    ],
    indirect=["plant"],
)
def test_autopilot_version_is_the_releases(plant, caps, version):
    msg = _version(plant)
    assert (msg.capabilities, msg.flight_sw_version) == (caps, version)
    assert msg.middleware_sw_version == version and msg.board_version == 1


@pytest.mark.parametrize("plant", [["--px4-version", "1.14"]], indirect=True)
def test_px4_1_14_announces_actuator_targets_yet_the_offboard_does_not_send_them(plant):
    """1.14 still sets capability bit 10 but has no handler: the release decides."""
    msg = _version(plant)
    assert msg.capabilities & ACTUATOR_BIT
    assert takes_actuator_targets(PX4, msg)[0] is False
    assert choose_output("auto", PX4, msg)[0] == "attitude"
    with pytest.raises(ValueError, match="--output attitude"):
        choose_output("actuators", PX4, msg)


@pytest.mark.parametrize("plant", [[]], indirect=True)
def test_ftp_is_answered_as_a_vehicle_without_files(plant):
    """FTP is in the capabilities (as PX4 has it): requests get an ACK or a NAK, never
    silence, so a client falls back at once."""

    def ask(opcode: int) -> tuple[int, int, int]:
        head = ftp.HEADER.pack(7, 0, opcode, 0, 0, 0, 0, 0)
        plant.mav.file_transfer_protocol_send(0, 1, 1, list(head.ljust(ftp.PAYLOAD_BYTES, b"\0")))
        answer = bytes(recv(plant, "FILE_TRANSFER_PROTOCOL", timeout_s=5.0).payload)
        seq, _, op, size, req, *_ = ftp.HEADER.unpack_from(answer)
        assert seq == 8 and req == opcode
        return op, size, answer[ftp.HEADER.size]

    assert ask(ftp.OP_RESET_SESSIONS)[0] == ftp.OP_ACK
    assert ask(4) == (ftp.OP_NAK, 1, ftp.ERR_FILE_NOT_FOUND)  # OpenFileRO
    assert ask(5) == (ftp.OP_NAK, 1, ftp.ERR_INVALID_SESSION)  # ReadFile
    assert ask(200) == (ftp.OP_NAK, 1, ftp.ERR_UNKNOWN_COMMAND)


class _Version:
    """An AUTOPILOT_VERSION as pymavlink gives it (the two fields read)."""

    def __init__(self, capabilities: int, flight_sw_version: int) -> None:
        self.capabilities = capabilities
        self.flight_sw_version = flight_sw_version


@pytest.mark.parametrize(
    ("autopilot", "version", "takes"),
    [
        (PX4, _Version(CAPS_1_13, 0x010D0300), True),  # 1.13, a dev build past the tag
        (PX4, _Version(CAPS_1_13, 0x010E03FF), False),  # 1.14: the bit is wrong there
        (PX4, _Version(CAPS_1_15, 0x010F04FF), False),
        (PX4, _Version(CAPS_1_13 | ACTUATOR_BIT, 0x020000FF), False),  # a later major
        (PX4, _Version(ACTUATOR_BIT, 0), True),  # no release: the bit says
        (PX4, _Version(0, 0), False),
        (ARDUPILOT, _Version(ACTUATOR_BIT, 0x040507FF), False),  # never, whatever it says
        (PX4, None, None),  # no answer: cannot tell
        (ARDUPILOT, None, False),
    ],
)
def test_the_release_decides_the_bit_only_where_there_is_none(autopilot, version, takes):
    assert takes_actuator_targets(autopilot, version)[0] is takes
    chosen = choose_output("auto", autopilot, version)[0]
    assert chosen == ("actuators" if takes else "attitude")


def test_an_unknown_release_is_refused_naming_those_there_are():
    from quadlink.px4_release import release, release_of

    assert release_of(0x010E03FF) == (1, 14, 3) and release_of(0) is None
    with pytest.raises(ValueError, match=r"PX4 1\.12 is not emulated: choose one of 1\.13, 1\.14"):
        release((1, 12))
    run = subprocess.run(python_module_command("plant_sitl", ["--px4-version", "1.12"]),
                         capture_output=True, text=True, timeout=120)  # fmt: skip
    assert run.returncode == 2 and "PX4 1.12 is not emulated" in run.stderr


def test_the_firmware_found_is_said_with_its_release_and_build_type():
    assert firmware_name(PX4, _Version(CAPS_1_13, 0x010E03FF)) == "PX4 1.14.3 release"
    assert firmware_name(PX4, _Version(CAPS_1_13, 0x010E0300)) == "PX4 1.14.3 dev"
    assert firmware_name(ARDUPILOT, _Version(0, 0x040507FF)) == "ArduPilot 4.5.7 release"
    assert firmware_name(PX4, _Version(0, 0)) == "PX4, release not given"
    assert firmware_name(PX4, None) == "PX4, no AUTOPILOT_VERSION"


def test_the_release_tables_capability_bits_are_mavlinks():
    """``quadlink.px4_release`` writes the bits by value (it stays pure): they are pymavlink's."""
    from quadlink.px4_release import RELEASES

    names = ("MISSION_FLOAT", "PARAM_FLOAT", "MISSION_INT", "COMMAND_INT", "PARAM_ENCODE_BYTEWISE",
             "FTP", "SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED", "FLIGHT_TERMINATION",
             "MAVLINK2", "MISSION_FENCE", "MISSION_RALLY")  # fmt: skip
    bits = sum(getattr(mavlink, f"MAV_PROTOCOL_CAPABILITY_{n}") for n in names)
    assert RELEASES[(1, 13)].capabilities == bits | ACTUATOR_BIT
    assert RELEASES[(1, 15)].capabilities == bits
