"""Cell-list robot–robot avoidance, eq. (9)–(11) corrected: O(N) for bounded density.

Algorithm (compiled with numba, ``cache=True, parallel=True, fastmath=False``):

1. Bin the active robots into cubic cells of side h ≥ r_c over their bounding box
   (h = r_c·(1 + μ), μ = 16ε·(extent/r_c + 1), so that rounding of the cell coordinates can
   never put two robots within r_c more than one cell apart).
2. Number the cells. When the box holds at most 4N + 64 cells they are numbered densely,
   row-major, x fastest ("dense" layout). Otherwise (say one robot 10⁹ ft away) the cell
   coordinates are hashed into 2^k ≥ 2N buckets ("hashed" layout); a bucket shared by
   several cells only costs extra distance checks. Memory is O(N) either way.
3. Counting sort of the robots by bucket (stable: ascending robot id within a bucket).
4. Sum the terms of the pairs with ρ² ≤ r_c² (the same test, on the same ρ², as
   :mod:`.allpairs`, so both select exactly the same pairs):

   - dense: each pair once, over a half shell of neighbour cells, the term added to one robot
     and subtracted from the other (exactly antisymmetric). A cell's half shell reaches only
     into the next layer of cells, so the even layers run in parallel (``prange``), then the
     odd ones: no races, no atomics.
   - hashed: each robot, in parallel, sums over the buckets of its 3^d neighbour cells
     (duplicates removed); each pair is evaluated twice.

Determinism: the same input gives bitwise the same output whatever the number of threads or
their scheduling: every robot receives its terms in an order fixed by the input alone. The
guarantee is per algorithm: :mod:`.allpairs` sums in another order, so the two agree to
about 1e-12 relative, not bitwise.

Caveat (numba): the cache of the compiled kernels is keyed on this file. The scalar math is
compiled from :mod:`.kernel`; after editing kernel.py, delete ``__pycache__`` here.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike

from swarmfield.neighbors import kernel
from swarmfield.neighbors.kernel import (
    COINCIDENT_R2,
    MAX_COORD,
    POSITION_ERROR,
    SHAPES,
    BoolArray,
    FloatArray,
    check_arrays,
    check_params,
    cutoff_radius,
)

_jit = numba.njit(cache=True, fastmath=False)
_coefficient = _jit(kernel.coefficient_scalar)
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
def _cell(x, lo, h):
    """Cell coordinate of x along one axis (clamped to CMAX; monotone in x)."""
    q = (x - lo) / h
    return CMAX if q >= CMAX else np.int64(math.floor(q))


@_jit
def _build(p3, ids, dim, rc, hashed):
    """Bin robots (rows of p3, ids) into cells and counting-sort them by bucket.

    Returns the positions sp and ids sid in sorted order, the bucket starts (nb + 1,), the
    grid dims (3,), dense, the hash mask, and grid = (x0, y0, z0, h) to recompute cells.
    """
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
    extent = max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
    h = rc * (1.0 + 16.0 * _EPS * (extent / rc + 1.0))
    dims = np.ones(3, dtype=np.int64)
    for k in range(dim):
        dims[k] = _cell(hi[k], lo[k], h) + 1  # floor is monotone: the top cell holds hi
    dense = float(dims[0]) * float(dims[1]) * float(dims[2]) <= 4.0 * m + 64.0 and not hashed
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
        cx = _cell(p3[i, 0], lo[0], h)
        cy = _cell(p3[i, 1], lo[1], h)
        cz = _cell(p3[i, 2], lo[2], h) if dim == 3 else 0
        b = cx + dims[0] * (cy + dims[1] * cz) if dense else _hash(cx, cy, cz, mask)
        bucket[i] = b
        starts[b + 1] += 1
    for b in range(nb):
        starts[b + 1] += starts[b]
    fill = starts[:-1].copy()
    sp = np.empty((m, 3))
    sid = np.empty(m, dtype=np.int64)
    for i in range(m):  # stable: ascending id within a bucket
        t = fill[bucket[i]]
        fill[bucket[i]] += 1
        for k in range(3):
            sp[t, k] = p3[i, k]
        sid[t] = ids[i]
    return sp, sid, starts, dims, dense, mask, (lo[0], lo[1], lo[2], h)


@_jit
def _term(dx, dy, dz, r2, id_a, id_b, prm):
    """The term of eq. (11) on robot id_a from robot id_b at offset (dx, dy, dz), ρ² = r2."""
    dim, shape, alpha, omega, distance, sign, s0g0, _ = prm
    if r2 < COINCIDENT_R2:
        if s0g0 == 0.0:
            return 0.0, 0.0, 0.0
        ex, ey, ez = _coincident(id_a, id_b, dim)
        w = sign * s0g0
        return w * ex, w * ey, w * ez
    coef = _coefficient(r2, alpha, omega, distance, shape, sign)
    return coef * dx, coef * dy, coef * dz


@_jit
def _dense_layer(w, sp, sid, starts, dims, prm, acc, best):
    """All pairs of the dense layout whose first robot lies in layer w (row or plane)."""
    dim = prm[0]
    rc2 = prm[7]
    cand = np.empty(BUFFER, dtype=np.int64)
    cand_r2 = np.empty(BUFFER)
    r_lo = np.empty(12, dtype=np.int64)
    r_hi = np.empty(12, dtype=np.int64)
    zr = 1 if dim == 3 else 0
    nx = dims[0]
    ny = dims[1]
    per_layer = nx * ny if dim == 3 else nx
    for c in range(w * per_layer, (w + 1) * per_layer):
        a0 = starts[c]
        a1 = starts[c + 1]
        if a0 == a1:
            continue
        cx = c % nx
        cy = (c // nx) % ny
        cz = c // (nx * ny)
        nr = 1  # range 0: the rest of the own cell, set per robot
        if cx + 1 < nx:  # cell (cx+1, cy, cz)
            r_lo[nr] = starts[c + 1]
            r_hi[nr] = starts[c + 2]
            nr += 1
        for oz in range(0, zr + 1):  # rows (cy+1, cz) and, in 3D, (cy−1…cy+1, cz+1)
            for oy in range(1 if oz == 0 else -1, 2):
                yy = cy + oy
                zz = cz + oz
                if yy < 0 or yy >= ny or zz >= dims[2]:
                    continue
                row = nx * (yy + ny * zz)
                r_lo[nr] = starts[row + max(cx - 1, 0)]
                r_hi[nr] = starts[row + min(cx + 1, nx - 1) + 1]
                nr += 1
        for a in range(a0, a1):
            r_lo[0] = a + 1
            r_hi[0] = a1
            xi, yi, zi = sp[a, 0], sp[a, 1], sp[a, 2]
            ax = 0.0
            ay = 0.0
            az = 0.0
            ba = best[a]
            for r in range(nr):
                s0 = r_lo[r]
                while s0 < r_hi[r]:
                    s1 = min(r_hi[r], s0 + BUFFER)
                    cnt = 0
                    for s in range(s0, s1):  # branch-free screening
                        dx = xi - sp[s, 0]
                        dy = yi - sp[s, 1]
                        dz = zi - sp[s, 2]
                        r2 = dx * dx + dy * dy + dz * dz
                        cand[cnt] = s
                        cand_r2[cnt] = r2
                        cnt += r2 <= rc2
                    for q in range(cnt):
                        s = cand[q]
                        r2 = cand_r2[q]
                        tx, ty, tz = _term(
                            xi - sp[s, 0], yi - sp[s, 1], zi - sp[s, 2], r2, sid[a], sid[s], prm
                        )
                        ax += tx
                        ay += ty
                        az += tz
                        acc[s, 0] -= tx
                        acc[s, 1] -= ty
                        acc[s, 2] -= tz
                        ba = min(ba, r2)
                        best[s] = min(best[s], r2)
                    s0 = s1
            acc[a, 0] += ax
            acc[a, 1] += ay
            acc[a, 2] += az
            best[a] = ba


@_jit
def _hashed_chunk(chunk, sp, sid, starts, mask, grid, prm, acc, best):
    """Robots CHUNK·chunk … of the hashed layout, each summed over its 3^d neighbour cells."""
    rc2 = prm[7]
    zr = 1 if prm[0] == 3 else 0
    r_lo = np.empty(27, dtype=np.int64)
    r_hi = np.empty(27, dtype=np.int64)
    cand = np.empty(BUFFER, dtype=np.int64)
    cand_r2 = np.empty(BUFFER)
    x0, y0, z0, h = grid
    for t in range(chunk * CHUNK, min(sp.shape[0], (chunk + 1) * CHUNK)):
        cx = _cell(sp[t, 0], x0, h)  # the same operations as in _build
        cy = _cell(sp[t, 1], y0, h)
        cz = _cell(sp[t, 2], z0, h) if zr else 0
        nr = 0
        for oz in range(-zr, zr + 1):
            for oy in range(-1, 2):
                for ox in range(-1, 2):
                    b = _hash(cx + ox, cy + oy, cz + oz, mask)
                    dup = starts[b] == starts[b + 1]  # empty
                    for u in range(nr):  # non-empty buckets have distinct starts
                        dup |= r_lo[u] == starts[b]
                    if not dup:  # a bucket shared by two neighbour cells is visited once
                        r_lo[nr] = starts[b]
                        r_hi[nr] = starts[b + 1]
                        nr += 1
        xi, yi, zi = sp[t, 0], sp[t, 1], sp[t, 2]
        ax = 0.0
        ay = 0.0
        az = 0.0
        bt = math.inf
        for r in range(nr):
            s0 = r_lo[r]
            while s0 < r_hi[r]:
                s1 = min(r_hi[r], s0 + BUFFER)
                cnt = 0
                for s in range(s0, s1):  # branch-free screening
                    dx = xi - sp[s, 0]
                    dy = yi - sp[s, 1]
                    dz = zi - sp[s, 2]
                    r2 = dx * dx + dy * dy + dz * dz
                    cand[cnt] = s
                    cand_r2[cnt] = r2
                    cnt += (r2 <= rc2) & (s != t)
                for q in range(cnt):
                    s = cand[q]
                    r2 = cand_r2[q]
                    tx, ty, tz = _term(
                        xi - sp[s, 0], yi - sp[s, 1], zi - sp[s, 2], r2, sid[t], sid[s], prm
                    )
                    ax += tx
                    ay += ty
                    az += tz
                    bt = min(bt, r2)
                s0 = s1
        acc[t, 0] = ax
        acc[t, 1] = ay
        acc[t, 2] = az
        best[t] = bt


@numba.njit(cache=True, parallel=True, fastmath=False)
def _sweep_dense(sp, sid, starts, dims, prm, acc, best):
    """Dense layout: accumulate the terms into acc (m, 3), the least ρ² into best (m,).

    The half shell of a cell lies in its own layer (row cy in 2D, plane cz in 3D) and the next
    one, so the even layers run in parallel (each writes only to itself and the odd layer
    after it), then the odd layers: two parallel phases without races, and every robot
    receives its terms in an order fixed by the grid alone.
    """
    layers = dims[2] if prm[0] == 3 else dims[1]
    for phase in range(2):
        for task in numba.prange((layers - phase + 1) // 2):
            _dense_layer(np.int64(2 * task + phase), sp, sid, starts, dims, prm, acc, best)


@numba.njit(cache=True, parallel=True, fastmath=False)
def _sweep_hashed(sp, sid, starts, mask, grid, prm, acc, best):
    """Hashed layout: chunks of robots in parallel, each robot writing only its own row."""
    for task in numba.prange((sp.shape[0] + CHUNK - 1) // CHUNK):
        _hashed_chunk(np.int64(task), sp, sid, starts, mask, grid, prm, acc, best)


@_jit
def _gather(pos, active):
    """Active rows of pos as (m, 3) (z = 0 in 2D) and their ids; ok=False on a bad position."""
    n, dim = pos.shape
    m = 0
    for i in range(n):
        m += active[i]
    p3 = np.zeros((m, 3))
    ids = np.empty(m, dtype=np.int64)
    ok = True
    j = 0
    for i in range(n):
        if active[i]:
            ids[j] = i
            for k in range(dim):
                v = pos[i, k]
                ok &= abs(v) <= MAX_COORD  # False for NaN and ±inf
                p3[j, k] = v
            j += 1
    return p3, ids, ok


@_jit
def _scatter(acc, best, sid, out, nearest):
    """out[sid] = acc[:, :d], nearest[sid] = √best."""
    for t in range(sid.size):
        for k in range(out.shape[1]):
            out[sid[t], k] = acc[t, k]
        nearest[sid[t]] = math.sqrt(best[t])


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
    hashed: bool = False,
) -> tuple[FloatArray, FloatArray]:
    """Robot–robot avoidance with a cell list; same contract as
    :func:`swarmfield.neighbors.allpairs.avoidance`, except that ``tol`` must be > 0.

    ``hashed=True`` forces the hashed layout even where a dense grid fits (for tests).

    Returns the field (N, d) and each robot's nearest active neighbour distance within r_c
    (N,) ft, inf where there is none.
    """
    check_params(alpha, omega, distance, shape, sign, tol)
    if tol == 0.0:
        raise ValueError("celllist needs tol > 0 (a finite cut-off); use 'allpairs' for tol=0")
    p, a = check_arrays(pos, active)
    n, dim = p.shape
    out = np.zeros((n, dim))
    nearest = np.full(n, np.inf)
    p3, ids, ok = _gather(p, a)
    if not ok:
        raise ValueError(POSITION_ERROR)
    if ids.size < 2:
        return out, nearest
    rc = cutoff_radius(alpha, omega, distance, shape, tol)
    sp, sid, starts, dims, dense, mask, grid = _build(p3, ids, dim, rc, hashed)
    acc = np.zeros((ids.size, 3))
    best = np.full(ids.size, np.inf)
    code = SHAPES[shape]
    s0g0 = kernel.limiting_scalar(0.0, alpha, distance) * kernel.shape_scalar(0.0, omega, code)
    # prm: (dim, shape code, α, ω, D, sign, S(0)·g(0), r_c²), one tuple for all the kernels
    prm = (dim, code, float(alpha), float(omega), float(distance), float(sign), s0g0, rc * rc)
    if dense:
        _sweep_dense(sp, sid, starts, dims, prm, acc, best)
    else:
        _sweep_hashed(sp, sid, starts, mask, grid, prm, acc, best)
    _scatter(acc, best, sid, out, nearest)
    return out, nearest


def table_size(
    pos: ArrayLike, active: ArrayLike | None, rc: float, hashed: bool = False
) -> tuple[int, bool]:
    """Number of buckets the cell list would use for cell size rc, and whether the layout is
    dense (a diagnostic: the table never has more than 4N + 64 buckets)."""
    p, a = check_arrays(pos, active)
    p3, ids, ok = _gather(p, a)
    if not ok:
        raise ValueError(POSITION_ERROR)
    if ids.size == 0:
        return 0, True
    _, _, starts, _, dense, _, _ = _build(p3, ids, p.shape[1], float(rc), hashed)
    return int(starts.size - 1), bool(dense)
