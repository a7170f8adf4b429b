"""The threaded driver of the fused step: each step's parts as work items on a thread pool.

For a large swarm one step costs milliseconds, so a Python loop over the steps costs nothing
measurable; within a step the compiled parts (:mod:`.loop`) release the GIL and run on
``workers`` threads:

1. :func:`loop.build` (one work item): the cell list and the canonical order;
2. the neighbour sweep: dense layout, the even cell layers split into work items, then the odd
   ones; hashed layout, chunks of robots;
3. :func:`loop.rows`: the command and vehicle step, robots split into work items.

The split of the work is fixed by the problem size alone and every item writes disjoint rows,
so the result is bitwise that of :func:`loop.kernel_serial`, whatever the number of threads.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from swarmfield.compiled import loop
from swarmfield.neighbors import cells

#: Work items per worker thread and part of a step (several, for load balance).
ITEMS_PER_WORKER = 2


def _splits(total: int, parts: int) -> list[tuple[int, int]]:
    """``total`` tasks cut into at most ``parts`` contiguous, nearly equal ranges."""
    parts = max(1, min(parts, total))
    edges = [total * j // parts for j in range(parts + 1)]
    return [(edges[j], edges[j + 1]) for j in range(parts) if edges[j + 1] > edges[j]]


def run(args: tuple, workers: int) -> tuple:
    """:func:`loop.kernel_serial` (same arguments, same result) on ``workers`` threads."""
    x0, alive, act, group, n, ref, tb = args
    m = act.size
    X, ids, grp = loop.gather(x0, act, group)
    XN = np.empty_like(X)
    ws = loop.new_workspace(m)
    near = np.full(m, math.inf)
    clear = np.full(m, math.inf)
    items = workers * ITEMS_PER_WORKER
    robot_items = _splits(m, items)
    chunk_items = _splits(int(cells.chunk_tasks(m)), items)
    done = 0
    status = loop.STATUS_OK

    def wait(jobs):
        jobs = list(jobs)  # submit them all before waiting for any
        return [j.result() for j in jobs]

    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="swarmfield") as pool:
        for s in range(n):
            k = s if ref.shape[0] > 1 else 0
            ok, dense, nx, ny, nz, mask = pool.submit(loop.build, X, ids, grp, tb, ws).result()
            if not ok:
                status = loop.STATUS_BAD_POSITION
                break
            if tb.avoid_on and m >= 2:
                if dense:
                    layers = nz if tb.dim == 3 else ny
                    for phase in (0, 1):
                        wait(
                            pool.submit(loop.dense_part, phase, t0, t1, nx, ny, nz, tb, ws)
                            for t0, t1 in _splits(int(cells.layer_tasks(layers, phase)), items)
                        )
                else:
                    wait(
                        pool.submit(loop.hashed_part, c0, c1, mask, tb, ws)
                        for c0, c1 in chunk_items
                    )
            bad = sum(
                wait(
                    pool.submit(loop.rows, lo, hi, X, ws, ref, k, tb, XN, near, clear)
                    for lo, hi in robot_items
                )
            )
            X, XN = XN, X
            loop.commit(ws, ids, grp)
            done += 1
            if bad:
                status = loop.STATUS_NONFINITE
                break
    x, near_all, clear_all = loop.scatter(x0, alive, X, ids, near, clear, tb)
    return x, near_all, clear_all, done, status
