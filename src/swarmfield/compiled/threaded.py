"""The threaded driver of the fused step: each step's parts as work items on a thread pool.

For a large swarm one step costs milliseconds, so a Python loop over the steps costs nothing
measurable; within a step the compiled parts (:mod:`.parts`) release the GIL and run on
``workers`` threads: the calling thread and ``workers − 1`` pool threads. The parts of every
step are cut into up to :data:`ITEMS_MAX` work items that the threads take in turn in
compiled code (:func:`_items`: an atomic counter, no GIL between items); the rarer parts of a
build are handed out by Python (:func:`_share`):

1. :func:`parts.build` (one work item, on the calling thread): the cell list and the
   canonical order;
2. the neighbour sweep: dense layout, the even cell layers split into work items of nearly
   equal numbers of robots, then the odd ones (:func:`parts.dense_items`); hashed layout,
   chunks of robots (:func:`parts.hashed_items`);
3. :func:`parts.rows_items`: the command and vehicle step, robots split into work items.

With the neighbour list (:func:`loop.kernel_listed`), part 1 is nothing while the list
holds (the last step's part 3 has put the positions into the list's slots; on a call's
first step :func:`parts.list_load` does, robots split into work items), else a build:
:func:`parts.list_cells` (one work item), then :func:`_listing` (the layers listed in
parts, each from a slot of its own in the one list); part 2 sweeps the list's layers as
the cells' (:func:`parts.list_items`). A call that resumes a list (the state's build
positions, :func:`parts.ref_rows`) builds it from them the same way.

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

#: Work items per worker thread of a build's parts (:func:`_share`; several, for balance).
ITEMS_PER_WORKER = 2
#: Work items of a step's part at most (:func:`_items`), and robots an item holds at least:
#: items of tens of µs, so that a thread started late or stalled by its host (a virtual
#: machine's) leaves the others little to wait for at the end of the part.
ITEMS_MAX = 64
ITEM_ROBOTS = 1024
#: Reads of the done count between looks at the pool threads, waiting for a part's last items.
SPINS = 1 << 16
#: A piece of a list's build gets room for the pairs its layers listed at the last build
#: plus 1/SLACK of them (:func:`_listing`).
SLACK = 16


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


def _listing(pool, helpers, pieces, nx, ny, nz, tb, rl, ws, start, partner, lref,
             last) -> np.ndarray:  # fmt: skip
    """A build of the neighbour list after its cell list, on threads: the cell layers cut into
    ``pieces`` ranges of nearly equal numbers of robots, each listed into the one partner array
    from a slot of its own, which gives each robot the partners the serial build gives it, in
    its order (the list is held once: no piece is copied).

    A piece's room: where ``last`` (the record of the last build, [grid, pairs of each layer],
    which the model keeps from call to call) holds the pairs its layers listed at a build on
    the same grid, those plus 1/:data:`SLACK`,
    plus the largest room one of its cells can need; else, or where a piece might not fit,
    the most its robots' candidates can take (:func:`parts.list_offsets`), several times the
    pairs. The robots move less than half the skin between builds, so their layers' pairs
    change little. Returns the partner array: a new one where it had too little room, or
    more than twice the room it needs (after a build with the most room: its pages of room
    between pieces are dropped)."""
    three = tb.dim == 3
    per = nx * ny if three else nx
    layers = nz if three else ny
    splits = _layer_splits(ws.starts, per, layers, 0, pieces, 1)
    cuts = np.array([splits[0][0] * per, *(t1 * per for _, t1 in splits)], dtype=np.int64)
    most, largest = parts.list_offsets(tb, nx, ny, nz, ws, cuts)
    pairs = np.zeros(layers, dtype=np.int64)
    tries = [most]
    grid, record = last  # (one step under the GIL: a model's record may be shared)
    if grid == (nx, ny, nz) and record.size == layers:
        per_layer = np.concatenate(([0], np.cumsum(record)))
        t = cuts // per
        listed = per_layer[t[1:]] - per_layer[t[:-1]]
        rooms = np.minimum(listed + listed // SLACK + largest + sweep.BUFFER, np.diff(most))
        tries.insert(0, np.concatenate(([0], np.cumsum(rooms))))
    for offs in tries:
        need = int(offs[-1])
        if partner.size < need or partner.size > 2 * need + sweep.BUFFER:
            partner = np.empty(need + need // SLACK + sweep.BUFFER, dtype=verlet.PARTNER)
        ends = _share(pool, helpers, parts.list_some,
                      [(nx, ny, nz, tb, rl, ws, int(cuts[j]), int(cuts[j + 1]), start, partner,
                        int(offs[j]), int(offs[j + 1]), lref, pairs, per)
                       for j in range(cuts.size - 1)])  # fmt: skip
        if min(ends) >= 0:
            break
    last[:] = [(nx, ny, nz), pairs]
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


def _items(pool: ThreadPoolExecutor, helpers: int, fn, bounds: np.ndarray, *args) -> None:
    """``fn(bounds, ctl, *args)`` (a part of :mod:`.parts` taken in items: ``parts.*_items``)
    on the calling thread and up to ``helpers`` pool threads, until every item of ``bounds`` is
    done. The threads take the items in turn in compiled code (an atomic counter in ``ctl``),
    so an item costs no trip through the GIL, and a pool thread that starts late takes fewer
    (or none: its call then finds them all taken). The calling thread waits for the last one
    spinning on the done count, looking at its pool threads in between (an exception raised
    in one is raised here)."""
    k = bounds.size - 1
    ctl = np.zeros(2, dtype=np.int64)
    jobs = [pool.submit(fn, bounds, ctl, *args) for _ in range(min(helpers, k - 1))]
    fn(bounds, ctl, *args)
    while not parts.items_done(ctl, k, SPINS):
        for j in jobs:
            if j.done():
                j.result()


def _edges(ranges: list[tuple[int, int]]) -> np.ndarray:
    """Contiguous (start, end) ranges as one bounds array (int64) for :func:`_items` (no
    ranges: no items)."""
    if not ranges:
        return np.zeros(1, dtype=np.int64)
    return np.array([ranges[0][0], *(b for _, b in ranges)], dtype=np.int64)


def run(args: tuple, workers: int, listing: tuple | None = None, last: list | None = None) -> tuple:
    """:func:`loop.kernel_serial` (same arguments, same result) on ``workers`` threads; with
    ``listing`` = the last arguments of :func:`loop.kernel_listed` (ref0, skin, ws, start,
    partner, ref, kept, nx, ny, nz), that kernel (same result). ``last``: the record of the
    list's last build that sizes the next one's parts (:func:`_listing`), kept by the caller
    from call to call (a hint only: any record gives the same result)."""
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
        if last is None:
            last = [None, None]  # the grid and pairs per layer of the last build
    near = np.full(m, math.inf)
    clear = np.full(m, math.inf)
    robot_items = _splits(m, items)
    many = min(ITEMS_MAX, max(workers, m // ITEM_ROBOTS))  # a step's parts: items taken in turn
    robot_bounds = _edges(_splits(m, many))
    chunk_bounds = _edges(_splits(int(sweep.chunk_tasks(m)), many))
    layer_bounds: list = []  # the sweep's items of each phase, for the cells of the last build
    per_item = np.empty((robot_bounds.size - 1, 3))  # (bad, inside, worst) of each rows item
    done = 0
    status = loop.STATUS_OK
    three = tb.dim == 3
    loaded = False  # with the list: the last step's rows loaded this step's slots
    inside, worst = True, 0.0

    helpers = max(workers - 1, 0)  # pool threads besides the calling one
    with ThreadPoolExecutor(max_workers=max(helpers, 1), thread_name_prefix="swarmfield") as pool:
        if listing is not None and not listed:  # the list from the state's build positions
            P0, listed = parts.ref_rows(ref0, act, rl)  # (loop._list_start, its parts on threads)
            if listed:
                _, _, nx, ny, nz, _, listed = parts.list_cells(P0, ids, grp, tb, rl, ws)
                del P0  # (the cells hold the positions now: 24 MB less at 10⁶ robots)
                if listed:
                    partner = _listing(pool, helpers, items, nx, ny, nz, tb, rl, ws, start,
                                       partner, lref, last)  # fmt: skip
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
                        partner = _listing(pool, helpers, items, nx, ny, nz, tb, rl, ws, start,
                                           partner, lref, last)  # fmt: skip
            if not ok:
                status = loop.STATUS_BAD_POSITION
                break
            if tb.avoid_on and m >= 2:
                if dense:
                    if listing is None or not keep or not layer_bounds:  # new cells
                        layers = nz if three else ny
                        per_layer = nx * ny if three else nx
                        layer_bounds = [
                            _edges(_layer_splits(ws.starts, per_layer, layers, phase, many))
                            for phase in (0, 1)
                        ]  # fmt: skip
                    for phase in (0, 1):
                        if listed:
                            _items(pool, helpers, parts.list_items, layer_bounds[phase], phase,
                                   nx, ny, tb, ws, start, partner)  # fmt: skip
                        else:
                            _items(pool, helpers, parts.dense_items, layer_bounds[phase], phase,
                                   nx, ny, nz, tb, ws)  # fmt: skip
                else:
                    _items(pool, helpers, parts.hashed_items, chunk_bounds, mask, tb, ws)
            _items(pool, helpers, parts.rows_items, robot_bounds, X, ws, ref, k, tb, XN, near,
                   clear, np.bool_(listed), lref if listed else ws.sp, per_item)  # fmt: skip
            bad = int(per_item[:, 0].sum())
            if listed:  # (never without the list) the next step's slots are loaded
                inside = bool(per_item[:, 1].all())
                worst = float(per_item[:, 2].max())
            loaded = listed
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
