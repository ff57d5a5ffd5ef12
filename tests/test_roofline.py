"""The roofline `hetswarm bench` reports (hetswarm.sim.roofline; docs/performance.md, "Roofline")."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hetswarm import fmath
from hetswarm.sim import roofline
from hetswarm.sim.bench import _roofline, _setup


def _example(x):
    return x * 2.0 + 1.0 - _floor(x) / 3.0  # noqa: F821 (never called: its source is counted)


def test_operations_are_counted_from_the_source():
    """+, −, ×, ÷ and floor of a function's own syntax tree; fmath's sincos and tanh have dozens."""
    assert roofline._ops(_example) == 5
    ops = roofline.fmath_ops()
    assert ops["sincos"] == roofline._ops(fmath._sincos) > 30
    assert ops["tanh"] > roofline._ops(fmath._tanh)


def test_the_flop_count_grows_as_the_code_does():
    """5 per candidate and (N − 1)/2 per collision pass per robot; 8 per neighbour in range; H² per layer."""
    base = roofline.flops_per_rcp(20, 9, 2, 12.0)
    assert base["total"] == pytest.approx(sum(v for k, v in base.items() if k != "total"))
    more = roofline.flops_per_rcp(21, 9, 2, 12.0)
    assert more["sensing"] - base["sensing"] == 5.0 and more["collisions"] - base["collisions"] == 1.0
    assert roofline.flops_per_rcp(20, 9, 2, 13.0)["sensing"] - base["sensing"] == 8.0
    assert roofline.flops_per_rcp(20, 10, 2, 12.0)["network"] - base["network"] == 2 * 19 + 18 + 4
    assert roofline.bytes_per_rcp(20, 9, 2, 12.0) > 8 * 9 * 9  # at least the hidden layer's weights


def test_neighbours_in_range_counts_others_strictly_closer():
    """§4: strictly closer than the range; a robot is not its own neighbour; frames of any batch shape."""
    frames = np.array([[[0.0, 0.0], [1.0, 0.0], [5.0, 0.0]], [[0.0, 0.0], [2.0, 0.0], [2.5, 0.0]]])
    assert roofline.neighbours_in_range(frames, 2.0) == pytest.approx((2 / 3 + 2 / 3) / 2)
    assert roofline.neighbours_in_range(frames[None], 2.0) == roofline.neighbours_in_range(frames, 2.0)


def test_the_peaks_are_measured_and_the_report_is_consistent():
    peak = roofline.peak_gflops(seconds=0.02)
    assert all(math.isfinite(v) and v > 0.1 for v in peak.values())
    task, res, genomes, seeds = _setup(1, 20, 6.0)
    positions = np.zeros((1, 3, 20, 2))
    positions[..., 0] = np.arange(20) * 3.0  # 3 m apart: nobody in range
    row = {"robots": 20, "kernel_rate": 2e6}
    got = _roofline(task, res, row, positions)
    assert got["neighbours_in_range"] == 0.0
    assert got["achieved_gflops"] == pytest.approx(got["flops_per_rcp"]["total"] * 2e6 / 1e9)
    assert got["fraction_of_fma_peak"] == pytest.approx(got["achieved_gflops"] / got["peak_gflops"]["fma"])
