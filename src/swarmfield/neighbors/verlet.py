"""A neighbour list kept over several steps: the Verlet list with a skin.

The cell list (:mod:`.cells`) costs a sort of every robot each step. Built instead with cells
of side r_l = r_c + s (s the *skin*), it gives each robot its half-shell partners within r_l
(:func:`listing`), and that list holds every pair within r_c for as long as no robot has moved
more than s/2 from where it was at the build: two robots within r_c now were within
r_c + s then. So the steps in between screen only the listed pairs at r_c
(:func:`list_layers`: the cell sweep's screening and :func:`.sweep.flush`, with the list's
candidates) and skip the sort; :func:`load` measures how far the robots have moved and
:func:`stays` says whether the list still holds. A robot's list holds
its partners in the canonical order of the build, so the sums are added in an order fixed by
the positions *at the build* and the rows: a run stays bitwise the same for any split into
calls only when the build positions travel with the state (the fused step's
``neighbour_ref``, see :func:`swarmfield.compiled.advance`).

The list keeps the build's layers (rows of cells in 2D, planes in 3D): a pair's second robot
lies in its first robot's layer or the next one, so the even layers may run on threads, then
the odd ones, as in :func:`.sweep.dense_layers`. The dense cell layout only (the callers sweep
a hashed layout's cells directly), and only where :func:`fits` (a swarm packed so densely that
its list would hold O(N²) pairs keeps none). Memory: one int32 per listed pair
(:data:`PARTNER`) and two int64 per robot (its partners' first and last slots: a build on
threads lists each part of the layers into the one array from a slot of its own, with a
little room left between parts; see :func:`swarmfield.compiled.threaded._listing`).
"""

from __future__ import annotations

import numpy as np

from swarmfield._jit import driver, inline, stage
from swarmfield._scratch import floats, ints, wide_vectors
from swarmfield.neighbors.cells import MAX_COORD, U1, U2, row3
from swarmfield.neighbors.sweep import BUFFER, PAIRS, PAIRS3, cell_xyz, flush, half_shell, next_cell

#: The type of a listed partner's slot (a swarm holds at most 10⁷ robots).
PARTNER = np.int32
#: Room for this many listed partners per robot at first (the list grows when it needs more).
FIRST_ROOM = 16
#: Half-shell cell candidates per robot, on average over the swarm, at most for a list
#: (:func:`fits`): a swarm packed more densely (all robots within r_c + s of each other, say)
#: would list O(N²) pairs; it is swept through its cells instead. A uniform swarm at the
#: benchmarks' density has ≈ 42 (2D) and ≈ 105 (3D) a robot at the auto skin.
CANDIDATES_MAX = 256
#: A robot moved "half the skin" at this fraction of s/2 (room for the rounding of positions).
HALF_SKIN = 0.49


@inline
def new_list(m):
    """The list's arrays for m robots: (start (m, 2), partner, ref (m, 3)); robot a's
    partners are partner[start[a, 0]:start[a, 1]]."""
    return (np.zeros((m, 2), dtype=np.int64), np.empty(FIRST_ROOM * m + BUFFER, dtype=PARTNER),
            np.empty((m, 3)))  # fmt: skip


@stage
def listing(three, nx, ny, nz, rl2, ws, start, partner, ref):
    """List every robot's half-shell partners within √rl2 (ft) from the dense cell list in
    ``ws`` (:func:`.cells.build` with side ≥ √rl2): robot a's in
    partner[start[a, 0]:start[a, 1]] (canonical slots, in the order the cell sweep would
    screen them), and the positions it was built from into ``ref`` (m, 3). Returns the
    partner array (a new one, when it had too little room) and the number of pairs listed.
    (The caller checks :func:`fits` first.)"""
    sp = ws.sp
    m = sp.shape[0]
    partner, e = _list_cells(three, nx, ny, nz, rl2, ws, 0, nx * ny * nz, start, partner, 0, -1)
    for u in range(m):
        ref[u, 0] = sp[u, 0]
        ref[u, 1] = sp[u, 1]
        ref[u, 2] = sp[u, 2]
    return partner, e


@stage
def listing_part(three, nx, ny, nz, rl2, ws, c0, c1, start, partner, e, limit, ref, pairs, per):
    """:func:`listing` of the robots of cells c0 … c1 − 1 only (one work item of a threaded
    build), from slot e on, into partner[e:limit] at most (the part's room: the parts of one
    array never meet), their build positions into ``ref``, the pairs listed for the robots
    of each layer t (cells per·t … per·(t + 1) − 1, c0 and c1 at layers' edges) into
    pairs[t]. Returns the next free slot, or −1 where a cell's robots could list more than
    the room left (:func:`room`; the part then stops, its list unfinished)."""
    e = _list_cells(three, nx, ny, nz, rl2, ws, c0, c1, start, partner, e, limit)[1]
    if e < 0:
        return e
    sp, starts = ws.sp, ws.starts
    for a in range(starts[c0], starts[c1]):
        ref[a, 0] = sp[a, 0]
        ref[a, 1] = sp[a, 1]
        ref[a, 2] = sp[a, 2]
    for t in range(c0 // per, c1 // per):
        got = 0
        for a in range(starts[t * per], starts[(t + 1) * per]):
            got += start[a, 1] - start[a, 0]
        pairs[t] = got
    return e


@stage
def room(three, nx, ny, nz, ws, c0, c1):
    """The most partners the robots of dense cells c0 … c1 − 1 can list: each robot's
    half-shell candidates, counted as for the cell's first robot (which has the most), the
    room :func:`listing` makes for a cell before listing it. Returns (the room of all, the
    largest of one cell)."""
    starts = ws.starts
    r_lo = ints(6)
    r_hi = ints(6)
    total = 0
    largest = 0
    cx, cy, cz = cell_xyz(c0, nx, ny)
    for c in range(c0, c1):
        if c > c0:
            cx, cy, cz = next_cell(cx, cy, cz, nx, ny)
        a0 = starts[c]
        a1 = starts[c + 1]
        if a0 < a1:
            most = (a1 - a0) * _candidates(c, cx, cy, cz, three, nx, ny, nz, starts, r_lo,
                                           r_hi)[2]  # fmt: skip
            total += most
            largest = max(largest, most)
    return total, largest


@stage
def fits(three, nx, ny, nz, ws):
    """Whether the dense cell list in ``ws`` may be listed: its robots have at most
    :data:`CANDIDATES_MAX` half-shell candidates each on average (the pairs a list could hold
    at most, :func:`room`). Decided from the cells alone, so the same for any split of the
    listing over threads."""
    total = room(three, nx, ny, nz, ws, 0, nx * ny * nz)[0]
    return float(total) <= CANDIDATES_MAX * float(ws.starts[nx * ny * nz])


@inline
def _candidates(c, cx, cy, cz, three, nx, ny, nz, starts, r_lo, r_hi):
    """The half shell of nonempty dense cell c at (cx, cy, cz) (:func:`.sweep.half_shell`:
    hi0, nr, and the ranges in r_lo, r_hi) and the candidates of its first robot (the most
    pairs any robot of the cell can list): (hi0, nr, most)."""
    hi0, nr = half_shell(c, cx, cy, cz, three, nx, ny, nz, starts, r_lo, r_hi)
    most = hi0 - starts[c]
    for r in range(1, nr):
        most += r_hi[r] - r_lo[r]
    return hi0, nr, most


@inline
def _list_cells(three, nx, ny, nz, rl2, ws, c0, c1, start, partner, e, limit):
    """The partners of the robots of cells c0 … c1 − 1 from slot e on, the array grown where it
    has too little room: returns (partner, next free slot). With a ``limit`` ≥ 0, never past
    slot limit − 1 instead: the next free slot is −1 where a cell's robots could list more
    than the room left (the list then unfinished)."""
    sp, starts = ws.sp, ws.starts
    r_lo = ints(6)
    r_hi = ints(6)
    cx, cy, cz = cell_xyz(c0, nx, ny)
    for c in range(c0, c1):
        if c > c0:
            cx, cy, cz = next_cell(cx, cy, cz, nx, ny)
        a0 = starts[c]
        a1 = starts[c + 1]
        if a0 == a1:
            continue
        hi0, nr, most = _candidates(c, cx, cy, cz, three, nx, ny, nz, starts, r_lo, r_hi)
        most *= a1 - a0  # the most pairs this cell's robots can list
        if limit >= 0 and e + most > limit:
            return partner, -1
        if e + most > partner.size:
            more = np.empty(max(2 * partner.size, e + most), dtype=PARTNER)
            more[:e] = partner[:e]
            partner = more
        e = _list_cell(three, a0, a1, hi0, nr, r_lo, r_hi, rl2, sp, start, partner, e)
    return partner, e


@stage
def _list_cell(three, a0, a1, hi0, nr, r_lo, r_hi, rl2, sp, start, partner, e):
    """:func:`listing` for the robots a0 … a1 − 1 of one cell, whose half shell is (hi0, nr,
    r_lo, r_hi) (:func:`.sweep.half_shell`), from slot e on (the caller made room). Returns
    the next free slot."""
    spf = sp.reshape(sp.size)  # the positions' flat view (row3)
    for a in range(a0, a1):
        start[a, 0] = e
        r_lo[0] = a + 1
        r_hi[0] = hi0
        xi = sp[a, 0]
        yi = sp[a, 1]
        zi = sp[a, 2]
        for r in range(nr):
            if three:
                for s in range(r_lo[r], r_hi[r]):  # branch-free screening
                    k = row3(s)
                    dx = xi - spf[k]
                    dy = yi - spf[k + U1]
                    dz = zi - spf[k + U2]
                    partner[e] = s
                    e += dx * dx + dy * dy + dz * dz <= rl2
            else:
                for s in range(r_lo[r], r_hi[r]):
                    k = row3(s)
                    dx = xi - spf[k]
                    dy = yi - spf[k + U1]
                    partner[e] = s
                    e += dx * dx + dy * dy <= rl2
        start[a, 1] = e
    return e


@driver
def stays(worst, skin):
    """Whether the list still holds every pair within the cut-off when the robots have moved
    at most √worst (ft) since its build: less than half the skin (:data:`HALF_SKIN`). False
    for NaN."""
    half = HALF_SKIN * skin
    return worst <= half * half


@inline
def load_slot(u, px, py, pz, sp, acc, ref):
    """Canonical slot u of a step with the list: its position (ft) into sp, its accumulator
    cleared. Returns (inside, moved²): whether the position is finite and within MAX_COORD
    (as :func:`.cells.build` checks them), and its squared distance (ft²) from its position at
    the build (``ref``)."""
    sp[u, 0] = px
    sp[u, 1] = py
    sp[u, 2] = pz
    dx = px - ref[u, 0]
    dy = py - ref[u, 1]
    dz = pz - ref[u, 2]
    acc[u, 0] = 0.0
    acc[u, 1] = 0.0
    acc[u, 2] = 0.0
    acc[u, 3] = np.inf
    inside = (abs(px) <= MAX_COORD) & (abs(py) <= MAX_COORD) & (abs(pz) <= MAX_COORD)
    return inside, dx * dx + dy * dy + dz * dz


@stage
def load(lo, hi, X, dim, ws, ref):
    """A step with the list, canonical slots lo … hi − 1: the positions into the workspace
    (ws.order maps the slots to X's rows; :func:`load_slot` each). Returns (ok, worst): ok
    when every position is finite and within MAX_COORD, and the largest squared distance
    (ft²) a robot has moved since the build (``ref``). (The per-robot pass of a step with the
    list loads the next step's slots itself, :func:`swarmfield.compiled.lanes.batch`: this is
    for a call's first step.)"""
    _, _, order, sp, _, _, _, acc = ws
    three = dim == 3
    ok = True
    worst = 0.0
    for u in range(lo, hi):
        t = order[u]
        inside, moved = load_slot(u, X[t, 0], X[t, 1], X[t, 2] if three else 0.0, sp, acc, ref)
        ok &= inside
        worst = max(worst, moved)
    return ok, worst


@stage
def list_layer(term, lane, table, w, three, nx, ny, rc2, ws, start, partner):
    """All listed pairs within √rc2 whose first robot lies in layer w of the build: screened
    without branches into a buffer and emptied by :func:`.sweep.flush`, as
    :func:`.sweep.dense_layer` does with the cells' candidates, but each candidate's offset
    stored as it is screened (about two listed pairs in three are kept, where the cells'
    screening keeps one candidate in three and gathers the kept pairs' offsets after)."""
    wide_vectors()
    _, _, _, sp, sid, stab, starts, acc = ws
    pa_ = ints(PAIRS)
    ps_ = ints(PAIRS)
    pr2 = floats(PAIRS)
    pd = floats(PAIRS3)  # the pairs' offsets Δ (ft): rows x, y, z
    carry = floats(5)  # the robot whose pairs go on in the next buffer (see flush)
    carry[0] = -1.0
    n = 0
    P = table[0]
    cls = -1
    per = nx * ny if three else nx
    spf = sp.reshape(sp.size)  # the positions' flat view (row3)
    for a in range(starts[w * per], starts[(w + 1) * per]):
        pa = table[stab[a]]
        xi = sp[a, 0]
        yi = sp[a, 1]
        zi = sp[a, 2]
        e0 = start[a, 0]
        e1 = start[a, 1]
        while e0 < e1:
            f1 = min(e1, e0 + BUFFER)
            if n and (n + BUFFER > PAIRS or pa.cls != cls):
                m = np.int64(n)  # (a literal 0 would type a second flush)
                flush(term, lane, table, P, m, pa_, ps_, pd, pr2, sid, stab, acc, carry,
                      np.bool_(False))  # fmt: skip
                n = 0
            P = pa
            cls = pa.cls
            if three:
                for e in range(e0, f1):
                    s = partner[e]
                    k = row3(s)
                    dx = xi - spf[k]
                    dy = yi - spf[k + U1]
                    dz = zi - spf[k + U2]
                    r2 = dx * dx + dy * dy + dz * dz
                    pa_[n] = a
                    ps_[n] = s
                    pd[n] = dx
                    pd[PAIRS + n] = dy
                    pd[2 * PAIRS + n] = dz
                    pr2[n] = r2
                    n += r2 <= rc2
            else:
                for e in range(e0, f1):
                    s = partner[e]
                    k = row3(s)
                    dx = xi - spf[k]
                    dy = yi - spf[k + U1]
                    r2 = dx * dx + dy * dy
                    pa_[n] = a
                    ps_[n] = s
                    pd[n] = dx
                    pd[PAIRS + n] = dy
                    pd[2 * PAIRS + n] = 0.0
                    pr2[n] = r2
                    n += r2 <= rc2
            e0 = f1
    flush(term, lane, table, P, np.int64(n), pa_, ps_, pd, pr2, sid, stab, acc, carry,
          np.bool_(True))  # fmt: skip


@inline
def list_layers(term, lane, table, phase, t0, t1, three, nx, ny, rc2, ws, start, partner):
    """Layers 2t + phase, t0 ≤ t < t1, of the list (one work item); items of one phase write
    disjoint rows, so they may run on threads in any order."""
    for t in range(t0, t1):
        list_layer(term, lane, table, 2 * t + phase, three, nx, ny, rc2, ws, start, partner)


@inline
def list_sweep(term, lane, table, three, nx, ny, nz, rc2, ws, start, partner):
    """Every listed pair term into the accumulator on one thread: phase 0 then phase 1, as the
    threaded driver runs them."""
    layers = nz if three else ny
    for phase in range(2):
        list_layers(term, lane, table, phase, 0, (layers - phase + 1) // 2, three, nx, ny, rc2,
                    ws, start, partner)  # fmt: skip
