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
#: The whole band (Figs. 5 and 7): over the last WINDOW_S every robot within BAND_TOL of r*, and
#: no gap between neighbours on the band wider than GAP_FACTOR times the even spacing.
WINDOW_S = 10.0
BAND_TOL = 0.15
GAP_FACTOR = 2.5
#: Fig. 6 with a short avoidance distance, where its trucks clump (see the preset's comment).
CLUMP = ("paper-trajectory-nolimit", ["avoidance.distance=3.0"])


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


def band_numbers(run_dir, band_of=None) -> dict[str, float]:
    """Over the last WINDOW_S of the run, from D/trajectory and D/reference: the least share of
    live robots within BAND_TOL of the band in one frame (``within_min``), the share of all
    robot-frames within it (``within_share``) and the largest angular gap (deg) between
    neighbours among those robots (``gap_max``), measured about the centre in the coordinates
    where the band is a circle. ``band_of``: take r* and the band's shape from that run
    (paper-trajectory's band for Fig. 6, which has none)."""
    res = Result(run_dir)
    traj, ref = res.trajectory(), res.reference()
    shape = Result(band_of or run_dir)
    f = shape.scenario.formation
    assert f.radius == "elliptical"
    w = np.array([f.alpha, f.beta])
    scale = np.sqrt(w / w.min())  # the band is a circle of radius r* in these coordinates
    r_star = float(shape.reference()["ring_radius"].iloc[-1])
    assert r_star > 0.0
    t_end = float(traj["t"].max())
    out = {"within_min": 1.0, "gap_max": 0.0, "near": 0, "all": 0}
    for t, xy, c, h in frames(traj, ref):
        if t < t_end - WINDOW_S - 1e-9:
            continue
        local = np.array([track_errors(p, c, h) for p in xy]) * scale
        rho = np.hypot(local[:, 0], local[:, 1])
        near = np.abs(rho - r_star) <= BAND_TOL * r_star
        out["within_min"] = min(out["within_min"], float(near.mean()))
        out["near"] += int(near.sum())
        out["all"] += near.size
        bearing = np.sort(np.arctan2(local[near, 1], local[near, 0]))
        gaps = np.diff(np.r_[bearing, bearing[:1] + 2 * np.pi]) if bearing.size > 1 else [2 * np.pi]
        out["gap_max"] = max(out["gap_max"], float(np.degrees(np.max(gaps))))
    out["within_share"] = out.pop("near") / out.pop("all")
    out["even_deg"] = 360.0 / traj[traj["t"] == t_end]["alive"].sum()
    return out


def assert_whole_band(run_dir) -> None:
    """Figs. 5 and 7: the whole band held over the last WINDOW_S, from the datasets and from
    metrics.json alike."""
    b = band_numbers(run_dir)
    assert b["within_min"] == 1.0, b  # every robot within 15 % of the band, every frame
    assert b["gap_max"] <= GAP_FACTOR * b["even_deg"], b  # 90 deg for ten robots
    m = Result(run_dir).metrics
    assert m["final_band_within_15pct_fraction"] == 1.0
    assert m["final_band_coverage_gap_max_deg"] <= GAP_FACTOR * 360.0 / m["final_alive_count"]
    assert m["final_band_coverage_gap_max_deg"] == pytest.approx(b["gap_max"], abs=1e-6)


@pytest.fixture(scope="module")
def full_runs(tmp_path_factory):
    """The four paper presets with a path or literal, and Fig. 6 with the short avoidance
    distance (``"clump"``), full length, without plots (run once)."""
    base = tmp_path_factory.mktemp("presets")
    jobs = {name: (name, []) for name in PAPER[1:]} | {"clump": CLUMP}
    dirs = {key: base / key for key in jobs}
    with ProcessPoolExecutor(max_workers=2) as pool:  # two cores: about half the time
        list(pool.map(_run_full, jobs.values(), dirs.values()))
    return dirs


def _run_full(job, out) -> None:
    name, overrides = job
    run(name, out, overrides=overrides, plots=False)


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
    assert_whole_band(d)  # the whole band, last 10 s (Fig. 6's text: "the outer band")


def test_paper_trajectory_nolimit_done_when(full_runs):
    """Fig. 6 at Fig. 5's values: nothing holds the trucks on the band, and they still avoid
    each other. They clump with a short avoidance distance (at 7.3 ft ten trucks take as much
    room as the band: docs/reproduction.md)."""
    lim_dir = full_runs["paper-trajectory"]
    free = band_numbers(full_runs["paper-trajectory-nolimit"], band_of=lim_dir)
    assert band_numbers(lim_dir)["within_share"] == 1.0
    # on paper-trajectory's band at most 80 % of the time (seed 1: 40 %; seeds 1-8: 40-70 %)
    assert free["within_share"] <= 0.8, free
    assert done_when_numbers(full_runs["paper-trajectory-nolimit"], SETTLED_S)["min_sep"] > 0.5
    lim = done_when_numbers(lim_dir, SETTLED_S)
    clump = done_when_numbers(full_runs["clump"], SETTLED_S)
    assert clump["dist_mean"] <= 0.7 * lim["dist_mean"], (clump["dist_mean"], lim["dist_mean"])
    assert clump["min_sep"] > 0.5


def test_paper_obstacles_done_when(full_runs):
    d = full_runs["paper-obstacles"]
    n = done_when_numbers(d, SETTLED_S)
    sc = Result(d).scenario
    end = np.array([100.0, 0.0])  # 5 s wait + 100 ft at 2 ft/s; the path goes on one lead
    assert np.allclose(n["end_center"], end)
    assert np.hypot(*(n["end_centroid"] - end)) <= 5.0
    assert n["min_sep"] >= 1.0
    assert n["min_clearance"] > 0.0
    assert_whole_band(d)  # the whole band again over the last 10 s, after the obstacles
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
