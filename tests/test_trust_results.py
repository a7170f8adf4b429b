"""Results you can trust: metrics and plots follow the formation in force at each instant, a
used run directory is never overwritten silently, "none" is stored as null, infeasible swarms
are warned about, and lost robots are drawn."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pyarrow.dataset as ds
import pytest
from helpers import recording, ring
from typer.testing import CliRunner

import swarmfield
from swarmfield.cli import app
from swarmfield.result import Result
from swarmfield.run import OutputDirError, run
from swarmfield.scenario.load import load_scenario
from swarmfield.viz.formation import plot_formation
from swarmfield.viz.snapshots import plot_snapshots

#: r* (ft) of Table I with d_c = 10, 15 and 7 (where S_in = S_out; α_out = 0.2, α_in = 1).
R10, R15, R7 = 10.4478, 15.1837, 7.7335


def points(positions, duration=1.0, **extra) -> dict:
    """A few point robots at fixed ``positions`` around a fixed centre."""
    return {
        "name": "points",
        "duration": duration,
        "swarm": {"vehicle": "point", "positions": positions},
        **extra,
    }


# -- 1. the formation in force: reconfigure-resize (d_c 10 -> 15 -> 7, centre moved) ----------


@pytest.fixture(scope="module")
def resize(tmp_path_factory):
    out = tmp_path_factory.mktemp("resize") / "run"
    return run("reconfigure-resize", out)


def test_reference_records_the_formation_in_force_at_each_frame(resize):
    ref = resize.reference().set_index("t")
    t = ref.index.to_numpy()
    d_c = np.where(t < 20 - 1e-9, 10.0, np.where(t < 50 - 1e-9, 15.0, 7.0))
    np.testing.assert_array_equal(ref["d_c"].to_numpy(), d_c)
    r = np.where(d_c == 10.0, R10, np.where(d_c == 15.0, R15, R7))
    np.testing.assert_allclose(ref["ring_radius"].to_numpy(), r, atol=1e-4)
    # A circle (alpha = beta): both semi-axes are r*.
    np.testing.assert_array_equal(ref["band_x"].to_numpy(), ref["ring_radius"].to_numpy())
    np.testing.assert_array_equal(ref["band_y"].to_numpy(), ref["ring_radius"].to_numpy())
    # The same formations the metrics use.
    sched = resize.formation_schedule
    np.testing.assert_allclose([sched.at(x)[1] for x in t], ref["ring_radius"], rtol=1e-12)


def test_metrics_measure_the_ring_the_robots_are_on(resize):
    m = resize.metrics
    assert m["ring_radius_target_ft"] == pytest.approx(R7, abs=1e-4)
    assert m["band_tol_ft"] == 0.5  # max(0.5 ft, 5 % of 7.73 ft)
    assert m["final_band_fraction"] >= 0.9
    assert m["final_band_error_rms_ft"] == pytest.approx(
        abs(m["final_ring_radius_mean_ft"] - R7), abs=0.01
    )
    assert m["final_band_error_rms_ft"] < 0.5
    # It converged after the last event (65 s), not never.
    assert 65.0 < m["time_to_converge_s"] < 85.0
    # Per frame: against 10.45, then 15.18, then 7.73 ft.
    s = resize.series()
    t = s.index.to_numpy()
    at = {x: s.iloc[int(np.argmin(np.abs(t - x)))] for x in (19.9, 45.0)}
    assert at[19.9]["ring_radius_target_ft"] == pytest.approx(R10, abs=1e-4)
    assert at[45.0]["ring_radius_target_ft"] == pytest.approx(R15, abs=1e-4)
    assert at[45.0]["band_fraction"] == 1.0 and at[45.0]["band_error_rms_ft"] < 0.5
    assert (s.loc[t >= 85.0 - 1e-9, "band_fraction"] >= 0.9).all()


def test_band_coverage_metric(resize):
    m = resize.metrics
    # Ten robots evenly on the band: every gap 36 deg, all within 15 % of r*.
    assert m["final_band_within_15pct_fraction"] == 1.0
    assert m["final_band_coverage_gap_max_deg"] == pytest.approx(36.0, abs=0.5)
    assert m["final_band_coverage"] == pytest.approx(36.0 / m["final_band_coverage_gap_max_deg"])


def _band_radius(line, center) -> np.ndarray:
    return np.hypot(line.get_xdata() - center[0], line.get_ydata() - center[1])


def test_formation_png_draws_the_final_band(resize):
    p = resize.plot()
    (band,) = [ln for ln in p.lines if ln.get_label().startswith("band r*")]
    assert band.get_label() == f"band r* = {R7:.2f} ft"
    np.testing.assert_allclose(_band_radius(band, (10.0, 5.0)), R7, atol=1e-3)
    earlier = [ln for ln in p.lines if ln.get_color() == "0.65"]
    radii = sorted(float(_band_radius(ln, (0.0, 0.0)).mean()) for ln in earlier)
    assert radii == pytest.approx([R7, R10, R15], abs=1e-3)  # 7.73 ft before the centre moved


def test_snapshots_draw_the_band_in_force_at_each_time(resize):
    p = resize.plot_snapshots()
    bands = [ln for ln in p.lines if ln.get_linestyle() == ":"]
    assert len(bands) == 3  # t_b = 0, t_m = 47.5 s, t_f = 95 s
    want = [((0.0, 0.0), R10), ((0.0, 0.0), R15), ((10.0, 5.0), R7)]
    for ln, (c, r) in zip(bands, want, strict=True):
        np.testing.assert_allclose(_band_radius(ln, c), r, atol=1e-3)
    assert "10.45 → 15.18 → 7.73" in p.axes.get_title()


def test_metrics_png_circling_has_no_path_tracking_panels(resize, tmp_path):
    titles = [ax.get_title() for ax in resize.plot_metrics().axes]
    assert "path tracking" not in titles and "long axis vs. path" not in titles
    assert "ring radius" in titles and "angular gaps" in titles
    ax = resize.plot_metrics().axes[titles.index("ring radius")]
    (target,) = [ln for ln in ax.get_lines() if ln.get_label() == "r* in force"]
    assert set(np.round(target.get_ydata(), 2)) == {round(R10, 2), round(R15, 2), round(R7, 2)}
    # A formation on a path keeps them.
    traj = run("paper-trajectory", tmp_path / "p", overrides=["duration=1.0"], plots=False)
    assert "path tracking" in [ax.get_title() for ax in traj.plot_metrics().axes]


# -- 2. a used directory ----------------------------------------------------------------------


def test_a_second_run_into_a_used_directory_is_refused(tmp_path):
    out = tmp_path / "d"
    first = run(points([[12.0, 0.0], [-12.0, 0.0]]), out, plots=False)
    before = (out / "trajectory" / "part-000000.parquet").read_bytes()
    with pytest.raises(OutputDirError) as info:
        run("paper-circle", out, overrides=["duration=0.5"], plots=False)
    msg = str(info.value)
    assert "\n" not in msg and "--force" in msg and f"--resume {out}" in msg
    assert (out / "trajectory" / "part-000000.parquet").read_bytes() == before
    assert Result(out).scenario.name == "points"
    # --resume of it still works (a complete run: nothing to do) …
    assert run(out=out, resume=True, plots=False).metrics == first.metrics
    # … and --force replaces it.
    assert run("paper-circle", out, overrides=["duration=0.5"], force=True, plots=False)
    assert Result(out).scenario.name == "paper-circle"


def test_cli_second_run_exits_2_with_one_line(tmp_path):
    out = tmp_path / "d"
    args = ["run", "paper-circle", "--duration", "0.5", "--out", str(out), "--no-plots"]
    assert CliRunner().invoke(app, args).exit_code == 0
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2
    (line,) = res.output.strip().splitlines()
    assert line == (
        f"error: --out {out}: already holds a swarmfield run; use --force to replace it, "
        f"or `swarmfield run --resume {out}` to continue it"
    )


# -- 3. "none" is null ------------------------------------------------------------------------


def test_nearest_and_clearance_are_null_where_there_is_none(tmp_path):
    # Two robots 200 ft apart (far beyond the avoidance cut-off), a third 3 ft from the first.
    res = run(points([[100.0, 0.0], [-100.0, 0.0], [100.0, 3.0]]), tmp_path / "d", plots=False)
    table = ds.dataset(tmp_path / "d" / "trajectory").to_table()
    nearest = table.column("nearest").to_numpy(zero_copy_only=False)
    robot = table.column("robot").to_numpy()
    assert np.isnan(nearest[robot == 1]).all()  # alone: null
    assert np.isfinite(nearest[robot != 1]).all() and nearest[robot == 0][0] == pytest.approx(3.0)
    assert table.column("clearance").null_count == table.num_rows  # no obstacles
    df = res.trajectory()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        df.describe()
    m = json.loads((tmp_path / "d" / "metrics.json").read_text(), parse_constant=_no_constant)
    assert m["min_obstacle_clearance_ft"] is None
    assert m["min_separation_ft"] == pytest.approx(float(np.nanmin(nearest)))


def test_metrics_without_any_neighbour_in_range(tmp_path):
    res = run(points([[100.0, 0.0], [-100.0, 0.0]]), tmp_path / "d", plots=True)
    m = json.loads((tmp_path / "d" / "metrics.json").read_text(), parse_constant=_no_constant)
    assert m["min_separation_ft"] is None and m["final_min_separation_ft"] is None
    assert (tmp_path / "d" / "metrics.png").stat().st_size > 1000
    assert res.series()["alive_count"].eq(2).all()


def _no_constant(name):
    raise AssertionError(f"metrics.json holds {name}, which is not JSON")


# -- 4. an infeasible swarm -------------------------------------------------------------------


def test_more_robots_than_the_band_holds_warns_with_the_numbers():
    with pytest.warns(swarmfield.FeasibilityWarning) as got:
        load_scenario("paper-circle", overrides=["swarm.count=1000"])
    (w,) = got
    assert str(w.message).startswith(
        "1000 robots at avoidance.distance = 6 ft need 6000 ft of band, but the band "
        "(r* = 10.45 ft) is 65.65 ft around: they cannot keep 6 ft apart on it (at most 10 can)"
    )
    assert issubclass(swarmfield.FeasibilityWarning, UserWarning)


@pytest.mark.parametrize(
    "overrides",
    [
        [],  # 10 x 6 ft = 60 ft < 65.65 ft
        ["swarm.count=1000", 'avoidance.distance="auto"'],
        ["swarm.count=1000", "avoidance.enabled=false"],
        ["swarm.count=1000", "formation.limiting=false"],  # no band to hold them
    ],
    ids=["fits", "auto", "no-avoidance", "no-band"],
)
def test_a_feasible_swarm_is_not_warned(overrides):
    with warnings.catch_warnings():
        warnings.simplefilter("error", swarmfield.FeasibilityWarning)
        load_scenario("paper-circle", overrides=overrides)


def test_an_event_that_overfills_the_band_warns():
    ev = "[{at = 1.0, add = {count = 2, positions = [[20.0, 0.0], [-20.0, 0.0]]}}]"
    with pytest.warns(
        swarmfield.FeasibilityWarning, match=r"^after event 0 \(t = 1 s\): 12 robots"
    ):
        load_scenario("paper-circle", overrides=[f"events={ev}"])


# -- 5. lost robots ---------------------------------------------------------------------------


def _lost_run(tmp_path):
    sc = points(ring(4, 10.0).tolist(), duration=2.0, events=[{"at": 0.5, "remove": [2]}])
    return run(sc, tmp_path / "d", plots=False)


def test_formation_plot_marks_lost_robots(tmp_path):
    res = _lost_run(tmp_path)
    traj = res.trajectory()
    where = traj[(traj.robot == 2) & (traj.t == traj.t.max())][["x", "y"]].to_numpy()[0]
    p = res.plot()
    (lost,) = [m for m in p.markers if m.get_label() == "lost (1)"]
    assert lost.get_marker() == "x"
    np.testing.assert_array_equal([lost.get_xdata()[0], lost.get_ydata()[0]], where)
    snap = res.plot_snapshots()
    (lost,) = [m for m in snap.markers if m.get_label().startswith("lost")]
    assert lost.get_label() == "lost (1) by t_m"  # lost at 0.5 s: by t_m = 1 s, drawn once
    np.testing.assert_array_equal([lost.get_xdata()[0], lost.get_ydata()[0]], where)


def test_plots_of_hand_made_recordings_mark_lost_robots():
    traj, ref = recording(
        [(0.5 * k, ring(5, 10.0)) for k in range(5)], alive=lambda t, i: not (i == 0 and t >= 1)
    )
    params = load_scenario("paper-circle")
    from swarmfield.scenario.build import build_formation

    form = build_formation(params)
    p = plot_formation(traj, ref, form)
    assert [m.get_label() for m in p.markers if m.get_marker() == "x"] == ["lost (1)"]
    s = plot_snapshots(traj, ref, form, times=[0.0, 2.0])
    assert [m.get_label() for m in s.markers if m.get_marker() == "x"] == ["lost (1) by t1"]
    from swarmfield.metrics import band_axes

    r, d_c, bx, by = band_axes(form)
    assert (d_c, bx, by) == (10.0, r, r) and r == pytest.approx(R10, abs=1e-4)


def test_metrics_png_of_a_round_formation_on_a_path_has_no_long_axis_panel(tmp_path):
    # uav-ring-3d: a round ring that climbs along a path. Its principal axes point anywhere
    # (the panel was noise between 0° and 90°); an elongated formation keeps the panel.
    ring = run("uav-ring-3d", tmp_path / "r", overrides=["duration=1.0"], plots=False)
    titles = [ax.get_title() for ax in ring.plot_metrics().axes]
    assert not ring.elongated and "long axis vs. path" not in titles
    assert "path tracking" in titles and "angular gaps" in titles
    oval = run("paper-trajectory", tmp_path / "p", overrides=["duration=1.0"], plots=False)
    assert oval.elongated and "long axis vs. path" in [
        a.get_title() for a in oval.plot_metrics().axes
    ]
