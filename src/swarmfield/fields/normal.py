"""Bivariate (and trivariate) normal functions and their gradients, eq. (1), (2), (7), (8).

The ``*_eq*`` functions are the equations for one robot: offsets Δ = p − p_c as three floats in
ft (Δ_z = 0 in 2D) and one steepness per axis, α, β, γ in 1/ft² (γ = 0 in 2D, and in the
plane of a 3D ring). They are compiled into every driver. The array functions below take
offsets of shape ``(N, d)``, d = 2 (the paper) or 3 (its trivariate extension, Sec. VI), and
return ``(N,)`` or ``(N, d)``.

The gradient ``d`` of eq. (2) is +∇f: it points *toward* the centre (Fig. 1a).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarmfield import _math as fm
from swarmfield._jit import driver, scalar
from swarmfield.fields.limiting import EXP_CLIP

FloatArray = NDArray[np.float64]

#: How the formation's direction vector ``d`` is formed from eq. (2); see :func:`direction`.
GradientMode = Literal["raw", "unit", "scaled", "radial"]
GRADIENT_MODES: tuple[str, ...] = ("raw", "unit", "scaled", "radial")
GRAD_RAW, GRAD_UNIT, GRAD_SCALED, GRAD_RADIAL = range(4)

#: |v| below this counts as zero in :func:`unit3` (no division warnings, zero stays zero).
TINY = 1e-300


@scalar
def normal_eq1(qx, qy, qz, wx, wy, wz):
    """Eq. (1): f = exp(−α Δx² − β Δy² − γ Δz²) (γ Δz² = 0 in 2D: the bivariate normal)."""
    return fm.exp(-(qx * qx * wx + qy * qy * wy + qz * qz * wz))


@scalar
def gradient_eq2(qx, qy, qz, wx, wy, wz):
    """Eq. (2): d = ∇f = f·(−2α Δx, −2β Δy, −2γ Δz); points toward the centre."""
    f = normal_eq1(qx, qy, qz, wx, wy, wz)
    return f * (-2.0 * wx * qx), f * (-2.0 * wy * qy), f * (-2.0 * wz * qz)


@scalar
def symmetric_normal_eq7(qx, qy, qz, omega, literal):
    """Eq. (7): f_N = exp(−ω |Δ|²), the symmetric normal around an obstacle, robot or point.

    ``literal`` gives the printed exp(−ω (Δx + Δy + Δz)) (squares missing; not a normal
    function), its exponent clipped at :data:`EXP_CLIP`. One exponential, of the selected
    exponent (no branch: the cell list evaluates it in vectorised loops).
    """
    printed = min(-omega * (qx + qy + qz), EXP_CLIP)
    squared = -omega * (qx * qx + qy * qy + qz * qz)
    return fm.exp(fm.select(literal, printed, squared))


@scalar
def symmetric_gradient_eq8(qx, qy, qz, omega, literal):
    """Eq. (8) (and the vectors of (10), (13)): f_N·(−2ω Δ); points toward the centre of f_N."""
    f = symmetric_normal_eq7(qx, qy, qz, omega, literal)
    return f * (-2.0 * omega * qx), f * (-2.0 * omega * qy), f * (-2.0 * omega * qz)


@scalar
def unit3(vx, vy, vz):
    """v / |v|; the zero vector stays zero."""
    n = fm.sqrt(vx * vx + vy * vy + vz * vz)
    k = 1.0 if n > 0.0 else 0.0
    d = max(n, TINY)
    return vx / d * k, vy / d * k, vz / d * k


@scalar
def direction_eq2(qx, qy, qz, wx, wy, wz, mode, scale_length):
    """The formation's direction field ``d`` (toward the centre) from eq. (2), by ``mode``.

    - ``GRAD_RAW``: eq. (2) as printed, in feet. With Table I (α = β = 3.0910 /ft²)
      f ≈ e^(−309) on a 10 ft ring: the field is numerically zero there (erratum E1).
    - ``GRAD_UNIT`` (default): the direction of eq. (2), |d| = 1; the limiting functions alone
      set the size. (The direction of −w·Δ: f > 0 only scales it, dropping it avoids underflow.)
    - ``GRAD_SCALED``: eq. (2) in coordinates scaled by ``scale_length`` L (ft), d = ∇'f(Δ/L):
      works near the ring, vanishes for robots far beyond it.
    - ``GRAD_RADIAL``: −Δ/|Δ|, the ray to the centre. Equal to unit when the widths are equal;
      for an ellipse it brings each robot to the band at its own bearing.

    At the centre itself every mode gives the zero vector.

    Without branches (one unit vector and one gradient, of the mode's inputs, then one of
    them selected): the fused step evaluates it in vectorised loops over robots.
    """
    radial = mode == GRAD_RADIAL
    ux, uy, uz = unit3(
        fm.select(radial, -qx, -wx * qx),
        fm.select(radial, -qy, -wy * qy),
        fm.select(radial, -qz, -wz * qz),
    )
    length = fm.select(mode == GRAD_SCALED, scale_length, 1.0)  # raw: Δ/1 = Δ exactly
    gx, gy, gz = gradient_eq2(qx / length, qy / length, qz / length, wx, wy, wz)
    unit = radial | (mode == GRAD_UNIT)
    return fm.select(unit, ux, gx), fm.select(unit, uy, gy), fm.select(unit, uz, gz)


@scalar
def perpendicular_eq6(dx, dy, dz, s, literal):
    """The circulating field d⊥ of eq. (6), turned about the local z axis (the plane normal).

    ``d`` points toward the centre, so s·(d_y, −d_x, 0) = s·(d × ẑ) circulates
    counter-clockwise about ẑ for s = +1 and clockwise for s = −1. ``literal`` gives the
    printed s·(d_x, −d_y, 0), perpendicular to d only where |d_x| = |d_y| (erratum E3).
    """
    if literal:
        return s * dx, -s * dy, 0.0 * dz
    return s * dy, -s * dx, 0.0 * dz


# -- array drivers -------------------------------------------------------------------------------


def as_rows(a: ArrayLike, name: str = "offsets") -> FloatArray:
    """``a`` as C-contiguous float64 rows (N, 2) or (N, 3); ValueError otherwise."""
    q = np.ascontiguousarray(a, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] not in (2, 3):
        raise ValueError(f"{name}: expected shape (N, 2) or (N, 3), got {q.shape}")
    return q


def as_widths(widths: ArrayLike, dim: int) -> tuple[float, float, float]:
    """One steepness per axis (1/ft²) as three floats (γ = 0 in 2D)."""
    w = np.asarray(widths, dtype=np.float64).reshape(-1)
    if w.size != dim:
        raise ValueError(f"widths: expected {dim} values for {dim}D offsets, got {w.size}")
    return float(w[0]), float(w[1]), float(w[2]) if dim == 3 else 0.0


@driver
def _normal_rows(q, wx, wy, wz, out):
    three = q.shape[1] == 3
    for i in range(q.shape[0]):
        qz = q[i, 2] if three else 0.0
        out[i] = normal_eq1(q[i, 0], q[i, 1], qz, wx, wy, wz)


@driver
def _direction_rows(q, wx, wy, wz, mode, scale_length, out):
    three = q.shape[1] == 3
    for i in range(q.shape[0]):
        qz = q[i, 2] if three else 0.0
        dx, dy, dz = direction_eq2(q[i, 0], q[i, 1], qz, wx, wy, wz, mode, scale_length)
        out[i, 0] = dx
        out[i, 1] = dy
        if three:
            out[i, 2] = dz


@driver
def _symmetric_rows(q, omega, literal, gradient, out):
    three = q.shape[1] == 3
    for i in range(q.shape[0]):
        qz = q[i, 2] if three else 0.0
        if gradient:
            gx, gy, gz = symmetric_gradient_eq8(q[i, 0], q[i, 1], qz, omega, literal)
            out[i, 0] = gx
            out[i, 1] = gy
            if three:
                out[i, 2] = gz
        else:
            out[i, 0] = symmetric_normal_eq7(q[i, 0], q[i, 1], qz, omega, literal)


@driver
def _unit_rows(v, out):
    three = v.shape[1] == 3
    for i in range(v.shape[0]):
        vz = v[i, 2] if three else 0.0
        ux, uy, uz = unit3(v[i, 0], v[i, 1], vz)
        out[i, 0] = ux
        out[i, 1] = uy
        if three:
            out[i, 2] = uz


@driver
def _perp_rows(d, s, literal, out):
    three = d.shape[1] == 3
    for i in range(d.shape[0]):
        dz = d[i, 2] if three else 0.0
        px, py, pz = perpendicular_eq6(d[i, 0], d[i, 1], dz, s, literal)
        out[i, 0] = px
        out[i, 1] = py
        if three:
            out[i, 2] = pz


def bivariate_normal(offsets: ArrayLike, widths: ArrayLike) -> FloatArray:
    """Eq. (1) for offsets Δ = p − p_c (N, d) ft and widths (α, β[, γ]) 1/ft²; returns (N,)."""
    q = as_rows(offsets)
    out = np.empty(q.shape[0])
    _normal_rows(q, *as_widths(widths, q.shape[1]), out)
    return out


def bivariate_gradient(offsets: ArrayLike, widths: ArrayLike) -> FloatArray:
    """Eq. (2): d = ∇f, shape (N, d); points toward the centre."""
    return direction(offsets, widths, "raw")


def symmetric_normal(offsets: ArrayLike, omega: float, *, literal: bool = False) -> FloatArray:
    """Eq. (7): f_N = exp(−ω |Δ|²), shape (N,); ``literal`` gives the printed form."""
    q = as_rows(offsets)
    out = np.empty((q.shape[0], 1))
    _symmetric_rows(q, float(omega), bool(literal), False, out)
    return out[:, 0].copy()


def symmetric_gradient(offsets: ArrayLike, omega: float, *, literal: bool = False) -> FloatArray:
    """Eq. (8)/(10)/(13): f_N·(−2ω Δ), shape (N, d); points toward the centre of f_N."""
    q = as_rows(offsets)
    out = np.empty_like(q)
    _symmetric_rows(q, float(omega), bool(literal), True, out)
    return out


def unit(v: ArrayLike) -> FloatArray:
    """Rows of ``v`` (N, d) scaled to unit length; zero rows stay zero."""
    a = as_rows(v, "v")
    out = np.empty_like(a)
    _unit_rows(a, out)
    return out


def direction(
    offsets: ArrayLike,
    widths: ArrayLike,
    mode: GradientMode = "unit",
    *,
    scale_length: float = 1.0,
) -> FloatArray:
    """The formation's direction field ``d`` (toward the centre), shape (N, d).

    ``mode`` is one of "raw" (eq. (2) as printed, in ft), "unit" (default: its direction),
    "scaled" (eq. (2) in coordinates divided by ``scale_length`` ft) or "radial" (the ray
    to the centre); see :func:`direction_eq2` and docs/paper-notes.md, erratum E1.
    """
    if mode not in GRADIENT_MODES:
        raise ValueError(f"gradient mode {mode!r}; allowed: {', '.join(GRADIENT_MODES)}")
    q = as_rows(offsets)
    out = np.empty_like(q)
    code = GRADIENT_MODES.index(mode)
    _direction_rows(q, *as_widths(widths, q.shape[1]), code, float(scale_length), out)
    return out


def perpendicular(
    d: ArrayLike, circulate: Literal["ccw", "cw"], *, literal: bool = False
) -> FloatArray:
    """The circulating field of eq. (6): ``d`` (N, d) turned by 90° about the z axis.

    (d_y, −d_x) moves a robot counter-clockwise ("ccw") around the centre, (−d_y, d_x)
    clockwise; ``literal=True`` gives the printed (d_x, −d_y) (erratum E3), whose sign
    ``circulate`` flips. Any z component is set to zero.
    """
    if circulate not in ("ccw", "cw"):
        raise ValueError(f"circulate {circulate!r}; allowed: ccw, cw")
    a = as_rows(d, "d")
    out = np.empty_like(a)
    _perp_rows(a, 1.0 if circulate == "ccw" else -1.0, bool(literal), out)
    return out
