"""Figs. 5–7-style snapshots: the swarm at t_b (start), t_m (middle) and t_f (end) of a run.

Each snapshot draws the live robots, the robots lost by then (×), the formation centre and the
band in force at that time (after any ``set`` event); behind them are every robot's path, the
centre's track, the planned path (waypoints) and the obstacles. Like every plot here it takes
data and an optional ``ax`` and returns a :class:`~swarmfield.viz.formation.PlotResult`; no GUI
backend is imported.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.patches import Circle

from swarmfield.fields.formation import FormationParams
from swarmfield.metrics import FormationSchedule, as_schedule
from swarmfield.viz.formation import (
    PlotResult,
    band_outline,
    lost_positions,
    new_axes,
    path_subset,
)

#: Marker and colour of each snapshot, in order t_b, t_m, t_f (more snapshots cycle).
STYLES = (("o", "C0"), ("s", "C1"), ("^", "C3"), ("D", "C2"), ("v", "C4"))
LABELS = ("t_b", "t_m", "t_f")


def snapshot_times(t: Sequence[float] | np.ndarray, count: int = 3) -> list[float]:
    """``count`` recorded times spread evenly from the first to the last (t_b, t_m, t_f).

    Each is the recorded time nearest to its even share of the run, so they are frames that
    exist; duplicates (a very short run) are dropped.
    """
    tt = np.unique(np.asarray(t, dtype=np.float64))
    if tt.size == 0:
        return []
    want = np.linspace(tt[0], tt[-1], max(int(count), 1))
    picked = [float(tt[np.argmin(np.abs(tt - w))]) for w in want]
    return list(dict.fromkeys(picked))


def plot_snapshots(
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    params: FormationParams | FormationSchedule,
    ring: float | None = None,
    *,
    times: Sequence[float] | None = None,
    obstacles: Sequence[tuple[Sequence[float], float]] = (),
    waypoints: Sequence[Sequence[float]] | None = None,
    ax: Axes | None = None,
    title: str | None = None,
) -> PlotResult:
    """Robots, centre and band at ``times`` (default :func:`snapshot_times`) over the paths.

    Parameters
    ----------
    traj, ref : the run's trajectory and reference tables (see :class:`swarmfield.Result`).
    params : the formation, or a :class:`~swarmfield.metrics.FormationSchedule` of the
        formations in force over the run (each snapshot draws the band in force at its time).
    ring : band radius r* (ft) of a single formation (default: where S_in = S_out); with 0
        (no limiting functions) d_c is drawn instead, grey.
    times : snapshot times (s); each is matched to the nearest recorded frame.
    obstacles : (centre, radius) discs, ft.
    waypoints : the planned path (ft), drawn dash-dotted.

    Returns
    -------
    PlotResult
        ``lines``: one path per robot, the centre's track, the waypoints (if any) and one band
        per snapshot; ``markers``: per snapshot the robots and the centre, then one × marker
        (label "lost (n) by t_x") per snapshot by which robots were lost, each robot once;
        ``patches``: the obstacles.
    """
    fig, ax = new_axes(ax, size=(8.0, 5.0))
    res = PlotResult(fig, ax)
    for _robot, g in path_subset(traj).groupby("robot", sort=True):
        g = g[g["alive"]]
        if g.empty:
            continue
        res.lines.append(ax.plot(g["x"], g["y"], color="0.6", lw=0.6, alpha=0.6, zorder=1)[0])
    res.lines.append(
        ax.plot(ref["center_x"], ref["center_y"], "k--", lw=0.8, label="centre", zorder=2)[0]
    )
    if waypoints is not None:
        w = np.asarray(waypoints, dtype=np.float64)
        res.lines.append(ax.plot(w[:, 0], w[:, 1], "k-.", lw=0.8, label="path", zorder=2)[0])
    for center, radius in obstacles:
        res.patches.append(ax.add_patch(Circle(center, radius, color="0.35", alpha=0.7)))
    recorded = traj["t"].to_numpy()
    picks = snapshot_times(recorded) if times is None else list(times)
    ref_t = ref["t"].to_numpy()
    schedule = as_schedule(params, ring)
    rings = []
    lost_marks = []
    marked: set[int] = set()
    for k, t_want in enumerate(picks):
        t = float(recorded[np.argmin(np.abs(recorded - t_want))]) if recorded.size else t_want
        marker, color = STYLES[k % len(STYLES)]
        name = LABELS[k] if len(picks) == 3 else f"t{k}"
        form, r_star = schedule.at(t)
        rings.append(r_star)
        rows = traj[(traj["t"] == t) & traj["alive"]]
        res.markers.append(
            ax.plot(
                rows["x"],
                rows["y"],
                marker,
                ls="none",
                ms=5,
                mfc="none" if k == 0 else color,
                mec=color,
                label=f"{name} = {t:.1f} s",
                zorder=4,
            )[0]
        )
        r = ref.iloc[int(np.argmin(np.abs(ref_t - t)))]
        c = np.array([r["center_x"], r["center_y"]])
        res.markers.append(ax.plot(*c, "+", color=color, ms=9, mew=1.5, zorder=5)[0])
        band_r = r_star if r_star > 0 else form.d_c
        b = band_outline(c, float(r["heading"]), form, band_r)
        res.lines.append(
            ax.plot(b[:, 0], b[:, 1], ":", color=color if r_star > 0 else "0.5", lw=1.0, zorder=3)[
                0
            ]
        )
        gone = lost_positions(traj, t)
        gone = gone[~gone["robot"].isin(marked)]  # each lost robot once, at its first snapshot
        marked.update(gone["robot"].tolist())
        if not gone.empty:
            lost_marks.append(
                ax.plot(
                    gone["x"],
                    gone["y"],
                    "x",
                    ls="none",
                    color=color,
                    ms=7,
                    mew=1.5,
                    label=f"lost ({len(gone)}) by {name}",
                    zorder=6,
                )[0]
            )
    res.markers.extend(lost_marks)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (ft)")
    ax.set_ylabel("y (ft)")
    distinct = list(dict.fromkeys(round(v, 2) for v in rings))
    if not distinct or distinct == [0.0]:
        d_c = schedule.at(picks[-1] if picks else 0.0)[0].d_c
        band = f"no band (d_c = {d_c:g} ft shown)"
    elif len(distinct) == 1:
        band = f"band r* = {distinct[0]:.2f} ft"
    else:
        band = "band r* = " + " → ".join(f"{v:.2f}" for v in distinct) + " ft"
    ax.set_title(f"{title}: {band}" if title else band, fontsize=10)
    ax.legend(loc="best", fontsize=7)
    return res
