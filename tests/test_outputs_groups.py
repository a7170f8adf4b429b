"""What records, measures and plots a run of several groups: the ``group`` column, the
``groups/`` table, each robot measured against its own group's formation, per-group summaries,
group events, checkpoints and bit-for-bit resume, group colours and bands in the plots, and the
notebook display of a Result."""

from __future__ import annotations

import io
import json
import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest
from helpers import ReferenceRun, SigintAt, interrupt_and_resume, recording, ring

from swarmfield import metrics as M
from swarmfield import run as run_module
from swarmfield.fields.formation import FormationParams, ring_radius
from swarmfield.record import checkpoint as ckpt
from swarmfield.record.atomic import sha256_file
from swarmfield.record.recorder import read_committed, read_manifest
from swarmfield.result import Result
from swarmfield.run import OutputDirError, RunInterrupted, run
from swarmfield.simulation import Simulation

#: Two groups on two rings: points with Table I's d_c = 10, trucks with d_c = 16 and kp = 5.
MIXED = """\
name = "mixed"
duration = 1.2
dt = 0.01
record_every = 0.05
seed = 5
[[swarm.groups]]
name = "points"
count = 3
vehicle = "point"
spawn = { kind = "ring", radius = 9.0 }
[[swarm.groups]]
name = "trucks"
count = 3
vehicle = { model = "rc_truck", kp = 5.0 }
spawn = { kind = "ring", radius = 15.0 }
formation = { d_c = 16.0 }
avoidance = { distance = 2.5 }
[avoidance]
distance = 4.0
[record]
chunk_frames = 4
[[events]]
at = 0.4
remove_group = "points"
[[events]]
at = 0.7
add = { group = "points", positions = [[10.0, 0.0]] }
"""
R10 = ring_radius(FormationParams())
R16 = ring_radius(FormationParams(d_c=16.0))


@pytest.fixture(scope="module")
def mixed(tmp_path_factory) -> ReferenceRun:
    return ReferenceRun(tmp_path_factory.mktemp("mixed"), MIXED)


@pytest.fixture(scope="module")
def result(mixed) -> Result:
    res = Result(mixed.dir)
    res.write_metrics()
    return res


# -- recording ------------------------------------------------------------------------------


def test_the_trajectory_names_each_robots_group(mixed):
    traj = mixed.table.to_pandas()
    first = traj[traj["t"] == 0.0].set_index("robot")["group"]
    assert first.to_dict() == {0: "points", 1: "points", 2: "points"} | {
        3: "trucks", 4: "trucks", 5: "trucks"
    }  # fmt: skip
    # The robot added at 0.7 s joins the points; ids are never reused.
    added = traj[traj["robot"] == 6]
    assert added["t"].min() == pytest.approx(0.7) and set(added["group"]) == {"points"}
    assert (
        pq.read_schema(next((mixed.dir / "trajectory").glob("*.parquet"))).field("group").type
        == "string"
    )


def test_the_groups_table_has_one_row_per_group_per_frame(mixed):
    g = read_committed(mixed.dir, "groups").to_pandas()
    ref = read_committed(mixed.dir, "reference").to_pandas().set_index("t")
    assert len(g) == 2 * len(mixed.times)
    per = g.pivot(index="t", columns="group", values="alive_count")
    np.testing.assert_array_equal(per.sum(axis=1), ref.loc[per.index, "alive_count"])
    per.index = per.index.to_numpy().round(6)  # t = step · dt: 0.35000000000000003 s
    assert per.loc[0.35, "points"] == 3 and per.loc[0.4, "points"] == 0  # removed at 0.4 s
    assert per.loc[0.7, "points"] == 1 and (per["trucks"] == 3).all()
    d = g.pivot(index="t", columns="group", values="avoid_distance")
    assert (d["points"] == 4.0).all() and (d["trucks"] == 2.5).all()  # each group's own D
    np.testing.assert_array_equal(ref["avoid_distance"], 4.0)  # the first group's
    r = g.pivot(index="t", columns="group", values="ring_radius")
    assert (r["points"] == R10).all() and (r["trucks"] == R16).all()
    assert (g.set_index("group").loc["trucks", "d_c"] == 16.0).all()
    np.testing.assert_array_equal(ref["ring_radius"], R10)  # the reference keeps group 0's


def test_a_plain_swarm_is_group_default(tmp_path):
    res = run({"name": "one", "duration": 0.1, "swarm": {"vehicle": "point", "count": 2}},
              tmp_path / "run", plots=False)  # fmt: skip
    assert set(res.trajectory()["group"]) == {"default"}
    frames = res.trajectory()["t"].nunique()
    assert frames == 2 and res.groups()["group"].tolist() == ["default"] * frames
    assert "groups" not in res.metrics  # only a scenario with [[swarm.groups]] has the table


# -- metrics: each robot against its own group's formation --------------------------------


def test_each_robot_is_measured_against_its_groups_band():
    inner, outer = FormationParams(), FormationParams(d_c=16.0)
    xy = np.vstack([ring(4, R10), ring(6, R16, phase=0.1)])
    g = np.array([0] * 4 + [1] * 6)
    m = M.frame_metrics(xy, np.zeros(2), 0.0, [inner, outer], [R10, R16], group=g)
    assert m["band_error_max_ft"] == pytest.approx(0.0, abs=1e-9)
    assert m["band_fraction"] == 1.0 and m["radius_error_mean_ft"] == pytest.approx(0.0)
    assert m["ring_radius_target_ft"] == pytest.approx((4 * R10 + 6 * R16) / 10)
    # Against the first group's band alone the outer ring is 5.6 ft off.
    one = M.frame_metrics(xy, np.zeros(2), 0.0, inner, R10)
    assert one["band_error_max_ft"] == pytest.approx(R16 - R10) and one["band_fraction"] == 0.4


def test_series_and_group_series_of_two_rings():
    inner, outer = FormationParams(), FormationParams(d_c=16.0)
    names = ["a"] * 4 + ["b"] * 6
    frames = [
        (0.5 * k, np.vstack([ring(4, R10, 0.1 * k), ring(6, R16, 0.2 * k)])) for k in range(5)
    ]
    traj, ref = recording(frames, groups=names, nearest=3.0, avoid_distance=4.0)
    forms = {"a": inner, "b": outer}
    s = M.time_series(traj, ref, forms)
    assert np.allclose(s["band_error_max_ft"], 0.0, atol=1e-9)
    assert np.allclose(s["min_separation_avoid_ratio"], 0.75)
    per = M.group_series(traj, ref, forms)
    assert list(per) == ["a", "b"]
    assert np.allclose(per["a"]["radius_mean_ft"], R10) and np.allclose(
        per["b"]["radius_mean_ft"], R16
    )
    assert (per["a"]["alive_count"] == 4).all() and (per["b"]["alive_count"] == 6).all()
    assert np.allclose(per["b"]["angular_gap_ratio"], 1.0)  # each ring evenly spaced
    # Each group's own avoidance distance from the groups/ table.
    import pandas as pd

    groups = pd.DataFrame(
        [
            {"t": t, "group": n, "avoid_distance": d}
            for t, _ in frames
            for n, d in (("a", 6.0), ("b", 3.0))
        ]
    )
    s = M.time_series(traj, ref, forms, groups=groups)
    assert np.allclose(s["min_separation_avoid_ratio"], 0.5)  # 3 ft against a's 6 ft
    with pytest.raises(ValueError, match="group 'c'"):
        M.time_series(traj.assign(group="c"), ref, forms)


def test_speed_and_steering_limits_per_group():
    frames = [(0.1 * k, ring(4, 10.0)) for k in range(3)]
    traj, ref = recording(frames, groups=["fast", "fast", "slow", "slow"], speed=4.9)
    limits = {"fast": M.VehicleLimits(max_speed=20.0), "slow": M.VehicleLimits(max_speed=5.0)}
    s = M.time_series(
        traj, ref, {"fast": FormationParams(), "slow": FormationParams()}, limits=limits
    )
    assert (s["speed_limit_fraction"] == 0.5).all()  # only the slow pair is at its limit


def test_metrics_json_has_a_summary_per_group(result):
    m = result.metrics
    assert list(m["groups"]) == ["points", "trucks"]
    trucks = m["groups"]["trucks"]
    assert trucks["ring_radius_target_ft"] == pytest.approx(R16)
    assert m["groups"]["points"]["ring_radius_target_ft"] == pytest.approx(R10)
    assert trucks["final_alive_count"] == 3 and m["groups"]["points"]["final_alive_count"] == 1
    assert m["final_alive_count"] == 4
    # The trucks' mean radius over the final window, from the trajectory by hand.
    traj, ref = result.trajectory(), result.reference().set_index("t")
    w = traj[(traj["group"] == "trucks") & (traj["t"] >= m["duration_s"] - 10 - 1e-9)]
    rho = np.hypot(w["x"] - ref.loc[w["t"], "center_x"].to_numpy(), w["y"])
    per_frame = rho.groupby(w["t"].to_numpy()).mean()
    assert trucks["final_ring_radius_mean_ft"] == pytest.approx(per_frame.mean(), rel=1e-12)
    # Steering limits only for the trucks (a point vehicle has none).
    assert m["groups"]["points"]["steer_limit_time_s"] is None
    assert trucks["steer_limit_time_s"] is not None


def test_group_events_in_the_recovery_table(result):
    kinds = [e["kind"] for e in result.metrics["recovery"]["events"]]
    assert kinds == ["remove_group", "add"]
    first = result.metrics["recovery"]["events"][0]
    assert first["alive_count"] == 3  # the trucks left after the points were removed


# -- checkpoints and resume -----------------------------------------------------------------


def test_the_checkpoint_keeps_each_robots_group(mixed):
    ck = mixed.dir / read_manifest(mixed.dir)["checkpoint"]["file"]
    with np.load(ck, allow_pickle=False) as z:
        assert z["group"].tolist() == [0, 0, 0, 1, 1, 1, 0]
        assert z["groups"].tolist() == ["points", "trucks"]
        assert int(z["dim"]) == 2


@pytest.mark.parametrize("steps", [{30}, {45, 80}], ids=str)
def test_a_mixed_run_with_group_events_resumes_bit_for_bit(tmp_path, mixed, monkeypatch, steps):
    """Interrupted before the group is removed (step 30: t = 0.3 s), between the removal and
    the addition, and after the addition."""
    out = tmp_path / "run"
    interrupt_and_resume(monkeypatch, mixed.scenario, out, steps)
    mixed.assert_same(out, same_chunks=False)


def _old_checkpoint(path, sim: Simulation) -> None:
    """A checkpoint as swarmfield wrote it before groups (format 1: no group, dim, columns)."""
    s = sim.state
    np.savez(
        path,
        format=np.array("swarmfield-checkpoint/1"),
        step=np.int64(s.step),
        ids=s.ids,
        alive=s.alive,
        x=s.x,
        next_id=np.int64(s.next_id),
        event_index=np.int64(sim.event_index),
        rng=np.array(json.dumps(sim.rng.bit_generator.state)),
    )


def test_an_old_checkpoint_restores_a_plain_swarm(tmp_path):
    sc = {"name": "old", "duration": 1.0, "swarm": {"vehicle": "unicycle", "count": 4}}
    sim = Simulation(sc)
    sim.step(30)
    _old_checkpoint(tmp_path / "ck.npz", sim)
    fresh = Simulation(sc)
    ckpt.load(tmp_path, {"file": "ck.npz"}, fresh)
    np.testing.assert_array_equal(fresh.state.x, sim.state.x)
    assert fresh.state.step == 30 and fresh.state.group.tolist() == [0] * 4
    fresh.step(10), sim.step(10)
    np.testing.assert_array_equal(fresh.state.x, sim.state.x)


def test_an_old_checkpoint_is_refused_for_groups(tmp_path, mixed):
    sim = Simulation(mixed.scenario)
    _old_checkpoint(tmp_path / "ck.npz", sim)
    with pytest.raises(ckpt.CheckpointError) as info:
        ckpt.load(tmp_path, {"file": "ck.npz"}, Simulation(mixed.scenario))
    assert str(info.value) == (
        f"{tmp_path / 'ck.npz'}: written by an older swarmfield (swarmfield-checkpoint/1: 2D, "
        "one group); this scenario has 2 group(s) in 2D, so it cannot be restored from it"
    )


def test_a_checkpoint_of_other_groups_is_refused(tmp_path, mixed):
    renamed = MIXED.replace('name = "trucks"', 'name = "lorries"').replace(
        'name = "mixed"', 'name = "renamed"'
    )
    other = tmp_path / "other.toml"
    other.write_text(renamed)
    out = tmp_path / "run"
    shutil.copytree(mixed.dir, out)
    (out / "scenario.toml").write_text((tmp_path / "other.toml").read_text())
    m = read_manifest(out)
    m["complete"] = False
    (out / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(
        OutputDirError, match="groups points, trucks; the scenario has points, lorries"
    ):
        run(out=out, resume=True, plots=False)


# -- plots and the notebook -----------------------------------------------------------------


def test_the_formation_plot_tells_groups_apart(result):
    p = result.plot()
    labels = [t.get_text() for t in p.axes.get_legend().get_texts()]
    assert "points (1)" in labels and "trucks (3)" in labels
    assert f"points band r* = {R10:.2f} ft" in labels and f"trucks band r* = {R16:.2f} ft" in labels
    final = {
        ln.get_label(): ln for ln in p.markers if ln.get_label() in ("points (1)", "trucks (3)")
    }
    assert final["points (1)"].get_marker() != final["trucks (3)"].get_marker()
    assert final["points (1)"].get_color() != final["trucks (3)"].get_color()
    bands = [ln for ln in p.lines if "band r*" in ln.get_label()]
    radii = sorted(float(np.hypot(*ln.get_xydata()[0])) for ln in bands)
    assert radii == pytest.approx([R10, R16], rel=1e-9)


def test_snapshots_and_series_of_groups(result):
    s = result.plot_snapshots()
    labels = [t.get_text() for t in s.axes.get_legend().get_texts()]
    assert "points" in labels and "trucks" in labels
    m = result.plot_metrics()
    names = {ln.get_label() for ln in m.lines}
    assert {"points: band error rms", "trucks: band error rms"} <= names


def test_the_replay_reads_the_groups(mixed):
    from swarmfield.viz.replay import load_replay

    rp = load_replay(mixed.dir)
    assert rp.group_names == ["points", "trucks"]


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Result:
    sc = {"name": "small-notebook", "duration": 0.3, "swarm": {"vehicle": "point", "count": 3}}
    return run(sc, tmp_path_factory.mktemp("small") / "run")


def test_result_shows_inline_in_a_notebook(small, monkeypatch):
    png = small._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    from PIL import Image

    assert Image.open(io.BytesIO(png)).size[0] > 300
    calls = {}

    def fake_view(run_dir, height):
        calls["args"] = (run_dir, height)
        return "frame"

    monkeypatch.setattr("swarmfield.viewer.notebook.view", fake_view)
    assert small.view(height=500) == "frame" and calls["args"] == (small.run_dir, 500)


def test_result_view_embeds_the_viewer(small):
    frame = small.view(height=480)
    html = frame._repr_html_()
    assert html.startswith("<iframe srcdoc=") and "height: 480px" in html
    assert "small-notebook" in frame.html  # the page of this run


def _as_legacy(out) -> None:
    """Rewrite the interrupted run in ``out`` as swarmfield wrote runs before groups: manifest
    format 1, no ``group`` column, no ``groups/``, a format-1 checkpoint."""
    m = read_manifest(out)
    m["format"] = "swarmfield-run/1"
    for e in m["datasets"].pop("groups"):
        (out / e["file"]).unlink()
    for e in m["datasets"]["trajectory"]:
        path = out / e["file"]
        pq.write_table(pq.read_table(path).drop_columns(["group"]), path)
        e["sha256"] = sha256_file(path)
    ck = out / m["checkpoint"]["file"]
    with np.load(ck, allow_pickle=False) as z:
        arrays = {k: z[k] for k in ("step", "ids", "alive", "x", "next_id", "event_index", "rng")}
    np.savez(ck, format=np.array("swarmfield-checkpoint/1"), **arrays)
    m["checkpoint"]["sha256"] = sha256_file(ck)
    (out / "manifest.json").write_text(json.dumps(m))


def test_a_run_started_before_groups_resumes_in_its_own_layout(tmp_path, monkeypatch):
    text = "\n".join(
        [
            'name = "legacy"', "duration = 0.6", "record_every = 0.05", "seed = 2",
            "[swarm]", 'vehicle = "unicycle"', "count = 4", "[record]", "chunk_frames = 3",
        ]
    )  # fmt: skip
    reference = ReferenceRun(tmp_path / "ref", text)
    out = tmp_path / "run"
    monkeypatch.setattr(run_module, "Recorder", SigintAt({25}))
    with pytest.raises(RunInterrupted):
        run(reference.scenario, out, plots=False)
    monkeypatch.undo()
    _as_legacy(out)
    res = run(out=out, resume=True)
    m = read_manifest(out)
    assert m["format"] == "swarmfield-run/1" and "groups" not in m["datasets"]
    assert not (out / "groups").exists() or not any((out / "groups").iterdir())
    table = read_committed(out).sort_by([("t", "ascending"), ("robot", "ascending")])
    assert "group" not in table.schema.names
    want = reference.table.drop_columns(["group"])
    assert table.equals(want)  # every row, bit for bit, in the old columns
    assert res.metrics["final_alive_count"] == 4 and (out / "formation.png").is_file()
    assert res.groups().empty and set(res.trajectory().columns) == set(want.schema.names)
