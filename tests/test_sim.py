"""In-process flights of the paper suite, scored against the plant's true state, and the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from offboard.missions import figure8_mission, hover_mission, with_landing
from plant_sitl.dynamics import Perturbations
from tools.plots import plot_case
from tools.sim import PAPER_SUITE, get_case, main, run_case, simulate

ROOT = Path(__file__).resolve().parents[1]

# The bounds, a bit looser; RMSE after the 3 s transient, settle within 10 cm.
BOUNDS_M = {
    "nominal": 0.006,
    "noise": 0.010,
    "inertia+30": 0.006,
    "inertia-30": 0.006,
    "slung50": 0.020,
}
SETTLE_MAX_S = 3.0


@pytest.mark.slow
@pytest.mark.parametrize("name", list(BOUNDS_M))
def test_paper_case_tracks_within_bounds(name):
    result = run_case(get_case(name))
    m = result.metrics
    assert m.rmse_m <= BOUNDS_M[name], f"{name}: RMSE {1e3 * m.rmse_m:.2f} mm"
    assert m.settle_s is not None and m.settle_s <= SETTLE_MAX_S, f"{name}: settle {m.settle_s}"
    assert np.all(np.isfinite(result.log.thrust_n))


def test_suite_is_well_formed():
    names = [c.name for c in PAPER_SUITE]
    assert len(set(names)) == len(names)
    assert set(BOUNDS_M) <= set(names)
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
