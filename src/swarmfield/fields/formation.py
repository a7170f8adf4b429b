"""The formation field: eq. (6), (15) and the formation part of (16).

    v = S_out(r)·(−d) + N⊥(r)·d⊥ + S_in(r)·d

``d`` is the direction toward the formation centre (eq. (2), in one of the modes of
:func:`swarmfield.fields.normal.direction`), ``r`` the robot's radius from the centre and d⊥ the
circulating field. The formation is evaluated in its own frame, turned by ``heading`` (rad) from
the world frame, so an ellipse (α ≠ β) turns with a path (Sec. III-D; the group's later papers).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from swarmfield.fields.limiting import n_perp, s_attract, s_in, s_out
from swarmfield.fields.normal import GradientMode, direction, perpendicular

FloatArray = NDArray[np.float64]

Circulate = Literal["ccw", "cw", "none"]
RadiusMode = Literal["elliptical", "euclidean"]


@dataclass(frozen=True, slots=True)
class FormationParams:
    """Parameters of the formation field (units: widths 1/ft², lengths ft, steepness 1/ft).

    Attributes
    ----------
    widths : α, β (and γ in 3D) of eq. (1).
    d_c : band radius of eq. (4)–(5); the semi-major axis of the band when α ≠ β.
    alpha_out, alpha_perp, alpha_in : steepness of S_out, N⊥, S_in (Table I α_A, α_B, α_C).
    circulate : "ccw", "cw" or "none" (no d⊥ term, as in eq. (16)).
    gradient : how d is formed from eq. (2) (see ``direction``).
    scale_length : L for ``gradient="scaled"``; ``None`` means d_c.
    radius : "elliptical" evaluates the limiting functions on ρ = sqrt(Σ w_k Δ_k² / min w), so
        the band follows an f-contour; "euclidean" uses |Δ|. The two agree when α = β.
    perp_literal : use the printed (d_x, −d_y) instead of d turned by 90°.
    n_perp_literal : use the printed exp(−α⊥(r − d_c)) instead of exp(−α⊥(r − d_c)²).
    limiting : ``False`` drops S_out and S_in and uses plain d (the paper's Fig. 6).
    inner : "s_in" (default) or "s_attract": the literal second term of eq. (16).
    alpha_attract : steepness used when ``inner="s_attract"``.
    """

    widths: tuple[float, ...]
    d_c: float
    alpha_out: float
    alpha_perp: float
    alpha_in: float
    circulate: Circulate = "ccw"
    gradient: GradientMode = "unit"
    scale_length: float | None = None
    radius: RadiusMode = "elliptical"
    perp_literal: bool = False
    n_perp_literal: bool = False
    limiting: bool = True
    inner: Literal["s_in", "s_attract"] = "s_in"
    alpha_attract: float = 20.0


def rotation(theta: float) -> FloatArray:
    """2×2 rotation matrix by ``theta`` rad (counter-clockwise)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def to_frame(offsets: ArrayLike, heading: float) -> FloatArray:
    """World offsets (N, d) expressed in a frame turned by ``heading`` about the z axis."""
    q = np.array(offsets, dtype=np.float64)
    if heading != 0.0:
        q[:, :2] = q[:, :2] @ rotation(heading)  # row-vector form of R(−θ)·q
    return q


def from_frame(vectors: ArrayLike, heading: float) -> FloatArray:
    """Inverse of :func:`to_frame` for vectors (N, d)."""
    v = np.array(vectors, dtype=np.float64)
    if heading != 0.0:
        v[:, :2] = v[:, :2] @ rotation(heading).T
    return v


def formation_radius(local: ArrayLike, params: FormationParams) -> FloatArray:
    """Radius (N,) of frame-local offsets (N, d) on which the limiting functions act (ft)."""
    q = np.asarray(local, dtype=np.float64)
    if params.radius == "euclidean":
        return np.sqrt(np.einsum("nk,nk->n", q, q))
    w = np.asarray(params.widths, dtype=np.float64)
    return np.sqrt(np.einsum("nk,k->n", q * q, w / w.min()))


def formation_terms(
    positions: ArrayLike,
    center: ArrayLike,
    params: FormationParams,
    *,
    heading: float = 0.0,
    attract_distance: ArrayLike | None = None,
) -> dict[str, FloatArray]:
    """Each term of the formation field separately, in world coordinates, each (N, d).

    Keys: ``"out"`` (S_out·(−d)), ``"perp"`` (N⊥·d⊥; zeros when circulate is "none") and
    ``"in"`` (S_in·d). With ``params.limiting`` false, ``"out"`` is zero and ``"in"`` is the
    plain d. ``attract_distance`` (N,) ft is needed only for ``inner="s_attract"``.
    """
    p = np.asarray(positions, dtype=np.float64)
    local = to_frame(p - np.asarray(center, dtype=np.float64), heading)
    r = formation_radius(local, params)
    scale = params.d_c if params.scale_length is None else params.scale_length
    d = direction(local, params.widths, params.gradient, scale_length=scale)

    if not params.limiting:
        out = np.zeros_like(d)
        inner = d
    else:
        out = -s_out(r, params.alpha_out)[:, None] * d
        if params.inner == "s_attract":
            if attract_distance is None:
                raise ValueError("inner='s_attract' needs the distance to the attractive point")
            lim = s_attract(attract_distance, params.alpha_attract)
        else:
            lim = s_in(r, params.alpha_in, params.d_c)
        inner = lim[:, None] * d
    if params.circulate == "none":
        perp = np.zeros_like(d)
    else:
        band = n_perp(r, params.alpha_perp, params.d_c, literal=params.n_perp_literal)
        perp = band[:, None] * perpendicular(d, params.circulate, literal=params.perp_literal)
    return {
        "out": from_frame(out, heading),
        "perp": from_frame(perp, heading),
        "in": from_frame(inner, heading),
    }


def formation_field(
    positions: ArrayLike,
    center: ArrayLike,
    params: FormationParams,
    *,
    heading: float = 0.0,
    attract_distance: ArrayLike | None = None,
) -> FloatArray:
    """Eq. (6): the sum of :func:`formation_terms`, shape (N, d)."""
    t = formation_terms(
        positions, center, params, heading=heading, attract_distance=attract_distance
    )
    return t["out"] + t["perp"] + t["in"]


def ring_radius(params: FormationParams) -> float:
    """The radius r* (ft) where S_in(r) = S_out(r): where the radial field vanishes.

    For Table I (α_out = 0.2, α_in = 1, d_c = 10) r* ≈ 10.45 ft. With ``limiting`` off (or the
    literal eq. (16) inner term) there is no band and the result is 0.
    """
    if not params.limiting or params.inner != "s_in":
        return 0.0

    def g(r: float) -> float:
        return float(s_in(r, params.alpha_in, params.d_c) - s_out(r, params.alpha_out))

    hi = max(params.d_c, 1.0)
    while g(hi) <= 0.0:
        hi *= 2.0
    return float(brentq(g, 0.0, hi, xtol=1e-12))
