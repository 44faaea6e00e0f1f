"""``offboard --controller``: every baseline flies a figure-8 over MAVLink (lockstep, real
processes on free loopback ports), as it flies the paper's in process."""

from __future__ import annotations

import subprocess
import sys

import pytest

from offboard.missions import get_mission
from plant_sitl.true_vehicle import load_vehicle_model
from tools.demo import fly_loopback, score_run
from tools.simulation import get_case

# Half a lap after a quick climb (17 s of flight, not the paper's 35 s): 5.7 s scored after the
# transient, enough to tell a tracking controller from a broken wire.
SHORT_FIGURE8 = {"t_takeoff_s": 0.5, "t_figure8_s": 6.0, "laps": 0.5, "extra_s": 0.5}


@pytest.mark.slow
@pytest.mark.parametrize(
    ("controller", "output"),
    [("se3", "actuators"), ("indi", "actuators"), ("px4", "actuators"), ("px4", "rates"),
     ("se3", "attitude")],
)  # fmt: skip
def test_each_baseline_flies_a_figure8_over_mavlink(tmp_path, controller, output):
    run = fly_loopback(tmp_path, "figure8", SHORT_FIGURE8, plant_args=["--lockstep"],
                       timeout_s=600,
                       offboard_args=["--controller", controller, "--output", output])  # fmt: skip
    assert run.offboard_rc == 0, run.output()
    assert run.plant_rc == 0, run.output()
    loop = score_run(run, get_mission("figure8", **SHORT_FIGURE8), get_case("nominal"),
                     load_vehicle_model().motor_thrust_max_n)  # fmt: skip
    # the bound for the baselines in process (test_baselines); over the wire the
    # vehicle's attitude or rate loop flies the attitude and rate outputs
    assert loop.metrics.rmse_m < 0.02, loop.metrics


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["--controller", "pid"], "invalid choice: 'pid'"),
     (["--controller", "se3", "--no-disturbance-ff"], "the paper's controller's")],
)  # fmt: skip
def test_offboard_refuses_a_controller_it_does_not_have(argv, message):
    proc = subprocess.run(
        [sys.executable, "-m", "offboard", *argv],
        capture_output=True, text=True, timeout=180,  # a failure bound (slow start-up)
    )  # fmt: skip
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
