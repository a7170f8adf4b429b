"""Robot–robot avoidance sums (swarmfield.neighbors): eq. (7), (9)–(11), corrected."""

from __future__ import annotations

import math
import warnings

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.spatial.distance import cdist
from scipy.special import expit

from swarmfield import neighbors as nb
from swarmfield.neighbors import celllist, kernel

P = {"alpha": 8.0, "omega": 0.005, "distance": 6.0}  # Table I, circling column; D = 6 ft
WIDE = {"alpha": 2.0, "omega": 0.05, "distance": 3.0}  # softer: large dropped terms


def cloud(rng, n, dim, neighbours=20.0, params=P, tol=1e-9):
    """Uniform cloud with about `neighbours` robots inside the cut-off radius."""
    rc = nb.cutoff_radius(params["alpha"], params["omega"], params["distance"], "unit", tol)
    ball = math.pi * rc**2 if dim == 2 else 4.0 / 3.0 * math.pi * rc**3
    side = (n * ball / neighbours) ** (1.0 / dim)
    return rng.uniform(0.0, side, (n, dim))


def both(pos, active=None, **kw):
    """(celllist, allpairs) results for the same arguments."""
    args = {**P, **kw}
    return nb.avoidance(pos, active, **args), nb.avoidance(
        pos, active, algorithm="allpairs", **args
    )


def assert_close(a, b):
    np.testing.assert_allclose(
        a, b, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(b).max(initial=0.0)))
    )


# --- scalar math -------------------------------------------------------------------------------


def test_limiting_matches_eq_9():
    a, d = 8.0, 6.0
    rho = np.linspace(0.0, 12.0, 2001)
    s = kernel.limiting(rho, a, d)
    np.testing.assert_allclose(s, expit(-a * (rho - d)), rtol=1e-14)
    near = rho < d + 2.0 / a  # where the printed form has no cancellation
    direct = 1.0 - 1.0 / (1.0 + np.exp(-a * (rho[near] - d)))
    np.testing.assert_allclose(s[near], direct, rtol=1e-13)
    scalar = np.array([kernel.limiting_scalar(r, a, d) for r in rho])
    np.testing.assert_allclose(scalar, s, rtol=1e-15)
    assert kernel.limiting(d, a, d) == 0.5


def test_limiting_is_overflow_free():
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        s = kernel.limiting(np.array([0.0, 1e9, 1e150, -1e9]), 8.0, 6.0)
        assert kernel.limiting_scalar(1e9, 8.0, 6.0) == 0.0
        assert kernel.limiting_scalar(-1e9, 8.0, 6.0) == 1.0
    np.testing.assert_array_equal(s[1:], [0.0, 0.0, 1.0])


def test_shape_factor_is_minus_the_radial_derivative_of_eq_7():
    w = 0.05
    rho = np.linspace(0.1, 15.0, 300)
    g = kernel.shape_factor(rho, w, "gradient")
    np.testing.assert_allclose(g, 2.0 * w * rho * np.exp(-w * rho**2), rtol=1e-14)
    h = 1e-6
    fd = -(np.exp(-w * (rho + h) ** 2) - np.exp(-w * (rho - h) ** 2)) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-7)
    np.testing.assert_array_equal(kernel.shape_factor(rho, w, "unit"), 1.0)
    for r in (0.0, 0.3, 3.0, 30.0):
        assert kernel.shape_scalar(r, w, 1) == pytest.approx(2 * w * r * math.exp(-w * r * r))


@pytest.mark.parametrize("shape", ["unit", "gradient"])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_coefficient_is_sign_s_g_over_rho(shape, sign):
    a, w, d = 8.0, 0.05, 6.0
    rho = np.geomspace(1e-9, 1e3, 2000)
    c = kernel.coefficient(rho * rho, a, w, d, shape, sign)
    s_g = kernel.limiting(rho, a, d) * kernel.shape_factor(rho, w, shape)
    np.testing.assert_allclose(c, sign * s_g / rho, rtol=1e-13, atol=1e-300)  # e^(−ωρ²): κ ≈ ωρ²
    code = kernel.SHAPES[shape]
    scalar = [kernel.coefficient_scalar(r * r, a, w, d, code, sign) for r in rho[::50]]
    np.testing.assert_allclose(scalar, c[::50], rtol=1e-15)


def test_coincident_directions_are_unit_and_antisymmetric():
    i = np.array([0, 5, 17, 123456, 3])
    j = np.array([1, 2, 99, 7, 3_000_000])
    for dim in (2, 3):
        e = kernel.coincident_directions(i, j, dim)
        np.testing.assert_allclose(np.linalg.norm(e, axis=1), 1.0, rtol=1e-14)
        np.testing.assert_array_equal(kernel.coincident_directions(j, i, dim), -e)
        for k in range(i.size):
            np.testing.assert_allclose(kernel.coincident_scalar(i[k], j[k], dim)[:dim], e[k])


# --- cut-off radius and truncation bound -------------------------------------------------------

CASES = [
    (8.0, 0.005, 6.0, 1e-9),
    (15.0, 0.01, 6.0, 1e-9),
    (2.0, 0.05, 3.0, 1e-3),
    (1.0, 2.0, 0.5, 1e-6),  # gradient peak 1/√(2ω) = 0.5 ft
    (0.5, 1e-4, 10.0, 1e-4),  # gradient peak at 70.7 ft, beyond r_c
]


@pytest.mark.parametrize(("alpha", "omega", "distance", "tol"), CASES)
@pytest.mark.parametrize("shape", ["unit", "gradient"])
def test_every_dropped_term_is_below_tol(alpha, omega, distance, tol, shape):
    rc = nb.cutoff_radius(alpha, omega, distance, shape, tol)
    assert rc >= distance
    rho = rc + np.geomspace(1e-9, 1e4, 4000) * max(rc, 1.0)
    h = kernel.limiting(rho, alpha, distance) * kernel.shape_factor(rho, omega, shape)
    assert np.all(h < tol)
    if shape == "unit":
        assert kernel.limiting_scalar(rc, alpha, distance) == pytest.approx(tol, rel=1e-9)
    elif rc > distance:  # minimal for the bound profile S(ρ)·max_{ρ'≥ρ} g
        assert kernel._bound_profile(rc * (1 - 1e-9), alpha, omega, distance, shape) > tol
    assert nb.cutoff_radius(alpha, omega, distance, shape, 0.0) == math.inf


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("shape", ["unit", "gradient"])
def test_truncation_bound_closed_form_dominates_the_integral(dim, shape):
    a, w, d, tol, n = 2.0, 0.05, 3.0, 1e-3, 0.2
    rc = nb.cutoff_radius(a, w, d, shape, tol)
    surface = (lambda r: 2 * math.pi * r) if dim == 2 else (lambda r: 4 * math.pi * r * r)

    def h(r):
        return kernel.limiting_scalar(r, a, d) * kernel.shape_scalar(r, w, kernel.SHAPES[shape])

    exact = quad(lambda r: n * surface(r) * h(r), rc, np.inf)[0]
    bound = nb.truncation_bound(a, w, d, shape, tol, n, dim=dim)
    assert exact <= bound <= 1.5 * exact
    worst = nb.truncation_bound(a, w, d, shape, tol, n, dim=dim, worst_case=True)
    ball = math.pi * rc**2 if dim == 2 else 4 / 3 * math.pi * rc**3
    assert worst == pytest.approx(bound + n * ball * tol)
    assert nb.truncation_bound(a, w, d, shape, 0.0, n, dim=dim) == 0.0


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("shape", ["unit", "gradient"])
def test_cutoff_error_within_documented_bound(dim, shape):
    """|cut-off − exact| per robot ≤ the worst-case bound with the robot's own density; the
    mean dropped magnitude over interior robots ≈ the mean (Poisson) bound."""
    rng = np.random.default_rng(3 + dim)
    tol, n = 1e-3, 1200
    kw = {**WIDE, "shape": shape}
    p = cloud(rng, n, dim, params=WIDE, tol=tol)
    exact, _ = nb.avoidance(p, None, **kw, tol=0.0, algorithm="allpairs")
    cut, _ = nb.avoidance(p, None, **kw, tol=tol)
    err = np.linalg.norm(exact - cut, axis=1)
    rc = nb.cutoff_radius(**kw, tol=tol)
    dist = cdist(p, p)
    np.fill_diagonal(dist, np.inf)
    far = np.sort(np.where(dist > rc, dist, np.inf), axis=1)  # the dropped neighbours
    volume = math.pi * far**2 if dim == 2 else 4 / 3 * math.pi * far**3
    n_eff = np.max(np.arange(1, n + 1) / volume, axis=1)  # max_R N(R) / V(R), R ≥ r_c
    bound = [nb.truncation_bound(**kw, tol=tol, density=x, dim=dim, worst_case=True) for x in n_eff]
    assert np.all(err <= np.array(bound) + 1e-12)
    assert err.max() > 1e-4  # the check is not vacuous
    side = p.max()
    interior = np.all((p > 2 * rc) & (p < side - 2 * rc), axis=1)
    r = np.where(np.isfinite(far), far, 0.0)
    h = kernel.limiting(r, kw["alpha"], kw["distance"]) * kernel.shape_factor(r, kw["omega"], shape)
    dropped = np.where(np.isfinite(far), h, 0.0).sum(axis=1)
    mean_bound = nb.truncation_bound(**kw, tol=tol, density=n / side**dim, dim=dim)
    assert 0.5 * mean_bound < dropped[interior].mean() < 1.25 * mean_bound


# --- the field ---------------------------------------------------------------------------------


@pytest.mark.parametrize("algorithm", ["allpairs", "celllist"])
def test_pair_points_away_and_decays_with_distance(algorithm):
    mags = []
    for rho in [0.5, 2.0, 5.0, 6.0, 7.0, 8.0]:
        p = np.array([[1.0, 2.0], [1.0 + rho * 0.6, 2.0 - rho * 0.8]])
        out, near = nb.avoidance(p, None, **P, algorithm=algorithm)
        away = (p[0] - p[1]) / rho
        np.testing.assert_allclose(out[0], kernel.limiting(rho, 8.0, 6.0) * away, rtol=1e-12)
        np.testing.assert_array_equal(out[1], -out[0])
        assert out[0] @ away > 0
        np.testing.assert_allclose(near, rho, rtol=1e-15)
        mags.append(np.linalg.norm(out[0]))
    assert np.all(np.diff(mags) < 0)
    assert mags[3] == pytest.approx(0.5)  # S(D) = 1/2


@pytest.mark.parametrize("algorithm", ["allpairs", "celllist"])
def test_literal_sign_is_printed_eq_10_11(algorithm):
    """sign=-1, shape="gradient": v = S_avoid · f_N · (−2ω (p − p_co)), f_N with squares."""
    p = np.array([[0.3, -1.2], [2.1, 0.4]])
    out, _ = nb.avoidance(p, None, **P, shape="gradient", sign=-1.0, algorithm=algorithm)
    delta = p[0] - p[1]
    rho = np.linalg.norm(delta)
    f_n = math.exp(-P["omega"] * (delta[0] ** 2 + delta[1] ** 2))
    printed = kernel.limiting(rho, 8.0, 6.0) * f_n * (-2 * P["omega"] * delta)
    np.testing.assert_allclose(out[0], printed, rtol=1e-12)
    assert out[0] @ delta < 0  # toward the neighbour: attracts (ERRATA (10)–(11))


@pytest.mark.parametrize("algorithm", ["allpairs", "celllist"])
@pytest.mark.parametrize("shape", ["unit", "gradient"])
def test_sign_minus_one_is_exact_negation(algorithm, shape):
    p = cloud(np.random.default_rng(1), 400, 2)
    plus, n1 = nb.avoidance(p, None, **P, shape=shape, algorithm=algorithm)
    minus, n2 = nb.avoidance(p, None, **P, shape=shape, sign=-1.0, algorithm=algorithm)
    np.testing.assert_array_equal(minus, -plus)
    np.testing.assert_array_equal(n1, n2)


@pytest.mark.parametrize("dim", [2, 3])
def test_momentum_is_conserved(dim):
    p = cloud(np.random.default_rng(2), 500, dim)
    for kw in ({"algorithm": "allpairs", "tol": 0.0}, {"algorithm": "celllist"}):
        out, _ = nb.avoidance(p, None, **P, **kw)
        assert np.abs(out.sum(axis=0)).max() < 1e-12 * np.abs(out).sum()


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("shape", ["unit", "gradient"])
def test_celllist_equals_allpairs(seed, dim, shape):
    rng = np.random.default_rng(seed)
    p = cloud(rng, 1500, dim)
    p[:5] = p[5]  # a few coincident robots
    p[7] = 1e6  # one robot far away
    active = rng.random(1500) < 0.9
    (c, cn), (a, an) = both(p, active, shape=shape)
    assert_close(c, a)
    np.testing.assert_array_equal(cn, an)
    h, hn = celllist.avoidance(p, active, **P, shape=shape, hashed=True)
    assert_close(h, a)
    np.testing.assert_array_equal(hn, an)
    assert np.all(c[~active] == 0) and np.all(np.isinf(cn[~active]))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    n=st.integers(0, 120),
    dim=st.sampled_from([2, 3]),
    seed=st.integers(0, 2**32 - 1),
    spread=st.floats(1e-3, 1e4),
    frac=st.floats(0.0, 1.0),
    shape=st.sampled_from(["unit", "gradient"]),
    tol=st.sampled_from([1e-9, 1e-4, 0.3]),
    hashed=st.booleans(),
    dup=st.integers(0, 5),
)
def test_celllist_equals_allpairs_hypothesis(n, dim, seed, spread, frac, shape, tol, hashed, dup):
    rng = np.random.default_rng(seed)
    p = rng.uniform(-spread, spread, (n, dim))
    if n > dup:
        p[:dup] = p[dup]
    active = rng.random(n) < frac
    kw = {**P, "shape": shape, "tol": tol}
    c, cn = celllist.avoidance(p, active, **kw, hashed=hashed)
    a, an = nb.avoidance(p, active, **kw, algorithm="allpairs")
    assert_close(c, a)
    np.testing.assert_array_equal(cn, an)


def test_boundary_pair_selected_alike():
    rc = nb.cutoff_radius(8.0, 0.005, 6.0, "unit", 1e-9)
    for gap, inside in ((rc, True), (np.nextafter(rc, np.inf), False)):
        p = np.array([[0.0, 0.0], [gap, 0.0]])
        (c, cn), (a, an) = both(p)
        np.testing.assert_array_equal(c, a)
        np.testing.assert_array_equal(cn, an)
        assert (c[0, 0] != 0.0) == inside


def test_nearest_equals_brute_force():
    rng = np.random.default_rng(5)
    p = cloud(rng, 800, 2, neighbours=3.0)
    active = rng.random(800) < 0.8
    dist = cdist(p, p)
    np.fill_diagonal(dist, np.inf)
    dist[:, ~active] = np.inf
    brute = np.where(active, dist.min(axis=1), np.inf)
    _, exact = nb.avoidance(p, active, **P, tol=0.0, algorithm="allpairs")
    np.testing.assert_allclose(exact, brute, rtol=1e-15)
    rc = nb.cutoff_radius(8.0, 0.005, 6.0, "unit", 1e-9)
    _, cut = nb.avoidance(p, active, **P)
    np.testing.assert_allclose(cut, np.where(brute <= rc, brute, np.inf), rtol=1e-15)
    assert np.isinf(cut).any() and np.isfinite(cut).any()


# --- degenerate inputs -------------------------------------------------------------------------


@pytest.mark.parametrize("algorithm", ["allpairs", "celllist"])
def test_coincident_robots(algorithm):
    p = np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0 + 1e-14], [50.0, 50.0]])
    out, near = nb.avoidance(p, None, **P, algorithm=algorithm)
    again, _ = nb.avoidance(p, None, **P, algorithm=algorithm)
    np.testing.assert_array_equal(out, again)
    assert np.all(np.isfinite(out))
    np.testing.assert_allclose(out[:3].sum(axis=0), 0.0, atol=1e-15)
    s0 = kernel.limiting_scalar(0.0, 8.0, 6.0)
    e01 = kernel.coincident_directions(np.array([0]), np.array([1]), 2)[0]
    two = nb.avoidance(p[:2], None, **P, algorithm=algorithm)[0]
    np.testing.assert_allclose(two[0], s0 * e01, rtol=1e-15)
    np.testing.assert_array_equal(two[1], -two[0])
    assert near[0] == near[1] == 0.0 and near[3] == np.inf
    assert near[2] == pytest.approx(1e-14, rel=0.01)
    grad, _ = nb.avoidance(p[:2], None, **P, shape="gradient", algorithm=algorithm)
    np.testing.assert_array_equal(grad, 0.0)  # g(0) = 0: no push at contact


def test_coincident_agrees_across_algorithms_3d():
    p = np.zeros((300, 3))
    p[150:] = 1.0
    (c, _), (a, _) = both(p)
    assert_close(c, a)


def test_ten_thousand_robots_at_one_point():
    p = np.full((10_000, 2), 7.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out, near = nb.avoidance(p, None, **P)
    assert np.all(np.isfinite(out))
    assert np.abs(out).max() < 10.0  # the pseudo-random directions nearly cancel
    np.testing.assert_array_equal(near, 0.0)


@pytest.mark.parametrize("algorithm", ["allpairs", "celllist"])
@pytest.mark.parametrize("dim", [2, 3])
def test_robot_far_away(algorithm, dim):
    rng = np.random.default_rng(7)
    p = cloud(rng, 300, dim)
    p[0] = 1e9
    with warnings.catch_warnings(), np.errstate(all="raise", under="ignore"):
        warnings.simplefilter("error")
        out, near = nb.avoidance(p, None, **P, algorithm=algorithm, shape="gradient")
        ref, _ = nb.avoidance(p[1:], None, **P, algorithm=algorithm, shape="gradient")
    assert np.all(np.isfinite(out))
    np.testing.assert_array_equal(out[0], 0.0)
    assert near[0] == np.inf
    assert_close(out[1:], ref)
    buckets, dense = celllist.table_size(p, None, nb.cutoff_radius(**P, shape="unit", tol=1e-9))
    assert not dense and buckets <= 4 * p.shape[0]


def test_small_and_empty_inputs():
    for algorithm in ("allpairs", "celllist"):
        for n in (0, 1):
            out, near = nb.avoidance(np.zeros((n, 2)), np.ones(n, bool), **P, algorithm=algorithm)
            assert out.shape == (n, 2) and near.shape == (n,)
            np.testing.assert_array_equal(out, 0.0)
            assert np.all(np.isinf(near))
        p = np.array([[0.0, 0.0], [1.0, 0.0], [np.nan, np.nan]])
        out, near = nb.avoidance(p, np.array([True, False, False]), **P, algorithm=algorithm)
        np.testing.assert_array_equal(out, 0.0)
        assert np.all(np.isinf(near))


def test_determinism_across_calls_and_thread_counts():
    p = cloud(np.random.default_rng(11), 3000, 2)
    first = nb.avoidance(p, None, **P)
    np.testing.assert_array_equal(first[0], nb.avoidance(p, None, **P)[0])
    before = numba.get_num_threads()
    try:
        for threads in {1, before}:
            numba.set_num_threads(threads)
            for hashed in (False, True):
                out, near = celllist.avoidance(p, None, **P, hashed=hashed)
                ref = first if not hashed else celllist.avoidance(p, None, **P, hashed=True)
                np.testing.assert_array_equal(out, ref[0])
                np.testing.assert_array_equal(near, ref[1])
    finally:
        numba.set_num_threads(before)


def test_table_is_linear_in_n():
    p = cloud(np.random.default_rng(4), 2000, 3)
    rc = nb.cutoff_radius(**P, shape="unit", tol=1e-9)
    buckets, dense = celllist.table_size(p, None, rc)
    assert dense and buckets <= 4 * 2000 + 64
    p[0] = -1e12
    buckets, dense = celllist.table_size(p, None, rc)
    assert not dense and buckets <= 4 * 2000


# --- validation and registry -------------------------------------------------------------------


def test_bad_arguments_raise():
    p = np.zeros((3, 2))
    with pytest.raises(ValueError, match="sign"):
        nb.avoidance(p, None, **P, sign=0.5)
    with pytest.raises(ValueError, match="shape"):
        nb.avoidance(p, None, **P, shape="gauss")
    with pytest.raises(ValueError, match="tol > 0"):
        nb.avoidance(p, None, **P, tol=0.0)
    with pytest.raises(ValueError, match="alpha"):
        nb.avoidance(p, None, alpha=-1.0, omega=0.1, distance=1.0)
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        nb.avoidance(np.zeros((3, 4)), None, **P)
    with pytest.raises(ValueError, match="boolean"):
        nb.avoidance(p, np.ones(3), **P)
    for algorithm in ("allpairs", "celllist"):
        with pytest.raises(ValueError, match="finite"):
            nb.avoidance(np.array([[0.0, np.nan]]), None, **P, algorithm=algorithm)
    with pytest.raises(ValueError, match="did you mean 'celllist'"):
        nb.get("cellist")


def test_registry():
    assert set(nb.ALGORITHMS) == {"allpairs", "celllist"}
    assert nb.get("allpairs") is nb.allpairs.avoidance
