"""An obviously-correct, slow oracle of swarmfield's physics, written from the paper.

Barnes et al., "Swarm Formation Control with Potential Fields Formed by Bivariate Normal
Functions", eq. (1)–(27), with the corrected forms that docs/paper-notes.md chooses and every
printed (literal) form a scenario switch selects. Each function is one equation, evaluated with
plain Python floats and :mod:`math`, one robot or one pair at a time, summed over *all* pairs
(no cut-off). Nothing here calls the library's equations: only its parameter objects
(:class:`~swarmfield.fields.FormationParams`, :class:`~swarmfield.fields.AvoidanceParams`,
:class:`~swarmfield.fields.AttractionParams`, the vehicle dataclasses, the engine's ``Model``
and ``SwarmState``) are read, by attribute.

Vectors are 3-tuples of floats (z = 0 in 2D). Units: ft, s, rad; α in 1/ft (limiting
functions) or 1/ft² (widths), ω in 1/ft².

Conventions the paper leaves open, taken from the library's documentation (so a change there
shows up here as a failing test):

- the formation frame is the world frame turned by the reference heading about z;
- a 3D ring's plane has normal n̂ (``plane_normal``, in the formation frame) and in-plane axes
  e1 = the frame's x axis projected into the plane (its y axis when |n̂_x| ≥ 0.9),
  e2 = n̂ × e1; the widths α, β act along e1, e2 (and γ along n̂ for a shell);
- the plane term of a 3D ring is eq. (5) on the signed height h above the plane with its band
  at 0, −(σ(α_plane·h) − 1/2)·n̂;
- ``inner = "s_attract"`` without an attractive point uses ρ_attract = 0 (S_attract = 0);
- coincident robots (ρ < 1e-12 ft) have no direction: they are pushed apart along the
  golden-angle direction of :func:`coincident_direction`, with the magnitude S_avoid(0)
  (zero for the "gradient" shape, whose magnitude vanishes at contact);
- the printed exponents of eq. (4) and (7) are clipped at 700 (so they stay finite).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.integrate import solve_ivp
from scipy.special import ellipe, ellipeinc, ellipkinc

Vec = tuple[float, float, float]
ZERO: Vec = (0.0, 0.0, 0.0)
EXP_CLIP = 700.0  # the printed, unbounded exponents of eq. (4) and (7) are clipped here
COINCIDENT = 1e-12  # ft: closer than this two robots have no direction
NO_DIRECTION = 1e-12  # a field command smaller than this has no heading (eq. 25)

# -- plain vector arithmetic ---------------------------------------------------------------------


def vec(p: Sequence[float]) -> Vec:
    """A point or vector of 2 or 3 coordinates as a 3-tuple (z = 0 in 2D)."""
    return (float(p[0]), float(p[1]), float(p[2]) if len(p) > 2 else 0.0)


def add(*vs: Vec) -> Vec:
    return (sum(v[0] for v in vs), sum(v[1] for v in vs), sum(v[2] for v in vs))


def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def mul(k: float, v: Vec) -> Vec:
    return (k * v[0], k * v[1], k * v[2])


def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(v: Vec) -> float:
    return math.sqrt(dot(v, v))


def unit(v: Vec) -> Vec:
    """v/|v|; the zero vector has no direction and stays zero."""
    n = norm(v)
    return ZERO if n == 0.0 else mul(1.0 / n, v)


def turn(angle: float, v: Vec) -> Vec:
    """v turned by ``angle`` rad counter-clockwise about the z axis."""
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


def sigma(z: float) -> float:
    """σ(z) = 1/(1 + e^(−z)); for z < −709 e^(−z) overflows and σ is 0 to double precision."""
    if z < -709.0:
        return 0.0
    return 1.0 / (1.0 + math.exp(-z))


def wrap(a: float) -> float:
    """An angle wrapped to (−π, π]."""
    w = math.fmod(a + math.pi, 2.0 * math.pi)
    if w < 0.0:
        w += 2.0 * math.pi
    w -= math.pi
    return math.pi if w == -math.pi else w


def clip(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


# -- eq. (1)–(5), (7)–(9), (12): the functions as printed ------------------------------------------


def normal_eq1(q: Vec, w: Vec) -> float:
    """Eq. (1) (trivariate with a third width): f = exp(−α Δx² − β Δy² − γ Δz²)."""
    return math.exp(-(w[0] * q[0] ** 2 + w[1] * q[1] ** 2 + w[2] * q[2] ** 2))


def gradient_eq2(q: Vec, w: Vec) -> Vec:
    """Eq. (2): (d_x, d_y[, d_z]) = f·(−2α Δx, −2β Δy, −2γ Δz): +∇f, toward the centre."""
    f = normal_eq1(q, w)
    return (f * -2.0 * w[0] * q[0], f * -2.0 * w[1] * q[1], f * -2.0 * w[2] * q[2])


def s_out_eq3(r: float, alpha_out: float) -> float:
    """Eq. (3) as printed: 1 − 1/(1 + e^(−α_out·r))."""
    return 1.0 - 1.0 / (1.0 + math.exp(-alpha_out * r))


def n_perp_eq4(r: float, alpha_perp: float, d_c: float, literal: bool) -> float:
    """Eq. (4): printed exp(−α⊥(r − d_c)) (exponent clipped at 700), or the corrected Gaussian
    band exp(−α⊥(r − d_c)²) (paper-notes E2)."""
    if literal:
        return math.exp(min(-alpha_perp * (r - d_c), EXP_CLIP))
    return math.exp(-alpha_perp * (r - d_c) ** 2)


def s_in_eq5(r: float, alpha_in: float, d_c: float) -> float:
    """Eq. (5) as printed: 1/(1 + e^(−α_in(r − d_c))) − 1/2."""
    return sigma(alpha_in * (r - d_c)) - 0.5


def normal_eq7(q: Vec, omega: float, literal: bool) -> float:
    """Eq. (7): printed exp(−ω(Δx + Δy + Δz)) (no squares; exponent clipped at 700), or the
    corrected symmetric normal exp(−ω|Δ|²) (paper-notes E4)."""
    if literal:
        return math.exp(min(-omega * (q[0] + q[1] + q[2]), EXP_CLIP))
    return math.exp(-omega * dot(q, q))


def vector_eq8(q: Vec, omega: float, literal: bool) -> Vec:
    """Eq. (8), (10), (13): f_N·(−2ωΔ), toward the centre of f_N."""
    return mul(normal_eq7(q, omega, literal) * -2.0 * omega, q)


def s_avoid_eq9(rho: float, alpha: float, distance: float) -> float:
    """Eq. (9) as printed, with the avoidance distance D for d_c: 1 − 1/(1 + e^(−α(ρ − D)))."""
    return 1.0 - sigma(alpha * (rho - distance))


def s_attract_eq12(rho: float, alpha: float) -> float:
    """Eq. (12) as printed: 1/(1 + e^(−α·ρ)) − 1/2."""
    return sigma(alpha * rho) - 0.5


# -- the formation field, eq. (6) and the formation part of (15)/(16) ------------------------------


def plane_axes(normal: Sequence[float]) -> tuple[Vec, Vec, Vec]:
    """(e1, e2, n̂) of a 3D ring's plane with normal ``normal`` (module docstring)."""
    n = unit(vec(normal))
    ref = (1.0, 0.0, 0.0) if abs(n[0]) < 0.9 else (0.0, 1.0, 0.0)
    e1 = unit(sub(ref, mul(dot(ref, n), n)))
    return e1, cross(n, e1), n


def _direction(x: Vec, w: Vec, mode: str, length: float) -> Vec:
    """The formation's direction ``d`` toward the centre (paper-notes E1, four modes)."""
    if mode == "raw":  # eq. (2) as printed, in feet
        return gradient_eq2(x, w)
    if mode == "scaled":  # eq. (2) in coordinates divided by L: ∇'f(x / L)
        return gradient_eq2(mul(1.0 / length, x), w)
    if mode == "radial":  # the ray to the centre
        return unit(mul(-1.0, x))
    return unit((-w[0] * x[0], -w[1] * x[1], -w[2] * x[2]))  # "unit": the direction of eq. (2)


def formation_terms_one(
    p: Sequence[float],
    center: Sequence[float],
    heading: float,
    F,
    attract_rho: float = 0.0,
) -> dict[str, Vec]:
    """The four formation terms at robot position ``p`` (world, ft) for FormationParams ``F``.

    ``out`` = S_out(r)·(−d), ``perp`` = N⊥(r)·d⊥, ``in`` = S_in(r)·d (S_attract(ρ_attract)·d
    for the printed eq. (16), plain d without limiting functions) and ``plane`` (3D ring only).
    r is the elliptical radius sqrt(Σ (w_k / min w)·x_k²) (an f-contour; paper-notes E9) or
    |x|, on the in-plane offset (ring) or the full offset (shell). d⊥ = s·(d × n̂) with s = +1
    ("ccw") or −1 ("cw"); literal: s·(d_x, −d_y) in the band's own axes (E3).
    """
    three = len(F.widths) == 3
    shell = three and F.shape == "shell"
    q = sub(vec(p), vec(center))
    frame = turn(-heading, q)  # the formation frame
    e1, e2, nz = plane_axes(F.plane_normal) if three else ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0))
    a, b, h = dot(frame, e1), dot(frame, e2), dot(frame, nz)
    if shell:
        w: Vec = vec(F.widths)
        x: Vec = (a, b, h)
    else:
        w = (float(F.widths[0]), float(F.widths[1]), 0.0)
        x = (a, b, 0.0)

    def world(v: Vec) -> Vec:
        return turn(heading, add(mul(v[0], e1), mul(v[1], e2), mul(v[2], nz)))

    if F.radius == "euclidean":
        r = norm(x)
    else:
        wmin = min(w[: 3 if shell else 2])
        r = math.sqrt(sum(w[k] / wmin * x[k] ** 2 for k in range(3)))
    length = F.d_c if F.scale_length is None else F.scale_length
    d_local = _direction(x, w, F.gradient, length)
    d = world(d_local)
    n_world = world((0.0, 0.0, 1.0))
    if F.limiting:
        out = mul(-s_out_eq3(r, F.alpha_out), d)
        if F.inner == "s_attract":
            inner = mul(s_attract_eq12(attract_rho, F.alpha_attract), d)
        else:
            inner = mul(s_in_eq5(r, F.alpha_in, F.d_c), d)
    else:
        out, inner = ZERO, d
    if F.circulate == "none":
        perp = ZERO
    else:
        s = 1.0 if F.circulate == "ccw" else -1.0
        if F.perp_literal:
            pv = world((s * d_local[0], -s * d_local[1], 0.0))
        else:
            pv = mul(s, cross(d, n_world))
        perp = mul(n_perp_eq4(r, F.alpha_perp, F.d_c, F.n_perp_literal), pv)
    plane = mul(-s_in_eq5(h, F.alpha_plane, 0.0), n_world) if three and not shell else ZERO
    return {"out": out, "perp": perp, "in": inner, "plane": plane}


def formation_radius(p: Sequence[float], center: Sequence[float], heading: float, F) -> float:
    """The radius r (ft) on which the limiting functions act (see :func:`formation_terms_one`)."""
    three = len(F.widths) == 3
    shell = three and F.shape == "shell"
    frame = turn(-heading, sub(vec(p), vec(center)))
    e1, e2, nz = plane_axes(F.plane_normal) if three else ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0))
    x = (dot(frame, e1), dot(frame, e2), dot(frame, nz) if shell else 0.0)
    w = vec(F.widths) if shell else (float(F.widths[0]), float(F.widths[1]), 0.0)
    if F.radius == "euclidean":
        return norm(x)
    wmin = min(w[: 3 if shell else 2])
    return math.sqrt(sum(w[k] / wmin * x[k] ** 2 for k in range(3)))


def plane_height(p: Sequence[float], center: Sequence[float], heading: float, F) -> float:
    """Signed height (ft) of ``p`` above a 3D ring's plane (along n̂)."""
    frame = turn(-heading, sub(vec(p), vec(center)))
    return dot(frame, plane_axes(F.plane_normal)[2])


# -- the band: where S_in = S_out, its size and the even spacing of n robots on it -----------------


def ring_radius(F) -> float:
    """r* (ft) where eq. (5) equals eq. (3), by bisection (0 when there is no band)."""
    if not F.limiting or F.inner != "s_in":
        return 0.0

    def g(r: float) -> float:
        return s_in_eq5(r, F.alpha_in, F.d_c) - s_out_eq3(r, F.alpha_out)

    lo, hi = 0.0, max(F.d_c, 1.0)
    while g(hi) <= 0.0:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if g(mid) < 0.0 else (lo, mid)
    return 0.5 * (lo + hi)


def band_axes(F) -> tuple[float, ...]:
    """Semi-axes (ft) of the band along the formation's own axes: r*·sqrt(min w / w_k)."""
    r = ring_radius(F) or F.d_c
    w = list(F.widths) if (len(F.widths) == 3 and F.shape == "shell") else list(F.widths[:2])
    if F.radius == "euclidean":
        return tuple(r for _ in w)
    return tuple(r * math.sqrt(min(w) / wk) for wk in w)


def ellipse_perimeter(a: float, b: float) -> float:
    """Exact perimeter (ft) of an ellipse with semi-axes a, b: 4·a·E(1 − b²/a²)."""
    a, b = max(a, b), min(a, b)
    return 4.0 * a * float(ellipe(1.0 - (b / a) ** 2))


def ellipsoid_area(a: float, b: float, c: float) -> float:
    """Exact surface area (ft²) of an ellipsoid (Legendre's form with elliptic integrals)."""
    a, b, c = sorted((a, b, c), reverse=True)
    if a - c <= 1e-12 * a:
        return 4.0 * math.pi * a * a
    phi = math.acos(c / a)
    m = (a * a * (b * b - c * c)) / (b * b * (a * a - c * c))
    e = float(ellipeinc(phi, m))
    f = float(ellipkinc(phi, m))
    s = math.sin(phi)
    return 2.0 * math.pi * c * c + 2.0 * math.pi * a * b / s * (e * s * s + f * math.cos(phi) ** 2)


def even_spacing(F, n: int) -> float:
    """Straight-line distance (ft) between neighbours of n robots spread evenly on the band:
    ring, the chord of the arc P/n; shell, the side of a triangular lattice of n points on the
    band's area A, sqrt(2A/(√3 n)). n is taken as at least 2."""
    n = max(int(n), 2)
    if len(F.widths) == 3 and F.shape == "shell":
        return math.sqrt(2.0 * ellipsoid_area(*band_axes(F)) / (math.sqrt(3.0) * n))
    arc = ellipse_perimeter(*band_axes(F)[:2]) / n
    return arc * math.sin(math.pi / n) / (math.pi / n)


def avoidance_distances(model, alive: np.ndarray, group: np.ndarray) -> list[float]:
    """Each group's robot–robot avoidance distance D (ft) for this live swarm (NaN without
    avoidance): the fixed D, or ``auto_fraction`` × :func:`even_spacing` of the live robots of
    every group on the same band."""
    out = []
    live = [int(np.sum(np.asarray(alive) & (np.asarray(group) == k))) for k in
            range(len(model.groups))]  # fmt: skip
    for g in model.groups:
        if g.avoidance is None:
            out.append(math.nan)
        elif g.auto_fraction is None:
            out.append(float(g.avoidance.distance))
        else:
            n = sum(live[j] for j, h in enumerate(model.groups) if h.formation == g.formation)
            out.append(g.auto_fraction * even_spacing(g.formation, n))
    return out


# -- avoidance, eq. (9)–(11), and attraction, eq. (12)–(14) ----------------------------------------


def avoid_vector_eq10(q: Vec, A) -> Vec:
    """d_avoid for offset Δ = p − p_o (robot minus obstacle or neighbour).

    Printed eq. (10) (``normal_literal``, or ``shape = "gradient"`` with the squared f_N):
    f_N·(−2ωΔ), which points toward p_o; ``away`` flips it. ``shape = "unit"`` (corrected):
    the unit vector away, Δ/|Δ| (toward: −Δ/|Δ|).
    """
    sign = 1.0 if A.away else -1.0
    if A.normal_literal or A.shape == "gradient":
        return mul(-sign, vector_eq8(q, A.omega, A.normal_literal))
    return mul(sign, unit(q))


GOLDEN_TURN = 2.0 - (1.0 + math.sqrt(5.0)) / 2.0


def coincident_direction(i: int, j: int, dim: int) -> Vec:
    """The documented direction e_ij pushing robot (row) i away from a coincident robot j:
    k = min·1 000 003 + max, θ = 2π·frac(k(2 − φ)); 3D: z = 1 − 2·frac(k(√2 − 1)); + for
    i < j, − for i > j."""
    k = float(min(i, j) * 1_000_003 + max(i, j))
    u = k * GOLDEN_TURN
    theta = 2.0 * math.pi * (u - math.floor(u))
    if dim == 3:
        v = k * (math.sqrt(2.0) - 1.0)
        z = 1.0 - 2.0 * (v - math.floor(v))
        rxy = math.sqrt(max(0.0, 1.0 - z * z))
        e = (rxy * math.cos(theta), rxy * math.sin(theta), z)
    else:
        e = (math.cos(theta), math.sin(theta), 0.0)
    return e if i < j else mul(-1.0, e)


def pair_term_eq11(q: Vec, A, distance: float, i: int = 0, j: int = 1, dim: int = 2) -> Vec:
    """Eq. (11) for one pair: S_avoid(ρ; D)·d_avoid on robot i from robot j, Δ = p_i − p_j."""
    rho = norm(q)
    if rho < COINCIDENT and not A.normal_literal:
        if A.shape == "gradient":
            return ZERO
        return mul((1.0 if A.away else -1.0) * s_avoid_eq9(0.0, A.alpha, distance),
                   coincident_direction(i, j, dim))  # fmt: skip
    return mul(s_avoid_eq9(rho, A.alpha, distance), avoid_vector_eq10(q, A))


def obstacle_term_eq11(q: Vec, radius: float, A) -> Vec:
    """Eq. (11) for one obstacle (a disc or sphere of ``radius`` ft), Δ = p − c_o: S_avoid of
    the clearance |Δ| − R ("surface") or of |Δ| ("center", as printed), with D = the obstacle
    distance."""
    dist = norm(q)
    rho = dist - radius if A.obstacle_measure == "surface" else dist
    return mul(s_avoid_eq9(rho, A.alpha, A.obstacle_distance), avoid_vector_eq10(q, A))


def attraction_eq14(q: Vec, T) -> Vec:
    """Eq. (14): gain·S_attract(ρ)·d_attract, Δ = p − p_attract; d_attract the unit vector
    toward the point ("unit", corrected) or eq. (13) f_N·(−2ωΔ) ("gradient")."""
    rho = norm(q)
    if T.shape == "unit":
        d = unit(mul(-1.0, q))
    else:
        d = vector_eq8(q, T.omega, T.normal_literal)
    return mul(T.gain * s_attract_eq12(rho, T.alpha), d)


# -- the command of eq. (15)/(16) for a whole swarm ------------------------------------------------

TERMS = ("out", "perp", "in", "plane", "robots", "obstacles", "attract")


def robot_sums(
    model, positions: np.ndarray, alive: np.ndarray, group: np.ndarray, distances: Sequence[float]
) -> tuple[np.ndarray, np.ndarray]:
    """Σ over every other live robot (any group) of eq. (11), for each live robot whose group
    avoids (all pairs, no cut-off), and the distance to its nearest live neighbour (inf for a
    robot whose group does not avoid, a lost robot, or a robot alone)."""
    n, dim = positions.shape
    out = np.zeros((n, dim))
    nearest = np.full(n, math.inf)
    pts = [vec(p) for p in positions]
    for i in range(n):
        A = model.groups[int(group[i])].avoidance
        if not alive[i] or A is None:
            continue
        total = ZERO
        best = math.inf
        for j in range(n):
            if j == i or not alive[j]:
                continue
            q = sub(pts[i], pts[j])
            best = min(best, norm(q))
            total = add(total, pair_term_eq11(q, A, distances[int(group[i])], i, j, dim))
        out[i] = total[:dim]
        nearest[i] = best
    return out, nearest


def command_terms(
    model,
    positions: np.ndarray,
    alive: np.ndarray,
    ref,
    group: np.ndarray | None = None,
    distances: Sequence[float] | None = None,
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray]:
    """Every term of eq. (15)/(16) at ``positions`` (N, d) for the reference ``ref`` (its
    centre, heading and attractive point): (terms keyed by :data:`TERMS`, nearest, clearance).

    Each robot uses its own group's formation and avoidance; lost robots (``alive`` False)
    feel every term but the robot–robot one and exert none. ``distances`` (per group, ft)
    defaults to :func:`avoidance_distances`.
    """
    p = np.asarray(positions, dtype=np.float64)
    n, dim = p.shape
    a = np.asarray(alive, dtype=bool)
    g = np.zeros(n, dtype=np.int64) if group is None else np.asarray(group, dtype=np.int64)
    if distances is None:
        distances = avoidance_distances(model, a, g)
    terms = {name: np.zeros((n, dim)) for name in TERMS}
    terms["robots"], nearest = robot_sums(model, p, a, g, distances)
    clearance = np.full(n, math.inf)
    attract = None if ref.attract is None else vec(ref.attract)
    T = model.attraction
    centers = [vec(c) for c in np.asarray(model.obstacle_centers).reshape(-1, dim)]
    radii = [float(r) for r in np.asarray(model.obstacle_radii).reshape(-1)]
    for i in range(n):
        grp = model.groups[int(g[i])]
        pi = vec(p[i])
        rho_a = 0.0 if attract is None else norm(sub(pi, attract))
        f = formation_terms_one(pi, ref.center, float(ref.heading), grp.formation, rho_a)
        for name in ("out", "perp", "in", "plane"):
            terms[name][i] = f[name][:dim]
        obs = ZERO
        for c, rad in zip(centers, radii, strict=True):
            q = sub(pi, c)
            clearance[i] = min(clearance[i], norm(q) - rad)
            if grp.avoidance is not None:
                obs = add(obs, obstacle_term_eq11(q, rad, grp.avoidance))
        terms["obstacles"][i] = obs[:dim]
        if T is not None and attract is not None:
            terms["attract"][i] = attraction_eq14(sub(pi, attract), T)[:dim]
    return terms, nearest, clearance


def command(model, positions, alive, ref, group=None, distances=None) -> np.ndarray:
    """The summed command (N, d) of eq. (15)/(16); zero for lost robots."""
    terms, _, _ = command_terms(model, positions, alive, ref, group, distances)
    total = sum(terms[name] for name in TERMS)
    total[~np.asarray(alive, dtype=bool)] = 0.0
    return total


# -- vehicles: eq. (24)–(27) and the models --------------------------------------------------------


def speed_setpoint_eq24(c: Vec, kappa: float, max_speed: float) -> float:
    """Eq. (24) with the 20 ft/s limit: min(κ·|c|, v_max)."""
    return min(kappa * norm(c), max_speed)


def heading_setpoint_eq25(c: Vec, psi: float, literal: bool) -> float:
    """Eq. (25): atan2(v_y, v_x) (corrected) or the printed tan⁻¹(v_y/v_x) ∈ (−π/2, π/2];
    the current heading where the command has no direction."""
    if norm(c) < NO_DIRECTION:
        return psi
    if not literal:
        return math.atan2(c[1], c[0])
    if c[0] == 0.0:
        return math.copysign(math.pi / 2.0, c[1])
    return math.atan(c[1] / c[0])


def point_step(row: dict, c: Vec, dt: float, V) -> dict:
    """Holonomic point: velocity v_sp·ĉ (κ·c where c has no direction), held over dt."""
    if norm(c) >= NO_DIRECTION:
        v = mul(speed_setpoint_eq24(c, V.kappa, V.max_speed), unit(c))
    else:
        v = mul(V.kappa, c)
    out = dict(row)
    out["x"], out["y"] = row["x"] + dt * v[0], row["y"] + dt * v[1]
    if "z" in row:
        out["z"] = row["z"] + dt * v[2]
    if norm(c) >= NO_DIRECTION and (v[0] != 0.0 or v[1] != 0.0):
        out["heading"] = math.atan2(v[1], v[0])
    out["speed"] = norm(v)
    return out


def unicycle_step(row: dict, c: Vec, dt: float, V) -> dict:
    """Unicycle: v = v_sp, ω = clip(k_ψ·wrap(ψ_sp − ψ), ±ω_max), on the exact circular arc."""
    psi = row["heading"]
    v = speed_setpoint_eq24(c, V.kappa, V.max_speed)
    e = wrap(heading_setpoint_eq25(c, psi, V.heading_setpoint == "literal") - psi)
    omega = clip(V.k_heading * e, -V.max_turn_rate, V.max_turn_rate)
    dpsi = omega * dt
    # ∫ v (cos ψ(t), sin ψ(t)) dt with ψ linear in t: the chord 2 sin(Δψ/2)/Δψ·v·dt at ψ + Δψ/2
    chord = v * dt * (1.0 if dpsi == 0.0 else math.sin(dpsi / 2.0) / (dpsi / 2.0))
    out = dict(row)
    out["x"] = row["x"] + chord * math.cos(psi + dpsi / 2.0)
    out["y"] = row["y"] + chord * math.sin(psi + dpsi / 2.0)
    out["heading"] = wrap(psi + dpsi)
    out["speed"] = v
    out["turn_rate"] = omega
    return out


#: 1 N·m in lbf·ft from the exact definitions 1 lbf = 4.4482216152605 N, 1 ft = 0.3048 m.
NM_IN_LBFT = 1.0 / (4.4482216152605 * 0.3048)
#: The paper's gravity (ft/s²) in W/32.2.
GRAVITY = 32.2


def truck_force_gain(P) -> float:
    """dv/dt per ampere (ft/s²/A), eq. (17) with T_m = K_t·i of (20) in lbf·ft."""
    return P.gear_ratio * P.torque_constant * NM_IN_LBFT / ((P.weight / GRAVITY) * P.wheel_radius)


def steer_eq27(psi_sp: float, psi: float, limit: float) -> float:
    """Eq. (27) with the ±30° Ackermann limit: clip(wrap(ψ_sp − ψ), ±limit)."""
    return clip(wrap(psi_sp - psi), -limit, limit)


def truck_rhs(
    t: float, x: Sequence[float], v_sp: float, psi_sp: float, P, steer: float | None = None
) -> list[float]:
    """The RC truck in continuous time, eq. (17)–(23) with (26)–(27), for scipy's solve_ivp.

    x = (i [A], w_m [rad/s], v [ft/s], X [ft], Y [ft], ψ [rad]); the set points (v_sp, ψ_sp)
    are those of eq. (24)–(25). ``steer`` None: α_s follows eq. (27) continuously; a number:
    α_s held at that value (the sample-and-hold of a discrete step).
    """
    i, w, v, _, _, psi = x
    volts = P.kp * (v_sp - v)  # eq. (26)
    di = -P.resistance / P.inductance * i - w / (P.voltage_constant * P.inductance)
    di += volts / P.inductance  # eq. (18)
    dw = P.torque_constant / P.inertia * i - P.damping / P.inertia * w  # eq. (19)
    dv = truck_force_gain(P) * i  # eq. (17), (20)
    alpha = steer_eq27(psi_sp, psi, P.steer_limit) if steer is None else steer
    ground = v * math.cos(alpha)
    return [di, dw, dv, ground * math.cos(psi), ground * math.sin(psi),
            v * math.sin(alpha) / P.wheelbase]  # eq. (21)–(23)  # fmt: skip


def truck_jac(t: float, x: Sequence[float], P, steer: float) -> np.ndarray:
    """Jacobian of :func:`truck_rhs` with the steering held."""
    _, _, v, _, _, psi = x
    ca = math.cos(steer)
    jac = np.zeros((6, 6))
    jac[0, :3] = (-P.resistance / P.inductance, -1.0 / (P.voltage_constant * P.inductance),
                  -P.kp / P.inductance)  # fmt: skip
    jac[1, :2] = (P.torque_constant / P.inertia, -P.damping / P.inertia)
    jac[2, 0] = truck_force_gain(P)
    jac[3, 2], jac[3, 5] = ca * math.cos(psi), -v * ca * math.sin(psi)
    jac[4, 2], jac[4, 5] = ca * math.sin(psi), v * ca * math.cos(psi)
    jac[5, 2] = math.sin(steer) / P.wheelbase
    return jac


def truck_step(row: dict, c: Vec, dt: float, V) -> dict:
    """One step of the truck: set points of eq. (24)–(25) from the command, α_s of eq. (27)
    held over the step, eq. (17)–(23), (26) integrated by a stiff solver (LSODA, rtol 1e-12)."""
    psi = row["heading"]
    v_sp = speed_setpoint_eq24((c[0], c[1], 0.0), V.kappa, V.max_speed)
    psi_sp = heading_setpoint_eq25((c[0], c[1], 0.0), psi, V.heading_setpoint == "literal")
    alpha = steer_eq27(psi_sp, psi, V.steer_limit)
    x0 = [row["current"], row["omega_m"], row["speed"], row["x"], row["y"], psi]
    sol = solve_ivp(
        truck_rhs, (0.0, dt), x0, "LSODA", args=(v_sp, psi_sp, V, alpha),
        jac=lambda t, x, *a: truck_jac(t, x, V, alpha), rtol=1e-12, atol=1e-12,
    )  # fmt: skip
    i, w, v, x, y, psi1 = sol.y[:, -1]
    out = dict(row)
    out.update(x=x, y=y, heading=wrap(psi1), speed=v, current=i, omega_m=w, steer=alpha)
    return out


def uav_step(row: dict, c: Vec, dt: float, V) -> dict:
    """The UAV (docs/vehicles.md): a velocity set point along c with the speed of eq. (24)
    (κ·c where c has no direction), its vertical part clipped to ±max_climb_rate; the velocity
    moves toward it by at most max_accel·dt; the position integrates the velocity, linear in
    time over the step (the trapezoid is exact)."""
    three = "z" in row
    v0 = (row["vx"], row["vy"], row["vz"] if three else 0.0)
    if norm(c) >= NO_DIRECTION:
        target = mul(speed_setpoint_eq24(c, V.kappa, V.max_speed), unit(c))
    else:
        target = mul(V.kappa, c)
    target = (target[0], target[1], clip(target[2], -V.max_climb_rate, V.max_climb_rate))
    dv = sub(target, v0)
    if norm(dv) > V.max_accel * dt:
        dv = mul(V.max_accel * dt / norm(dv), dv)
    v1 = add(v0, dv)
    out = dict(row)
    mean = mul(0.5, add(v0, v1))
    out["x"], out["y"] = row["x"] + dt * mean[0], row["y"] + dt * mean[1]
    out["vx"], out["vy"] = v1[0], v1[1]
    if three:
        out["z"], out["vz"] = row["z"] + dt * mean[2], v1[2]
    if v1[0] != 0.0 or v1[1] != 0.0:
        out["heading"] = math.atan2(v1[1], v1[0])
    out["speed"] = norm(v1)
    return out


VEHICLE_STEPS: dict[str, Callable[[dict, Vec, float, object], dict]] = {
    "point": point_step,
    "unicycle": unicycle_step,
    "rc_truck": truck_step,
    "uav": uav_step,
}


def vehicle_columns(V, dim: int) -> tuple[str, ...]:
    """The state columns (names) of vehicle ``V`` in ``dim`` dimensions."""
    pos = ("x", "y", "z") if dim == 3 else ("x", "y")
    own = {
        "point": (),
        "unicycle": ("turn_rate",),
        "rc_truck": ("current", "omega_m", "steer"),
        "uav": ("vx", "vy", "vz") if dim == 3 else ("vx", "vy"),
    }[V.name]
    return (*pos, "heading", "speed", *own)


def step(model, state) -> np.ndarray:
    """The state block (N, k) after one step from ``state``: the oracle command at the
    reference of t = step·dt, then each live robot's vehicle step (its group's model); lost
    robots keep their row."""
    ref = model.reference.at(state.step * model.dt)
    u = command(model, state.positions, state.alive, ref, state.group)
    cols = list(model.columns)
    x = np.array(state.x, dtype=np.float64, copy=True)
    for i in range(state.n):
        if not state.alive[i]:
            continue
        V = model.groups[int(state.group[i])].vehicle
        own = vehicle_columns(V, model.dim)
        row = {name: float(state.x[i, cols.index(name)]) for name in own}
        new = VEHICLE_STEPS[V.name](row, vec(u[i]), model.dt, V)
        for name in own:
            x[i, cols.index(name)] = new[name]
    return x


def pair_sums_array(
    positions: np.ndarray, active: np.ndarray, A, distance: float, rc: float = math.inf
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (11) summed over every other active robot, the printed equations on numpy arrays
    (for clouds too big for :func:`robot_sums`; no coincident pairs).

    Returns (exact sum (N, d), Σ|term| over the pairs farther apart than ``rc``, the largest
    such |term| (N,), the distance to the nearest active neighbour (N,)).
    """
    p = np.asarray(positions, dtype=np.float64)
    n, d = p.shape
    act = np.flatnonzero(active)
    out = np.zeros((n, d))
    dropped = np.zeros(n)
    worst = np.zeros(n)
    nearest = np.full(n, math.inf)
    sign = 1.0 if A.away else -1.0
    for lo in range(0, act.size, 256):
        rows = act[lo : lo + 256]
        q = p[rows, None, :] - p[None, act, :]  # (r, m, d)
        rho = np.sqrt(np.einsum("rmk,rmk->rm", q, q))
        self_pair = rows[:, None] == act[None, :]
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            s = 1.0 - 1.0 / (1.0 + np.exp(-A.alpha * (rho - distance)))  # eq. (9)
            if A.normal_literal or A.shape == "gradient":
                if A.normal_literal:
                    f = np.exp(np.minimum(-A.omega * q.sum(axis=2), EXP_CLIP))
                else:
                    f = np.exp(-A.omega * rho**2)
                v = -sign * f[..., None] * (-2.0 * A.omega) * q  # eq. (10)
            else:
                v = sign * q / rho[..., None]
        term = np.where(self_pair[..., None], 0.0, s[..., None] * v)
        mag = np.sqrt(np.einsum("rmk,rmk->rm", term, term))
        far = (rho > rc) & ~self_pair
        out[rows] = term.sum(axis=1)
        dropped[rows] = np.where(far, mag, 0.0).sum(axis=1)
        worst[rows] = np.where(far, mag, 0.0).max(axis=1, initial=0.0)
        nearest[rows] = np.where(self_pair, math.inf, rho).min(axis=1, initial=math.inf)
    return out, dropped, worst, nearest
