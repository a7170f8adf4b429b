"""Avoidance of obstacles and of the other robots, eq. (7), (9)–(11).

    v = Σ_o S_avoid(ρ_o) · d_avoid,o

Corrected form (default): the vector points *away* from the obstacle or neighbour, and S_avoid
is evaluated on the distance beyond the avoidance distance D (ft), a parameter separate from the
ring radius d_c. ``shape="unit"`` uses a unit vector away (magnitude set by S_avoid alone, ≈ 1
at contact); ``shape="gradient"`` uses eq. (10)'s magnitude 2ωρ·e^(−ωρ²). Literal form
(``away=False, normal_literal=True``): the printed eq. (10), f_N(−2ωΔ) with f_N of eq. (7)
without squares, which points toward the obstacle.

Obstacles are discs (spheres in 3D) with a radius; for them ρ is the clearance to the surface,
|p − c| − R. Robot–robot sums go through :mod:`swarmfield.neighbors` (all pairs or a cell list).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarmfield import neighbors
from swarmfield.fields.limiting import s_avoid
from swarmfield.fields.normal import symmetric_gradient, unit

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class AvoidanceParams:
    """Parameters of eq. (9)–(11). Lengths in ft, α in 1/ft, ω in 1/ft².

    ``distance`` is the robot–robot avoidance distance D; ``obstacle_distance`` the clearance
    at which obstacles start to repel. ``tol`` is the neighbour cut-off tolerance (see
    :func:`swarmfield.neighbors.cutoff_radius`); ``algorithm`` picks the neighbour structure.
    """

    alpha: float = 8.0
    omega: float = 0.005
    distance: float = 6.0
    obstacle_distance: float = 2.0
    shape: Literal["unit", "gradient"] = "unit"
    away: bool = True
    normal_literal: bool = False
    tol: float = 1e-9
    algorithm: Literal["auto", "allpairs", "celllist"] = "auto"


def _vector(offsets: FloatArray, rho: FloatArray, params: AvoidanceParams) -> FloatArray:
    """Direction-and-magnitude part of eq. (10) for offsets Δ = p − p_o, (N, d)."""
    if params.normal_literal:
        # The printed eq. (10): gradient of eq. (7) without squares; points toward p_o.
        v = symmetric_gradient(offsets, params.omega, literal=True)
        return v if not params.away else -v
    if params.shape == "unit":
        v = unit(offsets)
    else:
        v = offsets * (2.0 * params.omega * np.exp(-params.omega * rho * rho))[:, None]
    return v if params.away else -v


def obstacle_avoidance(
    positions: ArrayLike,
    centers: ArrayLike,
    radii: ArrayLike,
    params: AvoidanceParams,
) -> tuple[FloatArray, FloatArray]:
    """Sum of eq. (11) over obstacles. Returns the field (N, d) and each robot's least
    clearance to an obstacle surface (N,) in ft (inf when there are no obstacles)."""
    p = np.asarray(positions, dtype=np.float64)
    c = np.asarray(centers, dtype=np.float64).reshape(-1, p.shape[1])
    r = np.asarray(radii, dtype=np.float64).reshape(-1)
    out = np.zeros_like(p)
    clearance = np.full(p.shape[0], np.inf)
    for k in range(c.shape[0]):  # loop over the few obstacles, vectorised over robots
        q = p - c[k]
        dist = np.sqrt(np.einsum("nk,nk->n", q, q))
        gap = dist - r[k]
        np.minimum(clearance, gap, out=clearance)
        out += s_avoid(gap, params.alpha, params.obstacle_distance)[:, None] * _vector(
            q, dist, params
        )
    return out, clearance


def _literal_pairs(
    positions: FloatArray, active: BoolArray, params: AvoidanceParams
) -> tuple[FloatArray, FloatArray]:
    """All-pairs robot avoidance with the printed eq. (7)/(10) (not radial: no neighbour list)."""
    n, dim = positions.shape
    out = np.zeros((n, dim))
    nearest = np.full(n, np.inf)
    idx = np.flatnonzero(active)
    pa = positions[idx]
    block = 512
    for start in range(0, idx.size, block):
        rows = pa[start : start + block]
        q = rows[:, None, :] - pa[None, :, :]  # (b, m, d)
        rho = np.sqrt(np.einsum("bmk,bmk->bm", q, q))
        self_mask = np.zeros_like(rho, dtype=bool)
        self_mask[np.arange(rows.shape[0]), np.arange(start, start + rows.shape[0])] = True
        f = np.exp(np.minimum(-params.omega * q.sum(axis=2), 700.0))
        vec = f[:, :, None] * (-2.0 * params.omega * q)
        if params.away:
            vec = -vec
        w = s_avoid(rho, params.alpha, params.distance)
        w[self_mask] = 0.0
        # A pair far apart has S_avoid = 0 while the printed f_N may overflow: 0·inf is no force.
        vec = np.where((w > 0.0)[:, :, None], vec, 0.0)
        out[idx[start : start + rows.shape[0]]] = np.einsum("bm,bmk->bk", w, vec)
        rho[self_mask] = np.inf
        nearest[idx[start : start + rows.shape[0]]] = rho.min(axis=1) if rho.shape[1] else np.inf
    return out, nearest


def robot_avoidance(
    positions: ArrayLike,
    active: ArrayLike,
    params: AvoidanceParams,
    *,
    distance: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Eq. (11) summed over the other active robots. Returns the field (N, d) and each robot's
    distance to its nearest active neighbour (N,) ft (inf beyond the cut-off or when alone).

    ``distance`` overrides ``params.distance`` (used for ``avoidance.distance = "auto"``).
    """
    p = np.ascontiguousarray(positions, dtype=np.float64)
    a = np.ascontiguousarray(active, dtype=np.bool_)
    dist = params.distance if distance is None else distance
    if params.normal_literal:
        return _literal_pairs(p, a, replace(params, distance=dist))
    algorithm = params.algorithm
    if algorithm == "auto":
        algorithm = "allpairs" if p.shape[0] <= 256 else "celllist"
    return neighbors.avoidance(
        p,
        a,
        alpha=params.alpha,
        omega=params.omega,
        distance=dist,
        shape=params.shape,
        sign=1.0 if params.away else -1.0,
        tol=params.tol,
        algorithm=algorithm,
    )
