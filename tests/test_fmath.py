"""hetswarm.fmath: its own sin, cos, tanh, exp, expm1, log and log1p, accurate and the same bits everywhere.

SPEC §9 (same seed, same numbers, whatever the machine): the C library's and numpy's versions of
these functions differ between processors in the last bit (tests/test_cross_cpu.py runs the
golden probes with glibc's non-FMA build); these are made of IEEE 754's correctly rounded
operations only. The tests pin the three things that claim rests on: numpy, numba floats and
numba lanes give one another's bits; the values are within the stated ulp of the true ones
(measured against the 64-bit-mantissa long double where the platform has one); the bits of a
fixed set of inputs are the recorded ones (a digest that must hold on any machine).
"""

from __future__ import annotations

import hashlib
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from hetswarm import fmath, simd

UNARY = ("sin", "cos", "tanh", "exp", "expm1", "log", "log1p")
# the bound each docstring states, in ulp of the true value
BOUND = {"sin": 2.0, "cos": 2.0, "tanh": 3.0, "exp": 2.0, "expm1": 2.5, "log": 2.0, "log1p": 2.5}
LONG = np.finfo(np.longdouble).nmant >= 63  # x86's 80-bit long double: 11 bits beyond float64


def spread(rng, low: int, high: int, n: int) -> np.ndarray:
    """n floats spread evenly over the binades 2^low … 2^high (made exactly: no pow, whose bits vary)."""
    return np.ldexp(rng.uniform(1.0, 2.0, n), rng.integers(low, high, n))


def samples(name: str, n: int = 200_000) -> np.ndarray:
    """Inputs over each function's working range, with its awkward points."""
    rng = np.random.Generator(np.random.PCG64(20240717))
    if name in ("sin", "cos"):
        x = np.concatenate([rng.uniform(-8.0, 8.0, n), rng.uniform(-2e4, 2e4, n // 4), np.arange(-64, 65) * np.pi / 4])
    elif name == "tanh":
        x = np.concatenate([rng.uniform(-3.0, 3.0, n), rng.uniform(-25.0, 25.0, n // 4), spread(rng, -40, 0, n // 4)])
    elif name in ("exp", "expm1"):
        x = np.concatenate(
            [rng.uniform(-20.0, 20.0, n), rng.uniform(-740.0, 709.0, n // 4), spread(rng, -40, 0, n // 4)]
        )
    elif name == "log":
        x = np.concatenate([spread(rng, -1074, 1024, n), rng.uniform(0.5, 2.0, n // 4)])
    else:  # log1p
        x = np.concatenate([spread(rng, -40, 40, n), rng.uniform(-0.999, 1.0, n // 4)])
    if name in ("tanh", "exp", "expm1", "sin", "cos"):
        x = np.concatenate([x, -x[: n // 8]])
    return x


@njit  # not cached: a cached copy would keep an edited fmath's old code
def _scalar_all(x):
    out = np.empty((8, x.size))
    for i in range(x.size):
        v = x[i]
        out[0, i] = fmath.sin(v)
        out[1, i] = fmath.cos(v)
        out[2, i] = fmath.tanh(v)
        out[3, i] = fmath.exp(v)
        out[4, i] = fmath.expm1(v)
        out[5, i] = fmath.log(v)
        out[6, i] = fmath.log1p(v)
        out[7, i] = fmath.sincos(v)[0]
    return out


@njit
def _lanes(x):
    """Every function of x (rows, 4) as `simd.vec` lanes, in `_scalar_all`'s rows (sincos's sine last)."""
    out = np.empty((8, x.shape[0], simd.WIDTH))
    for i in range(x.shape[0]):
        v = simd.load(x, i)
        simd.store(out[0], i, fmath.sin(v))
        simd.store(out[1], i, fmath.cos(v))
        simd.store(out[2], i, fmath.tanh(v))
        simd.store(out[3], i, fmath.exp(v))
        simd.store(out[4], i, fmath.expm1(v))
        simd.store(out[5], i, fmath.log(v))
        simd.store(out[6], i, fmath.log1p(v))
        simd.store(out[7], i, fmath.sincos(v)[0])
    return out


def bits(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).view(np.int64)


def test_numpy_numba_floats_and_numba_lanes_give_the_same_bits():
    """§9: the one source compiled three ways computes the same operations in the same order."""
    x = np.concatenate([samples(name, 4000) for name in UNARY])
    x = np.concatenate([x, [0.0, -0.0, math.inf, -math.inf, math.nan, 1e-310, -1e-310, 710.0, -746.0]])
    x = x[: x.size // 4 * 4]
    scalar = _scalar_all(x)
    for k, name in enumerate(UNARY):
        assert np.array_equal(bits(scalar[k]), bits(getattr(fmath, name)(x))), name
    assert np.array_equal(bits(scalar[7]), bits(scalar[0]))
    laned = _lanes(np.ascontiguousarray(x.reshape(-1, 4)))
    for k, name in enumerate((*UNARY, "sincos")):
        assert np.array_equal(bits(laned[k].ravel()), bits(scalar[k])), name


@settings(max_examples=300, deadline=None)
@given(st.floats(allow_nan=True, allow_infinity=True, width=64))
def test_any_float_gives_numba_s_bits_in_numpy(x):
    """§9: for any float at all, the numpy path and the numba path agree bit for bit (NaNs as NaNs)."""
    scalar = _scalar_all(np.array([x]))[:, 0]
    for k, name in enumerate(UNARY):
        got = getattr(fmath, name)(x)
        assert (math.isnan(got) and math.isnan(scalar[k])) or bits(got) == bits(scalar[k]), name
        assert isinstance(got, float)


@pytest.mark.skipif(not LONG, reason="no 80-bit long double on this platform to measure against")
@pytest.mark.parametrize("name", UNARY)
def test_within_the_stated_ulp_of_the_true_value(name):
    """Each function is within BOUND ulp of the value the long double gives (11 more bits)."""
    x = samples(name)
    true = getattr(np, name)(x.astype(np.longdouble))
    got = getattr(fmath, name)(x)
    ulp = np.spacing(np.abs(true.astype(np.float64))).astype(np.longdouble)
    error = np.abs((got.astype(np.longdouble) - true) / ulp)
    assert float(error.max()) <= BOUND[name], (name, float(error.max()), x[np.argmax(error)])


def test_special_values_are_the_c_library_s():
    """inf, NaN, zeros and the overflow and underflow edges as C99's Annex F gives them."""
    nan, inf = math.nan, math.inf
    assert math.isnan(fmath.sin(inf)) and math.isnan(fmath.cos(-inf)) and math.isnan(fmath.sin(nan))
    assert fmath.sin(0.0) == 0.0 and fmath.cos(0.0) == 1.0
    assert (
        fmath.tanh(inf) == 1.0 and fmath.tanh(-inf) == -1.0 and fmath.tanh(20.0) == 1.0 and math.isnan(fmath.tanh(nan))
    )
    assert fmath.exp(inf) == inf and fmath.exp(-inf) == 0.0 and fmath.exp(0.0) == 1.0 and math.isnan(fmath.exp(nan))
    assert fmath.exp(709.78) < inf and fmath.exp(709.79) == inf
    assert fmath.exp(-745.13) == 5e-324 and fmath.exp(-745.14) == 0.0
    assert fmath.expm1(-inf) == -1.0 and fmath.expm1(inf) == inf and fmath.expm1(1e-300) == 1e-300
    assert fmath.log(0.0) == -inf and math.isnan(fmath.log(-1.0)) and fmath.log(inf) == inf and fmath.log(1.0) == 0.0
    assert fmath.log(5e-324) == pytest.approx(-744.4400719213812, rel=1e-15)
    assert fmath.log1p(-1.0) == -inf and math.isnan(fmath.log1p(-2.0)) and fmath.log1p(inf) == inf
    assert fmath.log1p(1e-300) == 1e-300
    assert fmath.sincos(1.0) == (fmath.sin(1.0), fmath.cos(1.0))


def test_arrays_keep_their_shape_and_floats_stay_floats():
    x = np.linspace(-3, 3, 12).reshape(3, 4)
    for name in UNARY:
        assert getattr(fmath, name)(x).shape == (3, 4)
        assert isinstance(getattr(fmath, name)(0.5), float)
    s, c = fmath.sincos(x)
    assert s.shape == c.shape == (3, 4)


def test_the_constants_are_pi_and_ln2_split_exactly():
    """π/2 in three parts of which the first two have 33 bits (k·part exact for |k| < 2^20), ln 2 in two."""
    for part in (fmath.PIO2_1, fmath.PIO2_2):
        m, _ = math.frexp(part)
        assert (m * 2.0**33).is_integer()
    assert fmath.PIO2_1 + fmath.PIO2_2 + fmath.PIO2_3 == math.pi / 2
    assert (math.frexp(fmath.LN2_HI)[0] * 2.0**42).is_integer()
    assert fmath.LN2_HI + fmath.LN2_LO == math.log(2.0)


def test_the_recorded_digest_of_every_function_holds_on_this_machine():
    """§9: the bits of 7 × 20 000 fixed inputs, recorded once: a machine whose arithmetic or compiler
    differed (a fused multiply-add, a flushed subnormal, a fast-math flag) would fail here first."""
    digest = hashlib.sha256()
    for name in UNARY:
        x = samples(name, 20_000)
        digest.update(np.ascontiguousarray(getattr(fmath, name)(x)).tobytes())
        digest.update(np.ascontiguousarray(_scalar_all(x)[UNARY.index(name)]).tobytes())
    assert digest.hexdigest()[:16] == RECORDED


RECORDED = "04073acfcef9dff3"
