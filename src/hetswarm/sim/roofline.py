"""The roofline of `hetswarm bench`: flops and bytes per robot-control-period counted from the code,
the machine's peak measured, and the fraction of it the kernel reaches (docs/performance.md, "Roofline").

Flops are the kernel's +, −, ×, ÷ and √ (a floor counted as one), per robot and control period, for
the reservoir kind on the all-pairs path, as the code does them (`hetswarm.sim.kernel`, the lanes
doing the same operations four at a time):

- sensing (`kernel._sense_rows`): 5 per candidate (dx, dy, dx² + dy²), 8 per neighbour in range
  (φ's two sums, the rotation into the robot's frame), 48 per robot (4 quadrants' distance and
  wrapped heading difference, φ, the light cell, the light input);
- the network (`reservoir._layers`): 2·9·H + 2·H² + 2·2·H multiplies and adds, and two tanh;
- the wheels (`kernel._wheels`): 11;
- per substep, the arc (`kernel._arcs`): 19 and one sincos; the collision pass (`kernel._collide`):
  (N − 1) / 2 (one subtraction per pair, a robot's share of them; the rare overlaps aside);
- the §6 metrics: 4.

sincos and tanh are `hetswarm.fmath`'s: their operations are counted from its source by reading
the functions' syntax trees (`fmath_ops`), so the count follows the code. Bytes are the loads and
stores of 8-byte floats the same blocks make; every array of an episode fits in the L1 and L2
caches, so it is the arithmetic, not memory, that bounds the kernel.

The peak is measured: independent chains of packed multiplies and adds (what the kernel's
IEEE-ordered code can issue at best: no fused multiply-add) and of fused multiply-adds (the
processor's nominal peak), on every numba thread.
"""

from __future__ import annotations

import ast
import inspect
import time

import numba
import numpy as np
from numba import njit, prange

from hetswarm import fmath, simd

CHAINS = 12  # independent accumulators: enough to cover the add and multiply latencies


def _ops(function) -> int:
    """+, −, ×, ÷ and floor in a function's own source (not counting the functions it calls)."""
    tree = ast.parse(inspect.getsource(function).lstrip())
    arith = (ast.Add, ast.Sub, ast.Mult, ast.Div)
    count = sum(isinstance(n, ast.BinOp) and isinstance(n.op, arith) for n in ast.walk(tree))
    return count + sum(isinstance(n, ast.Call) and getattr(n.func, "id", "") == "_floor" for n in ast.walk(tree))


def fmath_ops() -> dict[str, int]:
    """Operations of one sincos and one tanh, counted from hetswarm.fmath's source."""
    reduced = _ops(fmath._expm1_reduced)
    return {"sincos": _ops(fmath._sincos), "tanh": _ops(fmath._tanh) + _ops(fmath._expm1) + reduced}


def flops_per_rcp(n_robots: int, hidden: int, substeps: int, in_range: float) -> dict[str, float]:
    """Flops per robot-control-period of each block and their total (see the module docstring)."""
    f = fmath_ops()
    parts = {
        "sensing": 5.0 * n_robots + 8.0 * in_range + 48.0,
        "network": 2.0 * 9 * hidden + 2.0 * hidden * hidden + 4.0 * hidden + 2 * f["tanh"],
        "wheels": 11.0,
        "arcs": substeps * (19.0 + f["sincos"]),
        "collisions": substeps * (n_robots - 1) / 2.0,
        "metrics": 4.0,
    }
    parts["total"] = sum(parts.values())
    return parts


def bytes_per_rcp(n_robots: int, hidden: int, substeps: int, in_range: float) -> float:
    """Bytes loaded and stored per robot-control-period (8 per float), from the same blocks."""
    floats = (
        2.0 * n_robots
        + 2.0 * in_range
        + 4 * 3
        + 12  # candidates' x, y; neighbours' cos, sin; quadrants; writes
        + 9 * hidden
        + hidden * hidden
        + 2 * hidden
        + 9
        + 2  # the weights, the inputs, the outputs
        + 4  # the wheels: outputs in, u and ω out
        + substeps * (9 + (n_robots - 1))  # the arc's state in and out; x of every later robot
        + 4  # the metrics
    )
    return 8.0 * floats


def neighbours_in_range(positions: np.ndarray, sensing_range: float) -> float:
    """Mean number of other robots within the range, over the frames (…, N, 2) of a trace."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, *np.shape(positions)[-2:])
    d = np.sqrt(((positions[:, :, None, :] - positions[:, None, :, :]) ** 2).sum(-1))
    n = positions.shape[1]
    return float(((d < sensing_range).sum(axis=(1, 2)) - n).mean() / n)


@njit(cache=True, inline="always")
def _step(v, a, b, fused):
    return simd.fused(v, a, b) if fused else v * a + b  # `fused` is loop-invariant: LLVM unswitches it


@njit(cache=True)
def _chains(n, seed, fused):
    """CHAINS independent packed chains v ← v·a + b, n steps each, fused or multiply-then-add."""
    a = simd.splat(0.999999)
    b = simd.splat(1e-7)
    acc = np.empty((CHAINS, simd.WIDTH))
    for c in range(CHAINS):
        for ln in range(simd.WIDTH):
            acc[c, ln] = seed + c + ln
    v0, v1, v2, v3 = simd.load(acc, 0), simd.load(acc, 1), simd.load(acc, 2), simd.load(acc, 3)
    v4, v5, v6, v7 = simd.load(acc, 4), simd.load(acc, 5), simd.load(acc, 6), simd.load(acc, 7)
    v8, v9, v10, v11 = simd.load(acc, 8), simd.load(acc, 9), simd.load(acc, 10), simd.load(acc, 11)
    for _ in range(n):
        v0, v1, v2, v3 = _step(v0, a, b, fused), _step(v1, a, b, fused), _step(v2, a, b, fused), _step(v3, a, b, fused)
        v4, v5, v6, v7 = _step(v4, a, b, fused), _step(v5, a, b, fused), _step(v6, a, b, fused), _step(v7, a, b, fused)
        v8, v9 = _step(v8, a, b, fused), _step(v9, a, b, fused)
        v10, v11 = _step(v10, a, b, fused), _step(v11, a, b, fused)
    total = v0 + v1 + v2 + v3 + v4 + v5 + v6 + v7 + v8 + v9 + v10 + v11
    return simd.lane_of(total, 0) + simd.lane_of(total, 3)


@njit(cache=True, parallel=True)
def _on_threads(fused, threads, n):
    out = np.empty(threads)
    for t in prange(threads):
        out[t] = _chains(n, float(t), fused)
    return out


def peak_gflops(seconds: float = 0.3) -> dict[str, float]:
    """Measured GFLOP/s on every numba thread: packed multiply-then-add chains, and fused ones."""
    threads = numba.get_num_threads()
    out = {}
    for name, fused in (("mul_add", False), ("fma", True)):
        _on_threads(fused, threads, 1000)  # compile or load
        n = 1_000_000
        while True:
            start = time.perf_counter()
            _on_threads(fused, threads, n)
            spent = time.perf_counter() - start
            if spent >= seconds:
                break
            n = int(n * max(2.0, 1.2 * seconds / max(spent, 1e-6)))
        out[name] = threads * n * CHAINS * simd.WIDTH * 2 / spent / 1e9
    return out
