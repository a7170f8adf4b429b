"""Bivariate (and d-variate) normal functions and their gradients, eq. (1), (2), (7), (8).

Rows are robots: positions have shape ``(N, d)`` in ft, with d = 2 (the paper) or 3 (the
trivariate extension of Sec. VI). ``widths`` holds one steepness per axis (α, β[, γ]) in 1/ft².

The gradient ``d`` of eq. (2) is +∇f: it points *toward* the centre (Fig. 1a).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: How the formation's direction vector ``d`` is formed from eq. (2); see :func:`direction`.
GradientMode = Literal["raw", "unit", "scaled", "radial"]

_TINY = 1e-300


def bivariate_normal(offsets: ArrayLike, widths: ArrayLike) -> FloatArray:
    """Eq. (1): f = exp(−Σ_k w_k·Δ_k²) for offsets Δ = p − p_c of shape (N, d); returns (N,)."""
    q = np.asarray(offsets, dtype=np.float64)
    w = np.asarray(widths, dtype=np.float64)
    return np.exp(-np.einsum("nk,k->n", q * q, w))


def bivariate_gradient(offsets: ArrayLike, widths: ArrayLike) -> FloatArray:
    """Eq. (2): d = ∇f = f·(−2 w_k Δ_k), shape (N, d); points toward the centre."""
    q = np.asarray(offsets, dtype=np.float64)
    w = np.asarray(widths, dtype=np.float64)
    return bivariate_normal(q, w)[:, None] * (-2.0 * w * q)


def symmetric_normal(offsets: ArrayLike, omega: float, *, literal: bool = False) -> FloatArray:
    """Eq. (7): f_N = exp(−ω |Δ|²), shape (N,).

    ``literal=True`` gives the printed exp(−ω Σ_k Δ_k) (squares missing; not a normal
    function). Its exponent is clipped at 700 so it stays finite.
    """
    q = np.asarray(offsets, dtype=np.float64)
    if literal:
        return np.exp(np.minimum(-omega * q.sum(axis=1), 700.0))
    return np.exp(-omega * np.einsum("nk,nk->n", q, q))


def symmetric_gradient(offsets: ArrayLike, omega: float, *, literal: bool = False) -> FloatArray:
    """Eq. (8)/(10)/(13): f_N·(−2ω Δ), shape (N, d); points toward the centre of f_N."""
    q = np.asarray(offsets, dtype=np.float64)
    return symmetric_normal(q, omega, literal=literal)[:, None] * (-2.0 * omega * q)


def unit(v: ArrayLike) -> FloatArray:
    """Rows of ``v`` scaled to unit length; zero rows stay zero (no division warnings)."""
    a = np.asarray(v, dtype=np.float64)
    n = np.sqrt(np.einsum("nk,nk->n", a, a))
    return a / np.maximum(n, _TINY)[:, None] * (n > 0)[:, None]


def direction(
    offsets: ArrayLike,
    widths: ArrayLike,
    mode: GradientMode = "unit",
    *,
    scale_length: float = 1.0,
) -> FloatArray:
    """The formation's direction field ``d`` (toward the centre), shape (N, d).

    Modes (see docs/paper-notes.md, erratum E1):

    ``"raw"``
        eq. (2) as printed, in feet. With Table I (α = β = 3.0910 /ft²) f ≈ e^(−309) on a
        10 ft ring: the field is numerically zero there.
    ``"unit"`` (default)
        the direction of eq. (2), |d| = 1; the limiting functions alone set the magnitude.
    ``"scaled"``
        eq. (2) evaluated in coordinates scaled by ``scale_length`` L (ft):
        d = ∇' f(Δ/L), dimensionless. Works near the ring, vanishes for robots far beyond it.
    ``"radial"``
        the unit vector along the ray to the centre, −Δ/|Δ|. Equal to ``"unit"`` when all
        widths are equal; for an ellipse it brings each robot to the band at its own bearing.

    At the centre itself (Δ = 0) every mode returns the zero vector.
    """
    q = np.asarray(offsets, dtype=np.float64)
    if mode == "raw":
        return bivariate_gradient(q, widths)
    if mode == "scaled":
        return bivariate_gradient(q / scale_length, widths)
    if mode == "unit":
        # The direction of -w*q; f > 0 only scales it, and dropping it avoids underflow.
        return unit(-np.asarray(widths, dtype=np.float64) * q)
    if mode == "radial":
        return unit(-q)
    raise ValueError(f"gradient mode {mode!r}; allowed: raw, unit, scaled, radial")


def perpendicular(
    d: ArrayLike, circulate: Literal["ccw", "cw"], *, literal: bool = False
) -> FloatArray:
    """The circulating field of eq. (6): ``d`` turned by 90° in the x–y plane, shape (N, d).

    ``d`` points toward the centre, so (d_y, −d_x) moves a robot counter-clockwise around it
    and (−d_y, d_x) clockwise. ``literal=True`` gives the printed (d_x, −d_y), which is
    perpendicular to d only where |d_x| = |d_y| (erratum E3); ``circulate`` then flips its sign.
    Any third (z) component is set to zero: circulation is about the vertical axis.
    """
    a = np.asarray(d, dtype=np.float64)
    out = np.zeros_like(a)
    s = 1.0 if circulate == "ccw" else -1.0
    if literal:
        out[:, 0] = s * a[:, 0]
        out[:, 1] = -s * a[:, 1]
    else:
        out[:, 0] = s * a[:, 1]
        out[:, 1] = -s * a[:, 0]
    return out
