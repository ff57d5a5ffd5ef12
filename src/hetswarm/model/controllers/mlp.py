"""`mlp`: the paper's 9 → H → H → 2 shape with every weight evolved (H·9 + H·H + 2·H genes per group).

Nothing is drawn and kept fixed: W_1, W_2 and W_out all come from the genome, so users can test
the paper's reason for reservoirs (a smaller search space, §5). 180 genes per group for H = 9.
A group's block is W_1 (H × 9), W_2 (H × H), W_out (2 × H), each row-major, in that order.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hetswarm.model.controllers.base import N_INPUTS, N_OUTPUTS, ControllerKind
from hetswarm.model.controllers.reservoir import layers, two_layers, work


def genes(hidden: int) -> int:
    return hidden * N_INPUTS + hidden * hidden + N_OUTPUTS * hidden


def fixed(k: int, hidden: int) -> dict[str, tuple[int, ...]]:
    return {}


def draw(rng: np.random.Generator, k: int, hidden: int) -> dict[str, np.ndarray]:
    return {}  # everything evolves; no randomness is used


def split(weights: np.ndarray, hidden: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """weights (M, genes), one row per network → W_1 (M, H, 9), W_2 (M, H, H), W_out (M, 2, H)."""
    m = weights.shape[0]
    a, b = hidden * N_INPUTS, hidden * N_INPUTS + hidden * hidden
    return (
        weights[:, :a].reshape(m, hidden, N_INPUTS),
        weights[:, a:b].reshape(m, hidden, hidden),
        weights[:, b:].reshape(m, N_OUTPUTS, hidden),
    )


def forward(
    fixed_arrays: dict, weights: np.ndarray, hidden: int, inputs: np.ndarray, network: np.ndarray
) -> np.ndarray:
    return two_layers(*split(weights, hidden), inputs, network)


def kernel_arrays(fixed_arrays: dict, weights: np.ndarray, hidden: int) -> tuple:
    """(W_1ᵀ (E·K, 9, H), W_2ᵀ (E·K, H, H), W_out (E·K, 2, H)): episode e's group k is row e·K + k."""
    e, k, genes_ = weights.shape
    w1, w2, w_out = split(weights.reshape(e * k, genes_), hidden)
    return (
        np.ascontiguousarray(w1.transpose(0, 2, 1)),
        np.ascontiguousarray(w2.transpose(0, 2, 1)),
        np.ascontiguousarray(w_out),
        weights.shape[1],
    )


@njit(cache=True)
def act(arrays, e, inputs, network, out, work):
    w1t, w2t, w_out, n_groups = arrays
    hid1, hid2 = work
    layers(w1t, w2t, w_out, e, n_groups, True, inputs, network, out, hid1, hid2)


KIND = ControllerKind(
    name="mlp",
    summary="the same 9 → H → H → 2 network with every weight evolved (H·9 + H·H + 2·H genes per group)",
    genes=genes,
    fixed=fixed,
    draw=draw,
    forward=forward,
    kernel_arrays=kernel_arrays,
    act=act,
    work=work,
)
