"""Determinism (issue 4, item 5): the same scenario and seed give bitwise the same output.

The guarantee is per machine and per library versions; docs/reliability.md says where it ends.
Inside it: two runs write byte-identical chunk files and checkpoints; the cell list gives the
same bits with 1 thread or all; random spawns and events draw from the run's own generator.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from swarmfield import compiled
from swarmfield.record.recorder import committed_files, content_hash, read_manifest
from swarmfield.run import run
from swarmfield.simulation import Simulation

SCENARIO = {
    "name": "determinism",
    "duration": 1.5,
    "dt": 0.01,
    "record_every": 0.05,
    "seed": 3,
    "swarm": {"count": 8, "vehicle": "unicycle", "spawn": {"radius": 12.0}},
    "record": {"chunk_frames": 4},
    "events": [
        {"at": 0.4, "scatter": {"radius": 3.0}},
        {"at": 0.7, "add": {"count": 2, "spawn": {"kind": "uniform_disc", "radius": 5.0}}},
    ],
}


def _files(out):
    names = [p.relative_to(out) for p in committed_files(out, "trajectory")]
    names += [p.relative_to(out) for p in committed_files(out, "reference")]
    names.append(read_manifest(out)["checkpoint"]["file"])
    return {str(n): (out / n).read_bytes() for n in names}


def test_two_runs_write_identical_files(tmp_path):
    a = run(SCENARIO, tmp_path / "a", plots=False).run_dir
    b = run(SCENARIO, tmp_path / "b", plots=False).run_dir
    fa, fb = _files(a), _files(b)
    assert len(fa) == 2 * 8 + 1  # 31 frames in chunks of 4, both datasets, one checkpoint
    assert fa == fb  # byte for byte
    assert (a / "scenario.toml").read_bytes() == (b / "scenario.toml").read_bytes()
    assert content_hash(a) == content_hash(b)
    assert content_hash(a, "reference") == content_hash(b, "reference")


def test_the_content_hash_sees_the_seed_and_not_the_chunking(tmp_path):
    base = run(SCENARIO, tmp_path / "base", plots=False).run_dir
    rechunked = run({**SCENARIO, "record": {"chunk_frames": 7}}, tmp_path / "c", plots=False)
    assert content_hash(rechunked.run_dir) == content_hash(base)
    assert len(committed_files(rechunked.run_dir)) != len(committed_files(base))
    other_seed = run({**SCENARIO, "seed": 4}, tmp_path / "s", plots=False)
    assert content_hash(other_seed.run_dir) != content_hash(base)


pytestmark = pytest.mark.filterwarnings("ignore::swarmfield.FeasibilityWarning")

MIXED_3D = {
    "name": "determinism-3d",
    "dim": 3,
    "duration": 1.0,
    "dt": 0.01,
    "record_every": 0.05,
    "seed": 5,
    "swarm": {
        "groups": [
            {"name": "low", "count": 6, "vehicle": "uav",
             "spawn": {"kind": "uniform_ball", "center": [0.0, 0.0, 0.0], "radius": 12.0}},
            {"name": "high", "count": 5, "vehicle": "point",
             "spawn": {"kind": "uniform_ball", "center": [0.0, 0.0, 5.0], "radius": 12.0},
             "formation": {"d_c": 14.0}},
        ]
    },
    "formation": {"center": [0.0, 0.0, 0.0], "plane_normal": [0.0, 0.5, 0.8660254037844386]},
    "avoidance": {"distance": "auto"},
    "record": {"chunk_frames": 5},
    "events": [
        {"at": 0.3, "remove_group": "high"},
        {"at": 0.5, "add": {"group": "high", "count": 3,
                            "spawn": {"kind": "uniform_ball", "center": [0.0, 0.0, 0.0],
                                      "radius": 4.0}}},
        {"at": 0.7, "scatter": {"radius": 2.0}},
    ],
}  # fmt: skip


def test_mixed_3d_runs_with_group_events_write_identical_files(tmp_path):
    a = run(MIXED_3D, tmp_path / "a", plots=False).run_dir
    b = run(MIXED_3D, tmp_path / "b", plots=False).run_dir
    assert _files(a) == _files(b)
    assert content_hash(a) == content_hash(b)
    other = run({**MIXED_3D, "seed": 6}, tmp_path / "c", plots=False).run_dir
    assert content_hash(other) != content_hash(a)


def _cell_list_state(threads: int) -> np.ndarray:
    numba.set_num_threads(threads)
    sim = Simulation(
        {
            "swarm": {"count": 400, "vehicle": "point", "spawn": {"radius": 30.0}},
            "avoidance": {"algorithm": "celllist"},
            "duration": 1.0,
            "seed": 5,
        }
    )
    sim.step(10)
    return sim.state.x.copy()


def test_cell_list_is_bitwise_the_same_with_any_thread_count(monkeypatch):
    monkeypatch.setattr(compiled, "PARALLEL_MIN", 1)  # the threaded driver for 400 robots
    most = numba.config.NUMBA_NUM_THREADS
    try:
        one = _cell_list_state(1)
        many = _cell_list_state(most)
    finally:
        numba.set_num_threads(most)
    assert one.tobytes() == many.tobytes()


def test_the_neighbour_algorithm_is_where_bitwise_ends():
    def state(algorithm):
        sim = Simulation(
            {
                "swarm": {"count": 300, "vehicle": "point", "spawn": {"radius": 25.0}},
                "avoidance": {"algorithm": algorithm},
                "engine": {"backend": "numpy"},
                "duration": 1.0,
                "seed": 5,
            }
        )
        sim.step(10)
        return sim.state.x

    a, c = state("allpairs"), state("celllist")
    # Same pairs, another summation order: equal to round-off, not (necessarily) bit for bit.
    np.testing.assert_allclose(a, c, rtol=0, atol=1e-9)


@pytest.mark.parametrize("vehicle", ["point", "rc_truck"])
def test_stepping_by_hand_is_deterministic(vehicle):
    sc = {"swarm": {"count": 5, "vehicle": vehicle}, "duration": 1.0, "dt": 0.01, "seed": 9}
    a, b = Simulation(sc), Simulation(sc)
    for _ in range(50):
        a.step()
        b.step()
    assert a.state.x.tobytes() == b.state.x.tobytes()
    assert a.rng.bit_generator.state == b.rng.bit_generator.state
