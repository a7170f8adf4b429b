"""Limiting functions, eq. (3), (4), (5), (9) and (12) of Barnes et al.

Each limiting function is a scalar function of a distance ``r`` (ft) that shapes where a vector
field acts. The ``*_eqN`` functions are the equations, one robot at a time, compiled into every
driver (the fused step, the array functions below, the plots). The array functions
(:func:`s_out`, :func:`n_perp`, …) apply them to arrays of any shape.

Notation: σ(z) = 1 / (1 + e^(−z)), evaluated without overflow for any finite z.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarmfield import _math as fm
from swarmfield._jit import driver, scalar

FloatArray = NDArray[np.float64]

#: The printed exponents of eq. (4) and (7) are clipped here so they stay finite.
EXP_CLIP = 700.0


@scalar
def sigmoid_ratio(z):
    """σ(z) as a ratio (numerator, denominator), without overflow: e = e^(−|z|) ≤ 1, and
    σ(z) = 1/(1 + e) for z ≥ 0, e/(1 + e) for z < 0 (so a caller can fold a division in)."""
    e = fm.exp(-abs(z))
    return (1.0 if z >= 0.0 else e), 1.0 + e


@scalar
def sigmoid(z):
    """σ(z) = 1 / (1 + e^(−z)) ∈ [0, 1], without overflow."""
    num, den = sigmoid_ratio(z)
    return num / den


@scalar
def s_out_eq3(r, alpha_out):
    """Eq. (3): S_out = 1 − σ(α_out·r) = σ(−α_out·r), for fields moving away from the centre.

    1/2 at the centre, decaying to 0 far away. As printed it has no d_c; the ring radius of
    eq. (6) is where it equals S_in (≈ 10.45 ft for Table I).
    """
    return sigmoid(-alpha_out * r)


@scalar
def n_perp_eq4(r, alpha_perp, d_c, literal):
    """Eq. (4): the band that holds the circulating field near r = d_c.

    Corrected (``literal`` 0): N⊥ = exp(−α⊥ (r − d_c)²), 1 at d_c and vanishing on both sides
    as the text describes. Printed (``literal`` 1): exp(−α⊥ (r − d_c)), which grows toward the
    centre (its exponent clipped at :data:`EXP_CLIP`). One exponential, of the selected
    exponent (no branch: the fused step evaluates it in vectorised loops).
    """
    x = r - d_c
    printed = min(-alpha_perp * x, EXP_CLIP)
    return fm.exp(fm.select(literal, printed, -alpha_perp * x * x))


@scalar
def s_in_eq5(r, alpha_in, d_c):
    """Eq. (5): S_in = σ(α_in (r − d_c)) − 1/2, for fields toward the centre.

    Zero at r = d_c, negative inside (so S_in·d pushes outward there), → 1/2 far away.
    """
    return sigmoid(alpha_in * (r - d_c)) - 0.5


@scalar
def s_avoid_ratio_eq9(rho, alpha_avoid, distance):
    """Eq. (9) as the ratio (numerator, denominator) of :func:`sigmoid_ratio`."""
    return sigmoid_ratio(-alpha_avoid * (rho - distance))


@scalar
def s_avoid_eq9(rho, alpha_avoid, distance):
    """Eq. (9): S_avoid = 1 − σ(α_avoid (ρ − D)) = σ(−α_avoid (ρ − D)).

    ≈ 1 closer than the avoidance distance D, 1/2 at D, → 0 beyond. The paper prints d_c for
    D; we keep a separate avoidance distance (docs/paper-notes.md, E5).
    """
    num, den = s_avoid_ratio_eq9(rho, alpha_avoid, distance)
    return num / den


@scalar
def s_attract_eq12(rho, alpha_attract):
    """Eq. (12): S_attract = σ(α_attract·ρ) − 1/2: 0 at the attractive point, → 1/2 far away."""
    return sigmoid(alpha_attract * rho) - 0.5


# -- array drivers -------------------------------------------------------------------------------

_S_OUT, _N_PERP, _S_IN, _S_AVOID, _S_ATTRACT = 3, 4, 5, 9, 12


@driver
def _limit_rows(eq, r, a, b, literal, out):
    """out[i] = the limiting function of eq. ``eq`` at r[i] (parameters a, b, literal)."""
    for i in range(r.size):
        if eq == _S_OUT:
            out[i] = s_out_eq3(r[i], a)
        elif eq == _N_PERP:
            out[i] = n_perp_eq4(r[i], a, b, literal)
        elif eq == _S_IN:
            out[i] = s_in_eq5(r[i], a, b)
        elif eq == _S_AVOID:
            out[i] = s_avoid_eq9(r[i], a, b)
        else:
            out[i] = s_attract_eq12(r[i], a)


def _limit(eq: int, r: ArrayLike, a: float, b: float = 0.0, literal: bool = False) -> FloatArray:
    """Eq. ``eq`` over an array of any shape (a 0-d input gives a numpy scalar)."""
    arr = np.asarray(r, dtype=np.float64)
    flat = np.ascontiguousarray(arr).reshape(-1)
    out = np.empty(flat.size)
    _limit_rows(eq, flat, float(a), float(b), bool(literal), out)
    return out.reshape(arr.shape) if arr.ndim else out[0]


def s_out(r: ArrayLike, alpha_out: float) -> FloatArray:
    """Eq. (3) on an array of radii (ft); see :func:`s_out_eq3`."""
    return _limit(_S_OUT, r, alpha_out)


def n_perp(r: ArrayLike, alpha_perp: float, d_c: float, *, literal: bool = False) -> FloatArray:
    """Eq. (4) on an array of radii (ft); ``literal``: the printed form (:func:`n_perp_eq4`)."""
    return _limit(_N_PERP, r, alpha_perp, d_c, literal)


def s_in(r: ArrayLike, alpha_in: float, d_c: float) -> FloatArray:
    """Eq. (5) on an array of radii (ft); see :func:`s_in_eq5`."""
    return _limit(_S_IN, r, alpha_in, d_c)


def s_avoid(r: ArrayLike, alpha_avoid: float, distance: float) -> FloatArray:
    """Eq. (9) on an array of distances (ft); see :func:`s_avoid_eq9`."""
    return _limit(_S_AVOID, r, alpha_avoid, distance)


def s_attract(r: ArrayLike, alpha_attract: float) -> FloatArray:
    """Eq. (12) on an array of distances (ft); see :func:`s_attract_eq12`."""
    return _limit(_S_ATTRACT, r, alpha_attract)
