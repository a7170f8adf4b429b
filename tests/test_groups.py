"""Heterogeneous swarms (``[[swarm.groups]]``): per-group parameters really act, avoidance acts
across groups, groups can be removed and joined, and the outputs name each robot's group."""

from __future__ import annotations

import math

import numpy as np
import oracles as O
import pandas as pd
import pytest

from swarmfield import compiled, engine
from swarmfield.run import run
from swarmfield.scenario.load import ScenarioError
from swarmfield.simulation import Simulation


def two_rings(**extra):
    """Points in two groups around one centre: "inner" with d_c = 6 ft, "outer" with 14 ft."""
    return {
        "duration": 40.0,
        "seed": 2,
        "swarm": {"groups": [
            {"name": "inner", "count": 6, "vehicle": "point", "spawn": {"radius": 20.0},
             "formation": {"d_c": 6.0}},
            {"name": "outer", "count": 10, "vehicle": "point", "spawn": {"radius": 20.0},
             "formation": {"d_c": 14.0, "circulate": "cw"}, "avoidance": {"distance": 5.0}},
        ]},
        "avoidance": {"distance": 3.0},
        **extra,
    }  # fmt: skip


def radii(sim, k):
    rows = (sim.state.group == k) & sim.state.alive
    return np.linalg.norm(sim.state.positions[rows] - sim.reference().center, axis=1)


def angular_rates(sim, k, steps=20):
    rows = (sim.state.group == k) & sim.state.alive
    before = np.arctan2(*sim.state.positions[rows][:, ::-1].T)
    sim.step(steps)
    after = np.arctan2(*sim.state.positions[rows][:, ::-1].T)
    return np.angle(np.exp(1j * (after - before)))


def test_each_group_settles_on_its_own_ring_and_circulates_its_own_way():
    sim = Simulation(two_rings())
    assert [g.formation.d_c for g in sim.model.groups] == [6.0, 14.0]
    assert sim.model.groups[1].formation.alpha_in == sim.model.groups[0].formation.alpha_in
    sim.step(3000)
    for k in (0, 1):
        r_star = O.ring_radius(sim.model.groups[k].formation)
        assert np.abs(radii(sim, k) - r_star).max() < 0.3
    assert np.all(angular_rates(sim, 0) > 0) and np.all(angular_rates(sim, 1) < 0)  # ccw, cw


def test_each_group_keeps_its_own_avoidance_distance():
    sim = Simulation(two_rings())
    sim.step(3000)
    d = sim.model.avoidance_distances(sim.state.alive, sim.state.group)
    np.testing.assert_array_equal(d, [3.0, 5.0])
    outer = sim.state.positions[sim.state.group == 1]
    gaps = np.linalg.norm(outer[:, None] - outer[None], axis=2) + np.eye(10) * 1e9
    assert gaps.min() > 0.9 * 5.0  # ten robots 5 ft apart on a ~90 ft ring: they spread to it


@pytest.mark.kernel
def test_avoidance_acts_across_groups():
    """A robot of one group next to a robot of the other: each is pushed away from the other
    through its own group's eq. (11) (the oracle's sums), whatever the groups' formations."""
    sc = two_rings()
    sc["swarm"]["groups"][0]["positions"] = [[10.0, 0.0], [0.0, 5.0]]
    sc["swarm"]["groups"][0].pop("spawn")
    sc["swarm"]["groups"][0].pop("count")
    sc["swarm"]["groups"][1]["positions"] = [[11.0, 0.0], [0.0, -14.0]]
    sc["swarm"]["groups"][1].pop("spawn")
    sc["swarm"]["groups"][1].pop("count")
    sim = Simulation(sc)
    s = sim.state
    terms, _ = engine.command_terms(sim.model, s.positions, s.alive, sim.reference(), s.group)
    want, _, _ = O.command_terms(sim.model, s.positions, s.alive, sim.reference(), s.group)
    np.testing.assert_allclose(terms["robots"], want["robots"], rtol=1e-12, atol=1e-14)
    assert terms["robots"][0, 0] < -0.99 and terms["robots"][2, 0] > 0.99  # D = 3 and 5 ft


def test_mixed_vehicles_form_one_ring():
    """hetero-circle (5 trucks, 5 unicycles, 5 points): one ring, gaps even (largest/smallest
    < 1.5), mean radius within 0.5 ft of r*, no pair closer than half D after 20 s."""
    sim = Simulation("hetero-circle")
    assert [g.vehicle.name for g in sim.model.groups] == ["rc_truck", "unicycle", "point"]
    sim.step(2000)
    worst_pair = np.inf
    for _ in range(40):
        sim.step(100)
        p = sim.state.positions
        gaps = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(p)) * 1e9
        worst_pair = min(worst_pair, float(gaps.min()))
    r_star = O.ring_radius(sim.model.formation)
    r = np.linalg.norm(sim.state.positions - sim.reference().center, axis=1)
    assert abs(r.mean() - r_star) < 0.5
    th = np.sort(np.mod(np.arctan2(*sim.state.positions[:, ::-1].T), 2 * np.pi))
    gaps = np.diff(np.concatenate([th, [th[0] + 2 * np.pi]]))
    assert gaps.max() / gaps.min() < 1.5
    assert worst_pair > 0.5 * sim.diagnostics.distance


@pytest.mark.kernel
def test_per_group_vehicle_parameters_act():
    """Two truck groups, kp = 2 and kp = 20 V per ft/s, side by side under the same field: each
    follows its own speed loop (the oracle's truck with that group's parameters)."""
    sc = {
        "duration": 1.0,
        "swarm": {"groups": [
            {"name": "slow", "vehicle": {"model": "rc_truck", "kp": 2.0},
             "positions": [[25.0, 0.0]], "headings": [math.pi]},
            {"name": "fast", "vehicle": {"model": "rc_truck", "kp": 20.0},
             "positions": [[0.0, 25.0]], "headings": [-math.pi / 2]},
        ]},
        "avoidance": {"enabled": False},
    }  # fmt: skip
    sim = Simulation(sc)
    assert [g.vehicle.kp for g in sim.model.groups] == [2.0, 20.0]
    for _ in range(3):
        want = O.step(sim.model, sim.state)
        sim.step(1)
        scale = np.maximum(np.abs(want).max(axis=0), 1e-4)
        assert np.all(np.abs(sim.state.x - want) <= 1e-8 * scale + 1e-12)
    speed = sim.state.x[:, sim.model.columns.index("speed")]
    assert speed[1] > speed[0] + 0.5  # the same set point, reached faster at kp = 20


def test_remove_group_and_add_to_a_group():
    sim = Simulation(two_rings())
    sim.step(100)
    sim.remove_group("inner")
    inner = sim.state.group == 0
    assert not sim.state.alive[inner].any() and sim.state.alive[~inner].all()
    frozen = sim.state.x[inner].copy()
    sim.step(50)
    np.testing.assert_array_equal(sim.state.x[inner], frozen)
    ids = sim.add([[3.0, 0.0], [0.0, 3.0]], group="inner")
    assert ids.tolist() == [16, 17]
    assert sim.state.group[-2:].tolist() == [0, 0] and sim.state.alive[-2:].all()
    sim.step(3000)
    r_star = O.ring_radius(sim.model.groups[0].formation)
    new = np.linalg.norm(sim.state.positions[-2:] - sim.reference().center, axis=1)
    assert np.abs(new - r_star).max() < 0.3  # they join the inner group's ring, d_c = 6 ft
    with pytest.raises(Exception, match="unknown group 'middle'; groups: inner, outer"):
        sim.add([[1.0, 1.0]], group="middle")
    with pytest.raises(Exception, match="unknown group"):
        sim.remove_group("middle")


@pytest.mark.kernel
def test_auto_distance_counts_the_live_robots_of_each_band():
    sc = two_rings(avoidance={"distance": "auto"})
    del sc["swarm"]["groups"][1]["avoidance"]  # both groups "auto"
    sim = Simulation(sc)
    f = [g.formation for g in sim.model.groups]

    def distances():
        return sim.model.avoidance_distances(sim.state.alive, sim.state.group)

    want = [0.95 * O.even_spacing(f[0], 6), 0.95 * O.even_spacing(f[1], 10)]
    np.testing.assert_allclose(distances(), want, rtol=1e-9)
    sim.remove_group("inner")
    assert distances()[1] == pytest.approx(0.95 * O.even_spacing(f[1], 10), rel=1e-9)
    sim.add([[3.0, 0.0], [0.0, 3.0]], group="inner")
    sim.remove([6, 7])
    want = [0.95 * O.even_spacing(f[0], 2), 0.95 * O.even_spacing(f[1], 8)]
    np.testing.assert_allclose(distances(), want, rtol=1e-9)
    sim.step(1)
    np.testing.assert_allclose(sim.diagnostics.distances, distances(), rtol=1e-12)


def test_group_events_in_a_scenario():
    sc = two_rings(duration=2.0, events=[
        {"at": 0.5, "remove_group": "outer"},
        {"at": 1.0, "add": {"group": "outer", "positions": [[20.0, 0.0]]}},
    ])  # fmt: skip
    sim = Simulation(sc)
    sim.step(sim.scenario.steps)
    assert sim.state.alive.sum() == 6 + 1
    assert sim.state.group[-1] == 1 and sim.state.alive[-1]
    assert not sim.state.alive[sim.state.group == 1][:-1].any()
    with pytest.raises(ScenarioError, match=r"events\[0\]: unknown group 'nope'"):
        Simulation(two_rings(events=[{"at": 0.5, "remove_group": "nope"}]))


def test_a_set_event_keeps_the_groups():
    sim = Simulation(two_rings())
    sim.step(10)
    sim.set({"formation.alpha_in": 2.0})
    assert [g.formation.d_c for g in sim.model.groups] == [6.0, 14.0]  # group keys still win
    assert [g.formation.alpha_in for g in sim.model.groups] == [2.0, 2.0]
    assert sim.state.group.tolist() == [0] * 6 + [1] * 10


def test_outputs_name_each_robots_group(tmp_path):
    result = run(two_rings(duration=0.5), tmp_path / "run", plots=False)
    traj = pd.read_parquet(result.run_dir / "trajectory")
    names = traj.groupby("robot")["group"].first()
    assert names.tolist() == ["inner"] * 6 + ["outer"] * 10
    sim = Simulation(two_rings())
    assert sim.frame()["group"].tolist() == ["inner"] * 6 + ["outer"] * 10


def test_group_tables_are_checked():
    bad = two_rings()
    bad["swarm"]["groups"][1]["name"] = "inner"
    with pytest.raises(ScenarioError, match="the name 'inner' is given twice"):
        Simulation(bad)
    mixed = two_rings()
    mixed["swarm"]["count"] = 3
    with pytest.raises(ScenarioError, match="swarm.count and swarm.groups are mutually exclusive"):
        Simulation(mixed)
    wrong = two_rings()
    wrong["swarm"]["groups"][0]["vehicle"] = {"model": "point", "kp": 3.0}
    with pytest.raises(ScenarioError, match="kp"):
        Simulation(wrong)


def test_a_feasible_mixed_swarm_is_not_warned():
    """Each band holds its own groups at their own D: inner 6 × 3 ft of a 43 ft band, outer
    10 × 5 ft of a 90 ft band. No FeasibilityWarning (it would count all 16 robots at the
    first group's D on the first group's band)."""
    import warnings

    from swarmfield import FeasibilityWarning

    with warnings.catch_warnings():
        warnings.simplefilter("error", FeasibilityWarning)
        Simulation(two_rings())
    crowded = two_rings()
    crowded["swarm"]["groups"][1]["count"] = 30  # 30 × 5 ft > 90 ft
    with pytest.warns(FeasibilityWarning, match="30 robots"):
        Simulation(crowded)


@pytest.mark.kernel
def test_groups_of_different_avoidance_forms_in_one_sweep_match_the_oracle():
    """A group avoiding with the unit vector (the sweep's main form, its own compiled loop)
    beside one avoiding with the gradient (the loop for any form) and one with the printed
    eq. (10) (literal): every robot's robot–robot term equals the oracle's, within a group
    and across groups, where the pair terms come from the three paths (all pairs, tol = 0:
    no cut-off between the two sums)."""
    rng = np.random.default_rng(5)
    groups = []
    for name, avoid in (("unit", {}), ("gradient", {"shape": "gradient"}),
                        ("printed", {"direction": "toward", "normal": "literal"})):  # fmt: skip
        pts = rng.uniform(-9.0, 9.0, (14, 2))
        groups.append({"name": name, "vehicle": "point", "positions": pts.tolist(),
                       "avoidance": {"distance": 4.0, "tol": 0.0, **avoid}})  # fmt: skip
    sim = Simulation({"duration": 1.0, "swarm": {"groups": groups}})
    tables = compiled.kernel_args(sim.model, sim.state, 1)[0][6]
    forms = {int(r["form"]) for r in tables.avoid}
    assert forms == {0, 1, 2}
    s = sim.state
    terms, _ = engine.command_terms(sim.model, s.positions, s.alive, sim.reference(), s.group)
    want, _, _ = O.command_terms(sim.model, s.positions, s.alive, sim.reference(), s.group)
    np.testing.assert_allclose(terms["robots"], want["robots"], rtol=1e-12, atol=1e-14)
    assert np.abs(want["robots"]).max() > 0.1  # the pairs are near enough to matter
