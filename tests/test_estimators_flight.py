"""Estimators in the loop of the in-process paper flight, scored against the plant's truth."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_sim import BOUNDS_M, flown, settle_bound_s

from tools.estimator_report import (
    estimator_report,
    format_report,
    lag_of,
    plot_report,
)
from tools.sim import main
from tools.simulation import DEFAULT_ESTIMATOR, get_case, run_case

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def noisy_report():
    """The paper's figure-8 with the noisy sensors, EKF in the loop, baselines shadowing it."""
    return estimator_report("ekf", "noise")


def test_lag_of_finds_a_known_delay():
    t = np.arange(0.0, 10.0, 0.01)
    truth = np.sin(2 * np.pi * 0.7 * t) + 0.5 * np.sin(2 * np.pi * 2.3 * t + 1.0)
    late = np.sin(2 * np.pi * 0.7 * (t - 0.023)) + 0.5 * np.sin(2 * np.pi * 2.3 * (t - 0.023) + 1.0)
    assert lag_of(late, truth, 0.01, 0.1) == pytest.approx(0.023, abs=0.002)
    assert lag_of(truth, late, 0.01, 0.1) == pytest.approx(-0.023, abs=0.002)
    assert lag_of(truth, truth, 0.01, 0.1) == pytest.approx(0.0, abs=1e-4)


# The EKF's angular-acceleration RMSE as a fraction of the PX4-style filter's, per axis (x, y, z)
# and of the 3-D norm: what `quad-sim --case noise --estimator-report` prints today plus a 5 %
# margin (deterministic flights, as in test_sim). The issue asked for at most half.
NOISE_RATIO_MAX = (0.068, 0.082, 0.176)  # today 0.0644, 0.0774, 0.1668
NOISE_NORM_RATIO_MAX = 0.085  # today 0.0805 (0.129 against 1.608 rad/s²)
COMBINED_RATIO_MAX = (0.111, 0.126, 0.187)  # today 0.1054, 0.1200, 0.1775
COMBINED_NORM_RATIO_MAX = 0.127  # today 0.1202 (0.149 against 1.239 rad/s²)
EKF_LAG_MAX_S = 0.001  # today below 0.1 ms on every axis, in both cases


def test_ekf_has_at_most_half_the_px4_error_and_no_more_lag(noisy_report):
    ekf, px4 = noisy_report.get("ekf"), noisy_report.get("px4")
    ratio = ekf.rmse_rad_s2 / px4.rmse_rad_s2
    assert np.all(ratio <= NOISE_RATIO_MAX), (ratio, format_report(noisy_report))
    norm_ratio = ekf.rmse_norm_rad_s2 / px4.rmse_norm_rad_s2
    assert norm_ratio <= NOISE_NORM_RATIO_MAX, format_report(noisy_report)
    assert np.all(ekf.lag_s <= px4.lag_s), format_report(noisy_report)
    assert np.all(np.abs(ekf.lag_s) <= EKF_LAG_MAX_S), format_report(noisy_report)
    assert noisy_report.get("fd").rmse_norm_rad_s2 > ekf.rmse_norm_rad_s2
    c = ekf.counters
    assert c.samples > 2500 and c.gaps == 0 and c.out_of_order == 0 and c.bad_attitude == 0


def test_tracking_with_the_ekf_meets_the_noisy_bound(noisy_report):
    assert noisy_report.position_rmse_m <= BOUNDS_M["noise"]


def test_report_table_and_plot(noisy_report, tmp_path):
    text = format_report(noisy_report)
    assert "ekf in the loop" in text
    for name in ("ekf", "px4", "fd"):
        assert any(line.startswith(name) for line in text.splitlines())
    path = plot_report(noisy_report, tmp_path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_ekf_keeps_its_lead_when_everything_is_perturbed():
    # noise, 1.3 J, mixer bias and a 50 g slung load: the random walks and the inertia
    # correction absorb what the nominal model misses
    report = estimator_report("ekf", "combined")
    ekf, px4 = report.get("ekf"), report.get("px4")
    ratio = ekf.rmse_rad_s2 / px4.rmse_rad_s2
    assert np.all(ratio <= COMBINED_RATIO_MAX), (ratio, format_report(report))
    norm_ratio = ekf.rmse_norm_rad_s2 / px4.rmse_norm_rad_s2
    assert norm_ratio <= COMBINED_NORM_RATIO_MAX, format_report(report)
    assert np.all(np.abs(ekf.lag_s) <= EKF_LAG_MAX_S), format_report(report)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(BOUNDS_M))
def test_paper_suite_passes_with_the_ekf(name):
    # the flights of test_sim (run_case's default estimator is the EKF), flown once
    assert DEFAULT_ESTIMATOR == "ekf"
    result = flown(name)
    m = result.metrics
    assert m.rmse_m <= BOUNDS_M[name], f"{name}: RMSE {1e3 * m.rmse_m:.2f} mm"
    assert m.settle_s is not None and m.settle_s <= settle_bound_s(name)
    assert np.isfinite(result.log.w_dot_est_body[result.log.active]).all()


def test_truth_estimator_feeds_the_plant_values():
    result = run_case(get_case("noise"), "hover", t_end_s=10.0, estimator="truth")
    log = result.log
    np.testing.assert_array_equal(log.w_dot_est_body[log.active], log.w_dot_body[log.active])


def test_cli_estimator_option(tmp_path):
    out = tmp_path / "m.json"
    proc = subprocess.run(
        [sys.executable, "-m", "tools.sim", "--mission", "hover", "--case", "noise",
         "--duration", "12", "--estimator", "px4", "--estimator-report", "--no-plots",
         "--json", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert json.loads(out.read_text())["settings"]["estimator"] == "px4"
    assert "px4 in the loop" in proc.stdout and "lag_x_ms" in proc.stdout


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--estimator", "kalman"], "invalid choice: 'kalman'"),
        (["--estimator", "truth", "--estimator-report"], "needs a real estimator"),
    ],
)
def test_cli_rejects_bad_estimator_options(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*argv, "--no-plots"])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
