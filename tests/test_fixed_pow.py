"""pycma's `**` and `math.log` through hetswarm.fmath (hetswarm.evolve.optimisers.fixed_pow).

SPEC §9: the C library's pow and log differ between builds in the last bit, and pycma takes
`(c1 / c1a)**0.5` in its covariance update: the cross-CPU probe's CMA-ES parted at generation 98
under glibc's SSE2 build before this (tests/test_cross_cpu.py now holds it). These tests pin what
`power` promises (Python's results where they are exact, numpy's for arrays where numpy's are
correctly rounded, near the true value elsewhere) and that the rewritten pycma still optimises.
"""

from __future__ import annotations

import math

import cma
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hetswarm.evolve.optimisers import fixed_order, fixed_pow
from hetswarm.evolve.optimisers.fixed_pow import evaluate, power


def test_exact_powers_are_python_s():
    assert power(2, 10) == 1024 and isinstance(power(2, 10), int)
    assert power(3, -2) == pytest.approx(1 / 9, rel=1e-15)
    assert power(7.0, 0) == 1.0 and power(1.0, math.nan) == 1.0 and power(5.5, 1) == 5.5
    assert power(3.0, 2) == 9.0 and power(0.0, 3.0) == 0.0 and power(math.inf, 0.5) == math.inf
    assert power(2.0, 0.5) == math.sqrt(2.0) and power(2.0, -3) == 0.125
    assert isinstance(power(np.float64(2.0), 0.5), np.float64) and isinstance(power(2.0, 0.5), float)
    assert isinstance(power(-8.0, 1 / 3), complex)  # as Python gives
    with pytest.raises(ZeroDivisionError):
        power(0.0, -1.0)
    assert power(True, 2) == 1 and power(1j, 2) == -1


def test_arrays_take_numpy_s_correctly_rounded_powers_and_ours_elsewhere():
    x = np.linspace(0.1, 10.0, 50)
    assert np.array_equal(power(x, 2), x * x) and np.array_equal(power(x, 0.5), np.sqrt(x))
    assert np.array_equal(power(x, -1), 1.0 / x)
    got = power(x, 1.7)
    assert got.shape == x.shape
    np.testing.assert_allclose(got, x**1.7, rtol=4e-16 * 10)
    assert np.array_equal(power(np.arange(5), 2), np.arange(5) ** 2)
    np.testing.assert_allclose(power(2.0, np.array([0.3, 1.5])), 2.0 ** np.array([0.3, 1.5]), rtol=1e-15)


@settings(max_examples=300, deadline=None)
@given(st.floats(1e-300, 1e300), st.floats(-30.0, 30.0))
def test_a_float_power_is_near_the_c_library_s(x, y):
    try:
        true = x**y
    except OverflowError:
        with pytest.raises(OverflowError):
            power(x, y)
        return
    if true != 0.0 and abs(true) > 1e-300:  # exp(y·log x): the error grows with |y·log x|
        assert power(x, y) == pytest.approx(true, rel=(abs(y * math.log(x)) + 4.0) * 2.0**-52)


def test_option_strings_evaluate_as_pycma_writes_them():
    scope = {"N": 36, "mueff": 5.5, "cs": 0.3, "math": math}
    assert evaluate("1 + 2 * max(0, ((mueff-1)/(N+1))**0.5 - 1) + cs", scope) == pytest.approx(1.3)
    assert evaluate("4 + 3 * math.log(N)  # popsize", scope) == pytest.approx(4 + 3 * math.log(36))
    assert evaluate(compile("1 + 1", "<x>", "eval")) == 2


def test_pycma_is_rewritten_once_and_still_finds_the_optimum():
    """The rewrite covers the modules on hetswarm's path; CMA-ES under it solves a sphere as before."""
    done = fixed_pow.install()
    assert done["cma.evolution_strategy"] > 0 and done["cma.sampler"] > 0 and done["cma.sigma_adaptation"] > 0
    assert fixed_pow.install() == done  # idempotent
    assert cma.evolution_strategy.__dict__[fixed_pow.NAME] is power
    rng = np.random.Generator(np.random.PCG64(3))
    opts = {"seed": np.nan, "randn": lambda *s: rng.standard_normal(s), "verbose": -9, "verb_log": 0, "popsize": 12}
    with fixed_order.fixed_order():
        es = cma.CMAEvolutionStrategy(np.full(8, 2.0), 0.5, opts)
        for _ in range(200):
            x = es.ask()
            es.tell(x, [float(np.sum(np.asarray(v) ** 2)) for v in x])
    assert es.result.fbest < 1e-8
