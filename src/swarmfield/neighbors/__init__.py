"""Robot–robot avoidance sums, eq. (9)–(11) of Barnes et al. (corrected), and their cut-off.

    out_i = Σ_{active j ≠ i} sign · S(ρ_ij) · g(ρ_ij) · e_ij

with S of eq. (9) on the avoidance distance D, g = 1 ("unit") or 2ωρ e^(−ωρ²) ("gradient"),
and e_ij the unit vector from j to i. Each function also returns the distance to the nearest
active neighbour within the cut-off radius. See :mod:`.kernel` for the formulas and the
coincident-robot rule, :func:`cutoff_radius` for the error bound.

Algorithms (same signature, selected by name):

- ``"allpairs"``: numpy reference, O(N²) time, O(block·N) memory; the only one with tol = 0.
- ``"celllist"``: numba cell list, O(N) for bounded density; the default.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable

from numpy.typing import ArrayLike

from swarmfield.neighbors import allpairs, celllist
from swarmfield.neighbors.kernel import (
    FloatArray,
    coincident_directions,
    cutoff_radius,
    limiting,
    shape_factor,
    truncation_bound,
)

Algorithm = Callable[..., tuple[FloatArray, FloatArray]]

ALGORITHMS: dict[str, Algorithm] = {
    "allpairs": allpairs.avoidance,
    "celllist": celllist.avoidance,
}


def get(name: str) -> Algorithm:
    """The avoidance function registered as ``name`` ("allpairs" or "celllist")."""
    try:
        return ALGORITHMS[name]
    except KeyError:
        close = difflib.get_close_matches(name, list(ALGORITHMS), n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        known = sorted(ALGORITHMS)
        raise ValueError(f"unknown algorithm {name!r} (known: {known}){hint}") from None


def avoidance(
    pos: ArrayLike,
    active: ArrayLike | None,
    *,
    alpha: float,
    omega: float,
    distance: float,
    shape: str = "unit",
    sign: float = 1.0,
    tol: float = 1e-9,
    algorithm: str = "celllist",
) -> tuple[FloatArray, FloatArray]:
    """Robot–robot avoidance field (N, d) and nearest-neighbour distances (N,), ft.

    Dispatches to ``ALGORITHMS[algorithm]``; see :func:`.allpairs.avoidance` for the
    parameters. ``tol = 0`` (exact) needs ``algorithm="allpairs"``.
    """
    return get(algorithm)(
        pos, active, alpha=alpha, omega=omega, distance=distance, shape=shape, sign=sign, tol=tol
    )


__all__ = [
    "ALGORITHMS",
    "avoidance",
    "coincident_directions",
    "cutoff_radius",
    "get",
    "limiting",
    "shape_factor",
    "truncation_bound",
]
