"""The sweeps of the cell list (:mod:`.cells`): every robot–robot pair within a cut-off, in O(N),
generic over the pair term.

The loops here know nothing of the physics. They are handed a pair *evaluator* (HOOMD-blue's
word), a compiled function ``term(dx, dy, dz, r2, id_a, id_b, P) -> (tx, ty, tz)`` giving the
term on robot a from robot b at offset Δ = p_a − p_b with ρ² = r2, and ``P``, the parameter
record of a's class (``table[class]``, with at least ``rc2``, the squared cut-off, and
``antisym``, nonzero when the term on b is exactly minus the term on a, for b of the same
``cls``, and ``form``, the code path of its lane form), and its *lane* form
``lane(dx, dy, dz, r2, P, form) -> (tx, ty, tz, ok)``, the same term where it needs no robot
rows (``ok`` False where it does: ``term`` is then called), written without branches on the
pair so that a loop over a buffer of pairs vectorises. ``form`` is a constant of that loop:
0 (:data:`MAIN_FORM`, the evaluator's common path) for a record of form 0, compiled for that
path alone, or ANY_FORM (−1) for the others, one loop in which the lane reads the path from
the record (LLVM then computes every path and selects one: a loop per form would cost
compile time for paths few swarms take). The evaluators of the avoidance field, eq. (9)–(11), are
:func:`swarmfield.fields.avoidance.avoidance_pair_eq11` and
:func:`~swarmfield.fields.avoidance.avoidance_lane_eq11`.

- :func:`dense_layers`: each pair once over the half shell (rest of the own cell, the cell to
  the right, the three cells of the next row and, in 3D, the nine of the next plane); for two
  robots of the same antisymmetric class (``cls``, equal records: groups may share one) the
  term is added to one and subtracted from the other, else each gets its own. The pairs are
  screened into a buffer (with their offsets Δ, which the lanes read contiguously), their
  lane terms computed in one vectorised loop, then added in the order they were found
  (:func:`flush`). A layer (row in 2D, plane in 3D) writes only
  to itself and the next one, so the even layers may run on threads, then the odd ones.
- :func:`hashed_chunks`: each robot sums its own 3^d buckets (each pair twice), any robots on
  any thread. In one cell (an infinite cut-off, or a small swarm) every pair is screened.
- :func:`full_shell`: any per-pair tuple summed over each robot's neighbours (messages,
  counts), for terms that are not antisymmetric.

Every robot receives its terms in an order fixed by the positions and rows alone, so results
are bitwise the same for any number of threads or split of the work.
"""

from __future__ import annotations

import math

import numpy as np

from swarmfield._jit import inline, stage
from swarmfield._scratch import floats, ints, wide_vectors
from swarmfield.neighbors.cells import U1, U2, _hash, row3

CHUNK = 256  # robots per work item (hashed layout)
BUFFER = 128  # candidates screened per batch
PAIRS = 512  # pairs buffered between flushes (dense layout): at least 2·BUFFER
PAIRS3 = 3 * PAIRS
PAIRS4 = 4 * PAIRS
MAIN_FORM = 0  # the lane's common code path (a record's ``form``), compiled on its own
ANY_FORM = -1  # the lane reads its code path from the record


@stage
def _pair_term(term, dx, dy, dz, r2, id_a, id_b, P):
    """``term`` of one pair, as a call: for the sweep's rare paths (coincident robots, pairs
    of two classes), which would otherwise repeat the whole term at each place they occur."""
    return term(dx, dy, dz, r2, id_a, id_b, P)


@inline
def _other(term, pa, pb, a, s, dx, dy, dz, r2, sid, acc):
    """The pair (a, s) of robots with different parameter records, at offset Δ = (dx, dy,
    dz) = p_a − p_s: each gets its own term (a's in the return value, s's added to acc)."""
    tx = 0.0
    ty = 0.0
    tz = 0.0
    mine = r2 <= pa.rc2
    if mine:
        tx, ty, tz = _pair_term(term, dx, dy, dz, r2, sid[a], sid[s], pa)
    if r2 <= pb.rc2:
        ux, uy, uz = _pair_term(term, -dx, -dy, -dz, r2, sid[s], sid[a], pb)
        acc[s, 0] += ux
        acc[s, 1] += uy
        acc[s, 2] += uz
        acc[s, 3] = min(acc[s, 3], r2)
    return tx, ty, tz, mine


@inline
def _lane_terms(lane, P, n, pd, pr2, t):
    """The lane terms (tx, ty, tz, ok) of the n pairs of one class (record P), offsets in
    pd's rows, ρ² in pr2, into the rows of the caller's stack array t (PAIRS each): the loop
    compiled for MAIN_FORM where ``P.form`` is that, else the one for ANY_FORM
    (:func:`_lane_loop`)."""
    if P.form == MAIN_FORM:  # (int64: one compiled lane for both loops, not one per literal)
        _lane_loop(lane, P, np.int64(MAIN_FORM), n, pd, pr2, t)
    else:
        _lane_loop(lane, P, np.int64(ANY_FORM), n, pd, pr2, t)


@inline
def _lane_loop(lane, P, form, n, pd, pr2, t):
    """The lane terms of the n pairs for the code path ``form`` (a constant: MAIN_FORM or
    ANY_FORM) into the stack array t. Its loop stores only into t, which LLVM knows overlaps
    nothing: the loop vectorises (the offsets read contiguously from pd's rows, where
    gathering them from the positions cost ≈ 3.2 against ≈ 1.3 ns a pair); P's
    fields stay put, and with
    MAIN_FORM the lane's other paths are folded away, where a branch on a record field leaves
    every path computed and one selected."""
    for q in range(n):
        tx, ty, tz, ok = lane(pd[q], pd[PAIRS + q], pd[2 * PAIRS + q], pr2[q], P, form)
        t[q] = tx
        t[PAIRS + q] = ty
        t[2 * PAIRS + q] = tz
        t[3 * PAIRS + q] = 1.0 if ok else 0.0


@inline
def _offsets(n, pa_, ps_, sp, pd):
    """The offsets Δ = p_a − p_s (ft) of the n buffered pairs into pd's rows x, y, z (a
    gather, vectorised: the cells' screening keeps about one candidate in three, so storing
    each candidate's offset as it screens would cost more stores than this loop)."""
    for q in range(n):
        a = pa_[q]
        s = ps_[q]
        pd[q] = sp[a, 0] - sp[s, 0]
        pd[PAIRS + q] = sp[a, 1] - sp[s, 1]
        pd[2 * PAIRS + q] = sp[a, 2] - sp[s, 2]


@stage
def flush(term, lane, table, P, n, pa_, ps_, pd, pr2, sid, stab, acc, carry, final):
    """The n buffered pairs (first robot pa_, second ps_, offset Δ = p_a − p_s in pd's rows
    x, y, z, ρ² pr2, in the order they were found) into the accumulator. Their first robots
    share one class, of record P.

    First the lane terms of all n pairs (:func:`_lane_terms`, vectorised, into a stack array
    of its own); then, in buffer order, each pair as a pair-by-pair sweep adds it: for two
    robots of P's antisymmetric class within the cut-off the term to the first (summed in a
    local, as one robot's pairs are contiguous) and minus it to the second (``term`` itself
    where the lane term cannot give it), else each its own (:func:`_other`). A robot's own
    sum is added to it once, when its last pair is in: ``carry`` (robot, its partial sums,
    its least ρ²) holds the robot whose pairs go on in the next buffer, until the ``final``
    flush of the layer. So the additions are those of a pair-by-pair sweep, in its order,
    wherever the buffer fills.
    When every record of the table is of P's antisymmetric class (one avoidance class, the
    common case) no pair looks its second robot's class up.
    A call of its own (once per buffer): the layer flushes from two places. (The arrays come
    one by one: unpacked from the workspace here, their reference counts would be updated in
    the loops. ``final`` comes as a run-time bool, ``np.bool_``: a literal True or False
    would compile the whole flush twice.)
    """
    wide_vectors()
    tq = floats(PAIRS4)  # rows tx, ty, tz, ok: the lane terms, on this call's stack
    _lane_terms(lane, P, n, pd, pr2, tq)
    ca = P.cls if P.antisym != 0 else -1  # -1: never one term for both
    one = ca >= 0  # every record of P's antisymmetric class: no pair needs its class looked up
    for g in range(table.size):
        one &= table[g].cls == ca
    rc2 = P.rc2
    a = np.int64(carry[0])
    ax = carry[1]
    ay = carry[2]
    az = carry[3]
    ba = carry[4]
    for q in range(n):
        if pa_[q] != a:
            if a >= 0:
                acc[a, 0] += ax
                acc[a, 1] += ay
                acc[a, 2] += az
                acc[a, 3] = min(acc[a, 3], ba)
            a = pa_[q]
            ax = 0.0
            ay = 0.0
            az = 0.0
            ba = math.inf
        s = ps_[q]
        r2 = pr2[q]
        if one or table[stab[s]].cls == ca:  # one class: one term, +a and −s
            if r2 <= rc2:
                if tq[3 * PAIRS + q] != 0.0:
                    tx = tq[q]
                    ty = tq[PAIRS + q]
                    tz = tq[2 * PAIRS + q]
                else:
                    tx, ty, tz = _pair_term(term, pd[q], pd[PAIRS + q], pd[2 * PAIRS + q], r2,
                                            sid[a], sid[s], P)  # fmt: skip
                ax += tx
                ay += ty
                az += tz
                acc[s, 0] -= tx
                acc[s, 1] -= ty
                acc[s, 2] -= tz
                ba = min(ba, r2)
                acc[s, 3] = min(acc[s, 3], r2)
        else:
            tx, ty, tz, mine = _other(term, P, table[stab[s]], a, s, pd[q], pd[PAIRS + q],
                                      pd[2 * PAIRS + q], r2, sid, acc)  # fmt: skip
            if mine:
                ax += tx
                ay += ty
                az += tz
                ba = min(ba, r2)
    if final:
        if a >= 0:
            acc[a, 0] += ax
            acc[a, 1] += ay
            acc[a, 2] += az
            acc[a, 3] = min(acc[a, 3], ba)
        a = -1
    carry[0] = a
    carry[1] = ax
    carry[2] = ay
    carry[3] = az
    carry[4] = ba


@inline
def cell_xyz(c, nx, ny):
    """The coordinates (cx, cy, cz) of dense cell c (x fastest): two integer divisions, tens
    of cycles each, so the loops over cells take them once and step on (:func:`next_cell`)."""
    t = c // nx
    return c - t * nx, t % ny, t // ny


@inline
def next_cell(cx, cy, cz, nx, ny):
    """The coordinates of the dense cell after (cx, cy, cz)."""
    cx += 1
    if cx == nx:
        cx = 0
        cy += 1
        if cy == ny:
            cy = 0
            cz += 1
    return cx, cy, cz


@inline
def half_shell(c, cx, cy, cz, three, nx, ny, nz, starts, r_lo, r_hi):
    """The half shell of dense cell c at (cx, cy, cz) (:func:`cell_xyz`), as ranges of sorted
    robots: range 0 is the rest of the own cell and the cell to the right (contiguous in the
    sort), ending at the returned ``hi0`` (its start is the robot's own successor, the
    caller's to set in r_lo[0]); ranges 1 … nr − 1 (r_lo, r_hi) the three cells of the next
    row and, in 3D, the nine of the next plane. Returns (hi0, nr)."""
    hi0 = starts[c + 2] if cx + 1 < nx else starts[c + 1]
    xa = max(cx - 1, 0)
    xb = min(cx + 1, nx - 1) + 1
    nr = 1
    if cy + 1 < ny:  # cells (cx−1 … cx+1, cy+1, cz)
        row = nx * ((cy + 1) + ny * cz)
        r_lo[nr] = starts[row + xa]
        r_hi[nr] = starts[row + xb]
        nr += 1
    if three and cz + 1 < nz:  # cells (cx−1 … cx+1, cy−1 … cy+1, cz+1)
        for yy in range(max(cy - 1, 0), min(cy + 1, ny - 1) + 1):
            row = nx * (yy + ny * (cz + 1))
            r_lo[nr] = starts[row + xa]
            r_hi[nr] = starts[row + xb]
            nr += 1
    return hi0, nr


@stage
def dense_layer(term, lane, table, w, three, nx, ny, nz, rc2, ws):
    """All pairs of the dense layout whose first robot lies in layer w (row, or plane in 3D).

    Each robot's half shell is screened without branches into a buffer of PAIRS pairs (first
    robot, second robot, ρ²), which :func:`flush` empties when it may not hold the next
    screen, before the first screen of a robot of another class, and at the end of the layer:
    the sums are those of a pair-by-pair sweep (the same additions, in the same order),
    wherever the flushes fall.
    """
    wide_vectors()
    _, _, _, sp, sid, stab, starts, acc = ws
    pa_ = ints(PAIRS)
    ps_ = ints(PAIRS)
    pr2 = floats(PAIRS)
    pd = floats(PAIRS3)  # the pairs' offsets Δ (ft): rows x, y, z
    carry = floats(5)  # the robot whose pairs go on in the next buffer (see flush)
    carry[0] = -1.0
    r_lo = ints(6)
    r_hi = ints(6)
    n = 0
    P = table[0]
    cls = -1
    if three:
        c0 = w * nx * ny
        c1 = c0 + nx * ny
    else:
        c0 = w * nx
        c1 = c0 + nx
    spf = sp.reshape(sp.size)  # the positions' flat view (row3)
    cx, cy, cz = cell_xyz(c0, nx, ny)
    for c in range(c0, c1):
        if c > c0:
            cx, cy, cz = next_cell(cx, cy, cz, nx, ny)
        a0 = starts[c]
        a1 = starts[c + 1]
        if a0 == a1:
            continue
        hi0, nr = half_shell(c, cx, cy, cz, three, nx, ny, nz, starts, r_lo, r_hi)
        for a in range(a0, a1):
            pa = table[stab[a]]
            r_lo[0] = a + 1
            r_hi[0] = hi0
            xi = sp[a, 0]
            yi = sp[a, 1]
            zi = sp[a, 2]
            for r in range(nr):
                s0 = r_lo[r]
                while s0 < r_hi[r]:
                    s1 = min(r_hi[r], s0 + BUFFER)
                    if n and (n + BUFFER > PAIRS or pa.cls != cls):
                        m = np.int64(n)  # (a literal 0 would type a second flush)
                        _offsets(m, pa_, ps_, sp, pd)
                        flush(term, lane, table, P, m, pa_, ps_, pd, pr2, sid, stab, acc,
                               carry, np.bool_(False))  # fmt: skip
                        n = 0
                    P = pa
                    cls = pa.cls
                    if three:
                        for s in range(s0, s1):  # branch-free screening
                            k = row3(s)
                            dx = xi - spf[k]
                            dy = yi - spf[k + U1]
                            dz = zi - spf[k + U2]
                            r2 = dx * dx + dy * dy + dz * dz
                            pa_[n] = a
                            ps_[n] = s
                            pr2[n] = r2
                            n += r2 <= rc2
                    else:
                        for s in range(s0, s1):
                            k = row3(s)
                            dx = xi - spf[k]
                            dy = yi - spf[k + U1]
                            r2 = dx * dx + dy * dy
                            pa_[n] = a
                            ps_[n] = s
                            pr2[n] = r2
                            n += r2 <= rc2
                    s0 = s1
    _offsets(np.int64(n), pa_, ps_, sp, pd)
    flush(term, lane, table, P, np.int64(n), pa_, ps_, pd, pr2, sid, stab, acc, carry,
           np.bool_(True))  # fmt: skip


@inline
def dense_layers(term, lane, table, phase, t0, t1, three, nx, ny, nz, rc2, ws):
    """Layers 2t + phase, t0 ≤ t < t1, of the dense layout (one work item); items of one
    phase write disjoint rows, so they may run on threads in any order."""
    for t in range(t0, t1):
        dense_layer(term, lane, table, 2 * t + phase, three, nx, ny, nz, rc2, ws)


@stage
def hashed_chunks(term, table, c0, c1, three, mask, rc2, ws):
    """Chunks c0 ≤ c < c1 of CHUNK sorted robots of the hashed layout, each robot summed over
    the buckets of its 3^d neighbour cells (one work item; any split, any thread)."""
    cells, _, order, sp, sid, stab, starts, acc = ws
    zr = 1 if three else 0
    r_lo = np.empty(27, dtype=np.int64)
    r_hi = np.empty(27, dtype=np.int64)
    cand = np.empty(BUFFER, dtype=np.int64)
    cand_r2 = np.empty(BUFFER)
    m = sp.shape[0]
    for t in range(c0 * CHUNK, min(m, c1 * CHUNK)):
        nr = 0
        cx = cells[order[t], 0]
        cy = cells[order[t], 1]
        cz = cells[order[t], 2]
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
        pt = table[stab[t]]
        xi = sp[t, 0]
        yi = sp[t, 1]
        zi = sp[t, 2]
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
                    cnt += (r2 <= pt.rc2) & (s != t)
                for q in range(cnt):
                    s = cand[q]
                    r2 = cand_r2[q]
                    tx, ty, tz = term(
                        xi - sp[s, 0], yi - sp[s, 1], zi - sp[s, 2], r2, sid[t], sid[s], pt
                    )
                    ax += tx
                    ay += ty
                    az += tz
                    bt = min(bt, r2)
                s0 = s1
        acc[t, 0] = ax
        acc[t, 1] = ay
        acc[t, 2] = az
        acc[t, 3] = bt
    return 0


@stage
def full_shell(visit, ctx, dense, t0, t1, three, nx, ny, nz, mask, rc2, ws, out):
    """For each robot t0 ≤ t < t1 (canonical order), the sum over its neighbours s ≠ t with
    ρ² ≤ rc2 of ``visit(t, s, r2, ws, ctx)``, a tuple of out.shape[1] floats, into out[t].

    Every ordered pair is visited once from its first robot's side, over its 3^d neighbour
    cells (dense or hashed layout), in canonical order: each robot writes only its own row, so
    any split of the robots over threads gives the same sums bit for bit. For terms that are
    not antisymmetric and carry more than a force (messages, counts).
    """
    cells, _, order, sp, _, _, starts, _ = ws
    zr = 1 if three else 0
    width = out.shape[1]
    r_lo = np.empty(27, dtype=np.int64)
    r_hi = np.empty(27, dtype=np.int64)
    for t in range(t0, t1):
        for c in range(width):
            out[t, c] = 0.0
        cx = cells[order[t], 0]
        cy = cells[order[t], 1]
        cz = cells[order[t], 2]
        nr = 0
        for oz in range(-zr, zr + 1):
            for oy in range(-1, 2):
                for ox in range(-1, 2):
                    if dense:
                        xx, yy, zz = cx + ox, cy + oy, cz + oz
                        if xx < 0 or yy < 0 or zz < 0 or xx >= nx or yy >= ny or zz >= nz:
                            continue
                        b = xx + nx * (yy + ny * zz)
                        r_lo[nr] = starts[b]
                        r_hi[nr] = starts[b + 1]
                        nr += 1
                        continue
                    b = _hash(cx + ox, cy + oy, cz + oz, mask)
                    dup = starts[b] == starts[b + 1]  # empty
                    for u in range(nr):  # non-empty buckets have distinct starts
                        dup |= r_lo[u] == starts[b]
                    if not dup:
                        r_lo[nr] = starts[b]
                        r_hi[nr] = starts[b + 1]
                        nr += 1
        xi = sp[t, 0]
        yi = sp[t, 1]
        zi = sp[t, 2]
        for r in range(nr):
            for s in range(r_lo[r], r_hi[r]):
                if s == t:
                    continue
                dx = xi - sp[s, 0]
                dy = yi - sp[s, 1]
                dz = zi - sp[s, 2]
                r2 = dx * dx + dy * dy + dz * dz
                if r2 <= rc2:
                    vals = visit(t, s, r2, ws, ctx)
                    for c in range(width):
                        out[t, c] += vals[c]
    return 0


@inline
def sweep(term, lane, table, dense, three, nx, ny, nz, mask, rc2, ws):
    """Every pair term into the accumulator on one thread (after :func:`.cells.build`): dense
    phase 0 then phase 1, as the threaded drivers run them, or all hashed chunks."""
    m = ws.sp.shape[0]
    if dense:
        layers = nz if three else ny
        for phase in range(2):
            dense_layers(term, lane, table, phase, 0, (layers - phase + 1) // 2, three, nx, ny,
                         nz, rc2, ws)  # fmt: skip
    else:
        hashed_chunks(term, table, 0, (m + CHUNK - 1) // CHUNK, three, mask, rc2, ws)
    return 0


@inline
def chunk_tasks(m):
    """Number of CHUNK-robot chunks (hashed layout)."""
    return (m + CHUNK - 1) // CHUNK
