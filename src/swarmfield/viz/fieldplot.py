"""Fig. 1 as a plot: the vector field of the whole sum (15)/(16) or of one term, on a grid.

Each grid point is treated as a probe robot and the field is evaluated there with
:func:`swarmfield.engine.command_terms` (so every switch of the scenario, literal or corrected,
applies). The robot–robot term needs the other robots: the probes feel the scenario's robots
(its initial state unless positions are given) exactly as a robot would (eq. 9–11 with the
run's avoidance distance), and do not feel each other.

Arrows show the direction; their colour the magnitude |v| (dimensionless, before κ). A 3D
scenario is drawn on the horizontal slice through the centre (z = the centre's z): the probes
lie there and the arrows show the field's x–y components; the band is drawn projected from
above.
"""

from __future__ import annotations

import difflib
from collections.abc import Sequence
from dataclasses import replace
from typing import Literal

import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Circle

from swarmfield.engine import TERMS, Model, command_terms
from swarmfield.fields.avoidance import obstacle_avoidance
from swarmfield.fields.formation import ring_radius
from swarmfield.reference import ReferenceState
from swarmfield.viz.formation import (
    PlotResult,
    band_outline,
    new_axes,
    projected_band,
    projections,
)

#: Names accepted for ``term``: each of :data:`swarmfield.engine.TERMS`, or their sum.
TERM_NAMES: tuple[str, ...] = ("total", *TERMS)

Style = Literal["quiver", "stream"]


def check_term(term: str) -> str:
    """``term`` if it names a field term; otherwise ValueError naming the allowed ones."""
    if term in TERM_NAMES:
        return term
    close = difflib.get_close_matches(term, TERM_NAMES, n=1, cutoff=0.5)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise ValueError(f"unknown term {term!r}{hint} (allowed: {', '.join(TERM_NAMES)})")


def grid_points(extent: Sequence[float], n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An n × n grid over ``extent`` = (xmin, xmax, ymin, ymax) ft: X, Y (n, n) and points
    (n², 2) in row-major order."""
    x0, x1, y0, y1 = (float(v) for v in extent)
    xs, ys = np.linspace(x0, x1, n), np.linspace(y0, y1, n)
    gx, gy = np.meshgrid(xs, ys)
    return gx, gy, np.stack([gx.ravel(), gy.ravel()], axis=1)


def sample_field(
    model: Model,
    ref: ReferenceState,
    points: np.ndarray,
    term: str = "total",
    robots: np.ndarray | None = None,
) -> np.ndarray:
    """The field (G, 2) at probe ``points`` (G, 2) ft: one term of :data:`TERM_NAMES`.

    ``robots`` (N, 2) ft are the robots the probes avoid ("robots" term); None omits it.
    """
    check_term(term)
    p = np.asarray(points, dtype=np.float64)
    if model.dim == 3 and p.shape[1] == 2:  # the horizontal slice through the centre
        z = float(np.asarray(ref.center, dtype=np.float64)[2])
        p = np.column_stack([p, np.full(p.shape[0], z)])
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        # All probes inactive: they feel every term but the robot one, and not each other.
        terms, _ = command_terms(model, p, np.zeros(p.shape[0], dtype=bool), ref)
        terms["robots"] = np.zeros_like(p)
        if robots is not None and model.avoidance is not None and len(robots):
            r = np.asarray(robots, dtype=np.float64).reshape(-1, model.dim)
            dist = model.avoidance_distance(r.shape[0])
            # Robots act on a probe like zero-radius obstacles at the robot distance D.
            params = replace(model.avoidance, obstacle_distance=dist)
            terms["robots"], _ = obstacle_avoidance(p, r, np.zeros(r.shape[0]), params)
    if term == "total":
        return sum((terms[k] for k in TERMS), np.zeros_like(p))[:, : np.shape(points)[1]]
    return terms[term][:, : np.shape(points)[1]]


def default_extent(
    model: Model, ref: ReferenceState, robots: np.ndarray | None = None
) -> tuple[float, float, float, float]:
    """A square (ft) around the centre covering 1.6 band radii, the robots and the obstacles."""
    r = max(ring_radius(model.formation), model.formation.d_c) * 1.6
    c = np.asarray(ref.center, dtype=np.float64)[:2]
    pts = [c - r, c + r]
    if robots is not None and len(robots):
        rb = np.asarray(robots, dtype=np.float64).reshape(-1, model.dim)[:, :2]
        pts += [rb.min(axis=0) - 2.0, rb.max(axis=0) + 2.0]
    if model.obstacle_radii.size:
        rad = model.obstacle_radii[:, None]
        oc = model.obstacle_centers[:, :2]
        pts += [(oc - rad).min(axis=0), (oc + rad).max(0)]
    lo, hi = np.min(pts, axis=0), np.max(pts, axis=0)
    half, mid = float((hi - lo).max()) / 2.0, (lo + hi) / 2.0
    return mid[0] - half, mid[0] + half, mid[1] - half, mid[1] + half


def plot_field(
    model: Model,
    ref: ReferenceState,
    *,
    term: str = "total",
    robots: np.ndarray | None = None,
    extent: Sequence[float] | None = None,
    n: int = 25,
    style: Style = "quiver",
    ax: Axes | None = None,
    title: str | None = None,
) -> PlotResult:
    """Quiver (or streamlines) of ``term`` on an n × n grid, with the centre, the band, the
    attractive point, the obstacles and the robots.

    Returns
    -------
    PlotResult
        ``lines``: the band (and the streamlines' line collection for ``style="stream"``);
        ``markers``: the centre, the attractive point (if any) and the robots (if given);
        ``patches``: the quiver (or the streamlines' arrows) and the obstacles.
    """
    check_term(term)
    if n < 2:
        raise ValueError(f"grid n = {n}: must be >= 2")
    if style not in ("quiver", "stream"):
        raise ValueError(f"style {style!r}: allowed: quiver, stream")
    ext = default_extent(model, ref, robots) if extent is None else tuple(extent)
    gx, gy, pts = grid_points(ext, n)
    v = sample_field(model, ref, pts, term, robots)
    mag = np.hypot(v[:, 0], v[:, 1])
    fig, ax = new_axes(ax, size=(6.0, 5.5))
    res = PlotResult(fig, ax)
    u, w = v[:, 0].reshape(gx.shape), v[:, 1].reshape(gx.shape)
    m = mag.reshape(gx.shape)
    if style == "quiver":
        # Unit arrows; where |v| is below 1e-3 of the largest the arrow is left out (a
        # direction there would only show round-off of a field that has died out).
        safe = np.where(m > 1e-3 * max(float(m.max()), 1e-300), m, np.inf)
        step = min((ext[1] - ext[0]), (ext[3] - ext[2])) / (n - 1)
        q = ax.quiver(
            gx,
            gy,
            u / safe,
            w / safe,
            m,
            cmap="viridis",
            pivot="mid",
            angles="xy",
            scale_units="xy",
            scale=1.0 / (0.75 * step),
            width=0.004,
        )
        q.set_clim(0.0, max(float(m.max()), 1e-12))
        fig.colorbar(q, ax=ax, label="|v| (field units)", shrink=0.8)
        res.patches.append(q)
    else:
        s = ax.streamplot(gx, gy, u, w, color=m, cmap="viridis", density=1.2, linewidth=0.8)
        fig.colorbar(s.lines, ax=ax, label="|v| (field units)", shrink=0.8)
        res.lines.append(s.lines)
        res.patches.append(s.arrows)
    c = np.asarray(ref.center, dtype=np.float64)[:2]
    res.markers.append(ax.plot(*c, "k+", ms=10, mew=1.5, label="centre")[0])
    band = ring_radius(model.formation) or model.formation.d_c
    if model.dim == 3:
        b = projected_band(np.asarray(ref.center, float), ref.heading, model.formation, band,
                           projections(3)[0])  # fmt: skip
    else:
        b = band_outline(c, ref.heading, model.formation, band)
    res.lines.append(ax.plot(b[:, 0], b[:, 1], "k:", lw=1.0, label=f"band {band:.2f} ft")[0])
    if ref.attract is not None and np.all(np.isfinite(ref.attract)):
        a = np.asarray(ref.attract, dtype=np.float64)
        res.markers.append(ax.plot(*a[:2], "r*", ms=9, label="attractive point")[0])
    if robots is not None and len(robots):
        rb = np.asarray(robots, dtype=np.float64).reshape(-1, model.dim)
        res.markers.append(ax.plot(rb[:, 0], rb[:, 1], "o", color="C1", ms=4, label="robots")[0])
    for center, radius in zip(model.obstacle_centers, model.obstacle_radii, strict=True):
        res.patches.append(ax.add_patch(Circle(center[:2], radius, color="0.35", alpha=0.7)))
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (ft)")
    ax.set_ylabel("y (ft)")
    where = f", slice z = {float(ref.center[2]):g} ft" if model.dim == 3 else ""
    ax.set_title((title or f"term: {term}") + where, fontsize=10)
    ax.legend(loc="upper right", fontsize=7)
    return res


def plot_scenario_field(
    scenario,
    *,
    t: float = 0.0,
    term: str = "total",
    n: int = 25,
    style: Style = "quiver",
    extent: Sequence[float] | None = None,
    robots: bool = True,
    ax: Axes | None = None,
) -> PlotResult:
    """:func:`plot_field` for a scenario (anything :class:`swarmfield.Simulation` takes) at
    time ``t`` s, with its initial robots as the ones the probes avoid (``robots=False``
    omits them and the robot–robot term)."""
    from swarmfield.simulation import Simulation

    check_term(term)
    if not np.isfinite(t) or t < 0:
        raise ValueError(f"t = {t}: must be a finite time >= 0 s")
    sim = Simulation(scenario)
    ref = sim.model.reference.at(float(t))
    pos = sim.state.positions[sim.state.alive] if robots else None
    name = sim.scenario.name
    who = " (robots at t = 0)" if robots else ""
    return plot_field(
        sim.model,
        ref,
        term=term,
        robots=pos,
        extent=extent,
        n=n,
        style=style,
        ax=ax,
        title=f"{name}: {term} at t = {t:g} s{who}",
    )
