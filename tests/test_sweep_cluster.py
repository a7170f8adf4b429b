"""Sweeps on a LocalCluster of two worker processes: rows, resume, error rows, the CLI."""

from __future__ import annotations

import os
import sys

import cloudpickle
import pandas as pd
import pytest
import typer
from typer.testing import CliRunner

from swarmfield.scenario.load import ScenarioError
from swarmfield.sweep.cli import register
from swarmfield.sweep.cluster import connect
from swarmfield.sweep.driver import run_sweep, sweep_plan
from swarmfield.sweep.spec import SweepSpec, read_spec
from swarmfield.sweep.task import run_one

# The workers receive this module's tasks by value (tests/ is not importable there).
cloudpickle.register_pickle_by_value(sys.modules[__name__])

SPEC = """
base = "paper-circle"
seeds = 2
[set]
duration = 2.0
[[axes]]
key = "avoidance.distance"
values = [-1.0, 5.0, 6.0]
"""


@pytest.fixture(scope="module")
def client():
    with connect(workers=2, dashboard=False, allowed_failures=1) as c:
        yield c


def write(tmp_path, text=SPEC, name="sweep.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_sweep_rows_error_rows_and_resume(tmp_path, client):
    spec = write(tmp_path)
    out = tmp_path / "out"
    res = run_sweep(spec, out, client)
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 6 and res.ran == 6 and res.skipped == 0
    assert list(df.columns[:10]) == [
        "run", "point", "replicate", "avoidance.distance", "seed", "status", "error",
        "warnings", "wall_time_s", "run_key",
    ]  # fmt: skip
    assert df["run"].tolist() == list(range(6)) and df["run_key"].is_unique
    bad = df[df["avoidance.distance"] == -1.0]
    assert (bad["status"] == "error").all() and res.errors == 2
    assert bad["error"].str.startswith("avoidance.distance = -1.0: must be").all()
    good = df[df["status"] == "ok"]
    assert len(good) == 4 and good["min_separation_ft"].notna().all()
    assert good["duration_s"].eq(2.0).all()
    assert df.groupby("point")["seed"].apply(list).map(tuple).nunique() == 1  # shared seeds
    assert (out / "sweep.png").is_file() and (out / "sweep.json").is_file()

    again = run_sweep(spec, out, client)  # the same command again: nothing to do
    assert again.ran == 0 and again.skipped == 6
    pd.testing.assert_frame_equal(again.results, df)

    # rows lost before their commit (e.g. SIGKILL between two chunks) are run again
    chunks = sorted((out / "rows").glob("part-*.parquet"))
    lost = sum(len(pd.read_parquet(c)) for c in chunks[-2:])
    for c in chunks[-2:]:
        c.unlink()
    resumed = run_sweep(spec, out, client)
    assert resumed.ran == lost and len(resumed.results) == 6
    assert resumed.results["run_key"].is_unique
    cols = ["run", "avoidance.distance", "seed", "status", "min_separation_ft"]
    pd.testing.assert_frame_equal(resumed.results[cols], df[cols])  # deterministic runs

    # a wider sweep in the same directory reuses every finished run
    wider = write(tmp_path, SPEC.replace("6.0]", "6.0, 7.0]"), "wider.toml")
    grown = run_sweep(wider, out, client)
    assert grown.ran == 2 and grown.skipped == 6 and len(grown.results) == 8

    # another base refuses the directory
    other = write(tmp_path, SPEC.replace("duration = 2.0", "duration = 3.0"), "other.toml")
    with pytest.raises(ScenarioError, match="of another base scenario"):
        run_sweep(other, out, client)


def test_retry_errors_runs_the_error_rows_again(tmp_path, client):
    out = tmp_path / "out"
    spec = write(tmp_path)
    run_sweep(spec, out, client, plot=False)
    again = run_sweep(spec, out, client, plot=False, retry_errors=True)
    assert again.ran == 2 and len(again.results) == 6 and again.results["run"].is_unique


def dying(config, seed):
    """A task whose run kills its worker process (as a segfault or the OOM killer would)."""
    if config.values.get("avoidance.distance") == 5.5:
        os._exit(1)
    return run_one(config, seed)


def test_a_task_that_kills_its_workers_becomes_an_error_row(tmp_path, client):
    spec = read_spec(
        write(tmp_path, SPEC.replace("-1.0", "5.5").replace("seeds = 2", "seeds = 1")), SweepSpec
    )
    res = run_sweep(spec, tmp_path / "out", client, task=dying, plot=False)
    df = res.results
    assert len(df) == 3 and df["run"].is_unique
    row = df[df["avoidance.distance"] == 5.5].iloc[0]
    assert row["status"] == "error" and row["error"].startswith("KilledWorker:")
    assert (df[df["avoidance.distance"] != 5.5]["status"] == "ok").all()


def test_keep_trajectories_writes_each_run_directory(tmp_path, client):
    spec = write(tmp_path, SPEC.replace("-1.0, ", "").replace("seeds = 2", "seeds = 1"))
    res = run_sweep(spec, tmp_path / "out", client, keep_trajectories=True, plot=False)
    kept = sorted((tmp_path / "out" / "runs").iterdir())
    assert len(kept) == 2 and all((d / "trajectory").is_dir() for d in kept)
    assert sorted(res.results["run_dir"]) == [str(d) for d in kept]


# -- the command ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def app():
    a = typer.Typer()
    register(a)

    @a.callback()
    def _main() -> None:
        pass

    return a


def test_sweep_command_prints_dashboard_progress_and_the_points(tmp_path, app):
    spec = write(tmp_path, SPEC.replace("seeds = 2", "seeds = 1"))
    out = tmp_path / "cli"
    res = CliRunner().invoke(app, ["sweep", str(spec), "--out", str(out), "--workers", "2"])
    assert res.exit_code == 0, res.output
    assert "dask: local cluster of 2 workers; dashboard:" in res.output
    assert "sweep: 3 runs (3 ran, 0 already done, 1 errors)" in res.output
    assert len(pd.read_parquet(out / "results.parquet")) == 3
    assert len(sweep_plan(read_spec(spec, SweepSpec)).runs()) == 3


def test_sweep_command_bad_input_raises_one_line_scenario_errors(tmp_path, app):
    bad = write(tmp_path, SPEC.replace("avoidance.distance", "avoidance.distanse"))
    res = CliRunner().invoke(app, ["sweep", str(bad), "--out", str(tmp_path / "o")])
    assert isinstance(res.exception, ScenarioError)
    assert "did you mean 'avoidance.distance'?" in str(res.exception)
    good = write(tmp_path, SPEC, "good.toml")
    res = CliRunner().invoke(
        app, ["sweep", str(good), "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"]
    )
    assert isinstance(res.exception, ScenarioError)
    assert "--workers: starts a local cluster; not with --scheduler" in str(res.exception)
