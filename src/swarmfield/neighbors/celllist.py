"""Cell-list robot–robot avoidance, eq. (9)–(11) corrected: O(N) for bounded density.

Algorithm (compiled with numba, ``cache=True``):

1. Bin the active robots into cubic cells of side h ≥ r_c over their bounding box
   (h = r_c·(1 + μ) with μ ≈ 16·ε·extent/r_c, so that floating-point rounding of the cell
   coordinates can never separate two robots within r_c by more than one cell).
2. Number the cells. When the box holds at most 4N + 64 cells they are numbered densely,
   row-major, x fastest; otherwise (a robot 10⁹ ft away, say) the cell coordinates are hashed
   into a table of 2^k ≥ 2N buckets. A bucket shared by several cells only costs extra
   distance checks. Memory is O(N) either way.
3. Counting sort of the robots by bucket (stable: ascending robot id within a bucket).
4. For every robot, in parallel (``prange``; each robot's sum by one thread): visit the
   buckets of the 3^d neighbouring cells in a fixed order (duplicates removed), keep the
   candidates with ρ² ≤ r_c² and add their terms.

Determinism: the same input gives bitwise the same output whatever the number of threads or
their scheduling, because each sum runs serially in an order fixed by the input. The
guarantee is per algorithm: the all-pairs reference sums in another order, so the two agree
to about 1e-12 relative, not bitwise. Both select exactly the same pairs (same ρ² test).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike

from swarmfield.neighbors import kernel
from swarmfield.neighbors.kernel import (
    COINCIDENT_R2,
    SHAPES,
    BoolArray,
    FloatArray,
    check_inputs,
    cutoff_radius,
)

_jit = numba.njit(cache=True, fastmath=False)
_limiting = _jit(kernel.limiting_scalar)
_shape = _jit(kernel.shape_scalar)
_coincident = _jit(kernel.coincident_scalar)

CMAX = 1 << 40  # cell coordinates are clamped here (clamping keeps neighbours neighbours)
CHUNK = 256  # robots per parallel work item
BUFFER = 128  # candidates screened per batch
_EPS = float(np.finfo(np.float64).eps)


@_jit
def _hash(cx: int, cy: int, cz: int, mask: int) -> int:
    h = cx * 2654435761 ^ cy * 2246822519 ^ cz * 3266489917
    h ^= h >> 29
    h *= 374761393
    h ^= h >> 32
    return h & mask


@_jit
def _bucket(cx, cy, cz, dims, dense, mask):
    """Bucket of cell (cx, cy, cz), or −1 for a cell outside a dense grid."""
    if dense:
        if cx < 0 or cy < 0 or cz < 0 or cx >= dims[0] or cy >= dims[1] or cz >= dims[2]:
            return -1
        return cx + dims[0] * (cy + dims[1] * cz)
    return _hash(cx, cy, cz, mask)


@_jit
def _build(p3, dim, rc):
    """Bin robots (rows of p3) into cells; return the cell table sorted by bucket."""
    m = p3.shape[0]
    lo = np.empty(3)
    hi = np.empty(3)
    for k in range(3):
        lo[k] = p3[0, k]
        hi[k] = p3[0, k]
    for i in range(1, m):
        for k in range(3):
            lo[k] = min(lo[k], p3[i, k])
            hi[k] = max(hi[k], p3[i, k])
    extent = 0.0
    for k in range(3):
        extent = max(extent, hi[k] - lo[k])
    h = rc * (1.0 + 16.0 * _EPS * (extent / rc + 1.0))
    cells = np.zeros((m, 3), dtype=np.int64)
    dims = np.ones(3, dtype=np.int64)
    for i in range(m):
        for k in range(dim):
            q = (p3[i, k] - lo[k]) / h
            c = CMAX if q >= CMAX else np.int64(math.floor(q))
            cells[i, k] = c
            if c + 1 > dims[k]:
                dims[k] = c + 1
    ncell = float(dims[0]) * float(dims[1]) * float(dims[2])
    dense = ncell <= 4.0 * m + 64.0
    if dense:
        nb = dims[0] * dims[1] * dims[2]
        mask = 0
    else:
        nb = 1
        while nb < 2 * m:
            nb *= 2
        mask = nb - 1
    bucket = np.empty(m, dtype=np.int64)
    starts = np.zeros(nb + 1, dtype=np.int64)
    for i in range(m):
        b = _bucket(cells[i, 0], cells[i, 1], cells[i, 2], dims, dense, mask)
        bucket[i] = b
        starts[b + 1] += 1
    for b in range(nb):
        starts[b + 1] += starts[b]
    fill = starts[:-1].copy()
    order = np.empty(m, dtype=np.int64)
    for i in range(m):  # stable: ascending index within a bucket
        order[fill[bucket[i]]] = i
        fill[bucket[i]] += 1
    return order, cells, starts, dims, dense, mask


@numba.njit(cache=True, parallel=True, fastmath=False)
def _evaluate(p3, ids, dim, alpha, omega, distance, shape_code, sign, rc, out, nearest):
    """Fill out[ids] and nearest[ids] for the active robots p3 (m, 3), ids (m,)."""
    m = p3.shape[0]
    order, cells, starts, dims, dense, mask = _build(p3, dim, rc)
    sp = np.empty((m, 3))
    sid = np.empty(m, dtype=np.int64)
    for t in range(m):
        for k in range(3):
            sp[t, k] = p3[order[t], k]
        sid[t] = ids[order[t]]
    rc2 = rc * rc
    s0g0 = _limiting(0.0, alpha, distance) * _shape(0.0, omega, shape_code)
    zr = 1 if dim == 3 else 0
    nchunk = (m + CHUNK - 1) // CHUNK
    for chunk in numba.prange(nchunk):
        r_lo = np.empty(27, dtype=np.int64)
        r_hi = np.empty(27, dtype=np.int64)
        seen = np.empty(27, dtype=np.int64)
        cand = np.empty(BUFFER, dtype=np.int64)
        cand_r2 = np.empty(BUFFER)
        for t in range(chunk * CHUNK, min(m, (chunk + 1) * CHUNK)):
            i = order[t]
            cx, cy, cz = cells[i, 0], cells[i, 1], cells[i, 2]
            nr = 0
            for oz in range(-zr, zr + 1):
                for oy in range(-1, 2):
                    if dense:  # cells cx−1 … cx+1 are consecutive buckets
                        b0 = _bucket(max(cx - 1, 0), cy + oy, cz + oz, dims, dense, mask)
                        if b0 < 0:
                            continue
                        b1 = _bucket(min(cx + 1, dims[0] - 1), cy + oy, cz + oz, dims, dense, mask)
                        r_lo[nr] = starts[b0]
                        r_hi[nr] = starts[b1 + 1]
                        nr += 1
                    else:
                        for ox in range(-1, 2):
                            b = _bucket(cx + ox, cy + oy, cz + oz, dims, dense, mask)
                            dup = False
                            for u in range(nr):
                                if seen[u] == b:
                                    dup = True
                                    break
                            if not dup:
                                seen[nr] = b
                                r_lo[nr] = starts[b]
                                r_hi[nr] = starts[b + 1]
                                nr += 1
            xi, yi, zi = sp[t, 0], sp[t, 1], sp[t, 2]
            me = sid[t]
            ax = 0.0
            ay = 0.0
            az = 0.0
            best = math.inf
            for r in range(nr):
                s0 = r_lo[r]
                while s0 < r_hi[r]:
                    s1 = min(r_hi[r], s0 + BUFFER)
                    # Pass 1, branch-free: compact the candidates within r_c (not self).
                    cnt = 0
                    for s in range(s0, s1):
                        dx = xi - sp[s, 0]
                        dy = yi - sp[s, 1]
                        dz = zi - sp[s, 2]
                        r2 = dx * dx + dy * dy + dz * dz
                        cand[cnt] = s
                        cand_r2[cnt] = r2
                        cnt += (r2 <= rc2) & (s != t)
                    # Pass 2: the terms, in ascending candidate order.
                    for q in range(cnt):
                        s = cand[q]
                        r2 = cand_r2[q]
                        best = min(best, r2)
                        if r2 < COINCIDENT_R2:
                            if s0g0 != 0.0:
                                ex, ey, ez = _coincident(me, sid[s], dim)
                                w = sign * s0g0
                                ax += w * ex
                                ay += w * ey
                                az += w * ez
                            continue
                        rho = math.sqrt(r2)
                        mag = _limiting(rho, alpha, distance) * _shape(rho, omega, shape_code)
                        coef = sign * mag / rho
                        ax += coef * (xi - sp[s, 0])
                        ay += coef * (yi - sp[s, 1])
                        az += coef * (zi - sp[s, 2])
                    s0 = s1
            out[me, 0] = ax
            out[me, 1] = ay
            if dim == 3:
                out[me, 2] = az
            nearest[me] = math.sqrt(best)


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
    """Robot–robot avoidance with a cell list; same contract as
    :func:`swarmfield.neighbors.allpairs.avoidance`, except that ``tol`` must be > 0.

    Returns the field (N, d) and each robot's nearest active neighbour distance within r_c
    (N,) ft, inf where there is none.
    """
    p, ids = check_inputs(
        pos, active, alpha=alpha, omega=omega, distance=distance, shape=shape, sign=sign, tol=tol
    )
    if tol == 0.0:
        raise ValueError("celllist needs tol > 0 (a finite cut-off); use 'allpairs' for tol=0")
    n, dim = p.shape
    out = np.zeros((n, dim))
    nearest = np.full(n, np.inf)
    if ids.size < 2:
        return out, nearest
    rc = cutoff_radius(alpha, omega, distance, shape, tol)
    p3 = np.zeros((ids.size, 3))
    p3[:, :dim] = p[ids]
    _evaluate(p3, ids, dim, alpha, omega, distance, SHAPES[shape], float(sign), rc, out, nearest)
    return out, nearest


def table_size(pos: ArrayLike, active: ArrayLike | None, rc: float) -> tuple[int, bool]:
    """Number of buckets the cell list would use, and whether the grid is dense (diagnostic)."""
    p, ids = check_inputs(
        pos, active, alpha=1.0, omega=1.0, distance=1.0, shape="unit", sign=1.0, tol=0.0
    )
    if ids.size == 0:
        return 0, True
    p3 = np.zeros((ids.size, 3))
    p3[:, : p.shape[1]] = p[ids]
    _, _, starts, _, dense, _ = _build(p3, p.shape[1], float(rc))
    return int(starts.size - 1), bool(dense)
