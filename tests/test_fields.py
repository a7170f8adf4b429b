"""Field terms against the oracle (tests/oracles.py, the paper's equations in plain Python),
finite differences, closed forms, signs, limits, zero crossings and symmetries, 2D and 3D.

Tolerances: the oracle evaluates the printed forms (1 − 1/(1 + e^(−z)) where the library uses
σ(−z), e^(−z)/(1 + e^(−z)) without cancellation), so the two agree to a few 1e-16 in absolute
terms, not relative; comparisons use rtol 1e-12 with atol 1e-14 (O(1) fields) unless stated.
"""

from __future__ import annotations

import math

import numpy as np
import oracles as O
import pytest
from hypothesis import assume, given, settings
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
    formation_radius,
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
    unit,
)
from swarmfield.fields.formation import (
    band_axes,
    band_perimeter,
    even_spacing,
    from_frame,
    plane_offset,
    to_frame,
)

pytestmark = pytest.mark.kernel

TABLE1 = FormationParams()  # Table I, circling column
TRAJ = FormationParams(
    widths=(2.3979, 0.0953), d_c=20.0, alpha_out=0.2, alpha_in=30.0, circulate="none",
    gradient="scaled", scale_length=20.0,
)  # fmt: skip
coord = st.floats(-3.0, 3.0, allow_nan=False)
width = st.floats(0.05, 3.0)


def close(a, b, rtol=1e-12, atol=1e-14):
    np.testing.assert_allclose(a, b, rtol=rtol, atol=atol)


def fd_grad(f, p, h=1e-6):
    """Central finite-difference gradient of a scalar function of (N, d) rows."""
    g = np.zeros_like(p)
    for k in range(p.shape[1]):
        e = np.zeros(p.shape[1])
        e[k] = h
        g[:, k] = (f(p + e) - f(p - e)) / (2 * h)
    return g


def replace_params(p, **kw):
    return type(p)(**{**{k: getattr(p, k) for k in p.__slots__}, **kw})


def oracle_terms(p, center, params, heading=0.0, rho=None):
    """The oracle's four formation terms for rows p (N, d)."""
    d = p.shape[1]
    out = {k: np.zeros_like(p) for k in ("out", "perp", "in", "plane")}
    for i, row in enumerate(p):
        t = O.formation_terms_one(row, center, heading, params, 0.0 if rho is None else rho[i])
        for k in out:
            out[k][i] = t[k][:d]
    return out


# --- eq. (1), (2), (7), (8): finite differences and the printed forms --------------------------


@settings(max_examples=60, deadline=None)
@given(x=coord, y=coord, a=width, b=width)
def test_bivariate_gradient_matches_finite_differences(x, y, a, b):
    p = np.array([[x, y]])
    g = bivariate_gradient(p, (a, b))
    fd = fd_grad(lambda q: bivariate_normal(q, (a, b)), p)
    np.testing.assert_allclose(g, fd, atol=1e-7, rtol=1e-5)
    close(bivariate_normal(p, (a, b)), [O.normal_eq1((x, y, 0.0), (a, b, 0.0))])
    close(g[0], O.gradient_eq2((x, y, 0.0), (a, b, 0.0))[:2])


@settings(max_examples=40, deadline=None)
@given(x=coord, y=coord, z=coord, w=width)
def test_trivariate_gradient_matches_finite_differences(x, y, z, w):
    p = np.array([[x, y, z]])
    widths = (w, 2 * w, 0.5 * w)
    fd = fd_grad(lambda q: bivariate_normal(q, widths), p)
    np.testing.assert_allclose(bivariate_gradient(p, widths), fd, atol=1e-7, rtol=1e-5)
    close(bivariate_gradient(p, widths)[0], O.gradient_eq2((x, y, z), widths))


@settings(max_examples=40, deadline=None)
@given(x=coord, y=coord, z=coord, w=st.floats(0.001, 2.0))
def test_symmetric_gradient_matches_finite_differences(x, y, z, w):
    for p in (np.array([[x, y]]), np.array([[x, y, z]])):
        fd = fd_grad(lambda q: symmetric_normal(q, w), p)
        np.testing.assert_allclose(symmetric_gradient(p, w), fd, atol=1e-7, rtol=1e-5)
        q = O.vec(p[0])
        close(symmetric_normal(p, w), [O.normal_eq7(q, w, False)])
        close(symmetric_normal(p, w, literal=True), [O.normal_eq7(q, w, True)])
        for literal in (False, True):
            close(symmetric_gradient(p, w, literal=literal)[0],
                  O.vector_eq8(q, w, literal)[: p.shape[1]])  # fmt: skip


def test_symmetric_normal_literal_is_not_radial():
    p = np.array([[1.0, -1.0], [-1.0, 1.0], [1.0, 1.0]])
    f = symmetric_normal(p, 0.5, literal=True)
    assert f[0] == pytest.approx(1.0) and f[1] == pytest.approx(1.0)  # Δx+Δy = 0
    assert f[2] == pytest.approx(np.exp(-1.0))
    np.testing.assert_allclose(symmetric_normal(p, 0.5), np.exp(-0.5 * 2))
    # The printed exponent is clipped at 700: finite far toward −x − y.
    assert symmetric_normal(np.array([[-1e6, -1e6]]), 0.5, literal=True)[0] == math.exp(700.0)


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
@given(x=coord, y=coord, z=coord, a=width, b=width, g=width, three=st.booleans())
def test_direction_modes_against_the_oracle(x, y, z, a, b, g, three):
    assume(math.hypot(x, y, z if three else 0.0) > 1e-6)
    p = np.array([[x, y, z]]) if three else np.array([[x, y]])
    w = (a, b, g) if three else (a, b)
    q, w3 = O.vec(p[0]), O.vec(w)
    for mode in ("raw", "unit", "scaled", "radial"):
        got = direction(p, w, mode, scale_length=2.0)[0]
        close(got, O._direction(q, w3, mode, 2.0)[: p.shape[1]])
    u = direction(p, w, "unit")[0]
    assert np.linalg.norm(u) == pytest.approx(1.0)
    gr = bivariate_gradient(p, w)[0]
    assume(np.linalg.norm(gr) > 1e-200)  # unit is parallel to the printed gradient
    np.testing.assert_allclose(u, gr / np.linalg.norm(gr), rtol=1e-9, atol=1e-12)


def test_direction_is_zero_at_the_centre():
    for mode in ("raw", "unit", "scaled", "radial"):
        for d in (2, 3):
            v = direction(np.zeros((1, d)), (1.0,) * d, mode)
            assert np.all(v == 0.0) and np.all(np.isfinite(v))


# --- eq. (3)–(5), (9), (12): the limiting functions as printed --------------------------------


def test_limiting_functions_are_the_printed_equations():
    r = np.linspace(-5.0, 60.0, 1301)
    for a in (0.001, 0.2, 1.0, 30.0):
        close(s_out(r, a), [O.s_out_eq3(x, a) for x in r])
        close(s_in(r, a, 10.0), [O.s_in_eq5(x, a, 10.0) for x in r])
        close(s_avoid(r, a, 6.0), [O.s_avoid_eq9(x, a, 6.0) for x in r])
        close(s_attract(r, a), [O.s_attract_eq12(x, a) for x in r])
        for literal in (False, True):
            close(n_perp(r, a, 10.0, literal=literal),
                  [O.n_perp_eq4(x, a, 10.0, literal) for x in r])  # fmt: skip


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
        for f in (s_out(1e12, 0.2), s_in(1e12, 30.0, 10.0), s_avoid(1e12, 8.0, 6.0),
                  s_in(-1e12, 30.0, 10.0), n_perp(-1e12, 1.0, 10.0, literal=True)):  # fmt: skip
            assert np.isfinite(f)


def test_ring_radius_table_one():
    r = ring_radius(TABLE1)
    assert r == pytest.approx(10.4478, abs=1e-4)
    assert r == pytest.approx(O.ring_radius(TABLE1), abs=1e-10)
    assert s_in(r, 1.0, 10.0) == pytest.approx(s_out(r, 0.2), abs=1e-12)
    assert ring_radius(replace_params(TABLE1, limiting=False)) == 0.0
    assert ring_radius(replace_params(TABLE1, inner="s_attract")) == 0.0


# --- eq. (6): the formation field, every switch ---------------------------------------------------

VARIANTS_2D = {
    "table1": TABLE1,
    "cw": replace_params(TABLE1, circulate="cw"),
    "none": replace_params(TABLE1, circulate="none"),
    "raw": replace_params(TABLE1, widths=(0.01, 0.02), gradient="raw"),
    "scaled-trajectory": TRAJ,
    "scaled-L": replace_params(TABLE1, gradient="scaled", scale_length=7.0),
    "radial-ellipse": replace_params(TRAJ, gradient="radial", circulate="ccw"),
    "unit-ellipse": replace_params(TRAJ, gradient="unit"),
    "euclidean-ellipse": replace_params(TRAJ, radius="euclidean", gradient="unit"),
    "perp-literal": replace_params(TABLE1, perp_literal=True, widths=(1.0, 3.0)),
    "perp-literal-cw": replace_params(TABLE1, perp_literal=True, circulate="cw"),
    "n-perp-literal": replace_params(TABLE1, n_perp_literal=True, alpha_perp=0.05),
    "n-perp-steep": replace_params(TABLE1, alpha_perp=0.5),
    "no-limiting": replace_params(TRAJ, limiting=False),
    "no-limiting-circulate": replace_params(TABLE1, limiting=False),
    "inner-s-attract": replace_params(TRAJ, inner="s_attract", alpha_attract=0.3),
}


@pytest.mark.parametrize("name", list(VARIANTS_2D))
def test_formation_terms_against_the_oracle_2d(name):
    params = VARIANTS_2D[name]
    rng = np.random.default_rng(abs(hash(name)) % 1000)
    p = rng.normal(0.0, 15.0, (60, 2))
    p[0] = [1.5, -2.0]  # the centre (c = (1.5, −2)) itself: d = 0
    rho = rng.uniform(0.0, 20.0, 60)
    for heading in (0.0, 0.7, -2.9):
        got = formation_terms(p, [1.5, -2.0], params, heading=heading, attract_distance=rho)
        want = oracle_terms(p, [1.5, -2.0], params, heading, rho)
        for k in want:
            close(got[k], want[k])
        close(formation_field(p, [1.5, -2.0], params, heading=heading, attract_distance=rho),
              sum(want.values()))  # fmt: skip
        assert np.all(got["plane"] == 0.0)


def test_inner_s_attract_is_eq_16_as_printed():
    """``inner = "s_attract"``: the second term of eq. (16) is S_attract(ρ_attract)·d: with the
    distance to the attractive point, not the radius, and only once (doubled, it fails)."""
    params = replace_params(TRAJ, inner="s_attract")
    p = np.array([[15.0, 4.0], [-3.0, 18.0], [2.0, -1.0]])
    rho = np.array([0.01, 0.05, 3.0])
    got = formation_terms(p, [0.0, 0.0], params, attract_distance=rho)["in"]
    d = direction(p, params.widths, "scaled", scale_length=20.0)
    want = (1.0 / (1.0 + np.exp(-20.0 * rho)) - 0.5)[:, None] * d  # α_attract = 20
    close(got, want)
    assert np.all(np.linalg.norm(want, axis=1) > 0.01)  # not vacuous
    close(got, oracle_terms(p, [0.0, 0.0], params, rho=rho)["in"])
    with pytest.raises(ValueError, match="attractive point"):
        formation_terms(p, [0.0, 0.0], params)


def test_radial_field_vanishes_on_the_ring_and_restores():
    r_star = ring_radius(TABLE1)
    params = replace_params(TABLE1, circulate="none")
    for r, sign in ((r_star, 0), (r_star - 2, +1), (r_star + 2, -1), (3.0, +1), (40.0, -1)):
        v = formation_field(np.array([[r, 0.0]]), [0.0, 0.0], params)
        if sign == 0:
            assert abs(v[0, 0]) < 1e-12
        else:
            assert np.sign(v[0, 0]) == sign  # outward inside the ring, inward outside


@settings(max_examples=50, deadline=None)
@given(x=st.floats(-20, 20), y=st.floats(-20, 20))
def test_perpendicular_is_perpendicular_and_circulates(x, y):
    assume(math.hypot(x, y) > 1e-3)
    p = np.array([[x, y]])
    d = direction(p, (1.0, 1.0), "unit")
    ccw = perpendicular(d, "ccw")
    cw = perpendicular(d, "cw")
    assert abs(np.dot(ccw[0], d[0])) < 1e-12
    np.testing.assert_allclose(cw, -ccw)
    assert x * ccw[0, 1] - y * ccw[0, 0] > 0  # positive angular momentum about the centre
    dd = O.vec(d[0])
    close(ccw[0], O.cross(dd, (0.0, 0.0, 1.0))[:2])


def test_unit_and_perpendicular_on_rows_2d_and_3d():
    v = np.array([[3.0, 4.0, 12.0], [0.0, 0.0, 0.0], [1e-100, 0.0, 0.0]])
    close(unit(v), [[3 / 13, 4 / 13, 12 / 13], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    close(unit(v[:, :2]), [[0.6, 0.8], [0.0, 0.0], [1.0, 0.0]])
    d = np.array([[0.6, -0.8, 0.5]])
    close(perpendicular(d, "ccw"), [[-0.8, -0.6, 0.0]])  # (d_y, −d_x, 0): z dropped
    close(perpendicular(d, "cw", literal=True), [[-0.6, -0.8, 0.0]])
    with pytest.raises(ValueError, match="circulate"):
        perpendicular(d, "none")
    with pytest.raises(ValueError, match="gradient mode"):
        direction(d, (1.0, 1.0, 1.0), "steepest")


def test_literal_perpendicular_is_not_perpendicular():
    d = np.array([[1.0, 0.2]])
    lit = perpendicular(d, "ccw", literal=True)
    np.testing.assert_allclose(lit, [[1.0, -0.2]])
    np.testing.assert_allclose(perpendicular(d, "cw", literal=True), [[-1.0, 0.2]])
    assert abs(np.dot(lit[0], d[0])) > 0.9


@settings(max_examples=40, deadline=None)
@given(theta=st.floats(-np.pi, np.pi), seed=st.integers(0, 1000))
def test_formation_field_turns_with_its_frame(theta, seed):
    """Rotating robots and frame together rotates the field (equivariance)."""
    params = replace_params(TRAJ, alpha_perp=0.01, alpha_in=2.0, circulate="ccw")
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
    eu = replace_params(params, radius="euclidean")
    np.testing.assert_allclose(formation_radius(np.array([[5.0, 0.0]]), eu), [5.0])
    q = np.random.default_rng(5).normal(0, 10, (30, 2))
    for prm in (params, eu):
        close(formation_radius(q, prm), [O.formation_radius(r, (0, 0), 0.0, prm) for r in q])


def test_to_frame_inverse():
    q = np.random.default_rng(1).normal(size=(5, 3))
    np.testing.assert_allclose(from_frame(to_frame(q, 0.7), 0.7), q)
    np.testing.assert_allclose(to_frame(q, 0.7)[:, 2], q[:, 2])  # the frame turns about z
    close(to_frame(q, 0.7)[0], O.turn(-0.7, O.vec(q[0])))


# --- the band: r*, its axes, its perimeter, the even spacing --------------------------------------


def test_band_axes_perimeter_and_even_spacing_against_the_oracle():
    circle = TABLE1
    r = ring_radius(circle)
    assert band_axes(circle) == pytest.approx((r, r), rel=1e-12)
    assert band_perimeter(circle) == pytest.approx(2 * np.pi * r, rel=1e-12)
    for n in (2, 3, 10, 57):
        assert even_spacing(circle, n) == pytest.approx(2 * r * np.sin(np.pi / n), rel=1e-12)
    assert even_spacing(circle, 1) == even_spacing(circle, 2)  # n is taken as at least 2
    ellipses = (
        TRAJ,
        replace_params(TRAJ, widths=(4.0, 1.0)),
        replace_params(TRAJ, radius="euclidean"),
    )
    for params in ellipses:
        assert band_axes(params) == pytest.approx(O.band_axes(params), rel=1e-10)
        a, b = O.band_axes(params)
        # Ramanujan's second approximation of the perimeter: ≤ 1e-6 off for this 5:1 ellipse
        assert band_perimeter(params) == pytest.approx(O.ellipse_perimeter(a, b), rel=1e-6)
        assert even_spacing(params, 10) == pytest.approx(O.even_spacing(params, 10), rel=1e-6)
    assert band_axes(TRAJ)[0] == pytest.approx(band_axes(TRAJ)[1] * np.sqrt(0.0953 / 2.3979))


def test_shell_band_area_and_spacing():
    sphere = FormationParams(widths=(1.0, 1.0, 1.0), shape="shell")
    r = ring_radius(sphere)
    assert band_axes(sphere) == pytest.approx((r, r, r), rel=1e-12)
    lattice = np.sqrt(2 * 4 * np.pi * r * r / (np.sqrt(3) * 20))
    assert even_spacing(sphere, 20) == pytest.approx(lattice, rel=1e-12)
    for w in ((1.0, 2.0, 3.0), (1.0, 1.0, 4.0), (0.5, 3.0, 3.0)):
        shell = FormationParams(widths=w, shape="shell")
        assert band_axes(shell) == pytest.approx(O.band_axes(shell), rel=1e-10)
        # Knud Thomsen's area formula is within 1.1 % of the exact (elliptic-integral) area,
        # so the spacing (∝ √A) within 0.6 %.
        assert even_spacing(shell, 20) == pytest.approx(O.even_spacing(shell, 20), rel=6e-3)


# --- 3D: the ring in a tilted plane and the shell -------------------------------------------------

TILT = (0.0, 0.5, math.sqrt(3.0) / 2.0)  # 30° from vertical, as the uav-ring-3d preset
RING3 = FormationParams(widths=(3.0910,) * 3, alpha_in=2.0, alpha_plane=2.0, plane_normal=TILT)
RING3_ELLIPSE = replace_params(RING3, widths=(2.0, 0.5, 1.0), circulate="cw", alpha_perp=0.05)
SHELL = FormationParams(widths=(1.0, 1.0, 1.0), shape="shell", circulate="none", alpha_in=2.0)
SHELL_ELLIPSOID = replace_params(SHELL, widths=(1.0, 2.0, 0.5), circulate="ccw", plane_normal=TILT)
VARIANTS_3D = {
    "ring-flat": replace_params(RING3, plane_normal=(0.0, 0.0, 1.0)),
    "ring-tilted": RING3,
    "ring-tilted-ellipse-cw": RING3_ELLIPSE,
    "ring-normal-near-x": replace_params(RING3_ELLIPSE, plane_normal=(1.0, 0.2, 0.1)),
    "ring-literal": replace_params(RING3_ELLIPSE, perp_literal=True, n_perp_literal=True),
    "ring-radial": replace_params(RING3_ELLIPSE, gradient="radial"),
    "ring-scaled": replace_params(RING3, gradient="scaled", scale_length=10.0),
    "ring-no-limiting": replace_params(RING3, limiting=False),
    "shell-sphere": SHELL,
    "shell-ellipsoid-circulating": SHELL_ELLIPSOID,
    "shell-euclidean-raw": replace_params(
        SHELL_ELLIPSOID, radius="euclidean", gradient="raw", widths=(0.01, 0.02, 0.005)
    ),  # fmt: skip
    "shell-inner-s-attract": replace_params(SHELL, inner="s_attract"),
}


@pytest.mark.parametrize("name", list(VARIANTS_3D))
def test_formation_terms_against_the_oracle_3d(name):
    params = VARIANTS_3D[name]
    rng = np.random.default_rng(7)
    p = rng.normal(0.0, 12.0, (50, 3))
    rho = rng.uniform(0.0, 5.0, 50)
    c = [1.0, 2.0, -3.0]
    for heading in (0.0, 1.1):
        got = formation_terms(p, c, params, heading=heading, attract_distance=rho)
        want = oracle_terms(p, c, params, heading, rho)
        for k in want:
            close(got[k], want[k])
    if params.shape == "shell":
        assert np.all(got["plane"] == 0.0)
    else:
        assert np.abs(got["plane"]).max() > 0.1


def test_ring_plane_term_closed_form():
    """The plane term of a 3D ring is eq. (5) on the height h above the plane with its band at
    0: −(σ(α_plane·h) − 1/2)·n̂. It vanishes on the plane, has slope α_plane/4 there and
    saturates at 1/2; it is along the normal (in world coordinates, the frame turned)."""
    n = np.array(TILT)
    e1, e2, _ = O.plane_axes(TILT)
    heading = 0.6
    c = np.array([5.0, -1.0, 2.0])
    rot = np.array([[np.cos(heading), -np.sin(heading), 0], [np.sin(heading), np.cos(heading), 0],
                    [0, 0, 1.0]])  # fmt: skip
    n_world = rot @ n
    h = np.array([0.0, 1e-4, -1e-4, 0.3, -2.0, 40.0])
    base = 10.0 * np.array(e1)  # in the plane, at 10 ft
    p = c + (base[None, :] + h[:, None] * n[None, :]) @ rot.T
    plane = formation_terms(p, c, RING3, heading=heading)["plane"]
    want = -(1.0 / (1.0 + np.exp(-2.0 * h)) - 0.5)[:, None] * n_world[None, :]
    close(plane, want)
    assert np.all(plane[0] == 0.0)
    slope = (plane[1] - plane[2]) @ n_world / 2e-4
    assert slope == pytest.approx(-2.0 / 4.0, rel=1e-6)
    assert np.linalg.norm(plane[5]) == pytest.approx(0.5, abs=1e-12)
    local = to_frame(p - c, heading)
    close(plane_offset(local, RING3), h, atol=1e-12)
    # The in-plane terms lie in the plane.
    t = formation_terms(p, c, RING3, heading=heading)
    for k in ("out", "perp", "in"):
        assert np.abs(t[k] @ n_world).max() < 1e-12


def test_ring_in_plane_radius_and_circulation():
    """Points of a tilted ring at the in-plane radius r* feel no radial or plane term and move
    along the band, counter-clockwise about the normal."""
    r = ring_radius(RING3)
    e1, e2, n = (np.array(v) for v in O.plane_axes(TILT))
    th = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    p = r * (np.cos(th)[:, None] * e1 + np.sin(th)[:, None] * e2)
    t = formation_terms(p, [0, 0, 0], RING3)
    assert np.abs(t["out"] + t["in"]).max() < 1e-12 and np.abs(t["plane"]).max() < 1e-12
    tangent = -np.sin(th)[:, None] * e1 + np.cos(th)[:, None] * e2
    close(t["perp"], tangent * np.exp(-RING3.alpha_perp * (r - RING3.d_c) ** 2), atol=1e-12)
    assert np.all(np.einsum("nk,k->n", np.cross(p, t["perp"]), n) > 0)  # ccw about n̂
    close(formation_radius(p, RING3), np.full(12, r))
    close(plane_offset(p, RING3), np.zeros(12), atol=1e-12)


def test_shell_radial_field_vanishes_on_the_sphere():
    r = ring_radius(SHELL)
    v = np.random.default_rng(3).normal(size=(40, 3))
    v /= np.linalg.norm(v, axis=1)[:, None]
    for k, sign in ((1.0, 0), (0.7, 1), (1.4, -1)):
        f = formation_field(k * r * v, [0, 0, 0], SHELL)
        radial = np.einsum("nk,nk->n", f, v)
        if sign == 0:
            assert np.abs(f).max() < 1e-12
        else:
            assert np.all(np.sign(radial) == sign)  # out inside the shell, in outside
            np.testing.assert_allclose(np.cross(f, v), 0.0, atol=1e-12)  # radial only


def test_shell_direction_is_the_trivariate_gradient():
    params = replace_params(SHELL_ELLIPSOID, circulate="none", plane_normal=(0.0, 0.0, 1.0))
    p = np.random.default_rng(4).normal(0, 0.8, (20, 3))
    t = formation_terms(p, [0, 0, 0], replace_params(params, limiting=False))
    fd = fd_grad(lambda q: bivariate_normal(q, params.widths), p)
    unit_fd = fd / np.linalg.norm(fd, axis=1)[:, None]
    np.testing.assert_allclose(t["in"], unit_fd, atol=1e-7)


# --- eq. (12)–(14): attraction; eq. (9)–(11): obstacles ------------------------------------------


@pytest.mark.parametrize("dim", [2, 3])
def test_attraction_points_to_the_point_and_is_bounded(dim):
    p = np.random.default_rng(2).normal(0, 30, (100, dim))
    point = np.array([5.0, 5.0, -1.0][:dim])
    forms = (
        AttractionParams(),
        AttractionParams(shape="gradient", gain=2.0),
        AttractionParams(shape="gradient", normal_literal=True, omega=0.001),
    )
    for params in forms:
        v = attraction_field(p, point, params)
        want = [O.attraction_eq14(O.sub(O.vec(r), O.vec(point)), params)[:dim] for r in p]
        close(v, np.array(want))
    v = attraction_field(p, point, AttractionParams())
    assert np.all(np.einsum("nk,nk->n", v, point - p) > 0)
    assert np.all(np.linalg.norm(v, axis=1) <= 0.5 + 1e-12)
    g = attraction_field(p, point, AttractionParams(shape="gradient"))
    far = np.linalg.norm(p - point, axis=1) > 20
    assert np.all(np.linalg.norm(g[far], axis=1) < 1e-6)  # eq. (13) dies out: e^(-ωρ²)
    assert np.all(attraction_field(point[None, :], point, AttractionParams()) == 0.0)


AVOID_VARIANTS = {
    "corrected": AvoidanceParams(obstacle_distance=2.5),
    "gradient": AvoidanceParams(shape="gradient", omega=0.05),
    "toward": AvoidanceParams(away=False),
    "literal": AvoidanceParams(
        shape="gradient",
        away=False,
        normal_literal=True,
        obstacle_distance=10.0,
        obstacle_measure="center",
    ),  # fmt: skip
    "center": AvoidanceParams(obstacle_measure="center", obstacle_distance=3.0),
}


@pytest.mark.parametrize("name", list(AVOID_VARIANTS))
@pytest.mark.parametrize("dim", [2, 3])
def test_obstacle_avoidance_against_the_oracle(name, dim):
    params = AVOID_VARIANTS[name]
    rng = np.random.default_rng(9)
    p = rng.uniform(-10, 10, (80, dim))
    centers = rng.uniform(-8, 8, (4, dim))
    radii = np.array([1.0, 0.5, 2.0, 1.5])
    v, clearance = obstacle_avoidance(p, centers, radii, params)
    want = np.zeros_like(p)
    for i, row in enumerate(p):
        for c, rad in zip(centers, radii, strict=True):
            q = O.sub(O.vec(row), O.vec(c))
            want[i] += O.obstacle_term_eq11(q, rad, params)[:dim]
    close(v, want)
    close(clearance, np.min(np.linalg.norm(p[:, None] - centers[None], axis=2) - radii, axis=1))
    assert np.abs(want).max() > 0.1  # robots inside the distance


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
    v3, clear3 = obstacle_avoidance(p, np.zeros((0, 2)), [], AvoidanceParams())
    assert np.all(v3 == 0.0) and np.all(np.isinf(clear3))


def test_robot_avoidance_literal_and_corrected():
    from swarmfield.fields import robot_avoidance

    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    alive = np.array([True, True])
    v, near = robot_avoidance(p, alive, AvoidanceParams())
    assert v[0, 0] < 0 < v[1, 0]  # corrected: away from each other
    np.testing.assert_allclose(v[0], [-O.s_avoid_eq9(1.0, 8.0, 6.0), 0.0], rtol=1e-12)
    np.testing.assert_allclose(near, [1.0, 1.0])
    lit = AvoidanceParams(shape="gradient", away=False, normal_literal=True, distance=10.0)
    v2, _ = robot_avoidance(p, alive, lit)
    assert v2[0, 0] > 0 > v2[1, 0]  # toward each other, as printed
    want = O.pair_term_eq11((-1.0, 0.0, 0.0), lit, 10.0)[:2]
    np.testing.assert_allclose(v2[0], want, rtol=1e-12)


def test_the_equations_run_only_in_compiled_code():
    """A per-robot equation has no Python entry point (it is compiled into the drivers): called
    from Python it raises a TypeError naming it, instead of crashing the interpreter; the array
    function is its Python face. With the JIT off it is plain Python and simply runs."""
    from swarmfield._jit import DISABLED
    from swarmfield.fields.limiting import s_out_eq3

    want = 1.0 / (1.0 + math.exp(0.2 * 3.0))
    assert float(s_out(3.0, 0.2)) == pytest.approx(want, rel=1e-15)
    if DISABLED:
        assert s_out_eq3(3.0, 0.2) == pytest.approx(want, rel=1e-15)
    else:
        with pytest.raises(TypeError, match="s_out_eq3 runs only inside swarmfield's compiled"):
            s_out_eq3(3.0, 0.2)


# --- the formation's code paths in the fused step ---------------------------------------------

_REF = (0.5, -0.25, 0.0, 0.3, math.cos(0.3), math.sin(0.3), 0.0, 0.0, 0.0, 0.0)


def _formation_loop(form):
    import numba

    from swarmfield.fields.command import formation_terms_eq15_16

    @numba.njit(error_model="numpy")
    def loop(F, q, out):
        for i in range(q.shape[0]):
            t = formation_terms_eq15_16(q[i, 0], q[i, 1], 0.0, _REF, F, form)
            for k in range(4):
                out[i, k, 0] = t[k][0]
                out[i, k, 1] = t[k][1]
                out[i, k, 2] = t[k][2]

    return loop


def test_the_common_formation_compiles_its_own_path_only():
    """The fused step compiles its loop over robots for the common formation shape (Table I's
    ring: unit d, limiting on, circulating, corrected, no plane term) with that shape's flags
    as constants, and one loop for any other shape that reads them from the record. The two
    give the same terms to the bit for a record of the common shape; the common loop holds
    only its own path: three exponentials (S_out, S_in, N⊥; each rounds once,
    ``llvm.floor``) where the loop reading the record holds five (the gradient's and the
    plane term's besides), and fewer divisions. Every other shape is FORM_OTHER."""
    import re

    from swarmfield.fields.formation import (
        FORM_ANY,
        FORM_MAIN,
        FORM_OTHER,
        formation_record,
        formation_table,
    )

    assert formation_record(TABLE1).form == FORM_MAIN
    others = [
        {"circulate": "none"}, {"gradient": "scaled"}, {"gradient": "radial"},
        {"limiting": False}, {"inner": "s_attract"}, {"perp_literal": True},
        {"n_perp_literal": True}, {"widths": (3.091, 3.091, 3.091)},
        {"widths": (3.091, 3.091, 3.091), "shape": "shell"},
    ]  # fmt: skip
    for change in others:
        assert formation_record(FormationParams(**change)).form == FORM_OTHER, change
    main, any_ = _formation_loop(FORM_MAIN), _formation_loop(FORM_ANY)
    F = formation_table([TABLE1])[0]
    q = np.random.default_rng(0).uniform(-30.0, 30.0, (257, 2))
    q[0] = _REF[:2]  # the centre itself
    t_main, t_any = np.zeros((q.shape[0], 4, 3)), np.zeros((q.shape[0], 4, 3))
    main(F, q, t_main)
    any_(F, q, t_any)
    np.testing.assert_array_equal(t_main, t_any)
    want = formation_terms(q, _REF[:2], TABLE1, heading=0.3)  # the array API: the record's path
    for k, name in enumerate(("out", "perp", "in", "plane")):
        np.testing.assert_array_equal(t_main[:, k, :2], want[name])

    def count(fn, what):
        return len(re.findall(what, fn.inspect_llvm(fn.signatures[0])))

    assert count(main, r"call [^\n]*@llvm\.floor") == 3
    assert count(any_, r"call [^\n]*@llvm\.floor") == 5
    assert count(main, r" fdiv ") < count(any_, r" fdiv ")
