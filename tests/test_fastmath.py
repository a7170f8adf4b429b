"""The vectorisable elementary functions of swarmfield._math against long-double references.

Errors are in ulps of the correctly rounded result, measured against numpy's float128 (64-bit
mantissa) functions, over the ranges the physics uses and beyond; special values follow C99;
the functions compile to SIMD code in a loop (no library call).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numba
import numpy as np
import pytest

from swarmfield import _math as fm

L = np.longdouble
RNG = np.random.default_rng(20261215)


@numba.njit
def _exp(x, out):
    for i in range(x.size):
        out[i] = fm.exp(x[i])


@numba.njit
def _sincos(x, s, c):
    for i in range(x.size):
        s[i], c[i] = fm.sincos(x[i])


@numba.njit
def _atan2(y, x, out):
    for i in range(x.size):
        out[i] = fm.atan2(y[i], x[i])


@numba.njit
def _sqrt(x, out):
    for i in range(x.size):
        out[i] = fm.sqrt(x[i])


def exp(x):
    x = np.ascontiguousarray(x, dtype=np.float64)
    out = np.empty_like(x)
    _exp(x, out)
    return out


def sincos(x):
    x = np.ascontiguousarray(x, dtype=np.float64)
    s, c = np.empty_like(x), np.empty_like(x)
    _sincos(x, s, c)
    return s, c


def atan2(y, x):
    y, x = np.broadcast_arrays(np.asarray(y, float), np.asarray(x, float))
    y, x = np.ascontiguousarray(y), np.ascontiguousarray(x)
    out = np.empty_like(x)
    _atan2(y, x, out)
    return out


def ulps(got, want):
    """|got − want| in units of the last place of want rounded to double (ulp of the smallest
    normal for subnormal results)."""
    w = want.astype(np.float64)
    unit = np.spacing(np.maximum(np.abs(w), np.finfo(np.float64).tiny)).astype(L)
    return np.abs(got.astype(L) - want) / unit


# --- exp --------------------------------------------------------------------------------------


def test_exp_is_within_one_ulp_over_its_whole_range():
    x = np.concatenate([
        RNG.uniform(-745.0, 709.78, 400_000),  # everything with a normal or subnormal result
        RNG.uniform(-1.0, 1.0, 200_000),  # where the formation and the pair terms live
        RNG.uniform(-40.0, 0.0, 200_000),  # the sigmoids' e^(−|z|)
        np.arange(-1074, 1024) * math.log(2.0),  # the reduction's boundaries k·ln 2
        np.nextafter(np.arange(-1074, 1024) * math.log(2.0), np.inf),
    ])  # fmt: skip
    normal = x > -708.39
    e = ulps(exp(x[normal]), np.exp(x[normal].astype(L)))
    assert e.max() <= 1.0, e.max()
    sub = ~normal  # gradual underflow: within one unit of the smallest subnormal
    got, want = exp(x[sub]), np.exp(x[sub].astype(L))
    assert np.all(np.abs(got.astype(L) - want) <= 5e-324 * 1.0)


def test_exp_special_values():
    x = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 709.79, 800.0, -745.2, -1e308, 1e-320])
    got = exp(x)
    assert got[0] == 1.0 and got[1] == 1.0
    assert got[2] == np.inf and got[3] == 0.0 and np.isnan(got[4])
    assert got[5] == np.inf and got[6] == np.inf  # overflow beyond EXP_HI
    assert got[7] == 0.0 and got[8] == 0.0  # underflow below EXP_LO
    assert got[9] == 1.0
    assert exp(np.array([fm.EXP_HI]))[0] < np.inf
    assert 0.0 < exp(np.array([-745.0]))[0] <= 5e-324


def test_exp_is_monotone():
    x = np.sort(np.concatenate([RNG.uniform(-30, 30, 200_000), RNG.uniform(-0.5, 0.5, 100_000)]))
    assert np.all(np.diff(exp(x)) >= 0.0)


# --- sin, cos ---------------------------------------------------------------------------------


@pytest.mark.parametrize("limit", [4.0, 100.0, 1e4, fm.TRIG_MAX])
def test_sin_and_cos_are_within_one_ulp(limit):
    x = RNG.uniform(-limit, limit, 300_000)
    if limit == 4.0:  # near the multiples of π/2, where the reduction cancels
        k = np.arange(-2, 3)
        x = np.concatenate([x, k * np.pi / 2, np.nextafter(k * np.pi / 2, 9), [1e-300, 1e-10]])
    s, c = sincos(x)
    assert ulps(s, np.sin(x.astype(L))).max() <= 1.0
    assert ulps(c, np.cos(x.astype(L))).max() <= 1.0
    assert np.all(np.abs(s) <= 1.0) and np.all(np.abs(c) <= 1.0)


def test_sin_and_cos_special_values():
    s, c = sincos(np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324]))
    assert s[0] == 0.0 and not np.signbit(s[0]) and c[0] == 1.0
    assert s[1] == 0.0 and np.signbit(s[1]) and c[1] == 1.0
    assert np.all(np.isnan(s[2:5])) and np.all(np.isnan(c[2:5]))
    assert s[5] == 5e-324 and c[5] == 1.0


def test_sin_and_cos_beyond_their_exact_range():
    """Bounded (and still close) up to 1e15 rad; NaN beyond (no silent nonsense)."""
    x = RNG.uniform(-1e14, 1e14, 10_000)
    s, c = sincos(x)
    assert np.all(np.abs(s) <= 1.0) and np.all(np.abs(c) <= 1.0)
    err = np.abs(s.astype(L) - np.sin(x.astype(L)))
    assert np.all(err <= 5e-16 * np.abs(x) + 1e-15)  # the reduction's error, ∝ |x|
    s, c = sincos(np.array([1e15, -1e16, 1e300]))
    assert np.all(np.isnan(s)) and np.all(np.isnan(c))


def test_sin_is_monotone_on_a_quarter_turn():
    x = np.sort(RNG.uniform(-np.pi / 2, np.pi / 2, 200_000))
    assert np.all(np.diff(sincos(x)[0]) >= 0.0)


# --- atan2 ------------------------------------------------------------------------------------


def test_atan2_is_within_two_ulps():
    theta = RNG.uniform(-np.pi, np.pi, 400_000)
    r = np.exp(RNG.uniform(-30, 30, theta.size))
    y, x = r * np.sin(theta), r * np.cos(theta)
    # also very unequal sides, and both tiny or huge
    y = np.concatenate([y, RNG.normal(size=50_000) * 1e-200, RNG.normal(size=50_000) * 1e200])
    x = np.concatenate([x, RNG.normal(size=50_000), RNG.normal(size=50_000) * 1e200])
    e = ulps(atan2(y, x), np.arctan2(y.astype(L), x.astype(L)))
    assert e.max() <= 2.0, e.max()


def test_atan2_special_values_follow_c99():
    inf, z = np.inf, 0.0
    cases = [(z, z), (-z, z), (z, -z), (-z, -z), (z, -1.0), (-z, -1.0), (z, 1.0), (1.0, z),
             (-1.0, z), (inf, inf), (inf, -inf), (-inf, inf), (-inf, -inf), (1.0, inf),
             (1.0, -inf), (-1.0, -inf), (inf, 1.0), (-inf, 1.0), (np.nan, 1.0),
             (1.0, np.nan)]  # fmt: skip
    y = np.array([c[0] for c in cases])
    x = np.array([c[1] for c in cases])
    got = atan2(y, x)
    want = np.arctan2(y, x)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    ok = ~np.isnan(want)
    assert np.all(ulps(got[ok], want[ok].astype(L)) <= 1.0)
    assert np.array_equal(np.signbit(got[ok]), np.signbit(want[ok]))  # signed zeros and π


def test_atan2_stays_in_range():
    y, x = RNG.normal(size=(2, 100_000)) * np.exp(RNG.uniform(-50, 50, (2, 100_000)))
    a = atan2(y, x)
    assert np.all((a >= -np.pi) & (a <= np.pi))


# --- sqrt --------------------------------------------------------------------------------


def test_sqrt_is_the_correctly_rounded_square_root():
    x = np.concatenate([np.exp(RNG.uniform(-700, 700, 100_000)), [0.0, -0.0, np.inf, 5e-324]])
    out = np.empty_like(x)
    _sqrt(x, out)
    assert out.tobytes() == np.sqrt(x).tobytes()
    neg = np.array([-1.0, -np.inf, np.nan])
    out = np.empty_like(neg)
    _sqrt(neg, out)
    assert np.all(np.isnan(out))


# --- code generation ----------------------------------------------------------------------------


@pytest.mark.parametrize("fn", [_exp, _sincos, _atan2, _sqrt])
def test_each_function_vectorises_and_calls_no_library(fn):
    ir = fn.inspect_llvm(fn.signatures[0])
    assert "x double>" in ir  # vector instructions on doubles
    for name in ("@exp(", "@sin(", "@cos(", "@atan2(", "@sqrt(", "@llvm.exp.", "@llvm.sin."):
        assert name not in ir


def test_the_python_fallbacks_give_the_same_bits():
    """With NUMBA_DISABLE_JIT=1 the functions run as Python (coverage): the same results."""
    x = RNG.uniform(-50, 50, 200)
    y = RNG.normal(size=200)
    code = textwrap.dedent(
        """
        import sys, numpy as np
        from swarmfield import _math as fm
        x, y = np.load(sys.argv[1]), np.load(sys.argv[2])
        out = [[fm.exp(v) for v in x], [fm.sincos(v)[0] for v in x], [fm.sincos(v)[1] for v in x],
               [fm.atan2(a, b) for a, b in zip(y, x)], [fm.sqrt(abs(v)) for v in x]]
        np.save(sys.argv[3], np.array(out))
        """
    )
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        np.save(f"{tmp}/x.npy", x)
        np.save(f"{tmp}/y.npy", y)
        env = dict(os.environ, NUMBA_DISABLE_JIT="1")
        subprocess.run([sys.executable, "-c", code, f"{tmp}/x.npy", f"{tmp}/y.npy",
                        f"{tmp}/o.npy"], check=True, env=env)  # fmt: skip
        py = np.load(f"{tmp}/o.npy")
    s, c = sincos(x)
    out = np.empty_like(x)
    _sqrt(np.abs(x), out)
    jit = np.array([exp(x), s, c, atan2(y, x), out])
    assert py.tobytes() == jit.tobytes()
