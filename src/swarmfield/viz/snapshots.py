"""Figs. 5–7-style snapshots: the swarm at t_b (start), t_m (middle) and t_f (end) of a run.

Each snapshot draws the live robots, the robots lost by then (×), the formation centre and the
band in force at that time (after any ``set`` event; each group's band when groups have their
own); behind them are every robot's path, the centre's track, the planned path (waypoints) and
the obstacles. A 3D run is drawn from above and from the side (see
:func:`swarmfield.viz.formation.projections`); with several groups, each group has its own
marker (the snapshot's colour fills it). Like every plot here it takes data and an optional
``ax`` and returns a :class:`~swarmfield.viz.formation.PlotResult`; no GUI backend is imported.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from swarmfield.metrics import Formations, FormationSchedule, as_schedules, is_shell
from swarmfield.viz.formation import (
    PlotResult,
    Projection,
    bands_at,
    center_of,
    centers,
    draw_obstacles,
    group_column,
    group_styles,
    lost_positions,
    path_subset,
    position_columns,
    projected_band,
    projections,
    schedule_names,
    view_axes,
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
    params: Formations,
    ring: float | None = None,
    *,
    times: Sequence[float] | None = None,
    obstacles: Sequence[tuple[Sequence[float], float]] = (),
    waypoints: Sequence[Sequence[float]] | None = None,
    ax: Axes | Sequence[Axes] | None = None,
    title: str | None = None,
) -> PlotResult:
    """Robots, centre and band at ``times`` (default :func:`snapshot_times`) over the paths.

    Parameters
    ----------
    traj, ref : the run's trajectory and reference tables (see :class:`swarmfield.Result`).
    params : the formation, a :class:`~swarmfield.metrics.FormationSchedule` of the
        formations in force over the run, or one per group name (each snapshot draws the
        bands in force at its time).
    ring : band radius r* (ft) of a single formation (default: where S_in = S_out); with 0
        (no limiting functions) d_c is drawn instead, grey.
    times : snapshot times (s); each is matched to the nearest recorded frame.
    obstacles : (centre, radius) discs (spheres in 3D), ft.
    waypoints : the planned path (ft), drawn dash-dotted.
    ax : one axes, or for a 3D run one per view (top, side).

    Returns
    -------
    PlotResult
        ``lines``: one path per robot, the centre's track, the waypoints (if any) and one band
        per snapshot (per group with its own band), in each view; ``markers``: per snapshot
        the robots (one artist per group with several groups) and the centre, then one ×
        marker (label "lost (n) by t_x") per snapshot by which robots were lost, each robot
        once; ``patches``: the obstacles.
    """
    schedules = as_schedules(params, ring)
    dim = 3 if "z" in traj else 2
    views = projections(dim, schedules, float(ref.iloc[-1]["heading"]) if len(ref) else 0.0)
    fig, axs = view_axes(ax, len(views), (8.0, 5.0) if dim == 2 else (6.0, 5.0))
    res = PlotResult(fig, axs[0], side=axs[1] if len(axs) > 1 else None, views=list(axs))
    recorded = traj["t"].to_numpy()
    picks = snapshot_times(recorded) if times is None else list(times)
    rings: list[float] = []
    for k, (a, view) in enumerate(zip(axs, views, strict=False)):
        rings = _draw_snapshots(
            res, a, view, traj, ref, schedules, picks, obstacles, waypoints, dim, legend=k == 0
        )
        a.set_aspect("equal", adjustable="datalim")
        a.set_xlabel(view.xlabel)
        a.set_ylabel(view.ylabel)
        if dim == 3 and k:
            a.set_title(view.name, fontsize=10)
    distinct = list(dict.fromkeys(round(v, 2) for v in rings))
    shells = all(is_shell(s.at(t)[0]) for s in schedules.values() for t in picks[-1:])
    what = "shell" if shells and picks else "band"
    if not distinct or distinct == [0.0]:
        d_c = next(iter(schedules.values())).at(picks[-1] if picks else 0.0)[0].d_c
        band = f"no band (d_c = {d_c:g} ft shown)"
    elif len(distinct) == 1:
        band = f"{what} r* = {distinct[0]:.2f} ft"
    else:
        band = f"{what} r* = " + " → ".join(f"{v:.2f}" for v in distinct) + " ft"
    if dim == 3:
        band = f"{views[0].name}; {band}"
    axs[0].set_title(f"{title}: {band}" if title else band, fontsize=10)
    axs[0].legend(loc="best", fontsize=7)
    return res


def _draw_snapshots(
    res: PlotResult,
    ax: Axes,
    view: Projection,
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    schedules: dict[str, FormationSchedule],
    picks: list[float],
    obstacles: Sequence[tuple[Sequence[float], float]],
    waypoints: Sequence[Sequence[float]] | None,
    dim: int,
    *,
    legend: bool,
) -> list[float]:
    """One view of :func:`plot_snapshots`; returns the r* of each snapshot's bands."""
    pos = position_columns(traj)
    names = schedule_names(schedules, traj)
    groups = group_column(traj, names)
    styles = group_styles(names)
    for _robot, g in path_subset(traj).groupby("robot", sort=True):
        g = g[g["alive"].astype(bool)]
        if g.empty:
            continue
        xy = view(g[pos].to_numpy(dtype=np.float64))
        res.lines.append(ax.plot(xy[:, 0], xy[:, 1], color="0.6", lw=0.6, alpha=0.6, zorder=1)[0])
    track = view(centers(ref, dim))
    res.lines.append(ax.plot(track[:, 0], track[:, 1], "k--", lw=0.8, label="centre", zorder=2)[0])
    if waypoints is not None:
        w = np.zeros((len(waypoints), dim))
        raw = np.asarray(waypoints, dtype=np.float64)
        w[:, : raw.shape[1]] = raw[:, :dim]
        w = view(w)
        res.lines.append(ax.plot(w[:, 0], w[:, 1], "k-.", lw=0.8, label="path", zorder=2)[0])
    res.patches.extend(draw_obstacles(ax, obstacles, view, color="0.35", alpha=0.7))
    recorded = traj["t"].to_numpy()
    ref_t = ref["t"].to_numpy()
    rings = []
    lost_marks = []
    marked: set[int] = set()
    for k, t_want in enumerate(picks):
        t = float(recorded[np.argmin(np.abs(recorded - t_want))]) if recorded.size else t_want
        marker, color = STYLES[k % len(STYLES)]
        name = LABELS[k] if len(picks) == 3 else f"t{k}"
        rows = traj[(traj["t"] == t) & traj["alive"].astype(bool)]
        label = f"{name} = {t:.1f} s" if legend else "_nolegend_"
        if groups is None:
            xy = view(rows[pos].to_numpy(dtype=np.float64))
            res.markers.append(
                ax.plot(
                    xy[:, 0], xy[:, 1], marker, ls="none", ms=5,
                    mfc="none" if k == 0 else color, mec=color, label=label, zorder=4,
                )[0]
            )  # fmt: skip
        else:
            for gname in names:
                sub = rows[rows["group"].astype(str) == gname]
                if sub.empty:
                    continue
                xy = view(sub[pos].to_numpy(dtype=np.float64))
                res.markers.append(
                    ax.plot(
                        xy[:, 0], xy[:, 1], styles[gname][1], ls="none", ms=5,
                        mfc="none" if k == 0 else color, mec=color, label="_nolegend_", zorder=4,
                    )[0]
                )  # fmt: skip
            if legend:  # the snapshot's colour, once
                ax.plot([], [], "o", ls="none", ms=5, mfc=color, mec=color, label=label)
        r = ref.iloc[int(np.argmin(np.abs(ref_t - t)))]
        c = center_of(r, dim)
        res.markers.append(ax.plot(*view(c), "+", color=color, ms=9, mew=1.5, zorder=5)[0])
        for _gname, form, r_star in bands_at(schedules, t):
            rings.append(r_star)
            band_r = r_star if r_star > 0 else form.d_c
            b = projected_band(c, float(r["heading"]), form, band_r, view)
            style = "--" if is_shell(form) else ":"
            res.lines.append(
                ax.plot(
                    b[:, 0], b[:, 1], style, color=color if r_star > 0 else "0.5", lw=1.0,
                    zorder=3,
                )[0]
            )  # fmt: skip
        gone = lost_positions(traj, t)
        gone = gone[~gone["robot"].isin(marked)]  # each lost robot once, at its first snapshot
        marked.update(gone["robot"].tolist())
        if not gone.empty:
            xy = view(gone[pos].to_numpy(dtype=np.float64))
            lost_marks.append(
                ax.plot(
                    xy[:, 0], xy[:, 1], "x", ls="none", color=color, ms=7, mew=1.5,
                    label=f"lost ({len(gone)}) by {name}" if legend else "_nolegend_",
                    zorder=6,
                )[0]
            )  # fmt: skip
    if groups is not None and legend:  # one entry per group: its marker
        for gname in names:
            ax.plot([], [], styles[gname][1], ls="none", color="k", mfc="none", label=gname)
    res.markers.extend(lost_marks)
    return rings
