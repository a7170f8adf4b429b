"""The fused step: command (eq. 15/16) and vehicle update of every robot, in compiled code.

Per step: the cell list (:mod:`swarmfield.neighbors.cells`, swept by
:mod:`swarmfield.neighbors.sweep` with the avoidance evaluators
:func:`~swarmfield.fields.avoidance.avoidance_pair_eq11` and its lane form
:func:`~swarmfield.fields.avoidance.avoidance_lane_eq11`) gives each live robot its
robot–robot sum; one pass over the robots (:func:`.lanes.rows_part`, in batches of one
group's robots whose stages LLVM vectorises) then forms the command of eq. (15)/(16) with the
robot's own group's records, advances its vehicle and checks the new row is finite. Lost
robots keep their row. A mixed swarm is one pass: each robot reads the records of its group.

Two drivers, bitwise the same result:

- :func:`kernel_serial` loops over all n steps inside one compiled call (one thread);
- the threaded driver (:mod:`.threaded`) runs each step's parts (:mod:`.parts`: entry
  points over this module's pieces) on a pool of Python threads; the parts release the GIL.
  Each work item writes only its own rows, and every robot receives its terms in an order
  fixed by the positions alone.

With the neighbour list (large swarms, :mod:`swarmfield.neighbors.verlet`) the same two:
:func:`kernel_listed` and the threaded driver with the list's parts. The per-robot pass of a
step with the list also puts each robot's new position into its slot for the next step
(:func:`.lanes.batch`): while the list holds, that step needs no pass of its own before its
sweep.

The pair evaluator is reached as a module attribute (``av.avoidance_pair_eq11``): numba
caches an entry point that hands a compiled function on only then. The robots are kept
internally in the last step's canonical (cell) order, so the sort and the
pass move memory almost sequentially. Every entry point is cached on disk (``cache=True``;
:mod:`swarmfield._jit` makes the cache key cover every compiled source file).
"""

from __future__ import annotations

import math

import numpy as np

from swarmfield import _math as fm
from swarmfield._jit import driver, inline, stage
from swarmfield.compiled import lanes
from swarmfield.fields import avoidance as av
from swarmfield.fields.command import command_terms_eq15_16, reference_at
from swarmfield.neighbors import cells, sweep, verlet
from swarmfield.vehicles.base import load_row

STATUS_OK, STATUS_NONFINITE, STATUS_BAD_POSITION = 0, 1, 2


@inline
def neighbours(X, ids, tab, tb, ws):
    """Every live robot's robot–robot sum into ``ws.acc`` (canonical order); returns ok.

    Without avoidance the robots are only copied in their order (the sums stay 0); else the
    cell list of side ``tb.rc`` (infinite for exact sums and for small swarms: one cell,
    every pair screened; :func:`~swarmfield.neighbors.cells.cell_side`).
    """
    dim = tb.dim
    if not tb.avoid_on:
        return cells.load_unsorted(X, dim, ids, tab, ws)
    side = cells.cell_side(tb.rc, ids.size)
    ok, dense, nx, ny, nz, mask = cells.build(X, dim, ids, tab, side, ws)
    if ok and ids.size >= 2:
        sweep.sweep(av.avoidance_pair_eq11, av.avoidance_lane_eq11, tb.avoid, dense, dim == 3, nx,
                    ny, nz, mask, tb.rc * tb.rc, ws)  # fmt: skip
    return ok


@stage
def _gather(x0, act, group):
    """The live rows of x0 in the order of ``act``: X (m, k), their rows and groups."""
    m = act.size
    X = np.empty((m, x0.shape[1]))
    grp = np.empty(m, dtype=np.int64)
    for t in range(m):
        for c in range(x0.shape[1]):
            X[t, c] = x0[act[t], c]
        grp[t] = group[act[t]]
    return X, act.copy(), grp


@stage
def _scatter(x0, alive, X, ids, near_live, clear_live, tb):
    """The state (N, k) and diagnostics (N,) by row: live robots from X (rows ``ids``), lost
    ones as they were (diagnostics inf; :func:`lost_clearance` gives their obstacle
    clearance, compiled only for a swarm that has lost robots and obstacles)."""
    big = x0.shape[0]
    x = x0.copy()
    near = np.full(big, math.inf)
    clear = np.full(big, math.inf)
    for u in range(ids.size):
        i = ids[u]
        for c in range(x0.shape[1]):
            x[i, c] = X[u, c]
        near[i] = near_live[u]
        clear[i] = clear_live[u]
    return x, near, clear


@driver
def lost_clearance(x0, alive, tb, clear):
    """clear[i] ← the clearance (ft) of lost robot i to the nearest obstacle surface."""
    for i in range(x0.shape[0]):
        if not alive[i]:
            row = load_row(x0, i, tb.cmap)
            clear[i] = av.obstacles_eq11(row[0], row[1], row[2], tb.oc, tb.orad,
                                         tb.avoid[0])[3]  # fmt: skip


@inline
def _commit(ws, ids, grp):
    """After a step: the canonical order becomes the internal one."""
    for u in range(ids.size):
        ids[u] = ws.sid[u]
        grp[u] = ws.stab[u]


@driver
def kernel_serial(x0, alive, act, group, n, R, tb):
    """Advance the state x0 (N, k) by up to n steps on one thread.

    ``act`` holds the rows of the live robots, in any order (the order the robots are kept in
    until the first cell list sorts them: the results do not depend on it, the time does),
    ``group`` (N,) every robot's group, ``R`` the reference per step (K, 10) with K = 1 for a
    fixed reference, ``tb`` the :class:`~swarmfield.compiled.plan.Tables`. Returns (x,
    nearest, clearance, done, status, order): the state after ``done`` steps, the diagnostics
    of the last step's command, STATUS_OK, STATUS_NONFINITE (the last step made a live row
    non-finite; stopped there) or STATUS_BAD_POSITION (a live position not finite or beyond
    MAX_COORD; no step taken), and the live rows in the order they were kept in at the end
    (the last cell list's canonical order: as ``act`` of the next call, it spares that call's
    first sort most of its work).
    """
    m = act.size
    X, ids, grp = _gather(x0, act, group)
    XN = np.empty_like(X)
    ws = cells.workspace(m)
    near = np.full(m, math.inf)
    clear = np.full(m, math.inf)
    done = 0
    status = STATUS_OK
    for s in range(n):
        k = s if R.shape[0] > 1 else 0
        if not neighbours(X, ids, grp, tb, ws):
            status = STATUS_BAD_POSITION
            break
        bad, _, _ = lanes.rows_part(0, m, X, ws, reference_at(R, k), tb, XN, near, clear,
                                    np.bool_(False), ws.sp)  # fmt: skip
        X, XN = XN, X
        _commit(ws, ids, grp)
        done += 1
        if bad:
            status = STATUS_NONFINITE
            break
    x, near_all, clear_all = _scatter(x0, alive, X, ids, near, clear, tb)
    return x, near_all, clear_all, done, status, ids


@inline
def _commit_listed(ws, ids, grp):
    """After a step with the neighbour list: the canonical order becomes the internal one,
    and the canonical slots map to themselves until the next build."""
    _commit(ws, ids, grp)
    for u in range(ids.size):
        ws.order[u] = u


@inline
def _ref_rows(ref0, act, rl):
    """The build positions (m, 3) of the live rows ``act`` from ref0 (N, 4), and whether each
    is finite with list radius rl (ft) in column 3: then the list is rebuilt from them."""
    m = act.size
    P = np.empty((m, 3))
    ok = m > 0
    for t in range(m):
        i = act[t]
        for c in range(3):
            P[t, c] = ref0[i, c]
            ok &= math.isfinite(ref0[i, c])
        ok &= ref0[i, 3] == rl
    return P, ok


@inline
def _list_start(ref0, act, ids, grp, tb, rl, ws, start, partner, ref):
    """A call's start with the neighbour list: the list rebuilt from the build positions in
    ref0 where they hold every live row at radius rl (:func:`_ref_rows`). Returns (listed,
    nx, ny, nz, partner)."""
    P0, listed = _ref_rows(ref0, act, rl)
    nx = ny = nz = 1
    if listed:
        _, _, nx, ny, nz, _, partner, listed = _list_build(P0, ids, grp, tb, rl, ws, start,
                                                           partner, ref)  # fmt: skip
    return listed, nx, ny, nz, partner


@inline
def _list_build(P, ids, grp, tb, rl, ws, start, partner, ref):
    """The cell list of side rl (ft) over positions P and, where its layout is dense, the
    neighbour list within rl. Returns (ok, dense, nx, ny, nz, mask, partner, listed): listed
    False where the layout is hashed (then the step sweeps these cells) or too packed for a
    list (:func:`_cells_at`)."""
    ok, dense, nx, ny, nz, mask, listed = _cells_at(P, ids, grp, tb, rl, ws)
    if listed:
        partner, _ = verlet.listing(tb.dim == 3, nx, ny, nz, rl * rl, ws, start, partner, ref)
    return ok, dense, nx, ny, nz, mask, partner, listed


@inline
def _cells_at(P, ids, grp, tb, rl, ws):
    """The cell list of side rl (ft) over positions P, and whether to list it (a dense layout
    that :func:`~swarmfield.neighbors.verlet.fits`): (ok, dense, nx, ny, nz, mask, listed).
    A swarm too packed for a list gets the cell list a step without one has instead (side
    r_c: :func:`.cells.cell_side`), so its step is that step, bit for bit."""
    ok, dense, nx, ny, nz, mask = cells.build(P, tb.dim, ids, grp, rl, ws)
    listed = ok and dense and verlet.fits(tb.dim == 3, nx, ny, nz, ws)
    if ok and dense and not listed:
        side = cells.cell_side(tb.rc, ids.size)
        ok, dense, nx, ny, nz, mask = cells.build(P, tb.dim, ids, grp, side, ws)
    return ok, dense, nx, ny, nz, mask, listed


@inline
def _list_begin(X, ids, grp, tb, rl, skin, ws, start, partner, ref, listed, nx, ny, nz, loaded,
                inside, worst):  # fmt: skip
    """A step's start with the neighbour list: the positions into its slots while no robot
    has moved half the skin (ft) since it was built, else a new build. ``loaded``: the last
    step's per-robot pass has put them there already (within bounds: ``inside``; the largest
    squared move since the build: ``worst``). Returns (ok, dense, nx, ny, nz, mask, partner,
    listed, kept): listed False where the cell layout came out hashed or the list too long
    (then the cells of side rl are swept directly), kept True where the list held."""
    if listed:
        if not loaded:
            inside, worst = verlet.load(0, ids.size, X, tb.dim, ws, ref)
        if inside and verlet.stays(worst, skin):
            return True, True, nx, ny, nz, 0, partner, True, True
    ok, dense, nx, ny, nz, mask, partner, listed = _list_build(X, ids, grp, tb, rl, ws, start,
                                                               partner, ref)  # fmt: skip
    return ok, dense, nx, ny, nz, mask, partner, listed, False


@inline
def _ref_out(big, ws, ref, rl, listed):
    """The build positions and list radius by row (N, 4), NaN where no list holds a row."""
    out = np.full((big, 4), np.nan)
    if listed:
        for u in range(ws.sid.size):
            i = ws.sid[u]
            out[i, 0] = ref[u, 0]
            out[i, 1] = ref[u, 1]
            out[i, 2] = ref[u, 2]
            out[i, 3] = rl
    return out


@driver
def kernel_listed(x0, alive, act, group, n, R, tb, ref0, skin, ws, start, partner, ref, kept,
                  nx, ny, nz):  # fmt: skip
    """:func:`kernel_serial` with the neighbour list of skin ``skin`` (ft; > 0, with
    avoidance and a finite cut-off): the pairs come from a list of the pairs within
    r_c + skin, built again only when a robot has moved half the skin
    (:mod:`swarmfield.neighbors.verlet`).

    ``ref0`` (N, 4) holds each row's position at the list's last build and its radius r_c +
    skin (NaN: none): where it holds every live row at this radius, the list is first rebuilt
    from those positions, so a run split into calls adds every robot's terms in the same
    order as one call. ``ws``, ``start``, ``partner``, ``ref`` are the workspace and the
    list's arrays (:func:`new_workspace`, :func:`new_list`); with ``kept`` they hold the list
    that the build from ref0 would give, as the last call left it (``act`` in its canonical
    order, cell layout nx × ny × nz), and no build is needed. Returns kernel_serial's tuple,
    the new ``ref`` (N, 4), and the list's (partner, listed, nx, ny, nz).
    """
    m = act.size
    X, ids, grp = _gather(x0, act, group)
    XN = np.empty_like(X)
    near = np.full(m, math.inf)
    clear = np.full(m, math.inf)
    rl = tb.rc + skin
    rc2 = tb.rc * tb.rc
    three = tb.dim == 3
    listed = kept
    if not kept:
        listed, nx, ny, nz, partner = _list_start(ref0, act, ids, grp, tb, rl, ws, start, partner,
                                                  ref)  # fmt: skip
    done = 0
    status = STATUS_OK
    loaded = False  # the slots hold this step's positions (the last step's pass loaded them)
    inside = True
    worst = 0.0
    for s in range(n):
        k = s if R.shape[0] > 1 else 0
        ok, dense, nx, ny, nz, mask, partner, listed, kept = _list_begin(
            X, ids, grp, tb, rl, skin, ws, start, partner, ref, listed, nx, ny, nz, loaded,
            inside, worst
        )  # fmt: skip
        if not ok:
            status = STATUS_BAD_POSITION
            break
        if listed:
            verlet.list_sweep(av.avoidance_pair_eq11, av.avoidance_lane_eq11, tb.avoid, three,
                              nx, ny, nz, rc2, ws, start, partner)  # fmt: skip
        elif m >= 2:
            sweep.sweep(av.avoidance_pair_eq11, av.avoidance_lane_eq11, tb.avoid, dense, three,
                        nx, ny, nz, mask, rc2, ws)  # fmt: skip
        bad, inside, worst = lanes.rows_part(0, m, X, ws, reference_at(R, k), tb, XN, near, clear,
                                             np.bool_(listed), ref)  # fmt: skip
        loaded = listed
        X, XN = XN, X
        if s == 0 or not kept:  # else the canonical order is already the internal one
            _commit_listed(ws, ids, grp)
        done += 1
        if bad:
            status = STATUS_NONFINITE
            break
    x, near_all, clear_all = _scatter(x0, alive, X, ids, near, clear, tb)
    out = _ref_out(x0.shape[0], ws, ref, rl, listed)
    return x, near_all, clear_all, done, status, ids, out, partner, listed, nx, ny, nz


@driver
def evaluate(P, alive, group, R, tb, out, near_all, clear_all):
    """Every term of eq. (15)/(16) at positions P (N, d) without stepping: out (7, N, 3).

    Live robots exert and feel the robot–robot term; the others (probes, lost robots) feel
    every other term. Returns False when a live position is not finite or too large.
    """
    n = P.shape[0]
    dim = P.shape[1]
    act = np.flatnonzero(alive)
    m = act.size
    X = np.empty((m, dim))
    ids = np.empty(m, dtype=np.int64)
    grp = np.empty(m, dtype=np.int64)
    for t in range(m):
        for c in range(dim):
            X[t, c] = P[act[t], c]
        ids[t] = act[t]
        grp[t] = group[act[t]]
    ws = cells.workspace(m)
    if not neighbours(X, ids, grp, tb, ws):
        return False
    rob = np.zeros((n, 3))
    ref = reference_at(R, 0)
    for u in range(m):
        i = ws.sid[u]
        rob[i, 0] = ws.acc[u, 0]
        rob[i, 1] = ws.acc[u, 1]
        rob[i, 2] = ws.acc[u, 2]
        near_all[i] = fm.sqrt(ws.acc[u, 3])
    for i in range(n):
        g = group[i]
        pz = P[i, 2] if dim == 3 else 0.0
        out_, perp, inner, plane, robots, obstacles, attract, clearance = command_terms_eq15_16(
            P[i, 0], P[i, 1], pz, ref, tb.form[g], tb.avoid[g], tb.attract[0],
            (rob[i, 0], rob[i, 1], rob[i, 2]), tb.oc, tb.orad,
        )  # fmt: skip
        terms = (out_, perp, inner, plane, robots, obstacles, attract)
        for j in range(7):
            out[j, i, 0] = terms[j][0]
            out[j, i, 1] = terms[j][1]
            out[j, i, 2] = terms[j][2]
        clear_all[i] = clearance
    return True


__all__ = [
    "STATUS_BAD_POSITION",
    "STATUS_NONFINITE",
    "STATUS_OK",
    "evaluate",
    "kernel_listed",
    "kernel_serial",
]
