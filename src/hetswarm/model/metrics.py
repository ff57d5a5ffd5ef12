"""Fitness and order of a swarm (SPEC §6)."""

from __future__ import annotations

import numpy as np

from hetswarm import fmath

G_MAX = 255.0


def order_per_robot(headings: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """φ_n = |e^{jh_n} + Σ_{p∈P_n} e^{jh_p}| / (|P_n| + 1), 0 when P_n is empty (§6).

    `seen` (N, N) bool: p is within range of n.
    """
    sin, cos = fmath.sincos(headings)
    n_seen = seen.sum(axis=1)
    sum_cos = cos + seen @ cos
    sum_sin = sin + seen @ sin
    phi = np.sqrt(sum_cos * sum_cos + sum_sin * sum_sin) / (n_seen + 1)
    return np.where(n_seen > 0, phi, 0.0)


def group_means(values: np.ndarray, network: np.ndarray, n_groups: int) -> np.ndarray:
    """(K,) mean of `values` (N,) over the robots of each group; NaN for an empty group."""
    sums = np.bincount(network, weights=values, minlength=n_groups)
    counts = np.bincount(network, minlength=n_groups)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
