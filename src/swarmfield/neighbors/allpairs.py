"""All-pairs robot–robot avoidance, eq. (9)–(11) corrected: the plain numpy reference.

Every active robot is compared with every other one, a block of rows at a time, so memory is
O(block·N) (at most ``BLOCK_ELEMENTS`` pairs per block) and time O(N²). ``tol = 0`` is exact;
``tol > 0`` drops the pairs beyond :func:`~swarmfield.neighbors.kernel.cutoff_radius` with the
same test (ρ² ≤ r_c², ρ² summed coordinate by coordinate) as the cell list, so the two select
the same pairs and agree up to summation order.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from swarmfield.neighbors.kernel import (
    COINCIDENT_R2,
    SHAPES,
    BoolArray,
    FloatArray,
    active_ids,
    check_arrays,
    check_params,
    coefficient,
    coincident_directions,
    cutoff_radius,
    limiting_scalar,
    shape_scalar,
)

BLOCK_ROWS = 1024
BLOCK_ELEMENTS = 1 << 20  # pairs per block: bounds the temporaries to a few × 8 MiB


def avoidance(
    pos: ArrayLike,
    active: ArrayLike | BoolArray | None,
    *,
    alpha: float,
    omega: float,
    distance: float,
    shape: str = "unit",
    sign: float = 1.0,
    tol: float = 1e-9,
) -> tuple[FloatArray, FloatArray]:
    """Robot–robot avoidance summed over all other active robots.

    Parameters
    ----------
    pos : (N, d) array, ft, d = 2 or 3.
    active : (N,) bool; inactive robots neither feel nor exert forces.
    alpha, omega, distance : α_avoid (1/ft), ω_avoid (1/ft²), avoidance distance D (ft).
    shape : "unit" (g = 1) or "gradient" (g = 2ωρ e^(−ωρ²)).
    sign : +1.0 away from neighbours (corrected), −1.0 toward them (as printed).
    tol : cut-off tolerance; 0 is exact.

    Returns
    -------
    out : (N, d) field, Σ_j sign·S(ρ_ij)·g(ρ_ij)·e_ij; zero rows for inactive robots.
    nearest : (N,) distance (ft) to the nearest active neighbour within r_c (inf if none).
    """
    check_params(alpha, omega, distance, shape, sign, tol)
    p, a = check_arrays(pos, active)
    ids = active_ids(p, a)
    n, dim = p.shape
    out = np.zeros((n, dim))
    nearest = np.full(n, np.inf)
    m = ids.size
    if m < 2:
        return out, nearest
    rc = cutoff_radius(alpha, omega, distance, shape, tol)
    rc2 = rc * rc
    pa = p[ids]
    s0g0 = limiting_scalar(0.0, alpha, distance) * shape_scalar(0.0, omega, SHAPES[shape])
    rows = max(1, min(BLOCK_ROWS, BLOCK_ELEMENTS // m))
    for start in range(0, m, rows):
        stop = min(start + rows, m)
        b = stop - start
        diff = [pa[start:stop, k, None] - pa[None, :, k] for k in range(dim)]  # d × (b, m)
        r2 = diff[0] * diff[0]
        for k in range(1, dim):
            r2 += diff[k] * diff[k]
        valid = r2 <= rc2
        valid[np.arange(b), np.arange(start, stop)] = False  # no self-interaction
        coincident = valid & (r2 < COINCIDENT_R2)
        regular = valid & ~coincident
        coef = coefficient(np.where(regular, r2, 1.0), alpha, omega, distance, shape, sign)
        coef[~regular] = 0.0
        block = np.stack([np.sum(coef * diff[k], axis=1) for k in range(dim)], axis=1)
        if s0g0 != 0.0 and coincident.any():
            ii, jj = np.nonzero(coincident)
            e = coincident_directions(ids[start + ii], ids[jj], dim)
            for k in range(dim):
                block[:, k] += np.bincount(ii, weights=sign * s0g0 * e[:, k], minlength=b)
        out[ids[start:stop]] = block
        best = np.min(np.where(valid, r2, np.inf), axis=1)
        nearest[ids[start:stop]] = np.sqrt(best)
    return out, nearest
