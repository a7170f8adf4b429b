"""The formation field: eq. (6), (15) and the formation part of (16), in 2D and 3D.

    v = S_out(r)·(−d) + N⊥(r)·d⊥ + S_in(r)·d          (+ the plane term of a 3D ring)

``d`` is the direction toward the formation centre (eq. (2), in one of the modes of
:func:`swarmfield.fields.normal.direction_eq2`), ``r`` the robot's radius from the centre and
d⊥ the circulating field. The formation is evaluated in its own frame, turned by ``heading``
(rad) about the vertical axis, so an ellipse (α ≠ β) turns with a path (Sec. III-D).

3D (the trivariate extension of Sec. VI), ``shape``:

- ``"shell"``: the direct trivariate form. f = exp(−αx² − βy² − γz²), d from its gradient,
  the limiting functions on the ellipsoidal radius: robots spread over the ellipsoid surface.
  Circulation (if any) is about the plane normal.
- ``"ring"`` (the default in 3D, and the only shape in 2D): a band in the plane through the
  centre with normal ``plane_normal`` (in the formation frame). The bivariate field acts on the
  in-plane offset (a, b) along the plane's axes e1, e2, with the limiting functions on the
  in-plane radius, and a plane term holds robots to the plane: eq. (5) applied to the signed
  distance h from the plane with its band at 0, S_in(h; α_plane, 0) = σ(α_plane·h) − 1/2,
  along −n̂ (the direction of the normal component of the trivariate gradient). Like S_in it
  vanishes on the plane, grows linearly (slope α_plane/4) and saturates at 1/2.

:func:`formation_eq6` is the equation for one robot; the array functions here and the fused
step are drivers over it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from swarmfield import _math as fm
from swarmfield._jit import driver, record, scalar, table
from swarmfield.fields.limiting import (
    n_perp_eq4,
    s_in,
    s_in_eq5,
    s_out,
    s_out_eq3,
)
from swarmfield.fields.normal import (
    GRAD_UNIT,
    GRADIENT_MODES,
    GradientMode,
    as_rows,
    direction_eq2,
    perpendicular_eq6,
)

FloatArray = NDArray[np.float64]

Circulate = Literal["ccw", "cw", "none"]
RadiusMode = Literal["elliptical", "euclidean"]
Shape = Literal["ring", "shell"]

RADIUS_ELLIPTICAL, RADIUS_EUCLIDEAN = 0, 1
SHAPE_RING, SHAPE_SHELL = 0, 1
INNER_S_IN, INNER_S_ATTRACT = 0, 1
#: A formation record's ``form``, its code path: FORM_MAIN for the common shape (a 2D ring,
#: Table I's: d of unit length, the limiting functions on with S_in inside, circulating, the
#: corrected d⊥ and N⊥), FORM_OTHER for any other (3D rings have the plane term).
#: :func:`formation_eq6` takes the path as an argument: FORM_MAIN, a constant of the fused
#: step's loop over robots, leaves the other paths no code at all (read from the record, LLVM
#: computes every path and selects one); FORM_ANY reads the record.
FORM_MAIN, FORM_OTHER, FORM_ANY = 0, 1, -1

#: Table I, "Circling Center Point": α = β = 3.0910 (= ln 22) 1/ft², d_c = 10 ft, α_A = 0.2,
#: α_B = 0.001, α_C = 1 (1/ft). The defaults of :class:`FormationParams`.
TABLE_I_CIRCLE = {"widths": (3.0910, 3.0910), "d_c": 10.0, "alpha_out": 0.2,
                  "alpha_perp": 0.001, "alpha_in": 1.0}  # fmt: skip


@dataclass(frozen=True, slots=True)
class FormationParams:
    """Parameters of the formation field (units: widths 1/ft², lengths ft, steepness 1/ft).

    The defaults are Table I's circling column (``FormationParams()`` is the paper's ring).

    Attributes
    ----------
    widths : α, β (and γ in 3D) of eq. (1); their count sets the dimension.
    d_c : band radius of eq. (4)–(5); the semi-major axis of the band when α ≠ β.
    alpha_out, alpha_perp, alpha_in : steepness of S_out, N⊥, S_in (Table I α_A, α_B, α_C).
    circulate : "ccw", "cw" or "none" (no d⊥ term, as in eq. (16)).
    gradient : how d is formed from eq. (2) (see :func:`~swarmfield.fields.normal.direction`).
    scale_length : L for ``gradient="scaled"``; ``None`` means d_c.
    radius : "elliptical" evaluates the limiting functions on ρ = sqrt(Σ w_k Δ_k² / min w), so
        the band follows an f-contour; "euclidean" uses |Δ|. The two agree when α = β.
    perp_literal : use the printed (d_x, −d_y) instead of d turned by 90°.
    n_perp_literal : use the printed exp(−α⊥(r − d_c)) instead of exp(−α⊥(r − d_c)²).
    limiting : ``False`` drops S_out and S_in and uses plain d (the paper's Fig. 6).
    inner : "s_in" (default) or "s_attract": the literal second term of eq. (16).
    alpha_attract : steepness used when ``inner="s_attract"``.
    shape : 3D only: "ring" (a band in a plane) or "shell" (the ellipsoid surface).
    plane_normal : 3D ring: the normal of the band's plane in the formation frame.
    alpha_plane : 3D ring: steepness (1/ft) of the plane term.
    """

    widths: tuple[float, ...] = TABLE_I_CIRCLE["widths"]
    d_c: float = TABLE_I_CIRCLE["d_c"]
    alpha_out: float = TABLE_I_CIRCLE["alpha_out"]
    alpha_perp: float = TABLE_I_CIRCLE["alpha_perp"]
    alpha_in: float = TABLE_I_CIRCLE["alpha_in"]
    circulate: Circulate = "ccw"
    gradient: GradientMode = "unit"
    scale_length: float | None = None
    radius: RadiusMode = "elliptical"
    perp_literal: bool = False
    n_perp_literal: bool = False
    limiting: bool = True
    inner: Literal["s_in", "s_attract"] = "s_in"
    alpha_attract: float = 20.0
    shape: Shape = "ring"
    plane_normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    alpha_plane: float = 1.0

    def __post_init__(self) -> None:
        w = tuple(float(x) for x in self.widths)
        if len(w) not in (2, 3) or not all(math.isfinite(x) and x > 0 for x in w):
            raise ValueError(f"widths: must be 2 or 3 finite numbers > 0 (1/ft²); got {w}")
        object.__setattr__(self, "widths", w)
        for name in ("d_c", "alpha_out", "alpha_perp", "alpha_in", "alpha_plane"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0; got {v!r}")
        checks = (
            ("circulate", ("ccw", "cw", "none")),
            ("gradient", GRADIENT_MODES),
            ("radius", ("elliptical", "euclidean")),
            ("inner", ("s_in", "s_attract")),
            ("shape", ("ring", "shell")),
        )
        for name, allowed in checks:
            if getattr(self, name) not in allowed:
                v = getattr(self, name)
                raise ValueError(f"{name}: must be one of {', '.join(allowed)}; got {v!r}")
        n = np.asarray(self.plane_normal, dtype=np.float64)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or not np.linalg.norm(n) > 0:
            raise ValueError(f"plane_normal: must be 3 finite numbers, not all 0; got {n}")
        if self.shape == "shell" and len(w) != 3:
            raise ValueError("shape: 'shell' needs 3 widths (alpha, beta, gamma)")

    @property
    def dim(self) -> int:
        """Spatial dimension d (2 or 3)."""
        return len(self.widths)


# -- the record the compiled code reads ----------------------------------------------------------

FORMATION_DTYPE = np.dtype(
    [
        ("wx", "f8"), ("wy", "f8"), ("wz", "f8"),  # α, β, γ (γ = 0 for a ring)
        ("ex", "f8"), ("ey", "f8"), ("ez", "f8"),  # w / min w: the elliptical radius
        ("d_c", "f8"), ("alpha_out", "f8"), ("alpha_perp", "f8"), ("alpha_in", "f8"),
        ("alpha_plane", "f8"), ("alpha_attract", "f8"), ("scale_length", "f8"),
        ("circulate", "f8"),  # +1 ccw, −1 cw, 0 none
        ("gradient", "i8"), ("radius", "i8"), ("perp_literal", "i8"), ("n_perp_literal", "i8"),
        ("limiting", "i8"), ("inner", "i8"), ("geometry", "i8"), ("tilted", "i8"), ("plane", "i8"),
        ("form", "i8"),  # FORM_MAIN or FORM_OTHER
        ("e1x", "f8"), ("e1y", "f8"), ("e1z", "f8"),  # the plane's axes in the formation frame
        ("e2x", "f8"), ("e2y", "f8"), ("e2z", "f8"),
        ("nx", "f8"), ("ny", "f8"), ("nz", "f8"),
    ],
    align=True,
)  # fmt: skip


def plane_basis(normal: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Orthonormal (e1, e2, n̂) with n̂ ∥ ``normal``: e1 is the frame's x axis projected into
    the plane (its y axis when the normal is along x), e2 = n̂ × e1."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = ref - n * (ref @ n)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return e1, e2, n


def formation_record(params: FormationParams) -> np.record:
    """The :data:`FORMATION_DTYPE` record of ``params`` (what the compiled code reads)."""
    r = record(FORMATION_DTYPE)
    w = np.asarray(params.widths, dtype=np.float64)
    shell = params.shape == "shell" and w.size == 3
    plane_w = w if shell else w[:2]
    e = w / plane_w.min()
    r.wx, r.wy = w[0], w[1]
    r.wz = w[2] if shell else 0.0
    r.ex, r.ey = e[0], e[1]
    r.ez = e[2] if shell else 0.0
    r.d_c = params.d_c
    r.alpha_out, r.alpha_perp, r.alpha_in = params.alpha_out, params.alpha_perp, params.alpha_in
    r.alpha_plane, r.alpha_attract = params.alpha_plane, params.alpha_attract
    r.scale_length = params.d_c if params.scale_length is None else params.scale_length
    r.circulate = {"ccw": 1.0, "cw": -1.0, "none": 0.0}[params.circulate]
    r.gradient = GRADIENT_MODES.index(params.gradient)
    r.radius = RADIUS_EUCLIDEAN if params.radius == "euclidean" else RADIUS_ELLIPTICAL
    r.perp_literal = int(params.perp_literal)
    r.n_perp_literal = int(params.n_perp_literal)
    r.limiting = int(params.limiting)
    r.inner = INNER_S_ATTRACT if params.inner == "s_attract" else INNER_S_IN
    r.geometry = SHAPE_SHELL if shell else SHAPE_RING
    r.plane = int(w.size == 3 and not shell)
    e1, e2, n = plane_basis(params.plane_normal if w.size == 3 else (0.0, 0.0, 1.0))
    r.tilted = int(not (np.array_equal(n, [0.0, 0.0, 1.0]) and np.array_equal(e1, [1, 0, 0])))
    r.e1x, r.e1y, r.e1z = e1
    r.e2x, r.e2y, r.e2z = e2
    r.nx, r.ny, r.nz = n
    main = (
        r.geometry == SHAPE_RING and not r.tilted and not r.plane and r.gradient == GRAD_UNIT
        and r.limiting and r.inner == INNER_S_IN and r.circulate != 0.0
        and not r.perp_literal and not r.n_perp_literal
    )  # fmt: skip
    r.form = FORM_MAIN if main else FORM_OTHER
    return r


def formation_table(params: list[FormationParams] | tuple[FormationParams, ...]) -> np.recarray:
    """One :data:`FORMATION_DTYPE` record per entry (the per-group table of the fused step)."""
    return table(FORMATION_DTYPE, [formation_record(p) for p in params])


@functools.lru_cache(maxsize=64)
def _one_table(params: FormationParams) -> np.recarray:
    """:func:`formation_table` of one formation, kept: the array functions below are called
    once per recorded frame with the same formation (the metrics), and building the record
    cost more than the function. Read by the kernels, never written."""
    return formation_table([params])


# -- one robot ----------------------------------------------------------------------------------


@scalar
def to_local(qx, qy, qz, ch, sh, turned, F):
    """World offset Δ = p − c → (a, b, h): the formation frame (turned by the heading, with
    cosine ch and sine sh, when ``turned``), then the plane's axes e1, e2, n̂ of ``F``."""
    return _to_local(qx, qy, qz, ch, sh, turned, F.tilted, F)


@scalar
def _to_local(qx, qy, qz, ch, sh, turned, tilted, F):
    """:func:`to_local`, with F's plane tilted or not (``tilted``)."""
    if turned:
        lx = qx * ch + qy * sh
        ly = qx * (-sh) + qy * ch
    else:
        lx = qx
        ly = qy
    if tilted:
        return (
            lx * F.e1x + ly * F.e1y + qz * F.e1z,
            lx * F.e2x + ly * F.e2y + qz * F.e2z,
            lx * F.nx + ly * F.ny + qz * F.nz,
        )
    return lx, ly, qz


@scalar
def to_world(va, vb, vh, ch, sh, turned, tilted, F):
    """Inverse of :func:`to_local` for a vector (va, vb, vh), F's plane ``tilted`` or not."""
    if tilted:
        vx = va * F.e1x + vb * F.e2x + vh * F.nx
        vy = va * F.e1y + vb * F.e2y + vh * F.ny
        vz = va * F.e1z + vb * F.e2z + vh * F.nz
    else:
        vx = va
        vy = vb
        vz = vh
    if turned:
        return vx * ch + vy * (-sh), vx * sh + vy * ch, vz
    return vx, vy, vz


@scalar
def formation_radius_r(a, b, h, F):
    """The radius (ft) on which the limiting functions act, from local (a, b, h).

    Ring: the in-plane radius; shell: the ellipsoidal one. "elliptical":
    sqrt(Σ (w_k / min w)·Δ_k²), so the band is an f-contour; "euclidean": |Δ|. (One square
    root of the selected sum: no branch.)
    """
    shell = F.geometry == SHAPE_SHELL
    euclid = F.radius == RADIUS_EUCLIDEAN
    plain = a * a + b * b
    scaled = a * a * F.ex + b * b * F.ey
    s = fm.select(
        shell,
        fm.select(euclid, plain + h * h, scaled + h * h * F.ez),
        fm.select(euclid, plain, scaled),
    )
    return fm.sqrt(s)


@scalar
def formation_eq6(qx, qy, qz, ch, sh, turned, F, attract_rho, form):
    """Eq. (6) for one robot at offset Δ = p − c (ft, world): each term in world coordinates.

    Returns (out, perp, inner, plane), four 3-vectors: S_out·(−d), N⊥·d⊥, S_in·d (or
    S_attract(ρ_attract)·d with ``inner = "s_attract"``, the printed eq. (16); or plain d with
    ``limiting`` off), and the plane term of a 3D ring (zero otherwise). ``attract_rho`` is the
    distance (ft) to the attractive point (used only by "s_attract"). ``form`` is the code path:
    F's own (``F.form``) or FORM_ANY (the path read from F's fields; the same values).
    """
    main = form == FORM_MAIN  # the common shape's flags as constants (see FORM_MAIN)
    tilted = fm.select(main, 0, F.tilted)
    ring = fm.select(main, True, F.geometry == SHAPE_RING)
    limiting = fm.select(main, 1, F.limiting)
    circulating = fm.select(main, True, F.circulate != 0.0)
    a, b, h = _to_local(qx, qy, qz, ch, sh, turned, tilted, F)
    r = formation_radius_r(a, b, h, F)
    hd = 0.0 if ring else h  # a ring's d lies in its plane
    gradient = fm.select(main, GRAD_UNIT, F.gradient)
    dx, dy, dz = direction_eq2(a, b, hd, F.wx, F.wy, F.wz, gradient, F.scale_length)
    if limiting:
        so = s_out_eq3(r, F.alpha_out)
        ox, oy, oz = -so * dx, -so * dy, -so * dz
        # S_attract(ρ) of eq. (12) is eq. (5) with d_c = 0: S_in(ρ; α_attract, 0), the same
        # bits; one sigmoid of the selected arguments (no branch)
        attract = fm.select(main, False, F.inner == INNER_S_ATTRACT)
        si = s_in_eq5(
            fm.select(attract, attract_rho, r),
            fm.select(attract, F.alpha_attract, F.alpha_in),
            fm.select(attract, 0.0, F.d_c),
        )
        ix, iy, iz = si * dx, si * dy, si * dz
    else:
        ox, oy, oz = 0.0, 0.0, 0.0
        ix, iy, iz = dx, dy, dz
    s = F.circulate
    if circulating:
        band = n_perp_eq4(r, F.alpha_perp, F.d_c, fm.select(main, 0, F.n_perp_literal))
        px, py, pz = perpendicular_eq6(dx, dy, dz, s, fm.select(main, 0, F.perp_literal))
        vx, vy, vz = band * px, band * py, band * pz
    else:
        vx, vy, vz = 0.0, 0.0, 0.0
    if fm.select(main, 0, F.plane):
        hz = -s_in_eq5(h, F.alpha_plane, 0.0)
    else:
        hz = 0.0
    return (
        to_world(ox, oy, oz, ch, sh, turned, tilted, F),
        to_world(vx, vy, vz, ch, sh, turned, tilted, F),
        to_world(ix, iy, iz, ch, sh, turned, tilted, F),
        to_world(0.0, 0.0, hz, ch, sh, turned, tilted, F),
    )


# -- array drivers -------------------------------------------------------------------------------


@driver
def _terms_rows(q, ch, sh, turned, Ft, rho, out):
    """out[k] (4, N, 3): the four terms of eq. (6) for offsets q (N, 2|3), attract ρ (N,)."""
    F = Ft[0]
    three = q.shape[1] == 3
    for i in range(q.shape[0]):
        qz = q[i, 2] if three else 0.0
        terms = formation_eq6(q[i, 0], q[i, 1], qz, ch, sh, turned, F, rho[i], FORM_ANY)
        for k in range(4):
            out[k, i, 0] = terms[k][0]
            out[k, i, 1] = terms[k][1]
            out[k, i, 2] = terms[k][2]


@driver
def _radius_rows(local, Ft, out):
    F = Ft[0]
    three = local.shape[1] == 3
    for i in range(local.shape[0]):
        lz = local[i, 2] if three else 0.0
        a, b, h = to_local(local[i, 0], local[i, 1], lz, 1.0, 0.0, False, F)
        out[i] = formation_radius_r(a, b, h, F)


@driver
def _plane_rows(local, Ft, out):
    F = Ft[0]
    three = local.shape[1] == 3
    for i in range(local.shape[0]):
        lz = local[i, 2] if three else 0.0
        out[i] = to_local(local[i, 0], local[i, 1], lz, 1.0, 0.0, False, F)[2]


@driver
def _frame_rows(q, ch, sh, inverse, out):
    for i in range(q.shape[0]):
        x = q[i, 0]
        y = q[i, 1]
        if inverse:
            out[i, 0] = x * ch + y * (-sh)
            out[i, 1] = x * sh + y * ch
        else:
            out[i, 0] = x * ch + y * sh
            out[i, 1] = x * (-sh) + y * ch
        for k in range(2, q.shape[1]):
            out[i, k] = q[i, k]


def rotation(theta: float) -> FloatArray:
    """2×2 rotation matrix by ``theta`` rad (counter-clockwise)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def to_frame(offsets: ArrayLike, heading: float) -> FloatArray:
    """World offsets (N, d) expressed in a frame turned by ``heading`` rad about the z axis."""
    q = as_rows(offsets)
    if heading == 0.0:
        return q.copy()
    out = np.empty_like(q)
    _frame_rows(q, float(np.cos(heading)), float(np.sin(heading)), False, out)
    return out


def from_frame(vectors: ArrayLike, heading: float) -> FloatArray:
    """Inverse of :func:`to_frame` for vectors (N, d)."""
    v = as_rows(vectors, "vectors")
    if heading == 0.0:
        return v.copy()
    out = np.empty_like(v)
    _frame_rows(v, float(np.cos(heading)), float(np.sin(heading)), True, out)
    return out


def _check_dim(q: FloatArray, params: FormationParams) -> None:
    if q.shape[1] != params.dim:
        raise ValueError(f"positions are {q.shape[1]}D but the formation has {params.dim} widths")


def formation_radius(local: ArrayLike, params: FormationParams) -> FloatArray:
    """Radius (N,) ft on which the limiting functions act, for frame-local offsets (N, d)
    (:func:`to_frame` of p − c): in-plane for a ring, ellipsoidal for a shell."""
    q = as_rows(local, "local")
    _check_dim(q, params)
    out = np.empty(q.shape[0])
    _radius_rows(q, _one_table(params), out)
    return out


def plane_offset(local: ArrayLike, params: FormationParams) -> FloatArray:
    """Signed distance (N,) ft of frame-local offsets from the band's plane (3D ring; 0 in 2D)."""
    q = as_rows(local, "local")
    _check_dim(q, params)
    out = np.empty(q.shape[0])
    _plane_rows(q, _one_table(params), out)
    return out


TERM_NAMES = ("out", "perp", "in", "plane")


def formation_terms(
    positions: ArrayLike,
    center: ArrayLike,
    params: FormationParams,
    *,
    heading: float = 0.0,
    attract_distance: ArrayLike | None = None,
) -> dict[str, FloatArray]:
    """Each term of the formation field separately, in world coordinates, each (N, d).

    Keys: ``"out"`` (S_out·(−d)), ``"perp"`` (N⊥·d⊥; zeros when circulate is "none"),
    ``"in"`` (S_in·d) and ``"plane"`` (the plane term of a 3D ring; zeros otherwise). With
    ``params.limiting`` false, ``"out"`` is zero and ``"in"`` is the plain d.
    ``attract_distance`` (N,) ft is needed only for ``inner="s_attract"``.
    """
    p = as_rows(positions, "positions")
    _check_dim(p, params)
    q = p - np.asarray(center, dtype=np.float64).reshape(1, -1)
    n, dim = q.shape
    if params.limiting and params.inner == "s_attract":
        if attract_distance is None:
            raise ValueError("inner='s_attract' needs the distance to the attractive point")
        rho = np.ascontiguousarray(attract_distance, dtype=np.float64).reshape(n)
    else:
        rho = np.zeros(n)
    out = np.empty((4, n, 3))
    _terms_rows(
        np.ascontiguousarray(q),
        float(np.cos(heading)),
        float(np.sin(heading)),
        heading != 0.0,
        _one_table(params),
        rho,
        out,
    )
    return {name: out[k, :, :dim].copy() for k, name in enumerate(TERM_NAMES)}


def formation_field(
    positions: ArrayLike,
    center: ArrayLike,
    params: FormationParams,
    *,
    heading: float = 0.0,
    attract_distance: ArrayLike | None = None,
) -> FloatArray:
    """Eq. (6): the sum of :func:`formation_terms`, shape (N, d)."""
    t = formation_terms(
        positions, center, params, heading=heading, attract_distance=attract_distance
    )
    return ((t["out"] + t["perp"]) + t["in"]) + t["plane"]


def ring_radius(params: FormationParams) -> float:
    """The radius r* (ft) where S_in(r) = S_out(r): where the radial field vanishes.

    For Table I (α_out = 0.2, α_in = 1, d_c = 10) r* ≈ 10.45 ft. With ``limiting`` off (or the
    literal eq. (16) inner term) there is no band and the result is 0.
    """
    if not params.limiting or params.inner != "s_in":
        return 0.0
    return _ring_radius(params.alpha_in, params.d_c, params.alpha_out)


def _ring_radius(alpha_in: float, d_c: float, alpha_out: float) -> float:
    def g(r: float) -> float:
        return float(s_in(r, alpha_in, d_c) - s_out(r, alpha_out))

    hi = max(d_c, 1.0)
    while g(hi) <= 0.0:
        hi *= 2.0
    return float(brentq(g, 0.0, hi, xtol=1e-12))


def band_axes(params: FormationParams) -> tuple[float, ...]:
    """Semi-axes (ft) of the band where S_in = S_out, along the formation's own axes.

    Ring: (a, b) along e1, e2 of its plane (the frame's x, y in 2D); shell: (a, b, c). With
    radius "elliptical" the axis along w_k is r*·sqrt(min w / w_k); "euclidean": r* each.
    """
    r = ring_radius(params) or params.d_c
    w = np.asarray(params.widths if params.shape == "shell" else params.widths[:2])
    if params.radius == "euclidean":
        return tuple(float(r) for _ in w)
    return tuple(float(r * np.sqrt(w.min() / wk)) for wk in w)


def band_perimeter(params: FormationParams) -> float:
    """Length (ft) of a ring's band (Ramanujan's ellipse perimeter of :func:`band_axes`)."""
    a, b = band_axes(params)[:2]
    h = ((a - b) / (a + b)) ** 2
    return float(np.pi * (a + b) * (1.0 + 3.0 * h / (10.0 + np.sqrt(4.0 - 3.0 * h))))


def band_area(params: FormationParams) -> float:
    """Surface area (ft²) of a shell's band (Knud Thomsen's ellipsoid formula, ≤ 1.1 %)."""
    a, b, c = band_axes(params)
    p = 1.6075
    return float(4.0 * np.pi * (((a * b) ** p + (a * c) ** p + (b * c) ** p) / 3.0) ** (1.0 / p))


def even_spacing(params: FormationParams, n: int) -> float:
    """Straight-line distance (ft) between neighbours of ``n`` robots spread evenly on the band.

    Ring: the arc P/n shortened to its chord, (P/n)·sin(π/n)/(π/n) (= 2 r* sin(π/n) on a
    circle). Shell: the side of the triangular lattice with n points on the surface area A,
    sqrt(2A / (√3 n)). n is taken as at least 2.
    """
    n = max(int(n), 2)
    if params.shape == "shell" and params.dim == 3:
        return float(np.sqrt(2.0 * band_area(params) / (np.sqrt(3.0) * n)))
    return float(band_perimeter(params) / n * (np.sin(np.pi / n) / (np.pi / n)))
