"""Crash and resume beyond point robots: RC trucks and unicycles, a moving path and events
interrupted between them, and every way a run directory can be damaged — each refused with
one line naming the problem, with nothing in the directory deleted."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from helpers import ReferenceRun, SigintAt, interrupt_and_resume, tree_state
from typer.testing import CliRunner

from swarmfield import run as run_module
from swarmfield.cli import app
from swarmfield.record.recorder import read_manifest
from swarmfield.run import OutputDirError, RunInterrupted, run

TRUCKS = """\
name = "trucks-on-a-path"
duration = 1.2
dt = 0.01
record_every = 0.02
seed = 5
[swarm]
count = 6
vehicle = "rc_truck"
spawn = { kind = "ring", radius = 12.0 }
[formation]
alpha = 2.3979
beta = 0.0953
d_c = 12.0
alpha_in = 30.0
circulate = "none"
[path]
waypoints = [[0.0, 0.0], [20.0, 0.0], [20.0, 20.0]]
speed = 4.0
lead = 5.0
[[obstacles]]
center = [10.0, 8.0]
radius = 1.0
[record]
chunk_frames = 4
[[events]]
at = 0.3
scatter = { radius = 2.0 }
[[events]]
at = 0.5
remove = [2]
[[events]]
at = 0.7
add = { count = 2, spawn = { kind = "ring", radius = 15.0 } }
[[events]]
at = 0.9
set = { "formation.d_c" = 10.0, "path.waypoints" = [[20.0, 0.0], [0.0, 0.0]] }
"""

UNICYCLES = """\
name = "unicycles"
duration = 1.0
dt = 0.02
record_every = 0.04
seed = 9
[swarm]
count = 7
vehicle = "unicycle"
spawn = { kind = "uniform_disc", radius = 14.0 }
[avoidance]
distance = "auto"
[record]
chunk_frames = 3
[[events]]
at = 0.4
remove = [0, 5]
[[events]]
at = 0.6
set = { "formation.circulate" = "cw", "formation.d_c" = 8.0 }
"""


@pytest.fixture(scope="module")
def trucks(tmp_path_factory) -> ReferenceRun:
    return ReferenceRun(tmp_path_factory.mktemp("trucks"), TRUCKS)


@pytest.fixture(scope="module")
def unicycles(tmp_path_factory) -> ReferenceRun:
    return ReferenceRun(tmp_path_factory.mktemp("unicycles"), UNICYCLES)


# -- resume with other vehicles, a moving path and events -------------------------------------


@pytest.mark.parametrize("steps", [{10}, {24, 50}, {88}], ids=str)
def test_trucks_on_a_path_with_events_resume_bitwise(tmp_path, trucks, monkeypatch, steps):
    """Interrupted before the events, between them (twice), and after the path changed."""
    out = tmp_path / "run"
    interrupt_and_resume(monkeypatch, trucks.scenario, out, steps)
    trucks.assert_same(out, same_chunks=False)
    ref = trucks.table.to_pandas()
    assert ref.robot.nunique() == 8 and not ref[ref.robot == 2].alive.iloc[-1]


@pytest.mark.parametrize("step", [16, 36], ids=str)
def test_unicycles_with_events_resume_bitwise(tmp_path, unicycles, monkeypatch, step):
    out = tmp_path / "run"
    monkeypatch.setattr(run_module, "Recorder", SigintAt({step}))
    with pytest.raises(RunInterrupted):
        run(unicycles.scenario, out, plots=False)
    monkeypatch.undo()
    run(out=out, resume=True, plots=False)
    unicycles.assert_same(out, same_chunks=False)


KILL_AT = textwrap.dedent(
    """
    import os, signal, sys
    real, seen, nth = os.replace, {"n": 0}, int(sys.argv[1])
    def replace(src, dst):
        real(src, dst)
        if str(dst).endswith("manifest.json"):
            seen["n"] += 1
            if seen["n"] == nth:
                os.kill(os.getpid(), signal.SIGKILL)
    os.replace = replace
    from swarmfield.cli import main
    sys.argv = ["swarmfield", "run", *sys.argv[2:]]
    main()
    """
)


def _killed_at_commit(ref: ReferenceRun, out, commit: int) -> None:
    """Run ``ref``'s scenario into ``out`` in a child SIGKILLed right after its n-th commit."""
    args = [str(ref.scenario), "--out", str(out), "--no-plots"]
    res = subprocess.run(
        [sys.executable, "-c", KILL_AT, str(commit), *args], capture_output=True, timeout=300
    )
    assert res.returncode == -signal.SIGKILL, res.stderr


def test_trucks_resume_bitwise_after_sigkill_mid_run(tmp_path, trucks):
    out = tmp_path / "run"
    _killed_at_commit(trucks, out, 6)  # the start + 5 chunks of 4 frames: t <= 0.38 s
    assert read_manifest(out)["frames"] == 20 and not read_manifest(out)["complete"]
    run(out=out, resume=True, plots=False)
    trucks.assert_same(out, same_chunks=True)


# -- a damaged run directory: one line, nothing deleted ---------------------------------------


@pytest.fixture
def interrupted(tmp_path, unicycles, monkeypatch):
    """A unicycle run stopped by SIGINT after 4 chunks (12 frames), with its metrics."""
    out = tmp_path / "run"
    monkeypatch.setattr(run_module, "Recorder", SigintAt({22}))  # the 12th frame (stride 2)
    with pytest.raises(RunInterrupted):
        run(unicycles.scenario, out, plots=False)
    monkeypatch.undo()
    m = read_manifest(out)
    assert m["frames"] == 12 and m["checkpoint"] is not None
    assert (out / "metrics.json").is_file()
    return out


def _refused(out) -> str:
    """Resume ``out``: it must be refused with one line and leave every file as it was."""
    before = tree_state(out)
    with pytest.raises(OutputDirError) as info:
        run(out=out, resume=True, plots=False)
    assert tree_state(out) == before, "a refused resume changed the run directory"
    res = CliRunner().invoke(app, ["run", "--resume", str(out), "--no-plots"])
    assert res.exit_code == 2
    (line,) = res.output.strip().splitlines()
    assert line == f"error: {info.value}"
    assert tree_state(out) == before
    return str(info.value)


def _manifest(out) -> dict:
    return json.loads((out / "manifest.json").read_text())


def _rewrite_manifest(out, m: dict) -> None:
    (out / "manifest.json").write_text(json.dumps(m))


def test_a_corrupt_checkpoint_is_refused(interrupted):
    ck = interrupted / _manifest(interrupted)["checkpoint"]["file"]
    data = bytearray(ck.read_bytes())
    data[len(data) // 2] ^= 0xFF
    ck.write_bytes(bytes(data))
    assert _refused(interrupted) == (
        f"--resume {interrupted}: {ck.relative_to(interrupted)}: checksum mismatch; "
        "the run directory was changed outside swarmfield"
    )


def test_a_truncated_checkpoint_whose_checksum_was_updated_is_refused(interrupted):
    from swarmfield.record.atomic import sha256_file

    m = _manifest(interrupted)
    ck = interrupted / m["checkpoint"]["file"]
    ck.write_bytes(ck.read_bytes()[:200])
    m["checkpoint"]["sha256"] = sha256_file(ck)
    _rewrite_manifest(interrupted, m)
    msg = _refused(interrupted)
    assert msg.startswith(f"--resume {interrupted}: {ck}: cannot read the checkpoint (")


def test_a_missing_checkpoint_is_refused(interrupted):
    ck = interrupted / _manifest(interrupted)["checkpoint"]["file"]
    ck.unlink()
    assert _refused(interrupted) == (
        f"--resume {interrupted}: {ck.relative_to(interrupted)}: missing; "
        "the run directory was changed outside swarmfield"
    )


@pytest.mark.parametrize(
    ("text", "why"),
    [
        (
            '{"format": "swarmfield-run/1", "datasets": ',
            "not a readable manifest (JSONDecodeError)",
        ),
        (
            '{"format": "swarmfield-run/1", "datasets": 3}',
            "not a swarmfield run manifest (malformed)",
        ),
        ('{"format": "other/1"}', "not a swarmfield run manifest"),
        ("[1, 2]", "not a swarmfield run manifest"),
    ],
    ids=["truncated", "malformed", "foreign", "a-list"],
)
def test_a_malformed_manifest_is_refused(interrupted, text, why):
    (interrupted / "manifest.json").write_text(text)
    assert _refused(interrupted) == f"--resume {interrupted}: {interrupted}/manifest.json: {why}"


def test_a_missing_chunk_is_refused(interrupted):
    (interrupted / "reference" / "part-000001.parquet").unlink()
    assert _refused(interrupted) == (
        f"--resume {interrupted}: reference/part-000001.parquet: missing; "
        "the run directory was changed outside swarmfield"
    )


def test_chunks_without_a_checkpoint_are_refused(interrupted):
    m = _manifest(interrupted)
    m["checkpoint"] = None
    _rewrite_manifest(interrupted, m)
    assert _refused(interrupted) == (
        f"--resume {interrupted}: 4 chunks are committed but no checkpoint is named in "
        "manifest.json; the run directory was changed outside swarmfield"
    )
    assert (interrupted / "metrics.json").is_file()  # the metrics of what ran are kept


def test_a_checkpoint_of_another_scenario_is_refused(interrupted, tmp_path, trucks):
    """A checkpoint copied in from a truck run (7 state columns, not the unicycle's 5)."""
    m = _manifest(interrupted)
    truck_ck = trucks.dir / read_manifest(trucks.dir)["checkpoint"]["file"]
    ck = interrupted / m["checkpoint"]["file"]
    ck.write_bytes(truck_ck.read_bytes())
    m["checkpoint"]["sha256"] = read_manifest(trucks.dir)["checkpoint"]["sha256"]
    m["checkpoint"]["step"] = read_manifest(trucks.dir)["checkpoint"]["step"]
    _rewrite_manifest(interrupted, m)
    msg = _refused(interrupted)
    assert msg.startswith(
        f"--resume {interrupted}: {ck}: state columns x, y, heading, speed, current, omega_m, "
        "steer; the scenario's are x, y, heading, speed, turn_rate"
    )


def test_an_intact_interrupted_run_still_resumes(interrupted, unicycles):
    run(out=interrupted, resume=True, plots=False)
    unicycles.assert_same(interrupted, same_chunks=False)
    assert np.isfinite(json.loads((interrupted / "metrics.json").read_text())["duration_s"])
