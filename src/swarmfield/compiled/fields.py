"""Per-robot field terms of the fused step: eq. (3)–(6), (9)–(14), corrected forms, 2D.

Each function works on one robot's scalars and mirrors, operation for operation, the numpy
reference in :mod:`swarmfield.fields` (same expressions, same order), so the two differ only by
the rounding of ``exp`` (numpy's SIMD exp and libm's differ in the last bit) and by the
summation order of the neighbour sum. The logistic σ(z) = 1 / (1 + e^(−z)) is what
:func:`scipy.special.expit` computes.

Parameter vectors (tuples of floats, from the arrays filled by
:mod:`swarmfield.compiled.plan`; tuples are passed by value, arrays would be reference-counted
on every call): ``F`` for the
formation (``F_*`` indices), ``A`` for avoidance (``A_*``, shared with
:mod:`swarmfield.compiled.cells`) and ``T`` for the attractive point (``T_*``).
"""

from __future__ import annotations

import math

import numba

from swarmfield.compiled.cells import A_ALPHA, A_OMEGA

_jit = numba.njit(fastmath=False, cache=False)  # compiled into the cached entry points
_inline = numba.njit(fastmath=False, cache=False, inline="always")  # no call, no refcounts

TINY = 1e-300  # swarmfield.fields.normal._TINY: unit() of a zero vector is zero

# formation: F
F_E0, F_E1, F_W0, F_W1, F_DC, F_AOUT, F_APERP, F_AIN, F_CIRC, F_GRAD, F_RADIUS, F_LIMIT = range(12)
F_SIZE = 12
GRAD_UNIT, GRAD_RADIAL = 0, 1
RADIUS_ELLIPTICAL, RADIUS_EUCLIDEAN = 0, 1
# obstacles: after the robot–robot entries of A (cells.A_*)
A_OBS_DIST, A_OBS_SHAPE, A_OBS_SIGN = 9, 10, 11
A_SIZE = 12
SHAPE_UNIT, SHAPE_GRADIENT = 0, 1
# attractive point: T
T_ON, T_ALPHA, T_OMEGA, T_SHAPE, T_GAIN = range(5)
T_SIZE = 5


@_jit
def expit(z):
    """σ(z) = 1 / (1 + e^(−z)), as scipy.special.expit."""
    return 1.0 / (1.0 + math.exp(-z))


@_jit
def unit2(vx, vy):
    """swarmfield.fields.normal.unit for one row: v / max(|v|, TINY) · (|v| > 0)."""
    n = math.sqrt(vx * vx + vy * vy)
    k = 1.0 if n > 0.0 else 0.0
    d = max(n, TINY)
    return vx / d * k, vy / d * k


@_jit
def formation(px, py, cx, cy, heading, ch, sh, F):
    """Eq. (6) for one robot: S_out·(−d) + N⊥·d⊥ + S_in·d in world coordinates.

    (cx, cy) is the centre (ft), ``heading`` the frame angle (rad) with ch, sh its cosine and
    sine. Returns the sum (out + perp) + in, as :func:`swarmfield.engine.command` adds it.
    """
    qx = px - cx
    qy = py - cy
    turned = heading != 0.0
    if turned:  # to_frame: q @ R(heading)
        lx = qx * ch + qy * sh
        ly = qx * (-sh) + qy * ch
    else:
        lx = qx
        ly = qy
    if F[F_RADIUS] == RADIUS_EUCLIDEAN:
        r = math.sqrt(lx * lx + ly * ly)
    else:
        r = math.sqrt(lx * lx * F[F_E0] + ly * ly * F[F_E1])
    if F[F_GRAD] == GRAD_UNIT:
        dx, dy = unit2(-F[F_W0] * lx, -F[F_W1] * ly)
    else:
        dx, dy = unit2(-lx, -ly)
    if F[F_LIMIT] != 0.0:
        so = expit(-F[F_AOUT] * r)
        ox = -so * dx
        oy = -so * dy
        si = expit(F[F_AIN] * (r - F[F_DC])) - 0.5
        ix = si * dx
        iy = si * dy
    else:
        ox = 0.0
        oy = 0.0
        ix = dx
        iy = dy
    s = F[F_CIRC]
    if s != 0.0:
        xr = r - F[F_DC]
        band = math.exp(-F[F_APERP] * xr * xr)
        vx = band * (s * dy)
        vy = band * (-s * dx)
    else:
        vx = 0.0
        vy = 0.0
    if turned:  # from_frame: v @ R(heading).T, each term separately
        ox, oy = ox * ch + oy * (-sh), ox * sh + oy * ch
        vx, vy = vx * ch + vy * (-sh), vx * sh + vy * ch
        ix, iy = ix * ch + iy * (-sh), ix * sh + iy * ch
    return (ox + vx) + ix, (oy + vy) + iy


@_inline
def obstacles(px, py, oc, orad, A, want_field):
    """Eq. (11) summed over the disc obstacles and the least clearance to their surfaces (ft).

    Returns (fx, fy, clearance); clearance is inf without obstacles and NaN-propagating like
    numpy.minimum. The field is skipped (zeros) when ``want_field`` is False (lost robots).
    """
    fx = 0.0
    fy = 0.0
    clear = math.inf
    alpha = A[A_ALPHA]
    omega = A[A_OMEGA]
    for k in range(orad.size):
        qx = px - oc[k, 0]
        qy = py - oc[k, 1]
        dist = math.sqrt(qx * qx + qy * qy)
        gap = dist - orad[k]
        if gap < clear or gap != gap:
            clear = gap
        if not want_field:
            continue
        w = expit(-alpha * (gap - A[A_OBS_DIST]))
        if A[A_OBS_SHAPE] == SHAPE_UNIT:
            vx, vy = unit2(qx, qy)
        else:
            g = 2.0 * omega * math.exp(-omega * dist * dist)
            vx = qx * g
            vy = qy * g
        s = A[A_OBS_SIGN]
        fx += w * (s * vx)
        fy += w * (s * vy)
    return fx, fy, clear


@_jit
def attraction(px, py, ax, ay, T):
    """Eq. (14): gain·S_attract(ρ)·d_attract toward the point (ax, ay)."""
    qx = px - ax
    qy = py - ay
    rho = math.sqrt(qx * qx + qy * qy)
    if T[T_SHAPE] == SHAPE_UNIT:
        vx, vy = unit2(-qx, -qy)
    else:
        omega = T[T_OMEGA]
        f = math.exp(-omega * (qx * qx + qy * qy))
        vx = f * (-2.0 * omega * qx)
        vy = f * (-2.0 * omega * qy)
    w = T[T_GAIN] * (expit(T[T_ALPHA] * rho) - 0.5)
    return w * vx, w * vy
