"""Checkpoint and resume: ``run --resume`` after SIGKILL, after a crash at each point of a
chunk's commit, and after SIGINT produces bitwise the trajectory of an uninterrupted run (same
content hash; after SIGKILL even the same chunk files). Kills are gated
(:class:`helpers.GatedRun`) so they land mid-run on any machine; SIGINT is sent at a chosen
step (:class:`helpers.SigintAt`)."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from helpers import GatedRun, ReferenceRun, SigintAt, interrupt_and_resume
from typer.testing import CliRunner

from swarmfield import run as run_module
from swarmfield.cli import app
from swarmfield.record.recorder import Recorder, read_manifest, verify
from swarmfield.run import OutputDirError, RunInterrupted, run

#: ``SWARMFIELD_RESUME_KILLS=20 pytest tests/test_resume.py -s`` for a longer battery.
KILLS = int(os.environ.get("SWARMFIELD_RESUME_KILLS", "3"))
SCENARIO = """\
name = "resume"
duration = 1.0
dt = 0.01
record_every = 0.01
seed = 11
[swarm]
count = 6
vehicle = "point"
spawn = { kind = "uniform_disc", radius = 12.0 }
[record]
chunk_frames = 5
"""


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> ReferenceRun:
    return ReferenceRun(tmp_path_factory.mktemp("resume"), SCENARIO)


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory) -> ReferenceRun:
    """A longer run (301 frames), so that kills spread over many chunks."""
    text = SCENARIO.replace("duration = 1.0", "duration = 3.0")
    return ReferenceRun(tmp_path_factory.mktemp("resume-long"), text)


def test_resume_after_sigkill_is_bitwise_identical(tmp_path, long_reference):
    reference = long_reference
    rng = random.Random(11)
    frames = []
    for k in range(KILLS):
        out = tmp_path / f"kill-{k}"
        child = GatedRun([str(reference.scenario), "--out", str(out), "--no-plots"], tmp_path)
        child.advance_to(rng.randrange(0, 200))  # of 301 frames committed before the kill
        child.go()  # the next chunk: killed while computing or committing it, or after
        time.sleep(rng.uniform(0.0, 0.05))
        child.proc.kill()
        assert child.finish(timeout=60)[0] == -signal.SIGKILL
        frames.append(read_manifest(out)["frames"])
        assert not read_manifest(out)["complete"]
        run(out=out, resume=True, plots=False)
        reference.assert_same(out, same_chunks=True)
    print(f"\nresumed after SIGKILL with {frames} of 301 frames committed: identical")


# A crash exactly at each step of a chunk's commit (chunk 4: frames at steps 20-24, its
# checkpoint holds step 25): the process SIGKILLs itself around the rename of that file.
CRASH = textwrap.dedent(
    """
    import os, signal, sys
    target, when, nth = sys.argv[1], sys.argv[2], int(sys.argv[3])
    real, seen = os.replace, {"n": 0}
    def replace(src, dst):
        hit = str(dst).endswith(target)
        if hit:
            seen["n"] += 1
            hit = seen["n"] == nth
        if hit and when == "before":
            os.kill(os.getpid(), signal.SIGKILL)
        real(src, dst)
        if hit and when == "after":
            os.kill(os.getpid(), signal.SIGKILL)
    os.replace = replace
    from swarmfield.cli import main
    sys.argv = ["swarmfield", "run", *sys.argv[4:]]
    main()
    """
)
POINTS = [
    ("trajectory/part-000004.parquet", "before", 1),  # chunk written aside, not renamed
    ("trajectory/part-000004.parquet", "after", 1),  # trajectory chunk in place, no reference
    ("reference/part-000004.parquet", "after", 1),  # reference in place, no groups chunk
    ("groups/part-000004.parquet", "after", 1),  # the three chunks in place
    ("checkpoint/step-000000000025.npz", "before", 1),  # all chunks in place, no checkpoint
    ("checkpoint/step-000000000025.npz", "after", 1),  # new checkpoint, old manifest
    ("manifest.json", "after", 6),  # chunk 4 committed, the old checkpoint not yet removed
]


@pytest.mark.parametrize(("target", "when", "nth"), POINTS, ids=[f"{w}-{t}" for t, w, _ in POINTS])
def test_resume_after_a_crash_at_each_commit_step(tmp_path, reference, target, when, nth):
    out = tmp_path / "run"
    args = [str(reference.scenario), "--out", str(out), "--no-plots"]
    res = subprocess.run(
        [sys.executable, "-c", CRASH, target, when, str(nth), *args],
        cwd=tmp_path,
        capture_output=True,
        timeout=300,
    )
    assert res.returncode == -signal.SIGKILL, res.stderr
    assert verify(out) == []
    assert read_manifest(out)["frames"] in (20, 25)
    run(out=out, resume=True, plots=False)
    reference.assert_same(out, same_chunks=True)
    assert [p.name for p in (out / "checkpoint").iterdir()] == ["step-000000000100.npz"]
    assert not list(out.rglob(".*.tmp"))


@pytest.mark.parametrize("steps", [{37}, {5, 60}, {99}, {100}], ids=str)
def test_resume_after_sigint_is_identical(tmp_path, reference, monkeypatch, steps):
    out = tmp_path / "run"
    first = interrupt_and_resume(monkeypatch, reference.scenario, out, steps)
    assert first.exit_status == 130
    reference.assert_same(out, same_chunks=False)
    assert (out / "metrics.json").is_file()


def test_cli_resume_after_sigint(tmp_path, reference, monkeypatch):
    out = tmp_path / "run"
    monkeypatch.setattr(run_module, "Recorder", SigintAt({64}))
    args = ["run", str(reference.scenario), "--out", str(out), "--no-plots"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 130
    monkeypatch.undo()
    res = CliRunner().invoke(app, ["run", "--resume", str(out), "--no-plots"])
    assert res.exit_code == 0, res.output
    reference.assert_same(out, same_chunks=False)


EVENTS = SCENARIO.replace('name = "resume"', 'name = "events"') + textwrap.dedent(
    """
    [[events]]
    at = 0.15
    scatter = { radius = 2.0 }
    [[events]]
    at = 0.3
    remove = [1]
    [[events]]
    at = 0.5
    add = { count = 2, spawn = { kind = "ring", radius = 20.0 } }
    [[events]]
    at = 0.7
    set = { "formation.d_c" = 12.0, "avoidance.alpha" = 6.0 }
    """
)


@pytest.mark.parametrize("step", [10, 40, 60, 80], ids=str)
def test_resume_with_events_is_identical(tmp_path_factory, monkeypatch, step):
    ref = _events_reference(tmp_path_factory)
    out = tmp_path_factory.mktemp("events-run") / "run"
    monkeypatch.setattr(run_module, "Recorder", SigintAt({step}))
    with pytest.raises(RunInterrupted):
        run(ref.scenario, out, plots=False)
    monkeypatch.undo()
    run(out=out, resume=True, plots=False)
    ref.assert_same(out, same_chunks=False)


_EVENTS_REF: dict[str, ReferenceRun] = {}


def _events_reference(factory) -> ReferenceRun:
    if "ref" not in _EVENTS_REF:
        _EVENTS_REF["ref"] = ReferenceRun(factory.mktemp("events"), EVENTS)
        traj = __import__("swarmfield").Result(_EVENTS_REF["ref"].dir).trajectory()
        assert traj.robot.nunique() == 8 and not traj[traj.robot == 1].alive.iloc[-1]
    return _EVENTS_REF["ref"]


# -- edge cases -----------------------------------------------------------------------------


def test_resume_a_complete_run_is_a_no_op_that_restores_metrics(tmp_path, reference):
    out = tmp_path / "run"
    run(reference.scenario, out, plots=False)
    before = sorted((p.name, p.stat().st_mtime_ns) for p in (out / "trajectory").iterdir())
    (out / "metrics.json").unlink()  # as if killed between the final commit and the metrics
    run(out=out, resume=True, plots=False)
    after = sorted((p.name, p.stat().st_mtime_ns) for p in (out / "trajectory").iterdir())
    assert before == after and (out / "metrics.json").is_file()
    reference.assert_same(out, same_chunks=True)


def test_resume_before_the_first_chunk_starts_over(tmp_path, reference, monkeypatch):
    out = tmp_path / "run"

    def killed(self):
        raise KeyboardInterrupt  # stands for a kill before the first chunk is committed

    monkeypatch.setattr(Recorder, "flush", killed)
    with pytest.raises(KeyboardInterrupt):
        run(reference.scenario, out, plots=False)
    monkeypatch.undo()
    assert read_manifest(out)["frames"] == 0
    run(out=out, resume=True, plots=False)
    reference.assert_same(out, same_chunks=True)


def test_resume_refuses_a_changed_run_directory(tmp_path, reference, monkeypatch):
    out = tmp_path / "run"
    monkeypatch.setattr(run_module, "Recorder", SigintAt({64}))
    with pytest.raises(RunInterrupted):
        run(reference.scenario, out, plots=False)
    monkeypatch.undo()
    chunk = out / "trajectory" / "part-000002.parquet"
    data = bytearray(chunk.read_bytes())
    data[100] ^= 0xFF
    chunk.write_bytes(bytes(data))
    with pytest.raises(OutputDirError) as info:
        run(out=out, resume=True, plots=False)
    assert str(info.value) == (
        f"--resume {out}: trajectory/part-000002.parquet: checksum mismatch; "
        "the run directory was changed outside swarmfield"
    )


def test_checkpoint_holds_no_pickle_and_the_full_state(tmp_path, reference):
    ck = reference.dir / read_manifest(reference.dir)["checkpoint"]["file"]
    with np.load(ck, allow_pickle=False) as z:
        assert set(z.files) == {
            "format", "step", "ids", "alive", "x", "next_id", "event_index", "rng",
            "group", "dim", "columns", "groups",
        }  # fmt: skip
        assert all(z[k].dtype != object for k in z.files)
        assert str(z["format"]) == "swarmfield-checkpoint/2"
        assert int(z["step"]) == 100
        assert int(z["dim"]) == 2 and z["group"].tolist() == [0] * z["ids"].size
        assert z["columns"].tolist() == ["x", "y", "heading", "speed"]  # the point vehicle
        assert z["groups"].tolist() == ["default"]
        assert '"bit_generator": "PCG64"' in str(z["rng"])
