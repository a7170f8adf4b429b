"""Every shipped preset runs; the paper presets meet the Done-when numbers of
docs/reproduction.md.

The Done-when numbers are computed here from the run directory's trajectory and reference
datasets only (``Result(D).trajectory()`` / ``.reference()``), with the metric functions of
:mod:`swarmfield.metrics`; ``docs/make_figures.py`` prints the same checks for the docs.
"""

from __future__ import annotations

import math
import tomllib
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pandas as pd
import pytest
from helpers import min_separation

from swarmfield.metrics import axis_to_track_deg, principal_axes, track_errors
from swarmfield.result import Result
from swarmfield.run import run
from swarmfield.scenario.load import load_scenario, preset_names, preset_path

PAPER = (
    "paper-circle",
    "paper-trajectory",
    "paper-trajectory-nolimit",
    "paper-obstacles",
    "paper-literal",
)
#: "After convergence" without the scenario: 10 s after the centre starts moving.
SETTLED_S = 15.0


def frames(traj: pd.DataFrame, ref: pd.DataFrame):
    """(t, live positions (n, 2), centre (2,), heading) for every recorded frame."""
    r = ref.set_index("t")
    for t, g in traj[traj["alive"]].groupby("t", sort=True):
        row = r.loc[t]
        yield (
            float(t),
            g[["x", "y"]].to_numpy(),
            np.array([row["center_x"], row["center_y"]]),
            float(row["heading"]),
        )


def done_when_numbers(run_dir, settled: float) -> dict[str, float]:
    """The Done-when quantities from D/trajectory and D/reference: over all frames (separation)
    and over t >= settled (path tracking and shape)."""
    res = Result(run_dir)
    traj, ref = res.trajectory(), res.reference()
    out = {
        "min_sep": math.inf,
        "cross_excess": -math.inf,
        "ratio_min": math.inf,
        "axis_min_deg": math.inf,
        "dist": [],
    }
    for t, xy, c, h in frames(traj, ref):
        out["min_sep"] = min(out["min_sep"], min_separation(xy))
        if t < settled - 1e-9:
            continue
        _, cross = track_errors(xy.mean(axis=0), c, h)
        across = [track_errors(p, c, h)[1] for p in xy]
        width = max(across) - min(across)
        out["cross_excess"] = max(out["cross_excess"], abs(cross) - max(2.0, 0.1 * width))
        local = np.array([track_errors(p, c, h) for p in xy])
        a, b, ang = principal_axes(local)
        out["ratio_min"] = min(out["ratio_min"], a / b)
        out["axis_min_deg"] = min(out["axis_min_deg"], axis_to_track_deg(ang))
        out["dist"].append(float(np.mean(np.hypot(local[:, 0], local[:, 1]))))
    out["dist_mean"] = float(np.mean(out.pop("dist")))
    last_t = traj["t"].max()
    last = traj[(traj["t"] == last_t) & traj["alive"]]
    out["end_centroid"] = last[["x", "y"]].to_numpy().mean(axis=0)
    out["end_center"] = ref[["center_x", "center_y"]].to_numpy()[-1]
    out["min_clearance"] = float(traj["clearance"].min())
    out["finite"] = bool(np.isfinite(traj[["x", "y", "heading", "speed"]].to_numpy()).all())
    return out


@pytest.fixture(scope="module")
def full_runs(tmp_path_factory):
    """The four paper presets with a path or literal, full length, without plots (run once)."""
    base = tmp_path_factory.mktemp("presets")
    dirs = {name: base / name for name in PAPER[1:]}
    with ProcessPoolExecutor(max_workers=2) as pool:  # two cores: ~15 s instead of ~28 s
        list(pool.map(_run_full, dirs.keys(), dirs.values()))
    return dirs


def _run_full(name, out) -> None:
    run(name, out, plots=False)


def _short(name: str) -> list[str]:
    data = tomllib.loads(preset_path(name).read_text(encoding="utf-8"))
    over = ["duration=1.0"]
    if data.get("events"):
        over.append("events=[]")  # their times lie beyond the short run
    return over


@pytest.mark.parametrize("name", preset_names())
def test_every_shipped_preset_runs(name, tmp_path):
    plots = name in PAPER
    res = run(name, tmp_path / "d", overrides=_short(name), plots=plots)
    m = res.metrics
    assert m["complete"] is True
    assert m["duration_s"] == pytest.approx(1.0)
    if plots:
        for png in ("formation.png", "snapshots.png", "metrics.png"):
            assert (tmp_path / "d" / png).stat().st_size > 1000


@pytest.mark.parametrize("name", PAPER)
def test_paper_presets_state_their_choices(name):
    """Each paper preset is listed, documented by comments and matches Table I."""
    text = preset_path(name).read_text(encoding="utf-8")
    assert text.count("chosen") >= 2
    sc = load_scenario(name)
    if name.startswith("paper-trajectory") or name == "paper-obstacles":
        f = sc.formation
        assert (f.alpha, f.beta, f.alpha_in) == (2.3979, 0.0953, 30.0)
        assert f.circulate == "none"
        assert (sc.attraction.alpha, sc.attraction.omega) == (20.0, 0.05)
        want = (8.0, 0.005) if name == "paper-obstacles" else (15.0, 0.01)
        assert (sc.avoidance.alpha, sc.avoidance.omega) == want
    if name == "paper-literal":
        assert sc.mode == "literal"
        assert sc.formation.gradient == "raw" and sc.avoidance.direction == "toward"


def test_trajectory_variants_differ_only_where_the_paper_does():
    base = load_scenario("paper-trajectory").to_dict()
    nolimit = load_scenario("paper-trajectory-nolimit").to_dict()
    obstacles = load_scenario("paper-obstacles").to_dict()
    for d in (base, nolimit, obstacles):
        d.pop("name"), d.pop("description")
    assert nolimit["formation"].pop("limiting") is False
    base_f = dict(base["formation"])
    assert base_f.pop("limiting") is True
    assert nolimit == {**base, "formation": base_f}
    assert obstacles["obstacles"] and not base["obstacles"]
    assert {k: v for k, v in obstacles.items() if k not in ("avoidance", "obstacles")} == {
        k: v for k, v in base.items() if k not in ("avoidance", "obstacles")
    }


def test_paper_trajectory_done_when(full_runs):
    d = full_runs["paper-trajectory"]
    m = Result(d).metrics
    assert m["time_to_converge_s"] is not None and m["time_to_converge_s"] < SETTLED_S
    for settled in (SETTLED_S, m["time_to_converge_s"]):
        n = done_when_numbers(d, settled)
        assert n["cross_excess"] <= 0.0, n  # within max(2 ft, 10 % of the width across)
        assert n["ratio_min"] >= 2.0, n
        assert n["axis_min_deg"] >= 60.0, n  # alpha > beta: long axis across the path
        assert n["min_sep"] >= 1.0, n
    assert m["converged_shape_ratio_min"] >= 2.0
    assert m["min_separation_ft"] >= 1.0


def test_paper_trajectory_nolimit_done_when(full_runs):
    lim = done_when_numbers(full_runs["paper-trajectory"], SETTLED_S)
    free = done_when_numbers(full_runs["paper-trajectory-nolimit"], SETTLED_S)
    assert free["dist_mean"] <= 0.7 * lim["dist_mean"], (free["dist_mean"], lim["dist_mean"])
    assert free["min_sep"] > 0.5
    m, m_lim = (
        Result(full_runs[k]).metrics for k in ("paper-trajectory-nolimit", "paper-trajectory")
    )
    assert m["final_center_distance_mean_ft"] <= 0.7 * m_lim["final_center_distance_mean_ft"]


def test_paper_obstacles_done_when(full_runs):
    d = full_runs["paper-obstacles"]
    n = done_when_numbers(d, SETTLED_S)
    sc = Result(d).scenario
    goal = np.asarray(sc.path.waypoints[-1])
    assert np.allclose(n["end_center"], goal)  # the centre reached the last waypoint
    assert np.hypot(*(n["end_centroid"] - goal)) <= 5.0
    assert n["min_sep"] >= 1.0
    assert n["min_clearance"] > 0.0
    # Recompute the clearance from the positions and the obstacle discs.
    traj = Result(d).trajectory()
    xy = traj[["x", "y"]].to_numpy()
    for o in sc.obstacles:
        assert (np.hypot(*(xy - o.center).T) > o.radius).all()


def test_paper_literal_runs_and_shows_what_happens(full_runs):
    d = full_runs["paper-literal"]
    n = done_when_numbers(d, 0.0)
    m = Result(d).metrics
    assert n["finite"]
    assert m["complete"] is True
    # What the printed paper does: no ring forms and the robots merge.
    assert m["final_band_fraction"] < 0.5
    assert m["min_separation_ft"] < 0.5
