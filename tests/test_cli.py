"""The command line and the Python API, end to end on small runs.

Every call is checked for what it did (files written and their contents, the lines printed),
not only for its exit status.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import warnings

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pytest
from synthetic_runs import write_run
from typer.testing import CliRunner

import swarmfield as sf
from swarmfield.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A real 3 s run of six robots (with its manifest, plots and metrics)."""
    out = tmp_path_factory.mktemp("cli") / "run"
    sf.simulate("paper-circle", out, overrides=["duration=3", "swarm.count=6"], plots=False)
    return out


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
    assert res.exit_code == 0
    assert (
        res.output.strip() == "paper-circle: ok (10 robots, 6000 steps of 0.01 s, mode corrected)"
    )
    bad = tmp_path / "bad.toml"
    bad.write_text("[swarm]\ncount = 3\n[formation]\nalpah = 2.0\n")
    res = runner.invoke(app, ["validate", str(bad)])
    assert res.exit_code == 2
    assert "formation.alpah: unknown key; did you mean 'alpha'?" in res.output
    assert "Traceback" not in res.output


def test_run_writes_the_layout_and_reruns_from_its_scenario(tmp_path):
    out = tmp_path / "d"
    args = ["run", "paper-circle", "--out", str(out), "--duration", "3", "--seed", "5"]
    res = runner.invoke(app, [*args, "--set", "swarm.count=6"])
    assert res.exit_code == 0, res.output
    assert res.output.startswith(f"paper-circle: wrote {out} in ")
    m = json.loads((out / "metrics.json").read_text())
    assert f"final_ring_radius_mean_ft = {m['final_ring_radius_mean_ft']:.3f}" in res.output
    for name in ("scenario.toml", "metrics.json", "formation.png", "manifest.json"):
        assert (out / name).is_file()
    traj = ds.dataset(out / "trajectory").to_table().to_pandas()
    assert len(traj) == 6 * 31 and traj["robot"].nunique() == 6
    assert pd.read_parquet(out / "reference")["t"].tolist()[:2] == [0.0, 0.1]
    assert m["scenario"] == "paper-circle" and m["duration_s"] == 3.0
    assert sf.load_scenario(out / "scenario.toml").seed == 5
    again = tmp_path / "e"
    res = runner.invoke(app, ["run", str(out / "scenario.toml"), "--out", str(again)])
    assert res.exit_code == 0, res.output
    assert f"wrote {again} in " in res.output
    a = pd.read_parquet(out / "trajectory").sort_values(["t", "robot"]).reset_index(drop=True)
    b = pd.read_parquet(again / "trajectory").sort_values(["t", "robot"]).reset_index(drop=True)
    pd.testing.assert_frame_equal(a, b)


def test_bad_override_exits_2_with_one_line():
    res = runner.invoke(app, ["run", "--set", "formation.d_c=-1", "--out", "/tmp/never"])
    assert res.exit_code == 2
    assert "formation.d_c = -1: must be > 0" in res.output
    assert len(res.output.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (
            ["run", "--durtion", "3"],
            "error: no such option: --durtion (see `swarmfield run --help`)",
        ),
        (["run", "--count", "3"], "error: no such option: --count (see `swarmfield run --help`)"),
        (["run", "--duration", "abc"], "error: --duration 'abc': not a number"),
        (["run", "--seed", "1.5"], "error: --seed '1.5': not an integer"),
        (["validate"], "error: missing argument 'file'"),
        (["field", "paper-circle"], "error: missing option '--out'"),
        (["animate", "/no/such/dir"], "error: /no/such/dir: no such directory"),
        (["rn"], "error: no such command 'rn'"),
    ],
)
def test_usage_errors_are_one_plain_line_and_status_2(args, line):
    res = runner.invoke(app, args)
    assert res.exit_code == 2
    assert res.stdout == ""
    assert len(res.stderr.splitlines()) == 1 and res.stderr.startswith(line)
    assert not set("╭╮│╰╯") & set(res.stderr) and "Usage:" not in res.stderr
    if "option:" in line:
        assert "did you mean" not in res.stderr.lower() and "--out" not in res.stderr


def test_version():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.stdout == f"swarmfield {sf.__version__}\n"


def test_swarmfield_warnings_are_one_plain_line(tmp_path, monkeypatch):
    import swarmfield.scenario.load as load

    original = load.load_scenario

    def warn_then_load(*args, **kwargs):
        warnings.warn(
            "the band is too short\n  for this swarm", sf.FeasibilityWarning, stacklevel=2
        )
        return original(*args, **kwargs)

    monkeypatch.setattr(load, "load_scenario", warn_then_load)
    png = tmp_path / "f.png"
    for args in (["validate", "paper-circle"], ["field", "paper-circle", "--out", str(png)]):
        res = runner.invoke(app, args)
        assert res.exit_code == 0, res.output
        assert res.stderr == "warning: the band is too short for this swarm\n"
    assert png.is_file()


def test_a_real_feasibility_warning_reaches_the_user():
    over = ["--set", "swarm.count=2000", "--set", "avoidance.distance=3"]
    res = runner.invoke(app, ["validate", "paper-circle", *over])
    assert res.exit_code == 0 and "ok (2000 robots" in res.stdout
    (line,) = res.stderr.splitlines()
    assert line.startswith("warning: 2000 robots at avoidance.distance = 3 ft")
    assert ".py:" not in line


def test_python_m_swarmfield():
    res = subprocess.run(
        [sys.executable, "-m", "swarmfield", "presets"], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 0 and "paper-circle" in res.stdout
    res = subprocess.run(
        [sys.executable, "-m", "swarmfield", "run", "--bogus"], capture_output=True, text=True
    )
    assert res.returncode == 2
    assert res.stderr == "error: no such option: --bogus (see `swarmfield run --help`)\n"


def test_animate_and_view_commands(tmp_path):
    from PIL import Image

    d = write_run(tmp_path / "syn", n=5, frames=21, dim=3, groups=["a", "b", "a", "b", "a"])
    res = runner.invoke(app, ["animate", str(d), "--frames", "8", "--dpi", "40", "--fps", "5"])
    assert res.exit_code == 0, res.output
    gif = d / "animation.gif"
    assert res.stdout.startswith(f"wrote {gif} (")
    with Image.open(gif) as im:
        assert im.n_frames == 8 and im.info["duration"] == 200
    mp4 = tmp_path / "a.mp4"
    res = runner.invoke(app, ["animate", str(d), "-o", str(mp4), "--frames", "6", "--dpi", "40"])
    assert res.exit_code == 0 and mp4.read_bytes()[4:8] == b"ftyp"
    res = runner.invoke(app, ["animate", str(d), "--format", "gif", "-o", str(tmp_path / "b.mp4")])
    assert res.exit_code == 2 and "a .mp4 file, but --format is gif" in res.stderr
    res = runner.invoke(app, ["view", str(d), "--out", str(tmp_path / "v.html")])
    assert res.exit_code == 0 and f"wrote {tmp_path / 'v.html'}" in res.stdout
    page = (tmp_path / "v.html").read_text()
    assert '"is3d":true' in page and '"groups":["a","b"]' in page
    res = runner.invoke(app, ["view", str(tmp_path)])
    assert res.exit_code == 2 and "not a swarmfield run directory" in res.stderr


def test_animate_and_view_a_real_run(small_run, tmp_path):
    from PIL import Image

    res = runner.invoke(app, ["animate", str(small_run), "-o", str(tmp_path / "r.gif")])
    assert res.exit_code == 0, res.output
    with Image.open(tmp_path / "r.gif") as im:
        assert im.n_frames == 31  # every recorded frame: fewer than --frames
    res = runner.invoke(app, ["view", str(small_run)])
    assert res.exit_code == 0, res.output
    page = (small_run / "viewer.html").read_text()
    assert '"name":"paper-circle"' in page and '"recorded_frames":31' in page
    from io import BytesIO

    from swarmfield.viz.notebook import result_png

    png = result_png(sf.Result(small_run), dpi=50)  # what a notebook shows for a Result
    with Image.open(BytesIO(png)) as im:
        assert im.format == "PNG" and im.size == (300, 300)  # the 6 in × 6 in formation plot


# -- the progress bar: on a terminal only -----------------------------------------------------

RUN = ["run", "paper-circle", "--no-plots", "--force", "--duration"]


def _in_pty(args: list[str]) -> str:
    """Run ``python -m swarmfield ARGS`` with stdout and stderr on a pseudo-terminal; return
    everything it wrote."""
    import pty

    leader, follower = pty.openpty()
    env = dict(os.environ, TERM="xterm-256color", COLUMNS="120")
    proc = subprocess.Popen(
        [sys.executable, "-m", "swarmfield", *args],
        stdin=subprocess.DEVNULL,
        stdout=follower,
        stderr=follower,
        env=env,
    )
    os.close(follower)
    chunks = []
    while True:
        try:
            chunk = os.read(leader, 65536)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        chunks.append(chunk)
    os.close(leader)
    assert proc.wait(timeout=120) == 0
    return b"".join(chunks).decode(errors="replace")


def _plain(text: str) -> str:
    """``text`` without terminal control sequences."""
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", text)


def test_progress_bar_on_a_terminal(tmp_path):
    raw = _in_pty([*RUN, "600", "--out", str(tmp_path / "r")])  # 10 min simulated, ≈ 1 s
    text = _plain(raw)
    assert re.search(r"paper-circle [━╸╺ ]+ [0-9.]+ / 600\.0 s simulated", text), text
    assert "\x1b[" in raw  # drawn in place on the terminal
    assert f"paper-circle: wrote {tmp_path / 'r'} in " in text


def test_no_progress_bar_in_a_pipe_or_with_quiet(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "swarmfield", *RUN, "600", "--out", str(tmp_path / "p")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0
    assert res.stderr == "" and res.stdout.startswith(f"paper-circle: wrote {tmp_path / 'p'}")
    assert "simulated" not in res.stdout and "\x1b" not in res.stdout and "\r" not in res.stdout
    text = _plain(_in_pty([*RUN, "20", "--quiet", "--out", str(tmp_path / "q")]))
    assert "simulated" not in text and f"wrote {tmp_path / 'q'}" in text


def test_progress_shows_simulated_time_speed_and_eta():
    from io import StringIO

    from rich.console import Console

    from swarmfield.cli import RunProgress

    wall = iter([100.0, 102.0, 103.0])  # wall-clock readings (s) at each call
    console = Console(file=StringIO(), force_terminal=True, width=120)
    with RunProgress("demo", console=console, clock=lambda: next(wall)) as bar:
        bar(0.0, 200.0)
        assert bar.task.fields["eta"] == "ETA …"  # no speed before any time has passed
        bar(50.0, 200.0)  # 50 s simulated in 2 s: × 25, 150 s left: 6 s
        assert bar.task.completed == 50.0 and bar.task.total == 200.0
        assert bar.task.fields == {
            "sim": "50.0 / 200.0 s simulated",
            "rate": "× 25.0 real time",
            "eta": "ETA 0:00:06",
        }
        bar(200.0, 200.0)
        assert bar.task.fields["eta"] == "writing results"


# -- the Python API ----------------------------------------------------------------------------


def test_api_simulate_and_step(tmp_path):
    result = sf.simulate("paper-circle", tmp_path / "r", overrides=["duration=2"], plots=False)
    df = result.to_pandas()
    assert {"t", "robot", "x", "y", "heading", "speed", "alive"} <= set(df.columns)
    res = result.plot()
    paths = {
        r: g.sort_values("t")[["x", "y"]].to_numpy() for r, g in df[df["alive"]].groupby("robot")
    }
    drawn = [np.column_stack(ln.get_data()) for ln in res.lines[: len(paths)]]
    for want, got in zip(paths.values(), drawn, strict=True):
        np.testing.assert_allclose(got, want)  # one line per robot: its recorded path
    assert res.figure.axes == [res.axes]
    saved = result.save(tmp_path / "copy")
    pd.testing.assert_frame_equal(sf.Result(saved).to_pandas(), df)
    sim = sf.Simulation({"swarm": {"count": 4, "vehicle": "point"}, "duration": 1.0})
    sim.step(10)
    assert sim.t == 0.1 and len(sim.frame()) == 4
    assert sf.load_scenario("paper-circle").swarm.n == 10


def test_the_command_does_not_load_the_compiler_before_it_needs_it():
    # `swarmfield --version` or `--help` need neither numba nor scipy; a scenario module that
    # imported the fields at its top made every command pay for both (0.8 s instead of 0.25).
    code = (
        "import sys, swarmfield.cli;"
        "assert 'numba' not in sys.modules and 'scipy.optimize' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
