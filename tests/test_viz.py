"""Plots asserted on their artists, not pixels; the ``field`` command end to end."""

from __future__ import annotations

import subprocess
import sys

import helpers
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from typer.testing import CliRunner

from swarmfield.cli import app
from swarmfield.engine import TERMS
from swarmfield.fields.formation import FormationParams
from swarmfield.metrics import FormationSchedule
from swarmfield.run import run
from swarmfield.scenario.build import build_model
from swarmfield.scenario.load import load_scenario
from swarmfield.viz.fieldplot import (
    TERM_NAMES,
    check_term,
    grid_points,
    plot_field,
    plot_scenario_field,
    sample_field,
)
from swarmfield.viz.series import PANELS, plot_metric, plot_metrics
from swarmfield.viz.snapshots import plot_snapshots, snapshot_times

PARAMS = FormationParams(
    widths=(2.3979, 0.0953), d_c=20.0, alpha_out=0.2, alpha_perp=1, alpha_in=30
)


def recording(n_robots=4, n_frames=11, lost_at=None):
    """Robots i at (t + cos i, 3 i) ft, the centre at (t, 0); robot 0 lost from ``lost_at`` s."""
    frames = [
        (0.5 * k, np.array([[0.5 * k + np.cos(i), 3.0 * i] for i in range(n_robots)]))
        for k in range(n_frames)
    ]
    return helpers.recording(
        frames,
        center=lambda t: (t, 0.0),
        alive=lambda t, i: not (lost_at is not None and i == 0 and t >= lost_at),
    )


def test_no_gui_backend_is_imported():
    code = (
        "import sys, swarmfield.viz.snapshots, swarmfield.viz.series, swarmfield.viz.fieldplot;"
        "import swarmfield.result; assert 'matplotlib.pyplot' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_snapshot_times():
    assert snapshot_times(np.arange(11) * 0.5) == [0.0, 2.5, 5.0]
    assert snapshot_times([1.0, 1.0]) == [1.0]
    assert snapshot_times([]) == []


def test_snapshots_artists():
    traj, ref = recording()
    res = plot_snapshots(
        traj,
        ref,
        PARAMS,
        20.0,
        obstacles=[([1.0, 2.0], 0.5), ([3.0, -2.0], 1.0)],
        waypoints=[[0.0, 0.0], [5.0, 0.0]],
        title="x",
    )
    assert isinstance(res.figure, Figure)
    # 4 robot paths, the centre's track, the waypoints, one band per snapshot.
    assert len(res.lines) == 4 + 1 + 1 + 3
    # Per snapshot: one Line2D of robots and one centre marker.
    assert len(res.markers) == 2 * 3
    assert [len(m.get_xdata()) for m in res.markers[::2]] == [4, 4, 4]
    assert len(res.patches) == 2
    labels = [m.get_label() for m in res.markers[::2]]
    assert labels == ["t_b = 0.0 s", "t_m = 2.5 s", "t_f = 5.0 s"]


def test_snapshots_on_given_axes_and_lost_robot():
    fig = Figure()
    ax = fig.add_subplot(1, 2, 2)
    traj, ref = recording(lost_at=2.0)
    res = plot_snapshots(traj, ref, PARAMS, 0.0, times=[0.0, 4.0], ax=ax)
    assert res.axes is ax and res.figure is fig
    assert [len(m.get_xdata()) for m in res.markers[:4:2]] == [4, 3]  # robot 0 lost at 2 s
    (lost,) = res.markers[4:]  # … and marked where it was lost, once
    assert lost.get_label() == "lost (1) by t1" and lost.get_marker() == "x"
    assert (lost.get_xdata()[0], lost.get_ydata()[0]) == (4.0 + np.cos(0), 0.0)


def test_metrics_plot_marks_events_on_every_panel():
    idx = pd.Index(np.arange(20) * 0.5, name="t")
    series = pd.DataFrame(
        {
            "band_error_rms_ft": np.linspace(3, 0, 20),
            "min_separation_ft": np.full(20, 2.0),
            "cross_track_ft": np.zeros(20),
            "min_clearance_ft": np.full(20, np.inf),  # no obstacles: not drawn
        },
        index=idx,
    )
    res = plot_metrics(series, events=[2.0, 7.5], band_tol=0.5)
    assert len(res.axes) == len(PANELS)
    assert len(res.event_lines) == 2 * len(PANELS)
    assert sorted({ln.get_xdata()[0] for ln in res.event_lines}) == [2.0, 7.5]
    # Three metrics drawn plus the band tolerance line.
    assert len(res.lines) == 3 + 1


def test_plot_metric_single_panel():
    series = pd.DataFrame({"a": [1.0, 2.0], "b": [np.nan, np.nan]}, index=[0.0, 1.0])
    res = plot_metric(series, ["a", "b", "missing"], events=[0.5])
    assert len(res.lines) == 1 and len(res.markers) == 1
    empty = plot_metric(series, ["b"])
    assert not empty.lines and empty.axes.texts[0].get_text() == "not measured"


def test_metrics_plot_rejects_wrong_axes():
    fig = Figure()
    with pytest.raises(ValueError, match="one per panel"):
        plot_metrics(pd.DataFrame(), axes=[fig.add_subplot(1, 1, 1)])


def test_check_term():
    for name in TERM_NAMES:
        assert check_term(name) == name
    assert set(TERM_NAMES) == {"total", *TERMS}
    with pytest.raises(ValueError, match="did you mean 'perp'"):
        check_term("prep")


def test_sample_field_terms_sum_to_total():
    sc = load_scenario("paper-obstacles")
    model = build_model(sc)
    ref = model.reference.at(20.0)
    _, _, pts = grid_points((20, 80, -20, 20), 7)
    robots = np.array([[40.0, 5.0], [45.0, -5.0]])
    parts = [sample_field(model, ref, pts, k, robots) for k in TERMS]
    total = sample_field(model, ref, pts, "total", robots)
    assert np.allclose(sum(parts), total)
    assert np.abs(parts[TERMS.index("robots")]).max() > 0  # probes near robots are pushed
    assert np.allclose(sample_field(model, ref, pts, "robots", None), 0.0)
    assert np.allclose(parts[TERMS.index("perp")], 0.0)  # circulate = "none"


def test_sample_field_in_points_toward_the_centre_outside_the_band():
    model = build_model(load_scenario("paper-circle"))
    ref = model.reference.at(0.0)
    pts = np.array([[15.0, 0.0], [0.0, -14.0], [5.0, 0.0]])
    v = sample_field(model, ref, pts, "in")
    assert v[0, 0] < 0 and v[1, 1] > 0  # beyond the band: toward the centre (Fig. 1a)
    assert v[2, 0] > 0  # inside it S_in < 0: outward
    out = sample_field(model, ref, pts, "out")
    assert out[0, 0] > 0  # Fig. 1b: away from the centre


@pytest.mark.parametrize("style", ["quiver", "stream"])
def test_field_plot_artists(style):
    model = build_model(load_scenario("paper-obstacles"))
    ref = model.reference.at(10.0)
    robots = np.array([[0.0, 5.0], [3.0, -4.0]])
    res = plot_field(model, ref, term="total", robots=robots, n=9, style=style)
    # centre, attractive point, robots
    assert len(res.markers) == 3
    assert len(res.markers[2].get_xdata()) == 2
    # quiver (or stream arrows) + five obstacles
    assert len(res.patches) == 1 + 5
    if style == "quiver":
        assert res.patches[0].U.shape == (81,)
        assert len(res.lines) == 1  # the band
    else:
        assert len(res.lines) == 2  # streamlines + band


def test_plot_scenario_field_checks_inputs():
    with pytest.raises(ValueError, match="unknown term"):
        plot_scenario_field("paper-circle", term="nope")
    with pytest.raises(ValueError, match="t = -1"):
        plot_scenario_field("paper-circle", t=-1.0)


def test_field_cli_writes_a_png(tmp_path):
    out = tmp_path / "fig1c.png"
    r = CliRunner().invoke(
        app, ["field", "paper-circle", "--term", "perp", "--grid", "9", "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = CliRunner().invoke(
        app, ["field", "paper-trajectory", "--t", "20", "--style", "stream", "--out", str(out)]
    )
    assert r.exit_code == 0, r.output


@pytest.mark.parametrize(
    "args",
    [
        ["--term", "bogus"],
        ["--style", "arrows"],
        ["--t", "-3"],
        ["--grid", "1"],
        ["--set", "formation.d_c=-1"],
    ],
)
def test_field_cli_errors_exit_2_with_one_line(tmp_path, args):
    out = tmp_path / "f.png"
    r = CliRunner().invoke(app, ["field", "paper-circle", "--out", str(out), *args])
    assert r.exit_code == 2, r.output
    assert len(r.output.strip().splitlines()) == 1
    assert "error" in r.output
    assert not out.exists()


def test_field_cli_bad_output(tmp_path):
    r = CliRunner().invoke(app, ["field", "paper-circle", "--out", str(tmp_path / "f.jpg")])
    assert r.exit_code == 2 and ".png" in r.output
    r = CliRunner().invoke(app, ["field", "paper-circle", "--out", str(tmp_path / "no/f.png")])
    assert r.exit_code == 2 and "does not exist" in r.output


def test_run_writes_snapshots_and_metrics_png(tmp_path):
    res = run("paper-trajectory", tmp_path / "d", overrides=["duration=2.0"])
    for name in ("formation.png", "snapshots.png", "metrics.png"):
        p = tmp_path / "d" / name
        assert p.read_bytes()[:4] == b"\x89PNG"
        assert p.stat().st_size < 400_000
    snap = res.plot_snapshots()
    assert len(snap.markers) == 6 and len(snap.patches) == 0
    mp = res.plot_metrics()
    assert len(mp.axes) == len(PANELS) and mp.event_lines == []


# -- 3D projections -------------------------------------------------------------------------


@pytest.mark.parametrize("heading", [0.0, 0.6])
def test_the_outline_of_an_ellipsoidal_shell_in_each_view(heading):
    """Semi-axes a, b, c along the formation frame (turned by ``heading``): from above the
    ellipse (a, b) turned by the heading; from the side (x–z) an upright ellipse of half-width
    √(a² cos² h + b² sin² h) and half-height c."""
    from swarmfield.metrics import band_semi_axes
    from swarmfield.viz.formation import projected_band, projections

    shell = FormationParams(widths=(1.0, 4.0, 9.0), shape="shell")
    a, b, c = band_semi_axes(shell, 6.0)
    assert (a, b, c) == pytest.approx((6.0, 3.0, 2.0))
    top, side = projections(3)
    centre = np.array([1.0, -2.0, 3.0])
    xy = projected_band(centre, heading, shell, 6.0, top, n=2001)
    rot = np.array([[np.cos(heading), np.sin(heading)], [-np.sin(heading), np.cos(heading)]])
    local = (xy - centre[:2]) @ rot.T
    np.testing.assert_allclose((local[:, 0] / a) ** 2 + (local[:, 1] / b) ** 2, 1.0, atol=1e-9)
    xz = projected_band(centre, heading, shell, 6.0, side, n=2001) - centre[[0, 2]]
    half = np.sqrt(a**2 * np.cos(heading) ** 2 + b**2 * np.sin(heading) ** 2)
    np.testing.assert_allclose((xz[:, 0] / half) ** 2 + (xz[:, 1] / c) ** 2, 1.0, atol=1e-9)


def test_a_flat_3d_ring_is_seen_from_the_side_along_y():
    from swarmfield.viz.formation import projected_band, projections

    flat = FormationParams(widths=(3.091, 3.091, 3.091))
    schedules = {"default": FormationSchedule.constant(flat)}
    top, side = projections(3, schedules)
    assert side.name == "side (x–z)"
    xz = projected_band(np.array([0.0, 0.0, 4.0]), 0.0, flat, 10.0, side)
    np.testing.assert_allclose(xz[:, 1], 4.0)  # a level ring: a horizontal line at its height
    assert xz[:, 0].max() == pytest.approx(10.0, rel=1e-3)


def test_series_panels_for_3d_runs():
    from swarmfield.viz.series import NN_PANEL, PLANE_PANEL, panels_for

    ring3 = pd.DataFrame({"plane_offset_max_ft": [0.1]})
    shell = pd.DataFrame({"nn_distance_cv": [0.1]})
    assert PLANE_PANEL in panels_for(ring3) and "shape" not in [p[0] for p in panels_for(ring3)]
    titles = [p[0] for p in panels_for(shell, path=False)]
    assert NN_PANEL in panels_for(shell, path=False) and "angular gaps" not in titles
    assert panels_for(pd.DataFrame(), path=True) == PANELS


def test_a_round_formation_on_a_path_shows_its_gaps_not_a_long_axis():
    from swarmfield.viz.series import panels_for

    round_ = pd.DataFrame({"shape_ratio": [1.0, 1.02], "shape_long_axis_deg": [np.nan, np.nan]})
    oval = pd.DataFrame({"shape_ratio": [3.0, 3.1], "shape_long_axis_deg": [88.0, 89.0]})
    assert "long axis vs. path" in [p[0] for p in panels_for(oval)]
    titles = [p[0] for p in panels_for(round_)]
    assert "long axis vs. path" not in titles and "angular gaps" in titles
    assert "path tracking" in titles
