"""`released`: the network of the authors' released code (the `network` aspect, docs/fidelity.md).

utils/Controllers.py (NumpyNetwork.forward, branch GECCO_2024) computes one hidden layer
h = softplus(W_h · s) with W_h (H × 9) a reservoir from U[−1, 1] fed by the inputs (its first
layer's result is overwritten by the second's, so only one layer acts), then o = logistic(W_out · h)
and w = 2 o₁ − 1. So v = o₀ ∈ (0, 1): u = 0.025 + 0.1 v is never negative and the robots never
reverse; w ∈ (−1, 1) as in the paper. Only W_out (2 × H) evolves: 18 genes per group, the first H
weights giving v, as for `reservoir`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hetswarm import fmath
from hetswarm.model.controllers.base import N_INPUTS, N_OUTPUTS, ControllerKind
from hetswarm.simd import WIDTH, any_of, load, select, splat, store


def genes(hidden: int) -> int:
    return N_OUTPUTS * hidden


def fixed(k: int, hidden: int) -> dict[str, tuple[int, ...]]:
    return {"w_h": (k, hidden, N_INPUTS)}


def draw(rng: np.random.Generator, k: int, hidden: int) -> dict[str, np.ndarray]:
    """K reservoirs W_h with every weight from U[−1, 1], drawn once per run."""
    return {"w_h": rng.uniform(-1.0, 1.0, size=(k, hidden, N_INPUTS))}


def softplus(z):
    """log(1 + e^z), written as the released code writes it (np.log(1 + np.exp(…))); for the
    pre-activations of the reservoir (|z| ≤ 9.1) it is within 1e-12 of log1p(e^z)."""
    return fmath.log(1.0 + fmath.exp(z))


def logistic(z):
    return 1.0 / (1.0 + fmath.exp(-z))


def forward(
    fixed_arrays: dict, weights: np.ndarray, hidden: int, inputs: np.ndarray, network: np.ndarray
) -> np.ndarray:
    """(N, 2) outputs (v, w) = (o₀, 2 o₁ − 1), o = logistic(W_out · softplus(W_h · s)), per robot's network."""
    w_out = weights.reshape(len(weights), N_OUTPUTS, hidden)
    h = softplus(np.einsum("nij,nj->ni", fixed_arrays["w_h"][network], inputs))
    o = logistic(np.einsum("nij,nj->ni", w_out[network], h))
    return np.stack([o[:, 0], 2.0 * o[:, 1] - 1.0], axis=1)


def kernel_arrays(fixed_arrays: dict, weights: np.ndarray, hidden: int) -> tuple:
    """(W_hᵀ (K, 9, H), W_out (E·K, 2, H)): W_out of episode e and group k is row e·K + k."""
    w_ht = np.ascontiguousarray(fixed_arrays["w_h"].transpose(0, 2, 1))
    w_out = np.ascontiguousarray(weights.reshape(weights.shape[0] * weights.shape[1], N_OUTPUTS, hidden))
    return w_ht, w_out


BLOCK = 16  # robots whose hidden units `act` computes together (see act)


@njit(cache=True)
def act(arrays, e, inputs, network, out, work):
    """Every robot's softplus layer and logistic outputs, into out (N, 2), in the reference's order.

    Robots go in blocks of BLOCK: first every pre-activation of the block, then one flat loop of
    softplus over them, then the outputs. The 9 · BLOCK softplus of that loop are independent, so
    the processor overlaps their exp and log (about 40 % faster than one robot at a time); each
    number is the one the robot-by-robot loop gives.
    """
    w_ht, w_out = arrays
    hid = work[0]
    n_groups = w_ht.shape[0]
    n_in = w_ht.shape[1]
    n_hidden = w_ht.shape[2]
    n = inputs.shape[0]
    for start in range(0, n, BLOCK):
        stop = min(start + BLOCK, n)
        for i in range(start, stop):
            r = i - start
            k = network[i]
            for a in range(n_hidden):
                hid[r, a] = 0.0
            for b in range(n_in):
                s = inputs[i, b]
                for a in range(n_hidden):
                    hid[r, a] += w_ht[k, b, a] * s
        for r in range(stop - start):
            for a in range(n_hidden):
                hid[r, a] = fmath.log(1.0 + fmath.exp(hid[r, a]))  # softplus, as the released code writes it
        for i in range(start, stop):
            r = i - start
            jo = e * n_groups + network[i]
            v = 0.0
            w = 0.0
            for a in range(n_hidden):
                v += w_out[jo, 0, a] * hid[r, a]
                w += w_out[jo, 1, a] * hid[r, a]
            out[i, 0] = 1.0 / (1.0 + fmath.exp(-v))
            out[i, 1] = 2.0 * (1.0 / (1.0 + fmath.exp(-w))) - 1.0


@njit(cache=True)
def work(hidden):
    return (np.empty((BLOCK, hidden)),)


@njit(cache=True, error_model="numpy")
def act_lanes(arrays, eps, active, inputs, network, out, scratch):
    """`act` for a block of WIDTH episodes side by side (docs/performance.md, "Lanes").

    Robot i of every lane at once, as `reservoir.act_lanes` does it: each hidden unit a vector of the
    lanes' sums, adding its terms b = 0 … 8 from 0.0 as `act` does, then softplus and the logistic
    outputs on the lanes (`hetswarm.fmath`: `act`'s bits in each lane). W_h is the group's; W_out each
    lane's own episode's. Where the lanes' robot i express different networks (§8.4), each network
    present is computed for all lanes and every lane keeps its own. scratch: (4 + 2·H, WIDTH), rows
    0-1 the outputs, 2 the network, 4 … 3 + H the hidden units.
    """
    w_ht, w_out = arrays
    k_groups = w_ht.shape[0]
    n_in = w_ht.shape[1]
    n_hidden = w_ht.shape[2]
    n = inputs.shape[1]
    zero = splat(0.0)
    hid = scratch[4 : 4 + n_hidden]
    inputs_t = np.empty((n_in, WIDTH))
    w_lanes = np.empty((k_groups, 2 * n_hidden, WIDTH))  # each lane's W_out, lanes side by side
    for k in range(k_groups):
        for a in range(n_hidden):
            for ln in range(WIDTH):
                jo = eps[ln] * k_groups + k
                w_lanes[k, a, ln] = w_out[jo, 0, a]
                w_lanes[k, n_hidden + a, ln] = w_out[jo, 1, a]
    for i in range(n):
        for b in range(n_in):
            for ln in range(WIDTH):
                inputs_t[b, ln] = inputs[ln, i, b]
        for ln in range(WIDTH):
            scratch[2, ln] = float(network[ln, i]) if active[ln] else -1.0
        net = load(scratch, 2)
        v_all = zero
        w_all = zero
        for k in range(k_groups):
            mine = net == float(k)
            if not any_of(mine):
                continue
            for a in range(n_hidden):
                acc = zero
                for b in range(n_in):
                    acc = acc + splat(w_ht[k, b, a]) * load(inputs_t, b)
                store(hid, a, fmath.log(1.0 + fmath.exp(acc)))  # softplus, as `act` computes it
            w_lane = w_lanes[k]
            v = zero
            w = zero
            for a in range(n_hidden):
                s = load(hid, a)
                v = v + load(w_lane, a) * s
                w = w + load(w_lane, n_hidden + a) * s
            v_all = select(mine, v, v_all)
            w_all = select(mine, w, w_all)
        store(scratch, 0, 1.0 / (1.0 + fmath.exp(-v_all)))
        store(scratch, 1, 2.0 * (1.0 / (1.0 + fmath.exp(-w_all))) - 1.0)
        for ln in range(WIDTH):
            out[ln, i, 0] = scratch[0, ln]
            out[ln, i, 1] = scratch[1, ln]


KIND = ControllerKind(
    name="released",
    summary="the authors' released network: softplus reservoir layer, logistic outputs, forward only (2·H genes per group)",
    genes=genes,
    fixed=fixed,
    draw=draw,
    forward=forward,
    kernel_arrays=kernel_arrays,
    act=act,
    work=work,
    act_lanes=act_lanes,
)
