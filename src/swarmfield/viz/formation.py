"""Fig. 4-style plot: each robot's path, its final position, the centre and the band.

Plot functions take data and an optional ``ax``, return an object holding the figure, the axes
and the artists, and never import a GUI backend (figures are :class:`matplotlib.figure.Figure`).
The band drawn is the formation in force at the instant shown (a
:class:`~swarmfield.metrics.FormationSchedule`, one per group); robots lost during the run are
marked × where they were lost.

A 3D run (a trajectory with ``z``) is drawn as two projections (:func:`projections`): from
above (x–y) and from the side: x–z, or for a tilted ring looking along its plane's level line,
so the plane is seen edge-on and a robot's distance from it reads directly. Robots of
different groups (a ``group`` column with several names) get one colour and marker per group
(:func:`group_styles`), named in the legend, and each group's band is drawn.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from swarmfield.fields.formation import FormationParams, plane_basis
from swarmfield.metrics import (
    Formations,
    FormationSchedule,
    as_schedules,
    band_axes,
    band_semi_axes,
    is_shell,
)


@dataclass
class PlotResult:
    """What a plot function drew. ``axes`` is the (top) view; a 3D run's side view is
    ``side``; ``views`` lists every axes drawn on."""

    figure: Figure
    axes: Axes
    lines: list[Any] = field(default_factory=list)
    markers: list[Any] = field(default_factory=list)
    patches: list[Any] = field(default_factory=list)
    side: Axes | None = None
    views: list[Axes] = field(default_factory=list)


def new_axes(ax: Axes | None, size: tuple[float, float] = (6.0, 6.0)) -> tuple[Figure, Axes]:
    """``ax``'s figure and ``ax``, or a new backend-free figure with one axes."""
    if ax is not None:
        return ax.figure, ax  # type: ignore[return-value]
    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.add_subplot(1, 1, 1)


def view_axes(
    ax: Axes | Sequence[Axes] | None, count: int, size: tuple[float, float]
) -> tuple[Figure, list[Axes]]:
    """The axes to draw ``count`` views on: ``ax`` (one axes: the first view only; a
    sequence: one per view), or a new figure of ``count`` side-by-side axes (``size`` is one
    view's)."""
    if ax is None:
        fig = Figure(figsize=(size[0] * count, size[1]), layout="constrained")
        return fig, [fig.add_subplot(1, count, k + 1) for k in range(count)]
    if isinstance(ax, Axes):
        return ax.figure, [ax]  # type: ignore[return-value]
    axs = list(ax)
    return axs[0].figure, axs[:count]  # type: ignore[return-value]


#: Robots whose paths a plot draws at most; beyond it, an evenly spread subset by id (the
#: final positions of every robot are still drawn, as one collection).
MAX_PATHS = 200
#: One (colour, marker) per group, in the groups' order (cycling).
GROUP_COLORS = ("C0", "C1", "C2", "C4", "C5", "C6", "C8", "C9")
GROUP_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "h")


def group_styles(names: Sequence[str]) -> dict[str, tuple[str, str]]:
    """(colour, marker) of each group name, in order."""
    return {
        str(n): (GROUP_COLORS[k % len(GROUP_COLORS)], GROUP_MARKERS[k % len(GROUP_MARKERS)])
        for k, n in enumerate(names)
    }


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
    """Points (n, 2) of the curve where the formation radius equals ``radius`` (ft), in the
    x–y plane (a 3D formation: its band in its own plane's coordinates, turned by the
    heading; see :func:`band_curve` for the band in space)."""
    _, _, a, b = band_axes(params, radius)
    s = np.linspace(0.0, 2.0 * np.pi, n)
    local = np.stack([a * np.cos(s), b * np.sin(s)], axis=1)
    c, sn = np.cos(heading), np.sin(heading)
    rot = np.array([[c, -sn], [sn, c]])
    return np.asarray(center, dtype=np.float64)[:2] + local @ rot.T


def _turn(heading: float, dim: int) -> np.ndarray:
    """The formation frame's axes in world coordinates (d × d), turned by ``heading``."""
    c, s = np.cos(heading), np.sin(heading)
    r = np.eye(dim)
    r[:2, :2] = [[c, -s], [s, c]]
    return r


def band_curve(
    center: np.ndarray, heading: float, params: FormationParams, radius: float, n: int = 256
) -> np.ndarray:
    """Points (n, d) in world coordinates of a ring's band (formation radius = ``radius``
    ft): an ellipse in the x–y plane (2D) or in the ring's tilted plane (3D)."""
    c = np.asarray(center, dtype=np.float64)
    a, b = band_semi_axes(params, radius)[:2]
    s = np.linspace(0.0, 2.0 * np.pi, n)
    if params.dim == 2:
        local = np.stack([a * np.cos(s), b * np.sin(s)], axis=1)
    else:
        e1, e2, _ = plane_basis(params.plane_normal)
        local = np.outer(a * np.cos(s), e1) + np.outer(b * np.sin(s), e2)
    return c[: params.dim] + local @ _turn(heading, params.dim).T


@dataclass(frozen=True)
class Projection:
    """A view: picture coordinates = ``matrix`` (2, d) @ world point."""

    name: str
    matrix: np.ndarray
    xlabel: str
    ylabel: str

    def __call__(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=np.float64)
        return p[..., : self.matrix.shape[1]] @ self.matrix.T


TOP = Projection("top (x–y)", np.eye(2), "x (ft)", "y (ft)")


def _world_normal(params: FormationParams, heading: float) -> np.ndarray:
    return _turn(heading, 3) @ plane_basis(params.plane_normal)[2]


def side_projection(params: FormationParams | None = None, heading: float = 0.0) -> Projection:
    """The side view of a 3D run: x–z; for a tilted ring (``params``, with the formation
    frame turned by ``heading``), looking along the line where its plane is level, so the
    plane is seen edge-on (picture x: the horizontal direction of steepest slope)."""
    if params is not None and params.dim == 3 and not is_shell(params):
        n = _world_normal(params, heading)
        h = np.hypot(n[0], n[1])
        if h > 1e-6:
            w = np.array([n[0] / h, n[1] / h, 0.0])
            if abs(w[0]) > 1 - 1e-9:
                label = "x (ft)"
            elif abs(w[1]) > 1 - 1e-9:
                label = "y (ft)"
            else:
                label = f"along ({w[0]:.2f}, {w[1]:.2f}, 0) (ft)"
            m = np.array([w, [0.0, 0.0, 1.0]])
            return Projection("side, edge-on to the ring's plane", m, label, "z (ft)")
    return Projection("side (x–z)", np.array([[1.0, 0, 0], [0, 0, 1.0]]), "x (ft)", "z (ft)")


def projections(
    dim: int, schedules: Mapping[str, FormationSchedule] | None = None, heading: float = 0.0
) -> list[Projection]:
    """The views of a run: the top view (2D), or top and side (3D; the side view edge-on to
    the first tilted ring among the groups' final formations)."""
    if dim == 2:
        return [TOP]
    top = Projection("top (x–y)", np.array([[1.0, 0, 0], [0, 1.0, 0]]), "x (ft)", "y (ft)")
    tilted = None
    for s in (schedules or {}).values():
        p = s.final[0]
        if p.dim == 3 and not is_shell(p):
            n = _world_normal(p, heading)
            if np.hypot(n[0], n[1]) > 1e-6:
                tilted = p
                break
    return [top, side_projection(tilted, heading)]


def projected_band(
    center: np.ndarray,
    heading: float,
    params: FormationParams,
    radius: float,
    view: Projection,
    n: int = 256,
) -> np.ndarray:
    """The band as seen in ``view`` (n, 2): a ring's curve projected, or a shell's outline
    (the projection of the ellipsoid of semi-axes r*·√(min w / w_k))."""
    if not is_shell(params):
        return view(band_curve(center, heading, params, radius, n))
    axes = np.diag(band_semi_axes(params, radius))
    m = view.matrix @ _turn(heading, 3) @ axes
    lam, vec = np.linalg.eigh(m @ m.T)
    root = vec @ np.diag(np.sqrt(np.maximum(lam, 0.0))) @ vec.T
    s = np.linspace(0.0, 2.0 * np.pi, n)
    return (
        view(np.asarray(center, dtype=np.float64))
        + np.stack([np.cos(s), np.sin(s)], axis=1) @ root.T
    )


def position_columns(traj: pd.DataFrame) -> list[str]:
    """["x", "y"] or, for a 3D run, ["x", "y", "z"]."""
    return ["x", "y", "z"] if "z" in traj else ["x", "y"]


def center_of(row: pd.Series, dim: int) -> np.ndarray:
    """The reference centre (dim,) of one reference row (z 0 when not recorded)."""
    return np.array([row["center_x"], row["center_y"], row.get("center_z", 0.0)][:dim], float)


def centers(ref: pd.DataFrame, dim: int) -> np.ndarray:
    """Every reference centre (K, dim)."""
    cols = ["center_x", "center_y"] + (["center_z"] if dim == 3 else [])
    r = ref if dim == 2 or "center_z" in ref else ref.assign(center_z=0.0)
    return r[cols].to_numpy(dtype=np.float64)


def lost_positions(traj: pd.DataFrame, t: float | None = None) -> pd.DataFrame:
    """Rows (robot, x, y[, z]) of the robots lost by time ``t`` (default: the end), at the
    position where each was lost (a lost robot's recorded state is frozen there)."""
    cols = ["robot", *position_columns(traj)]
    rows = traj if t is None else traj[traj["t"] <= t + 1e-9]
    if rows.empty:
        return rows[cols]
    last = rows[rows["t"] == rows["t"].max()]
    return last.loc[~last["alive"].astype(bool), cols]


def mark_lost(
    ax: Axes, lost: pd.DataFrame, color: str = "C3", view: Projection = TOP, **kw: Any
) -> Any:
    """× markers at lost robots' positions, labelled "lost (n)"; None when there are none."""
    if lost.empty:
        return None
    style = {"ms": 7, "mew": 1.5, "zorder": 6, **kw}
    xy = view(lost[position_columns(lost)].to_numpy(dtype=np.float64))
    return ax.plot(
        xy[:, 0], xy[:, 1], "x", ls="none", color=color, label=f"lost ({len(lost)})", **style
    )[0]


def group_column(traj: pd.DataFrame, names: Sequence[str]) -> np.ndarray | None:
    """Each row's group name, or None when the run has one group (or no ``group`` column)."""
    if "group" not in traj or len(names) < 2:
        return None
    return traj["group"].astype(str).to_numpy()


def schedule_names(schedules: dict[str, FormationSchedule], traj: pd.DataFrame) -> list[str]:
    """The group names to tell apart: the schedules' keys, or with one formation for all
    (key ``""``) the trajectory's ``group`` values."""
    names = list(schedules)
    if names == [""] and "group" in traj:
        return list(dict.fromkeys(traj["group"].astype(str)))
    return names


def draw_obstacles(
    ax: Axes,
    obstacles: Sequence[tuple[Sequence[float], float]],
    view: Projection,
    **style: Any,
) -> list[Any]:
    """Each obstacle (centre, radius ft) as a disc in ``view`` (a sphere's outline is the
    disc of its radius about its projected centre)."""
    from matplotlib.patches import Circle

    out = []
    for center, radius in obstacles:
        c = np.zeros(view.matrix.shape[1])
        v = np.asarray(center, dtype=np.float64)[: c.size]
        c[: v.size] = v
        out.append(ax.add_patch(Circle(tuple(view(c)), radius, **style)))
    return out


def bands_at(
    schedules: dict[str, FormationSchedule], t: float
) -> list[tuple[str, FormationParams, float]]:
    """(group, params, r*) of each group's formation in force at ``t``, one entry per distinct
    formation (groups sharing one band are drawn once, under the first's name)."""
    out: list[tuple[str, FormationParams, float]] = []
    for name, s in schedules.items():
        p, r = s.at(t)
        if any(p == q and r == rr for _, q, rr in out):
            continue
        out.append((name, p, r))
    return out


def mark_leader(ax: Axes, fin: pd.DataFrame, ref: pd.DataFrame, view: Projection = TOP):
    """A star at the final position of the leader at the end (``ref``'s last ``leader``),
    labelled "leader (id)"; None for a run without one."""
    if "leader" not in ref or ref.empty or pd.isna(ref["leader"].iloc[-1]):
        return None
    who = int(ref["leader"].iloc[-1])
    row = fin[fin["robot"] == who]
    if row.empty:
        return None
    xy = view(row[position_columns(row)].to_numpy(dtype=np.float64))
    return ax.plot(
        xy[:, 0], xy[:, 1], "*", ls="none", color="gold", mec="k", mew=0.6, ms=13,
        label=f"leader ({who})", zorder=6,
    )[0]  # fmt: skip


def plot_formation(
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    params: Formations,
    ring: float | None = None,
    *,
    obstacles: Sequence[tuple[Sequence[float], float]] = (),
    ax: Axes | Sequence[Axes] | None = None,
    title: str | None = None,
) -> PlotResult:
    """Paths of every robot (at most :data:`MAX_PATHS`), final positions, the centre's path,
    robots lost (×), the leader at the end (★, with ``[leader]``) and the band in force at
    the end (earlier bands, when a ``set`` event changed it, in light grey).

    ``params`` is the formation, a :class:`~swarmfield.metrics.FormationSchedule`, or one
    per group name (``{name: schedule}``); ``ring`` (ft) overrides r* of a single formation.
    A 3D run draws a top and a side view (:func:`projections`; ``ax``: one axes per view,
    or one axes for the top view alone); robots of several groups are coloured by group.
    """
    schedules = as_schedules(params, ring)
    dim = 3 if "z" in traj else 2
    last = ref.iloc[-1]
    views = projections(dim, schedules, float(last["heading"]))
    fig, axs = view_axes(ax, len(views), (6.0, 6.0))
    res = PlotResult(fig, axs[0], side=axs[1] if len(axs) > 1 else None, views=list(axs))
    names = schedule_names(schedules, traj)
    for k, (a, view) in enumerate(zip(axs, views, strict=False)):
        _draw_formation(res, a, view, traj, ref, schedules, names, obstacles, dim)
        a.set_aspect("equal", adjustable="datalim")
        a.set_xlabel(view.xlabel)
        a.set_ylabel(view.ylabel)
        if dim == 3:
            a.set_title(view.name if k else f"{title}: {view.name}" if title else view.name)
        elif title:
            a.set_title(title)
    axs[0].legend(loc="upper right", fontsize=8)
    return res


def _draw_formation(
    res: PlotResult,
    ax: Axes,
    view: Projection,
    traj: pd.DataFrame,
    ref: pd.DataFrame,
    schedules: dict[str, FormationSchedule],
    names: list[str],
    obstacles: Sequence[tuple[Sequence[float], float]],
    dim: int,
) -> None:
    pos = position_columns(traj)
    styles = group_styles(names)
    groups = group_column(traj, names)
    many = traj["robot"].nunique() > MAX_PATHS
    sub = path_subset(traj)
    for _robot, g in sub.groupby("robot", sort=True):
        was_lost = not bool(g["alive"].iloc[-1])
        g = g[g["alive"].astype(bool)]
        if g.empty:
            continue
        xy = view(g[pos].to_numpy(dtype=np.float64))
        if groups is None:
            (ln,) = ax.plot(xy[:, 0], xy[:, 1], lw=0.8, alpha=0.7)
            if not many and not was_lost:
                res.markers.append(ax.plot(*xy[-1], "o", color=ln.get_color(), ms=5)[0])
        else:
            color, _ = styles[str(g["group"].iloc[0])]
            (ln,) = ax.plot(xy[:, 0], xy[:, 1], lw=0.7, alpha=0.5, color=color)
        res.lines.append(ln)
    fin = traj[(traj["t"] == traj["t"].max()) & traj["alive"].astype(bool)]
    if groups is not None:  # one marker per group, named in the legend
        for name in names:
            rows = fin[fin["group"].astype(str) == name]
            if rows.empty:
                continue
            color, marker = styles[name]
            xy = view(rows[pos].to_numpy(dtype=np.float64))
            res.markers.append(
                ax.plot(
                    xy[:, 0], xy[:, 1], marker, ls="none", color=color, ms=6, mec="k", mew=0.5,
                    label=f"{name} ({len(rows)})", zorder=5,
                )[0]
            )  # fmt: skip
    elif many:  # one collection for every robot's final position
        xy = view(fin[pos].to_numpy(dtype=np.float64))
        res.markers.append(ax.plot(xy[:, 0], xy[:, 1], ".", color="C0", ms=1.0)[0])
    lost = mark_lost(ax, lost_positions(traj), view=view)
    if lost is not None:
        res.markers.append(lost)
    leader = mark_leader(ax, fin, ref, view)
    if leader is not None:
        res.markers.append(leader)
    track = view(centers(ref, dim))
    res.lines.append(ax.plot(track[:, 0], track[:, 1], "k--", lw=0.8, label="centre")[0])
    last = ref.iloc[-1]
    c = center_of(last, dim)
    res.markers.append(ax.plot(*view(c), "k+", ms=10)[0])
    ref_t = ref["t"].to_numpy(dtype=np.float64)
    t_end = float(ref_t[-1])
    final = bands_at(schedules, t_end)
    drawn: list[np.ndarray] = []
    for _, p, r in final:
        if r > 0:
            drawn.append(projected_band(c, float(last["heading"]), p, r, view))
    label = "earlier band"
    moves = np.linalg.norm(np.diff(centers(ref, dim), axis=0), axis=1)
    step = float(np.median(moves)) if moves.size else 0.0  # the centre's travel per frame
    for s in schedules.values():
        for k in range(s.index(t_end)):  # each earlier formation, at its last frame in force
            before = ref_t < (s.starts[k + 1] - 1e-9)
            if s.targets[k] <= 0 or not before.any():
                continue
            row = ref[before].iloc[-1]
            after = ref[~before]
            same = s.params[k] == s.params[k + 1] and s.targets[k] == s.targets[k + 1]
            if same and not after.empty:
                jump = np.linalg.norm(center_of(after.iloc[0], dim) - center_of(row, dim))
                if jump <= 1.5 * step + 1e-9:
                    continue  # the event left the formation where it was (a loss, an addition)
            b = projected_band(
                center_of(row, dim), float(row["heading"]), s.params[k], s.targets[k], view
            )
            if any(d.shape == b.shape and np.allclose(b, d, atol=1e-6) for d in drawn):
                continue  # the event did not move the band (e.g. a change of direction)
            drawn.append(b)
            res.lines.append(ax.plot(b[:, 0], b[:, 1], ":", color="0.65", lw=0.8, label=label)[0])
            label = "_nolegend_"
    several = len([1 for _, _, r in final if r > 0]) > 1
    for name, p, r in final:
        if not r > 0:
            continue
        b = projected_band(c, float(last["heading"]), p, r, view)
        what = "shell" if is_shell(p) else "band"
        text = f"{name} {what} r* = {r:.2f} ft" if several else f"{what} r* = {r:.2f} ft"
        color = styles[name][0] if several and name in styles else "k"
        res.lines.append(ax.plot(b[:, 0], b[:, 1], ":", color=color, lw=1.0, label=text)[0])
    res.patches.extend(draw_obstacles(ax, obstacles, view, color="0.4", alpha=0.6))
