"""Per-robot vehicle steps of the fused path: point, unicycle and RC truck, eq. (17)–(27).

:func:`vehicle_step` maps one robot's state row (a tuple in, a tuple out: no arrays, so no
reference counting in the per-robot loop) as the vectorised step of
:mod:`swarmfield.vehicles` does, expression for expression: the set points of
:mod:`swarmfield.vehicles.setpoints` (eq. 24, 25, 27), the exact arc of
:func:`swarmfield.vehicles.unicycle.arc_displacement` (with numpy's ``sinc``) and, for the
truck, the exact zero-order-hold speed loop z ← Φ z + Γ v_sp of
:func:`swarmfield.vehicles.rc_truck.discrete_loop`, whose Φ (4 × 4) and Γ (4,) are computed
once in numpy and passed in ``V`` (a tuple of floats, indices ``V_*``).
"""

from __future__ import annotations

import math

import numba

_jit = numba.njit(fastmath=False, cache=False)  # compiled into the cached entry points

PI = math.pi
TWO_PI = 2.0 * math.pi
DIRECTION_EPS = 1e-12  # swarmfield.vehicles.setpoints.DIRECTION_EPS
SINC_EPS = 2.220446049250313e-16  # numpy.sinc evaluates sin(y)/y at y = eps where y = 0

POINT, UNICYCLE, RC_TRUCK = 0, 1, 2
# vehicle parameters: V
V_CODE, V_KAPPA, V_VMAX, V_DT, V_KHEAD, V_MAXTURN, V_LITERAL, V_WHEELBASE, V_STEER = range(9)
V_PHI = 9  # Φ row-major, 16 entries
V_GAMMA = 25  # Γ, 4 entries
V_SIZE = 29


@_jit
def wrap(a):
    """swarmfield.vehicles.base.wrap_angle: mod(a + π, 2π) − π in (−π, π], numpy's mod.

    For a + π in (−2π, 4π) the remainder is formed without fmod, bit for bit as numpy forms
    it (fmod is exact there: t, t − 2π by Sterbenz's lemma, or t + 2π rounded as numpy adds
    2π to a negative remainder); elsewhere Python's float %, which is numpy's mod.
    """
    t = a + PI
    if 0.0 <= t < TWO_PI:
        m = t
    elif TWO_PI <= t < 2.0 * TWO_PI:
        m = t - TWO_PI
    elif -TWO_PI < t < 0.0:
        m = t + TWO_PI
    else:
        m = t % TWO_PI
    w = m - PI
    return PI if w == -PI else w


@_jit
def clip(a, lo, hi):
    """numpy.clip for one value (NaN propagates)."""
    return min(max(a, lo), hi) if a == a else a


@_jit
def command_norm(cx, cy, cap):
    """min(|c|, cap) without overflow (setpoints.command_norm).

    With the components clipped to ±cap, cap ≤ 1e150, the plain sqrt(x² + y²) cannot
    overflow; it is 3× cheaper than hypot and differs from it by at most an ulp.
    """
    x = clip(cx, -cap, cap)
    y = clip(cy, -cap, cap)
    n = math.sqrt(x * x + y * y) if cap <= 1e150 else math.hypot(x, y)
    return min(n, cap)


@_jit
def vehicle_step(row, cx, cy, V):
    """The new state row of ``row`` under the field command (cx, cy) (tuples of 7 floats).

    ``row`` holds the state columns, zeros past the model's own; ``V`` the vehicle parameters.

    - point (point_step): v = v_sp·c/|c| (κ·c without a direction), x ← x + dt·v;
    - unicycle (unicycle_step): v = v_sp, ω = clip(k_ψ e, ±ω_max), exact arc;
    - truck (truck_step): α = clip(e, ±limit), z ← Φ z + Γ v_sp, s = z_3, Δψ = s sin α / d_w,
      exact arc of ground length s cos α.

    with v_sp = min(κ|c|, v_max) (eq. 24), e = wrap(ψ_sp − ψ) (eq. 25, 27), ψ_sp = atan2 of
    the command (folded to the printed tan⁻¹ with ``literal``), ψ where |c| < 1e-12.
    """
    code = V[V_CODE]
    kappa = V[V_KAPPA]
    vmax = V[V_VMAX]
    dt = V[V_DT]
    x, y, psi = row[0], row[1], row[2]
    has = command_norm(cx, cy, 1.0) >= DIRECTION_EPS
    v_sp = min(kappa * command_norm(cx, cy, vmax / kappa), vmax)
    if code == POINT:
        if has:
            m = max(abs(cx), abs(cy))
            sx = cx / m
            sy = cy / m
            n = math.hypot(sx, sy)
            vx = v_sp * (sx / n)
            vy = v_sp * (sy / n)
            head = math.atan2(vy, vx)
        else:
            vx = kappa * cx
            vy = kappa * cy
            head = psi
        return x + dt * vx, y + dt * vy, wrap(head), math.hypot(vx, vy), 0.0, 0.0, 0.0
    psi_sp = psi
    if has:
        psi_sp = math.atan2(cy, cx)
        if V[V_LITERAL] != 0.0 and cx < 0.0:
            psi_sp = psi_sp - PI if psi_sp > 0.0 else psi_sp + PI
    e = wrap(psi_sp - psi)
    if code == UNICYCLE:
        omega = clip(V[V_KHEAD] * e, -V[V_MAXTURN], V[V_MAXTURN])
        dpsi = omega * dt
        dist = v_sp * dt
        out3, out4, out5, out6 = v_sp, omega, 0.0, 0.0
    else:
        lim = V[V_STEER]
        alpha = clip(e, -lim, lim)
        v, cur, w = row[3], row[4], row[5]
        p = V_PHI
        g = V_GAMMA
        z0 = cur * V[p + 0] + w * V[p + 1] + v * V[p + 2] + v_sp * V[g + 0]
        z1 = cur * V[p + 4] + w * V[p + 5] + v * V[p + 6] + v_sp * V[g + 1]
        z2 = cur * V[p + 8] + w * V[p + 9] + v * V[p + 10] + v_sp * V[g + 2]
        s = cur * V[p + 12] + w * V[p + 13] + v * V[p + 14] + v_sp * V[g + 3]
        dpsi = s * math.sin(alpha) / V[V_WHEELBASE]
        dist = s * math.cos(alpha)
        out3, out4, out5, out6 = z2, z0, z1, alpha
    # exact arc (unicycle.arc_displacement): dist·sinc(Δψ/2) along ψ + Δψ/2, numpy's sinc
    u = PI * (dpsi / TWO_PI)
    if u == 0.0:
        u = SINC_EPS
    chord = dist * (math.sin(u) / u)
    mid = psi + 0.5 * dpsi
    return (
        x + chord * math.cos(mid),
        y + chord * math.sin(mid),
        wrap(psi + dpsi),
        out3,
        out4,
        out5,
        out6,
    )
