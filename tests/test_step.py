"""The one flight step (offboard.step): the offboard process and the in-process simulation fly
the same code from the sample on, so the same samples give the same commands, bit for bit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from offboard.control import LyapunovController
from offboard.estimation import offboard_estimator
from offboard.link import VehicleLink
from offboard.missions import get_mission
from offboard.nominal_vehicle import load_vehicle
from offboard.runner import OffboardConfig, OffboardRunner
from offboard.step import FlightStep
from offboard.telemetry import Telemetry
from plant_sitl.dynamics import Perturbations, Quadrotor
from plant_sitl.sensors import SensorModel, SensorNoise
from plant_sitl.true_vehicle import load_vehicle_model
from tools.netutil import free_udp_ports
from tools.sim_estimators import build_estimator, estimator_setup
from tools.simulation import simulate

RATE_HZ = 100.0
PHYSICS_HZ = 1000.0
LATENCY_S = 0.02


def _setup_fields(setup) -> dict:
    return {f.name: getattr(setup, f.name) for f in dataclasses.fields(setup)}


def test_both_estimator_setups_are_the_one_function_with_each_callers_figures():
    """The simulation takes the true vehicle file's noise and motor lag, the offboard its
    nominal file's; for the paper's vehicle the two files agree, so the setups are equal."""
    from offboard.estimation import estimator_setup as one_setup

    truth, nominal = load_vehicle_model(), load_vehicle()
    sim = _setup_fields(estimator_setup(truth, nominal, RATE_HZ))
    off = _setup_fields(one_setup(
        nominal, RATE_HZ, gyro_noise_rad_s=nominal.gyro_noise_rad_s,
        accel_noise_m_s2=nominal.accel_noise_m_s2, velocity_noise_m_s=nominal.velocity_noise_m_s,
        motor_time_constant_s=nominal.motor_time_constant_s,
    ))  # fmt: skip
    np.testing.assert_array_equal(sim.pop("J"), off.pop("J"))
    assert sim == off
    assert sim["motor_time_constant_s"] == truth.motor_time_constant_s
    assert sim["gyro_noise_rad_s"] == truth.sensors.gyro_rad_s


def test_the_offboard_and_the_simulation_answer_the_same_samples_with_the_same_commands():
    """A noisy take-off flown in-process, its samples fed at the same time to the step as
    ``simulate`` builds it and to the step of an ``OffboardRunner`` (EKF, 20 ms latency
    compensation): every command is the same bit for bit, and the loop is ``simulate``'s (its
    log has the same commands)."""
    mission = get_mission("hover", climb_s=2.0, hold_s=1.0)  # idle until 2 s, climb, hold
    truth, nominal = load_vehicle_model(), load_vehicle()
    noise = SensorNoise.from_vehicle(truth)
    ekf = build_estimator("ekf", truth, nominal, RATE_HZ)
    logged = simulate(mission, truth, nominal, None, noise, 0, RATE_HZ, PHYSICS_HZ, ekf,
                      latency_s=LATENCY_S)  # fmt: skip

    ctrl = LyapunovController(nominal, rate_hz=RATE_HZ)
    sim_step = FlightStep(ctrl, ctrl.vehicle, RATE_HZ,
                          build_estimator("ekf", truth, nominal, RATE_HZ), LATENCY_S)  # fmt: skip
    link = VehicleLink(f"udpin:127.0.0.1:{free_udp_ports(1)[0]}")
    try:
        runner = OffboardRunner(link, mission, nominal, OffboardConfig(latency_s=LATENCY_S),
                                estimator=offboard_estimator("ekf", nominal, RATE_HZ),
                                say=lambda _: None)  # fmt: skip
    finally:
        link.close()  # the runner is only stepped here, never run
    off_step = runner.step  # given the mission without the landing the runner appends
    assert off_step.ahead.compensated_s == sim_step.ahead.compensated_s == LATENCY_S

    quad = Quadrotor(truth, Perturbations(), PHYSICS_HZ)
    sensors = SensorModel(noise, 0)
    n = len(logged.t_s)
    flew = 0
    for k in range(n):
        tr = quad.truth()
        sample = sensors.sample(tr)
        t = tr.t_s
        tel = Telemetry(round(t * 1e6), t, sample.p_ned, sample.v_ned, sample.q,
                        sample.gyro_rad_s, sample.accel_m_s2)  # fmt: skip
        if mission.active(t):
            sim_out, off_out = sim_step.fly(t, tel, mission), off_step.fly(t, tel, mission)
            sim_cmd, off_cmd = sim_out.command, off_out.command
            np.testing.assert_array_equal(sim_out.state.w_dot_body, off_out.state.w_dot_body)
            flew += 1
        else:
            sim_cmd, off_cmd = sim_step.idle(), off_step.idle()
        assert sim_cmd.thrust_n == off_cmd.thrust_n, f"thrust at t = {t} s"
        np.testing.assert_array_equal(sim_cmd.torque_nm, off_cmd.torque_nm, f"torque at {t} s")
        assert sim_cmd.thrust_n == logged.thrust_n[k]
        np.testing.assert_array_equal(sim_cmd.torque_nm, logged.torque_nm[k])
        quad.set_command(sim_cmd.thrust_n, sim_cmd.torque_nm)
        if k < n - 1:
            quad.advance(1.0 / RATE_HZ)
    assert flew > 250  # the take-off and climb were flown, not only the idle start


def test_a_step_without_a_vehicle_refuses_to_predict():
    with pytest.raises(ValueError, match="nominal vehicle"):
        FlightStep(LyapunovController(), None, RATE_HZ, latency_s=LATENCY_S)
