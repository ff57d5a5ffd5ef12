"""Linear algebra with one order of operations on every CPU, for the optimisers' own arithmetic (SPEC §9).

NumPy hands `dot`, `matmul` and `linalg` to BLAS and LAPACK, whose kernels are chosen at run time by
processor (OpenBLAS's Haswell, Zen, Sandybridge, … kernels; MKL; Accelerate) and by thread count, and
which sum in blocks of their own: the same CMA-ES update gives other bits on another machine, and the
bits decide what is evolved. Its transcendental ufuncs (`np.exp`, `np.log`) have SIMD versions chosen
by processor too. What is here computes each result by one fixed sequence of IEEE operations:

- `dot` / `matmul`: every output element sums its products in index order, k = 0, 1, …, starting at
  0.0, with separate multiplies and adds (numba without fastmath never fuses them into FMA);
- `eigh`: the cyclic Jacobi method (Golub & Van Loan, *Matrix Computations*, §8.5), rotations in row
  order, sweeps until one sweep rotates nothing; only +, −, ×, ÷ and √, each correctly rounded;
- `exp` / `log`: `hetswarm.fmath`'s, made of the same correctly rounded operations (the C library's
  differ between processors too: glibc has an FMA build and an SSE2 one), as the kernel's sin/cos/tanh.

`numpy_namespace()` is a stand-in for the `numpy` module that forwards everything to numpy except
these; `fixed_order()` puts it in place of `np` in the optimiser libraries' modules for the duration
of a call (pycma's sampler, its update and step-size adaptation; pyribs' pycma wrapper), so pycma
itself runs unchanged. docs/reliability.md, "The same numbers on every machine", says what this
covers and what it does not; tests/test_cross_cpu.py runs the evolution under other BLAS kernels.
"""

from __future__ import annotations

import importlib
import math
import threading
import types
from contextlib import contextmanager

import numpy as np
from numba import njit

from hetswarm import fmath
from hetswarm.evolve.optimisers import fixed_pow

MAX_SWEEPS = 100  # Jacobi converges quadratically: a 36 × 36 covariance matrix takes 6–10 sweeps


@njit(cache=True)
def _matmul(a, b):
    """(n, m) @ (m, p), each element summed over k in order; the inner loop over j vectorises without
    changing any element's sum."""
    n, m = a.shape
    p = b.shape[1]
    out = np.zeros((n, p))
    for i in range(n):
        for k in range(m):
            aik = a[i, k]
            for j in range(p):
                out[i, j] += aik * b[k, j]
    return out


def dot(a, b, out=None):
    """`np.dot` for arrays of at most two dimensions, in a fixed order of operations (see the module)."""
    if out is not None:
        raise TypeError("fixed_order.dot takes no out=")
    a, b = np.asarray(a), np.asarray(b)
    if a.ndim > 2 or b.ndim > 2:
        raise TypeError(f"fixed_order.dot takes arrays of at most 2 dimensions, got {a.ndim} and {b.ndim}")
    if a.ndim == 0 or b.ndim == 0:
        return a * b  # one multiply per element: already the same everywhere
    if np.issubdtype(a.dtype, np.integer) and np.issubdtype(b.dtype, np.integer):
        return np.dot(a, b)  # integer sums are exact in any order
    if np.iscomplexobj(a) or np.iscomplexobj(b):
        raise TypeError("fixed_order.dot takes real arrays")
    if a.shape[-1] != b.shape[0]:
        raise ValueError(f"shapes {a.shape} and {b.shape} not aligned for dot")
    rows, cols = math.prod(a.shape[:-1]), math.prod(b.shape[1:])  # 1 for a vector
    left = np.ascontiguousarray(a, dtype=np.float64).reshape(rows, a.shape[-1])
    right = np.ascontiguousarray(b, dtype=np.float64).reshape(b.shape[0], cols)
    result = _matmul(left, right)
    shape = a.shape[:-1] + b.shape[1:]
    return result.reshape(shape) if shape else result[0, 0]


def matmul(a, b):
    """`a @ b` for arrays of one or two dimensions (`np.matmul` refuses scalars, as here)."""
    if np.ndim(a) == 0 or np.ndim(b) == 0:
        raise ValueError("matmul: an input operand has 0 dimensions")
    return dot(a, b)


def inner(a, b):
    """`np.inner` for arrays of one or two dimensions: sums over the last axis of both."""
    b = np.asarray(b)
    return dot(a, b.T if b.ndim == 2 else b)


@njit(cache=True)
def _jacobi(a):
    """Eigenvalues (unsorted) and eigenvectors (columns) of the symmetric matrix `a` (overwritten).

    A rotation in the (p, q) plane zeroes a[p, q] (Golub & Van Loan, Algorithm 8.5.1); it is skipped
    when a[p, q] is negligible beside the diagonal, |a_pq| ≤ ε·sqrt(|a_pp·a_qq|), the criterion that
    keeps the small eigenvalues of an ill-conditioned covariance matrix accurate (Demmel & Veselić
    1992). The matrix stays exactly symmetric: each update writes a[k, p] and a[p, k] from one value.
    """
    n = a.shape[0]
    v = np.eye(n)
    eps = 2.220446049250313e-16
    for _sweep in range(MAX_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = a[p, q]
                app, aqq = a[p, p], a[q, q]
                if apq == 0.0 or abs(apq) <= eps * math.sqrt(abs(app * aqq)):
                    continue
                rotated = True
                theta = (aqq - app) / (2.0 * apq)
                if abs(theta) > 1e150:  # θ² would overflow; t ≈ 1/(2θ) to the last bit there
                    t = 1.0 / (2.0 * theta)
                else:
                    t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                    if theta < 0.0:
                        t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    if k != p and k != q:
                        akp, akq = a[k, p], a[k, q]
                        a[k, p] = c * akp - s * akq
                        a[p, k] = a[k, p]
                        a[k, q] = s * akp + c * akq
                        a[q, k] = a[k, q]
                a[p, p] = app - t * apq
                a[q, q] = aqq + t * apq
                a[p, q] = 0.0
                a[q, p] = 0.0
                for k in range(n):
                    vkp, vkq = v[k, p], v[k, q]
                    v[k, p] = c * vkp - s * vkq
                    v[k, q] = s * vkp + c * vkq
        if not rotated:
            break
    w = np.empty(n)
    for i in range(n):
        w[i] = a[i, i]
    return w, v


def eigh(matrix):
    """`np.linalg.eigh` of a real symmetric matrix: eigenvalues ascending, eigenvectors as columns.

    Reads the lower triangle, as np.linalg.eigh does by default. pycma takes it as CMA_eigenmethod.
    """
    a = np.array(matrix, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] != a.shape[1]:
        raise ValueError(f"eigh needs a square matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise np.linalg.LinAlgError("eigh: the matrix has non-finite entries")
    lower = np.tril(a)
    w, v = _jacobi(lower + np.tril(a, -1).T)
    order = np.argsort(w, kind="stable")
    return w[order], np.ascontiguousarray(v[:, order])


def norm(x, ord=None, axis=None, keepdims=False):
    """`np.linalg.norm` of a vector (or the Frobenius norm of a matrix): √ of the in-order sum of squares."""
    if ord is not None or axis is not None or keepdims:
        raise TypeError("fixed_order.norm computes the 2-norm of the whole array only")
    flat = np.asarray(x, dtype=np.float64).ravel()
    return math.sqrt(float(dot(flat, flat)))


def _elementwise(fn, x):
    """fn (hetswarm.fmath's) on x: an array as an array, a scalar as numpy's float64 (as the ufunc gives)."""
    out = fn(x)
    return out if np.ndim(out) else np.float64(out)


def exp(x):
    """`np.exp` as `hetswarm.fmath.exp`: the same bits on every machine (overflow gives inf, as numpy)."""
    return _elementwise(fmath.exp, x)


def log(x):
    """`np.log` as `hetswarm.fmath.log` (log 0 = −inf, log of a negative number NaN, as numpy)."""
    return _elementwise(fmath.log, x)


class _Linalg(types.SimpleNamespace):
    """`np.linalg` with eigh and norm of fixed order; any other routine is refused, never sent to LAPACK."""

    LinAlgError = np.linalg.LinAlgError

    def __getattr__(self, name):
        raise AttributeError(f"fixed_order: np.linalg.{name} has no fixed-order version here")


class _Numpy(types.ModuleType):
    """numpy, except for the routines whose bits depend on the processor (see the module docstring)."""

    def __init__(self):
        super().__init__("numpy")
        self.__dict__.update(
            dot=dot, matmul=matmul, inner=inner, exp=exp, log=log, linalg=_Linalg(eigh=eigh, norm=norm)
        )

    def __getattr__(self, name):
        return getattr(np, name)


_NUMPY = _Numpy()

# module → its name for numpy, in the libraries hetswarm's optimiser kinds call; a module that is not
# installed (pyribs is an extra) is skipped
MODULES = {
    "cma.evolution_strategy": "np",
    "cma.sampler": "np",
    "cma.sigma_adaptation": "np",
    "ribs.emitters.opt._pycma_es": "np",
}

_lock = threading.RLock()  # runs evolve concurrently under Dask: one swap at a time, nested calls allowed
_depth = 0
_saved: list[tuple[types.ModuleType, object]] = []  # what the outermost block put aside


def numpy_namespace() -> types.ModuleType:
    """The stand-in for numpy (for tests and for libraries other than those in MODULES)."""
    return _NUMPY


def _installed() -> list[types.ModuleType]:
    found = []
    for name in MODULES:
        try:
            found.append(importlib.import_module(name))
        except ImportError:
            continue
    return found


@contextmanager
def fixed_order():
    """Within this block, pycma (and pyribs' pycma wrapper) compute with `numpy_namespace()`.

    Holds a process-wide lock: the optimisers' calls are short (≈ 1 ms a generation), and a module
    global must not change under another thread's call.
    """
    global _depth
    fixed_pow.install()  # once per process: pycma's ** and math.log through hetswarm.fmath
    with _lock:
        if _depth == 0:
            _saved[:] = [(module, getattr(module, MODULES[module.__name__])) for module in _installed()]
            for module, _ in _saved:
                setattr(module, MODULES[module.__name__], _NUMPY)
        _depth += 1
        try:
            yield
        finally:
            _depth -= 1
            if _depth == 0:
                for module, original in _saved:
                    setattr(module, MODULES[module.__name__], original)
                _saved.clear()
