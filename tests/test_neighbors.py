"""Robot–robot avoidance sums, eq. (9)–(11), on the one cell list (swarmfield.neighbors),
against the all-pairs oracle (tests/oracles.py).

The cell list drops pairs beyond the cut-off radius r_c: each dropped term is below ``tol`` by
construction, so a robot's sum may differ from the exact all-pairs sum by at most the sum of
its dropped terms, which the oracle computes exactly (``pair_sums_array``). Everything else
(kept pairs, nearest distances) agrees to rounding (rtol 1e-12).
"""

from __future__ import annotations

import contextlib
import math
import warnings
from dataclasses import replace

import numba
import numpy as np
import oracles as O
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from swarmfield import engine
from swarmfield._jit import DISABLED, scalar, table
from swarmfield.fields import AvoidanceParams, robot_avoidance
from swarmfield.fields.avoidance import (
    AVOIDANCE_DTYPE,
    FORM_UNIT,
    MAX_COORD,
    avoidance_lane_eq11,
    avoidance_pair_eq11,
    avoidance_record,
    coincident_direction,
    cutoff_radius,
    truncation_bound,
)
from swarmfield.neighbors import cells, sweep
from swarmfield.simulation import Simulation

P = AvoidanceParams()  # Table I, circling column: α = 8, ω = 0.005; D = 6 ft; tol 1e-9
WIDE = AvoidanceParams(alpha=2.0, omega=0.05, distance=3.0, tol=1e-3)  # large dropped terms


def cloud(rng, n, dim, params=P, neighbours=20.0):
    """Uniform cloud with about ``neighbours`` robots within the cut-off radius."""
    rc = cutoff_radius(params.alpha, params.omega, params.distance, "unit", params.tol)
    ball = math.pi * rc**2 if dim == 2 else 4.0 / 3.0 * math.pi * rc**3
    side = (n * ball / neighbours) ** (1.0 / dim)
    return rng.uniform(0.0, side, (n, dim))


def rc_of(params, distance=None):
    d = params.distance if distance is None else distance
    return cutoff_radius(params.alpha, params.omega, d, params.shape, params.tol)


def with_params(p: AvoidanceParams, **kw) -> AvoidanceParams:
    return AvoidanceParams(**{**{k: getattr(p, k) for k in p.__slots__}, **kw})


def assert_within_dropped(p, active, params, distance=None):
    """robot_avoidance equals the exact all-pairs sum to within each robot's dropped terms."""
    d = params.distance if distance is None else distance
    got, near = robot_avoidance(p, active, params, distance=distance)
    rc = math.inf if params.exact else rc_of(params, d)
    exact, dropped, worst, nearest = O.pair_sums_array(p, active, params, d, rc)
    err = np.linalg.norm(got - exact, axis=1)
    scale = np.abs(exact).max(initial=1.0)
    assert np.all(err <= dropped + 1e-12 * max(scale, 1.0)), (err - dropped).max()
    assert np.all(worst < params.tol) or params.exact  # every dropped term is below tol
    within = nearest <= rc
    np.testing.assert_allclose(near[within], nearest[within], rtol=1e-12)
    assert np.all(np.isinf(near[~within]))
    assert np.all(got[~np.asarray(active)] == 0.0)
    return got, exact, dropped


# --- the cut-off radius and its error bound -------------------------------------------------------

CASES = [
    (8.0, 0.005, 6.0, 1e-9),
    (15.0, 0.01, 6.0, 1e-9),
    (2.0, 0.05, 3.0, 1e-3),
    (1.0, 2.0, 0.5, 1e-6),  # gradient peak 1/√(2ω) = 0.5 ft
    (0.5, 1e-4, 10.0, 1e-4),  # gradient peak at 70.7 ft, beyond r_c
]


@pytest.mark.kernel
@pytest.mark.parametrize(("alpha", "omega", "distance", "tol"), CASES)
@pytest.mark.parametrize("shape", ["unit", "gradient"])
def test_every_term_beyond_the_cutoff_is_below_tol(alpha, omega, distance, tol, shape):
    rc = cutoff_radius(alpha, omega, distance, shape, tol)
    assert rc >= distance
    A = AvoidanceParams(alpha=alpha, omega=omega, distance=distance, shape=shape, tol=tol)
    for rho in rc + np.geomspace(1e-9, 1e4, 400) * max(rc, 1.0):
        q = (rho * 0.6, rho * 0.8, 0.0)
        assert O.norm(O.pair_term_eq11(q, A, distance)) < tol
    if shape == "unit":  # closed form: S_avoid(r_c) = tol
        assert rc == pytest.approx(distance + math.log((1 - tol) / tol) / alpha, rel=1e-12)
        assert O.s_avoid_eq9(rc, alpha, distance) == pytest.approx(tol, rel=1e-6)
    assert cutoff_radius(alpha, omega, distance, shape, 0.0) == math.inf


@pytest.mark.kernel
def test_cutoff_radius_rejects_bad_arguments():
    for args, match in (
        ((8.0, 0.005, 6.0, "gauss", 1e-9), "shape"),
        ((-1.0, 0.005, 6.0, "unit", 1e-9), "alpha"),
        ((8.0, 0.005, math.inf, "unit", 1e-9), "distance"),
        ((8.0, 0.005, 6.0, "unit", 1.0), "tol"),
    ):
        with pytest.raises(ValueError, match=match):
            cutoff_radius(*args)
    with pytest.raises(ValueError, match="dim"):
        truncation_bound(8.0, 0.005, 6.0, "unit", 1e-9, 1.0, dim=4)
    with pytest.raises(ValueError, match="density"):
        truncation_bound(8.0, 0.005, 6.0, "unit", 1e-9, -1.0)


@pytest.mark.kernel
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("shape", ["unit", "gradient"])
def test_truncation_bound_closed_form_dominates_the_integral(dim, shape):
    a, w, d, tol, n = 2.0, 0.05, 3.0, 1e-3, 0.2
    A = AvoidanceParams(alpha=a, omega=w, distance=d, shape=shape)
    rc = cutoff_radius(a, w, d, shape, tol)
    surface = (lambda r: 2 * math.pi * r) if dim == 2 else (lambda r: 4 * math.pi * r * r)

    def h(r):
        return O.norm(O.pair_term_eq11((r, 0.0, 0.0), A, d))

    exact = quad(lambda r: n * surface(r) * h(r), rc, np.inf)[0]
    bound = truncation_bound(a, w, d, shape, tol, n, dim=dim)
    assert exact <= bound <= 1.5 * exact
    worst = truncation_bound(a, w, d, shape, tol, n, dim=dim, worst_case=True)
    ball = math.pi * rc**2 if dim == 2 else 4 / 3 * math.pi * rc**3
    assert worst == pytest.approx(bound + n * ball * tol)
    assert truncation_bound(a, w, d, shape, 0.0, n, dim=dim) == 0.0


@pytest.mark.kernel
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("shape", ["unit", "gradient"])
def test_cutoff_error_within_documented_bound(dim, shape):
    """|cut-off − exact| per robot ≤ its dropped terms ≤ the worst-case bound with its own
    density; over interior robots the mean dropped magnitude ≈ the mean (Poisson) bound."""
    rng = np.random.default_rng(3 + dim)
    n = 900
    params = with_params(WIDE, shape=shape)
    p = cloud(rng, n, dim, params=params)
    got, exact, dropped = assert_within_dropped(p, np.ones(n, bool), params)
    err = np.linalg.norm(got - exact, axis=1)
    assert err.max() > 1e-4  # the check is not vacuous
    rc = rc_of(params)
    dist = np.linalg.norm(p[:, None] - p[None], axis=2)
    np.fill_diagonal(dist, np.inf)
    far = np.sort(np.where(dist > rc, dist, np.inf), axis=1)
    volume = math.pi * far**2 if dim == 2 else 4 / 3 * math.pi * far**3
    n_eff = np.max(np.arange(1, n + 1) / volume, axis=1)  # max_R N(R)/V(R), R ≥ r_c
    a, w, d, tol = params.alpha, params.omega, params.distance, params.tol
    bound = [truncation_bound(a, w, d, shape, tol, x, dim=dim, worst_case=True) for x in n_eff]
    assert np.all(err <= np.array(bound) + 1e-12)
    side = p.max()
    interior = np.all((p > 2 * rc) & (p < side - 2 * rc), axis=1)
    assert interior.sum() > 20
    mean_bound = truncation_bound(a, w, d, shape, tol, n / side**dim, dim=dim)
    assert 0.4 * mean_bound < dropped[interior].mean() < 1.25 * mean_bound


# --- the sum against the oracle -------------------------------------------------------------------

FORMS = {
    "corrected": P,
    "gradient": with_params(P, shape="gradient", omega=0.05),
    "toward": with_params(P, away=False),
    "literal": with_params(P, shape="gradient", away=False, normal_literal=True, distance=10.0),
    "exact": with_params(P, tol=0.0),
    "allpairs": with_params(P, algorithm="allpairs"),
    "wide": WIDE,
}


@pytest.mark.kernel
@pytest.mark.parametrize("name", list(FORMS))
@pytest.mark.parametrize("dim", [2, 3])
def test_sum_equals_the_all_pairs_oracle(name, dim):
    rng = np.random.default_rng(11 + dim)
    params = FORMS[name]
    p = cloud(rng, 300, dim, neighbours=12.0)
    active = rng.random(300) < 0.85
    got, exact, _ = assert_within_dropped(p, active, params)
    assert np.abs(exact).max() > 0.1  # pairs inside the avoidance distance
    # The small-swarm oracle (scalar, per pair) agrees with the array one.
    sub = p[:40]
    small, _ = O.robot_sums(_one_group(params), sub, active[:40], np.zeros(40, int),
                            [params.distance])  # fmt: skip
    ref, *_ = O.pair_sums_array(sub, active[:40], params, params.distance)
    np.testing.assert_allclose(small, ref, rtol=1e-12, atol=1e-15)


def _one_group(params):
    class G:
        avoidance = params

    class M:
        groups = (G,)

    return M


@pytest.mark.kernel
def test_pair_points_away_and_decays_with_distance():
    mags = []
    for rho in [0.5, 2.0, 5.0, 6.0, 7.0, 8.0]:
        p = np.array([[1.0, 2.0], [1.0 + rho * 0.6, 2.0 - rho * 0.8]])
        out, near = robot_avoidance(p, np.ones(2, bool), P)
        away = (p[0] - p[1]) / rho
        # printed 1 − σ against σ(−z): equal to 1e-16 absolute (cancellation far out)
        np.testing.assert_allclose(out[0], O.s_avoid_eq9(rho, 8.0, 6.0) * away, atol=1e-15)
        np.testing.assert_array_equal(out[1], -out[0])
        np.testing.assert_allclose(near, rho, rtol=1e-15)
        mags.append(np.linalg.norm(out[0]))
    assert np.all(np.diff(mags) < 0)
    assert mags[3] == pytest.approx(0.5)  # S(D) = 1/2


@pytest.mark.kernel
def test_the_distance_override_is_used():
    """``distance`` overrides params.distance (what ``avoidance.distance = "auto"`` uses)."""
    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    v, _ = robot_avoidance(p, np.array([True, True]), P, distance=0.5)
    np.testing.assert_allclose(v[0, 0], -O.s_avoid_eq9(1.0, 8.0, 0.5), rtol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_momentum_is_conserved(dim):
    p = cloud(np.random.default_rng(2), 500, dim)
    for params in (with_params(P, tol=0.0), P, with_params(P, shape="gradient")):
        out, _ = robot_avoidance(p, np.ones(500, bool), params)
        assert np.abs(out.sum(axis=0)).max() < 1e-12 * np.abs(out).sum()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(2, 60),
    dim=st.sampled_from([2, 3]),
    seed=st.integers(0, 2**32 - 1),
    spread=st.floats(1e-2, 1e4),
    frac=st.floats(0.2, 1.0),
    shape=st.sampled_from(["unit", "gradient"]),
    tol=st.sampled_from([1e-9, 1e-4, 0.003]),
)
def test_sum_equals_the_oracle_hypothesis(n, dim, seed, spread, frac, shape, tol):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-spread, spread, (n, dim))
    active = rng.random(n) < frac
    d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(n)
    assume(d.min() > 1e-9)  # coincident robots are tested on their own
    assert_within_dropped(p, active, with_params(P, shape=shape, tol=tol))


@pytest.mark.kernel
def test_boundary_pair_is_kept_up_to_the_cutoff():
    rc = rc_of(P)
    for gap, inside in ((rc, True), (np.nextafter(rc, np.inf), False)):
        out, near = robot_avoidance(np.array([[0.0, 0.0], [gap, 0.0]]), np.ones(2, bool), P)
        assert (out[0, 0] != 0.0) == inside
        assert np.isfinite(near[0]) == inside


def test_nearest_equals_brute_force():
    rng = np.random.default_rng(5)
    p = cloud(rng, 800, 2, neighbours=3.0)
    active = rng.random(800) < 0.8
    dist = np.linalg.norm(p[:, None] - p[None], axis=2)
    np.fill_diagonal(dist, np.inf)
    dist[:, ~active] = np.inf
    brute = np.where(active, dist.min(axis=1), np.inf)
    _, exact = robot_avoidance(p, active, with_params(P, tol=0.0))
    np.testing.assert_allclose(exact, brute, rtol=1e-15)
    _, cut = robot_avoidance(p, active, P)
    np.testing.assert_allclose(cut, np.where(brute <= rc_of(P), brute, np.inf), rtol=1e-15)
    assert np.isinf(cut).any() and np.isfinite(cut).any()


# --- layouts: dense and hashed cells, 2D and 3D ---------------------------------------------------


@contextlib.contextmanager
def strict():
    """Warnings and floating-point errors raise. With the JIT off the cell hash's integer
    multiplications, which wrap by design in compiled code, make numpy warn: not checked then."""
    if DISABLED:
        yield
        return
    with warnings.catch_warnings(), np.errstate(all="raise", under="ignore"):
        warnings.simplefilter("error")
        yield


@numba.njit
def _build(X, dim, ids, tab, rc, ws):
    """cells.build from Python (it is compiled-only: no Python entry point of its own)."""
    return cells.build(X, dim, ids, tab, rc, ws)


@numba.njit
def _coincident(i, j, dim):
    """coincident_direction from Python (compiled-only, like every per-pair function)."""
    return coincident_direction(i, j, dim)


def layout(p, rc):
    """The cell list's layout for positions p: True = dense, False = hashed."""
    m = p.shape[0]
    ws = cells.workspace(m)
    ok, dense, *_ = _build(np.ascontiguousarray(p), p.shape[1], np.arange(m),
                                np.zeros(m, dtype=np.int64), rc, ws)  # fmt: skip
    assert ok
    return bool(dense)


@pytest.mark.kernel
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("shape", ["unit", "gradient"])
def test_dense_and_hashed_layouts_agree_with_the_oracle(dim, shape):
    """A robot 10⁹ ft away makes the bounding box too big for dense cells: the hashed table
    is used, and every sum still equals the oracle's; the far robot feels nothing."""
    params = with_params(P, shape=shape)
    rng = np.random.default_rng(7)
    p = cloud(rng, 300, dim)
    rc = rc_of(params)
    assert layout(p, rc)
    compact, *_ = assert_within_dropped(p, np.ones(300, bool), params)
    far = np.vstack([np.full((1, dim), 1e9), p])
    assert not layout(far, rc)
    with strict():
        got, *_ = assert_within_dropped(far, np.ones(301, bool), params)
    np.testing.assert_array_equal(got[0], 0.0)
    np.testing.assert_allclose(got[1:], compact, rtol=1e-13, atol=1e-15)
    # Hashed also for a cloud spread thin (more cells than 4m + 64) without any outlier.
    thin = rng.uniform(0.0, 200.0 * rc, (300, dim))
    assert not layout(thin, rc)
    assert_within_dropped(thin, np.ones(300, bool), params)


# --- coincident robots ----------------------------------------------------------------------------


@pytest.mark.kernel
@pytest.mark.parametrize("dim", [2, 3])
def test_coincident_robots_are_pushed_apart_along_the_documented_direction(dim):
    p = np.zeros((4, dim))
    p[:, 0] = [1.0, 1.0, 1.0, 50.0]
    out, near = robot_avoidance(p, np.ones(4, bool), P)
    again, _ = robot_avoidance(p, np.ones(4, bool), P)
    assert out.tobytes() == again.tobytes()
    s0 = O.s_avoid_eq9(0.0, 8.0, 6.0)
    want = np.zeros((4, dim))
    for i in range(3):
        for j in range(3):
            if i != j:
                want[i] += s0 * np.array(O.coincident_direction(i, j, dim)[:dim])
    np.testing.assert_allclose(out, want, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(out[:3].sum(axis=0), 0.0, atol=1e-15)
    np.testing.assert_array_equal(near, [0.0, 0.0, 0.0, np.inf])
    for i, j in ((0, 1), (5, 2), (123456, 7)):
        e = np.array(_coincident(i, j, dim))
        np.testing.assert_allclose(e, O.coincident_direction(i, j, dim), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(np.linalg.norm(e), 1.0)
        np.testing.assert_array_equal(e, -np.array(_coincident(j, i, dim)))
        assert (e[2] != 0.0) == (dim == 3)
    grad, _ = robot_avoidance(p, np.ones(4, bool), with_params(P, shape="gradient"))
    np.testing.assert_array_equal(grad, 0.0)  # g(0) = 0: no push at contact
    exact, _ = robot_avoidance(p, np.ones(4, bool), with_params(P, tol=0.0))
    np.testing.assert_allclose(exact, want, rtol=1e-12, atol=1e-15)


def test_ten_thousand_robots_at_one_point():
    p = np.full((10_000, 2), 7.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out, near = robot_avoidance(p, np.ones(10_000, bool), P)
    assert np.all(np.isfinite(out))
    assert np.abs(out).max() < 10.0  # the pseudo-random directions nearly cancel
    np.testing.assert_array_equal(near, 0.0)


@scalar
def _probe_term(dx, dy, dz, r2, id_a, id_b, rec):
    """A pair "term" that is the same for both robots of a pair: +1 each when a pair is
    evaluated for each robot, +1 and −1 when it is evaluated once (the antisymmetric path)."""
    return 1.0, 0.0, 0.0


@scalar
def _probe_lane(dx, dy, dz, r2, rec, form):
    """:func:`_probe_term` as the lane term (half of the pairs, to check both paths count)."""
    return 1.0, 0.0, 0.0, r2 < 0.5 * rec.rc2


def _probe_sums(p, tab, records):
    """The probe term's per-robot sums for robots with parameter rows ``tab``."""
    m = p.shape[0]
    ws = cells.workspace(m)
    rc = float(records[0].rc)
    ok, dense, nx, ny, nz, mask = _build(np.ascontiguousarray(p), p.shape[1], np.arange(m),
                                              tab, rc, ws)  # fmt: skip
    assert ok
    sweep.sweep(_probe_term, _probe_lane, table(AVOIDANCE_DTYPE, records), dense, p.shape[1] == 3,
                nx, ny, nz, mask, rc * rc, ws)  # fmt: skip
    return ws.acc[:, 0].copy()


@pytest.mark.kernel
def test_groups_with_equal_avoidance_records_share_one_evaluation_per_pair():
    """Two groups whose avoidance records are equal (one class) evaluate each pair once, as
    one group does: the mixed swarm costs no more than a homogeneous one. Two classes, or a
    class that is not antisymmetric, give each robot its own term. (The sweep compared group
    rows instead of classes: a three-group mix paid for two terms on 2/3 of its pairs.)"""
    rng = np.random.default_rng(5)
    p = cloud(rng, 400, 2)
    two = np.arange(400) % 2
    one_class = [avoidance_record(P, dim=2), avoidance_record(P, dim=2)]
    for r in one_class:
        r.cls = 0
    assert abs(_probe_sums(p, two, one_class).sum()) == 0.0  # every pair: +1 and −1
    homogeneous = _probe_sums(p, np.zeros(400, np.int64), one_class[:1])
    assert abs(homogeneous.sum()) == 0.0
    two_classes = [avoidance_record(P, dim=2), avoidance_record(P, dim=2)]
    two_classes[1].cls = 1
    cross = _probe_sums(p, two, two_classes)
    assert cross.sum() > 0  # cross-class pairs: +1 on each robot
    not_anti = [avoidance_record(with_params(P, normal_literal=True), dim=2)] * 2
    assert np.all(_probe_sums(p, two, not_anti) >= 0)


# --- determinism, inputs --------------------------------------------------------------------------


@numba.njit
def _hashed_keys(c, mask):
    """The hashed layout's bucket of each cell (m, 3) (cells._hash, compiled-only)."""
    out = np.empty(c.shape[0], dtype=np.int64)
    for t in range(c.shape[0]):
        out[t] = cells._hash(c[t, 0], c[t, 1], c[t, 2], mask)
    return out


def canonical_oracle(X, dim, ids, rc):
    """The cell list cells.build documents, from numpy: each robot's cell floor((x − lo)/h)
    with h = r_c·(1 + 16ε(extent/r_c + 1)), its bucket (dense: x fastest; else hashed into
    2^k ≥ 2m), the robots sorted by (bucket, row). Returns (cells, order, dense, sides, starts)."""
    m = ids.size
    P = np.zeros((m, 3))
    P[:, :dim] = X[:, :dim]
    lo, hi = P.min(axis=0), P.max(axis=0)
    extent = float((hi - lo).max())
    h = rc * (1.0 + 16.0 * float(np.finfo(float).eps) * (extent / rc + 1.0))
    c = np.floor((P - lo) / h).astype(np.int64)
    nx, ny, nz = (int(v) + 1 for v in c.max(axis=0))
    dense = nx * ny * nz <= 4 * m + 64
    if dense:
        key, nb = c[:, 0] + nx * (c[:, 1] + ny * c[:, 2]), nx * ny * nz
    else:
        nb = 1 << max(int(math.ceil(math.log2(2 * m))), 0)
        key = _hashed_keys(c, nb - 1)
    order = np.lexsort((ids, key))  # by bucket, then row
    starts = np.searchsorted(key[order], np.arange(nb + 1))
    return c, order, dense, (nx, ny, nz), starts


@pytest.mark.kernel
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(1, 300),
    dim=st.sampled_from([2, 3]),
    seed=st.integers(0, 2**31 - 1),
    outlier=st.booleans(),
    moved=st.floats(0.0, 2.0),
)
def test_the_cell_list_is_sorted_by_bucket_then_row(n, dim, seed, outlier, moved):
    """cells.build against a numpy oracle: each robot's cell, the grid's sides, the buckets'
    starts and the canonical order (bucket, row), whatever the internal order — shuffled, or
    the last build's canonical order after the robots moved (``moved``, in cells: most stay
    in place, some change cells, the case the step meets at every build); rows any distinct
    integers; dense and hashed layouts (a robot far away)."""
    rng = np.random.default_rng(seed)
    rc = 2.0
    X = rng.uniform(0.0, rc * max(n, 8) ** (1.0 / dim) * 1.5, (n, dim))
    if outlier:
        X[rng.integers(n)] = 1e9
    ids = rng.choice(10 * n + 10, size=n, replace=False).astype(np.int64)
    tab = rng.integers(0, 3, n).astype(np.int64)
    ws = cells.workspace(n)

    def check(X, ids, tab):
        X = np.ascontiguousarray(X)
        ok, dense, nx, ny, nz, mask = _build(X, dim, ids, tab, rc, ws)
        c, order, dense_o, sides, starts = canonical_oracle(X, dim, ids, rc)
        assert ok and dense == dense_o and (nx, ny, nz) == sides
        np.testing.assert_array_equal(ws.cells[:n], c)
        np.testing.assert_array_equal(ws.order[:n], order)
        np.testing.assert_array_equal(ws.starts[: starts.size], starts)
        np.testing.assert_array_equal(ws.sid, ids[order])
        np.testing.assert_array_equal(ws.stab, tab[order])
        np.testing.assert_array_equal(ws.sp[:, :dim], X[order, :dim])
        np.testing.assert_array_equal(ws.acc, np.tile([0.0, 0.0, 0.0, math.inf], (n, 1)))
        return order

    perm = rng.permutation(n)
    order = check(X[perm], ids[perm], tab[perm])
    X, ids, tab = X[perm][order], ids[perm][order], tab[perm][order]  # as the step keeps them
    X = X + rng.normal(0.0, moved * rc, X.shape) * (rng.random((n, 1)) < 0.3)
    check(X, ids, tab)


@pytest.mark.kernel
def test_deterministic_and_independent_of_row_order():
    rng = np.random.default_rng(11)
    p = cloud(rng, 2000, 2)
    active = np.ones(2000, bool)
    first = robot_avoidance(p, active, P)
    second = robot_avoidance(p, active, P)
    assert first[0].tobytes() == second[0].tobytes() and first[1].tobytes() == second[1].tobytes()
    perm = rng.permutation(2000)
    shuffled, near = robot_avoidance(p[perm], active, P)
    np.testing.assert_allclose(shuffled, first[0][perm], rtol=1e-13, atol=1e-15)
    np.testing.assert_array_equal(near, first[1][perm])


@pytest.mark.kernel
def test_small_and_empty_inputs():
    for params in (P, with_params(P, algorithm="allpairs")):
        for n in (0, 1):
            out, near = robot_avoidance(np.zeros((n, 2)), np.ones(n, bool), params)
            assert out.shape == (n, 2) and near.shape == (n,)
            np.testing.assert_array_equal(out, 0.0)
            assert np.all(np.isinf(near))
        p = np.array([[0.0, 0.0], [1.0, 0.0], [np.nan, np.nan]])
        out, near = robot_avoidance(p, np.array([True, False, False]), params)
        np.testing.assert_array_equal(out, 0.0)
        assert np.all(np.isinf(near))


@pytest.mark.kernel
def test_bad_arguments_raise():
    p = np.zeros((3, 2))
    with pytest.raises(ValueError, match="boolean"):
        robot_avoidance(p, np.ones(3), P)
    with pytest.raises(ValueError, match=r"\(N, 2\) or \(N, 3\)"):
        robot_avoidance(np.zeros((3, 4)), np.ones(3, bool), P)
    for params in (P, with_params(P, algorithm="allpairs"), with_params(P, tol=0.0)):
        for bad in (np.nan, np.inf, 2.0 * MAX_COORD):
            q = np.array([[0.0, bad], [1.0, 1.0]])
            with pytest.raises(ValueError, match="finite"):
                robot_avoidance(q, np.ones(2, bool), params)
            robot_avoidance(q, np.array([False, True]), params)  # inactive: ignored
    for kw, match in (({"alpha": -1.0}, "alpha"), ({"shape": "gauss"}, "shape"),
                      ({"tol": 1.0}, "tol"), ({"algorithm": "cellist"}, "algorithm")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            AvoidanceParams(**kw)


# --- mixed avoidance classes in one swarm (the fused step's cell list) ---------------------------


def mixed(extra_group=None):
    groups = [
        {"name": "a", "count": 14, "vehicle": "point", "spawn": {"radius": 9.0}},
        {"name": "b", "count": 12, "vehicle": "point", "spawn": {"radius": 9.0},
         "avoidance": {"alpha": 3.0, "distance": 4.0, "shape": "gradient", "omega": 0.05}},
        {"name": "c", "count": 6, "vehicle": "point", "spawn": {"radius": 6.0},
         "avoidance": {"enabled": False}},
        {"name": "d", "count": 8, "vehicle": "point", "spawn": {"radius": 9.0},
         "avoidance": {"direction": "toward", "distance": 2.0}},
    ]  # fmt: skip
    if extra_group:
        groups.append(extra_group)
    return Simulation({"duration": 1.0, "seed": 4, "swarm": {"groups": groups}})


@pytest.mark.kernel
@pytest.mark.filterwarnings("ignore::swarmfield.FeasibilityWarning")
@pytest.mark.parametrize("literal", [False, True])
def test_mixed_avoidance_classes_against_the_oracle(literal):
    """Each robot feels every other live robot (any group) through its own group's eq. (11);
    a group without avoidance feels nothing but is seen; a printed-form group makes every sum
    exact (all pairs)."""
    extra = None
    if literal:
        extra = {"name": "lit", "count": 5, "vehicle": "point", "spawn": {"radius": 9.0},
                 "avoidance": {"normal": "literal", "shape": "gradient", "direction": "toward",
                               "distance": 8.0}}  # fmt: skip
    sim = mixed(extra)
    m, s = sim.model, sim.state
    alive = s.alive.copy()
    alive[[1, 20]] = False
    for backend in ("numba", "numpy"):
        model = replace(m, backend=backend)
        terms, diag = engine.command_terms(model, s.positions, alive, sim.reference(), s.group)
        want, nearest, _ = O.command_terms(model, s.positions, alive, sim.reference(), s.group)
        tol = max(g.avoidance.tol for g in m.groups if g.avoidance is not None)
        np.testing.assert_allclose(terms["robots"], want["robots"], rtol=1e-12,
                                   atol=s.n * tol + 1e-14)  # fmt: skip
        assert np.abs(want["robots"]).max() > 0.1
        c = np.flatnonzero(s.group == 2)
        assert np.all(terms["robots"][c] == 0.0) and np.all(np.isinf(diag.nearest[c]))
        assert np.all(terms["robots"][~alive] == 0.0)
        ok = np.isfinite(diag.nearest)
        np.testing.assert_allclose(diag.nearest[ok], nearest[ok], rtol=1e-12)
        assert np.all(nearest[~ok & alive & (s.group != 2)] > 2.0)
    # The robots of group c are seen: removing them changes the others' sums.
    seen = alive & (s.group != 2)
    without = engine.command_terms(m, s.positions, seen, sim.reference(), s.group)[0]["robots"]
    assert np.abs(without[seen] - terms["robots"][seen]).max() > 1e-3


@numba.njit
def _pair_by_pair_2d(term, table, nx, ny, rc2, ws):
    """The dense sweep written pair by pair (one class, 2D): the order of additions the
    buffered sweep must keep, as the sweep did before it buffered its pairs."""
    _, _, _, sp, sid, stab, starts, acc = ws
    P = table[0]
    for phase in range(2):
        for w in range(phase, ny, 2):
            for c in range(w * nx, w * nx + nx):
                a0 = starts[c]
                a1 = starts[c + 1]
                cx = c % nx
                hi0 = starts[c + 2] if cx + 1 < nx else a1
                xa = max(cx - 1, 0)
                xb = min(cx + 1, nx - 1) + 1
                for a in range(a0, a1):
                    ax = 0.0
                    ay = 0.0
                    ba = acc[a, 3]
                    ranges = [(a + 1, hi0)]
                    if w + 1 < ny:
                        row = nx * (w + 1)
                        ranges.append((starts[row + xa], starts[row + xb]))
                    for lo, hi in ranges:
                        for s in range(lo, hi):
                            dx = sp[a, 0] - sp[s, 0]
                            dy = sp[a, 1] - sp[s, 1]
                            r2 = dx * dx + dy * dy
                            if r2 <= rc2:
                                tx, ty, _ = term(dx, dy, 0.0, r2, sid[a], sid[s], P)
                                ax += tx
                                ay += ty
                                acc[s, 0] -= tx
                                acc[s, 1] -= ty
                                ba = min(ba, r2)
                                acc[s, 3] = min(acc[s, 3], r2)
                    acc[a, 0] += ax
                    acc[a, 1] += ay
                    acc[a, 3] = ba


@pytest.mark.kernel
def test_buffered_sweep_adds_as_the_pair_by_pair_sweep():
    """A crowd so dense that a robot's pairs overflow the pair buffer (flushed in the middle of
    a robot's pairs): the buffered, vectorised sweep still adds every term in the order of the
    pair-by-pair sweep, so the sums agree bit for bit. (Before the carry across flushes, a
    robot whose pairs spanned two buffers got its own sum in two parts.)"""
    rng = np.random.default_rng(3)
    m = 3000
    p = np.zeros((m, 2))
    p[:, 0] = rng.uniform(0.0, 60.0, m)  # ≈ 100 robots per 8.6 ft cell: > PAIRS candidates
    p[:, 1] = rng.uniform(0.0, 8.0, m)
    rec = avoidance_record(AvoidanceParams(), dim=2)
    assert rec.antisym and rec.cls == 0
    tab = table(AVOIDANCE_DTYPE, [rec])
    rc = float(rec.rc)
    sums = []
    for buffered in (True, False):
        ws = cells.workspace(m)
        ok, dense, nx, ny, nz, mask = _build(np.ascontiguousarray(p), 2, np.arange(m),
                                             np.zeros(m, dtype=np.int64), rc, ws)  # fmt: skip
        assert ok and dense
        if buffered:
            sweep.sweep(avoidance_pair_eq11, avoidance_lane_eq11, tab, dense, False, nx, ny, nz,
                        mask, rc * rc, ws)  # fmt: skip
        else:
            _pair_by_pair_2d(avoidance_pair_eq11, tab, nx, ny, rc * rc, ws)
        sums.append(ws.acc.copy())
    assert np.abs(sums[1][:, :2]).max() > 1.0  # the crowd pushes
    assert sums[0].tobytes() == sums[1].tobytes()


@numba.njit(error_model="numpy")
def _unit_form_loop(P, n, pd, pr2, t):
    sweep._lane_loop(avoidance_lane_eq11, P, FORM_UNIT, n, pd, pr2, t)


@numba.njit(error_model="numpy")
def _record_form_loop(P, n, pd, pr2, t):
    sweep._lane_loop(avoidance_lane_eq11, P, sweep.ANY_FORM, n, pd, pr2, t)


def test_a_lane_loop_compiles_its_own_form_only():
    """The sweep compiles the lane's loop for the main code path (the corrected "unit" form)
    on its own, the form a constant the lane branches on: that loop holds its one exponential
    only, where the loop for the other forms, which reads the form from the record at run
    time, holds every form's (LLVM computes each path and selects one: ≈ 1.3–1.5× the time a
    pair, case pair_term). Read from the optimised LLVM IR: each exponential rounds once
    (``llvm.floor``)."""
    assert FORM_UNIT == sweep.MAIN_FORM  # the default shape is the sweep's main form
    import re

    rec = avoidance_record(AvoidanceParams())
    tab = table(AVOIDANCE_DTYPE, [rec])
    m = 64
    sp = np.random.default_rng(0).uniform(0, 5, (m, 3))
    pd = np.zeros(sweep.PAIRS3)  # the pairs' offsets, rows x, y, z (the sweep's buffer)
    for c in range(3):
        pd[c * sweep.PAIRS : c * sweep.PAIRS + m] = sp[0, c] - sp[:, c]
    pr2 = ((sp - sp[0]) ** 2).sum(axis=1)
    t_const, t_record = np.zeros(4 * sweep.PAIRS), np.zeros(4 * sweep.PAIRS)
    _unit_form_loop(tab[0], m, pd, pr2, t_const)
    _record_form_loop(tab[0], m, pd, pr2, t_record)
    np.testing.assert_array_equal(t_const, t_record)  # the same terms either way

    def exps(fn):
        return len(re.findall(r"call [^\n]*@llvm\.floor", fn.inspect_llvm(fn.signatures[0])))

    assert 0 < exps(_unit_form_loop) < exps(_record_form_loop)
