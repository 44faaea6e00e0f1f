"""The offboard's attitude and body-rate outputs (SET_ATTITUDE_TARGET, what PX4 >= 1.14 and
ArduPilot take from an offboard computer) flying the paper's scenario in lockstep against
plant-sitl as PX4 1.14 (OFFBOARD, over UDP) and as ArduCopter (GUIDED, over TCP as ArduPilot
SITL), whose own attitude and rate loops close the inner loop, each reading the message as its
firmware does (``plant_sitl.setpoints``). The output ``--output auto`` picks on each firmware
must track within 2 times what the full controller (``--output actuators``, 4.56 mm) does;
every figure is held within 5 % both ways of today's (docs/conformance.md)."""

from __future__ import annotations

import pytest

from offboard.missions import get_mission
from plant_sitl.true_vehicle import load_vehicle_model
from quadlink.mav import mavutil
from tools.demo import fly_loopback, read_csv, score_run
from tools.simulation import get_case

ACTUATORS_RMSE_M = 4.56e-3  # test_mav_loop: the paper scenario with --output actuators
TODAY_M = {
    ("px4", "attitude"): (3.33e-3, 3.33e-3),  # PX4 feeds forward only the yaw rate
    ("px4", "rates"): (6.36e-3, 6.36e-3),
    ("ardupilot", "attitude"): (5.64e-3, 7.05e-3),  # two outcomes from run to run (docs)
    ("ardupilot", "rates"): (6.44e-3, 6.44e-3),
}
"""Today's RMSE per firmware and output, the lowest and the highest seen (docs/conformance.md)."""
AUTO = {"px4": "attitude", "ardupilot": "attitude"}  # offboard.outputs.BEST_SETPOINT_OUTPUT


@pytest.mark.slow
@pytest.mark.parametrize(("autopilot", "output"), sorted(TODAY_M))
def test_paper_scenario_with_an_attitude_or_rate_output(tmp_path, autopilot, output):
    release = ["--px4-version", "1.14"] if autopilot == "px4" else []
    run = fly_loopback(tmp_path, "paper", plant_args=["--lockstep", *release],
                       offboard_args=[f"--output={output}"], timeout_s=900,
                       autopilot=autopilot)  # fmt: skip
    assert run.offboard_rc == 0 and run.plant_rc == 0, run.output()
    hover = "MOT_THST_HOVER" if autopilot == "ardupilot" else "MPC_THR_HOVER"
    assert f"thrust normalised by 12.000 N, from the vehicle's {hover} 0.4087" in run.output()
    case = get_case("nominal")
    loop = score_run(run, get_mission("paper"), case, load_vehicle_model().motor_thrust_max_n)
    rmse = loop.metrics.rmse_m
    if AUTO[autopilot] == output:
        assert rmse <= 2.0 * ACTUATORS_RMSE_M, loop.metrics  # the bound
    low, high = TODAY_M[autopilot, output]
    assert low / 1.05 <= rmse <= high * 1.05, loop.metrics  # today's, both ways
    truth = read_csv(run.truth_log)
    assert truth["armed"][-1] == 0 and abs(truth["z_m"][-1]) < 0.01  # landed and disarmed
    sent = set()
    tlog = mavutil.mavlink_connection(str(run.tlog))
    while (msg := tlog.recv_match()) is not None:
        if msg.get_srcComponent() == 191:
            sent.add(msg.get_type())
    tlog.close()
    assert "SET_ATTITUDE_TARGET" in sent and "SET_ACTUATOR_CONTROL_TARGET" not in sent


SHORT_HOVER = {"altitude_m": 0.5, "hold_s": 1.0, "t_takeoff_s": 0.3, "climb_s": 1.0}


@pytest.mark.parametrize(
    ("autopilot", "plant_args", "why"),
    [
        ("px4", ["--px4-version", "1.14"], "PX4 removed actuator targets from OFFBOARD in 1.14"),
        ("px4", ["--px4-version", "1.16"], "PX4 1.16.0: PX4 removed actuator targets"),
        ("ardupilot", [], "ArduPilot takes no actuator targets"),
    ],
)
def test_a_vehicle_that_takes_no_actuator_targets_is_refused_before_anything_spins(
    tmp_path, autopilot, plant_args, why
):
    """Against plant-sitl as PX4 1.14 (no actuator targets in OFFBOARD; its AUTOPILOT_VERSION
    says the release and lacks the capability) and as ArduCopter (which never took them and
    ignores them without a word), the default output stops before take-off with a message
    naming --output attitude; the vehicle never armed."""
    run = fly_loopback(tmp_path, "hover", SHORT_HOVER, ["--lockstep", *plant_args],
                       timeout_s=300, autopilot=autopilot)  # fmt: skip
    out = run.offboard_out.read_text()
    assert run.offboard_rc == 1, run.output()
    assert why in out and "--output attitude" in out, out
    assert "nothing was armed" in out
    assert "Armed: " not in run.plant_out.read_text()


@pytest.mark.parametrize(
    ("autopilot", "plant_args", "chosen", "why", "firmware"),
    [
        ("px4", ["--px4-version", "1.14"], "attitude", "PX4 1.14.3: PX4 removed actuator targets",
         "PX4 1.14.3 release"),
        ("px4", [], "actuators", "PX4 1.13.3 takes actuator targets in OFFBOARD",
         "PX4 1.13.3 release"),
        ("ardupilot", [], "attitude", "ArduPilot takes no actuator targets",
         "ArduPilot 4.5.7 release"),
    ],
)  # fmt: skip
def test_auto_output_picks_what_the_vehicle_takes_and_flies(
    tmp_path, autopilot, plant_args, chosen, why, firmware
):
    """At start the offboard says the firmware and release it found and the output it chose
    with the reason; then it flies it."""
    run = fly_loopback(tmp_path, "hover", SHORT_HOVER, ["--lockstep", *plant_args],
                       offboard_args=["--output=auto"], timeout_s=300,
                       autopilot=autopilot)  # fmt: skip
    out = run.offboard_out.read_text()
    assert run.offboard_rc == 0, run.output()
    assert f"firmware: {firmware}" in out and f"output {chosen}: {why}" in out, out
    truth = read_csv(run.truth_log)
    assert max(-truth["z_m"]) > 0.4 and truth["armed"][-1] == 0  # flew, landed, disarmed


def test_a_take_off_that_never_leaves_the_ground_is_given_up_and_disarmed(tmp_path):
    """The last refusal signal a vehicle can give is none at all: the motors do not answer. A
    vehicle ten times the nominal mass cannot lift off with what the controller asks; after
    1.5 s of more than 1.1 times the nominal weight asked for on the ground, the offboard
    disarms it and exits 1, naming --output attitude for the vehicle that ignores the targets."""
    run = fly_loopback(tmp_path, "hover", SHORT_HOVER, ["--lockstep", "--mass-scale", "10"],
                       timeout_s=300)  # fmt: skip
    out = run.offboard_out.read_text()
    assert run.offboard_rc == 1, run.output()
    assert "no motor response: 1.5 s" in out and "--output attitude" in out, out
    assert "(disarmed on the ground)" in out
    truth = read_csv(run.truth_log)
    assert max(-truth["z_m"]) < 0.05 and truth["armed"][-1] == 0
    assert "Disarmed: by" in run.plant_out.read_text()
