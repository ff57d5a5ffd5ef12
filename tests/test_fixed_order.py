"""The optimisers' fixed-order linear algebra (hetswarm.evolve.optimisers.fixed_order, SPEC §9).

What it must be: numpy's answer to rounding (dot, eigh, exp, log), numpy's shapes and edge cases,
and one sequence of operations — so that pycma, told to use it, asks the same genomes on any CPU
(tests/test_cross_cpu.py runs that part under other BLAS kernels).
"""

from __future__ import annotations

import math
import threading

import cma
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hetswarm.config import load_config
from hetswarm.evolve.optimisers import cma_es, fixed_order

finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@pytest.mark.parametrize(
    "left, right",
    [((5,), (5,)), ((3, 5), (5,)), ((5,), (5, 4)), ((3, 5), (5, 4)), ((1, 1), (1, 1)), ((0,), (0,)), ((4, 0), (0, 2))],
)
def test_dot_has_numpys_shapes_and_values(left, right):
    rng = np.random.default_rng(1)
    a, b = rng.standard_normal(left), rng.standard_normal(right)
    got, want = fixed_order.dot(a, b), np.dot(a, b)
    assert np.shape(got) == np.shape(want)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)


def test_dot_sums_each_element_in_index_order():
    """§9: the sum of products runs k = 0, 1, … from 0.0 — here (1e16 + 1) − 1e16 + 1 = 1, not 2."""
    a = np.array([1e16, 1.0, -1e16, 1.0])
    assert fixed_order.dot(a, np.ones(4)) == ((((0.0 + 1e16) + 1.0) - 1e16) + 1.0)


def test_dot_of_scalars_and_integers_and_refusals():
    assert np.array_equal(fixed_order.dot(2.0, np.arange(3.0)), [0.0, 2.0, 4.0])
    assert fixed_order.dot(np.arange(3), np.arange(3)) == 5
    with pytest.raises(ValueError, match="not aligned"):
        fixed_order.dot(np.ones(3), np.ones(4))
    with pytest.raises(TypeError, match="at most 2"):
        fixed_order.dot(np.ones((2, 2, 2)), np.ones(2))
    with pytest.raises(TypeError, match="out="):
        fixed_order.dot(np.ones(2), np.ones(2), out=np.empty(()))


@settings(max_examples=40, deadline=None)
@given(arrays(np.float64, st.tuples(st.integers(1, 12), st.integers(1, 12)), elements=finite))
def test_eigh_decomposes_every_symmetric_matrix(x):
    """A V = V Λ, VᵀV = I, Λ ascending and equal to LAPACK's to rounding, for any symmetric matrix."""
    a = x @ x.T - np.trace(x @ x.T) / (2 * len(x)) * np.eye(len(x))  # indefinite as well as definite
    w, v = fixed_order.eigh(a)
    scale = max(1.0, float(np.max(np.abs(a))))
    assert np.all(np.diff(w) >= 0)
    np.testing.assert_allclose(a @ v, v * w, atol=1e-12 * scale * len(a))
    np.testing.assert_allclose(v.T @ v, np.eye(len(a)), atol=1e-12 * len(a))
    np.testing.assert_allclose(w, np.linalg.eigh(a)[0], atol=1e-11 * scale * len(a))


def test_eigh_keeps_the_small_eigenvalues_of_an_ill_conditioned_covariance():
    """Condition 1e12 (pycma's covariance matrices reach it): the small eigenvalue to 1e-4 relative."""
    rng = np.random.default_rng(3)
    q, _ = np.linalg.qr(rng.standard_normal((36, 36)))
    d = np.logspace(0, 12, 36)
    c = (q * d) @ q.T
    w, _ = fixed_order.eigh((c + c.T) / 2)
    np.testing.assert_allclose(w, d, rtol=1e-4)


def test_eigh_reads_the_lower_triangle_and_refuses_what_is_not_a_finite_square():
    a = np.array([[2.0, 99.0], [1.0, 2.0]])  # the upper 99 is ignored, as np.linalg.eigh ignores it
    np.testing.assert_allclose(fixed_order.eigh(a)[0], [1.0, 3.0])
    with pytest.raises(ValueError, match="square"):
        fixed_order.eigh(np.ones((2, 3)))
    with pytest.raises(np.linalg.LinAlgError):
        fixed_order.eigh(np.array([[1.0, np.nan], [np.nan, 1.0]]))


def test_exp_and_log_follow_numpy_at_the_edges():
    assert fixed_order.exp(1000.0) == math.inf and fixed_order.exp(0.0) == 1.0
    assert fixed_order.log(0.0) == -math.inf and math.isnan(fixed_order.log(-1.0))
    x = np.linspace(-5, 5, 11)
    np.testing.assert_allclose(fixed_order.exp(x), np.exp(x), rtol=1e-15)
    np.testing.assert_allclose(fixed_order.log(np.exp(x)), x, atol=1e-15)
    assert isinstance(fixed_order.exp(1.0), np.float64) and fixed_order.exp(x).shape == x.shape


def test_fixed_order_swaps_pycmas_numpy_only_inside_the_block_and_nests():
    import cma.sampler

    assert cma.sampler.np is np
    with fixed_order.fixed_order():
        assert cma.sampler.np is fixed_order.numpy_namespace()
        assert cma.sampler.np.dot is fixed_order.dot and cma.sampler.np.zeros is np.zeros
        with fixed_order.fixed_order():
            assert cma.sampler.np is fixed_order.numpy_namespace()
        assert cma.sampler.np is fixed_order.numpy_namespace()
    assert cma.sampler.np is np


def test_fixed_order_restores_numpy_after_an_exception():
    import cma.evolution_strategy

    with pytest.raises(RuntimeError), fixed_order.fixed_order():
        raise RuntimeError("boom")
    assert cma.evolution_strategy.np is np


def test_a_linalg_routine_without_a_fixed_order_version_is_refused_not_sent_to_lapack():
    with pytest.raises(AttributeError, match="no fixed-order version"):
        _ = fixed_order.numpy_namespace().linalg.svd


def test_concurrent_runs_ask_the_same_genomes_as_one_run_alone():
    """§9 under Dask: runs evolve in threads at once; each asks what it asks alone."""
    config = load_config("paper")

    def drive(run: int) -> bytes:
        optimiser = cma_es.create(config, run)
        out = []
        for _ in range(40):
            x = optimiser.ask()
            out.append(x.tobytes())
            optimiser.tell(-np.sum(x**2, axis=1))
        return b"".join(out)

    alone = [drive(run) for run in range(3)]
    together: dict[int, bytes] = {}
    threads = [threading.Thread(target=lambda r=r: together.__setitem__(r, drive(r))) for r in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert [together[r] for r in range(3)] == alone


def test_pycma_is_told_the_fixed_order_eigendecomposition():
    """§7, §9: the cma kind passes fixed_order.eigh as CMA_eigenmethod and draws from a Generator."""
    options = cma_es.cma_options(load_config("smoke"), 0)
    assert options["CMA_eigenmethod"] is fixed_order.eigh
    es = cma_es.new_strategy(load_config("smoke"), 0)
    assert es.sm.eigenmethod is fixed_order.eigh
    assert isinstance(es, cma.CMAEvolutionStrategy)
