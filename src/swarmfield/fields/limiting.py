"""Limiting functions, eq. (3), (4), (5), (9) and (12) of Barnes et al.

Each limiting function is a scalar function of a distance ``r`` (ft) that shapes where a vector
field acts. They are pure, vectorised over any array shape, and overflow-free for any finite
input (logistic functions are evaluated with :func:`scipy.special.expit`).

Notation: σ(z) = 1 / (1 + e^(−z)).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import expit

FloatArray = NDArray[np.float64]


def s_out(r: ArrayLike, alpha_out: float) -> FloatArray:
    """Eq. (3): S_out = 1 − σ(α_out·r), for fields moving away from the centre.

    Equal to 1/2 at the centre and decaying to 0 far away. As printed it has no d_c; the ring
    radius of eq. (6) is where it equals :func:`s_in` (≈ 10.45 ft for Table I).
    """
    return expit(-alpha_out * np.asarray(r, dtype=np.float64))


def n_perp(r: ArrayLike, alpha_perp: float, d_c: float, *, literal: bool = False) -> FloatArray:
    """Eq. (4): the band that holds the circulating field near r = d_c.

    Corrected (default): N⊥ = exp(−α⊥ (r − d_c)²), a Gaussian band equal to 1 at d_c that
    vanishes on both sides, as the text describes. ``literal=True`` gives the printed
    exp(−α⊥ (r − d_c)), which grows toward the centre (bounded by e^(α⊥ d_c) since r ≥ 0).
    """
    x = np.asarray(r, dtype=np.float64) - d_c
    if literal:
        return np.exp(np.minimum(-alpha_perp * x, 700.0))
    return np.exp(-alpha_perp * x * x)


def s_in(r: ArrayLike, alpha_in: float, d_c: float) -> FloatArray:
    """Eq. (5): S_in = σ(α_in (r − d_c)) − 1/2, for fields toward the centre.

    Zero at r = d_c, negative inside (so S_in·d pushes outward there), → 1/2 far away.
    """
    return expit(alpha_in * (np.asarray(r, dtype=np.float64) - d_c)) - 0.5


def s_avoid(r: ArrayLike, alpha_avoid: float, distance: float) -> FloatArray:
    """Eq. (9): S_avoid = 1 − σ(α_avoid (r − D)).

    ≈ 1 closer than the avoidance distance D, 1/2 at D, → 0 beyond. The paper prints d_c for
    D; we keep a separate avoidance distance (see docs/paper-notes.md).
    """
    return expit(-alpha_avoid * (np.asarray(r, dtype=np.float64) - distance))


def s_attract(r: ArrayLike, alpha_attract: float) -> FloatArray:
    """Eq. (12): S_attract = σ(α_attract·r) − 1/2: 0 at the attractive point, → 1/2 far away."""
    return expit(alpha_attract * np.asarray(r, dtype=np.float64)) - 0.5
