"""The engine: vectorised step against a plain per-robot loop, determinism, the paper's ring."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from swarmfield import engine
from swarmfield.run import run
from swarmfield.simulation import Simulation


def _sig(z: float) -> float:
    return 1.0 / (1.0 + math.exp(-z)) if z > -700 else 0.0


def per_robot_command(sim: Simulation) -> np.ndarray:
    """Eq. (15)/(16) robot by robot, the way the paper's per-robot S-functions compute it.

    Written independently of the library with the math module (corrected forms, unit vectors,
    euclidean radius since α = β, formation frame not rotated).
    """
    sc = sim.scenario
    f, a, t = sc.formation, sc.avoidance, sc.attraction
    ref = sim.reference()
    cx, cy = ref.center
    pos = sim.state.positions
    out = np.zeros_like(pos)
    for i in range(pos.shape[0]):
        if not sim.state.alive[i]:
            continue
        x, y = pos[i]
        dx, dy = x - cx, y - cy
        r = math.hypot(dx, dy)
        ux, uy = (-dx / r, -dy / r) if r > 0 else (0.0, 0.0)  # toward the centre
        s_o = 1.0 - _sig(f.alpha_out * r)
        s_i = _sig(f.alpha_in * (r - f.d_c)) - 0.5
        n_p = math.exp(-f.alpha_perp * (r - f.d_c) ** 2)
        px, py = (uy, -ux) if f.circulate == "ccw" else (-uy, ux)
        vx = -s_o * ux + s_i * ux + n_p * px
        vy = -s_o * uy + s_i * uy + n_p * py
        for j in range(pos.shape[0]):
            if j == i or not sim.state.alive[j]:
                continue
            ex, ey = x - pos[j, 0], y - pos[j, 1]
            rho = math.hypot(ex, ey)
            w = 1.0 - _sig(a.alpha * (rho - a.distance))
            vx += w * ex / rho
            vy += w * ey / rho
        for o in sc.obstacles:
            ex, ey = x - o.center[0], y - o.center[1]
            rho = math.hypot(ex, ey)
            w = 1.0 - _sig(a.alpha * (rho - o.radius - a.obstacle_distance))
            vx += w * ex / rho
            vy += w * ey / rho
        if ref.attract is not None:
            ex, ey = ref.attract[0] - x, ref.attract[1] - y
            rho = math.hypot(ex, ey)
            w = t.gain * (_sig(t.alpha * rho) - 0.5)
            if rho > 0:
                vx += w * ex / rho
                vy += w * ey / rho
        out[i] = vx, vy
    return out


@pytest.mark.parametrize("algorithm", ["allpairs", "celllist"])
def test_vectorised_command_equals_per_robot_loop(algorithm):
    sim = Simulation(
        "paper-circle",
        overrides=[
            "swarm.count=40",
            f'avoidance.algorithm="{algorithm}"',
            "avoidance.tol=0.0" if algorithm == "allpairs" else "avoidance.tol=1e-12",
            "obstacles=[{center=[3.0, 4.0], radius=1.0}, {center=[-8.0, 0.0], radius=2.0}]",
            "attraction.point=[20.0, 5.0]",
        ],
    )
    sim.step(30)
    sim.state.alive[[3, 17]] = False  # lost robots neither feel nor exert forces
    u, _ = sim.evaluate()
    np.testing.assert_allclose(u, per_robot_command(sim), rtol=1e-9, atol=1e-9)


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


def test_lost_robots_are_frozen_and_ids_stable():
    sim = Simulation("paper-circle")
    sim.step(5)
    sim.state.alive[2] = False
    before = sim.state.x[2].copy()
    sim.step(20)
    np.testing.assert_array_equal(sim.state.x[2], before)
    np.testing.assert_array_equal(sim.state.ids, np.arange(10))


def test_time_is_step_times_dt():
    sim = Simulation("paper-circle")
    sim.step(1000)
    assert sim.t == 1000 * 0.01
    assert engine.time_of(sim.model, sim.state) == sim.t


def test_auto_avoidance_distance_follows_live_count():
    sim = Simulation("paper-circle", overrides=['avoidance.distance="auto"'])
    d10 = sim.model.avoidance_distance(10)
    d8 = sim.model.avoidance_distance(8)
    # D is a fraction of the chord between evenly spaced neighbours on the band.
    assert d8 == pytest.approx(d10 * np.sin(np.pi / 8) / np.sin(np.pi / 10))
    assert 5.0 < d10 < 6.5  # the chord on the 10.45 ft ring is 6.46 ft


@pytest.fixture(scope="module")
def circle_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper-circle")
    run("paper-circle", out, plots=True)
    return out


def test_paper_circle_forms_its_ring(circle_run):
    """Issue 2's acceptance numbers, computed from D/trajectory alone."""
    traj = pd.read_parquet(circle_run / "trajectory")
    ref = pd.read_parquet(circle_run / "reference")
    assert set(["t", "robot", "x", "y", "heading", "speed", "alive"]) <= set(traj.columns)
    assert set(["t", "center_x", "center_y"]) <= set(ref.columns)
    last = traj[traj["t"] >= traj["t"].max() - 10.0 + 1e-9].merge(ref, on="t")
    dx, dy = last["x"] - last["center_x"], last["y"] - last["center_y"]
    last = last.assign(r=np.hypot(dx, dy), th=np.arctan2(dy, dx))
    assert abs(last["r"].mean() - 10.45) < 0.5
    per = last.groupby("robot")["r"].agg(lambda s: s.max() - s.min())
    assert per.max() < 0.3
    rates = (
        last.sort_values("t")
        .groupby("robot")["th"]
        .apply(lambda s: np.unwrap(s.to_numpy())[-1] - np.unwrap(s.to_numpy())[0])
    )
    assert (rates > 0).all() or (rates < 0).all()
    for _, g in last.groupby("t"):
        th = np.sort(np.mod(g["th"].to_numpy(), 2 * np.pi))
        gaps = np.degrees(np.diff(np.concatenate([th, [th[0] + 2 * np.pi]])))
        assert gaps.min() > 30.0 and gaps.max() < 42.0
        xy = g[["x", "y"]].to_numpy()
        dist = np.linalg.norm(xy[:, None] - xy[None], axis=2) + np.eye(len(xy)) * 1e9
        assert dist.min() >= 4.0
    assert traj["speed"].max() <= 20.0


def test_paper_circle_outputs(circle_run):
    import json

    m = json.loads((circle_run / "metrics.json").read_text())
    for key in (
        "final_ring_radius_mean_ft",
        "final_ring_radius_std_ft",
        "min_separation_ft",
        "final_angular_gap_min_deg",
        "final_angular_gap_max_deg",
    ):
        assert isinstance(m[key], float)
    assert (circle_run / "formation.png").stat().st_size > 10_000
    # The resolved scenario reruns the same run.
    from swarmfield.scenario.load import load_scenario

    sc = load_scenario(circle_run / "scenario.toml")
    assert sc.formation.gradient == "unit" and sc.avoidance.distance == 6.0
    traj = pd.read_parquet(circle_run / "trajectory")
    assert sorted(traj["robot"].unique()) == list(range(10))
    assert len(traj) == 10 * 601
