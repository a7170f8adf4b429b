"""The cell list: the live robots binned into cells and sorted into a canonical order, in O(N).

:func:`build` bins the live robots into cubic cells of side h ≥ max r_c over their bounding
box (h = r_c·(1 + μ), μ = 16ε·(extent/r_c + 1), so that rounding of the cell coordinates never
puts two robots within r_c more than one cell apart; the fused step bins a swarm of at most
:data:`ONE_CELL_MAX` robots into one cell, :func:`cell_side`), numbered densely (x fastest)
when the box holds at most 4m + 64 cells, else hashed into 2^k ≥ 2m buckets. A stable
counting sort, then ascending row within a bucket: the *canonical order* depends on the
positions and rows alone. 2D is the z = 0 layer of the same grid. An infinite cut-off puts
every robot in one cell.

The sweeps over it, which visit every pair within the cut-off, are :mod:`.sweep`. Memory is
O(m).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from swarmfield._jit import inline, scalar, stage

CMAX = 1 << 40  # cell coordinates are clamped here (clamping keeps neighbours neighbours)
#: Robots up to which :func:`cell_side` puts them all in one cell (every pair screened): for
#: so few, binning and sweeping cells costs more than the pairs it skips (10 robots: 0.83 µs
#: a step in one cell, 1.15 µs in cells of side r_c; 32: 2.7 and 2.9; 50: 5.4 and 4.9).
ONE_CELL_MAX = 32
MAX_COORD = 1e150  # ft; larger coordinates would overflow ρ²
_EPS = float(np.finfo(np.float64).eps)
#: Columns of the accumulator: the sum (x, y, z) and the least ρ² within the cut-off.
ACC_COLUMNS = 4
#: Unsigned offsets into a flat view of the positions ``sp`` (m, 3) (:func:`row3`).
U1, U2 = np.uint64(1), np.uint64(2)
_U3 = np.uint64(3)


class Workspace(NamedTuple):
    """Arrays of one cell list over m robots, allocated once per call and reused every step."""

    cells: np.ndarray  # (m, 3) int64 cell coordinates, internal order
    key: np.ndarray  # (m,) bucket of each robot, internal order
    order: np.ndarray  # (m,) canonical index → internal index
    sp: np.ndarray  # (m, 3) positions, canonical order
    sid: np.ndarray  # (m,) rows, canonical order
    stab: np.ndarray  # (m,) rows of the parameter table, canonical order
    starts: np.ndarray  # (4m + 66,) bucket starts
    acc: np.ndarray  # (m, ACC_COLUMNS) sums and least ρ², canonical order


@inline
def workspace(m):
    """A :class:`Workspace` for ``m`` robots."""
    return Workspace(
        np.empty((m, 3), dtype=np.int64),
        np.empty(m, dtype=np.int64),
        np.empty(m, dtype=np.int64),
        np.empty((m, 3)),
        np.empty(m, dtype=np.int64),
        np.empty(m, dtype=np.int64),
        np.empty(4 * m + 66, dtype=np.int64),
        np.empty((m, ACC_COLUMNS)),
    )


@scalar
def cell_side(rc, m):
    """The side of the cells (ft) for m robots and the largest cut-off rc: rc, or infinite
    (one cell) for at most :data:`ONE_CELL_MAX` robots. Either way the sweeps screen the
    pairs at the cut-off itself; the side only decides which pairs are screened."""
    return math.inf if m <= ONE_CELL_MAX else rc


@scalar
def _hash(cx, cy, cz, mask):
    h = cx * 2654435761 ^ cy * 2246822519 ^ cz * 3266489917
    h ^= h >> 29
    h *= 374761393
    h ^= h >> 32
    return h & mask


@scalar
def row3(s):
    """The offset of row s ≥ 0 of a C-contiguous (m, 3) array in its flat view, unsigned:
    numba wraps a signed index around (adds the size where it is negative) at every access,
    and computes a row's offset from the array's shape, known only at run time; an unsigned
    3·s into the flat view is the address alone (the screening loops' hot path)."""
    return np.uint64(s) * _U3


@scalar
def _cell(q):
    return CMAX if q >= CMAX else np.int64(math.floor(q))


@stage
def build(X, dim, ids, tab, rc, ws):
    """Bin the live robots into cells and sort them into the canonical order (bucket, row).

    ``X`` (m, ≥ dim) holds the live robots' positions in its first ``dim`` columns in the
    caller's internal order, ``ids`` (m,) their rows, ``tab`` (m,) the row of each one's
    parameter record in the table; ``rc`` is the largest cut-off (ft). Fills the workspace
    (canonical order) and clears the accumulator to (0, 0, 0, inf). The canonical order never
    depends on the internal order (the callers keep it close to the last canonical order, so
    the sort moves memory almost sequentially). Returns (ok, dense, nx, ny, nz, mask); ok is
    False when a live position is not finite or exceeds MAX_COORD.
    """
    m = ids.size
    cells, key, order, sp, sid, stab, starts, acc = ws
    three = dim == 3
    ok = True
    lo0 = lo1 = lo2 = math.inf
    hi0 = hi1 = hi2 = -math.inf
    for t in range(m):
        px = X[t, 0]
        py = X[t, 1]
        pz = X[t, 2] if three else 0.0
        ok &= abs(px) <= MAX_COORD  # False for NaN and ±inf
        ok &= abs(py) <= MAX_COORD
        ok &= abs(pz) <= MAX_COORD
        lo0 = min(lo0, px)
        lo1 = min(lo1, py)
        lo2 = min(lo2, pz)
        hi0 = max(hi0, px)
        hi1 = max(hi1, py)
        hi2 = max(hi2, pz)
    if not ok or m == 0:
        return ok, True, 1, 1, 1, 0
    extent = max(hi0 - lo0, hi1 - lo1, hi2 - lo2)
    h = rc * (1.0 + 16.0 * _EPS * (extent / rc + 1.0))
    # the grid's sides from the bounds: a robot's cell coordinate is monotonic in its
    # coordinate (a rounded difference, divided by h > 0, floored, clamped), so the largest
    # is the one of the largest coordinate
    nx = _cell((hi0 - lo0) / h) + 1
    ny = _cell((hi1 - lo1) / h) + 1
    nz = _cell((hi2 - lo2) / h) + 1
    dense = float(nx) * float(ny) * float(nz) <= 4.0 * m + 64.0
    if dense:
        nb = nx * ny * nz
        mask = 0
    else:
        nb = 1
        while nb < 2 * m:
            nb *= 2
        mask = nb - 1
    for b in range(nb + 1):
        starts[b] = 0
    for t in range(m):  # each robot's cell and bucket, counted
        cx = _cell((X[t, 0] - lo0) / h)
        cy = _cell((X[t, 1] - lo1) / h)
        cz = _cell(((X[t, 2] if three else 0.0) - lo2) / h)
        cells[t, 0] = cx
        cells[t, 1] = cy
        cells[t, 2] = cz
        b = cx + nx * (cy + ny * cz) if dense else _hash(cx, cy, cz, mask)
        key[t] = b
        starts[b + 1] += 1
    for b in range(nb):
        starts[b + 1] += starts[b]
    for t in range(m):  # counting sort, stable in the internal order; until the robots
        b = key[t]  # are in place, sid holds the sort key (bucket, row) as one integer
        q = starts[b]  # (buckets ≤ 4m + 65 < 2^31, rows < 2^32: far more robots than
        order[q] = t  # memory holds)
        sid[q] = (b << 32) | ids[t]
        starts[b] = q + 1
    for b in range(nb, 0, -1):  # starts[b] now holds the end of bucket b: shift back
        starts[b] = starts[b - 1]
    starts[0] = 0
    for u in range(1, m):  # within a bucket: ascending row (insertion sort on the keys,
        k = sid[u]  # contiguous: a bucket is in order already unless a robot changed cells)
        if k < sid[u - 1]:
            v = order[u]
            w = u - 1
            while w >= 0 and sid[w] > k:  # (never past its bucket's start: keys ascend)
                sid[w + 1] = sid[w]
                order[w + 1] = order[w]
                w -= 1
            sid[w + 1] = k
            order[w + 1] = v
    for u in range(m):
        t = order[u]
        sp[u, 0] = X[t, 0]
        sp[u, 1] = X[t, 1]
        sp[u, 2] = X[t, 2] if three else 0.0
        sid[u] = ids[t]
        stab[u] = tab[t]
        acc[u, 0] = 0.0
        acc[u, 1] = 0.0
        acc[u, 2] = 0.0
        acc[u, 3] = math.inf
    return ok, dense, nx, ny, nz, mask


@stage
def load_unsorted(X, dim, ids, tab, ws):
    """Copy the robots in the caller's order (order = identity) and clear the accumulator, for
    a step without pairs. Returns ok (positions finite and within MAX_COORD)."""
    _, _, order, sp, sid, stab, _, acc = ws
    three = dim == 3
    ok = True
    for t in range(ids.size):
        sp[t, 0] = X[t, 0]
        sp[t, 1] = X[t, 1]
        sp[t, 2] = X[t, 2] if three else 0.0
        for k in range(3):
            ok &= abs(sp[t, k]) <= MAX_COORD
        sid[t] = ids[t]
        stab[t] = tab[t]
        order[t] = t
        acc[t, 0] = 0.0
        acc[t, 1] = 0.0
        acc[t, 2] = 0.0
        acc[t, 3] = math.inf
    return ok
