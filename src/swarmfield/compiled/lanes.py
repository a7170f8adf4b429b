"""The per-robot pass of the fused step, in lanes: the command of eq. (15)/(16) and the vehicle
step of a batch of robots of one group at a time, each stage a loop over the batch's lanes that
LLVM compiles to SIMD instructions.

The robots of a work item are dealt into one batch per group (up to :data:`LANES` robots of
that group, in canonical order); a full batch, and at the end every partial one, runs the
stages of :func:`batch`:

1. gather: each lane's full row (the vehicle state) and robot–robot sum into stack arrays;
2. the formation and robot terms of eq. (15)/(16)
   (:func:`~swarmfield.fields.command.formation_terms_eq15_16`, in a loop compiled for the
   common formation shape alone or one for any shape), then the attraction
   (:func:`~swarmfield.fields.command.attraction_term_eq15_16`) only where there is an
   attractive point, over the lanes;
3. for each obstacle in turn, its term of eq. (11) (:func:`~swarmfield.fields.avoidance.
   obstacle_eq11`), over the lanes; then the sum of eq. (15)/(16)
   (:func:`~swarmfield.fields.command.command_sum_eq15_16`);
4. the group's vehicle model (its ``*_step_row``, eq. (17)–(27) for the truck), over the lanes;
5. store: each lane's new row, its finiteness, its diagnostics.

Each lane computes exactly what :func:`~swarmfield.fields.command.command_eq15_16` and
:func:`~swarmfield.vehicles.dispatch.vehicle_step` compute for that robot (the same functions,
the same order of additions), so a robot's result does not depend on the batch it falls in:
bitwise the same for any number of threads or split of the work.

The stages vectorise because the equations are branch-free where it matters and their
elementary functions are :mod:`swarmfield._math`'s (plain arithmetic LLVM inlines), and
because the lanes live in stack arrays (:mod:`.scratch`) that LLVM knows overlap nothing.
"""

from __future__ import annotations

import math

import numpy as np

from swarmfield import _math as fm
from swarmfield._jit import inline, scalar, stage
from swarmfield._scratch import floats, ints, wide_vectors
from swarmfield.compiled.plan import MIXED_MODELS
from swarmfield.fields.avoidance import obstacle_eq11
from swarmfield.fields.command import (
    R_ATTRACT,
    attraction_term_eq15_16,
    command_sum_eq15_16,
    formation_part_eq15_16,
    formation_terms_eq15_16,
)
from swarmfield.fields.formation import FORM_ANY, FORM_MAIN
from swarmfield.neighbors.verlet import load_slot
from swarmfield.vehicles.base import POINT, RC_TRUCK, UNICYCLE, load_row, store_row
from swarmfield.vehicles.point import point_step_row
from swarmfield.vehicles.rc_truck import truck_step_row
from swarmfield.vehicles.uav import uav_step_row
from swarmfield.vehicles.unicycle import unicycle_step_row

#: Robots per batch (the stack arrays hold this many lanes of each quantity).
LANES = 16
#: Stack array sizes: 12 columns of a full row; the command's partial sums (3 + 3 + 3 + 1).
ROWS = 12 * LANES
SUMS = 10 * LANES
#: Groups a work item deals batches for at once (more are dealt in rounds of this many).
GROUPS = 16
PENDING = GROUPS * LANES
#: ``tb.models.ndim`` of a swarm of one model (:func:`.plan.models_tag`; names, not sums,
#: so that numba's branch pruning sees constants).
ONLY_TRUCK, ONLY_POINT, ONLY_UNICYCLE = RC_TRUCK + 1, POINT + 1, UNICYCLE + 1


@scalar
def _lane_row(W, j):
    """Lane j's full row (12 floats) from the column-major lane array W."""
    return (
        W[j], W[LANES + j], W[2 * LANES + j], W[3 * LANES + j], W[4 * LANES + j],
        W[5 * LANES + j], W[6 * LANES + j], W[7 * LANES + j], W[8 * LANES + j],
        W[9 * LANES + j], W[10 * LANES + j], W[11 * LANES + j],
    )  # fmt: skip


@scalar
def _put_row(N, j, new):
    """Lane j of the column-major lane array N ← the full row ``new`` (explicit stores: a loop
    over a tuple's items would index it at run time, which stops the vectoriser)."""
    N[j] = new[0]
    N[LANES + j] = new[1]
    N[2 * LANES + j] = new[2]
    N[3 * LANES + j] = new[3]
    N[4 * LANES + j] = new[4]
    N[5 * LANES + j] = new[5]
    N[6 * LANES + j] = new[6]
    N[7 * LANES + j] = new[7]
    N[8 * LANES + j] = new[8]
    N[9 * LANES + j] = new[9]
    N[10 * LANES + j] = new[10]
    N[11 * LANES + j] = new[11]


@inline
def _formation_lanes(W, S, ref, F, form):
    """Stage 2 for the formation's code path ``form`` (a constant: FORM_MAIN or FORM_ANY,
    :func:`~swarmfield.fields.formation.formation_eq6`): the first part of the sum of eq.
    (15)/(16) of each lane into the first three rows of S (which hold its robot–robot sum),
    the obstacles' sums cleared. Inlined into :func:`batch` once for each path, so that the
    common shape's loop holds none of the other paths' code."""
    for j in range(LANES):
        out, perp, inner, plane = formation_terms_eq15_16(W[j], W[LANES + j], W[2 * LANES + j],
                                                          ref, F, form)  # fmt: skip
        part = formation_part_eq15_16(out, perp, inner, plane,
                                      (S[j], S[LANES + j], S[2 * LANES + j]))  # fmt: skip
        S[j] = part[0]
        S[LANES + j] = part[1]
        S[2 * LANES + j] = part[2]
        S[6 * LANES + j] = 0.0
        S[7 * LANES + j] = 0.0
        S[8 * LANES + j] = 0.0
        S[9 * LANES + j] = math.inf


@inline
def _vehicle_lanes(step_row, W, S, V, N):
    """Stage 4 for one vehicle model: N ← ``step_row`` of each lane's row W under its command
    (the first three rows of S). Inlined into :func:`batch` with the model's function, so
    each model's loop is its own and vectorises."""
    for j in range(LANES):
        _put_row(N, j, step_row(_lane_row(W, j), S[j], S[LANES + j], S[2 * LANES + j], V))


@stage
def batch(idx, n, X, ws, ref, tb, models, g, XN, near, clear, pre, built):
    """Stages 1–5 for the 1 ≤ n ≤ LANES robots of group g at canonical slots idx[:n]
    (``models``: ``tb.models``, see stage 4); with ``pre`` (a step with the neighbour list),
    stage 5 also loads each robot's new position into its slot for the next step
    (:func:`~swarmfield.neighbors.verlet.load_slot`, ``built`` the list's build positions),
    sparing that step a pass over the robots. Returns (bad, inside, worst): how many new rows
    are not finite, and with ``pre`` whether every new position is within bounds and the
    largest squared distance (ft²) one has moved since the build (True, 0 without). Stages
    1–4 run all LANES lanes (the lanes past n compute
    the last robot again and are dropped): loops of a fixed length vectorise where loops of a
    length known only at run time may not."""
    wide_vectors()
    order = ws.order
    acc = ws.acc
    cmap = tb.cmap
    F = tb.form[g]
    A = tb.avoid[g]
    T = tb.attract[0]
    V = tb.veh[g]
    W = floats(ROWS)
    N = floats(ROWS)
    S = floats(SUMS)
    for j in range(LANES):  # 1. gather (lanes past n repeat the last robot: every stage
        u = idx[min(j, n - 1)]  # then runs a fixed number of lanes, which LLVM vectorises best)
        _put_row(W, j, load_row(X, order[u], cmap))
        S[j] = acc[u, 0]
        S[LANES + j] = acc[u, 1]
        S[2 * LANES + j] = acc[u, 2]
    # 2. formation and robots, in the loop compiled for the group's formation path (the
    # common shape's alone, or any); then the attraction, only where there is an attractive
    # point (eq. 14, zero without: the loop's branch on it would compute it everywhere)
    if F.form == FORM_MAIN:  # (int64: one compiled formation_eq6 for each path, not per literal)
        _formation_lanes(W, S, ref, F, np.int64(FORM_MAIN))
    else:
        _formation_lanes(W, S, ref, F, np.int64(FORM_ANY))
    if T.on and ref[R_ATTRACT] != 0.0:
        for j in range(LANES):
            ax, ay, az = attraction_term_eq15_16(W[j], W[LANES + j], W[2 * LANES + j], ref, T)
            S[3 * LANES + j] = ax
            S[4 * LANES + j] = ay
            S[5 * LANES + j] = az
    else:
        for j in range(LANES):
            S[3 * LANES + j] = 0.0
            S[4 * LANES + j] = 0.0
            S[5 * LANES + j] = 0.0
    for k in range(tb.orad.size):  # 3. obstacles, one at a time
        ox = tb.oc[k, 0]
        oy = tb.oc[k, 1]
        oz = tb.oc[k, 2]
        rad = tb.orad[k]
        for j in range(LANES):
            vx, vy, vz, gap = obstacle_eq11(
                W[j] - ox, W[LANES + j] - oy, W[2 * LANES + j] - oz, rad, A
            )
            S[6 * LANES + j] += vx
            S[7 * LANES + j] += vy
            S[8 * LANES + j] += vz
            c = S[9 * LANES + j]
            S[9 * LANES + j] = fm.select((gap < c) | (gap != gap), gap, c)
    for j in range(LANES):  # the sum of eq. (15)/(16)
        ux, uy, uz = command_sum_eq15_16(
            (S[j], S[LANES + j], S[2 * LANES + j]),
            (S[6 * LANES + j], S[7 * LANES + j], S[8 * LANES + j]),
            (S[3 * LANES + j], S[4 * LANES + j], S[5 * LANES + j]),
        )  # fmt: skip
        S[j] = ux
        S[LANES + j] = uy
        S[2 * LANES + j] = uz
    # 4. the vehicle: one loop per model. ``models`` (tb.models, :func:`.plan.models_tag`) has
    # 1 + the swarm's one model's kind dimensions, or MIXED_MODELS: numba reads its ndim off
    # the argument's type and prunes the other models' branches before it types the body, so
    # a swarm of trucks compiles no other model's code (on a value it would compile all four)
    if models.ndim == MIXED_MODELS:
        kind = V.kind
        if kind == RC_TRUCK:
            _vehicle_lanes(truck_step_row, W, S, V, N)
        elif kind == POINT:
            _vehicle_lanes(point_step_row, W, S, V, N)
        elif kind == UNICYCLE:
            _vehicle_lanes(unicycle_step_row, W, S, V, N)
        else:
            _vehicle_lanes(uav_step_row, W, S, V, N)
    elif models.ndim == ONLY_TRUCK:
        _vehicle_lanes(truck_step_row, W, S, V, N)
    elif models.ndim == ONLY_POINT:
        _vehicle_lanes(point_step_row, W, S, V, N)
    elif models.ndim == ONLY_UNICYCLE:
        _vehicle_lanes(unicycle_step_row, W, S, V, N)
    else:
        _vehicle_lanes(uav_step_row, W, S, V, N)
    bad = 0
    inside = True
    worst = 0.0
    three = tb.dim == 3
    for j in range(n):  # 5. store
        u = idx[j]
        if not store_row(XN, u, cmap, _lane_row(N, j)):
            bad += 1
        near[u] = fm.sqrt(acc[u, 3])
        clear[u] = S[9 * LANES + j]
        if pre:  # the next step's slot: the position as that step would read it from XN
            ok, moved = load_slot(u, XN[u, 0], XN[u, 1], XN[u, 2] if three else 0.0, ws.sp, acc,
                                  built)  # fmt: skip
            inside &= ok
            worst = max(worst, moved)
    return bad, inside, worst


@inline
def rows_part(lo, hi, X, ws, R_ref, tb, XN, near, clear, pre, built):
    """The per-robot pass of the live robots lo … hi − 1 (canonical order) under the
    reference ``R_ref``: dealt into one batch per group, each run by :func:`batch` when full
    and at the end. Returns (bad, inside, worst) over the batches (:func:`batch`)."""
    stab = ws.stab
    groups = tb.veh.shape[0]
    pend = ints(PENDING)
    count = ints(GROUPS)
    bad = 0
    inside = True
    worst = 0.0
    for g0 in range(0, groups, GROUPS):  # groups g0 … g0 + GROUPS − 1 in this round
        for q in range(GROUPS):
            count[q] = 0
        for u in range(lo, hi):
            q = stab[u] - g0
            if 0 <= q < GROUPS:
                c = count[q]
                pend[q * LANES + c] = u
                c += 1
                if c == LANES:
                    b, ok, moved = batch(pend[q * LANES :], c, X, ws, R_ref, tb, tb.models, g0 + q,
                                         XN, near, clear, pre, built)  # fmt: skip
                    bad += b
                    inside &= ok
                    worst = max(worst, moved)
                    c = 0
                count[q] = c
        for q in range(GROUPS):
            if count[q]:
                b, ok, moved = batch(pend[q * LANES:], count[q], X, ws, R_ref, tb, tb.models,
                                     g0 + q, XN, near, clear, pre, built)  # fmt: skip
                bad += b
                inside &= ok
                worst = max(worst, moved)
    return bad, inside, worst
