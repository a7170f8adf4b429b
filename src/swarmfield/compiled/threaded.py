"""The threaded driver of the fused step: each step's parts as work items on a thread pool.

For a large swarm one step costs milliseconds, so a Python loop over the steps costs nothing
measurable; within a step the compiled parts (:mod:`.parts`) release the GIL and run on
``workers`` threads: the calling thread and ``workers − 1`` pool threads, each taking the
next work item of a part when it finishes one (:func:`_share`):

1. :func:`parts.build` (one work item, on the calling thread): the cell list and the
   canonical order;
2. the neighbour sweep: dense layout, the even cell layers split into work items of nearly
   equal numbers of robots, then the odd ones; hashed layout, chunks of robots;
3. :func:`parts.rows`: the command and vehicle step, robots split into work items.

With the neighbour list (:func:`loop.kernel_listed`), part 1 is nothing while the list
holds (the last step's part 3, :func:`parts.rows_listed`, has put the positions into the
list's slots; on a call's first step :func:`parts.list_load` does, robots split into work
items), else a build: :func:`parts.list_cells` (one work item), then :func:`_listing` (the
layers listed in parts, the parts joined); part 2 sweeps the list's layers as the cells'
(:func:`parts.list_part`); part 3 is :func:`parts.rows_listed`.

Every item writes disjoint rows, and every robot's terms are added in an order fixed by the
positions and rows alone (with the list: by the positions at its build), so the result is
bitwise that of :func:`loop.kernel_serial` (:func:`loop.kernel_listed`), whatever the number of
threads or the split of the work (which follows where the robots are).
"""

from __future__ import annotations

import itertools
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from swarmfield.compiled import loop, parts
from swarmfield.neighbors import sweep, verlet

#: Work items per worker thread and part of a step (several, for load balance).
ITEMS_PER_WORKER = 2


def _splits(total: int, parts: int) -> list[tuple[int, int]]:
    """``total`` tasks cut into at most ``parts`` contiguous, nearly equal ranges."""
    parts = max(1, min(parts, total))
    edges = [total * j // parts for j in range(parts + 1)]
    return [(edges[j], edges[j + 1]) for j in range(parts) if edges[j + 1] > edges[j]]


def _layer_splits(
    starts: np.ndarray, per_layer: int, layers: int, phase: int, parts: int, stride: int = 2
) -> list[tuple[int, int]]:
    """The layers stride·t + phase of a dense sweep (stride 2: one phase; 1: every layer) cut
    into at most ``parts`` contiguous ranges of t holding nearly equal numbers of robots
    (``starts``: the cell list's bucket starts; a layer is ``per_layer`` cells). A swarm is
    seldom uniform over its bounding box (a disc is dense in its middle rows), so equal
    numbers of layers would leave one thread waiting."""
    edges = starts[np.arange(layers + 1) * per_layer]
    load = np.diff(edges)[phase::stride].astype(np.float64) + 1.0  # + 1: a layer costs a little
    total = load.size
    parts = max(1, min(parts, total))
    cum = np.concatenate(([0.0], np.cumsum(load)))
    want = cum[-1] * np.arange(1, parts) / parts
    cuts = np.clip(np.searchsorted(cum, want), 1, total)  # the edge nearest each wanted load
    cuts -= (want - cum[cuts - 1]) < (cum[cuts] - want)
    bounds = [0, *sorted(set(int(c) for c in cuts) - {0, total}), total]
    return [(bounds[j], bounds[j + 1]) for j in range(len(bounds) - 1) if bounds[j + 1] > bounds[j]]


def _listing(pool, helpers, mem, nx, ny, nz, tb, rl, ws, start, partner, lref) -> np.ndarray:
    """A build of the neighbour list after its cell list, on threads: the cell layers cut into
    ``len(mem)`` ranges of nearly equal numbers of robots, each listed into a part of its own
    (``mem``: the parts' arrays, kept from one build to the next), then the parts joined in
    cell order, which is the list the serial build makes. Returns the partner array (a larger
    one where it had too little room)."""
    three = tb.dim == 3
    per = nx * ny if three else nx
    layers = nz if three else ny
    splits = _layer_splits(ws.starts, per, layers, 0, len(mem), 1)
    cuts = [(t0 * per, t1 * per) for t0, t1 in splits]
    pieces = _share(pool, helpers, parts.list_some,
                   [(nx, ny, nz, tb, rl, ws, c0, c1, start, mem[j])
                    for j, (c0, c1) in enumerate(cuts)])  # fmt: skip
    mem[: len(pieces)] = [p for p, _ in pieces]
    counts = [int(e) for _, e in pieces]
    total = sum(counts)
    if partner.size < total:
        partner = np.empty(total + total // 4, dtype=verlet.PARTNER)
    offs = np.cumsum([0, *counts])
    starts = ws.starts
    _share(pool, helpers, parts.list_join,
           [(p, e, int(off), int(starts[c0]), int(starts[c1]), start, partner, ws, lref)
            for (p, e), off, (c0, c1) in zip(pieces, offs[:-1], cuts, strict=True)])  # fmt: skip
    start[start.size - 1] = total
    return partner


def _share(pool: ThreadPoolExecutor, helpers: int, fn, argsets: list[tuple]) -> list:
    """``fn(*a)`` for each ``a`` of ``argsets``, on the calling thread and up to ``helpers``
    pool threads, each taking the next item when it finishes one; the results in the order of
    ``argsets``. The calling thread works instead of waiting: a step's parts are a few
    milliseconds at 10⁴ robots, and each wake-up of a pool thread costs tens of µs."""
    results: list = [None] * len(argsets)
    todo = itertools.count()

    def work() -> None:
        while (i := next(todo)) < len(argsets):  # next() on a count is atomic under the GIL
            results[i] = fn(*argsets[i])

    jobs = [pool.submit(work) for _ in range(min(helpers, len(argsets) - 1))]
    work()
    for j in jobs:
        j.result()
    return results


def run(args: tuple, workers: int, listing: tuple | None = None) -> tuple:
    """:func:`loop.kernel_serial` (same arguments, same result) on ``workers`` threads; with
    ``listing`` = the last arguments of :func:`loop.kernel_listed` (ref0, skin, ws, start,
    partner, ref, kept, nx, ny, nz), that kernel (same result)."""
    x0, alive, act, group, n, ref, tb = args
    m = act.size
    X, ids, grp = parts.gather(x0, act, group)
    XN = np.empty_like(X)
    items = workers * ITEMS_PER_WORKER
    listed = False
    if listing is None:
        ws = parts.new_workspace(m)
    else:
        ref0, skin, ws, start, partner, lref, listed, nx, ny, nz = listing
        rl = tb.rc + skin
        room = verlet.FIRST_ROOM * (m // items + 1) + sweep.BUFFER
        mem = [np.empty(room, dtype=verlet.PARTNER) for _ in range(items)]  # the parts of a build
        if not listed:
            listed, nx, ny, nz, partner = parts.list_start(ref0, act, ids, grp, tb, rl, ws, start,
                                                          partner, lref)  # fmt: skip
    near = np.full(m, math.inf)
    clear = np.full(m, math.inf)
    robot_items = _splits(m, items)
    chunk_items = _splits(int(sweep.chunk_tasks(m)), items)
    done = 0
    status = loop.STATUS_OK
    three = tb.dim == 3
    loaded = False  # with the list: the last step's rows loaded this step's slots
    inside, worst = True, 0.0

    helpers = max(workers - 1, 0)  # pool threads besides the calling one
    with ThreadPoolExecutor(max_workers=max(helpers, 1), thread_name_prefix="swarmfield") as pool:
        for s in range(n):
            k = s if ref.shape[0] > 1 else 0
            if listing is None:  # one work item each
                ok, dense, nx, ny, nz, mask = parts.build(X, ids, grp, tb, ws)
            else:  # the positions into the list's slots, on threads; a build where needed
                keep = False
                if listed:
                    if not loaded:
                        jobs = [(lo, hi, X, tb, ws, lref) for lo, hi in robot_items]
                        got = _share(pool, helpers, parts.list_load, jobs)
                        inside, worst = all(g[0] for g in got), max(g[1] for g in got)
                    keep = inside and verlet.stays(worst, skin)
                if keep:
                    ok = dense = True
                else:
                    ok, dense, nx, ny, nz, mask, listed = parts.list_cells(X, ids, grp, tb, rl, ws)
                    if listed:
                        partner = _listing(pool, helpers, mem, nx, ny, nz, tb, rl, ws, start,
                                           partner, lref)  # fmt: skip
            if not ok:
                status = loop.STATUS_BAD_POSITION
                break
            if tb.avoid_on and m >= 2:
                if dense:
                    layers = nz if three else ny
                    per_layer = nx * ny if three else nx
                    for phase in (0, 1):
                        ranges = _layer_splits(ws.starts, per_layer, layers, phase, items)
                        if listed:
                            jobs = [(phase, t0, t1, nx, ny, tb, ws, start, partner)
                                    for t0, t1 in ranges]  # fmt: skip
                            _share(pool, helpers, parts.list_part, jobs)
                        else:
                            jobs = [(phase, t0, t1, nx, ny, nz, tb, ws) for t0, t1 in ranges]
                            _share(pool, helpers, parts.dense_part, jobs)
                else:
                    _share(pool, helpers, parts.hashed_part,
                           [(c0, c1, mask, tb, ws) for c0, c1 in chunk_items])  # fmt: skip
            if listed:  # (never without the list) and the next step's slots
                got = _share(pool, helpers, parts.rows_listed,
                             [(lo, hi, X, ws, ref, k, tb, XN, near, clear, lref)
                              for lo, hi in robot_items])  # fmt: skip
                bad = sum(g[0] for g in got)
                inside, worst = all(g[1] for g in got), max(g[2] for g in got)
                loaded = True
            else:
                bad = sum(
                    _share(pool, helpers, parts.rows,
                           [(lo, hi, X, ws, ref, k, tb, XN, near, clear) for lo, hi in robot_items])
                )  # fmt: skip
                loaded = False
            X, XN = XN, X
            if listing is None:
                parts.commit(ws, ids, grp)
            elif s == 0 or not keep:  # else the canonical order is already the internal one
                parts.commit_listed(ws, ids, grp)
            done += 1
            if bad:
                status = loop.STATUS_NONFINITE
                break
    x, near_all, clear_all = parts.scatter(x0, alive, X, ids, near, clear, tb)
    if listing is None:
        return x, near_all, clear_all, done, status, ids
    out = parts.ref_out(x0.shape[0], ws, lref, rl, listed)
    return x, near_all, clear_all, done, status, ids, out, partner, listed, nx, ny, nz
