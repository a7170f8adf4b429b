"""Field terms: finite-difference gradients, signs, limits, zero crossings, symmetries."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarmfield.fields import (
    AttractionParams,
    AvoidanceParams,
    FormationParams,
    attraction_field,
    bivariate_gradient,
    bivariate_normal,
    direction,
    formation_field,
    formation_terms,
    n_perp,
    obstacle_avoidance,
    perpendicular,
    ring_radius,
    s_attract,
    s_avoid,
    s_in,
    s_out,
    symmetric_gradient,
    symmetric_normal,
)
from swarmfield.fields.formation import formation_radius, to_frame

TABLE1 = FormationParams(
    widths=(3.0910, 3.0910), d_c=10.0, alpha_out=0.2, alpha_perp=0.001, alpha_in=1.0
)
coord = st.floats(-3.0, 3.0, allow_nan=False)
width = st.floats(0.05, 3.0)


def fd_grad(f, p, h=1e-6):
    """Central finite-difference gradient of a scalar function of (N, d) rows."""
    g = np.zeros_like(p)
    for k in range(p.shape[1]):
        e = np.zeros(p.shape[1])
        e[k] = h
        g[:, k] = (f(p + e) - f(p - e)) / (2 * h)
    return g


@settings(max_examples=60, deadline=None)
@given(x=coord, y=coord, a=width, b=width)
def test_bivariate_gradient_matches_finite_differences(x, y, a, b):
    p = np.array([[x, y]])
    g = bivariate_gradient(p, (a, b))
    fd = fd_grad(lambda q: bivariate_normal(q, (a, b)), p)
    np.testing.assert_allclose(g, fd, atol=1e-7, rtol=1e-5)


@settings(max_examples=40, deadline=None)
@given(x=coord, y=coord, z=coord, w=width)
def test_trivariate_gradient_matches_finite_differences(x, y, z, w):
    p = np.array([[x, y, z]])
    fd = fd_grad(lambda q: bivariate_normal(q, (w, 2 * w, 0.5 * w)), p)
    np.testing.assert_allclose(bivariate_gradient(p, (w, 2 * w, 0.5 * w)), fd, atol=1e-7, rtol=1e-5)


@settings(max_examples=40, deadline=None)
@given(x=coord, y=coord, w=st.floats(0.001, 2.0))
def test_symmetric_gradient_matches_finite_differences(x, y, w):
    p = np.array([[x, y]])
    fd = fd_grad(lambda q: symmetric_normal(q, w), p)
    np.testing.assert_allclose(symmetric_gradient(p, w), fd, atol=1e-7, rtol=1e-5)


def test_symmetric_normal_literal_is_not_radial():
    p = np.array([[1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]])
    f = symmetric_normal(p, 0.5, literal=True)
    assert f[0] == pytest.approx(1.0) and f[1] == pytest.approx(1.0)  # Δx+Δy = 0
    assert f[2] == pytest.approx(np.exp(-1.0))
    np.testing.assert_allclose(symmetric_normal(p, 0.5), np.exp(-0.5 * 2))


def test_gradient_points_toward_centre():
    p = np.array([[0.3, 0.0], [0.0, -0.2], [0.1, 0.1]])
    assert np.all(np.einsum("nk,nk->n", bivariate_gradient(p, (1.0, 2.0)), p) < 0)


def test_raw_gradient_is_numerically_zero_on_the_printed_ring():
    # Erratum E1: α = 3.0910 /ft² at r = 10 ft gives e^(-309).
    d = direction(np.array([[10.0, 0.0]]), (3.0910, 3.0910), "raw")
    assert np.linalg.norm(d) < 1e-130
    u = direction(np.array([[10.0, 0.0]]), (3.0910, 3.0910), "unit")
    np.testing.assert_allclose(u, [[-1.0, 0.0]])


@settings(max_examples=60, deadline=None)
@given(x=coord, y=coord, a=width, b=width)
def test_direction_modes(x, y, a, b):
    p = np.array([[x, y]])
    if np.hypot(x, y) < 1e-6:
        return
    g = bivariate_gradient(p, (a, b))
    u = direction(p, (a, b), "unit")
    assert np.linalg.norm(u) == pytest.approx(1.0)
    # Unit mode is parallel to the gradient (whenever the gradient is representable).
    if np.linalg.norm(g) > 1e-200:
        assert abs(u[0, 0] * g[0, 1] - u[0, 1] * g[0, 0]) <= 1e-9 * np.linalg.norm(g)
        assert np.dot(u[0], g[0]) > 0
    rad = direction(p, (a, b), "radial")
    np.testing.assert_allclose(rad, -p / np.hypot(x, y))
    sc = direction(p, (a, b), "scaled", scale_length=2.0)
    np.testing.assert_allclose(sc, bivariate_gradient(p / 2.0, (a, b)))


def test_direction_is_zero_at_the_centre():
    for mode in ("raw", "unit", "scaled", "radial"):
        d = direction(np.zeros((1, 2)), (1.0, 1.0), mode)
        assert np.all(d == 0.0) and np.all(np.isfinite(d))


def test_limiting_functions_properties():
    r = np.linspace(0, 40, 4001)
    so = s_out(r, 0.2)
    assert so[0] == pytest.approx(0.5) and np.all(np.diff(so) < 0) and so[-1] < 1e-3
    si = s_in(r, 1.0, 10.0)
    assert s_in(10.0, 1.0, 10.0) == 0.0
    assert np.all(si[r < 10] < 0) and np.all(si[r > 10] > 0) and si[-1] == pytest.approx(0.5)
    npp = n_perp(r, 0.05, 10.0)
    assert npp.max() == pytest.approx(1.0) and r[np.argmax(npp)] == pytest.approx(10.0)
    np.testing.assert_allclose(n_perp(10 - r, 0.05, 10.0), n_perp(10 + r, 0.05, 10.0))
    lit = n_perp(r, 0.05, 10.0, literal=True)
    assert lit[0] > 1.0 and np.all(np.diff(lit) < 0)  # grows toward the centre as printed
    assert s_avoid(6.0, 8.0, 6.0) == pytest.approx(0.5)
    assert s_avoid(0.0, 8.0, 6.0) > 0.999 and s_avoid(9.0, 8.0, 6.0) < 1e-9
    assert s_attract(0.0, 20.0) == 0.0 and s_attract(5.0, 20.0) == pytest.approx(0.5)


def test_limiting_functions_do_not_overflow():
    with np.errstate(all="raise"):
        for f in (s_out(1e12, 0.2), s_in(1e12, 30.0, 10.0), s_avoid(1e12, 8.0, 6.0)):
            assert np.isfinite(f)


def test_ring_radius_table_one():
    r = ring_radius(TABLE1)
    assert r == pytest.approx(10.4478, abs=1e-3)
    assert s_in(r, 1.0, 10.0) == pytest.approx(s_out(r, 0.2), abs=1e-12)


def test_radial_field_vanishes_on_the_ring_and_restores():
    r_star = ring_radius(TABLE1)
    params = FormationParams(**{**_asdict(TABLE1), "circulate": "none"})
    for r, sign in ((r_star, 0), (r_star - 2, +1), (r_star + 2, -1), (3.0, +1), (40.0, -1)):
        v = formation_field(np.array([[r, 0.0]]), [0.0, 0.0], params)
        if sign == 0:
            assert abs(v[0, 0]) < 1e-12
        else:
            assert np.sign(v[0, 0]) == sign  # outward inside the ring, inward outside


def _asdict(p):
    return {k: getattr(p, k) for k in p.__slots__}


@settings(max_examples=50, deadline=None)
@given(x=st.floats(-20, 20), y=st.floats(-20, 20))
def test_perpendicular_is_perpendicular_and_circulates(x, y):
    p = np.array([[x, y]])
    if np.hypot(x, y) < 1e-3:
        return
    d = direction(p, (1.0, 1.0), "unit")
    ccw = perpendicular(d, "ccw")
    cw = perpendicular(d, "cw")
    assert abs(np.dot(ccw[0], d[0])) < 1e-12
    np.testing.assert_allclose(cw, -ccw)
    assert x * ccw[0, 1] - y * ccw[0, 0] > 0  # positive angular momentum about the centre


def test_literal_perpendicular_is_not_perpendicular():
    d = np.array([[1.0, 0.2]])
    lit = perpendicular(d, "ccw", literal=True)
    np.testing.assert_allclose(lit, [[1.0, -0.2]])
    assert abs(np.dot(lit[0], d[0])) > 0.9


def test_formation_terms_and_sum():
    p = np.random.default_rng(0).normal(0, 12, (50, 2))
    t = formation_terms(p, [1.0, -2.0], TABLE1)
    np.testing.assert_allclose(
        t["out"] + t["perp"] + t["in"], formation_field(p, [1.0, -2.0], TABLE1)
    )
    nolimit = FormationParams(**{**_asdict(TABLE1), "limiting": False, "circulate": "none"})
    t2 = formation_terms(p, [1.0, -2.0], nolimit)
    np.testing.assert_allclose(t2["in"], direction(p - [1.0, -2.0], TABLE1.widths, "unit"))
    assert np.all(t2["out"] == 0)


@settings(max_examples=40, deadline=None)
@given(theta=st.floats(-np.pi, np.pi), seed=st.integers(0, 1000))
def test_formation_field_turns_with_its_frame(theta, seed):
    """Rotating robots and frame together rotates the field (equivariance)."""
    params = FormationParams(
        widths=(2.3979, 0.0953),
        d_c=20.0,
        alpha_out=0.2,
        alpha_perp=0.01,
        alpha_in=2.0,
        circulate="ccw",
    )
    p = np.random.default_rng(seed).normal(0, 15, (20, 2))
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    v0 = formation_field(p, [0, 0], params, heading=0.0)
    v1 = formation_field(p @ rot.T, [0, 0], params, heading=theta)
    np.testing.assert_allclose(v1, v0 @ rot.T, atol=1e-12)


def test_elliptical_radius_follows_f_contours():
    params = FormationParams(widths=(4.0, 1.0), d_c=10.0, alpha_out=0.2, alpha_perp=0.1, alpha_in=1)
    # ρ = sqrt((4x² + y²)/1): the points (5, 0) and (0, 10) lie on the same f-contour.
    rho = formation_radius(np.array([[5.0, 0.0], [0.0, 10.0]]), params)
    np.testing.assert_allclose(rho, [10.0, 10.0])
    f = bivariate_normal(np.array([[0.5, 0.0], [0.0, 1.0]]), (4.0, 1.0))
    assert f[0] == pytest.approx(f[1])
    eu = FormationParams(**{**_asdict(params), "radius": "euclidean"})
    np.testing.assert_allclose(formation_radius(np.array([[5.0, 0.0]]), eu), [5.0])


def test_to_frame_inverse():
    q = np.random.default_rng(1).normal(size=(5, 2))
    from swarmfield.fields.formation import from_frame

    np.testing.assert_allclose(from_frame(to_frame(q, 0.7), 0.7), q)


def test_attraction_points_to_the_point_and_is_bounded():
    p = np.random.default_rng(2).normal(0, 30, (100, 2))
    point = np.array([5.0, 5.0])
    v = attraction_field(p, point, AttractionParams())
    assert np.all(np.einsum("nk,nk->n", v, point - p) > 0)
    assert np.all(np.linalg.norm(v, axis=1) <= 0.5 + 1e-12)
    g = attraction_field(p, point, AttractionParams(shape="gradient"))
    far = np.linalg.norm(p - point, axis=1) > 20
    assert np.all(np.linalg.norm(g[far], axis=1) < 1e-6)  # eq. (13) dies out: e^(-ωρ²)


def test_obstacle_avoidance_pushes_away_corrected_and_toward_literal():
    p = np.array([[2.0, 0.0], [0.0, -2.5], [30.0, 0.0]])
    c = np.array([[0.0, 0.0]])
    v, clearance = obstacle_avoidance(p, c, [1.0], AvoidanceParams())
    assert v[0, 0] > 0.5 and v[1, 1] < -0.5
    assert np.linalg.norm(v[2]) < 1e-9
    np.testing.assert_allclose(clearance, [1.0, 1.5, 29.0])
    lit = AvoidanceParams(shape="gradient", away=False, normal_literal=True, obstacle_distance=10)
    v2, _ = obstacle_avoidance(p[:1], c, [1.0], lit)
    assert v2[0, 0] < 0  # the printed eq. (10) attracts


def test_robot_avoidance_literal_and_corrected():
    from swarmfield.fields import robot_avoidance

    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    alive = np.array([True, True])
    v, near = robot_avoidance(p, alive, AvoidanceParams())
    assert v[0, 0] < 0 < v[1, 0]
    np.testing.assert_allclose(near, [1.0, 1.0])
    lit = AvoidanceParams(shape="gradient", away=False, normal_literal=True, distance=10.0)
    v2, _ = robot_avoidance(p, alive, lit)
    assert v2[0, 0] > 0 > v2[1, 0]  # toward each other, as printed
