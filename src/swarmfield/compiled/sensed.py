"""The fused step of a decentralised swarm: what each robot hears, and its estimate of the centre.

The same per-robot functions as :mod:`.loop` (the command of eq. (15)/(16), the vehicles, the
avoidance pair term of eq. (11)); what changes is what a robot knows (see
:mod:`swarmfield.sensing`). Per step t:

1. every live robot broadcasts its position of ``delay`` steps ago with its noise (from the
   counter generator, per robot, step and axis) and its estimate of that time, kept in the
   history rings ``H`` (positions) and ``EH`` (estimates), rows by robot;
2. a cell list over the broadcast positions gives each robot the broadcasts within
   ``range`` (+ a slack for its own motion since): for each one not lost, the avoidance term
   on the offset from its own position now, and the differences of the estimates
   (:func:`swarmfield.neighbors.sweep.full_shell`, one ordered pair at a time);
3. a second cell list over the true positions measures the nearest neighbour (diagnostics
   only: what a robot did not hear can still be close);
4. each robot forms its command around the reference it knows (the leader and, with a shared
   centre, everyone: the reference; a follower: its own estimate) and steps its vehicle; the
   leader's estimate becomes the reference, each follower's takes a consensus step.

Bitwise the same for any split into calls (the history and the estimates are state; the noise
and losses are functions of the step).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from swarmfield import _math as fm
from swarmfield._jit import driver, inline, scalar
from swarmfield.compiled.loop import _commit, _gather, _scatter
from swarmfield.fields import avoidance as av
from swarmfield.fields.command import command_eq15_16, reference_at
from swarmfield.neighbors import cells, sweep
from swarmfield.sensing.consensus import consensus_step
from swarmfield.sensing.rng import counter_normal, counter_uniform
from swarmfield.vehicles.base import load_row, store_row
from swarmfield.vehicles.dispatch import vehicle_step

STATUS_OK, STATUS_NONFINITE, STATUS_BAD_POSITION = 0, 1, 2
#: This module, for the entry point: numba caches an entry point that hands a compiled function
#: on only when it reaches that function as a module attribute.
_here = sys.modules[__name__]
STREAM_LOSS, STREAM_NOISE = 0, 1
#: Columns a heard message adds: the avoidance sum (3), the estimate differences (8), 1.
WIDTH = 12
_ZERO = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@inline
def heard(t, s, r2, ws, ctx):
    """What robot t (canonical) takes from robot s's broadcast: the avoidance term of eq. (11)
    on the offset from t's own position now, the differences of the estimates, and 1 — or
    nothing when the message is lost or out of range. The centre an estimate names is
    carried forward over the delay with the velocity it names (ĉ_j + τ·ŵ_j): a late message
    about a moving centre is otherwise a biased one."""
    own, sent, est, est_sent, avoid, sn, t_send = ctx
    S = sn[0]
    a = ws.sid[t]
    b = ws.sid[s]
    if S.loss > 0.0 and counter_uniform(S.key, t_send, a, b, STREAM_LOSS) < S.loss:
        return _ZERO
    qx = own[a, 0] - sent[b, 0]
    qy = own[a, 1] - sent[b, 1]
    qz = own[a, 2] - sent[b, 2]
    rr = qx * qx + qy * qy + qz * qz
    if rr > S.range2:
        return _ZERO
    A = avoid[ws.stab[t]]
    fx, fy, fz = 0.0, 0.0, 0.0
    if rr <= A.rc2:
        fx, fy, fz = av.avoidance_pair_eq11(qx, qy, qz, rr, a, b, A)
    if not S.estimated:
        return (fx, fy, fz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    return (
        fx, fy, fz,
        est_sent[b, 0] + S.delay_s * est_sent[b, 3] - est[a, 0],
        est_sent[b, 1] + S.delay_s * est_sent[b, 4] - est[a, 1],
        est_sent[b, 2] + S.delay_s * est_sent[b, 5] - est[a, 2],
        est_sent[b, 3] - est[a, 3], est_sent[b, 4] - est[a, 4], est_sent[b, 5] - est[a, 5],
        est_sent[b, 6] - est[a, 6], est_sent[b, 7] - est[a, 7],
        1.0,
    )  # fmt: skip


@scalar
def nothing(dx, dy, dz, r2, id_a, id_b, P):
    """A pair term of zero: the cell list then only measures the nearest neighbour."""
    return 0.0, 0.0, 0.0


@scalar
def nothing_lane(dx, dy, dz, r2, P, form):
    """:func:`nothing` as the cell list's lane term."""
    return 0.0, 0.0, 0.0, True


@inline
def own_reference(E, row, R, k, S, T):
    """The reference a follower acts on: its estimate of the centre, the heading ĥ, and the
    attractive point ``lead`` ahead along the velocity it believes (the heading while it
    believes the centre still; none then with ``attract = "moving"``) or the fixed point."""
    cx, cy, cz = E[row, 0], E[row, 1], E[row, 2]
    hx, hy = E[row, 6], E[row, 7]
    heading = fm.atan2(hy, hx)
    tx, ty, tz, on = R[k, 6], R[k, 7], R[k, 8], R[k, 9]
    if S.path and T.on:
        wx, wy, wz = E[row, 3], E[row, 4], E[row, 5]
        w = fm.sqrt(wx * wx + wy * wy + wz * wz)
        if w > 1e-6:
            f = S.lead / w
            tx, ty, tz, on = cx + f * wx, cy + f * wy, cz + f * wz, 1.0
        elif S.attract_moving:
            on = 0.0
        else:
            tx, ty, tz, on = cx + S.lead * hx, cy + S.lead * hy, cz, 1.0
    return (cx, cy, cz, heading, hx, hy, tx, ty, tz, on)


@driver
def kernel_sensed(x0, alive, act, group, n, R, tb, sn, E0, H0, EH0, step0, leader, dt):
    """Advance the state x0 (N, k) by up to n steps with sensing (see the module docstring).

    ``E0`` (N, 8) holds the estimates, ``H0`` (slots, N, 3) and ``EH0`` (slots, N, 8) the
    history rings by robot row (slot = step mod slots), ``leader`` the leader's row (−1:
    none), ``R`` the reference rows of steps step0 … step0 + n (n + 1 rows; 1 for a fixed
    reference). Returns (x, E, H, EH, nearest, clearance, done, status) as
    :func:`.loop.kernel_serial` does, with the new estimates and rings.
    """
    S = sn[0]
    T = tb.attract[0]
    m = act.size
    big = x0.shape[0]
    dim = tb.dim
    three = dim == 3
    slots = S.slots
    X, ids, grp = _gather(x0, act, group)
    XN = np.empty_like(X)
    ws = cells.workspace(m)
    wt = cells.workspace(m)
    out = np.zeros((m, WIDTH))
    E = E0.copy()
    EN = E0.copy()
    H = H0.copy()
    EH = EH0.copy()
    own = np.zeros((big, 3))
    sent = np.zeros((big, 3))
    Xs = np.zeros((m, 3))
    near_row = np.full(big, math.inf)
    near = np.full(m, math.inf)
    clear = np.full(m, math.inf)
    # Screening radius of the cell list: the range (messages matter as far as they carry)
    # when estimates are exchanged, else the avoidance cut-off within it; plus the slack.
    reach = math.sqrt(S.range2)
    if not S.estimated and tb.avoid_on:
        reach = min(tb.rc, reach)
    rc = reach + S.slack
    done = 0
    status = STATUS_OK
    for s in range(n):
        t = step0 + s
        k = s if R.shape[0] > 1 else 0
        k1 = s + 1 if R.shape[0] > 1 else 0
        now = t % slots
        t_send = t - S.delay
        slot = t_send % slots
        for u in range(m):
            r = ids[u]
            for c in range(3):
                own[r, c] = H[now, r, c]
                e = 0.0
                if S.noise > 0.0 and c < dim:
                    e = S.noise * counter_normal(S.key, max(t_send, 0), r, c, STREAM_NOISE)
                sent[r, c] = H[slot, r, c] + e
                Xs[u, c] = sent[r, c]
        ok, dense, nx, ny, nz, mask = cells.build(Xs, 3, ids, grp, rc, ws)
        if not ok:
            status = STATUS_BAD_POSITION
            break
        ctx = (own, sent, E, EH[slot], tb.avoid, sn, max(t_send, 0))
        sweep.full_shell(_here.heard, ctx, dense, 0, m, three, nx, ny, nz, mask, rc * rc, ws, out)
        if tb.avoid_on:
            ok2, d2, mx, my, mz, mk = cells.build(X, dim, ids, grp, tb.rc, wt)
            sweep.sweep(_here.nothing, _here.nothing_lane, tb.avoid, d2, three, mx, my, mz, mk,
                        tb.rc * tb.rc, wt)  # fmt: skip
            for v in range(m):
                near_row[wt.sid[v]] = fm.sqrt(wt.acc[v, 3])
        shared = reference_at(R, k)
        bad = 0
        for u in range(m):
            ti = ws.order[u]
            row = ws.sid[u]
            g = ws.stab[u]
            full = load_row(X, ti, tb.cmap)
            if S.estimated and row != leader:
                ref = own_reference(E, row, R, k, S, T)
            else:
                ref = shared
            ux, uy, uz, clearance = command_eq15_16(
                full[0], full[1], full[2], ref, tb.form[g], tb.avoid[g], T,
                (out[u, 0], out[u, 1], out[u, 2]), tb.oc, tb.orad,
            )  # fmt: skip
            new = vehicle_step(full, ux, uy, uz, tb.veh[g])
            if not store_row(XN, u, tb.cmap, new):
                bad += 1
            near[u] = near_row[row]
            clear[u] = clearance
            if S.estimated:
                if row == leader:
                    EN[row, 0], EN[row, 1], EN[row, 2] = R[k1, 0], R[k1, 1], R[k1, 2]
                    EN[row, 3], EN[row, 4], EN[row, 5] = R[k1, 10], R[k1, 11], R[k1, 12]
                    EN[row, 6], EN[row, 7] = R[k1, 4], R[k1, 5]
                else:
                    c, w, h = consensus_step(
                        (E[row, 0], E[row, 1], E[row, 2]),
                        (E[row, 3], E[row, 4], E[row, 5]),
                        (E[row, 6], E[row, 7]),
                        (out[u, 3], out[u, 4], out[u, 5]),
                        (out[u, 6], out[u, 7], out[u, 8]),
                        (out[u, 9], out[u, 10]),
                        out[u, 11], dt, S.gain_c, S.gain_w, S.gain_h,
                    )  # fmt: skip
                    EN[row, 0], EN[row, 1], EN[row, 2] = c
                    EN[row, 3], EN[row, 4], EN[row, 5] = w
                    EN[row, 6], EN[row, 7] = h
            nxt = (t + 1) % slots
            H[nxt, row, 0] = new[0]
            H[nxt, row, 1] = new[1]
            H[nxt, row, 2] = new[2]
            for c in range(8):
                EH[nxt, row, c] = EN[row, c]
        X, XN = XN, X
        for u in range(m):
            r = ids[u]
            for c in range(8):
                E[r, c] = EN[r, c]
        _commit(ws, ids, grp)
        done += 1
        if bad:
            status = STATUS_NONFINITE
            break
    x, near_all, clear_all = _scatter(x0, alive, X, ids, near, clear, tb)
    return x, E, H, EH, near_all, clear_all, done, status
