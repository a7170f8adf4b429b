"""Fig. 4-style plot: each robot's path, its final position, the centre and the band.

Plot functions take data and an optional ``ax``, return an object holding the figure, the axes
and the artists, and never import a GUI backend (figures are :class:`matplotlib.figure.Figure`).
The band drawn is the formation in force at the instant shown (a
:class:`~swarmfield.metrics.FormationSchedule`); robots lost during the run are marked ×
where they were lost.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from swarmfield.fields.formation import FormationParams
from swarmfield.metrics import FormationSchedule, as_schedule, band_axes


@dataclass
class PlotResult:
    """What a plot function drew."""

    figure: Figure
    axes: Axes
    lines: list[Any] = field(default_factory=list)
    markers: list[Any] = field(default_factory=list)
    patches: list[Any] = field(default_factory=list)


def new_axes(ax: Axes | None, size: tuple[float, float] = (6.0, 6.0)) -> tuple[Figure, Axes]:
    """``ax``'s figure and ``ax``, or a new backend-free figure with one axes."""
    if ax is not None:
        return ax.figure, ax  # type: ignore[return-value]
    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.add_subplot(1, 1, 1)


#: Robots whose paths a plot draws at most; beyond it, an evenly spread subset by id (the
#: final positions of every robot are still drawn, as one collection).
MAX_PATHS = 200


def path_subset(traj: pd.DataFrame, max_paths: int = MAX_PATHS) -> pd.DataFrame:
    """The rows of at most ``max_paths`` robots, evenly spread over the ids (all when fewer)."""
    ids = np.unique(traj["robot"].to_numpy())
    if ids.size <= max_paths:
        return traj
    keep = ids[np.linspace(0, ids.size - 1, max_paths).round().astype(np.int64)]
    return traj[traj["robot"].isin(keep)]


def band_outline(
    center: np.ndarray, heading: float, params: FormationParams, radius: float, n: int = 256
) -> np.ndarray:
    """Points (n, 2) of the curve where the formation radius equals ``radius`` (ft)."""
    _, _, a, b = band_axes(params, radius)
    s = np.linspace(0.0, 2.0 * np.pi, n)
    local = np.stack([a * np.cos(s), b * np.sin(s)], axis=1)
    c, sn = np.cos(heading), np.sin(heading)
    rot = np.array([[c, -sn], [sn, c]])
    return center + local @ rot.T


def lost_positions(traj: pd.DataFrame, t: float | None = None) -> pd.DataFrame:
    """Rows (robot, x, y) of the robots lost by time ``t`` (default: the end), at the
    position where each was lost (a lost robot's recorded state is frozen there)."""
    rows = traj if t is None else traj[traj["t"] <= t + 1e-9]
    if rows.empty:
        return rows[["robot", "x", "y"]]
    last = rows[rows["t"] == rows["t"].max()]
    return last.loc[~last["alive"].astype(bool), ["robot", "x", "y"]]


def mark_lost(ax: Axes, lost: pd.DataFrame, color: str = "C3", **kw: Any) -> Any:
    """× markers at lost robots' positions, labelled "lost (n)"; None when there are none."""
    if lost.empty:
        return None
    style = {"ms": 7, "mew": 1.5, "zorder": 6, **kw}
    return ax.plot(
        lost["x"], lost["y"], "x", ls="none", color=color, label=f"lost ({len(lost)})", **style
    )[0]


def plot_formation(
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    params: FormationParams | FormationSchedule,
    ring: float | None = None,
    *,
    obstacles: list[tuple[list[float], float]] = (),  # type: ignore[assignment]
    ax: Axes | None = None,
    title: str | None = None,
) -> PlotResult:
    """Paths of every robot (at most :data:`MAX_PATHS`), final positions, the centre's path,
    robots lost (×) and the band in force at the end (earlier bands, when a ``set`` event
    changed it, in light grey).

    ``params`` is the formation or a :class:`~swarmfield.metrics.FormationSchedule`;
    ``ring`` (ft) overrides r* of a single formation.
    """
    schedule = as_schedule(params, ring)
    fig, ax = new_axes(ax)
    res = PlotResult(fig, ax)
    many = traj["robot"].nunique() > MAX_PATHS
    for _robot, g in path_subset(traj).groupby("robot", sort=True):
        was_lost = not bool(g["alive"].iloc[-1])
        g = g[g["alive"]]
        if g.empty:
            continue
        (ln,) = ax.plot(g["x"], g["y"], lw=0.8, alpha=0.7)
        res.lines.append(ln)
        if not many and not was_lost:
            res.markers.append(
                ax.plot(g["x"].iloc[-1], g["y"].iloc[-1], "o", color=ln.get_color(), ms=5)[0]
            )
    if many:  # one collection for every robot's final position
        fin = traj[(traj["t"] == traj["t"].max()) & traj["alive"]]
        res.markers.append(ax.plot(fin["x"], fin["y"], ".", color="C0", ms=1.0)[0])
    lost = mark_lost(ax, lost_positions(traj))
    if lost is not None:
        res.markers.append(lost)
    res.lines.append(ax.plot(ref["center_x"], ref["center_y"], "k--", lw=0.8, label="centre")[0])
    ref_t = ref["t"].to_numpy(dtype=np.float64)
    last = ref.iloc[-1]
    c = np.array([last["center_x"], last["center_y"]])
    res.markers.append(ax.plot(*c, "k+", ms=10)[0])
    final = schedule.index(float(ref_t[-1]))
    p, r = schedule.params[final], schedule.targets[final]
    band = band_outline(c, float(last["heading"]), p, r) if r > 0 else None
    drawn = [] if band is None else [band]
    label = "earlier band"
    for k in range(final):  # each earlier formation, at the last frame it was in force
        before = ref_t < (schedule.starts[k + 1] - 1e-9)
        if schedule.targets[k] <= 0 or not before.any():
            continue
        row = ref[before].iloc[-1]
        b = band_outline(
            np.array([row["center_x"], row["center_y"]]),
            float(row["heading"]),
            schedule.params[k],
            schedule.targets[k],
        )
        if any(np.allclose(b, d, atol=1e-6) for d in drawn):
            continue  # the event did not move the band (e.g. a change of direction)
        drawn.append(b)
        res.lines.append(ax.plot(b[:, 0], b[:, 1], ":", color="0.65", lw=0.8, label=label)[0])
        label = "_nolegend_"
    if band is not None:
        res.lines.append(
            ax.plot(band[:, 0], band[:, 1], "k:", lw=1.0, label=f"band r* = {r:.2f} ft")[0]
        )
    from matplotlib.patches import Circle

    for center, radius in obstacles:
        res.patches.append(ax.add_patch(Circle(center, radius, color="0.4", alpha=0.6)))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (ft)")
    ax.set_ylabel("y (ft)")
    if title:
        ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    return res
