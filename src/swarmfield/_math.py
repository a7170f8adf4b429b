"""Elementary functions for the compiled physics that vectorise: exp, sin, cos, atan2, sqrt.

numba compiles ``math.exp``, ``math.sin`` and ``math.atan2`` to calls of the C library, one
value at a time: a loop that calls them is not vectorised (numba's SVML path is not
available with the published llvmlite), and they cost 5–15 ns each (benchmark case
``transcendentals``; ≈ 1.7–2.7 ns per value for these, vectorised). The functions here are
plain arithmetic with no branches on the argument (selects instead of ``if``), so LLVM
inlines them and vectorises the loops around them (AVX2/AVX-512 lanes of float64).

Accuracy, measured over the ranges below against 64-bit-mantissa (long double) references
(tests/test_fastmath.py; docs/performance.md gives the command):

========  ===========================================  ========================
function  arguments                                    error bound
========  ===========================================  ========================
exp       every double (0 below −745.13, inf above     ≤ 1 ulp (normal results)
          709.78, NaN for NaN)
sin, cos  |x| ≤ :data:`TRIG_MAX` (≈ 1.6·10⁶ rad)        ≤ 1 ulp, |result| ≤ 1
atan2     every pair of doubles (signed zeros and      ≤ 2 ulp
          infinities as C99 ``atan2``)
sqrt      every double: the hardware instruction       correctly rounded
========  ===========================================  ========================

Method: Cody–Waite range reduction (x = k·ln 2 + r for exp, x = k·π/2 + r in two steps for
sin and cos, octants for atan2) and polynomials on the reduced argument whose coefficients
are Chebyshev fits computed in 60-digit arithmetic (mpmath), with the scale 2^k built by
writing k into the exponent field of a float64 (an int64 reinterpreted as a double, the
:func:`bits_to_float` intrinsic). There is no fused multiply–add, so the results are the same
on every machine and in every lane. Beyond :data:`TRIG_MAX` the error of sin and cos grows
with |x| (below 5e-16·|x|, the result within [−1, 1]); beyond 1e15 rad they are NaN, as for
an infinite or NaN x (the swarm's angles are headings and steering angles, |x| < 8).

With ``NUMBA_DISABLE_JIT=1`` the same code runs as Python (the bit casts through numpy).
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import intrinsic

from swarmfield._jit import DISABLED, scalar

#: A positive floor for divisors that are positive by construction (``x / max(d, TINY)``): it
#: changes no valid value and lets the compiler drop its division-by-zero check, a branch
#: that stops the vectoriser.
TINY = 1e-300

# -- bit casts ----------------------------------------------------------------------------------

if DISABLED:

    def bits_to_float(i):
        """The float64 whose bits are the int64 ``i``."""
        return float(np.array([i], dtype=np.int64).view(np.float64)[0])

    def float_to_bits(x):
        """The bits of the float64 ``x`` as an int64."""
        return int(np.array([x], dtype=np.float64).view(np.int64)[0])

else:

    @intrinsic
    def bits_to_float(typingctx, i):
        """The float64 whose bits are the int64 ``i`` (an LLVM bitcast: no instruction)."""

        def codegen(context, builder, signature, args):
            from llvmlite import ir

            return builder.bitcast(args[0], ir.DoubleType())

        return types.float64(types.int64), codegen

    @intrinsic
    def float_to_bits(typingctx, x):
        """The bits of the float64 ``x`` as an int64 (an LLVM bitcast)."""

        def codegen(context, builder, signature, args):
            from llvmlite import ir

            return builder.bitcast(args[0], ir.IntType(64))

        return types.int64(types.float64), codegen


if DISABLED:

    def floor(x):
        """⌊x⌋ as a Python float (numpy's scalars would warn where the compiled code is silent:
        an exponential that underflows to 0 is no error)."""
        return float(math.floor(x)) if math.isfinite(x) else float(x)

else:
    floor = np.floor


if DISABLED:

    def select(c, a, b):
        """``a`` where ``c`` else ``b``."""
        return a if c else b

else:

    @intrinsic
    def select(typingctx, c, a, b):
        """``a`` where ``c`` else ``b``, as one LLVM ``select`` (no branch: both are computed).

        A Python conditional expression is a branch in numba's IR; LLVM turns small ones into
        selects, but not reliably in a large loop body, and a branch stops the vectoriser.
        """
        if not isinstance(c, (types.Boolean, types.Integer)):
            return None
        ty = a if a == b else typingctx.unify_types(a, b)
        if ty is None:
            return None

        def codegen(context, builder, signature, args):
            cond, x, y = args
            x = context.cast(builder, x, signature.args[1], ty)
            y = context.cast(builder, y, signature.args[2], ty)
            if cond.type.width != 1:  # an integer flag: nonzero is true
                cond = builder.icmp_unsigned("!=", cond, cond.type(0))
            return builder.select(cond, x, y)

        return ty(c, a, b), codegen


@scalar
def signbit(x):
    """True when the sign bit of ``x`` is set (−0.0 and NaNs with the bit included)."""
    return float_to_bits(x) < 0


#: The largest finite double.
DBL_MAX = 1.7976931348623157e308


@scalar
def is_inf(x):
    """True for ±inf. (Written |x| > DBL_MAX: LLVM turns ``x == inf`` and the test on the bits
    into ``llvm.is.fpclass``, which stops its vectoriser.)"""
    return abs(x) > DBL_MAX


@scalar
def pow2(k):
    """2^k as a float64 for an integer −1022 ≤ k ≤ 1023 (written into the exponent field)."""
    return bits_to_float((np.int64(k) + 1023) << 52)


# -- exp ----------------------------------------------------------------------------------------

LOG2E = 1.4426950408889634
#: ln 2 = LN2_HI + LN2_LO with LN2_HI of 32 significant bits: k·LN2_HI is exact for |k| < 2^21.
LN2_HI = 0.6931471806019545
LN2_LO = -4.2009150726810846e-11
#: (e^r − 1 − r)/r² on |r| ≤ ln(2)/2: a Chebyshev fit of degree 9 (error 1.3e-17 relative).
EXP_C = (
    0.5000000000000001, 0.16666666666666669, 0.04166666666662413, 0.008333333333330062,
    0.0013888888917213717, 0.00019841269863053618, 2.4801521295954376e-05,
    2.7557268459997064e-06, 2.7620088445409746e-07, 2.510038549551032e-08,
)  # fmt: skip
_E0, _E1, _E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9 = EXP_C
#: exp(x) is inf for x > EXP_HI and 0 for x < EXP_LO; arguments are clamped to [−746, 710].
EXP_HI = 709.782712893384
EXP_LO = -745.1332191019412


@scalar
def exp(x):
    """e^x (≤ 1 ulp), branch-free.

    x = k·ln 2 + r with k = round(x/ln 2), |r| ≤ ln(2)/2; e^r = 1 + r + r²·P(r); the result is
    e^r·2^(k − k//2)·2^(k//2), two exact scalings, so that gradual underflow and overflow to
    inf come out of the last multiplication. NaN stays NaN.
    """
    xc = select(x > -746.0, x, -746.0)  # NaN → −746 here (selected back at the end)
    xc = select(xc < 710.0, xc, 710.0)
    k = floor(xc * LOG2E + 0.5)
    hi = xc - k * LN2_HI  # exact
    lo = k * LN2_LO
    r = hi - lo
    # P(r) = E0 + E1 r + … + E9 r⁹ by Estrin's scheme: four independent pairs, then r², r⁴
    # and r⁸ (a dependency chain of 5 multiply–adds instead of Horner's 10)
    r2 = r * r
    r4 = r2 * r2
    q01 = _E0 + _E1 * r
    q23 = _E2 + _E3 * r
    q45 = _E4 + _E5 * r
    q67 = _E6 + _E7 * r
    q89 = _E8 + _E9 * r
    q = (q01 + r2 * q23) + r4 * ((q45 + r2 * q67) + r4 * q89)
    p = 1.0 + (hi + (r2 * q - lo))  # 1 + r + r²·P(r), with r's rounding left out
    ki = np.int64(k)
    k1 = ki >> 1
    y = (p * pow2(k1)) * pow2(ki - k1)
    return select(x == x, y, x)


# -- sin, cos ---------------------------------------------------------------------------------

TWO_OVER_PI = 0.6366197723675814
#: π/2 = PIO2_1 + PIO2_2 + PIO2_2T, the first two of 33 significant bits each.
PIO2_1 = 1.5707963267341256
PIO2_2 = 6.077100506303966e-11
PIO2_2T = 2.0222662487959506e-21
#: |x| up to which k·PIO2_1 and k·PIO2_2 are exact (k < 2^20): sin, cos ≤ 1 ulp.
TRIG_MAX = 1647099.0
#: (sin(r) − r)/r³ as a polynomial in z = r², |r| ≤ π/4 (error 1.3e-17 relative).
SIN_C = (
    -0.16666666666666666, 0.008333333333330948, -0.00019841269836756774,
    2.7557316101617874e-06, -2.505113165023518e-08, 1.5918115263265974e-10,
)  # fmt: skip
#: (cos(r) − 1 + r²/2)/r⁴ as a polynomial in z = r², |r| ≤ π/4 (error 4.9e-19 absolute).
COS_C = (
    0.041666666666666664, -0.0013888888888887398, 2.480158729876456e-05,
    -2.7557317271145144e-07, 2.087614614655861e-09, -1.1382623647474604e-11,
)  # fmt: skip
_S1, _S2, _S3, _S4, _S5, _S6 = SIN_C
_C1, _C2, _C3, _C4, _C5, _C6 = COS_C


@scalar
def sincos(x):
    """(sin x, cos x) (≤ 1 ulp for |x| ≤ :data:`TRIG_MAX`), branch-free.

    x = k·π/2 + (r + t) with k = round(2x/π) and the reduced argument kept as a double-double
    r + t (π/2 in three parts); the polynomials on |r| ≤ π/4 take the tail t in their first
    order terms; the quadrant k mod 4 swaps and signs them. NaN for |x| ≥ 1e15 (where the
    reduction fails) and for non-finite x.
    """
    fn = floor(x * TWO_OVER_PI + 0.5)
    fn = select(abs(fn) < 1e15, fn, 0.0)  # huge, inf, NaN: a harmless k (NaN below)
    a = x - fn * PIO2_1  # exact for |k| < 2^20
    w = fn * PIO2_2  # exact
    r0 = a - w
    w = fn * PIO2_2T - ((a - r0) - w)
    r = r0 - w
    t = (r0 - r) - w
    z = r * r
    # sin(r + t) ≈ r + r³·S(z) + t·(1 − z/2)
    v = z * r
    ps = _S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))
    s = r - ((z * (0.5 * t - v * ps) - t) - v * _S1)
    # cos(r + t) ≈ 1 − z/2 + z²·C(z) − r·t
    pc = z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6)))))
    hz = 0.5 * z
    wc = 1.0 - hz
    c = wc + (((1.0 - wc) - hz) + (z * pc - r * t))
    n = np.int64(fn) & 3
    swap = (n & 1) == 1
    sv = select(swap, c, s)
    cv = select(swap, s, c)
    sv = select((n & 2) == 2, -sv, sv)
    cv = select(((n + 1) & 2) == 2, -cv, cv)
    ok = abs(x) < 1e15  # False for inf and NaN
    nan = x - x + math.nan
    return select(ok, sv, nan), select(ok, cv, nan)


@scalar
def sin(x):
    """sin x (≤ 1 ulp for |x| ≤ :data:`TRIG_MAX`); see :func:`sincos`."""
    return sincos(x)[0]


@scalar
def cos(x):
    """cos x (≤ 1 ulp for |x| ≤ :data:`TRIG_MAX`); see :func:`sincos`."""
    return sincos(x)[1]


# -- atan2 --------------------------------------------------------------------------------------

#: π/4 = PI4_HI + PI4_LO with PI4_HI of 50 significant bits: m·PI4_HI is exact for |m| ≤ 4.
PI4_HI = 0.7853981633974483
PI4_LO = 3.061616997868383e-17
TAN_PI_8 = 0.41421356237309503
#: (atan(t) − t)/t³ as a polynomial in z = t², |t| ≤ tan(π/8) (error 5.4e-18 relative).
ATAN_C = (
    -0.3333333333333333, 0.19999999999995516, -0.14285714284665682, 0.11111111015187018,
    -0.0909090457530649, 0.07692183125376892, -0.06664510525508936, 0.05858140904866328,
    -0.050854078345894844, 0.03923044778479309, -0.019175404711104935,
)  # fmt: skip
_A0, _A1, _A2, _A3, _A4, _A5, _A6, _A7, _A8, _A9, _A10 = ATAN_C


@scalar
def atan2(y, x):
    """The angle (rad) of the point (x, y), in [−π, π] (≤ 1 ulp), branch-free.

    The first octant's angle is reduced to m·π/4 ± atan(t) with |t| ≤ tan(π/8) (one division:
    t = small/big, or (|y| − |x|)/(|y| + |x|) past π/8); the signs of x and y mirror it into
    the other quadrants as C99 ``atan2`` does, signed zeros and infinities included.
    """
    ax = abs(x)
    ay = abs(y)
    steep = ay > ax
    big = select(steep, ay, ax)
    small = select(steep, ax, ay)
    both_inf = is_inf(x) & is_inf(y)
    mid = (small > TAN_PI_8 * big) | both_inf  # past π/8 from the nearest axis
    dif = ay - ax
    tot = ay + ax
    bd = dif - ay  # the rounding errors of ay − ax and ay + ax (Knuth's TwoSum)
    bt = tot - ay
    exact = mid & (not both_inf)  # (mid with one of them inf means both are)
    dif_lo = select(exact, (ay - (dif - bd)) + (-ax - bd), 0.0)
    tot_lo = select(exact, (ay - (tot - bt)) + (ax - bt), 0.0)
    num = select(both_inf, 0.0, select(mid, dif, small))
    den = select(both_inf, 1.0, select(mid, tot, big))
    den = select(den > 0.0, den, 1.0)  # 0/0 (both zero) → 0
    t = num / den
    t = t + (dif_lo - t * tot_lo) / den  # (num + dif_lo)/(den + tot_lo) to first order
    z = t * t
    p = _A10
    p = p * z + _A9
    p = p * z + _A8
    p = p * z + _A7
    p = p * z + _A6
    p = p * z + _A5
    p = p * z + _A4
    p = p * z + _A3
    p = p * z + _A2
    p = p * z + _A1
    p = p * z + _A0
    a = t + (t * z) * p  # atan(t)
    # first quadrant: m·π/4 + s·a
    m = select(mid, 1.0, select(steep, 2.0, 0.0))
    s = select(mid, 1.0, select(steep, -1.0, 1.0))
    west = signbit(x)
    m = select(west, 4.0 - m, m)
    s = select(west, -s, s)
    theta = m * PI4_HI + (m * PI4_LO + s * a)
    theta = select(signbit(y), -theta, theta)
    return select((x == x) & (y == y), theta, x + y)  # NaN in, NaN out


if DISABLED:

    def sqrt(x):
        """√x (NaN for x < 0), correctly rounded."""
        return float(np.sqrt(np.float64(x)))

else:

    @intrinsic
    def sqrt(typingctx, x):
        """√x, correctly rounded: the hardware instruction (LLVM's ``llvm.sqrt``; NaN for
        x < 0). numba's ``math.sqrt`` calls the C library's ``sqrt`` instead, which LLVM keeps
        as a call (for ``errno``) wherever it cannot prove x ≥ 0: that stops the vectoriser."""

        def codegen(context, builder, signature, args):
            fn = builder.module.declare_intrinsic("llvm.sqrt", [args[0].type])
            return builder.call(fn, args)

        return types.float64(types.float64), codegen


__all__ = [
    "TINY",
    "EXP_HI",
    "EXP_LO",
    "TRIG_MAX",
    "atan2",
    "bits_to_float",
    "cos",
    "exp",
    "float_to_bits",
    "is_inf",
    "pow2",
    "signbit",
    "sin",
    "sincos",
    "sqrt",
]
