"""Avoidance of obstacles and of the other robots, eq. (7), (9)–(11).

    v = Σ_o S_avoid(ρ_o) · d_avoid,o

Corrected form (default): the vector d_avoid points *away* from the obstacle or neighbour, and
S_avoid is evaluated on the distance beyond the avoidance distance D (ft), a parameter separate
from the ring radius d_c. ``shape="unit"`` uses a unit vector away (magnitude set by S_avoid
alone, ≈ 1 at contact); ``shape="gradient"`` uses eq. (10) with the squares of eq. (7),
f_N·2ωΔ, of magnitude 2ωρ·e^(−ωρ²). Literal form (``away=False, normal_literal=True``): the
printed eq. (10), f_N·(−2ωΔ) with f_N of eq. (7) without squares, which points toward the
obstacle and is not even radial.

Obstacles are discs (spheres in 3D) with a radius; by default ρ is the clearance to their
surface, |p − c| − R (``obstacle_measure="surface"``); the paper treats them as points
(``"center"``: ρ = |p − c|). The robot–robot sum runs on the cell list of
:mod:`swarmfield.neighbors` with :func:`avoidance_pair_eq11` as its pair evaluator.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarmfield import _math as fm
from swarmfield._jit import driver, inline, record, scalar, table
from swarmfield.fields.limiting import s_avoid, s_avoid_eq9, s_avoid_ratio_eq9
from swarmfield.fields.normal import as_rows, symmetric_gradient_eq8, symmetric_normal_eq7, unit3
from swarmfield.neighbors import cells, sweep

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

SHAPES = {"unit": 0, "gradient": 1}
SHAPE_UNIT, SHAPE_GRADIENT = 0, 1
#: The code paths of the pair term (a record's ``form``): corrected with the unit vector (the
#: sweep's main form, :data:`swarmfield.neighbors.sweep.MAIN_FORM`) or the gradient (the
#: shape's code), or the printed eq. (10); FORM_ANY: the path read from the record.
FORM_UNIT, FORM_GRADIENT, FORM_LITERAL = SHAPE_UNIT, SHAPE_GRADIENT, 2
FORM_ANY = sweep.ANY_FORM
MEASURES = {"surface": 0, "center": 1}
MEASURE_SURFACE, MEASURE_CENTER = 0, 1
ALGORITHMS = ("auto", "allpairs", "celllist")

COINCIDENT_RHO = 1e-12  # ft; below this two robots count as coincident
COINCIDENT_R2 = COINCIDENT_RHO * COINCIDENT_RHO
MAX_COORD = cells.MAX_COORD
GOLDEN_TURN = 0.3819660112501051  # 2 − φ: the golden angle as a fraction of a turn
SQRT2_FRAC = 0.41421356237309515  # √2 − 1
PAIR_KEY = 1_000_003  # k = lo·PAIR_KEY + hi
POSITION_ERROR = f"active positions must be finite with |coordinate| <= {MAX_COORD:g} ft"


@dataclass(frozen=True, slots=True)
class AvoidanceParams:
    """Parameters of eq. (9)–(11). Lengths in ft, α in 1/ft, ω in 1/ft².

    ``distance`` is the robot–robot avoidance distance D; ``obstacle_distance`` the distance at
    which obstacles start to repel, measured as ``obstacle_measure`` says ("surface": the
    clearance to the obstacle's surface; "center": the distance to its centre, as printed).
    ``tol`` is the neighbour cut-off tolerance (see :func:`cutoff_radius`; 0 = exact, all
    pairs); ``algorithm`` picks the neighbour structure ("auto" = cell list, or all pairs where
    the sum must be exact or the term is not radial).
    """

    alpha: float = 8.0
    omega: float = 0.005
    distance: float = 6.0
    obstacle_distance: float = 2.0
    shape: Literal["unit", "gradient"] = "unit"
    away: bool = True
    normal_literal: bool = False
    tol: float = 1e-9
    algorithm: Literal["auto", "allpairs", "celllist"] = "auto"
    obstacle_measure: Literal["surface", "center"] = "surface"

    def __post_init__(self) -> None:
        for name in ("alpha", "omega", "distance", "obstacle_distance"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0; got {v!r}")
        if self.shape not in SHAPES:
            raise ValueError(f"shape: must be one of unit, gradient; got {self.shape!r}")
        if not 0.0 <= self.tol < 1.0:
            raise ValueError(f"tol: must be in [0, 1); got {self.tol!r}")
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm: must be one of {', '.join(ALGORITHMS)}")
        if self.obstacle_measure not in MEASURES:
            raise ValueError("obstacle_measure: must be one of surface, center")

    @property
    def exact(self) -> bool:
        """True when the robot–robot sum runs over all pairs (tol = 0, or the printed,
        non-radial eq. (7), whose tail no cut-off bounds)."""
        return self.tol == 0.0 or self.normal_literal


AVOIDANCE_DTYPE = np.dtype(
    [
        ("dim", "i8"), ("alpha", "f8"), ("omega", "f8"), ("distance", "f8"),
        ("obstacle_distance", "f8"), ("profile", "i8"), ("sign", "f8"), ("literal", "i8"),
        ("measure", "i8"), ("rc", "f8"), ("rc2", "f8"), ("s0g0", "f8"), ("antisym", "i8"),
        ("enabled", "i8"), ("cls", "i8"), ("form", "i8"),
    ],
    align=True,
)  # fmt: skip


def avoidance_record(params: AvoidanceParams, distance: float | None = None, dim: int = 2):
    """The :data:`AVOIDANCE_DTYPE` record of ``params`` with avoidance distance ``distance``
    (ft; ``params.distance`` when None) for ``dim``-D positions."""
    d = float(params.distance if distance is None else distance)
    r = record(AVOIDANCE_DTYPE)
    code = SHAPES[params.shape]
    rc = math.inf if params.exact else cutoff_radius(params.alpha, params.omega, d,
                                                      params.shape, params.tol)  # fmt: skip
    r.dim = dim
    r.alpha, r.omega, r.distance = params.alpha, params.omega, d
    r.obstacle_distance = params.obstacle_distance
    r.profile = code
    r.sign = 1.0 if params.away else -1.0
    r.literal = int(params.normal_literal)
    r.measure = MEASURES[params.obstacle_measure]
    r.rc = rc
    r.rc2 = rc * rc
    r.s0g0 = float(s_avoid(0.0, params.alpha, d)) * float(shape_factor(0.0, params.omega, code))
    r.antisym = int(not params.normal_literal)
    r.enabled = 1
    r.form = FORM_LITERAL if params.normal_literal else code
    return r


def disabled_record(dim: int = 2) -> np.record:
    """An avoidance record that pairs nothing and repels from no obstacle (avoidance off)."""
    r = record(AVOIDANCE_DTYPE)
    r.dim = dim
    r.alpha, r.omega, r.distance, r.obstacle_distance = 1.0, 1.0, 1.0, 1.0
    r.rc, r.rc2 = -1.0, -1.0
    r.antisym = 1
    return r


# -- the equations ------------------------------------------------------------------------------


@scalar
def shape_g(rho, omega, shape):
    """|d_avoid| at distance ρ: 1 ("unit"), or 2ωρ·e^(−ωρ²) ("gradient", eq. (10) with the
    squares of eq. (7))."""
    if shape == SHAPE_UNIT:
        return 1.0
    return 2.0 * omega * rho * fm.exp(-omega * rho * rho)


@scalar
def avoidance_vector_eq10(dx, dy, dz, A):
    """Eq. (10) for offset Δ = p − p_o from an obstacle or neighbour: d_avoid.

    Corrected: sign·Δ/|Δ| ("unit") or −sign·∇f_N = sign·f_N·2ωΔ ("gradient"); printed
    (``A.literal``): −sign·f_N·(−2ωΔ) with the unsquared f_N of eq. (7). ``A.sign`` is +1 away
    from p_o (corrected) or −1 toward it (the printed sign, which attracts).
    """
    if A.literal or A.profile == SHAPE_GRADIENT:
        gx, gy, gz = symmetric_gradient_eq8(dx, dy, dz, A.omega, A.literal)
        s = -A.sign
        return s * gx, s * gy, s * gz
    ux, uy, uz = unit3(dx, dy, dz)
    return A.sign * ux, A.sign * uy, A.sign * uz


@scalar
def coincident_direction(i, j, dim):
    """Unit vector e_ij for coincident robots i ≠ j (rows), antisymmetric in (i, j).

    k = min(i, j)·1 000 003 + max(i, j); θ = 2π·frac(k·(2 − φ)) (golden-angle sequence). In 2D
    e = (cos θ, sin θ, 0); in 3D z = 1 − 2·frac(k·(√2 − 1)) and
    e = (√(1−z²) cos θ, √(1−z²) sin θ, z). The sign is + for i < j and − for i > j.
    """
    lo = min(i, j)
    hi = max(i, j)
    k = float(lo * PAIR_KEY + hi)
    u = k * GOLDEN_TURN
    u = u - math.floor(u)
    theta = 2.0 * math.pi * u
    c = fm.cos(theta)
    s = fm.sin(theta)
    if dim == 3:
        v = k * SQRT2_FRAC
        v = v - math.floor(v)
        z = 1.0 - 2.0 * v
        rxy = fm.sqrt(max(0.0, 1.0 - z * z))
        ex, ey, ez = rxy * c, rxy * s, z
    else:
        ex, ey, ez = c, s, 0.0
    if i > j:
        return -ex, -ey, -ez
    return ex, ey, ez


@scalar
def avoidance_lane_eq11(dx, dy, dz, r2, A, form):
    """Eq. (11) for one pair where it needs no more than the offset: (tx, ty, tz, ok).

    The term S_avoid(ρ)·d_avoid on robot a from robot b, Δ = p_a − p_b, ρ² = r2 (ft²), ``A``
    the record of a's avoidance class and ``form`` its code path (``A.form``: FORM_UNIT,
    FORM_GRADIENT, FORM_LITERAL) or FORM_ANY (read ``A.form``); ``ok`` is False for coincident
    robots (ρ below COINCIDENT_RHO, corrected form), whose direction
    :func:`avoidance_pair_eq11` draws from the robots' rows. The cell list evaluates it over
    a buffer of pairs of one class in one loop, which LLVM vectorises, with ``form`` a
    constant of that loop: for FORM_UNIT the other paths are no code at all (read from the
    record, LLVM computes every path and selects one).
    """
    form = fm.select(form == FORM_ANY, A.form, form)
    rho = fm.sqrt(r2)
    if form == FORM_LITERAL:
        w = s_avoid_eq9(rho, A.alpha, A.distance)
        vx, vy, vz = avoidance_vector_eq10(dx, dy, dz, A)
        far = w <= 0.0  # no force, even where the printed f_N overflows
        wx = fm.select(far, 0.0, w * vx)
        wy = fm.select(far, 0.0, w * vy)
        wz = fm.select(far, 0.0, w * vz)
        return wx, wy, wz, True
    num, den = s_avoid_ratio_eq9(rho, A.alpha, A.distance)  # S_avoid = num / den
    if form == FORM_UNIT:  # sign·S·Δ/ρ: the unit vector away
        k = A.sign * num / (den * rho)
    else:  # sign·S·f_N·2ωΔ: eq. (10) with the squares of eq. (7)
        k = A.sign * num * (2.0 * A.omega * symmetric_normal_eq7(dx, dy, dz, A.omega, False)) / den
    return k * dx, k * dy, k * dz, r2 >= COINCIDENT_R2


@scalar
def avoidance_pair_eq11(dx, dy, dz, r2, id_a, id_b, A):
    """Eq. (11) for one pair: the term S_avoid(ρ)·d_avoid on robot a from robot b.

    Δ = p_a − p_b, ρ² = r2 (ft²), ``A`` the record of a's avoidance class. Coincident robots
    (ρ < COINCIDENT_RHO) have no direction: they get :func:`coincident_direction` with the
    magnitude S(0)·g(0) (zero for "gradient": the printed "zero at contact"); every other
    pair :func:`avoidance_lane_eq11`. The pair evaluator of the cell list
    (:mod:`swarmfield.neighbors.sweep`).
    """
    tx, ty, tz, ok = avoidance_lane_eq11(dx, dy, dz, r2, A, A.form)
    if ok:
        return tx, ty, tz
    if A.s0g0 == 0.0:
        return 0.0, 0.0, 0.0
    ex, ey, ez = coincident_direction(id_a, id_b, A.dim)
    k = A.sign * A.s0g0
    return k * ex, k * ey, k * ez


@scalar
def obstacle_eq11(qx, qy, qz, radius, A):
    """Eq. (11) for one obstacle at offset Δ = p − c_o (ft) of radius R (ft).

    Returns (vx, vy, vz, clearance): S_avoid(ρ_o; D_o)·d_avoid with ρ_o the clearance
    |Δ| − R ("surface") or the centre distance |Δ| ("center"), and the clearance |Δ| − R.
    """
    dist = fm.sqrt(qx * qx + qy * qy + qz * qz)
    gap = dist - radius
    if not A.enabled:
        return 0.0, 0.0, 0.0, gap
    rho = gap if A.measure == MEASURE_SURFACE else dist
    w = s_avoid_eq9(rho, A.alpha, A.obstacle_distance)
    if w <= 0.0:
        return 0.0, 0.0, 0.0, gap
    vx, vy, vz = avoidance_vector_eq10(qx, qy, qz, A)
    return w * vx, w * vy, w * vz, gap


@inline
def obstacles_eq11(px, py, pz, oc, orad, A):
    """Σ over the obstacles (centres oc (M, 3), radii orad (M,)) of :func:`obstacle_eq11` and
    the least clearance (inf without obstacles; NaN propagates as numpy.minimum does)."""
    fx = 0.0
    fy = 0.0
    fz = 0.0
    clear = math.inf
    for k in range(orad.size):
        vx, vy, vz, gap = obstacle_eq11(px - oc[k, 0], py - oc[k, 1], pz - oc[k, 2], orad[k], A)
        fx += vx
        fy += vy
        fz += vz
        if gap < clear or gap != gap:
            clear = gap
    return fx, fy, fz, clear


# -- the cut-off radius and its error bound ------------------------------------------------------


@driver
def _g_rows(rho, omega, shape, out):
    for i in range(rho.size):
        out[i] = shape_g(rho[i], omega, shape)


def shape_factor(rho: ArrayLike, omega: float, shape: int) -> FloatArray:
    """:func:`shape_g` (|d_avoid| at ρ ft) on an array of any shape; ``shape`` 0 unit, 1
    gradient."""
    arr = np.asarray(rho, dtype=np.float64)
    flat = np.ascontiguousarray(arr).reshape(-1)
    out = np.empty(flat.size)
    _g_rows(flat, float(omega), int(shape), out)
    return out.reshape(arr.shape) if arr.ndim else out[0]


def _bound_profile(rho: float, alpha: float, omega: float, distance: float, code: int) -> float:
    """B(ρ) = S(ρ)·max_{ρ' ≥ ρ} g(ρ'): non-increasing, and ≥ S·g on [ρ, ∞)."""
    if code == SHAPE_UNIT:
        return float(s_avoid(rho, alpha, distance))
    peak = 1.0 / math.sqrt(2.0 * omega)  # g rises up to 1/√(2ω) and falls after
    return float(s_avoid(rho, alpha, distance)) * float(
        shape_factor(max(rho, peak), omega, SHAPE_GRADIENT)
    )


def _check_scalars(alpha: float, omega: float, distance: float, shape: str, tol: float) -> None:
    if shape not in SHAPES:
        raise ValueError(f"shape must be one of {sorted(SHAPES)}, got {shape!r}")
    for name, value in (("alpha", alpha), ("omega", omega), ("distance", distance)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value}")
    if not 0.0 <= tol < 1.0:
        raise ValueError(f"tol must be in [0, 1), got {tol}")


def cutoff_radius(alpha: float, omega: float, distance: float, shape: str, tol: float) -> float:
    """Cut-off radius r_c (ft): pairs farther apart than r_c are dropped.

    r_c is the smallest ρ ≥ D such that S(ρ')·g(ρ') < tol for every ρ' > r_c, so **each
    dropped term is smaller than tol in magnitude**. ``tol = 0`` gives r_c = ∞ (exact).

    - "unit": closed form r_c = D + ln((1 − tol)/tol)/α (where S(r_c) = tol).
    - "gradient": with B(ρ) = S(ρ)·g(max(ρ, 1/√(2ω))) ≥ S·g on [ρ, ∞) and non-increasing,
      r_c solves B(r_c) = tol by bisection (conservative: the bracket's upper end).

    Error bound. Let h = S·g. The dropped part of robot i's sum is at most Σ_{ρ_j > r_c} h(ρ_j).
    For neighbours scattered with density n (robots/ft², Poisson or uniform), its mean is
    ∫_{r_c}^∞ n·2πρ·h(ρ) dρ (2D; 4πρ² in 3D). With S(ρ) ≤ e^(−α(ρ−D)) and g ≤ G = max_{ρ ≥ r_c} g
    (G = 1 for "unit") this is at most, in closed form,

        2D:  n · G · 2π · e^(−α(r_c−D)) · (r_c/α + 1/α²)
        3D:  n · G · 4π · e^(−α(r_c−D)) · (r_c²/α + 2r_c/α² + 2/α³).

    For a worst case over configurations: if no ball of radius R ≥ r_c around robot i holds more
    than n·V_d(R) other robots (V_2 = πR², V_3 = 4πR³/3), integrating by parts gives the same
    closed form plus n·V_d(r_c)·tol. :func:`truncation_bound` evaluates both.
    """
    _check_scalars(alpha, omega, distance, shape, tol)
    if tol == 0.0:
        return math.inf
    code = SHAPES[shape]
    if code == SHAPE_UNIT:
        return max(distance, distance + (math.log1p(-tol) - math.log(tol)) / alpha)
    lo = distance
    if _bound_profile(lo, alpha, omega, distance, code) <= tol:
        return lo
    step = 1.0 / alpha
    hi = distance + step
    while _bound_profile(hi, alpha, omega, distance, code) > tol:
        lo = hi
        step *= 2.0
        hi = distance + step
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _bound_profile(mid, alpha, omega, distance, code) > tol:
            lo = mid
        else:
            hi = mid
    return hi


def truncation_bound(
    alpha: float,
    omega: float,
    distance: float,
    shape: str,
    tol: float,
    density: float,
    *,
    dim: int = 2,
    worst_case: bool = False,
) -> float:
    """Upper bound on |cut-off sum − exact sum| per robot (field units).

    ``density`` is n in robots/ft² (dim 2) or robots/ft³ (dim 3). With ``worst_case=False``
    this bounds the mean dropped magnitude for neighbours of density n (Poisson or uniform);
    with ``worst_case=True`` it bounds every configuration in which no ball of radius R ≥ r_c
    around the robot holds more than n·V_d(R) others. See :func:`cutoff_radius` for formulas.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    if not density >= 0.0:
        raise ValueError(f"density must be >= 0, got {density}")
    rc = cutoff_radius(alpha, omega, distance, shape, tol)
    if math.isinf(rc):
        return 0.0
    decay = math.exp(-alpha * (rc - distance))
    gmax = 1.0
    if SHAPES[shape] == SHAPE_GRADIENT:
        gmax = float(shape_factor(max(rc, 1.0 / math.sqrt(2.0 * omega)), omega, SHAPE_GRADIENT))
    if dim == 2:
        tail = 2.0 * math.pi * decay * (rc / alpha + 1.0 / alpha**2)
        ball = math.pi * rc**2
    else:
        tail = 4.0 * math.pi * decay * (rc**2 / alpha + 2.0 * rc / alpha**2 + 2.0 / alpha**3)
        ball = 4.0 * math.pi * rc**3 / 3.0
    bound = density * gmax * tail
    if worst_case:
        bound += density * ball * tol
    return bound


# -- array drivers -------------------------------------------------------------------------------

#: This module, for the entry points: numba caches an entry point that hands a compiled
#: function to another only when it reaches that function as a module attribute.
_here = sys.modules[__name__]


@driver
def _obstacle_rows(p, oc, orad, At, out, clearance):
    A = At[0]
    three = p.shape[1] == 3
    for i in range(p.shape[0]):
        pz = p[i, 2] if three else 0.0
        fx, fy, fz, c = obstacles_eq11(p[i, 0], p[i, 1], pz, oc, orad, A)
        out[i, 0] = fx
        out[i, 1] = fy
        if three:
            out[i, 2] = fz
        clearance[i] = c


def _as3(a: FloatArray) -> FloatArray:
    """Rows (M, 2|3) padded to (M, 3) with z = 0."""
    out = np.zeros((a.shape[0], 3))
    out[:, : a.shape[1]] = a
    return out


def obstacle_avoidance(
    positions: ArrayLike,
    centers: ArrayLike,
    radii: ArrayLike,
    params: AvoidanceParams,
) -> tuple[FloatArray, FloatArray]:
    """Sum of eq. (11) over obstacles (discs, or spheres in 3D). Returns the field (N, d) and
    each robot's least clearance to an obstacle surface (N,) in ft (inf without obstacles)."""
    p = as_rows(positions, "positions")
    dim = p.shape[1]
    c = np.asarray(centers, dtype=np.float64).reshape(-1, dim)
    r = np.ascontiguousarray(radii, dtype=np.float64).reshape(-1)
    if r.size != c.shape[0]:
        raise ValueError(f"radii: {r.size} values for {c.shape[0]} obstacle centres")
    out = np.zeros_like(p)
    clearance = np.empty(p.shape[0])
    At = table(AVOIDANCE_DTYPE, [avoidance_record(params, dim=dim)])
    _obstacle_rows(p, _as3(c), r, At, out, clearance)
    return out, clearance


@driver
def _robot_sums(p, ids, table, tab, exact, rc, out, nearest):
    """Robot–robot sums of the live rows ``ids`` of p (N, 2|3) on the cell list (one cell of
    infinite side, every pair, when ``exact``)."""
    m = ids.size
    dim = p.shape[1]
    ws = cells.workspace(m)
    X = np.empty((m, dim))
    for t in range(m):
        for k in range(dim):
            X[t, k] = p[ids[t], k]
    if exact:  # every pair: one cell of infinite side
        rc = math.inf
    ok, dense, nx, ny, nz, mask = cells.build(X, dim, ids, tab, rc, ws)
    if ok:
        sweep.sweep(_here.avoidance_pair_eq11, _here.avoidance_lane_eq11, table, dense, dim == 3,
                    nx, ny, nz, mask, rc * rc, ws)  # fmt: skip
    if not ok:
        return False
    for u in range(m):
        i = ws.sid[u]
        for k in range(dim):
            out[i, k] = ws.acc[u, k]
        nearest[i] = fm.sqrt(ws.acc[u, 3])
    return True


def robot_avoidance(
    positions: ArrayLike,
    active: ArrayLike,
    params: AvoidanceParams,
    *,
    distance: float | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Eq. (11) summed over the other active robots. Returns the field (N, d) and each robot's
    distance to its nearest active neighbour (N,) ft (inf beyond the cut-off or when alone).

    ``distance`` overrides ``params.distance`` (used for ``avoidance.distance = "auto"``).
    Inactive robots neither feel nor exert forces; their rows are zero.
    """
    p = as_rows(positions, "positions")
    n, dim = p.shape
    a = np.ascontiguousarray(active)
    if a.shape != (n,) or a.dtype != np.bool_:
        raise ValueError(f"active: expected a boolean array of shape ({n},), got {a.shape}")
    ids = np.flatnonzero(a).astype(np.int64)
    out = np.zeros_like(p)
    nearest = np.full(n, np.inf)
    if ids.size < 2:
        if ids.size and not np.all(np.abs(p[ids]) <= MAX_COORD):
            raise ValueError(POSITION_ERROR)
        return out, nearest
    tab_ = table(AVOIDANCE_DTYPE, [avoidance_record(params, distance, dim)])
    exact = params.exact or params.algorithm == "allpairs"
    rc = float(tab_[0]["rc"]) if not params.exact else math.inf
    tab = np.zeros(ids.size, dtype=np.int64)
    if not _robot_sums(p, ids, tab_, tab, exact, rc if not exact else 1.0, out, nearest):
        raise ValueError(POSITION_ERROR)
    return out, nearest


__all__ = [
    "AVOIDANCE_DTYPE",
    "AvoidanceParams",
    "avoidance_pair_eq11",
    "avoidance_record",
    "avoidance_vector_eq10",
    "coincident_direction",
    "cutoff_radius",
    "disabled_record",
    "obstacle_avoidance",
    "obstacle_eq11",
    "obstacles_eq11",
    "robot_avoidance",
    "truncation_bound",
]
