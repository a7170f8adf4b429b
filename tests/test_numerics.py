"""Numerical guards (issue 4, item 2): degenerate positions stay finite and quiet, and a state
that does become non-finite stops the run with a message naming the robot, the time and the
term, keeping what was recorded.

Every test here runs with warnings as errors: a RuntimeWarning (divide by zero, overflow,
invalid value) anywhere in the step, the recorder, the metrics or the plot fails it.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pyarrow.dataset as ds
import pytest
from typer.testing import CliRunner

from swarmfield.cli import app
from swarmfield.record.recorder import read_committed, read_manifest, verify
from swarmfield.run import run
from swarmfield.simulation import NonFiniteStateError, Simulation
from swarmfield.vehicles import PointVehicle

pytestmark = pytest.mark.filterwarnings("error")


def point(positions, **extra):
    return {
        "swarm": {"vehicle": "point", "positions": [list(map(float, p)) for p in positions]},
        "duration": 1.0,
        "record_every": 0.1,
        **extra,
    }


def finite_run(tmp_path, scenario, plots=False):
    result = run(scenario, tmp_path / "run", plots=plots)
    traj = result.trajectory()
    cols = ["x", "y", "heading", "speed"]
    assert np.isfinite(traj[cols].to_numpy()).all()
    assert verify(result.run_dir) == []
    m = result.metrics
    assert m["complete"] is True
    return result, traj


def test_robot_exactly_at_the_formation_centre(tmp_path):
    # A lone robot at the centre: the direction to the centre is undefined, so the field is
    # exactly zero and the robot stays put (an unstable equilibrium, by definition).
    _, traj = finite_run(tmp_path / "a", point([(0, 0)]), plots=True)
    assert (traj[["x", "y", "speed"]].to_numpy() == 0.0).all()
    # With a neighbour, avoidance moves it off the centre and the formation takes over.
    _, traj = finite_run(tmp_path / "b", point([(0, 0), (1, 0)]))
    last = traj[traj.t == traj.t.max()].sort_values("robot")
    assert np.hypot(last.x.iloc[0], last.y.iloc[0]) > 1.0


@pytest.mark.parametrize("vehicle", ["point", "unicycle", "rc_truck"])
def test_robot_at_an_obstacle_centre(tmp_path, vehicle):
    # At the obstacle's exact centre the obstacle term has no direction (it is zero); the
    # formation term moves the robot, and the obstacle pushes it out once it is off centre.
    sc = point([(5, 5)], obstacles=[{"center": [5.0, 5.0], "radius": 1.0}], duration=2.0)
    sc["swarm"]["vehicle"] = vehicle
    if vehicle == "rc_truck":
        sc["dt"] = 0.0125
        sc["record_every"] = 0.125
    _, traj = finite_run(tmp_path, sc)
    last = traj[traj.t == traj.t.max()]
    assert float(np.hypot(last.x.iloc[0] - 5.0, last.y.iloc[0] - 5.0)) > 1.0  # outside the disc


def test_two_robots_at_the_same_point_separate_deterministically(tmp_path):
    sc = point([(3, 4), (3, 4)])
    _, traj = finite_run(tmp_path / "a", sc)
    t1 = traj[traj.t == 0.1].sort_values("robot")
    gap = np.hypot(*(t1[["x", "y"]].to_numpy()[0] - t1[["x", "y"]].to_numpy()[1]))
    assert gap > 0.1  # pushed apart along the deterministic coincident direction
    _, again = finite_run(tmp_path / "b", sc)
    assert traj.equals(again)


def test_ten_thousand_robots_at_one_point_bounded_memory():
    # In a fresh interpreter, so that the peak resident size is this case's alone.
    code = textwrap.dedent(
        """
        import resource, warnings
        warnings.simplefilter("error")
        import numpy as np
        import swarmfield
        warnings.simplefilter("ignore", swarmfield.FeasibilityWarning)  # overfull on purpose
        from swarmfield.simulation import Simulation
        sim = Simulation({"swarm": {"vehicle": "point", "positions": [[1.0, 1.0]] * 10000},
                          "duration": 1.0})
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        sim.step(1)
        after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        x = sim.state.x
        print(int(np.isfinite(x).all()), float(np.abs(x[:, :2] - 1.0).max()),
              (after - before) / 1024, after / 1024)
        """
    )
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True
    )
    finite, spread, grew_mb, peak_mb = res.stdout.split()
    assert finite == "1"
    assert 0.0 < float(spread) <= 20.0 * 0.01 + 1e-9  # moved, at most max_speed·dt
    assert float(grew_mb) < 200.0  # O(N) memory: 10⁸ pairs are never materialised
    assert float(peak_mb) < 1500.0


@pytest.mark.parametrize("vehicle", ["point", "rc_truck"])
def test_robot_a_billion_feet_away(tmp_path, vehicle):
    sc = point([(1e9, 0), (12, 0)], duration=2.0)
    sc["swarm"]["vehicle"] = vehicle
    if vehicle == "rc_truck":
        sc["dt"] = 0.0125
        sc["record_every"] = 0.125
    _, traj = finite_run(tmp_path, sc)
    far = traj[traj.robot == 0].sort_values("t")
    assert far.x.iloc[-1] < 1e9  # heading home
    assert far.speed.max() <= 20.0 + 1e-9
    assert (np.abs(far.y) < 10.0).all()


@pytest.mark.parametrize("shape", ["ring", "shell"])
def test_3d_degenerate_positions_stay_finite(tmp_path, shape):
    # At the centre (d = 0), on the ring's axis (in-plane offset 0), coincident, and far away.
    sc = {
        "dim": 3,
        "swarm": {"vehicle": "uav", "positions": [[0.0, 0.0, 0.0], [0.0, 0.0, 7.0],
                                                   [0.0, 0.0, 7.0], [1e9, -1e9, 1e9]]},
        "formation": {"center": [0.0, 0.0, 0.0], "shape": shape,
                      "plane_normal": [0.0, 0.5, 0.8660254037844386]},
        "obstacles": [{"center": [0.0, 0.0, 0.0], "radius": 1.0}],
        "duration": 1.0,
    }  # fmt: skip
    result = run(sc, tmp_path / "run", plots=False)
    traj = result.trajectory()
    assert np.isfinite(traj[["x", "y", "z", "heading", "speed"]].to_numpy()).all()
    last = traj[traj.t == traj.t.max()].sort_values("robot")
    xyz = last[["x", "y", "z"]].to_numpy()
    assert np.linalg.norm(xyz[1] - xyz[2]) > 0.1  # the coincident pair separated
    assert traj.speed.max() <= 20.0 + 1e-9


def test_literal_mode_robot_a_billion_feet_away():
    sim = Simulation(point([(1e9, 0), (3, 4), (0, 0)], mode="literal"))
    sim.step(2)
    assert np.isfinite(sim.state.x).all()


@pytest.mark.parametrize(
    ("vehicle", "dt"), [("point", 0.5), ("unicycle", 0.1), ("rc_truck", 0.0125)]
)
def test_dt_at_the_vehicle_limit(tmp_path, vehicle, dt):
    sc = {
        "swarm": {"vehicle": vehicle, "count": 8},
        "duration": 3.0,
        "dt": dt,
        "record_every": dt,
    }
    sim = Simulation(sc)
    if vehicle != "point":
        assert dt == pytest.approx(sim.model.vehicle.max_dt)
    _, traj = finite_run(tmp_path, sc)
    assert traj.speed.max() <= 20.0 + 1e-9


# -- a state that becomes non-finite ------------------------------------------------------------


def _nan_after(t_bad: float, robot: int):
    real = PointVehicle.step

    def step(self, state, command, dt):
        out = real(self, state, command, dt)
        if _nan_after.t >= t_bad:
            out = out.copy()
            out[robot, 0] = np.nan
        _nan_after.t += dt
        return out

    _nan_after.t = 0.0
    return step


def _check_kept(out, expect_frames):
    assert verify(out) == []
    m = read_manifest(out)
    assert m["complete"] is False and m["frames"] == expect_frames
    table = ds.dataset(out / "trajectory").to_table()
    assert table.num_rows == read_committed(out).num_rows == expect_frames * 4
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["complete"] is False and metrics["status"] == "error"
    assert "non-finite" in metrics["error"]


def test_non_finite_state_from_the_vehicle_stops_and_keeps_frames(tmp_path, monkeypatch):
    monkeypatch.setattr(PointVehicle, "step", _nan_after(0.5, robot=2))
    sc = point(
        [(0, 5), (5, 0), (0, -5), (-5, 0)],
        record={"chunk_frames": 2},
        engine={"backend": "numpy"},  # the reference step calls PointVehicle.step
    )
    out = tmp_path / "run"
    with pytest.raises(NonFiniteStateError) as info:
        run(sc, out, plots=False)
    text = str(info.value)
    assert text.startswith("robot 2 has a non-finite state at t = 0.51 s; ")
    assert "the vehicle model produced the non-finite state" in text
    assert "6 frames committed up to t = 0.5 s are intact in" in text
    _check_kept(out, expect_frames=6)  # t = 0.0 … 0.5


def test_non_finite_field_term_is_named(tmp_path, monkeypatch):
    from swarmfield.fields import avoidance

    real = avoidance.obstacle_avoidance
    calls = {"n": 0}

    def bad(positions, centers, radii, params):
        out, clearance = real(positions, centers, radii, params)
        calls["n"] += 1
        if calls["n"] > 30:
            out = out.copy()
            out[1] = np.inf
        return out, clearance

    monkeypatch.setattr(avoidance, "obstacle_avoidance", bad)  # what backend "numpy" calls
    sc = point(
        [(0, 5), (5, 0), (0, -5), (-5, 0)],
        obstacles=[{"center": [30.0, 30.0], "radius": 1.0}],
        engine={"backend": "numpy"},
    )
    with pytest.raises(NonFiniteStateError) as info:
        run(sc, tmp_path / "run", plots=False)
    text = str(info.value)
    assert text.startswith("robot 1 has a non-finite state at t = 0.31 s; ")
    assert "term 'obstacles' is non-finite for robot 1" in text


def test_cli_non_finite_exit_1_one_line(tmp_path, monkeypatch):
    monkeypatch.setattr(PointVehicle, "step", _nan_after(0.2, robot=0))
    sc = tmp_path / "s.toml"
    sc.write_text(
        'duration = 1.0\n[swarm]\nvehicle = "point"\npositions = [[0.0, 5.0], [5.0, 0.0]]\n'
        '[record]\nchunk_frames = 1\n[engine]\nbackend = "numpy"\n'
    )
    res = CliRunner().invoke(app, ["run", str(sc), "--out", str(tmp_path / "o"), "--no-plots"])
    assert res.exit_code == 1
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.output
    assert lines[0].startswith("error: robot 0 has a non-finite state at t = 0.21 s")
