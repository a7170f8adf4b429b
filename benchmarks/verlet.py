"""What a neighbour list kept over several steps (a Verlet list with a skin) would save the
fused step's pair sweep: a probe for docs/performance.md, not part of the library.

The list is built from the cell list of side r_c + s (:func:`swarmfield.neighbors.cells.build`):
each robot's half-shell partners within r_c + s, in one CSR array. A step with the list
screens only the listed pairs at r_c and sums them through the cell sweep's own buffered
flush (``sweep.flush``), so the two sweeps differ only in where the candidates come from.
The list stays valid while no robot has moved s/2 (the standard criterion), so it is rebuilt
every K = (s/2) / (largest distance a robot moves in a step) steps. 2D only.
"""

from __future__ import annotations

import numba
import numpy as np

from swarmfield._scratch import floats, ints
from swarmfield.fields import avoidance as av
from swarmfield.neighbors import cells, sweep
from swarmfield.neighbors.sweep import BUFFER, PAIRS, PAIRS4


@numba.njit(nogil=True, error_model="numpy")
def build_cells(X, ids, grp, side, ws):
    """The cell list of the given side (ft) over X (2D)."""
    return cells.build(X, 2, ids, grp, side, ws)


@numba.njit(nogil=True, error_model="numpy")
def build_list(nx, ny, rl2, ws, start, partner):
    """Each robot's half-shell partners within √rl2 (after :func:`build_cells`): robot a's in
    partner[start[a]:start[a + 1]] (canonical slots). Returns the number of pairs listed."""
    sp, starts = ws.sp, ws.starts
    r_lo = np.empty(2, np.int64)
    r_hi = np.empty(2, np.int64)
    e = 0
    for c in range(nx * ny):
        a0, a1 = starts[c], starts[c + 1]
        cx, cy = c % nx, c // nx
        hi0 = starts[c + 2] if cx + 1 < nx else a1
        nr = 1
        if cy + 1 < ny:
            row = nx * (cy + 1)
            r_lo[1] = starts[row + max(cx - 1, 0)]
            r_hi[1] = starts[row + min(cx + 1, nx - 1) + 1]
            nr = 2
        for a in range(a0, a1):
            start[a] = e
            r_lo[0] = a + 1
            r_hi[0] = hi0
            for r in range(nr):
                for s in range(r_lo[r], r_hi[r]):
                    dx = sp[a, 0] - sp[s, 0]
                    dy = sp[a, 1] - sp[s, 1]
                    partner[e] = s
                    e += dx * dx + dy * dy <= rl2
    start[sp.shape[0]] = e
    return e


@numba.njit(nogil=True, error_model="numpy")
def list_sweep(table, rc2, ws, start, partner):
    """Every listed pair within √rc2 into ws.acc, through the cell sweep's flush (one class)."""
    _, _, _, sp, sid, stab, _, acc = ws
    pa_ = ints(PAIRS)
    ps_ = ints(PAIRS)
    pr2 = floats(PAIRS)
    tq = floats(PAIRS4)
    carry = floats(5)
    carry[0] = -1.0
    P = table[0]
    n = 0
    for a in range(sp.shape[0]):
        e0, e1 = start[a], start[a + 1]
        while e0 < e1:
            f1 = min(e1, e0 + BUFFER)
            if n + BUFFER > PAIRS:
                sweep.flush(av.avoidance_pair_eq11, av.avoidance_lane_eq11, table, P,
                             np.int64(n), pa_, ps_, pr2, tq, sp, sid, stab, acc, carry,
                             False)  # fmt: skip
                n = 0
            for e in range(e0, f1):
                s = partner[e]
                dx = sp[a, 0] - sp[s, 0]
                dy = sp[a, 1] - sp[s, 1]
                r2 = dx * dx + dy * dy
                pa_[n] = a
                ps_[n] = s
                pr2[n] = r2
                n += r2 <= rc2
            e0 = f1
    sweep.flush(av.avoidance_pair_eq11, av.avoidance_lane_eq11, table, P, np.int64(n), pa_,
                 ps_, pr2, tq, sp, sid, stab, acc, carry, True)  # fmt: skip


@numba.njit(nogil=True, error_model="numpy")
def refresh(X, ws):
    """A step with the list: the new positions (already in canonical order) into the
    workspace and the accumulator cleared (what the cell build does besides sorting)."""
    sp, acc = ws.sp, ws.acc
    for u in range(X.shape[0]):
        sp[u, 0] = X[u, 0]
        sp[u, 1] = X[u, 1]
        acc[u, 0] = 0.0
        acc[u, 1] = 0.0
        acc[u, 2] = 0.0
        acc[u, 3] = np.inf
