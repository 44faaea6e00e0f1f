"""MAVProxy, driven at its own prompt as a user types, against plant-sitl: it fetches the
parameter list, reads and sets a parameter (the change takes effect and is reported), changes
the mode, and sends a command with NaN parameters, which is accepted."""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import pexpect
import pytest

from quadlink.mav import mavlink, mavutil
from tools.demo import plant_links, wait_for_text
from tools.netutil import START_UP_WAIT_S, free_tcp_port

WAIT_S = 60.0  # MAVProxy answers within a second here; a slow, loaded machine has room


def _start_mavproxy(master: str, tmp_path: Path) -> pexpect.spawn:
    """MAVProxy on ``master`` with the modules the tests use, its console in tmp_path."""
    return pexpect.spawn(
        sys.executable,
        ["-m", "MAVProxy.mavproxy", f"--master={master}", f"--state-basedir={tmp_path}",
         "--default-modules=param,mode,cmdlong,arm"],
        encoding="utf-8", timeout=WAIT_S, logfile=open(tmp_path / "mavproxy.out", "w"),
    )  # fmt: skip


@pytest.fixture
def mavproxy(spawn, ports, tmp_path):
    """A running plant and a MAVProxy session on its ground-station push port."""
    plant = spawn("plant_sitl", [arg for url in plant_links(ports) for arg in ("--mavlink", url)],
                  "plant")  # fmt: skip
    session = _start_mavproxy(f"udpin:127.0.0.1:{ports[3]}", tmp_path)
    try:
        yield plant, session
    finally:
        session.terminate(force=True)  # MAVProxy has no exit command unless configured
        session.logfile.close()


def _request_and_ack(tlog: Path) -> tuple[list[float], int]:
    """The parameters of MAVProxy's REQUEST_MESSAGE and the vehicle's ACK result, from the
    tlog MAVProxy writes (waiting for them to be there)."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        conn = mavutil.mavlink_connection(str(tlog))
        sent, ack = None, None
        try:
            while (m := conn.recv_match(type=["COMMAND_LONG", "COMMAND_ACK"])) is not None:
                if m.command != mavlink.MAV_CMD_REQUEST_MESSAGE:
                    continue
                if m.get_type() == "COMMAND_LONG":
                    sent = [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]
                elif sent is not None:
                    ack = m.result
        finally:
            conn.close()
        if ack is not None:
            return sent, ack
        time.sleep(0.2)
    pytest.fail("no COMMAND_ACK for MAVProxy's REQUEST_MESSAGE in its tlog")


def test_mavproxy_reads_and_sets_a_parameter_changes_mode_and_sends_nan_params(mavproxy, tmp_path):
    plant, mp = mavproxy
    mp.expect(r"Received (\d+) parameters")
    assert int(mp.match.group(1)) >= 20
    mp.sendline("param show MIS_TAKEOFF_ALT")
    mp.expect(r"MIS_TAKEOFF_ALT\s+2\.5")
    mp.sendline("param set MIS_TAKEOFF_ALT 1.8")
    mp.expect(r"param set MIS_TAKEOFF_ALT 1\.8")  # echoed: the set is sent
    mp.sendline("param show MIS_TAKEOFF_ALT")  # what MAVProxy has from the PARAM_VALUE answer
    mp.expect(r"MIS_TAKEOFF_ALT\s+(1\.[0-9]+)")
    assert float(mp.match.group(1)) == pytest.approx(1.8, abs=1e-6)  # a REAL32 on the wire
    # MAVProxy 1.8's ``mode LOITER`` hands pymavlink's PX4 mode tuple to set_mode and fails
    # before sending anything, with PX4 SITL as here; the command itself does it:
    mp.sendline("long DO_SET_MODE 1 4 3")  # custom mode, main AUTO, sub LOITER
    mp.expect(r"Got COMMAND_ACK: DO_SET_MODE: (\w+)")
    assert mp.match.group(1) == "ACCEPTED"
    assert "Mode AUTO.LOITER" in mp.before  # the vehicle's STATUSTEXT, shown before the ACK
    mp.sendline("long REQUEST_MESSAGE 148 nan nan nan nan nan nan")
    sent, ack = _request_and_ack(tmp_path / "mav.tlog")  # MAVProxy's own log of the link
    assert [math.isnan(p) for p in sent] == [False] + [True] * 6
    assert ack == mavlink.MAV_RESULT_ACCEPTED
    out = plant.out_path.read_text()
    assert "param MIS_TAKEOFF_ALT = 1.8" in out and "Mode AUTO.LOITER" in out, out


def test_mavproxy_shows_the_arducopter_plant_by_its_mode_names(spawn, tmp_path):
    """As with ArduPilot SITL: MAVProxy on the plant's TCP port asks for its streams, names its
    modes as ArduCopter's (STABILIZE at boot, GUIDED after ``mode GUIDED``, which MAVProxy
    sends by ArduCopter's number) and reads and sets its parameters as C-cast floats (MAVProxy
    sends an integer's PARAM_SET as REAL32: ArduPilot, and the plant, take it whatever the
    type field says)."""
    port = free_tcp_port()
    args = ["--autopilot", "ardupilot", "--mavlink", f"tcpin:127.0.0.1:{port}"]
    plant = spawn("plant_sitl", args, "plant")
    wait_for_text(plant.out_path, "listening on", START_UP_WAIT_S, plant)
    mp = _start_mavproxy(f"tcp:127.0.0.1:{port}", tmp_path)
    try:
        mp.expect(r"STABILIZE> Mode STABILIZE")
        mp.expect(r"Received (\d+) parameters")
        assert int(mp.match.group(1)) >= 15
        mp.sendline("param show GUID_OPTIONS")
        mp.expect(r"GUID_OPTIONS\s+0\b")
        mp.sendline("param set GUID_OPTIONS 8")
        mp.sendline("param show GUID_OPTIONS")
        mp.expect(r"GUID_OPTIONS\s+8\b")
        mp.sendline("mode GUIDED")
        mp.expect("GUIDED>")
        mp.sendline("mode LAND")
        mp.expect("LAND>")
    finally:
        mp.terminate(force=True)
        mp.logfile.close()
    out = plant.out_path.read_text()
    assert "Mode GUIDED: by 255/" in out and "param GUID_OPTIONS = 8" in out, out
