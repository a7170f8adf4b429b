"""The attractive point ahead of the swarm, eq. (12)–(14).

    v = S_attract(ρ) · d_attract,    ρ = |p − p_attract|

``shape="unit"`` (default) uses the unit vector toward the point, so S_attract alone sets the
magnitude (≤ 1/2); ``shape="gradient"`` uses eq. (13), f_N·(−2ωΔ), whose magnitude is at most
√(2ω/e) and vanishes a few 1/√ω away (≈ e^(−20) at 20 ft for ω = 0.05: see docs/paper-notes.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarmfield.fields.limiting import s_attract
from swarmfield.fields.normal import symmetric_gradient, unit

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class AttractionParams:
    """α_attract (1/ft), ω_attract (1/ft²), the vector shape, eq. (7) form and a weight."""

    alpha: float = 20.0
    omega: float = 0.05
    shape: Literal["unit", "gradient"] = "unit"
    normal_literal: bool = False
    gain: float = 1.0


def attraction_distance(positions: ArrayLike, point: ArrayLike) -> FloatArray:
    """Distance (N,) in ft from each robot to the attractive point."""
    q = np.asarray(positions, dtype=np.float64) - np.asarray(point, dtype=np.float64)
    return np.sqrt(np.einsum("nk,nk->n", q, q))


def attraction_field(
    positions: ArrayLike, point: ArrayLike, params: AttractionParams
) -> FloatArray:
    """Eq. (14): S_attract·d_attract toward ``point`` (d,), shape (N, d)."""
    q = np.asarray(positions, dtype=np.float64) - np.asarray(point, dtype=np.float64)
    rho = np.sqrt(np.einsum("nk,nk->n", q, q))
    if params.shape == "unit":
        vec = unit(-q)
    else:
        vec = symmetric_gradient(q, params.omega, literal=params.normal_literal)
    return (params.gain * s_attract(rho, params.alpha))[:, None] * vec
