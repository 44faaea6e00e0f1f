"""The thrust scale in flight of the output ``--output auto`` picks (attitude on both): plant-sitl
as PX4 1.14 (OFFBOARD, UDP) and as ArduCopter (GUIDED, TCP) with its hover thrust parameter 30 %
high and 30 % low, and with quadratic motors the firmware does not compensate (``--motor-curve
1``: PX4's THR_MDL_FAC 0, ArduCopter's MOT_THST_EXPO 0.65), flown in lockstep by the offboard
with its in-flight estimate (``offboard.thrust_scale``). A short paper mission (take-off, climb,
6 s of the figure-8); each must track within ``BOUND_M``, and the offboard must say what it
found. Then ArduCopter's learned MOT_THST_HOVER, read after such a
flight."""

from __future__ import annotations

import re

import mavclient
import pytest
from mavclient import recv

from offboard.missions import get_mission
from plant_sitl.true_vehicle import load_vehicle_model
from quadlink.mav import mavlink
from tools.demo import fly_loopback, read_csv, score_run
from tools.simulation import get_case

SHORT = {"t_end_s": 16.0}
"""The paper mission to 6 s into the figure-8 (its first 6 s after the start carry the step)."""
TRUE_HOVER = 0.5 * 9.81 / 12.0  # AR.Drone 2.0: 0.5 kg against 12 N (0.4087)
OUTPUT = {"px4": "attitude", "ardupilot": "attitude"}  # offboard.outputs.BEST_SETPOINT_OUTPUT
BOUND_M = 30e-3
"""Each must track within this: without the estimate the same flights stall on the ground (30 %
low: the take-off's no-response check) or leave 94 mm (30 % high, the paper mission). A bound
on the error, not a multiple of the nominal: the nominal attitude output on PX4 (2.2 mm) leaves
so little that the z error the scale's first seconds leave dominates (about 10 mm with the
hover parameter 30 % off, 23 mm with quadratic motors)."""
CASES = {
    "hover thrust 30 % high": ["--hover-thrust", f"{1.3 * TRUE_HOVER:.4f}"],
    "hover thrust 30 % low": ["--hover-thrust", f"{0.7 * TRUE_HOVER:.4f}"],
    "quadratic motors": ["--motor-curve", "1"],
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_a_wrong_thrust_scale_is_found_in_flight_and_tracked_through(tmp_path, autopilot, case):
    plant = ["--lockstep", *CASES[case]]
    if autopilot == "px4":
        plant += ["--px4-version", "1.14"]
    run = fly_loopback(tmp_path, "paper", SHORT, plant_args=plant,
                       offboard_args=[f"--output={OUTPUT[autopilot]}"], timeout_s=600,
                       autopilot=autopilot)  # fmt: skip
    assert run.offboard_rc == 0 and run.plant_rc == 0, run.output()
    out = run.offboard_out.read_text()
    found = re.search(r"thrust scale estimated in flight: ([\d.]+) N at full thrust \((\w+) "
                      r"said ([\d.]+) N: (\d+) % off", out)  # fmt: skip
    assert found is not None, out
    param = "MOT_THST_HOVER" if autopilot == "ardupilot" else "MPC_THR_HOVER"
    assert found[2] == param
    if "hover thrust" in case:  # the scale is 12 N; the parameter said 12 / 1.3 or 12 / 0.7
        assert float(found[1]) == pytest.approx(12.0, abs=0.3) and int(found[4]) in (29, 30, 31)
    case_ = get_case("nominal")
    loop = score_run(run, get_mission("paper", **SHORT), case_,
                     load_vehicle_model().motor_thrust_max_n)  # fmt: skip
    assert loop.metrics.rmse_m <= BOUND_M, loop.metrics
    truth = read_csv(run.truth_log)
    assert truth["armed"][-1] == 0 and abs(truth["z_m"][-1]) < 0.01  # landed and disarmed


def test_arducopter_learns_mot_thst_hover_in_flight_and_a_param_read_gives_it(tmp_path):
    """update_throttle_hover: from a MOT_THST_HOVER of 0.30 (the truth is 0.41), a GUIDED
    take-off and a hold, level and still, move it toward the truth with its 10 s time
    constant; a PARAM read gives the value learned. The thrust-curve and boost parameters are
    there with ArduCopter's defaults."""
    from quadlink import arducopter as ac

    with mavclient.ardupilot_plant(tmp_path / "plant.out", ["--speed", "4", "--hover-thrust",
                                                          "0.3"]) as conn:  # fmt: skip

        def param(name: str) -> float:
            conn.mav.param_request_read_send(1, 1, name.encode(), -1)
            return recv(conn, "PARAM_VALUE", 30.0, lambda m: m.param_id == name).param_value

        def command(cmd, *params) -> int:
            return mavclient.command(conn, cmd, *params)

        assert param("MOT_THST_HOVER") == pytest.approx(0.3)
        assert param("MOT_THST_EXPO") == pytest.approx(0.65)
        assert param("ATC_ANGLE_BOOST") == 1 and param("MOT_HOVER_LEARN") == 2
        assert param("SIM_MOTOR_CURVE") == pytest.approx(0.65)  # ArduCopter's default: linear
        conn.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_POSITION, 10, 1)
        flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert command(mavlink.MAV_CMD_DO_SET_MODE, flag, ac.GUIDED) == 0
        assert command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0
        assert command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0) == 0
        recv(conn, "LOCAL_POSITION_NED", 60.0, lambda m: m.z < -0.95)
        t0 = recv(conn, "LOCAL_POSITION_NED").time_boot_ms
        recv(conn, "LOCAL_POSITION_NED", 60.0, lambda m: m.time_boot_ms > t0 + 6000)
        learned = param("MOT_THST_HOVER")
        assert 0.32 < learned < TRUE_HOVER, learned  # on its way: ~0.3 + 0.11 (1 - e^-0.6)
        t1 = recv(conn, "LOCAL_POSITION_NED").time_boot_ms
        recv(conn, "LOCAL_POSITION_NED", 60.0, lambda m: m.time_boot_ms > t1 + 1000)
        assert param("MOT_THST_HOVER") > learned  # still learning, a vehicle second later
