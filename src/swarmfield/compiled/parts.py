"""The threaded driver's parts of the fused step: each one compiled entry point that releases
the GIL, run as a work item by :mod:`.threaded`.

They are the pieces of :func:`.loop.kernel_serial` and :func:`.loop.kernel_listed` (the same
compiled helpers, so the threaded step is bitwise the serial one): the start of a call
(:func:`gather`, :func:`new_workspace`, :func:`new_list`, :func:`ref_rows`); a step's parts
taken as work items in turn (:func:`dense_items`, :func:`hashed_items`, :func:`list_items`,
:func:`rows_items`, waited for with :func:`items_done`); the cell list (:func:`build`) or the
neighbour list's start and build (:func:`list_load`, :func:`list_cells`, :func:`list_offsets`,
:func:`list_some`); the step's end (:func:`commit`, :func:`commit_listed`); and the call's
(:func:`ref_out`, :func:`scatter`). :func:`rows`, :func:`list_part` and :func:`list_rebuild`
(one range, or the list's build on one thread, as the serial kernel builds it) are for the
benchmarks and tests that time or check the parts.
"""

from __future__ import annotations

import numpy as np

from swarmfield._atomic import fetch_add, load
from swarmfield._jit import driver
from swarmfield.compiled import lanes
from swarmfield.compiled.loop import (
    _cells_at,
    _commit,
    _commit_listed,
    _gather,
    _list_build,
    _ref_out,
    _ref_rows,
    _scatter,
)
from swarmfield.fields import avoidance as av
from swarmfield.fields.command import reference_at
from swarmfield.neighbors import cells, sweep, verlet


@driver
def gather(x0, act, group):
    """Threaded driver, start: the live robots' states, rows and groups."""
    return _gather(x0, act, group)


@driver
def new_workspace(m):
    """Threaded driver: the cell-list workspace for m robots."""
    return cells.workspace(m)


@driver
def build(X, ids, grp, tb, ws):
    """Threaded driver, step part 1: the cell list (or the plain copy for all pairs / no
    avoidance); returns (ok, dense, nx, ny, nz, mask)."""
    if not tb.avoid_on:
        return cells.load_unsorted(X, tb.dim, ids, grp, ws), True, 1, 1, 1, 0
    return cells.build(X, tb.dim, ids, grp, cells.cell_side(tb.rc, ids.size), ws)


@driver
def rows(lo, hi, X, ws, R, k, tb, XN, near, clear):
    """The per-robot pass: command and vehicle step of the live robots lo … hi − 1 in
    canonical order, under the reference of step k (:func:`.lanes.rows_part`).

    Robot u reads its state X[order[u]] (internal order), its group ``ws.stab[u]`` and its
    robot–robot sum ``ws.acc[u]``, and writes its new state XN[u] and its diagnostics near[u]
    (ft to the nearest neighbour within the cut-off), clear[u] (ft to the nearest obstacle
    surface): XN is in canonical order, the next step's internal order. Returns how many new
    states are not finite.
    """
    return lanes.rows_part(lo, hi, X, ws, reference_at(R, k), tb, XN, near, clear,
                           np.bool_(False), ws.sp)[0]  # fmt: skip


@driver
def dense_items(bounds, ctl, phase, nx, ny, nz, tb, ws):
    """The sweep's layers 2t + phase of the dense layout for t of each item taken in turn."""
    i = fetch_add(ctl, 0, 1)
    while i < bounds.size - 1:
        sweep.dense_layers(av.avoidance_pair_eq11, av.avoidance_lane_eq11, tb.avoid, phase,
                           bounds[i], bounds[i + 1], tb.dim == 3, nx, ny, nz, tb.rc * tb.rc,
                           ws)  # fmt: skip
        fetch_add(ctl, 1, 1)
        i = fetch_add(ctl, 0, 1)


@driver
def hashed_items(bounds, ctl, mask, tb, ws):
    """The sweep's chunks of the hashed layout of each item taken in turn."""
    i = fetch_add(ctl, 0, 1)
    while i < bounds.size - 1:
        sweep.hashed_chunks(av.avoidance_pair_eq11, tb.avoid, bounds[i], bounds[i + 1],
                            tb.dim == 3, mask, tb.rc * tb.rc, ws)  # fmt: skip
        fetch_add(ctl, 1, 1)
        i = fetch_add(ctl, 0, 1)


@driver
def list_items(bounds, ctl, phase, nx, ny, tb, ws, start, partner):
    """:func:`list_part` of the layers of each item taken in turn."""
    i = fetch_add(ctl, 0, 1)
    while i < bounds.size - 1:
        verlet.list_layers(av.avoidance_pair_eq11, av.avoidance_lane_eq11, tb.avoid, phase,
                           bounds[i], bounds[i + 1], tb.dim == 3, nx, ny, tb.rc * tb.rc, ws,
                           start, partner)  # fmt: skip
        fetch_add(ctl, 1, 1)
        i = fetch_add(ctl, 0, 1)


@driver
def rows_items(bounds, ctl, X, ws, R, k, tb, XN, near, clear, pre, built, out):
    """:func:`rows` of each item taken in turn, item i's (bad, inside, worst) into out[i];
    with ``pre`` (a step with the neighbour list) each new position also loaded into its slot
    for the next step (``built``: the list's build positions; :func:`.lanes.batch`)."""
    ref = reference_at(R, k)
    i = fetch_add(ctl, 0, 1)
    while i < bounds.size - 1:
        bad, inside, worst = lanes.rows_part(bounds[i], bounds[i + 1], X, ws, ref, tb, XN, near,
                                             clear, pre, built)  # fmt: skip
        out[i, 0] = bad
        out[i, 1] = 1.0 if inside else 0.0
        out[i, 2] = worst
        fetch_add(ctl, 1, 1)
        i = fetch_add(ctl, 0, 1)


@driver
def items_done(ctl, k, spins):
    """Whether the k items are all done (ctl[1]), waiting for them up to ``spins`` reads of
    the count (the caller looks at its pool threads between waits)."""
    for _ in range(spins):
        if load(ctl, 1) >= k:
            return True
    return load(ctl, 1) >= k


@driver
def commit(ws, ids, grp):
    """Threaded driver, end of a step: the canonical order becomes the internal one."""
    _commit(ws, ids, grp)


@driver
def new_list(m):
    """Threaded driver: the neighbour list's arrays for m robots (start, partner, ref)."""
    return verlet.new_list(m)


@driver
def ref_rows(ref0, act, rl):
    """Threaded driver, start with the neighbour list: the build positions of the live rows
    and whether the list is rebuilt from them (:func:`_ref_rows`); the threaded driver then
    builds it as a step does, on threads (the list :func:`.loop._list_start` builds)."""
    return _ref_rows(ref0, act, rl)


@driver
def list_load(lo, hi, X, tb, ws, ref):
    """Threaded driver, step part 1 with the neighbour list: canonical slots lo … hi − 1
    (:func:`swarmfield.neighbors.verlet.load`); returns (ok, worst)."""
    return verlet.load(lo, hi, X, tb.dim, ws, ref)


@driver
def list_cells(X, ids, grp, tb, rl, ws):
    """Threaded driver, a build of the neighbour list, part 1 (one work item): the cell list
    of side rl (ft), or of side r_c for a swarm too packed for a list; returns (ok, dense,
    nx, ny, nz, mask, listed) (:func:`_cells_at`)."""
    return _cells_at(X, ids, grp, tb, rl, ws)


@driver
def list_offsets(tb, nx, ny, nz, ws, cuts):
    """Threaded driver, a build of the neighbour list, part 2: for the dense cells cut at
    ``cuts`` (cell numbers, ascending) into parts, the first slot of each part after the most
    the parts before it can list (:func:`swarmfield.neighbors.verlet.room`; the last entry:
    the most of all) and the largest room of one cell in each part."""
    offs = np.zeros(cuts.size, dtype=np.int64)
    largest = np.zeros(cuts.size - 1, dtype=np.int64)
    for j in range(cuts.size - 1):
        total, largest[j] = verlet.room(tb.dim == 3, nx, ny, nz, ws, cuts[j], cuts[j + 1])
        offs[j + 1] = offs[j] + total
    return offs, largest


@driver
def list_some(nx, ny, nz, tb, rl, ws, c0, c1, start, partner, e, limit, ref, pairs, per):
    """Threaded driver, a build of the neighbour list, part 3: the partners of the robots of
    cells c0 … c1 − 1 into partner[e:limit], their build positions into ``ref``, the pairs of
    each of their layers into ``pairs``; −1 where they might not fit
    (:func:`swarmfield.neighbors.verlet.listing_part`)."""
    return verlet.listing_part(tb.dim == 3, nx, ny, nz, rl * rl, ws, c0, c1, start, partner, e,
                               limit, ref, pairs, per)  # fmt: skip


@driver
def list_rebuild(X, ids, grp, tb, rl, ws, start, partner, ref):
    """A build of the neighbour list on one thread (cells of side rl, then
    :func:`~swarmfield.neighbors.verlet.listing`), as :func:`kernel_listed` builds it: for the
    benchmarks and tests that time or check the parts (the threaded driver lists on threads)."""
    return _list_build(X, ids, grp, tb, rl, ws, start, partner, ref)


@driver
def list_part(phase, t0, t1, nx, ny, tb, ws, start, partner):
    """The sweep with the neighbour list: its layers 2t + phase, t0 ≤ t < t1."""
    verlet.list_layers(av.avoidance_pair_eq11, av.avoidance_lane_eq11, tb.avoid, phase, t0, t1,
                       tb.dim == 3, nx, ny, tb.rc * tb.rc, ws, start, partner)  # fmt: skip


@driver
def commit_listed(ws, ids, grp):
    """Threaded driver, end of a step with the neighbour list (:func:`_commit_listed`)."""
    _commit_listed(ws, ids, grp)


@driver
def ref_out(big, ws, ref, rl, listed):
    """Threaded driver, end with the neighbour list: the build positions by row (N, 4)."""
    return _ref_out(big, ws, ref, rl, listed)


@driver
def scatter(x0, alive, X, ids, near, clear, tb):
    """Threaded driver, end: state and diagnostics by row."""
    return _scatter(x0, alive, X, ids, near, clear, tb)


__all__ = [
    "build",
    "commit",
    "commit_listed",
    "dense_items",
    "hashed_items",
    "items_done",
    "list_items",
    "gather",
    "list_cells",
    "list_load",
    "list_offsets",
    "list_part",
    "list_rebuild",
    "list_some",
    "new_list",
    "new_workspace",
    "ref_out",
    "ref_rows",
    "rows",
    "rows_items",
    "scatter",
]
