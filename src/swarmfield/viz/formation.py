"""Fig. 4-style plot: each robot's path, its final position, the centre and the band.

Plot functions take data and an optional ``ax``, return an object holding the figure, the axes
and the artists, and never import a GUI backend (figures are :class:`matplotlib.figure.Figure`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from swarmfield.fields.formation import FormationParams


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
    w = np.asarray(params.widths[:2], dtype=np.float64)
    if params.radius == "euclidean":
        a = b = radius
    else:
        a, b = radius * np.sqrt(w.min() / w[0]), radius * np.sqrt(w.min() / w[1])
    s = np.linspace(0.0, 2.0 * np.pi, n)
    local = np.stack([a * np.cos(s), b * np.sin(s)], axis=1)
    c, sn = np.cos(heading), np.sin(heading)
    rot = np.array([[c, -sn], [sn, c]])
    return center + local @ rot.T


def plot_formation(
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    params: FormationParams,
    ring: float,
    *,
    obstacles: list[tuple[list[float], float]] = (),  # type: ignore[assignment]
    ax: Axes | None = None,
    title: str | None = None,
) -> PlotResult:
    """Paths of every robot (at most :data:`MAX_PATHS`), final positions, the centre's path
    and the final band."""
    fig, ax = new_axes(ax)
    res = PlotResult(fig, ax)
    many = traj["robot"].nunique() > MAX_PATHS
    for _robot, g in path_subset(traj).groupby("robot", sort=True):
        g = g[g["alive"]]
        if g.empty:
            continue
        (ln,) = ax.plot(g["x"], g["y"], lw=0.8, alpha=0.7)
        res.lines.append(ln)
        if not many:
            res.markers.append(
                ax.plot(g["x"].iloc[-1], g["y"].iloc[-1], "o", color=ln.get_color(), ms=5)[0]
            )
    if many:  # one collection for every robot's final position
        fin = traj[(traj["t"] == traj["t"].max()) & traj["alive"]]
        res.markers.append(ax.plot(fin["x"], fin["y"], ".", color="C0", ms=1.0)[0])
    res.lines.append(ax.plot(ref["center_x"], ref["center_y"], "k--", lw=0.8, label="centre")[0])
    last = ref.iloc[-1]
    c = np.array([last["center_x"], last["center_y"]])
    res.markers.append(ax.plot(*c, "k+", ms=10)[0])
    if ring > 0:
        b = band_outline(c, float(last["heading"]), params, ring)
        res.lines.append(
            ax.plot(b[:, 0], b[:, 1], "k:", lw=1.0, label=f"band r* = {ring:.2f} ft")[0]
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
