"""A sweep on a Dask cluster started by hand on loopback survives SIGKILL of a worker process
and of the sweep itself: exactly one row per run, and a rerun adds nothing."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

SPEC = """
base = "paper-circle"
seeds = 3
[[axes]]
key = "avoidance.distance"
values = [4.0, 5.0, 6.0, 6.5]
"""
RUNS = 12
#: The ``swarmfield`` command's sweep, as the main CLI registers it.
DRIVER = (
    "import typer, sys\n"
    "from swarmfield.sweep.cli import register\n"
    "app = typer.Typer()\n"
    "register(app)\n"
    "app.callback()(lambda: None)\n"
    "app(sys.argv[1:])\n"
)


def _dask() -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "dask"]


def _spawn(args: list[str], log: Path) -> subprocess.Popen:
    env = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    with open(log, "ab") as fh:
        return subprocess.Popen(
            args, stdout=fh, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )


def _committed(out: Path) -> int:
    n = 0
    for f in (out / "rows").glob("part-*.parquet"):
        n += len(pd.read_parquet(f))
    return n


def _wait_rows(out: Path, at_least: int, proc: subprocess.Popen, timeout: float = 120.0) -> int:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        n = _committed(out) if (out / "rows").is_dir() else 0
        if n >= at_least:
            return n
        assert proc.poll() is None, "the sweep ended before the kill"
        time.sleep(0.02)
    raise AssertionError(f"fewer than {at_least} rows after {timeout} s")


def _kill(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


@pytest.fixture
def cluster(tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes (no nanny) on 127.0.0.1."""
    from distributed import Client

    sched_file = tmp_path / "scheduler.json"
    log = tmp_path / "cluster.log"
    procs = [
        _spawn(
            [*_dask(), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(sched_file)],
            log,
        )
    ]  # fmt: skip
    try:
        end = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < end:
            time.sleep(0.1)
        for name in ("w0", "w1"):
            procs.append(
                _spawn(
                    [*_dask(), "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                     "--no-nanny", "--host", "127.0.0.1", "--no-dashboard", "--name", name],
                    log,
                )
            )  # fmt: skip
        with Client(scheduler_file=str(sched_file), timeout="60s") as c:
            c.wait_for_workers(2, timeout=60)
        yield sched_file, procs
    finally:
        for p in reversed(procs):
            _kill(p)


def _sweep(spec: Path, out: Path, sched: Path, log: Path) -> subprocess.Popen:
    args = [sys.executable, "-c", DRIVER, "sweep", str(spec), "--out", str(out)]
    return _spawn([*args, "--scheduler", str(sched)], log)


def _rows(out: Path) -> pd.DataFrame:
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == RUNS and df["run"].tolist() == list(range(RUNS))
    assert df["run_key"].is_unique and (df["status"] == "ok").all()
    return df


def test_sigkill_of_the_sweep_then_of_a_worker(tmp_path, cluster):
    sched, procs = cluster
    spec = tmp_path / "sweep.toml"
    spec.write_text(SPEC)
    log = tmp_path / "sweep.log"

    # 1. SIGKILL the sweep itself mid-way; the same command resumes it
    out = tmp_path / "a"
    driver = _sweep(spec, out, sched, log)
    at_kill = _wait_rows(out, 2, driver)
    _kill(driver)
    assert at_kill < RUNS
    committed = _committed(out)
    rerun = _sweep(spec, out, sched, log)
    assert rerun.wait(timeout=180) == 0, log.read_text()[-3000:]
    first = _rows(out)
    assert f"({RUNS - committed} ran, {committed} already done, 0 errors)" in log.read_text()

    # 2. SIGKILL one worker process mid-sweep: Dask reruns its task elsewhere
    from distributed import Client

    out = tmp_path / "b"
    driver = _sweep(spec, out, sched, log)
    at_kill = _wait_rows(out, 2, driver)
    with Client(scheduler_file=str(sched), timeout="30s") as c:
        w0 = next(a for a, w in c.scheduler_info()["workers"].items() if w["name"] == "w0")
        end = time.monotonic() + 30
        while not c.processing().get(w0) and time.monotonic() < end:
            time.sleep(0.01)
        busy = len(c.processing().get(w0, ()))
        _kill(procs[1])  # worker w0, while it runs a task
    assert busy >= 1 and at_kill < RUNS
    assert driver.wait(timeout=180) == 0, log.read_text()[-3000:]
    second = _rows(out)
    cols = ["avoidance.distance", "seed", "min_separation_ft", "time_to_converge_s"]
    pd.testing.assert_frame_equal(first[cols], second[cols])  # same runs, same numbers

    # 3. rerunning it adds nothing
    before = sorted(p.name for p in (out / "rows").iterdir())
    again = _sweep(spec, out, sched, log)
    assert again.wait(timeout=120) == 0
    assert f"({0} ran, {RUNS} already done, 0 errors)" in log.read_text()
    assert sorted(p.name for p in (out / "rows").iterdir()) == before
    pd.testing.assert_frame_equal(_rows(out), second)
