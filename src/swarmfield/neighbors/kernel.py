"""Shared math of robot–robot avoidance: eq. (7), (9)–(11) of Barnes et al., corrected.

For robot i and an active neighbour j at distance ρ = |p_i − p_j| (ft) the term is

    sign · S(ρ) · g(ρ) · e_ij,        e_ij = (p_i − p_j) / ρ (unit vector away from j),

    S(ρ) = 1 − 1 / (1 + e^(−α(ρ − D)))            eq. (9), avoidance distance D for d_c,
    g(ρ) = 1                                        shape "unit",
    g(ρ) = 2ωρ · e^(−ωρ²)                           shape "gradient": |eq. (10)| with the
                                                    squares of eq. (7) restored.

``sign = +1`` points away from the neighbour (the corrected default); ``sign = −1`` is the
printed, literal sign of eq. (10)–(11), which attracts. See docs/paper-notes.md and ERRATA
rows (7), (9), (10)–(11).

Coincident robots (ρ < ``COINCIDENT_RHO``) have no direction. They get a deterministic
pseudo-random unit vector derived from the two robot ids only (:func:`coincident_scalar`),
antisymmetric (e_ij = −e_ji), with the magnitude S(0)·g(0). With shape "gradient" g(0) = 0, so
coincident robots do not push each other at all (the "zero at contact" of ERRATA (10)–(11)).

The scalar functions here are plain Python on :mod:`math`; :mod:`.celllist` compiles them with
numba, and each has a numpy twin that performs the same operations in the same order
(:func:`coefficient_scalar` / :func:`coefficient`, …), so the compiled and the numpy paths
differ only by the rounding of exp and by summation order.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.int64]

SHAPES = {"unit": 0, "gradient": 1}
COINCIDENT_RHO = 1e-12  # ft; below this two robots count as coincident
COINCIDENT_R2 = COINCIDENT_RHO * COINCIDENT_RHO
MAX_COORD = 1e150  # ft; larger coordinates would overflow ρ²
GOLDEN_TURN = 0.3819660112501051  # 2 − φ: the golden angle as a fraction of a turn
SQRT2_FRAC = 0.41421356237309515  # √2 − 1
PAIR_KEY = 1_000_003  # k = lo·PAIR_KEY + hi


# --- scalar forms (compiled by numba in celllist.py) -------------------------------------------


def limiting_scalar(rho: float, alpha: float, distance: float) -> float:
    """Eq. (9), S(ρ) = 1 − σ(α(ρ − D)) = 1 / (1 + e^(α(ρ − D))), without overflow."""
    z = alpha * (rho - distance)
    e = math.exp(-abs(z))  # ≤ 1: no overflow; branch-free so the compiled loop stays fast
    num = e if z > 0.0 else 1.0
    return num / (1.0 + e)


def shape_scalar(rho: float, omega: float, shape_code: int) -> float:
    """g(ρ): 1 for "unit" (code 0), 2ωρ·e^(−ωρ²) for "gradient" (code 1)."""
    if shape_code == 0:
        return 1.0
    return 2.0 * omega * rho * math.exp(-omega * rho * rho)


def coefficient_scalar(
    r2: float, alpha: float, omega: float, distance: float, shape_code: int, sign: float
) -> float:
    """sign·S(ρ)·g(ρ)/ρ at ρ = √r2 > 0: the factor multiplying p_i − p_j in eq. (11).

    One exponential and one division for "unit"; for "gradient" g/ρ = 2ω·e^(−ωρ²) needs no
    division by ρ. Same value as ``sign * limiting_scalar(ρ) * shape_scalar(ρ) / ρ`` to a few
    ulps.
    """
    rho = math.sqrt(r2)
    z = alpha * (rho - distance)
    e = math.exp(-abs(z))
    num = e if z > 0.0 else 1.0
    if shape_code == 0:
        return sign * num / ((1.0 + e) * rho)
    return sign * num * (2.0 * omega * math.exp(-omega * r2)) / (1.0 + e)


def coincident_scalar(i: int, j: int, dim: int) -> tuple[float, float, float]:
    """Unit vector e_ij for coincident robots i ≠ j (ids), antisymmetric in (i, j).

    k = min(i, j)·1 000 003 + max(i, j); θ = 2π·frac(k·(2 − φ)) (golden-angle sequence). In 2D
    e = (cos θ, sin θ); in 3D z = 1 − 2·frac(k·(√2 − 1)) and e = (√(1−z²) cos θ, √(1−z²) sin θ, z).
    The sign is + for i < j and − for i > j. The third component is 0 in 2D.
    """
    lo = min(i, j)
    hi = max(i, j)
    k = float(lo * PAIR_KEY + hi)
    u = k * GOLDEN_TURN
    u = u - math.floor(u)
    theta = 2.0 * math.pi * u
    c = math.cos(theta)
    s = math.sin(theta)
    if dim == 3:
        v = k * SQRT2_FRAC
        v = v - math.floor(v)
        z = 1.0 - 2.0 * v
        rxy = math.sqrt(max(0.0, 1.0 - z * z))
        ex, ey, ez = rxy * c, rxy * s, z
    else:
        ex, ey, ez = c, s, 0.0
    if i > j:
        return -ex, -ey, -ez
    return ex, ey, ez


# --- vectorised forms (numpy reference) --------------------------------------------------------


def limiting(rho: ArrayLike, alpha: float, distance: float) -> FloatArray:
    """Eq. (9) on an array of distances (ft); same operations as :func:`limiting_scalar`."""
    z = alpha * (np.asarray(rho, dtype=np.float64) - distance)
    with np.errstate(under="ignore"):
        e = np.exp(-np.abs(z))
    return np.where(z > 0.0, e, 1.0) / (1.0 + e)


def shape_factor(rho: ArrayLike, omega: float, shape: str) -> FloatArray:
    """g(ρ) on an array of distances (ft); same operations as :func:`shape_scalar`."""
    r = np.asarray(rho, dtype=np.float64)
    if SHAPES[shape] == 0:
        return np.ones_like(r)
    with np.errstate(under="ignore"):
        return 2.0 * omega * r * np.exp(-omega * r * r)


def coefficient(
    r2: ArrayLike, alpha: float, omega: float, distance: float, shape: str, sign: float
) -> FloatArray:
    """:func:`coefficient_scalar` on an array of squared distances (ft², all > 0)."""
    r2 = np.asarray(r2, dtype=np.float64)
    rho = np.sqrt(r2)
    z = alpha * (rho - distance)
    with np.errstate(under="ignore"):
        e = np.exp(-np.abs(z))
        num = np.where(z > 0.0, e, 1.0)
        if SHAPES[shape] == 0:
            return sign * num / ((1.0 + e) * rho)
        return sign * num * (2.0 * omega * np.exp(-omega * r2)) / (1.0 + e)


def coincident_directions(i: IntArray, j: IntArray, dim: int) -> FloatArray:
    """:func:`coincident_scalar` for arrays of id pairs; returns (K, dim)."""
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    k = (np.minimum(i, j) * PAIR_KEY + np.maximum(i, j)).astype(np.float64)
    u = k * GOLDEN_TURN
    u = u - np.floor(u)
    theta = 2.0 * math.pi * u
    c = np.cos(theta)
    s = np.sin(theta)
    if dim == 3:
        v = k * SQRT2_FRAC
        v = v - np.floor(v)
        z = 1.0 - 2.0 * v
        rxy = np.sqrt(np.maximum(0.0, 1.0 - z * z))
        e = np.stack([rxy * c, rxy * s, z], axis=1)
    else:
        e = np.stack([c, s], axis=1)
    return np.where((i > j)[:, None], -e, e)


# --- cut-off radius and truncation error -------------------------------------------------------


def _bound_profile(rho: float, alpha: float, omega: float, distance: float, shape: str) -> float:
    """B(ρ) = S(ρ)·max_{ρ' ≥ ρ} g(ρ'): non-increasing, and ≥ S·g on [ρ, ∞)."""
    if SHAPES[shape] == 0:
        return limiting_scalar(rho, alpha, distance)
    peak = 1.0 / math.sqrt(2.0 * omega)  # g rises up to 1/√(2ω) and falls after
    return limiting_scalar(rho, alpha, distance) * shape_scalar(max(rho, peak), omega, 1)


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
    if SHAPES[shape] == 0:
        return max(distance, distance + (math.log1p(-tol) - math.log(tol)) / alpha)
    lo = distance
    if _bound_profile(lo, alpha, omega, distance, shape) <= tol:
        return lo
    step = 1.0 / alpha
    hi = distance + step
    while _bound_profile(hi, alpha, omega, distance, shape) > tol:
        lo = hi
        step *= 2.0
        hi = distance + step
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _bound_profile(mid, alpha, omega, distance, shape) > tol:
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
    """Upper bound on |cut-off sum − exact sum| per robot (velocity units, ft/s per unit field).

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
    if SHAPES[shape] == 1:
        gmax = shape_scalar(max(rc, 1.0 / math.sqrt(2.0 * omega)), omega, 1)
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


# --- input checks ------------------------------------------------------------------------------


def _check_scalars(alpha: float, omega: float, distance: float, shape: str, tol: float) -> None:
    if shape not in SHAPES:
        raise ValueError(f"shape must be one of {sorted(SHAPES)}, got {shape!r}")
    for name, value in (("alpha", alpha), ("omega", omega), ("distance", distance)):
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value}")
    if not 0.0 <= tol < 1.0:
        raise ValueError(f"tol must be in [0, 1), got {tol}")


def check_params(
    alpha: float, omega: float, distance: float, shape: str, sign: float, tol: float
) -> None:
    """Validate the scalar parameters shared by all algorithms (raises ValueError)."""
    _check_scalars(alpha, omega, distance, shape, tol)
    if sign not in (1.0, -1.0):
        raise ValueError(f"sign must be +1.0 (away) or -1.0 (literal, toward), got {sign}")


def check_arrays(pos: ArrayLike, active: ArrayLike | None) -> tuple[FloatArray, BoolArray]:
    """Positions as C-contiguous float64 (N, d), d ∈ {2, 3}, and the active mask (N,) bool.

    ``active=None`` means all robots are active. Positions are not checked here (see
    :func:`active_ids`): inactive rows may hold anything, NaN included.
    """
    p = np.ascontiguousarray(pos, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] not in (2, 3):
        raise ValueError(f"pos must have shape (N, 2) or (N, 3), got {p.shape}")
    if active is None:
        return p, np.ones(p.shape[0], dtype=np.bool_)
    a = np.ascontiguousarray(active)
    if a.shape != (p.shape[0],):
        raise ValueError(f"active must have shape ({p.shape[0]},), got {a.shape}")
    if a.dtype != np.bool_:
        raise ValueError(f"active must be boolean, got dtype {a.dtype}")
    return p, a


POSITION_ERROR = f"active positions must be finite with |coordinate| <= {MAX_COORD:g} ft"


def active_ids(p: FloatArray, a: BoolArray) -> IntArray:
    """Ids of the active robots; raises ValueError if one of them has a bad position."""
    ids = np.flatnonzero(a).astype(np.int64)
    if ids.size and not np.all(np.abs(p[ids]) <= MAX_COORD):
        raise ValueError(POSITION_ERROR)
    return ids
