"""The cell list of the fused step: robot–robot avoidance, eq. (9)–(11) corrected, in O(N).

The same pairs as :mod:`swarmfield.neighbors` (ρ² ≤ r_c², ρ² = Δx² + Δy², r_c from
:func:`swarmfield.neighbors.cutoff_radius`) and the same scalar math (compiled from
:mod:`swarmfield.neighbors.kernel`), rebuilt for the fused step: 2D only, workspace allocated
once per :func:`swarmfield.compiled.advance` call and reused by every step.

1. :func:`build`: bin the active robots into square cells of side h ≥ r_c over their bounding
   box, numbered densely (row-major, x fastest) when the box holds at most 4m + 64 cells, else
   hashed into 2^k ≥ 2m buckets; a stable counting sort (ascending row within a bucket).
2. :func:`dense_row`: each pair once over the half shell (rest of the own cell, the cell to
   the right, three cells of the row above); the term is added to one robot and subtracted from
   the other. Row w writes only rows w and w + 1, so the even rows may run on threads, then
   the odd rows (:func:`dense_rows`). :func:`hashed_chunk`: each robot sums its own 3 × 3
   buckets (each pair twice), any robots on any thread.

Every robot receives its terms in an order fixed by the positions alone, so the result is
bitwise the same for any thread count or split of the work. Memory: O(m) (no N × N array).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from swarmfield.neighbors import kernel

_jit = numba.njit(fastmath=False, cache=False)  # compiled into the cached entry points
coefficient = _jit(kernel.coefficient_scalar)
coincident = _jit(kernel.coincident_scalar)

COINCIDENT_R2 = kernel.COINCIDENT_R2
MAX_COORD = kernel.MAX_COORD
CMAX = 1 << 40  # cell coordinates are clamped here (clamping keeps neighbours neighbours)
CHUNK = 256  # robots per parallel work item (hashed layout)
BUFFER = 128  # candidates screened per batch
_EPS = float(np.finfo(np.float64).eps)

# Indices into the avoidance parameter vector ``A`` (see swarmfield.compiled.plan).
A_ON, A_ALPHA, A_OMEGA, A_DIST, A_SHAPE, A_SIGN, A_S0G0, A_RC, A_RC2 = range(9)


@_jit
def _hash(cx, cy, mask):
    h = cx * 2654435761 ^ cy * 2246822519
    h ^= h >> 29
    h *= 374761393
    h ^= h >> 32
    return h & mask


@_jit
def build(X, ids, rc, cells, key, order, sp, sid, starts, acc):
    """Bin the live robots into cells and sort them into the canonical order (bucket, row).

    ``X`` (m, k) holds the live robots' states in the driver's internal order and ``ids``
    (m,) their rows. Fills cells (cell coordinates, internal order), order (canonical index →
    internal index), sp (positions) and sid (rows) in canonical order, starts (bucket
    starts), and clears acc (m, 3) to (0, 0, inf). The canonical order depends on the
    positions and rows alone, never on the internal order (which the drivers keep close to
    the last canonical order, so that the sort moves memory almost sequentially). Returns
    (ok, dense, nx, ny, mask); ok is False when a live position is not finite or exceeds
    MAX_COORD.
    """
    m = ids.size
    ok = True
    lox = math.inf
    loy = math.inf
    hix = -math.inf
    hiy = -math.inf
    for t in range(m):
        px = X[t, 0]
        py = X[t, 1]
        ok &= abs(px) <= MAX_COORD  # False for NaN and ±inf
        ok &= abs(py) <= MAX_COORD
        lox = min(lox, px)
        loy = min(loy, py)
        hix = max(hix, px)
        hiy = max(hiy, py)
        acc[t, 0] = 0.0
        acc[t, 1] = 0.0
        acc[t, 2] = math.inf
    if not ok or m == 0:
        return ok, True, 1, 1, 0
    extent = max(hix - lox, hiy - loy)
    h = rc * (1.0 + 16.0 * _EPS * (extent / rc + 1.0))
    nx = 1
    ny = 1
    for t in range(m):
        q = (X[t, 0] - lox) / h
        c = CMAX if q >= CMAX else np.int64(math.floor(q))
        cells[t, 0] = c
        nx = max(nx, c + 1)
        q = (X[t, 1] - loy) / h
        c = CMAX if q >= CMAX else np.int64(math.floor(q))
        cells[t, 1] = c
        ny = max(ny, c + 1)
    dense = float(nx) * float(ny) <= 4.0 * m + 64.0
    if dense:
        nb = nx * ny
        mask = 0
        for t in range(m):
            key[t] = cells[t, 0] + nx * cells[t, 1]
    else:
        nb = 1
        while nb < 2 * m:
            nb *= 2
        mask = nb - 1
        for t in range(m):
            key[t] = _hash(cells[t, 0], cells[t, 1], mask)
    for b in range(nb + 1):
        starts[b] = 0
    for t in range(m):
        starts[key[t] + 1] += 1
    for b in range(nb):
        starts[b + 1] += starts[b]
    for t in range(m):  # counting sort, stable in the internal order
        b = key[t]
        order[starts[b]] = t
        starts[b] += 1
    for b in range(nb, 0, -1):  # starts[b] now holds the end of bucket b: shift back
        starts[b] = starts[b - 1]
    starts[0] = 0
    for b in range(nb):  # within a bucket: ascending row (insertion sort; buckets are small
        lo = starts[b]  # and already sorted unless a robot changed cells)
        for u in range(lo + 1, starts[b + 1]):
            v = order[u]
            row = ids[v]
            w = u - 1
            while w >= lo and ids[order[w]] > row:
                order[w + 1] = order[w]
                w -= 1
            order[w + 1] = v
    for u in range(m):
        t = order[u]
        sp[u, 0] = X[t, 0]
        sp[u, 1] = X[t, 1]
        sid[u] = ids[t]
    return ok, dense, nx, ny, mask


@_jit
def _term(dx, dy, r2, id_a, id_b, A):
    """The term of eq. (11) on robot (row) id_a from id_b at offset (dx, dy), ρ² = r2."""
    if r2 < COINCIDENT_R2:
        s0g0 = A[A_S0G0]
        if s0g0 == 0.0:
            return 0.0, 0.0
        ex, ey, _ = coincident(id_a, id_b, 2)
        w = A[A_SIGN] * s0g0
        return w * ex, w * ey
    coef = coefficient(r2, A[A_ALPHA], A[A_OMEGA], A[A_DIST], np.int64(A[A_SHAPE]), A[A_SIGN])
    return coef * dx, coef * dy


@_jit
def dense_row(cy, sp, sid, starts, nx, ny, A, acc):
    """All pairs of the dense layout whose first robot lies in cell row cy (the half shell)."""
    rc2 = A[A_RC2]
    cand = np.empty(BUFFER, dtype=np.int64)
    cand_r2 = np.empty(BUFFER)
    r_lo = np.empty(3, dtype=np.int64)
    r_hi = np.empty(3, dtype=np.int64)
    for cx in range(nx):
        c = cx + nx * cy
        a0 = starts[c]
        a1 = starts[c + 1]
        if a0 == a1:
            continue
        # range 0: the rest of the own cell and the cell to the right (contiguous in the sort)
        hi0 = starts[c + 2] if cx + 1 < nx else a1
        nr = 1
        if cy + 1 < ny:  # cells (cx−1 … cx+1, cy+1)
            row = nx * (cy + 1)
            r_lo[1] = starts[row + max(cx - 1, 0)]
            r_hi[1] = starts[row + min(cx + 1, nx - 1) + 1]
            nr = 2
        for a in range(a0, a1):
            r_lo[0] = a + 1
            r_hi[0] = hi0
            xi = sp[a, 0]
            yi = sp[a, 1]
            ax = 0.0
            ay = 0.0
            ba = acc[a, 2]
            for r in range(nr):
                s0 = r_lo[r]
                while s0 < r_hi[r]:
                    s1 = min(r_hi[r], s0 + BUFFER)
                    cnt = 0
                    for s in range(s0, s1):  # branch-free screening
                        dx = xi - sp[s, 0]
                        dy = yi - sp[s, 1]
                        r2 = dx * dx + dy * dy
                        cand[cnt] = s
                        cand_r2[cnt] = r2
                        cnt += r2 <= rc2
                    for q in range(cnt):
                        s = cand[q]
                        r2 = cand_r2[q]
                        tx, ty = _term(xi - sp[s, 0], yi - sp[s, 1], r2, sid[a], sid[s], A)
                        ax += tx
                        ay += ty
                        acc[s, 0] -= tx
                        acc[s, 1] -= ty
                        ba = min(ba, r2)
                        acc[s, 2] = min(acc[s, 2], r2)
                    s0 = s1
            acc[a, 0] += ax
            acc[a, 1] += ay
            acc[a, 2] = ba


@_jit
def hashed_chunk(chunk, sp, sid, cells, order, starts, mask, A, acc):
    """Robots CHUNK·chunk … of the hashed layout, each summed over its 3 × 3 neighbour cells."""
    rc2 = A[A_RC2]
    r_lo = np.empty(9, dtype=np.int64)
    r_hi = np.empty(9, dtype=np.int64)
    cand = np.empty(BUFFER, dtype=np.int64)
    cand_r2 = np.empty(BUFFER)
    for t in range(chunk * CHUNK, min(sp.shape[0], (chunk + 1) * CHUNK)):
        nr = 0
        cx = cells[order[t], 0]
        cy = cells[order[t], 1]
        for oy in range(-1, 2):
            for ox in range(-1, 2):
                b = _hash(cx + ox, cy + oy, mask)
                dup = starts[b] == starts[b + 1]  # empty
                for u in range(nr):  # non-empty buckets have distinct starts
                    dup |= r_lo[u] == starts[b]
                if not dup:  # a bucket shared by two neighbour cells is visited once
                    r_lo[nr] = starts[b]
                    r_hi[nr] = starts[b + 1]
                    nr += 1
        xi = sp[t, 0]
        yi = sp[t, 1]
        ax = 0.0
        ay = 0.0
        bt = math.inf
        for r in range(nr):
            s0 = r_lo[r]
            while s0 < r_hi[r]:
                s1 = min(r_hi[r], s0 + BUFFER)
                cnt = 0
                for s in range(s0, s1):  # branch-free screening
                    dx = xi - sp[s, 0]
                    dy = yi - sp[s, 1]
                    r2 = dx * dx + dy * dy
                    cand[cnt] = s
                    cand_r2[cnt] = r2
                    cnt += (r2 <= rc2) & (s != t)
                for q in range(cnt):
                    s = cand[q]
                    r2 = cand_r2[q]
                    tx, ty = _term(xi - sp[s, 0], yi - sp[s, 1], r2, sid[t], sid[s], A)
                    ax += tx
                    ay += ty
                    bt = min(bt, r2)
                s0 = s1
        acc[t, 0] = ax
        acc[t, 1] = ay
        acc[t, 2] = bt


@_jit
def dense_rows(phase, t0, t1, sp, sid, starts, nx, ny, A, acc):
    """Cell rows 2t + phase, t0 ≤ t < t1, of the dense layout (one work item).

    Items of one phase write disjoint rows, so they may run on threads in any order.
    """
    for t in range(t0, t1):
        dense_row(2 * t + phase, sp, sid, starts, nx, ny, A, acc)


@_jit
def hashed_chunks(c0, c1, sp, sid, cells, order, starts, mask, A, acc):
    """Chunks c0 ≤ c < c1 of CHUNK sorted robots of the hashed layout (one work item)."""
    for c in range(c0, c1):
        hashed_chunk(c, sp, sid, cells, order, starts, mask, A, acc)


def dense_tasks(ny: int, phase: int) -> int:
    """Number of cell rows of parity ``phase`` (the work of one dense phase)."""
    return (ny - phase + 1) // 2


def hashed_tasks(m: int) -> int:
    """Number of CHUNK-robot chunks of the hashed layout."""
    return (m + CHUNK - 1) // CHUNK


@_jit
def sweep(dense, sp, sid, cells, order, starts, nx, ny, mask, A, acc):
    """All robot–robot terms into acc (m, 3): the sums (columns 0, 1) and the least ρ²
    (column 2), in canonical order, on one thread.

    Dense: acc must start at (0, 0, inf) (the half shell accumulates); phase 0 (even rows),
    then phase 1 (odd rows), as the threaded driver runs them.
    """
    if dense:
        for phase in range(2):
            dense_rows(phase, 0, (ny - phase + 1) // 2, sp, sid, starts, nx, ny, A, acc)
    else:
        m = sp.shape[0]
        hashed_chunks(0, (m + CHUNK - 1) // CHUNK, sp, sid, cells, order, starts, mask, A, acc)
