"""sin, cos, tanh, exp, expm1, log and log1p of hetswarm's own: the same bits on every machine (SPEC §9).

The C library's and numpy's versions of these functions differ from machine to machine in the
last bit. glibc has an FMA build and an SSE2 build of sin, cos, tanh, exp and log, and picks one
by the processor: a CPU without FMA (or a virtual machine that hides it) gets other bits, and the
golden tests catch that (tests/test_cross_cpu.py runs them under `GLIBC_TUNABLES` without FMA).
numpy's float64 exp, log, sin and cos have AVX-512 loops of their own. macOS and Windows bring
other libraries again. One last bit of the light field, of a heading or of a network output is
enough to change a whole evolution.

These are written once, in operations that IEEE 754 rounds correctly on every processor: +, −,
×, ÷, floor, comparisons, selections, and the exact scaling by a power of two made from its bits.
No fused multiply-add can appear: numba sets no fast-math flag, so LLVM keeps every product
rounded before it is added, and numpy has no fused operation. The same source runs three ways:

- on numpy arrays (or floats), as the public functions here: the NumPy reference of the model,
  the light fields, pycma's updates (`hetswarm.evolve.optimisers.fixed_order`);
- on floats in numba code: calling `fmath.sin(x)` inside an `njit` function compiles the same
  operations into it (numba's `overload`);
- on `hetswarm.simd.vec` lanes: the laned kernel's sin, cos and tanh, four lanes per instruction,
  each lane with the bits of the scalar code.

Each function is an argument reduction and a Taylor polynomial whose truncation error is below a
tenth of an ulp on the reduced range; the constants are computed here from π and ln 2 in exact
rational arithmetic (`fractions`), and every coefficient 1/n! is the float nearest to it.
Measured against the 64-bit-mantissa long double (tests/test_fmath.py): within 2 ulp of the true
value for sin and cos (|x| ≤ 2^20·π/2, beyond which the reduction loses accuracy but keeps its
bits), exp, expm1, log and log1p, and within 3 ulp for tanh. sin and cos of 0 and tanh of a
negative zero give +0.
"""

from __future__ import annotations

import math
from decimal import Decimal
from fractions import Fraction

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic, overload

from hetswarm import simd

# ---- constants, from π and ln 2 in exact rationals ----------------------------------------------
_PI = Fraction(Decimal("3.14159265358979323846264338327950288419716939937510582097494459230781640628620899"))
_LN2 = Fraction(Decimal("0.69314718055994530941723212145817656807550013436025525412068000949339362196969472"))


def _head(value: Fraction, bits: int) -> Fraction:
    """`value` cut to its leading `bits` significant bits (so that k·head is exact for |k| < 2^(53 − bits))."""
    exponent = math.frexp(float(value))[1]  # value = m·2^exponent, m in [0.5, 1)
    scale = Fraction(2) ** (bits - exponent)
    return Fraction(math.floor(value * scale)) / scale


_P1 = _head(_PI / 2, 33)
_P2 = _head(_PI / 2 - _P1, 33)
PIO2_1, PIO2_2, PIO2_3 = float(_P1), float(_P2), float(_PI / 2 - _P1 - _P2)  # π/2 in three parts
TWO_OVER_PI = float(2 / _PI)
_L1 = _head(_LN2, 42)
LN2_HI, LN2_LO = float(_L1), float(_LN2 - _L1)  # ln 2 in two parts
INV_LN2 = float(1 / _LN2)
SQRT_HALF = math.sqrt(0.5)  # correctly rounded
_ROUND = 6755399441055744.0  # 1.5·2^52: (x + _ROUND) − _ROUND is x rounded to an integer, |x| < 2^51


def _inverse_factorial(n: int) -> float:
    return float(Fraction(1, math.factorial(n)))


# sin r = r + r·z·(S3 + z·(S5 + …)), z = r², |r| ≤ π/4: the first term left out, r^19/19!, is 1e-19
S3, S5, S7, S9, S11, S13, S15, S17 = ((-1.0 if (n // 2) % 2 else 1.0) * _inverse_factorial(n) for n in range(3, 18, 2))
# cos r = 1 + z·(C2 + z·(C4 + …)): the first term left out, r^18/18!, is 2e-18
C2, C4, C6, C8, C10, C12, C14, C16 = ((-1.0 if (n // 2) % 2 else 1.0) * _inverse_factorial(n) for n in range(2, 17, 2))
# expm1 r = r·(1 + r·(E2 + r·(E3 + …))), |r| ≤ ln 2 / 2: the first term left out, r^14/14!, is 4e-18·r
E2, E3, E4, E5, E6, E7, E8, E9, E10, E11, E12, E13 = (_inverse_factorial(n) for n in range(2, 14))
# log(1 + f) = 2s + 2s·z·(L3 + z·(L5 + …)), s = f / (2 + f), |s| ≤ 0.172: left out, s^23/23 · 2, 1e-19
L3, L5, L7, L9, L11, L13, L15, L17, L19, L21 = (float(Fraction(1, n)) for n in range(3, 22, 2))


# ---- the three ways: numpy here, numba floats and simd vectors through overloads ------------------
def _where(m, a, b):
    return np.where(m, a, b)


def _floor(x):
    return np.floor(x)


def _pow2(k):
    """2^k for integral k in [−1022, 1023], exactly, from its bits."""
    return ((np.asarray(k).astype(np.int64) + 1023) << 52).view(np.float64)


def _frexp(x):
    """(m, e) with x = m·2^e, m in [0.5, 1) for finite x > 0 (exact): e as a float."""
    m, e = np.frexp(x)
    return m, e.astype(np.float64)


def _is_float(t) -> bool:
    return isinstance(t, (types.Float, types.Integer))


@overload(_where, jit_options={"cache": True})
def _where_numba(m, a, b):
    if isinstance(m, types.Boolean):
        return lambda m, a, b: a if m else b
    if isinstance(m, simd.Mask):
        return lambda m, a, b: simd.select(m, simd.as_vec(a), simd.as_vec(b))
    return None


@overload(_floor, jit_options={"cache": True})
def _floor_numba(x):
    if _is_float(x):
        return lambda x: np.floor(x)
    if isinstance(x, simd.Vec):
        return lambda x: simd.floor(x)
    return None


@intrinsic
def _pow2_float(typingctx, k):
    def codegen(context, builder, sig, args):
        i64 = ir.IntType(64)
        biased = builder.add(builder.fptosi(args[0], i64), ir.Constant(i64, 1023))
        return builder.bitcast(builder.shl(biased, ir.Constant(i64, 52)), ir.DoubleType())

    return types.float64(types.float64), codegen


@overload(_pow2, jit_options={"cache": True})
def _pow2_numba(k):
    if _is_float(k):
        return lambda k: _pow2_float(float(k))
    if isinstance(k, simd.Vec):
        return lambda k: simd.pow2(k)
    return None


@overload(_frexp, jit_options={"cache": True})
def _frexp_numba(x):
    if _is_float(x):

        def frexp(x):
            m, e = math.frexp(x)
            return m, float(e)

        return frexp
    if isinstance(x, simd.Vec):

        def frexp_lanes(x):  # math.frexp's (m, e) from the bits; a subnormal lane scaled by 2^54 first (exact)
            tiny = x < 2.2250738585072014e-308
            scaled = simd.select(tiny, x * 18014398509481984.0, x)
            e = simd.exponent_field(scaled) - simd.select(tiny, simd.splat(1076.0), simd.splat(1022.0))
            return simd.with_half_exponent(scaled), e

        return frexp_lanes
    return None


def _numba_types(*args) -> bool:
    return all(_is_float(t) or isinstance(t, simd.Vec) for t in args)


def _internal(generic):
    """Register a generic helper of one argument for numba: its calls in the functions below compile."""
    jitted = njit(cache=True)(generic)
    overload(generic, jit_options={"cache": True})(lambda x: (lambda x: jitted(x)) if _numba_types(x) else None)
    return generic


# ---- the functions, once ------------------------------------------------------------------------
def _sincos(x):
    k = (x * TWO_OVER_PI + _ROUND) - _ROUND  # the nearest multiple of π/2
    r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3  # k·PIO2_1 and k·PIO2_2 exact for |k| < 2^20
    z = r * r
    s = r + r * z * (S3 + z * (S5 + z * (S7 + z * (S9 + z * (S11 + z * (S13 + z * (S15 + z * S17)))))))
    c = 1.0 + z * (C2 + z * (C4 + z * (C6 + z * (C8 + z * (C10 + z * (C12 + z * (C14 + z * C16)))))))
    q = k - 4.0 * _floor(k * 0.25)  # the quadrant, 0 to 3
    half = _floor(q * 0.5)
    odd = q - 2.0 * half > 0.5
    q1 = q + 1.0
    sin_sign = 1.0 - 2.0 * half  # − in quadrants 2 and 3
    cos_sign = 1.0 - 2.0 * _floor((q1 - 4.0 * _floor(q1 * 0.25)) * 0.5)  # − in quadrants 1 and 2
    return sin_sign * _where(odd, c, s), cos_sign * _where(odd, s, c)


def _sin(x):
    return _sincos(x)[0]


def _cos(x):
    return _sincos(x)[1]


@_internal
def _expm1_reduced(x):
    """(k, expm1 r) with x = k·ln 2 + r, |r| ≤ ln 2 / 2, for finite x of at most ±746."""
    k = (x * INV_LN2 + _ROUND) - _ROUND
    r = (x - k * LN2_HI) - k * LN2_LO  # k·LN2_HI exact for |k| < 2^11
    tail = E9 + r * (E10 + r * (E11 + r * (E12 + r * E13)))
    return k, r * (1.0 + r * (E2 + r * (E3 + r * (E4 + r * (E5 + r * (E6 + r * (E7 + r * (E8 + r * tail))))))))


def _exp(x):
    # e^710 overflows, e^−746 is below half the least subnormal; a NaN is kept out of 2^k and given back
    k, em = _expm1_reduced(_where(x > 710.0, 710.0, _where(x < -746.0, -746.0, _where(x == x, x, 0.0))))
    half = _floor(k * 0.5)  # two exact factors, so that 2^1024 and 2^−1075 need not be formed
    y = ((1.0 + em) * _pow2(half)) * _pow2(k - half)
    return _where(x == x, y, x)


def _expm1(x):
    k, em = _expm1_reduced(_where(x > 710.0, 710.0, _where(x < -40.0, -40.0, _where(x == x, x, 0.0))))  # −1 below −40
    half = _floor(k * 0.5)
    a = _pow2(half)
    b = _pow2(k - half)
    y = (em * a) * b + (a * b - 1.0)  # e^x − 1 = 2^k·expm1(r) + (2^k − 1), exact but for the last sum
    return _where(x == x, y, x)


def _tanh(x):
    a = abs(x)
    e = _expm1(2.0 * _where(a > 20.0, 20.0, a))  # tanh 20 rounds to 1
    t = e / (e + 2.0)  # (e^2a − 1) / (e^2a + 1)
    return _where(x < 0.0, -t, t)


@_internal
def _log1p_small(f):
    """log(1 + f) for f in [√½ − 1, √2 − 1]: 2·atanh s, s = f / (2 + f)."""
    s = f / (2.0 + f)
    z = s * s
    tail = L13 + z * (L15 + z * (L17 + z * (L19 + z * L21)))
    return 2.0 * s + 2.0 * s * (z * (L3 + z * (L5 + z * (L7 + z * (L9 + z * (L11 + z * tail))))))


def _log(x):
    positive = x > 0.0
    m, e = _frexp(_where(positive, x, 1.0))
    low = m < SQRT_HALF
    m = _where(low, m + m, m)  # m in [√½, √2): log m is small
    e = _where(low, e - 1.0, e)
    y = e * LN2_HI + (e * LN2_LO + _log1p_small(m - 1.0))  # m − 1 exact
    y = _where(x == math.inf, x, y)
    return _where(positive, y, _where(x == 0.0, -math.inf, math.nan))


def _log1p(x):
    near = (x > SQRT_HALF - 1.0) & (x < 2.0 * SQRT_HALF - 1.0)  # 1 + x would round: the series on x itself
    u = 1.0 + x
    d = u - 1.0  # exact
    finite = (d != 0.0) & (x != math.inf)
    y = _log(u) * (x / _where(finite, d, 1.0))  # log u · x / (u − 1): Goldberg's correction of the rounded 1 + x
    return _where(near, _log1p_small(_where(near, x, 0.0)), _where(finite, y, x))


# ---- public: numpy arrays and floats in Python; floats and lanes in numba ----------------------------
def _public(generic, doc: str, pair: bool = False):
    jitted = njit(cache=True)(generic)

    def function(x):
        with np.errstate(all="ignore"):
            y = generic(np.asarray(x, dtype=np.float64))
        if pair:
            return tuple(float(v) if np.ndim(v) == 0 else v for v in y)
        return float(y) if np.ndim(y) == 0 else y

    def numba_version(x):
        if _is_float(x):
            return lambda x: jitted(float(x))
        if isinstance(x, simd.Vec):
            return lambda x: jitted(x)
        return None

    function.__name__ = function.__qualname__ = generic.__name__.lstrip("_")
    function.__doc__ = doc
    overload(function, jit_options={"cache": True})(numba_version)
    overload(generic, jit_options={"cache": True})(numba_version)  # for the functions here that call it
    return function


sincos = _public(_sincos, "(sin x, cos x), from one reduction of x.", pair=True)
sin = _public(_sin, "sin x: within 2 ulp for |x| ≤ 2^20·π/2 (1.6e6).")
cos = _public(_cos, "cos x: within 2 ulp for |x| ≤ 2^20·π/2 (1.6e6).")
exp = _public(_exp, "e^x: within 2 ulp; inf above 709.78, 0 below −745.13, as the C library's.")
expm1 = _public(_expm1, "e^x − 1, accurate near 0: within 2 ulp.")
tanh = _public(_tanh, "tanh x: within 3 ulp; ±1 for |x| ≥ 20.")
log = _public(_log, "The natural logarithm: within 2 ulp; −inf at 0, NaN below.")
log1p = _public(_log1p, "log(1 + x), accurate near 0: within 2 ulp.")
