"""3D (``dim = 3``): the trivariate shell and the ring in a tilted plane form, their frame
turns with the path, 3D spawns and keys, and the outputs gain z columns (2D runs do not)."""

from __future__ import annotations

import math

import numpy as np
import oracles as O
import pandas as pd
import pytest

from swarmfield.run import run
from swarmfield.scenario.load import ScenarioError
from swarmfield.simulation import Simulation

TILT = [0.0, 0.5, math.sqrt(3.0) / 2.0]  # 30° from vertical


def nearest_neighbour(p: np.ndarray) -> np.ndarray:
    d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(len(p)) * 1e12
    return d.min(axis=1)


def in_plane_angles(sim) -> np.ndarray:
    """Each live robot's bearing in its ring's plane (about the centre, from e1 toward e2)."""
    ref = sim.reference()
    F = sim.model.formation
    e1, e2, _ = O.plane_axes(F.plane_normal)
    out = []
    for p in sim.state.positions[sim.state.alive]:
        q = O.turn(-ref.heading, O.sub(O.vec(p), O.vec(ref.center)))
        out.append(math.atan2(O.dot(q, e2), O.dot(q, e1)))
    return np.array(out)


def gap_ratio(angles: np.ndarray) -> float:
    th = np.sort(np.mod(angles, 2 * np.pi))
    gaps = np.diff(np.concatenate([th, [th[0] + 2 * np.pi]]))
    return float(gaps.max() / gaps.min())


def ring_errors(sim) -> tuple[float, float]:
    """Largest |height above the plane| and |in-plane radius − r*| (ft) of the live robots."""
    ref = sim.reference()
    F = sim.model.formation
    r_star = O.ring_radius(F)
    p = sim.state.positions[sim.state.alive]
    h = [abs(O.plane_height(x, ref.center, ref.heading, F)) for x in p]
    r = [abs(O.formation_radius(x, ref.center, ref.heading, F) - r_star) for x in p]
    return max(h), max(r)


def test_shell_forms_evenly():
    """uav-shell-3d: every UAV within 0.5 ft of its shell (where S_in = S_out on the sphere),
    nearest-neighbour distances even (coefficient of variation < 0.3)."""
    sim = Simulation("uav-shell-3d")
    sim.step(sim.scenario.steps)
    F = sim.model.formation
    r_star = O.ring_radius(F)
    p = sim.state.positions
    radius = np.linalg.norm(p - np.asarray(sim.reference().center), axis=1)
    assert np.abs(radius - r_star).max() < 0.5
    nn = nearest_neighbour(p)
    assert nn.std() / nn.mean() < 0.3
    assert nn.min() > 0.5 * sim.diagnostics.distance
    # The robots cover the sphere: no hemisphere is empty along any axis.
    for k in range(3):
        assert (p[:, k] > 1.0).sum() >= 5 and (p[:, k] < -1.0).sum() >= 5


def test_tilted_ring_forms_with_its_centre_held():
    sim = Simulation("uav-ring-3d", overrides=["path.start=500.0", "duration=600.0"])
    sim.step(3000)
    h, r = ring_errors(sim)
    assert h < 0.5 and r < 0.5
    assert gap_ratio(in_plane_angles(sim)) < 1.5
    # Circulating counter-clockwise about the plane's normal.
    before = np.unwrap(in_plane_angles(sim))
    sim.step(50)
    assert np.all(np.mod(in_plane_angles(sim) - before, 2 * np.pi) < np.pi)


def test_tilted_ring_follows_a_3d_path():
    """uav-ring-3d: the centre waits, climbs along the path, then holds. Within 1 ft of the
    plane and of r* while it moves, 0.5 ft once it holds; the gaps stay even."""
    sim = Simulation("uav-ring-3d")
    start, length, speed = sim.scenario.path.start, sim.model.reference.length, 2.0
    sim.step(round(start / sim.model.dt))  # the ring forms around the first waypoint
    worst_moving = 0.0
    arrive = start + length / speed
    while sim.t < arrive:
        sim.step(20)
        if sim.t > start + 5.0:  # after the start-up transient
            worst_moving = max(worst_moving, *ring_errors(sim))
    assert worst_moving < 1.0
    sim.step(round(15.0 / sim.model.dt))
    h, r = ring_errors(sim)
    assert h < 0.5 and r < 0.5
    assert gap_ratio(in_plane_angles(sim)) < 1.5
    end = np.asarray(sim.scenario.path.waypoints[-1])
    assert np.linalg.norm(sim.reference().center - end) < 1e-9
    assert np.linalg.norm(sim.state.positions.mean(axis=0) - end) < 1.0


def test_the_tilted_plane_turns_with_the_path_heading():
    """With ``orient``, the plane normal is given in the formation frame: along a path heading
    +y the world normal is the given one turned by 90° about z."""
    sim = Simulation("uav-ring-3d", overrides=["path.waypoints=[[0.0, 0.0, 0.0], [0.0, 80.0, 0.0]]",
                                               "path.start=0.0", "path.lead=5.0"])  # fmt: skip
    sim.step(1500)
    assert sim.reference().heading == pytest.approx(math.pi / 2)
    n_world = np.array(O.turn(math.pi / 2, O.vec(TILT)))
    q = sim.state.positions - sim.reference().center
    assert np.abs(q @ n_world).max() < 1.0
    assert np.abs(q @ np.array(TILT)).max() > 2.0  # not the unturned plane


def test_3d_spawns():
    ball = Simulation({"dim": 3, "swarm": {"count": 400, "vehicle": "point", "spawn": {
        "kind": "uniform_ball", "center": [1.0, 2.0, 3.0], "radius": 5.0}},
        "formation": {"center": [0.0, 0.0, 0.0]}, "avoidance": {"enabled": False}})  # fmt: skip
    q = ball.state.positions - [1.0, 2.0, 3.0]
    r = np.linalg.norm(q, axis=1)
    assert r.max() <= 5.0 and np.mean(r < 5.0 * 0.5 ** (1 / 3)) == pytest.approx(0.5, abs=0.08)
    assert np.all(np.abs(q.mean(axis=0)) < 0.5)
    disc = Simulation({"dim": 3, "swarm": {"count": 10, "vehicle": "uav", "spawn": {
        "kind": "uniform_disc", "center": [0.0, 0.0, 4.0], "radius": 5.0}},
        "formation": {"center": [0.0, 0.0, 0.0]}})  # fmt: skip
    np.testing.assert_array_equal(disc.state.positions[:, 2], 4.0)  # the centre's height
    assert disc.state.x.shape[1] == 8  # x y z heading speed vx vy vz


@pytest.mark.parametrize(
    ("scenario", "match"),
    [
        ({"dim": 3, "swarm": {"count": 2, "vehicle": "uav"}, "formation": {"center": [1.0, 2.0]}},
         r"formation\.center = \[1\.0, 2\.0\]: needs 3 coordinates"),
        ({"dim": 3, "swarm": {"vehicle": "uav", "positions": [[1.0, 2.0, 3.0], [1.0, 2.0]]}},
         r"swarm\.positions\[1\] = \[1\.0, 2\.0\]: needs 3 coordinates"),
        ({"dim": 3, "swarm": {"count": 2, "vehicle": "rc_truck"},
          "formation": {"center": [0.0, 0.0, 0.0]}}, "ground vehicle"),
        ({"swarm": {"count": 2, "vehicle": "point"}, "formation": {"shape": "shell"}},
         "needs dim = 3"),
        ({"swarm": {"count": 2, "vehicle": "point", "spawn": {"kind": "uniform_ball"}}},
         "needs dim = 3"),
        ({"dim": 3, "swarm": {"count": 2, "vehicle": "uav"},
          "formation": {"center": [0.0, 0.0, 0.0], "plane_normal": [0.0, 0.0, 0.0]}},
         "plane_normal"),
    ],
)  # fmt: skip
def test_3d_keys_are_checked(scenario, match):
    with pytest.raises(ScenarioError, match=match):
        Simulation(scenario)


def test_a_3d_centre_left_out_is_the_origin():
    sim = Simulation({"dim": 3, "swarm": {"count": 2, "vehicle": "uav"}})
    assert tuple(sim.reference().center) == (0.0, 0.0, 0.0)
    assert sim.state.positions.shape == (2, 3)


def test_3d_runs_record_z_and_2d_runs_do_not(tmp_path):
    three = run({"dim": 3, "duration": 1.0, "swarm": {"count": 4, "vehicle": "uav", "spawn": {
        "kind": "uniform_ball", "center": [0.0, 0.0, 2.0], "radius": 6.0}},
        "formation": {"center": [0.0, 0.0, 2.0]}}, tmp_path / "three", plots=False)  # fmt: skip
    traj = pd.read_parquet(three.run_dir / "trajectory")
    ref = pd.read_parquet(three.run_dir / "reference")
    assert "z" in traj.columns and "center_z" in ref.columns
    assert np.all(ref["center_z"] == 2.0)
    first = traj[traj.t == 0.0].sort_values("robot")
    sim = Simulation({"dim": 3, "duration": 1.0, "swarm": {"count": 4, "vehicle": "uav", "spawn": {
        "kind": "uniform_ball", "center": [0.0, 0.0, 2.0], "radius": 6.0}},
        "formation": {"center": [0.0, 0.0, 2.0]}})  # fmt: skip
    np.testing.assert_array_equal(first[["x", "y", "z"]].to_numpy(), sim.state.positions)
    two = run({"duration": 0.5, "swarm": {"count": 3, "vehicle": "point"}}, tmp_path / "two",
              plots=False)  # fmt: skip
    assert "z" not in pd.read_parquet(two.run_dir / "trajectory").columns
    assert "center_z" not in pd.read_parquet(two.run_dir / "reference").columns


def test_field_plot_of_a_3d_scenario_is_the_horizontal_slice_through_the_centre():
    from swarmfield.viz.fieldplot import plot_scenario_field, sample_field

    res = plot_scenario_field("uav-shell-3d", term="in", n=9, robots=False)
    assert "slice z = 0 ft" in res.axes.get_title()
    sim = Simulation("uav-shell-3d")
    ref = sim.reference()
    pts = np.array([[15.0, 0.0], [0.0, -15.0], [5.0, 0.0]])
    v = sample_field(sim.model, ref, pts, "in")
    # S_in·d on the slice: toward the centre outside the shell, away from it inside.
    assert v[0, 0] < 0 and abs(v[0, 1]) < 1e-12
    assert v[1, 1] > 0 and abs(v[1, 0]) < 1e-12
    assert v[2, 0] > 0


def test_replay_draws_a_tilted_ring_in_its_plane_and_a_shell_outline_from_the_side(tmp_path):
    from swarmfield.fields.formation import plane_basis
    from swarmfield.viewer.payload import build_payload
    from swarmfield.viz.replay import band_view, load_replay

    res = run("uav-ring-3d", tmp_path / "ring", overrides=["duration=1.0"], plots=False)
    rp = load_replay(res.run_dir)
    k = rp.t.size - 1
    normal = np.array([0.0, math.sin(math.radians(30.0)), math.cos(math.radians(30.0))])
    h = rp.center_heading[k]
    rot = np.array([[math.cos(h), -math.sin(h), 0.0], [math.sin(h), math.cos(h), 0.0], [0, 0, 1]])
    top, side = band_view(rp, k, (0, 1)), band_view(rp, k, (0, 2))
    # Together the two views give the 3D curve: every point on the tilted plane at r*.
    pts = np.column_stack([top[:, 0], top[:, 1], side[:, 1]]) - rp.center[k]
    np.testing.assert_allclose(side[:, 0], top[:, 0])
    np.testing.assert_allclose(pts @ (rot @ normal), 0.0, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(pts, axis=1), res.ring_radius, rtol=1e-6)
    # Tilted 30°, the ring spans 2 r* sin 30° in height (96 points: to the sampling).
    e1, e2, _ = plane_basis(normal)
    assert np.ptp(side[:, 1]) == pytest.approx(2 * res.ring_radius * 0.5, rel=1e-3)
    data = build_payload(res.run_dir)
    np.testing.assert_allclose(data["band_w"][k], res.ring_radius * e2, atol=1e-5)

    shell = run("uav-shell-3d", tmp_path / "shell", overrides=["duration=0.5"], plots=False)
    rp = load_replay(shell.run_dir)
    out = band_view(rp, 0, (0, 2)) - rp.center[0][[0, 2]]
    np.testing.assert_allclose(np.hypot(out[:, 0], out[:, 1]), shell.ring_radius, rtol=1e-6)
