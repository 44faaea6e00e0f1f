"""In-process flights of the paper suite, scored against the plant's true state, and the CLI."""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from offboard.control import LyapunovController
from offboard.control.types import Command
from offboard.control.vehicle import PAPER_VEHICLE
from offboard.missions import figure8_mission, get_mission, hover_mission, with_landing
from plant_sitl.dynamics import Perturbations, Quadrotor
from plant_sitl.true_vehicle import load_vehicle_model
from tools.plots import plot_case
from tools.sim import main
from tools.simulation import (
    EVENT_S,
    PAPER_SUITE,
    CaseResult,
    get_case,
    metrics_of,
    run_case,
    simulate,
)

ROOT = Path(__file__).resolve().parents[1]

# RMSE bounds (m) from 3 s after the figure-8's start, EKF in the loop, seed 0: what
# `quad-sim --suite paper` prints today plus a 5 % margin, rounded up to 0.1 mm. In-process
# flights are deterministic (test_same_seed_same_flight_other_seed_other_noise), so the margin is
# only for other builds of numpy/scipy; a change that moves a figure by more fails here, and the
# README's figures then need re-measuring. BOUNDS_M: the default controller (the paper's with
# the disturbance feed-forward); PAPER_LAW_BOUNDS_M: the paper's law exactly
# (`quad-sim --suite paper --no-disturbance-ff`).
BOUNDS_M = {
    "nominal": 4.8e-3,  # today 4.56 mm
    "noise": 5.7e-3,  # today 5.37 mm
    "inertia+30": 4.9e-3,  # today 4.59 mm
    "inertia-30": 4.8e-3,  # today 4.55 mm
    "slung21": 5.7e-3,  # today 5.34 mm
    "slung49": 7.7e-3,  # today 7.28 mm
    "slung50": 7.8e-3,  # today 7.36 mm
    "slung50_takeoff": 7.9e-3,  # today 7.46 mm
    "mixer_bias": 4.4e-3,  # today 4.12 mm
    "combined": 8.9e-3,  # today 8.39 mm
    "drag": 8.5e-3,  # today 8.03 mm
    "wind": 6.6e-3,  # today 6.24 mm
    "gust": 10.9e-3,  # today 10.38 mm
    "thrust_loss20": 6.1e-3,  # today 5.80 mm
}
PAPER_LAW_BOUNDS_M = {
    "nominal": 4.8e-3,  # today 4.56 mm
    "noise": 5.7e-3,  # today 5.37 mm
    "inertia+30": 4.9e-3,  # today 4.59 mm
    "inertia-30": 4.8e-3,  # today 4.55 mm
    "slung21": 6.8e-3,  # today 6.44 mm
    "slung49": 12.1e-3,  # today 11.45 mm
    "slung50": 12.3e-3,  # today 11.64 mm
    "slung50_takeoff": 47.6e-3,  # today 45.27 mm
    "mixer_bias": 4.4e-3,  # today 4.12 mm
    "combined": 12.1e-3,  # today 11.51 mm
    "drag": 18.8e-3,  # today 17.86 mm
    "wind": 41.9e-3,  # today 39.86 mm
    "gust": 20.4e-3,  # today 19.34 mm
    "thrust_loss20": 191.2e-3,  # today 182.06 mm
}
# The feed-forward against the paper's law, case by case: no worse at all. Where no push lasts
# (nominal, inertia, noise) the feed never engages and the flight is the paper law's; a motor
# bias pushes up, which is left to the integral as in the paper's law; every other case is
# 17-97 % better.
FF_NO_WORSE_THAN = 1.0
SETTLE_MAX_S = 3.0  # the paper's transient; today 1.00-1.09 s


def settle_bound_s(name: str) -> float:
    """Largest accepted settling time of a suite case (today 1.00-1.04 s)."""
    return SETTLE_MAX_S


@functools.cache
def flown(name: str) -> CaseResult:
    """The case of the paper suite flown as ``quad-sim --suite paper`` flies it (EKF, seed 0),
    once per test session: test_estimators_flight and test_mav_loop score the same flights."""
    return run_case(get_case(name))


@functools.cache
def flown_paper_law(name: str) -> CaseResult:
    """The same case flown by the paper's law exactly (no disturbance feed-forward)."""
    controller = LyapunovController(PAPER_VEHICLE, disturbance_feedforward=False)
    return run_case(get_case(name), controller=controller)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(BOUNDS_M))
def test_paper_case_tracks_within_bounds(name):
    result = flown(name)
    m = result.metrics
    assert m.rmse_m <= BOUNDS_M[name], f"{name}: RMSE {1e3 * m.rmse_m:.2f} mm"
    assert m.settle_s is not None and m.settle_s <= settle_bound_s(name), f"settle {m.settle_s}"
    assert np.all(np.isfinite(result.log.thrust_n))


@pytest.mark.slow
@pytest.mark.parametrize("name", list(PAPER_LAW_BOUNDS_M))
def test_paper_law_tracks_within_bounds_and_the_feed_forward_is_no_worse(name):
    paper = flown_paper_law(name).metrics
    assert paper.rmse_m <= PAPER_LAW_BOUNDS_M[name], f"{name}: RMSE {1e3 * paper.rmse_m:.2f} mm"
    ff = flown(name).metrics
    assert ff.rmse_m <= FF_NO_WORSE_THAN * paper.rmse_m, (ff.rmse_m, paper.rmse_m)


def _error_after(result: CaseResult, t0_s: float) -> tuple[np.ndarray, np.ndarray]:
    log = result.log
    after = log.t_s >= t0_s
    return log.t_s[after] - t0_s, np.linalg.norm(log.p_ned - log.p_ref_ned, axis=1)[after]


@pytest.mark.slow
def test_a_thrust_loss_is_taken_up_within_a_second_and_a_pick_up_within_15_mm():
    """20 % of every motor's thrust lost mid-lap: with the feed-forward the error peaks at
    13 mm and is back under 10 mm 1.1 s later (today); the paper's law sags 0.37 m and needs
    more than the 15 s left. The 50 g pick-up at take-off: the issue's 15 mm."""
    t, e = _error_after(flown("thrust_loss20"), EVENT_S)
    assert e.max() < 0.02 and np.all(e[t > 1.5] < 0.01), (e.max(), t[e > 0.01])
    t, e = _error_after(flown_paper_law("thrust_loss20"), EVENT_S)
    assert e.max() > 0.3 and np.any(e[t > 10.0] > 0.01)
    assert flown("slung50_takeoff").metrics.rmse_m < 0.015


def test_suite_is_well_formed():
    names = [c.name for c in PAPER_SUITE]
    assert len(set(names)) == len(names)
    assert set(BOUNDS_M) == set(names) == set(PAPER_LAW_BOUNDS_M)  # every case has a bound
    for case in PAPER_SUITE:
        assert isinstance(case.plant_perturbations(), Perturbations)
    assert get_case("slung50").plant_perturbations().slung_load_kg == 0.05
    with pytest.raises(ValueError, match="valid: nominal, noise"):
        get_case("windy")


def test_landing_mission_ends_on_the_ground_with_motors_off():
    mission = with_landing(hover_mission(altitude_m=0.5, hold_s=3.0, climb_s=2.0),
                           mean_speed_m_s=0.5, settle_s=1.0)  # fmt: skip
    log = simulate(mission)
    hold = (log.t_s > 5.0) & (log.t_s < 7.0)
    assert np.max(np.abs(log.p_ned[hold, 2] + 0.5)) < 0.02
    assert not log.active[-1] and log.thrust_n[-1] == 0.0
    assert log.active[log.t_s.searchsorted(mission.t_motors_off_s) - 1]
    assert abs(log.p_ned[-1, 2]) < 1e-9
    np.testing.assert_allclose(log.v_ned[-1], 0.0, atol=1e-9)


def test_figure8_then_landing_flies_down_smoothly():
    base = figure8_mission(t_end_s=14.0)
    mission = with_landing(base, mean_speed_m_s=0.4)
    log = simulate(mission)
    landing = (log.t_s >= base.t_end_s) & log.active
    err = np.linalg.norm(log.p_ned - log.p_ref_ned, axis=1)
    assert np.max(err[landing & (log.p_ned[:, 2] < -0.05)]) < 0.05
    assert not np.any(log.motor_saturated[landing & (log.p_ned[:, 2] < -0.05)])
    assert log.p_ned[-1, 2] == 0.0 and not log.active[-1]


def test_same_seed_same_flight_other_seed_other_noise():
    case = get_case("noise")
    a, b = (run_case(case, "hover", t_end_s=9.5, seed=5) for _ in range(2))
    c = run_case(case, "hover", t_end_s=9.5, seed=6)
    np.testing.assert_array_equal(a.log.p_ned, b.log.p_ned)
    np.testing.assert_array_equal(a.log.torque_nm, b.log.torque_nm)
    assert not np.array_equal(a.log.torque_nm, c.log.torque_nm)


def _short_paper_flight(**kwargs):
    """The paper's mission up to 5 s into the figure-8 (scored from 13 s), raw sensors."""
    mission = get_mission("paper", t_end_s=15.0)
    log = simulate(mission, **kwargs)
    return log, metrics_of(log, mission)


class _OnePeriodLate:
    """A controller whose every command is the one it computed at the previous sample."""

    def __init__(self) -> None:
        self.ctrl = LyapunovController()
        self.previous = Command(0.0, np.zeros(3))

    def update(self, t, state, ref):
        previous, self.previous = self.previous, self.ctrl.update(t, state, ref)
        return previous

    def diagnostics(self):
        return self.ctrl.diagnostics()


def test_zero_delay_flies_as_before_and_one_period_is_the_previous_command():
    mission = get_mission("paper", t_end_s=11.0)
    before = simulate(mission)
    for delay_s in (0.0, 0.0004):  # 0.4 ms rounds to no physics step at 1 kHz
        log = simulate(mission, delay_s=delay_s, latency_s=0.0)
        for name in ("p_ned", "q", "thrust_n", "torque_nm", "motor_target_n"):
            np.testing.assert_array_equal(getattr(log, name), getattr(before, name), name)
    # 10 ms at 100 Hz: the plant flies exactly what a controller one sample late would give it
    late = simulate(mission, delay_s=0.010)
    shifted = simulate(mission, controller=_OnePeriodLate())  # type: ignore[arg-type]
    np.testing.assert_array_equal(late.p_ned, shifted.p_ned)
    np.testing.assert_array_equal(late.q, shifted.q)
    np.testing.assert_array_equal(late.motor_target_n, shifted.motor_target_n)
    assert not np.array_equal(late.p_ned, before.p_ned)


def test_a_delayed_command_acts_from_its_sample_plus_the_delay():
    """15 ms at 100 Hz (1 kHz physics): from t_k the plant holds the command of sample k - 2,
    which started acting 5 ms before t_k."""
    mission = get_mission("paper", t_end_s=11.0)
    log = simulate(mission, delay_s=0.015)
    quad = Quadrotor(load_vehicle_model(), Perturbations())
    for k in range(2, len(log.t_s)):
        quad.set_command(log.thrust_n[k - 2], log.torque_nm[k - 2])
        np.testing.assert_array_equal(log.motor_target_n[k], quad.motor_targets_n)
    log_half = simulate(get_mission("paper", t_end_s=11.0), delay_s=0.0148)  # 14.8 -> 15 ms
    np.testing.assert_array_equal(log_half.p_ned, log.p_ned)


def test_a_large_delay_degrades_tracking_and_the_predictor_restores_it():
    _, undelayed = _short_paper_flight()
    _, delayed = _short_paper_flight(delay_s=0.040)
    _, compensated = _short_paper_flight(delay_s=0.040, latency_s=0.040)
    # today 10.4 mm, 0.60 m (the loop goes unstable between 25 and 30 ms) and 10.7 mm
    assert undelayed.rmse_m < 0.012
    assert delayed.rmse_m > 10 * undelayed.rmse_m and delayed.max_tilt_deg > 45.0
    assert compensated.rmse_m < 1.1 * undelayed.rmse_m, compensated


def test_cli_delay_options(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["--mission", "hover", "--duration", "10", "--delay-ms", "20", "--latency-ms",
                 "20", "--eta-gate", "inf", "--json", str(out), "--no-plots"]) == 0  # fmt: skip
    settings = json.loads(out.read_text())["settings"]
    assert settings["delay_s"] == 0.02 and settings["latency_s"] == 0.02
    assert settings["eta_gate_m_s"] is None
    assert "nominal" in capsys.readouterr().out


def test_design_report_prints_the_figures_no_flight_measures(capsys):
    assert main(["--design-report"]) == 0
    text = capsys.readouterr().out
    assert "slowest pole per axis: x -0.127 rad/s (7.9 s), y -0.127 rad/s (7.9 s), z -0.183" in text
    assert "J3 = -3.782e+14 (FAILS)" in text and "R_p <= 57.9" in text and ">= 1.28e+06" in text
    assert "motor limit 3 N = 2.45 times it" in text and "4.9 %" in text
    assert "0.589 m/s" in text and "2.33 s before the figure-8" in text


def test_plots_are_written(tmp_path):
    result = run_case(get_case("slung21"), "hover", t_end_s=10.0)
    paths = plot_case(result, tmp_path / "plots")
    assert [p.name for p in paths] == [
        f"slung21_{s}.png" for s in ("path3d", "xyz", "errors", "actuation")
    ]
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_smoke_writes_json(tmp_path):
    out = tmp_path / "metrics.json"
    proc = subprocess.run(
        [sys.executable, "-m", "tools.sim", "--mission", "hover", "--case", "noise",
         "--duration", "12", "--seed", "3", "--json", str(out), "--no-plots"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "noise" in proc.stdout and "rmse_mm" in proc.stdout
    doc = json.loads(out.read_text())
    assert doc["settings"]["seed"] == 3
    (case,) = doc["cases"]
    assert case["name"] == "noise" and case["mission"] == "hover"
    for key in ("rmse_m", "max_err_m", "settle_s", "steady_err_m", "peak_thrust_n",
                "peak_torque_x_nm", "motor_sat_s", "att_err_rmse_deg", "speedup"):  # fmt: skip
        assert key in case
    assert 0.0 < case["rmse_m"] < 0.05
    assert case["sim_s"] == 12.0


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--rate-hz", "-5"], "expected a finite number > 0"),
        (["--duration", "nan"], "expected a finite number > 0"),
        (["--case", "windy"], "invalid choice"),
        (["--mission", "loop"], "invalid choice"),
        (["--frobnicate"], "unrecognized arguments"),
        (["--case", "noise", "--suite", "paper"], "not allowed with"),
        (["--vehicle", "/no/such/file.toml"], "not found"),
        (["--duration", "5"], "--duration"),
        (["--rate-hz", "500", "--physics-hz", "200"], "at least the control rate"),
        (["--json", "/proc/quad-sim/m.json"], "--json: cannot create directory"),
        (["--json", "/"], "is a directory"),
        (["--delay-ms", "-1"], "expected between 0 and 500 ms"),
        (["--delay-ms", "nan"], "expected between 0 and 500 ms"),
        (["--latency-ms", "600"], "expected between 0 and 500 ms"),
        (["--latency-ms", "soon"], "expected a number of ms"),
        (["--eta-gate", "0"], "expected a speed > 0 m/s or inf"),
        (["--delay-ms", "20", "--estimator-report"], "flies without --delay-ms"),
        (["--controller", "px4", "--no-disturbance-ff"], "the paper's controller's"),
    ],
)
def test_cli_rejects_bad_input_with_exit_2(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--no-plots"])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_bench_prints_and_writes_json(tmp_path, capsys):
    from tools.bench import main as bench_main

    out = tmp_path / "bench.json"
    assert bench_main(["--only", "plant", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())["benchmarks"]["plant"]
    assert set(figures) == {"nominal_us_per_step", "slung50_us_per_step"}
    assert all(v > 0 for v in figures.values())
    assert "nominal_us_per_step" in capsys.readouterr().out


def test_cli_no_disturbance_ff_flies_the_papers_law(tmp_path):
    out = tmp_path / "m.json"
    assert main(["--case", "slung50_takeoff", "--no-disturbance-ff", "--no-plots",
                 "--json", str(out)]) == 0  # fmt: skip
    doc = json.loads(out.read_text())
    assert doc["settings"]["disturbance_ff"] is False
    assert doc["cases"][0]["rmse_m"] == flown_paper_law("slung50_takeoff").metrics.rmse_m


def test_cli_flies_a_baseline_controller(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["--case", "slung50_takeoff", "--controller", "indi", "--no-plots",
                 "--json", str(out)]) == 0  # fmt: skip
    doc = json.loads(out.read_text())
    assert doc["settings"]["controller"] == "indi"
    assert doc["cases"][0]["rmse_m"] < 0.015  # the load taken up at once
    with pytest.raises(SystemExit) as exc:
        main(["--controller", "se3", "--eta-gate", "1.0", "--no-plots"])
    assert exc.value.code == 2 and "paper's controller" in capsys.readouterr().err
