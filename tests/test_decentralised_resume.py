"""Decentralised runs are deterministic and resume bit for bit: with noise, delay and loss on,
a run killed mid-run (SIGKILL, SIGINT) and resumed writes the trajectory (estimates included)
and reference (leader included) of an uninterrupted run; the same seed gives the same bits for
any split of the run into calls, another seed other bits; a run without [sensing] has none of
the sensing state."""

from __future__ import annotations

import random
import signal
import time

import numpy as np
import pytest
from helpers import GatedRun, ReferenceRun, SigintAt

from swarmfield import run as run_module
from swarmfield.record.recorder import content_hash, read_manifest
from swarmfield.run import RunInterrupted, run
from swarmfield.simulation import Simulation

SCENARIO = """\
name = "sensed-resume"
duration = 1.0
dt = 0.01
record_every = 0.01
seed = 5
[swarm]
count = 8
vehicle = "point"
spawn = { kind = "uniform_disc", radius = 10.0 }
[formation]
d_c = 10.0
[sensing]
range = 10.0
noise = 0.2
delay = 0.05
loss = 0.2
center = "estimated"
[leader]
ids = [0, 1]
[record]
chunk_frames = 5
[[events]]
at = 0.3
add = { positions = [[12.0, 0.0]] }
[[events]]
at = 0.55
remove = [0]
"""


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> ReferenceRun:
    return ReferenceRun(tmp_path_factory.mktemp("sensed-resume"), SCENARIO)


def test_the_reference_run_has_the_sensing_columns(reference):
    names = reference.table.column_names
    assert "center_est_x" in names and "center_est_y" in names
    m = read_manifest(reference.dir)
    assert m["layout"] == {"leader": True, "center_est": True}


def test_resume_after_sigkill_is_bitwise_identical(tmp_path, reference):
    rng = random.Random(5)
    for k in range(2):
        out = tmp_path / f"kill-{k}"
        child = GatedRun([str(reference.scenario), "--out", str(out), "--no-plots"], tmp_path)
        child.advance_to(rng.randrange(20, 80))  # of 101 frames: around the two events
        child.go()
        time.sleep(rng.uniform(0.0, 0.02))
        child.proc.kill()
        assert child.finish(timeout=60)[0] == -signal.SIGKILL
        assert not read_manifest(out)["complete"]
        run(out=out, resume=True, plots=False)
        reference.assert_same(out, same_chunks=True)


@pytest.mark.parametrize("step", [12, 33, 56, 71])
def test_resume_after_sigint_is_identical(tmp_path, reference, monkeypatch, step):
    out = tmp_path / "run"
    monkeypatch.setattr(run_module, "Recorder", SigintAt({step}))
    with pytest.raises(RunInterrupted):
        run(reference.scenario, out, plots=False)
    monkeypatch.undo()
    run(out=out, resume=True, plots=False)
    reference.assert_same(out, same_chunks=False)


def test_a_checkpoint_holds_the_estimates_and_the_history(reference):
    ck = reference.dir / read_manifest(reference.dir)["checkpoint"]["file"]
    with np.load(ck, allow_pickle=False) as z:
        n = z["ids"].size
        assert z["est"].shape == (n, 8)
        assert z["history"].shape == (6, n, 3)  # delay 5 steps + the present
        assert z["est_history"].shape == (6, n, 8)


def _stepped(splits: list[int], seed: int = 5) -> Simulation:
    sim = Simulation(SCENARIO_DICT, overrides=[f"seed={seed}"])
    for k in splits:
        sim.step(k)
    return sim


SCENARIO_DICT = {
    "name": "sensed-split",
    "duration": 1.0,
    "dt": 0.01,
    "seed": 5,
    "swarm": {"count": 8, "vehicle": "point", "spawn": {"kind": "uniform_disc", "radius": 10.0}},
    "formation": {"d_c": 10.0},
    "sensing": {"range": 10.0, "noise": 0.2, "delay": 0.05, "loss": 0.2, "center": "estimated"},
    "leader": {"ids": [0, 1]},
    "events": [{"at": 0.55, "remove": [0]}],
}


def _bits(sim: Simulation) -> list[bytes]:
    s = sim.state
    return [a.tobytes() for a in (s.x, s.est, s.history, s.est_history)]


def test_any_split_into_calls_gives_the_same_bits_and_another_seed_others():
    whole = _bits(_stepped([100]))
    assert _bits(_stepped([1] * 100)) == whole
    assert _bits(_stepped([7, 13, 1, 29, 50])) == whole
    assert _bits(_stepped([100])) == whole  # the same seed again
    other = _bits(_stepped([100], seed=6))
    assert all(a != b for a, b in zip(other, whole, strict=True))


def test_the_noise_is_drawn_apart_from_the_run_generator():
    """The sensing noise comes from a counter generator keyed from the seed: a run with noise
    draws its spawn from the run's generator exactly as one without."""
    a = Simulation(SCENARIO_DICT)
    b = Simulation({**SCENARIO_DICT, "sensing": {"range": 10.0}, "leader": None})
    assert a.state.x.tobytes() == b.state.x.tobytes()


def test_without_sensing_there_is_no_sensing_state(tmp_path):
    plain = {k: v for k, v in SCENARIO_DICT.items() if k not in ("sensing", "leader")}
    sim = Simulation(plain)
    sim.step(10)
    assert sim.state.est is None and sim.state.history is None
    res = run(plain, tmp_path / "plain", plots=False)
    ck = res.run_dir / read_manifest(res.run_dir)["checkpoint"]["file"]
    with np.load(ck, allow_pickle=False) as z:
        assert not {"est", "history", "est_history"} & set(z.files)
    again = run(plain, tmp_path / "again", plots=False)
    assert content_hash(again.run_dir) == content_hash(res.run_dir)
