"""The threaded driver of the fused step: each step's parts as work items on a thread pool.

For a large swarm one step costs milliseconds, so a Python loop over the steps costs nothing
measurable; within a step the compiled parts (:mod:`.loop`) release the GIL and run on
``workers`` threads:

1. :func:`loop.build` (one work item): the cell list and the canonical order;
2. the neighbour sweep: dense layout, the even cell rows split into work items, then the odd
   rows; hashed layout, chunks of robots;
3. :func:`loop.rows`: the command and vehicle step, robots split into work items.

The split of the work is fixed by the problem size alone and every item writes disjoint rows,
so the result is bitwise that of :func:`loop.kernel_serial`, whatever the number of threads.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from swarmfield.compiled import cells, loop
from swarmfield.compiled.cells import A_ON

#: Work items per worker thread and part of a step (several, for load balance).
ITEMS_PER_WORKER = 2


def _splits(total: int, parts: int) -> list[tuple[int, int]]:
    """``total`` tasks cut into at most ``parts`` contiguous, nearly equal ranges."""
    parts = max(1, min(parts, total))
    edges = [total * j // parts for j in range(parts + 1)]
    return [(edges[j], edges[j + 1]) for j in range(parts) if edges[j + 1] > edges[j]]


def run(args: tuple, workers: int) -> tuple:
    """:func:`loop.kernel_serial` (same arguments, same result) on ``workers`` threads."""
    x0, alive, act, n, ref, fv, av, tv, vv, oc, orad = args
    m = act.size
    X, ids, order = loop.gather(x0, act)
    XN = np.empty_like(X)
    sid = ids.copy()
    cl = np.empty((m, 2), dtype=np.int64)
    key = np.empty(m, dtype=np.int64)
    sp = np.empty((m, 2))
    starts = np.empty(4 * m + 66, dtype=np.int64)
    acc = np.zeros((m, 3))
    near = np.full(m, math.inf)
    clear = np.full(m, math.inf)
    items = workers * ITEMS_PER_WORKER
    robot_items = _splits(m, items)
    done = 0
    status = loop.STATUS_OK

    def wait(jobs):
        jobs = list(jobs)  # submit them all before waiting for any
        return [j.result() for j in jobs]

    with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="swarmfield") as pool:
        for s in range(n):
            k = s if ref.shape[0] > 1 else 0
            if av[A_ON] != 0.0:
                ok, dense, nx, ny, mask = pool.submit(
                    loop.build, X, ids, av, cl, key, order, sp, sid, starts, acc
                ).result()
                if not ok:
                    status = loop.STATUS_BAD_POSITION
                    break
                if m >= 2 and dense:
                    for phase in (0, 1):
                        wait(
                            pool.submit(
                                loop.dense_rows, phase, t0, t1, sp, sid, starts, nx, ny, av, acc
                            )
                            for t0, t1 in _splits(cells.dense_tasks(ny, phase), items)
                        )
                elif m >= 2:
                    wait(
                        pool.submit(
                            loop.hashed_chunks, c0, c1, sp, sid, cl, order, starts, mask, av, acc
                        )
                        for c0, c1 in _splits(cells.hashed_tasks(m), items)
                    )
            bad = sum(
                wait(
                    pool.submit(
                        loop.rows,
                        lo,
                        hi,
                        X,
                        order,
                        acc,
                        ref,
                        k,
                        fv,
                        av,
                        tv,
                        vv,
                        oc,
                        orad,
                        XN,
                        near,
                        clear,
                    )  # fmt: skip
                    for lo, hi in robot_items
                )
            )
            X, XN = XN, X
            ids, sid = sid, ids
            done += 1
            if bad:
                status = loop.STATUS_NONFINITE
                break
    x, near_all, clear_all = loop.scatter(x0, alive, X, ids, near, clear, oc, orad, av)
    return x, near_all, clear_all, done, status
