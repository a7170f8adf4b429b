"""The engine: the command against the oracle, state bookkeeping, time, the paper's ring."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import oracles as O
import pandas as pd
import pytest

from swarmfield.run import run
from swarmfield.simulation import Simulation


@pytest.mark.kernel
@pytest.mark.filterwarnings("ignore::swarmfield.FeasibilityWarning")
@pytest.mark.parametrize("algorithm", ["allpairs", "celllist"])
@pytest.mark.parametrize("backend", ["numba", "numpy"])
def test_command_equals_the_oracle(algorithm, backend):
    """Simulation.evaluate (eq. (15)/(16)) against the oracle, with lost robots, obstacles and
    an attractive point; the exact sum (tol 0) to rounding, the cut-off within N·tol."""
    tol = 0.0 if algorithm == "allpairs" else 1e-12
    sim = Simulation(
        "paper-circle",
        overrides=[
            "swarm.count=40",
            f'avoidance.algorithm="{algorithm}"',
            f"avoidance.tol={tol}",
            "obstacles=[{center=[3.0, 4.0], radius=1.0}, {center=[-8.0, 0.0], radius=2.0}]",
            "attraction.point=[20.0, 5.0]",
            f'engine.backend="{backend}"',
        ],
    )
    sim.step(30)
    sim.state.alive[[3, 17]] = False  # lost robots neither feel nor exert forces
    u, diag = sim.evaluate()
    s = sim.state
    want = O.command(sim.model, s.positions, s.alive, sim.reference(), s.group)
    np.testing.assert_allclose(u, want, rtol=1e-10, atol=1e-13 + 40 * tol)
    assert np.all(u[~s.alive] == 0.0)
    assert np.abs(want).max() > 0.5
    _, nearest, clearance = O.command_terms(sim.model, s.positions, s.alive, sim.reference())
    np.testing.assert_allclose(diag.clearance, clearance, rtol=1e-12)
    ok = np.isfinite(diag.nearest)
    np.testing.assert_allclose(diag.nearest[ok], nearest[ok], rtol=1e-12)
    assert np.all(np.isinf(diag.nearest[~s.alive]))


@pytest.mark.kernel
def test_vehicle_step_is_row_independent():
    """Stepping the swarm equals stepping each robot alone (no hidden coupling)."""
    sim = Simulation("paper-circle")
    sim.step(10)
    u, _ = sim.evaluate()
    veh = sim.model.vehicle
    whole = veh.step(sim.state.x, u, sim.model.dt)
    for i in range(sim.state.n):
        np.testing.assert_array_equal(
            veh.step(sim.state.x[i : i + 1], u[i : i + 1], 0.01)[0], whole[i]
        )


def test_same_seed_is_bitwise_identical_and_other_seed_differs():
    a = Simulation("paper-circle", overrides=["seed=7"])
    b = Simulation("paper-circle", overrides=["seed=7"])
    c = Simulation("paper-circle", overrides=["seed=8"])
    for s in (a, b, c):
        s.step(300)
    assert a.state.x.tobytes() == b.state.x.tobytes()
    assert a.state.x.tobytes() != c.state.x.tobytes()


@pytest.mark.kernel
def test_lost_robots_are_frozen_and_ids_stable():
    sim = Simulation("paper-circle")
    sim.step(5)
    sim.remove(2)
    before = sim.state.x[2].copy()
    sim.step(20)
    np.testing.assert_array_equal(sim.state.x[2], before)
    np.testing.assert_array_equal(sim.state.ids, np.arange(10))
    assert not sim.state.alive[2] and sim.state.alive.sum() == 9
    ids = sim.add([[25.0, 0.0]])
    assert ids.tolist() == [10] and sim.state.ids[-1] == 10 and sim.state.alive[-1]


def test_time_is_the_step_count_times_dt_never_accumulated():
    sim = Simulation("paper-circle", overrides=["dt=0.003", "duration=10.0", "record_every=0.003"])
    total = 0.0
    for _ in range(1000):
        sim.step(1)
        total += 0.003
    assert sim.state.step == 1000
    assert sim.t == 1000 * 0.003  # one multiplication: 3.0 exactly as float64 rounds it
    assert total != sim.t  # 1000 additions of 0.003 drift: the time is not accumulated
    sim.step(7)
    assert sim.t == 1007 * 0.003


def test_auto_avoidance_distance_follows_live_count():
    sim = Simulation("paper-circle", overrides=['avoidance.distance="auto"'])
    f = sim.model.groups[0].auto_fraction
    r = O.ring_radius(sim.model.formation)
    for n in (2, 8, 10, 37):
        assert sim.model.avoidance_distance(n) == pytest.approx(f * 2 * r * math.sin(math.pi / n),
                                                                rel=1e-10)  # fmt: skip
    d10 = sim.model.avoidance_distance(10)
    assert 5.0 < d10 < 6.5  # the chord on the 10.45 ft ring is 6.46 ft
    sim.remove([0, 1])
    sim.step(1)
    assert sim.diagnostics.distance == pytest.approx(sim.model.avoidance_distance(8))


@pytest.mark.kernel
def test_numpy_and_numba_backends_give_the_same_run():
    a = Simulation("paper-circle", overrides=['engine.backend="numba"'])
    b = Simulation("paper-circle", overrides=['engine.backend="numpy"'])
    a.step(20)
    b.step(20)
    np.testing.assert_allclose(a.state.x, b.state.x, rtol=1e-12, atol=1e-12)
    with pytest.raises(ValueError, match="backend"):
        replace(a.model, backend="gpu")


@pytest.fixture(scope="module")
def circle_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper-circle")
    run("paper-circle", out, plots=True)
    return out


def _radius_and_bearing(traj: pd.DataFrame, ref: pd.DataFrame) -> pd.DataFrame:
    d = traj.merge(ref, on="t")
    dx, dy = d["x"] - d["center_x"], d["y"] - d["center_y"]
    return d.assign(r=np.hypot(dx, dy), th=np.arctan2(dy, dx))


def test_paper_circle_forms_its_ring(circle_run):
    """Fig. 4's ring (issue 2's acceptance numbers), from trajectory/ and reference/ alone."""
    traj = pd.read_parquet(circle_run / "trajectory")
    ref = pd.read_parquet(circle_run / "reference")
    assert {"t", "robot", "x", "y", "heading", "speed", "alive"} <= set(traj.columns)
    assert {"t", "center_x", "center_y"} <= set(ref.columns)
    last = _radius_and_bearing(traj[traj["t"] >= traj["t"].max() - 10.0 + 1e-9], ref)
    r_star = O.ring_radius(Simulation("paper-circle").model.formation)
    assert abs(last["r"].mean() - r_star) < 0.5
    per = last.groupby("robot")["r"].agg(lambda s: s.max() - s.min())
    assert per.max() < 0.3
    rates = (
        last.sort_values("t")
        .groupby("robot")["th"]
        .apply(lambda s: np.unwrap(s.to_numpy())[-1] - np.unwrap(s.to_numpy())[0])
    )
    assert (rates > 0).all()  # counter-clockwise, as circulate = "ccw"
    for _, g in last.groupby("t"):
        th = np.sort(np.mod(g["th"].to_numpy(), 2 * np.pi))
        gaps = np.degrees(np.diff(np.concatenate([th, [th[0] + 2 * np.pi]])))
        assert gaps.min() > 30.0 and gaps.max() < 42.0
        xy = g[["x", "y"]].to_numpy()
        dist = np.linalg.norm(xy[:, None] - xy[None], axis=2) + np.eye(len(xy)) * 1e9
        assert dist.min() >= 4.0
    assert traj["speed"].max() <= 20.0


def test_paper_circle_metrics_match_the_trajectory(circle_run):
    """metrics.json's numbers recomputed from the recorded trajectory."""
    m = json.loads((circle_run / "metrics.json").read_text())
    traj = pd.read_parquet(circle_run / "trajectory")
    ref = pd.read_parquet(circle_run / "reference")
    d = _radius_and_bearing(traj, ref)
    t_end = d["t"].max()
    fin = d[d["t"] >= t_end - 10.0 - 1e-9]
    per_frame = fin.groupby("t")["r"]
    assert m["final_ring_radius_mean_ft"] == pytest.approx(per_frame.mean().mean(), rel=1e-9)
    assert m["final_ring_radius_std_ft"] == pytest.approx(per_frame.std(ddof=0).mean(), rel=1e-9)
    gaps = []
    for _, g in fin.groupby("t"):
        th = np.sort(np.mod(g["th"].to_numpy(), 2 * np.pi))
        gaps.append(np.degrees(np.diff(np.concatenate([th, [th[0] + 2 * np.pi]]))))
    gaps = np.array(gaps)
    assert m["final_angular_gap_min_deg"] == pytest.approx(gaps.min(), rel=1e-9)
    assert m["final_angular_gap_max_deg"] == pytest.approx(gaps.max(), rel=1e-9)
    seps = []
    for _, g in d.groupby("t"):
        xy = g[["x", "y"]].to_numpy()
        seps.append((np.linalg.norm(xy[:, None] - xy[None], axis=2) + np.eye(len(xy)) * 1e9).min())
    assert m["min_separation_ft"] == pytest.approx(min(seps), rel=1e-9)
    assert m["ring_radius_target_ft"] == pytest.approx(O.ring_radius(
        Simulation("paper-circle").model.formation), rel=1e-9)  # fmt: skip
    assert (circle_run / "formation.png").stat().st_size > 10_000
    # The resolved scenario reruns the same run.
    from swarmfield.scenario.load import load_scenario

    sc = load_scenario(circle_run / "scenario.toml")
    assert sc.formation.gradient == "unit" and sc.avoidance.distance == 6.0
    assert sorted(traj["robot"].unique()) == list(range(10))
    assert len(traj) == 10 * 601
