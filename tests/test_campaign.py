"""quad-campaign: campaign files, per-flight parameters, and 20-flight campaigns run as a user
runs them (real processes): one local worker, two, and a Dask cluster of real scheduler and
worker processes give the same rows; a campaign killed mid-way resumes without redoing or
losing a flight; an absurd parameter is a crashed row, not the end of the campaign."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from tools.campaign import (
    PARAMETERS,
    CampaignSpec,
    Distribution,
    fly,
    load_spec,
    parse_distribution,
    spec_from_dict,
)
from tools.campaign_cli import EXAMPLE
from tools.demo import wait_for_text
from tools.netutil import START_UP_WAIT_S, free_tcp_port, python_module_command, stop_process

SHORT = {"altitude_m": 0.5, "hold_s": 4.0, "t_takeoff_s": 0.3, "climb_s": 1.0}
CAMPAIGN = """\
[campaign]
mission = "hover"
flights = 20
seed = 3
estimator = "none"
mission_params = { altitude_m = 0.5, hold_s = 4.0, t_takeoff_s = 0.3, climb_s = 1.0 }
[parameters]
inertia_scale = { uniform = [0.7, 1.3] }
slung_load_kg = { choice = [0.0, 0.02] }
mixer_bias_1_n = { normal = [0.0, 0.02] }
noise_scale = { choice = [0.0, 1.0] }
"""
WAIT_S = 600.0  # a failure bound: 20 short flights take seconds here


def _write(tmp_path: Path, text: str = CAMPAIGN) -> Path:
    path = tmp_path / "campaign.toml"
    path.write_text(text)
    return path


def _campaign(path: Path, out: Path, *args: str) -> subprocess.CompletedProcess:
    cmd = python_module_command("tools.campaign_cli", [str(path), "--out", str(out),
                                                       "--no-plots", *args])  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True, timeout=WAIT_S)


def _rows(out: Path) -> list[dict]:
    """The rows of flights.parquet without wall_s (the one column that depends on the host)."""
    rows = pq.read_table(out / "flights.parquet").to_pylist()
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def _same(a: list[dict], b: list[dict]) -> bool:
    def key(v):
        return "nan" if isinstance(v, float) and math.isnan(v) else v

    return [{k: key(v) for k, v in r.items()} for r in a] == [
        {k: key(v) for k, v in r.items()} for r in b
    ]


# --- the file and the draws ---------------------------------------------------------------------
def test_each_flights_parameters_come_from_the_seed_and_its_index_alone():
    spec = spec_from_dict({"campaign": {"seed": 7, "flights": 1000}, "parameters": {
        "inertia_scale": {"uniform": [0.7, 1.3]}, "mixer_bias_2_n": {"normal": [0.0, 0.02]},
        "noise_scale": {"choice": [0.0, 1.0]}, "mass_scale": 1.1}})  # fmt: skip
    assert spec.parameters(17) == spec.parameters(17)
    assert spec.parameters(17) == spec.with_flights(20).parameters(17)  # not the count
    assert spec.parameters(17) != spec.parameters(18)
    draws = [spec.parameters(i) for i in range(1000)]
    inertia = [d["inertia_scale"] for d in draws]
    assert min(inertia) >= 0.7 and max(inertia) <= 1.3
    assert sum(inertia) / 1000 == pytest.approx(1.0, abs=0.02)
    bias = [d["mixer_bias_2_n"] for d in draws]
    assert sum(bias) / 1000 == pytest.approx(0.0, abs=0.002)
    assert (sum(b * b for b in bias) / 1000) ** 0.5 == pytest.approx(0.02, rel=0.1)
    assert {d["noise_scale"] for d in draws} == {0.0, 1.0}
    assert {d["mass_scale"] for d in draws} == {1.1}
    assert {d["slung_load_kg"] for d in draws} == {0.0}  # not named: nominal


@pytest.mark.parametrize(
    ("parameters", "message"),
    [
        ({"inertia": {"fixed": 1.0}}, "unknown parameter"),
        ({"inertia_scale": {"lognormal": [0, 1]}}, "unknown distribution"),
        ({"inertia_scale": {"uniform": [1.3, 0.7]}}, "low <= high"),
        ({"inertia_scale": {"uniform": [0.7]}}, "wants 2 number"),
        ({"inertia_scale": {"normal": [1.0, -0.1]}}, "std >= 0"),
        ({"inertia_scale": {"choice": ["a"]}}, "wants numbers"),
        ({"inertia_scale": {"fixed": math.nan}}, "finite"),
        ({"inertia_scale": [0.7, 1.3]}, "give one of"),
    ],
)
def test_a_bad_parameter_says_what_is_wrong(parameters, message):
    with pytest.raises(ValueError, match=message):
        spec_from_dict({"parameters": parameters})


def test_a_bad_campaign_says_what_is_wrong(tmp_path):
    with pytest.raises(ValueError, match="mission 'loop'"):
        spec_from_dict({"campaign": {"mission": "loop"}})
    with pytest.raises(ValueError, match="before its scoring window"):
        spec_from_dict({"campaign": {"mission": "hover", "mission_params": {"hold_s": 1.0}}})
    with pytest.raises(ValueError, match="unknown \\[campaign\\] key"):
        spec_from_dict({"campaign": {"flight": 3}})
    with pytest.raises(ValueError, match="not valid TOML"):
        load_spec(_write(tmp_path, "[campaign\n"))
    with pytest.raises(ValueError, match="flights must be"):
        CampaignSpec(flights=0)
    with pytest.raises(ValueError, match=r"cannot read the campaign file .*--example"):
        load_spec(tmp_path / "missing.toml")


def test_the_example_is_a_campaign():
    spec = spec_from_dict(__import__("tomllib").loads(EXAMPLE))
    assert spec.mission == "paper" and spec.flights == 100
    assert [n for n, _ in spec.distributions] == list(PARAMETERS)  # every one, commented
    assert spec.controller == "lyapunov" and spec.disturbance_ff
    assert parse_distribution("x", 2.0) == Distribution("fixed", (2.0,))


def test_an_absurd_parameter_is_a_crashed_row():
    base = {"campaign": {"mission": "hover", "estimator": "none", "mission_params": SHORT}}
    row = fly(spec_from_dict({**base, "parameters": {"mass_scale": -1.0}}), 0)
    assert row["crashed"] and row["why"].startswith("ValueError: mass_scale must be")
    row = fly(spec_from_dict({**base, "parameters": {"mass_scale": 20.0}}), 0)
    assert row["crashed"] and row["why"].startswith("lost the reference"), row  # cannot lift
    ok = fly(spec_from_dict(base), 0)
    assert not ok["crashed"] and ok["rmse_m"] < 0.01 and ok["sim_s"] > 5.0
    row = fly(spec_from_dict({**base, "parameters": {"thrust_loss": 1.5}}), 0)
    assert row["crashed"] and row["why"].startswith("ValueError: thrust_loss must be")


def test_the_controller_the_feed_forward_wind_and_thrust_loss_are_campaign_choices():
    """A hover in a 2 m/s wind, 20 % of the thrust lost after 3 s: with the feed-forward the
    paper's controller holds (today 6.6 mm), its law alone sags 0.37 m (a crash by LOST_M) and
    the PX4-style cascade, whose integrator needs seconds, is between (155 mm)."""
    head = {"mission": "hover", "estimator": "ekf", "mission_params": SHORT}
    params = {"wind_east_m_s": 2.0, "thrust_loss": 0.2, "thrust_loss_start_s": 3.0}
    rows = {}
    for name, extra in {"ff": {}, "paper": {"disturbance_ff": False},
                        "px4": {"controller": "px4"}}.items():  # fmt: skip
        spec = spec_from_dict({"campaign": {**head, **extra}, "parameters": params})
        rows[name] = fly(spec, 0)
        assert rows[name]["wind_east_m_s"] == 2.0 and rows[name]["thrust_loss"] == 0.2
    assert not rows["ff"]["crashed"] and rows["ff"]["rmse_m"] < 0.01, rows["ff"]
    assert rows["paper"]["crashed"] and rows["paper"]["why"].startswith("lost the reference")
    assert not rows["px4"]["crashed"] and rows["px4"]["rmse_m"] > 5 * rows["ff"]["rmse_m"]
    with pytest.raises(ValueError, match="controller 'pid'"):
        spec_from_dict({"campaign": {**head, "controller": "pid"}})


# --- campaigns -------------------------------------------------------------------------------
def test_one_worker_two_workers_and_a_dask_cluster_give_the_same_rows(tmp_path):
    path = _write(tmp_path)
    one = _campaign(path, tmp_path / "one", "--workers", "1")
    assert one.returncode == 0, one.stderr
    two = _campaign(path, tmp_path / "two", "--workers", "2")
    assert two.returncode == 0, two.stderr
    assert "20 flights, 0 crashed" in two.stdout
    port = free_tcp_port()
    logs = tmp_path / "dask"
    logs.mkdir()
    sched_log, work_log = logs / "scheduler.out", logs / "worker.out"
    with open(sched_log, "w") as s_out, open(work_log, "w") as w_out:
        scheduler = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
             "--port", str(port), "--no-dashboard"],
            stdout=s_out, stderr=subprocess.STDOUT)  # fmt: skip
        worker = None
        try:
            wait_for_text(sched_log, "Scheduler at:", START_UP_WAIT_S, scheduler)
            worker = subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", f"tcp://127.0.0.1:{port}",
                 "--nworkers", "2", "--nthreads", "1", "--no-dashboard"],
                stdout=w_out, stderr=subprocess.STDOUT)  # fmt: skip
            cluster = _campaign(path, tmp_path / "dask_out", "--scheduler",
                                f"tcp://127.0.0.1:{port}")  # fmt: skip
        finally:
            if worker is not None:
                stop_process(worker, timeout_s=10.0)
            stop_process(scheduler, timeout_s=10.0)
    assert cluster.returncode == 0, cluster.stderr + work_log.read_text()
    rows = _rows(tmp_path / "one")
    assert [r["flight"] for r in rows] == list(range(20))
    assert _same(rows, _rows(tmp_path / "two"))
    assert _same(rows, _rows(tmp_path / "dask_out"))
    assert len({r["inertia_scale"] for r in rows}) == 20  # they did differ


def test_a_killed_campaign_resumes_without_redoing_or_losing_a_flight(tmp_path):
    path = _write(tmp_path)
    out = tmp_path / "killed"
    cmd = python_module_command("tools.campaign_cli", [str(path), "--out", str(out),
                                                       "--workers", "1", "--no-plots"])  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + WAIT_S
        while len(list((out / "parts").glob("*.parquet"))) < 5 and time.monotonic() < deadline:
            assert proc.poll() is None, "the campaign ended before it could be killed"
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        stop_process(proc)
    before = {p.name: p.stat().st_mtime_ns for p in (out / "parts").glob("*.parquet")}
    assert 5 <= len(before) < 20
    again = _campaign(path, out)  # without --resume: refused, nothing touched
    assert again.returncode == 2 and "--resume" in again.stderr
    resumed = _campaign(path, out, "--resume", "--workers", "2")
    assert resumed.returncode == 0, resumed.stderr
    assert f"resuming: {len(before)} flights done, {20 - len(before)} to fly" in resumed.stderr
    after = {p.name: p.stat().st_mtime_ns for p in (out / "parts").glob("*.parquet")}
    assert len(after) == 20 and all(after[name] == t for name, t in before.items())
    whole = _campaign(path, tmp_path / "whole", "--workers", "2")
    assert whole.returncode == 0, whole.stderr
    assert _same(_rows(out), _rows(tmp_path / "whole"))


def test_a_campaign_with_crashes_completes_and_counts_them(tmp_path):
    text = CAMPAIGN.replace('inertia_scale = { uniform = [0.7, 1.3] }',
                            'mass_scale = { choice = [1.0, 20.0] }')  # fmt: skip
    run = _campaign(_write(tmp_path, text), tmp_path / "out", "--workers", "2", "--json")
    assert run.returncode == 0, run.stderr
    rows = _rows(tmp_path / "out")
    crashed = [r for r in rows if r["crashed"]]
    assert len(rows) == 20 and crashed
    assert all(r["mass_scale"] == 20.0 for r in crashed)
    summary = __import__("json").loads(run.stdout)
    assert summary["crashed"] == len(crashed) and summary["worst"][0]["crashed"]
    assert summary["worst"][0]["replay"].endswith(f"--only {summary['worst'][0]['flight']}")


def test_ctrl_c_keeps_what_is_done_and_says_how_to_finish(tmp_path):
    """Ctrl-C (SIGINT to the process group, as a terminal sends it): exit 130 within seconds,
    every finished flight kept and merged, and the line that says --resume."""
    path = _write(tmp_path, CAMPAIGN.replace("flights = 20", "flights = 400"))
    out = tmp_path / "out"
    cmd = python_module_command("tools.campaign_cli", [str(path), "--out", str(out),
                                                       "--workers", "2", "--no-plots"])  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + WAIT_S
        while len(list((out / "parts").glob("*.parquet"))) < 3 and time.monotonic() < deadline:
            assert proc.poll() is None, "the campaign ended before Ctrl-C"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        stop_process(proc)
    assert proc.returncode == 130, err
    assert "interrupted: the flights done are kept" in err and "--resume" in err
    parts = len(list((out / "parts").glob("*.parquet")))
    assert 3 <= parts < 400 and len(_rows(out)) == parts


def test_an_unreachable_scheduler_is_a_clear_error(tmp_path):
    port = free_tcp_port()  # nobody listens there
    run = _campaign(_write(tmp_path), tmp_path / "out", "--scheduler", f"tcp://127.0.0.1:{port}")
    assert run.returncode == 1
    assert f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in run.stderr
    assert "Traceback" not in run.stderr


def test_a_gust_drawn_by_a_campaign_reaches_the_plant():
    base = {"mission": "hover", "estimator": "ekf", "mission_params": SHORT}
    calm = fly(spec_from_dict({"campaign": base}), 0)
    gust = {"gust_east_m_s": 3.0, "gust_start_s": 3.0, "gust_duration_s": 1.0}
    gusty = fly(spec_from_dict({"campaign": base, "parameters": gust}), 0)
    assert not gusty["crashed"] and gusty["gust_east_m_s"] == 3.0
    assert gusty["max_err_m"] > 2.0 * calm["max_err_m"], (gusty, calm)  # it pushed


def test_a_remembered_trajectory_gives_the_same_references_and_keeps_them_read_only():
    from offboard.missions import get_mission
    from tools.campaign import RememberedTrajectory

    trajectory = get_mission("paper").trajectory
    remembered = RememberedTrajectory(trajectory, max_kept=3)
    times = [0.0, 5.0, 12.34, 30.0, 12.34, 30.0]
    for t in times:
        got, want = remembered(t), trajectory(t)
        for name in ("p", "v", "a", "jerk", "snap", "yaw", "yaw_rate", "yaw_acc"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
        with pytest.raises(ValueError, match="read-only"):
            got.p[0] = 1.0
    assert remembered(12.34) is remembered(12.34)  # kept: computed once
    assert remembered(30.0) is not remembered(30.0)  # beyond max_kept: computed each time


def test_resume_is_for_the_same_campaign_only(tmp_path):
    """A directory keeps the campaign it was made for: resuming another campaign's directory is
    refused with what to do, and nothing of the first is touched (the store's rule, without a
    flight)."""
    from tools.campaign_run import CampaignStore

    store = CampaignStore(tmp_path / "out")
    store.prepare("flights = 10\n", resume=False)
    (store.parts / "flight-0000001.parquet").write_bytes(b"kept")
    store.prepare("flights = 10\n", resume=True)  # the same file: resumable
    with pytest.raises(ValueError, match=r"holds another campaign .*the same file only"):
        store.prepare("flights = 11\n", resume=True)
    assert (store.dir / "campaign.toml").read_text() == "flights = 10\n"
    assert (store.parts / "flight-0000001.parquet").read_bytes() == b"kept"
    with pytest.raises(ValueError, match="already holds a campaign: --resume"):
        store.prepare("flights = 10\n", resume=False)
    fresh = CampaignStore(tmp_path / "half")
    fresh.parts.mkdir(parents=True)
    (fresh.parts / "flight-0000001.parquet").write_bytes(b"orphan")
    with pytest.raises(ValueError, match=r"no campaign\.toml: not resumable"):
        fresh.prepare("flights = 10\n", resume=True)
