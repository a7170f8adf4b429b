"""What records, measures and plots a 3D run: ``z``, ``center_z`` and the 3D band columns,
metrics of tilted rings and shells, still and moving phases, bit-for-bit resume, top and side
views."""

from __future__ import annotations

import tomllib

import numpy as np
import pyarrow.parquet as pq
import pytest
from helpers import (
    ReferenceRun,
    interrupt_and_resume,
    octahedron,
    on_tilted_ring,
    recording,
)

from swarmfield import metrics as M
from swarmfield.fields.formation import FormationParams, plane_basis, ring_radius
from swarmfield.record.recorder import read_committed
from swarmfield.result import Result
from swarmfield.run import run
from swarmfield.simulation import Simulation

#: 30° tilt about the frame's x axis.
NORMAL = (0.0, 0.5, float(np.sqrt(3.0) / 2.0))
TILTED = FormationParams(widths=(3.091, 3.091, 3.091), plane_normal=NORMAL, alpha_in=2.0)
SHELL = FormationParams(widths=(3.091, 3.091, 3.091), shape="shell", circulate="none")
R_RING, R_SHELL = ring_radius(TILTED), ring_radius(SHELL)

RING3 = """\
name = "ring3"
dim = 3
duration = 1.5
dt = 0.01
record_every = 0.05
seed = 3
[swarm]
count = 5
vehicle = "uav"
spawn = { kind = "uniform_ball", center = [0.0, 0.0, 2.0], radius = 12.0 }
[formation]
center = [0.0, 0.0, 2.0]
plane_normal = [0.0, 0.5, 0.8660254037844386]
[avoidance]
distance = "auto"
[path]
waypoints = [[0.0, 0.0, 2.0], [20.0, 5.0, 6.0]]
speed = 2.0
start = 0.5
lead = 5.0
[record]
chunk_frames = 4
"""
SHELL3 = """\
name = "shell3"
dim = 3
duration = 1.0
dt = 0.01
record_every = 0.05
seed = 4
[swarm]
count = 6
vehicle = "uav"
spawn = { kind = "uniform_ball", center = [0.0, 0.0, 0.0], radius = 12.0 }
[formation]
center = [0.0, 0.0, 0.0]
shape = "shell"
circulate = "none"
"""


@pytest.fixture(scope="module")
def ring3(tmp_path_factory) -> ReferenceRun:
    return ReferenceRun(tmp_path_factory.mktemp("ring3"), RING3)


@pytest.fixture(scope="module")
def shell3(tmp_path_factory) -> Result:
    return run(tomllib.loads(SHELL3), tmp_path_factory.mktemp("shell3") / "run")


# -- recording ------------------------------------------------------------------------------


def test_3d_trajectory_has_z_and_the_recorded_state(ring3):
    names = ring3.table.schema.names
    assert names == [
        "t", "robot", "x", "y", "z", "heading", "speed", "alive", "nearest", "clearance",
        "group",
    ]  # fmt: skip
    assert ring3.table.schema.field("z").metadata == {b"unit": b"ft"}
    # The last frame equals the simulation stepped to the same time, z included.
    sim = Simulation(ring3.scenario)
    sim.step(150)
    last = ring3.table.to_pandas().query("t == 1.5").sort_values("robot")
    np.testing.assert_array_equal(last[["x", "y", "z"]].to_numpy(), sim.state.positions)
    cols = sim.model.columns
    np.testing.assert_array_equal(last["heading"], sim.state.x[:, cols.index("heading")])
    np.testing.assert_array_equal(last["speed"], sim.state.x[:, cols.index("speed")])
    assert set(last["group"]) == {"default"}


def test_3d_reference_has_center_z_and_attract_z(ring3):
    ref = read_committed(ring3.dir, "reference").to_pandas().sort_values("t")
    assert {"center_z", "attract_z"} <= set(ref.columns)
    sim = Simulation(ring3.scenario)
    for t in (0.0, 0.5, 1.0, 1.5):
        row = ref[ref["t"] == t].iloc[0]
        want = sim.model.reference.at(t)
        np.testing.assert_array_equal(row[["center_x", "center_y", "center_z"]], want.center)
        np.testing.assert_array_equal(row[["attract_x", "attract_y", "attract_z"]], want.attract)
    assert ref["center_z"].iloc[0] == 2.0 and ref["center_z"].iloc[-1] > 2.0  # climbing


def test_3d_groups_table_describes_the_tilted_band(ring3):
    g = read_committed(ring3.dir, "groups").to_pandas()
    assert len(g) == len(ring3.times) and set(g["group"]) == {"default"}
    row = g.iloc[-1]
    assert row["shape"] == "ring" and row["band_z"] == 0.0
    np.testing.assert_allclose(row[["normal_x", "normal_y", "normal_z"]].to_numpy(float), NORMAL)
    assert row["ring_radius"] == pytest.approx(10.4478, abs=1e-4)  # Table I's r*
    assert row["band_x"] == row["band_y"] == row["ring_radius"]  # a circle in its plane
    ref = read_committed(ring3.dir, "reference").to_pandas()
    np.testing.assert_array_equal(g["alive_count"], ref["alive_count"])
    np.testing.assert_array_equal(g["avoid_distance"], ref["avoid_distance"])


def test_2d_runs_keep_their_columns_and_gain_group(tmp_path):
    res = run(
        {"name": "flat", "duration": 0.2, "swarm": {"vehicle": "point", "count": 3}},
        tmp_path / "run",
        plots=False,
    )
    traj = pq.read_table(res.run_dir / "trajectory").schema.names
    assert traj == [
        "t", "robot", "x", "y", "heading", "speed", "alive", "nearest", "clearance", "group",
    ]  # fmt: skip
    ref = pq.read_table(res.run_dir / "reference").schema.names
    assert "center_z" not in ref and "attract_z" not in ref
    groups = pq.read_table(res.run_dir / "groups").schema.names
    assert "band_z" not in groups and "shape" not in groups


def test_shell_band_columns():
    cols = M.band_columns(SHELL)
    assert cols["shape"] == "shell" and np.isnan(cols["normal_x"])
    assert cols["band_x"] == cols["band_y"] == cols["band_z"] == pytest.approx(R_SHELL)
    flat = FormationParams(widths=(3.091, 3.091, 12.364), shape="shell")
    assert M.band_columns(flat)["band_z"] == pytest.approx(ring_radius(flat) / 2.0)  # √(1/4)


# -- metrics of a tilted ring and a shell ---------------------------------------------------


def test_tilted_ring_measured_in_its_plane():
    p = on_tilted_ring(8, R_RING, NORMAL, center=(1.0, 2.0, 3.0))
    c = np.array([1.0, 2.0, 3.0])
    m = M.frame_metrics(p, c, 0.0, TILTED, R_RING)
    assert m["band_error_max_ft"] == pytest.approx(0.0, abs=1e-9)
    assert m["plane_offset_max_ft"] == pytest.approx(0.0, abs=1e-9)
    assert m["angular_gap_ratio"] == pytest.approx(1.0, abs=1e-9)  # even in the tilted plane
    assert m["shape_ratio"] == pytest.approx(1.0, abs=1e-9)  # a circle in its plane
    # Seen from above it is an ellipse: the x–y bearings would not be even.
    flat = FormationParams(widths=(3.091, 3.091))
    assert M.frame_metrics(p[:, :2], c[:2], 0.0, flat, R_RING)["angular_gap_ratio"] > 1.2
    # One robot 0.3 ft outside the band in the plane, another 0.2 ft off the plane.
    _, _, n = plane_basis(NORMAL)
    q = p.copy()
    q[0] = c + (p[0] - c) * (R_RING + 0.3) / R_RING
    q[3] = p[3] + 0.2 * n
    m = M.frame_metrics(q, c, 0.0, TILTED, R_RING)
    assert m["band_error_max_ft"] == pytest.approx(0.3, abs=1e-9)
    assert m["plane_offset_max_ft"] == pytest.approx(0.2, abs=1e-9)
    assert m["plane_offset_rms_ft"] == pytest.approx(0.2 / np.sqrt(8), abs=1e-9)


def test_tilted_ring_follows_the_heading():
    """The plane normal is in the formation frame: turned with the path's heading."""
    heading = 0.8
    rot = np.array(
        [[np.cos(heading), -np.sin(heading), 0], [np.sin(heading), np.cos(heading), 0], [0, 0, 1]]
    )
    p = on_tilted_ring(6, R_RING, NORMAL) @ rot.T
    m = M.frame_metrics(p, np.zeros(3), heading, TILTED, R_RING)
    assert m["plane_offset_max_ft"] == pytest.approx(0.0, abs=1e-9)
    assert M.frame_metrics(p, np.zeros(3), 0.0, TILTED, R_RING)["plane_offset_max_ft"] > 1.0


def test_shell_radial_error_and_neighbour_spread():
    c = np.array([0.0, 0.0, 5.0])
    p = octahedron(R_SHELL, c)
    m = M.frame_metrics(p, c, 0.0, SHELL, R_SHELL)
    assert m["band_error_max_ft"] == pytest.approx(0.0, abs=1e-9)
    assert m["nn_distance_mean_ft"] == pytest.approx(R_SHELL * np.sqrt(2.0))
    assert m["nn_distance_cv"] == pytest.approx(0.0, abs=1e-12)
    assert "angular_gap_ratio" not in m and "plane_offset_max_ft" not in m  # a surface
    q = p.copy()
    q[0] = c + (p[0] - c) * (R_SHELL - 0.4) / R_SHELL  # 0.4 ft inside the shell
    q[1] = c + np.array([0.6, 0.8, 0.0]) * R_SHELL  # next to vertex 0: uneven spacing
    m = M.frame_metrics(q, c, 0.0, SHELL, R_SHELL)
    assert m["band_error_max_ft"] == pytest.approx(0.4, abs=1e-9)
    nn = M.nn_distances(q)
    assert m["nn_distance_cv"] == pytest.approx(nn.std() / nn.mean()) and m["nn_distance_cv"] > 0.1


def test_still_and_moving_phases():
    """Still for 12 s (forming: 3 ft outside the band, on it from 5 s), moving for 12 s (0.8 ft
    outside it), still for 2 s (on it)."""

    def centre(t):
        return (0.0 if t < 12 else min(t - 12, 12.0), 0.0, 0.0)

    frames = []
    for k in range(261):
        t = round(0.1 * k, 10)
        r = R_RING + (3.0 if t < 5 else 0.8 if 12 <= t < 24 else 0.0)
        frames.append((t, on_tilted_ring(6, r, NORMAL, center=centre(t))))
    traj, ref = recording(frames, center=centre)
    s = M.time_series(traj, ref, TILTED)
    m = M.summarize(s, traj, ref)
    kinds = [(p["kind"], p["start_s"], p["end_s"]) for p in m["phases"]]
    assert kinds == [("still", 0.0, 11.9), ("moving", 12.0, 23.9), ("still", 24.0, 26.0)]
    assert m["still_band_error_max_ft"] == pytest.approx(0.0, abs=1e-9)
    assert m["moving_band_error_max_ft"] == pytest.approx(0.8, abs=1e-9)
    assert m["moving_angular_gap_ratio_max"] == pytest.approx(1.0, abs=1e-9)
    # Settled: every robot within max(0.5 ft, 5 % r*) from then to the phase's end; the
    # moving phase never is (0.8 ft off): measured over its last 10 s instead.
    assert [p["settled_s"] for p in m["phases"]] == [5.0, None, 24.0]
    assert m["phases"][1]["window_start_s"] == pytest.approx(13.9)
    assert m["still_all_settled"] is True and m["moving_all_settled"] is False
    # A circling run (the first 12 s alone) has no phases.
    still, ref0 = traj[traj["t"] < 12], ref[ref["t"] < 12]
    assert "phases" not in M.summarize(M.time_series(still, ref0, TILTED), still, ref0)


def test_a_3d_run_reports_plane_and_shell_metrics(ring3, shell3):
    m = Result(ring3.dir).write_metrics()
    for key in (
        "final_plane_offset_max_ft",
        "final_band_error_max_ft",
        "final_angular_gap_ratio_max",
    ):
        assert np.isfinite(m[key])
    assert {p["kind"] for p in m["phases"]} == {"still", "moving"}
    assert "still_plane_offset_max_ft" in m and "moving_band_error_max_ft" in m
    s = shell3.metrics
    assert s["final_nn_distance_cv"] >= 0 and s["final_band_error_max_ft"] >= 0
    assert "final_angular_gap_ratio_max" not in s and "final_plane_offset_max_ft" not in s
    # Measured against the shell: the recorded last frame gives the same numbers.
    traj, ref = shell3.trajectory(), shell3.reference()
    last = traj[traj["t"] == traj["t"].max()]
    r = ref.iloc[-1]
    c = r[["center_x", "center_y", "center_z"]].to_numpy(float)
    params, target = shell3.formation_schedule.final
    want = M.frame_metrics(last[["x", "y", "z"]].to_numpy(), c, r["heading"], params, target)
    series = shell3.series()
    assert series["band_error_max_ft"].iloc[-1] == want["band_error_max_ft"]
    assert series["nn_distance_cv"].iloc[-1] == want["nn_distance_cv"]


# -- resume ----------------------------------------------------------------------------------


@pytest.mark.parametrize("steps", [{5}, {15, 22}], ids=str)
def test_a_3d_run_resumes_bit_for_bit(tmp_path, ring3, monkeypatch, steps):
    out = tmp_path / "run"
    interrupt_and_resume(monkeypatch, ring3.scenario, out, steps)
    ring3.assert_same(out, same_chunks=False)


# -- plots -----------------------------------------------------------------------------------


def _collinear(xy: np.ndarray) -> float:
    """The smaller singular value of centred points (0 when they lie on a line)."""
    q = xy - xy.mean(axis=0)
    return float(np.linalg.svd(q, compute_uv=False)[-1] / np.sqrt(len(q)))


def test_3d_formation_plot_has_a_top_and_an_edge_on_side_view(ring3):
    res = Result(ring3.dir)
    p = res.plot()
    assert p.side is not None and len(p.views) == 2
    assert [a.get_ylabel() for a in p.views] == ["y (ft)", "z (ft)"]
    assert "edge-on" in p.side.get_title()
    band = [ln for ln in p.side.get_lines() if ln.get_label().startswith("band r*")]
    assert len(band) == 1
    xy = np.column_stack(band[0].get_data())
    assert _collinear(xy) < 1e-9  # the tilted ring seen edge-on is a line …
    top = [ln for ln in p.axes.get_lines() if ln.get_label().startswith("band r*")][0]
    assert _collinear(np.column_stack(top.get_data())) > 1.0  # … and an ellipse from above
    # The side view's band has the ring's tilt: 30° from the horizontal, over 2 r*.
    span = xy.max(axis=0) - xy.min(axis=0)
    assert np.degrees(np.arctan2(span[1], span[0])) == pytest.approx(30.0, abs=1e-6)
    assert np.hypot(*span) == pytest.approx(2 * 10.4478, rel=1e-4)  # the run's r*


def test_3d_plots_of_a_shell(shell3):
    p = shell3.plot()
    assert p.side.get_title() == "side (x–z)"
    for ax in p.views:  # the shell's outline: a circle of radius r* about the centre
        (shell,) = [ln for ln in ax.get_lines() if ln.get_label().startswith("shell r*")]
        xy = np.column_stack(shell.get_data())
        np.testing.assert_allclose(np.hypot(*xy.T), R_SHELL, rtol=1e-9)
    snaps = shell3.plot_snapshots()
    assert snaps.side is not None and len(snaps.side.get_lines()) > 3
    titles = [a.get_title() for a in shell3.plot_metrics().axes]
    assert "nearest-neighbour distance" in titles and "angular gaps" not in titles


def test_the_3d_series_plot_shows_the_plane(ring3):
    titles = [a.get_title() for a in Result(ring3.dir).plot_metrics().axes]
    assert "off the ring's plane" in titles and "shape" not in titles


def test_the_replay_reads_a_3d_run(ring3):
    from swarmfield.viz.replay import load_replay

    rp = load_replay(ring3.dir)
    assert rp.z is not None
    traj = ring3.table.to_pandas()
    assert np.nanmax(rp.z) == pytest.approx(traj["z"].max(), abs=1e-5)


def test_hand_made_3d_recording_is_plotted_in_two_views():
    p = on_tilted_ring(6, R_RING, NORMAL)
    traj, ref = recording([(0.0, p), (1.0, p)], center=lambda t: (0.0, 0.0, 0.0))
    from swarmfield.viz.formation import plot_formation

    out = plot_formation(traj, ref, TILTED)
    assert len(out.views) == 2
    finals = [ln for ln in out.side.get_lines() if ln.get_marker() == "o"]
    assert len(finals) == 6
    pts = np.array([ln.get_xydata()[0] for ln in finals])
    assert _collinear(pts) < 1e-9  # on the plane, seen edge-on
