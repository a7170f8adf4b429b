"""The benchmark harness runs (it is not part of CI otherwise): every case kind on a tiny
swarm, the peers step the same swarm as the fused step, the plan names only known cases."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from swarmfield import engine
from swarmfield.simulation import Simulation

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

import baselines  # noqa: E402
import cases  # noqa: E402
import run as bench_run  # noqa: E402

# The benchmark swarms are dense on purpose (~20 neighbours in the cut-off).
pytestmark = pytest.mark.filterwarnings(
    "ignore::swarmfield.scenario.feasibility.FeasibilityWarning"
)


@pytest.mark.parametrize(
    ("impl", "vehicle"),
    [
        ("fused", "rc_truck"),
        ("fused", "mixed"),
        ("fused", "uav"),
        ("numpy", "point"),
        ("ckdtree", "rc_truck"),
        ("python", "point"),
    ],
)
def test_scaling_case_reports_a_rate(impl, vehicle):
    r = cases.case_scaling({"n": 60, "vehicle": vehicle, "impl": impl, "steps": 2})
    assert r["robot_steps_per_s"] > 0 and np.isfinite(r["ns_per_robot_step"])


def test_swarm_scenarios_have_the_named_shape():
    mixed = Simulation(cases.swarm_scenario(90, "mixed"))
    assert mixed.model.group_names == tuple(name for name, _, _ in cases.MIXED)
    assert np.bincount(mixed.state.group).tolist() == [30, 30, 30]
    uav = Simulation(cases.swarm_scenario(50, "uav"))
    assert uav.model.dim == 3 and uav.state.positions.shape == (50, 3)


@pytest.mark.parametrize("vehicle", ["point", "rc_truck"])
@pytest.mark.parametrize("peer", ["python", "ckdtree"])
def test_peers_step_the_same_swarm_as_the_fused_step(vehicle, peer):
    """A benchmark against a peer is only fair if the peer computes the same step."""
    sim = Simulation(cases.swarm_scenario(40, vehicle, radius=6.0))
    fused = replace(sim.model, backend="numba")
    s = sim.state
    one = baselines.python_loop_step if peer == "python" else baselines.ckdtree_step
    for _ in range(3):
        want, _ = engine.step(fused, s)
        got = one(sim.model, s)
        np.testing.assert_allclose(got.x, want.x, rtol=1e-9, atol=1e-9)
        s = want


def test_plan_names_only_known_cases_and_targets_read_them():
    for quick in (True, False):
        for spec in bench_run.plan(quick):
            assert spec["case"] in cases.CASES
    fake = [
        {"spec": {"case": "scaling", "impl": "fused", "vehicle": v, "n": n},
         "result": {"robot_steps_per_s": rate, "ns_per_robot_step": 1e9 / rate,
                    "peak_rss_mib": 100.0}}
        for v, n, rate in (("rc_truck", 100_000, 4e6), ("mixed", 100_000, 3.0e6),
                           ("uav", 100_000, 2.6e6), ("rc_truck", 1_000_000, 3.4e6))
    ]  # fmt: skip
    t = bench_run.targets(fake, {})
    assert t["rc_truck_1e5_robot_steps_per_s"]["met"]
    assert not t["mixed_1e5_over_rc_truck"]["met"]  # 0.75 < 0.8
    assert t["uav_3d_1e5_robot_steps_per_s"]["met"]
    assert not t["rc_truck_1e5_simd_goal"]["met"]  # 4e6 < 1e7
    assert not t["rc_truck_1e6_over_1e5_simd_goal"]["met"]  # 0.85 < 0.9


def test_step_parts_and_transcendentals_report_positive_costs():
    parts = cases.case_step_parts({"n": 500, "repeats": 1, "steps": 2})
    for key in ("build_ns", "rows_ns", "serial_step_ns", "bytes_per_robot_step"):
        assert parts[key] > 0
    assert parts["pairs_within_rc_per_robot"] > 1  # spawned for ~20 neighbours within r_c
    t = cases.case_transcendentals({"n": 1000})
    assert all(v > 0 for v in t.values())
    p = cases.case_pair_term({"reps": 20, "repeats": 1})
    assert p["main_form_ns_per_pair"] > 0 and p["any_form_ns_per_pair"] > 0


def test_the_skins_case_times_each_skin():
    r = cases.case_skins({"n": 4100, "warm_steps": 2, "skins": [0, "auto"], "repeats": 1})
    assert r["cut_off_ft"] > 0
    assert set(r["ns_per_robot_step"]) == {"0", "auto"}
    assert all(v > 0 for v in r["ns_per_robot_step"].values())


def test_the_calls_memory_case_reports_each_call():
    for chain in (False, True):
        r = cases.case_calls_memory({"n": 300, "calls": 3, "steps": 2, "chain": chain})
        assert len(r["rss_mib"]) == len(r["hwm_mib"]) == 3
        assert all(0 < a <= b for a, b in zip(r["rss_mib"], r["hwm_mib"], strict=True))
        assert r["hwm_mib"] == sorted(r["hwm_mib"])  # a peak never falls


def test_the_neighbour_list_case_sums_what_the_cell_sweep_sums():
    """The neighbour-list case times the step's own list parts; its numbers mean something
    only if the list's sweep finds every pair the cell sweep finds: the same sums up to the
    order of the additions."""
    r = cases.case_neighbour_list({"n": 3000, "steps": 3, "skins": [0.0, 1.0], "repeats": 1})
    assert r["largest_move_per_step_ft"] > 0
    for skin, s in r["skins"].items():
        assert s["largest_difference_from_the_cell_sweep"] < 1e-12, (skin, s)
        assert s["listed_pairs_per_robot"] > 5  # spawned for ~10 pairs per robot within r_c
        assert s["list_sweep_ns"] > 0 and s["rebuild_ns"] > 0
    assert r["skins"]["1.0"]["listed_pairs_per_robot"] > r["skins"]["0.0"]["listed_pairs_per_robot"]


def test_the_hot_loops_vectorise(tmp_path):
    """The per-robot pass and the pair terms compile to instructions on vectors of doubles,
    with no transcendental function called one value at a time (read from the optimised LLVM
    IR, in an empty numba cache: a function loaded from the cache has no IR). A change that
    stops either loop vectorising (a branch, a call, a tuple indexed at run time) fails here.
    """
    import json
    import os
    import subprocess

    spec = json.dumps({"case": "vectorisation", "cache": "cold"})
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    proc = subprocess.run(
        [sys.executable, str(Path(cases.__file__)), spec],
        capture_output=True, text=True, env=env, check=True,
    )  # fmt: skip
    result = json.loads(proc.stdout.strip().splitlines()[-1])["result"]
    assert all(isinstance(v, dict) for k, v in result.items() if "(" in k), result
    from llvmlite import binding

    # with AVX-512, 8 lanes of float64 (swarmfield._scratch.wide_vectors), else at least 2
    avx512 = "+avx512f" in binding.get_host_cpu_features().flatten().split(",")
    for name in ("lanes.batch", "sweep.flush", "verlet.list_layer"):
        (fn,) = [v for k, v in result.items() if k.startswith(name)]
        assert fn["widest_vector"] >= (8 if avx512 else 2), (name, fn)
        assert fn["vector_double_instructions"] > 100, (name, fn)
        assert sum(fn["scalar_calls"].values()) == 0, (name, fn)
    # a truck swarm's step compiles no other vehicle model (numba prunes their branches on
    # the type of tb.models; before, all four were compiled, ≈ 1 s of a first run)
    assert result["vehicle_models_compiled"] == ["truck_step_row"], result
