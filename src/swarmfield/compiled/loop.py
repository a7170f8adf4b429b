"""The fused step: command (eq. 15/16) and vehicle update of every robot, in compiled code.

Per step: the cell list (:mod:`.cells`) gives each active robot its robot–robot avoidance sum;
one pass over the rows (:func:`_rows`) then adds the formation, obstacle and attraction terms
(:mod:`.fields`), advances the vehicle (:mod:`.motion`) and checks the new row is finite. Lost
robots keep their row.

Two drivers, bitwise the same result:

- :func:`kernel_serial` loops over all n steps inside one compiled call (one thread);
- the threaded driver (:mod:`.threaded`) runs each step's parts (:func:`build`, then
  :func:`dense_rows` or :func:`hashed_chunks`, then :func:`rows`) as work items on a pool of
  Python threads; the parts release the GIL (``nogil=True``). Each work item writes only its
  own rows, and every robot receives its terms in an order fixed by the positions alone.

numba's own ``parallel=True``/``prange`` would do the same job, but compiling its parallel
loops cost ≈ 12 s more CPU on a cold cache (measured on the 2-core machine), and its static
split of the work suffers when the cores are shared; the pool hands out work items on demand.

Caching: the entry points are compiled with ``cache=True``; the helpers are compiled into
them. numba keys a cache entry on the entry point's own file only, so each is a closure over
a fingerprint of every source file compiled into it (numba hashes closure variables into the
key): editing any of them, or :mod:`swarmfield.neighbors.kernel`, recompiles instead of
loading stale machine code.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numba
import numpy as np
from numba.np.unsafe.ndarray import to_fixed_tuple

from swarmfield.compiled import cells, fields, motion
from swarmfield.compiled.cells import A_ON, A_RC
from swarmfield.compiled.fields import A_SIZE, F_SIZE, T_ON, T_SIZE
from swarmfield.compiled.motion import V_SIZE
from swarmfield.neighbors import kernel as neighbor_kernel

_jit = numba.njit(fastmath=False, cache=False)

# Columns of the per-step reference array R (K, 7), K = 1 (fixed) or n (one row per step).
R_CX, R_CY, R_HEADING, R_COS, R_SIN, R_AX, R_AY = range(7)

STATUS_OK, STATUS_NONFINITE, STATUS_BAD_POSITION = 0, 1, 2


@_jit
def _rows(lo, hi, X, order, acc, R, k, F, A, T, V, oc, orad, XN, near, clear):
    """Command and vehicle step of the live robots lo … hi − 1 in canonical order.

    Robot u reads its state X[order[u]] (internal order) and its avoidance sum acc[u], and
    writes its new state XN[u] and its diagnostics near[u], clear[u]: XN is in canonical
    order, the next step's internal order. Returns how many new states are not finite. One
    call per block of robots: array arguments are reference-counted per call, so a call per
    robot would cost more than its arithmetic (and contend across threads).
    """
    cx, cy, heading, ch, sh = R[k, R_CX], R[k, R_CY], R[k, R_HEADING], R[k, R_COS], R[k, R_SIN]
    tx, ty = R[k, R_AX], R[k, R_AY]
    avoid = A[A_ON] != 0.0
    attract = T[T_ON] != 0.0
    ncol = X.shape[1]
    bad = 0
    for u in range(lo, hi):
        t = order[u]
        px = X[t, 0]
        py = X[t, 1]
        fx, fy = fields.formation(px, py, cx, cy, heading, ch, sh, F)
        nearest = math.inf
        clearance = math.inf
        if avoid:
            fx += acc[u, 0]
            fy += acc[u, 1]
            nearest = math.sqrt(acc[u, 2])
            if orad.size:
                ox, oy, clearance = fields.obstacles(px, py, oc, orad, A, True)
                fx += ox
                fy += oy
        if attract:
            ax, ay = fields.attraction(px, py, tx, ty, T)
            fx += ax
            fy += ay
        row = (
            px,
            py,
            X[t, 2],
            X[t, 3],
            X[t, 4] if ncol > 4 else 0.0,
            X[t, 5] if ncol > 5 else 0.0,
            X[t, 6] if ncol > 6 else 0.0,
        )
        new = motion.vehicle_step(row, fx, fy, V)
        finite = True
        for c in range(ncol):
            XN[u, c] = new[c]
            finite &= math.isfinite(new[c])
        bad += not finite
        near[u] = nearest
        clear[u] = clearance
    return bad


@_jit
def _gather(x0, act):
    """The live rows of x0 in ascending row order: X (m, k), their rows, the identity order."""
    m = act.size
    X = np.empty((m, x0.shape[1]))
    for t in range(m):
        for c in range(x0.shape[1]):
            X[t, c] = x0[act[t], c]
    return X, act.copy(), np.arange(m)


@_jit
def _scatter(x0, alive, X, ids, near_live, clear_live, oc, orad, A):
    """The state (N, k) and diagnostics (N,) by row: live robots from X (rows ``ids``), lost
    ones as they were, with their obstacle clearance (nearest inf)."""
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
    if A[A_ON] != 0.0:
        for i in range(big):
            if not alive[i]:
                clear[i] = fields.obstacles(x0[i, 0], x0[i, 1], oc, orad, A, False)[2]
    return x, near, clear


def _fingerprint() -> str:
    """sha256 of every source file compiled into the entry points."""
    h = hashlib.sha256()
    for mod in (cells, fields, motion, neighbor_kernel):
        h.update(Path(mod.__file__).read_bytes())
    return h.hexdigest()


def _make_entry_points(fingerprint: str):
    """The cached entry points, closures over ``fingerprint`` (see the module docstring)."""

    @numba.njit(fastmath=False, cache=True, nogil=True)
    def kernel_serial(x0, alive, act, n, R, F, A, T, V, oc, orad):
        """Advance the state x0 (N, k) by up to n steps on one thread.

        ``act`` holds the rows of the live robots, ``R`` the reference per step (K, 7) with
        K = 1 for a fixed reference; F, A, T, V the parameter vectors of :mod:`.plan`, oc
        (M, 2) and orad (M,) the obstacles. Returns (x, nearest, clearance, done, status):
        the state after ``done`` steps, the diagnostics of the last step's command, and
        STATUS_OK, STATUS_NONFINITE (the last step made a live row non-finite; stopped there)
        or STATUS_BAD_POSITION (a live position not finite or beyond MAX_COORD; no step
        taken).
        """
        fingerprint  # noqa: B018  (a closure variable: part of numba's cache key)
        ft = to_fixed_tuple(F, F_SIZE)
        at = to_fixed_tuple(A, A_SIZE)
        tt = to_fixed_tuple(T, T_SIZE)
        vt = to_fixed_tuple(V, V_SIZE)
        m = act.size
        X, ids, order = _gather(x0, act)
        XN = np.empty_like(X)
        sid = ids.copy()
        cl = np.empty((m, 2), dtype=np.int64)
        key = np.empty(m, dtype=np.int64)
        sp = np.empty((m, 2))
        starts = np.empty(4 * m + 66, dtype=np.int64)
        acc = np.zeros((m, 3))
        near = np.full(m, math.inf)
        clear = np.full(m, math.inf)
        done = 0
        status = STATUS_OK
        for s in range(n):
            k = s if R.shape[0] > 1 else 0
            if at[A_ON] != 0.0:
                ok, dense, nx, ny, mask = cells.build(
                    X, ids, at[A_RC], cl, key, order, sp, sid, starts, acc
                )
                if not ok:
                    status = STATUS_BAD_POSITION
                    break
                if m >= 2:
                    cells.sweep(dense, sp, sid, cl, order, starts, nx, ny, mask, at, acc)
            bad = _rows(0, m, X, order, acc, R, k, ft, at, tt, vt, oc, orad, XN, near, clear)
            X, XN = XN, X
            ids, sid = sid, ids  # the rows of the new internal (= this canonical) order
            done += 1
            if bad:
                status = STATUS_NONFINITE
                break
        x, near_all, clear_all = _scatter(x0, alive, X, ids, near, clear, oc, orad, at)
        return x, near_all, clear_all, done, status

    @numba.njit(fastmath=False, cache=True, nogil=True)
    def gather(x0, act):
        """Threaded driver, start: the live robots' states, rows and identity order."""
        fingerprint  # noqa: B018
        return _gather(x0, act)

    @numba.njit(fastmath=False, cache=True, nogil=True)
    def build(X, ids, A, cl, key, order, sp, sid, starts, acc):
        """Threaded driver, step part 1: the cell list; returns (ok, dense, nx, ny, mask)."""
        fingerprint  # noqa: B018
        return cells.build(X, ids, A[A_RC], cl, key, order, sp, sid, starts, acc)

    @numba.njit(fastmath=False, cache=True, nogil=True)
    def dense_rows(phase, t0, t1, sp, sid, starts, nx, ny, A, acc):
        """Threaded driver, part 2 (dense layout): cell rows 2t + phase, t0 ≤ t < t1."""
        fingerprint  # noqa: B018
        cells.dense_rows(phase, t0, t1, sp, sid, starts, nx, ny, to_fixed_tuple(A, A_SIZE), acc)

    @numba.njit(fastmath=False, cache=True, nogil=True)
    def hashed_chunks(c0, c1, sp, sid, cl, order, starts, mask, A, acc):
        """Threaded driver, part 2 (hashed layout): chunks c0 ≤ c < c1."""
        fingerprint  # noqa: B018
        at = to_fixed_tuple(A, A_SIZE)
        cells.hashed_chunks(c0, c1, sp, sid, cl, order, starts, mask, at, acc)

    @numba.njit(fastmath=False, cache=True, nogil=True)
    def rows(lo, hi, X, order, acc, R, k, F, A, T, V, oc, orad, XN, near, clear):
        """Threaded driver, part 3: command and vehicle step of live robots lo … hi − 1."""
        fingerprint  # noqa: B018
        ft = to_fixed_tuple(F, F_SIZE)
        at = to_fixed_tuple(A, A_SIZE)
        tt = to_fixed_tuple(T, T_SIZE)
        vt = to_fixed_tuple(V, V_SIZE)
        return _rows(lo, hi, X, order, acc, R, k, ft, at, tt, vt, oc, orad, XN, near, clear)

    @numba.njit(fastmath=False, cache=True, nogil=True)
    def scatter(x0, alive, X, ids, near, clear, oc, orad, A):
        """Threaded driver, end: state and diagnostics by row."""
        fingerprint  # noqa: B018
        return _scatter(x0, alive, X, ids, near, clear, oc, orad, to_fixed_tuple(A, A_SIZE))

    return kernel_serial, gather, build, dense_rows, hashed_chunks, rows, scatter


ENTRY_POINTS = _make_entry_points(_fingerprint())
kernel_serial, gather, build, dense_rows, hashed_chunks, rows, scatter = ENTRY_POINTS
