"""The command line and the Python API, end to end on small runs."""

from __future__ import annotations

import json
import subprocess
import sys

import pandas as pd
import pyarrow.dataset as ds
from typer.testing import CliRunner

import swarmfield as sf
from swarmfield.cli import app

runner = CliRunner()


def test_presets_lists_paper_circle():
    res = runner.invoke(app, ["presets"])
    assert res.exit_code == 0
    assert "paper-circle" in res.output and "Fig. 4" in res.output
    from swarmfield.scenario.load import preset_names

    lines = res.output.strip().splitlines()
    assert len(lines) == len(preset_names())  # one line each, never wrapped
    assert [ln.split()[0] for ln in lines] == preset_names()


def test_validate_ok_and_bad(tmp_path):
    res = runner.invoke(app, ["validate", "paper-circle"])
    assert res.exit_code == 0 and "ok" in res.output
    bad = tmp_path / "bad.toml"
    bad.write_text("[swarm]\ncount = 3\n[formation]\nalpah = 2.0\n")
    res = runner.invoke(app, ["validate", str(bad)])
    assert res.exit_code == 2
    assert "formation.alpah: unknown key; did you mean 'alpha'?" in res.output
    assert "Traceback" not in res.output


def test_run_writes_the_layout_and_reruns_from_its_scenario(tmp_path):
    out = tmp_path / "d"
    res = runner.invoke(
        app,
        [
            "run",
            "paper-circle",
            "--out",
            str(out),
            "--duration",
            "3",
            "--seed",
            "5",
            "--set",
            "swarm.count=6",
        ],
    )
    assert res.exit_code == 0, res.output
    assert str(out) in res.output
    for name in ("scenario.toml", "metrics.json", "formation.png", "manifest.json"):
        assert (out / name).is_file()
    traj = ds.dataset(out / "trajectory").to_table().to_pandas()
    assert len(traj) == 6 * 31 and traj["robot"].nunique() == 6
    assert pd.read_parquet(out / "reference")["t"].tolist()[:2] == [0.0, 0.1]
    m = json.loads((out / "metrics.json").read_text())
    assert m["scenario"] == "paper-circle" and m["duration_s"] == 3.0
    again = tmp_path / "e"
    res = runner.invoke(app, ["run", str(out / "scenario.toml"), "--out", str(again)])
    assert res.exit_code == 0, res.output
    a = pd.read_parquet(out / "trajectory").sort_values(["t", "robot"]).reset_index(drop=True)
    b = pd.read_parquet(again / "trajectory").sort_values(["t", "robot"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)


def test_bad_override_exits_2_with_one_line():
    res = runner.invoke(app, ["run", "--set", "formation.d_c=-1", "--out", "/tmp/never"])
    assert res.exit_code == 2
    assert "formation.d_c = -1: must be > 0" in res.output
    assert len(res.output.strip().splitlines()) == 1


def test_python_m_swarmfield():
    res = subprocess.run(
        [sys.executable, "-m", "swarmfield", "presets"], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0 and "paper-circle" in res.stdout


def test_api_simulate_and_step(tmp_path):
    result = sf.simulate("paper-circle", tmp_path / "r", overrides=["duration=2"], plots=False)
    df = result.to_pandas()
    assert {"t", "robot", "x", "y", "heading", "speed", "alive"} <= set(df.columns)
    res = result.plot()
    assert len(res.lines) >= 10 and res.figure is not None
    saved = result.save(tmp_path / "copy")
    assert (saved / "trajectory").is_dir()
    sim = sf.Simulation({"swarm": {"count": 4, "vehicle": "point"}, "duration": 1.0})
    sim.step(10)
    assert sim.t == 0.1 and len(sim.frame()) == 4
    assert sf.load_scenario("paper-circle").swarm.n == 10
