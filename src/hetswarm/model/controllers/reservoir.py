"""`reservoir`: the paper's network (SPEC §5), the default controller kind.

y = tanh(W_out · ReLU(W_2 · ReLU(W_1 · s))). W_1 (H × 9) and W_2 (H × H) are a reservoir drawn
once per run from U[−1, 1] and shared by every robot of the group; only W_out (2 × H) evolves:
18 genes per group, the first H weights giving v.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hetswarm import fmath
from hetswarm.model.controllers.base import HIDDEN, N_INPUTS, N_OUTPUTS, ControllerKind, specialise
from hetswarm.simd import WIDTH, add, any_of, eq, gt, load, mul, select, splat, store


def genes(hidden: int) -> int:
    return N_OUTPUTS * hidden


def fixed(k: int, hidden: int) -> dict[str, tuple[int, ...]]:
    return {"w1": (k, hidden, N_INPUTS), "w2": (k, hidden, hidden)}


def draw(rng: np.random.Generator, k: int, hidden: int) -> dict[str, np.ndarray]:
    """K reservoirs with every weight from U[−1, 1], drawn once per run (§5)."""
    w1 = rng.uniform(-1.0, 1.0, size=(k, hidden, N_INPUTS))
    w2 = rng.uniform(-1.0, 1.0, size=(k, hidden, hidden))
    return {"w1": w1, "w2": w2}


def two_layers(w1, w2, w_out, inputs, network) -> np.ndarray:
    """(N, 2) y = tanh(W_out · ReLU(W_2 · ReLU(W_1 · s))) with the weights of each robot's network.

    w1 (K, H, 9), w2 (K, H, H), w_out (K, 2, H); `network` (N,) picks each robot's row of them.
    """
    h1 = np.maximum(0.0, np.einsum("nij,nj->ni", w1[network], inputs))
    h2 = np.maximum(0.0, np.einsum("nij,nj->ni", w2[network], h1))
    return fmath.tanh(np.einsum("nij,nj->ni", w_out[network], h2))


def forward(
    fixed_arrays: dict, weights: np.ndarray, hidden: int, inputs: np.ndarray, network: np.ndarray
) -> np.ndarray:
    w_out = weights.reshape(len(weights), N_OUTPUTS, hidden)  # x[2H·k : 2H·(k+1)] row-major (§5)
    return two_layers(fixed_arrays["w1"], fixed_arrays["w2"], w_out, inputs, network)


def kernel_arrays(fixed_arrays: dict, weights: np.ndarray, hidden: int) -> tuple:
    """(W_1ᵀ (K, 9, H), W_2ᵀ (K, H, H), W_out (E·K, 2, H)): transposed so `act` runs over contiguous
    units; W_out of episode e and group k is row e·K + k."""
    w1t = np.ascontiguousarray(fixed_arrays["w1"].transpose(0, 2, 1))
    w2t = np.ascontiguousarray(fixed_arrays["w2"].transpose(0, 2, 1))
    w_out = np.ascontiguousarray(weights.reshape(weights.shape[0] * weights.shape[1], N_OUTPUTS, hidden))
    return w1t, w2t, w_out


_PAPER_SIZE = True  # each compiled copy of `_layers` reads its own (see below)


def _layers(w1t, w2t, w_out, e, n_groups, per_episode, inputs, network, out, hid1, hid2):
    """Every robot's two ReLU layers and tanh outputs, into out (N, 2) (see `layers`)."""
    n_in = N_INPUTS if _PAPER_SIZE else w1t.shape[1]
    n_hidden = HIDDEN if _PAPER_SIZE else w1t.shape[2]
    for i in range(inputs.shape[0]):
        k = network[i]
        jo = e * n_groups + k
        j = jo if per_episode else k
        for a in range(n_hidden):
            hid1[a] = 0.0
            hid2[a] = 0.0
        for b in range(n_in):
            s = inputs[i, b]
            for a in range(n_hidden):
                hid1[a] += w1t[j, b, a] * s
        for b in range(n_hidden):
            s = hid1[b] if hid1[b] > 0.0 else 0.0  # ReLU
            for a in range(n_hidden):
                hid2[a] += w2t[j, b, a] * s
        v = 0.0
        w = 0.0
        for a in range(n_hidden):
            s = hid2[a] if hid2[a] > 0.0 else 0.0
            v += w_out[jo, 0, a] * s
            w += w_out[jo, 1, a] * s
        out[i, 0] = v
        out[i, 1] = w
    for i in range(inputs.shape[0]):  # the tanh apart: independent calls the processor overlaps
        out[i, 0] = fmath.tanh(out[i, 0])
        out[i, 1] = fmath.tanh(out[i, 1])


# the same source twice: with the paper's 9 inputs and 9 hidden units as constants the compiler
# unrolls the loops (≈ 15 % faster); any other size as read
_layers_paper = njit(cache=True)(specialise(_layers, "_layers_paper", _PAPER_SIZE=True))
_layers_sized = njit(cache=True)(specialise(_layers, "_layers_sized", _PAPER_SIZE=False))


@njit(cache=True)
def layers(w1t, w2t, w_out, e, n_groups, per_episode, inputs, network, out, hid1, hid2):
    """Every robot's two ReLU layers and tanh outputs, into out (N, 2).

    Robot i of group k reads W_1ᵀ, W_2ᵀ row k (row e·K + k if `per_episode`) and W_out row e·K + k.
    Looping over inputs outside and hidden units inside keeps every unit's sum in the
    reference's order (bit for bit) while the inner loop runs over contiguous units (SIMD).
    """
    if w1t.shape[1] == N_INPUTS and w1t.shape[2] == HIDDEN:
        _layers_paper(w1t, w2t, w_out, e, n_groups, per_episode, inputs, network, out, hid1, hid2)
    else:
        _layers_sized(w1t, w2t, w_out, e, n_groups, per_episode, inputs, network, out, hid1, hid2)


@njit(cache=True)
def act(arrays, e, inputs, network, out, work):
    w1t, w2t, w_out = arrays
    hid1, hid2 = work
    layers(w1t, w2t, w_out, e, w1t.shape[0], False, inputs, network, out, hid1, hid2)


@njit(cache=True)
def work(hidden):
    return np.empty(hidden), np.empty(hidden)


@njit(cache=True, inline="always")
def _relu_layer(wt, src, dst):
    """dst[a] = ReLU(Σ_b wt[b, a] · src[b]) in lanes, wt (B, A), src (B, WIDTH), dst (A, WIDTH).

    Each unit's sum adds its terms b = 0 … B − 1 in order from 0.0 in a register of its own (the
    scalar `_layers`' bits in every lane). Three units go through the inputs together, so that
    three independent sums fill the adder's pipeline instead of one waiting on itself."""
    n_src = wt.shape[0]
    n_dst = wt.shape[1]
    zero = splat(0.0)
    a = 0
    while a + 3 <= n_dst:
        acc0 = acc1 = acc2 = zero
        for b in range(n_src):
            v = load(src, b)
            acc0 = add(acc0, mul(splat(wt[b, a]), v))
            acc1 = add(acc1, mul(splat(wt[b, a + 1]), v))
            acc2 = add(acc2, mul(splat(wt[b, a + 2]), v))
        store(dst, a, select(gt(acc0, zero), acc0, zero))
        store(dst, a + 1, select(gt(acc1, zero), acc1, zero))
        store(dst, a + 2, select(gt(acc2, zero), acc2, zero))
        a += 3
    while a < n_dst:
        acc = zero
        for b in range(n_src):
            acc = add(acc, mul(splat(wt[b, a]), load(src, b)))
        store(dst, a, select(gt(acc, zero), acc, zero))
        a += 1


@njit(cache=True, error_model="numpy")
def act_lanes(arrays, eps, active, inputs, network, out, scratch):
    """`act` for a block of WIDTH episodes side by side (docs/performance.md, "Lanes").

    Robot i of every lane at once: each hidden unit is a vector of the lanes' sums, each adding
    its terms in `_layers`' order (inputs b = 0 … 8, from 0.0), ReLU a select, so each lane's
    numbers are `act`'s bit for bit. W_1 and W_2 are the group's (shared by the episodes);
    W_out is each lane's own episode's. Where the lanes' robot i express different networks (the
    adaptive controller, §8.4), each network present is computed for all lanes and every lane
    keeps its own. tanh runs on the lanes (`hetswarm.fmath`: the scalar `act`'s bits in each).
    scratch: (4 + 2·H, WIDTH), rows 0-1 the outputs, 2 the network, then the units after ReLU
    of both layers.
    """
    w1t, w2t, w_out = arrays
    k_groups = w1t.shape[0]
    n_in = w1t.shape[1]
    n_hidden = w1t.shape[2]
    n = inputs.shape[1]
    zero = splat(0.0)
    hid1 = scratch[4 : 4 + n_hidden]
    hid2 = scratch[4 + n_hidden : 4 + 2 * n_hidden]
    inputs_t = np.empty((n_in, WIDTH))
    w_lanes = np.empty((k_groups, 2 * n_hidden, WIDTH))  # each lane's W_out, lanes side by side
    pre = np.empty((2 * n, WIDTH))  # each robot's two outputs before tanh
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
            mine = eq(net, splat(float(k)))
            if not any_of(mine):
                continue
            _relu_layer(w1t[k], inputs_t, hid1)
            _relu_layer(w2t[k], hid1, hid2)
            w_lane = w_lanes[k]
            v = zero
            w = zero
            for a in range(n_hidden):
                s = load(hid2, a)
                v = add(v, mul(load(w_lane, a), s))
                w = add(w, mul(load(w_lane, n_hidden + a), s))
            v_all = select(mine, v, v_all)
            w_all = select(mine, w, w_all)
        store(pre, 2 * i, v_all)
        store(pre, 2 * i + 1, w_all)
    for i in range(n):  # the lanes' tanh, `_layers`' bits in each: independent chains, one robot after another
        store(scratch, 0, fmath.tanh(load(pre, 2 * i)))
        store(scratch, 1, fmath.tanh(load(pre, 2 * i + 1)))
        for ln in range(WIDTH):
            out[ln, i, 0] = scratch[0, ln]
            out[ln, i, 1] = scratch[1, ln]


KIND = ControllerKind(
    name="reservoir",
    summary="the paper's network: fixed random reservoirs, evolved output weights (2·H genes per group)",
    genes=genes,
    fixed=fixed,
    draw=draw,
    forward=forward,
    kernel_arrays=kernel_arrays,
    act=act,
    work=work,
    act_lanes=act_lanes,
)
