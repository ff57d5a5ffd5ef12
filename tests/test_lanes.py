"""The laned kernel gives the scalar kernel's bits (SPEC §3–§6, §9; docs/performance.md, "Lanes").

Blocks of 4 episodes run side by side in SIMD lanes (`hetswarm.sim.lanes`); `kernel.LANED = False`
selects the scalar kernel (`kernel._episode`, one episode at a time). Every path must give the
same bytes either way: batch sizes that leave idle lanes in the last block, K = 1, 2, 3, the
adaptive controller, every controller kind (the reservoir's own laned step, the others per lane,
a plugin from outside), every model aspect, traces, chunking and the step API.
"""

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

import hetswarm as hs
import hetswarm.sim.batch as batch
import hetswarm.sim.kernel as kernel
from conftest import random_genomes
from hetswarm import fmath
from hetswarm.model import controllers
from hetswarm.model.controllers.base import ControllerKind
from hetswarm.model.fidelity import ASPECTS
from hetswarm.seeds import generator, seed_sequence
from hetswarm.sim import lanes
from hetswarm.sim.batch import simulate_states
from hetswarm.sim.step import SwarmBatch
from test_kernel import crowded_states

FIELDS = ("fitness", "group_fitness", "order", "group_order", "light", "group_light")


def _both(run):
    """run() with lanes and with the scalar kernel."""
    saved = kernel.LANED
    try:
        kernel.LANED = True
        laned = run()
        kernel.LANED = False
        scalar = run()
    finally:
        kernel.LANED = saved
    return laned, scalar


def _same(laned, scalar):
    for name in FIELDS:
        assert getattr(laned, name).tobytes() == getattr(scalar, name).tobytes(), name
    if scalar.trace is not None:
        for name, array in scalar.trace.items():
            assert np.asarray(laned.trace[name]).tobytes() == np.asarray(array).tobytes(), name


@pytest.mark.parametrize("episodes", [1, 3, 5, 9])
@pytest.mark.parametrize("counts", [(20,), (10, 10), (4, 0, 16)])
def test_laned_batches_give_the_scalar_kernels_bits(episodes, counts):
    """Idle lanes in the last block (E = 1, 3, 5, 9) and K = 1, 2, 3, from crowded spawns that collide."""
    task = hs.Task(n_robots=20, counts=counts, duration=4.0)
    res = hs.draw_networks(task.controller, generator(1, len(counts)), len(counts))
    genomes = random_genomes(res, episodes)
    pos0, head0 = crowded_states(episodes, 20, 4)
    _same(*_both(lambda: simulate_states(task, res, genomes, pos0, head0)))


@pytest.mark.parametrize("n_robots", [1, 3, 7])
def test_an_odd_swarm_gives_the_scalar_kernels_bits(n_robots):
    """Swarms of odd size (a single robot too) in lanes: the same bits as the scalar kernel, fixed
    and adaptive (§5, §8.4)."""
    counts = (n_robots,) if n_robots == 1 else (n_robots // 2, n_robots - n_robots // 2)
    task = hs.Task(n_robots=n_robots, counts=counts, duration=3.0)
    res = hs.draw_networks(task.controller, generator(5, len(counts)), len(counts))
    genomes = random_genomes(res, 5)
    seeds = [seed_sequence(8, e) for e in range(5)]
    reg = hs.regulator_preset("paper").with_period(0.5)
    for regulator in (None, reg) if len(counts) == 2 else (None,):
        _same(*_both(lambda r=regulator: hs.run_batch(task, res, genomes, seeds, regulator=r)))


@pytest.mark.parametrize("model", ["paper", "released", *(f"paper+{a}" for a in ASPECTS)])
def test_every_model_aspect_gives_the_same_bits_in_lanes(model):
    """§11 (docs/fidelity.md): the released code's network, wheels, empty quadrant, light lookup,
    regulator and spawn, each alone and all together, with the adaptive controller, traced."""
    task = hs.Task(n_robots=20, duration=3.0).with_model(model)
    res = hs.draw_networks(task.controller, generator(2, 2), 2)
    genomes = random_genomes(res, 5)
    seeds = [seed_sequence(6, e) for e in range(5)]
    reg = hs.regulator_preset("paper").with_period(1.0)
    for regulator in (None, reg):
        _same(
            *_both(lambda r=regulator: hs.run_batch(task, res, genomes, seeds, regulator=r, trace=True, trace_every=3))
        )


@pytest.mark.parametrize("kind", sorted(controllers.KINDS))
def test_every_controller_kind_gives_the_same_bits_in_lanes(kind):
    """Each kind's laned step (reservoir, released) or its act per lane (mlp), K = 2, fixed and adaptive."""
    task = hs.Task(n_robots=20, duration=3.0, controller=kind)
    res = hs.draw_networks(kind, generator(3, 2), 2)
    genomes = random_genomes(res, 6)
    pos0, head0 = crowded_states(6, 20, 9)
    reg = hs.regulator_preset("paper").with_period(0.5)
    draws = batch.regulator_draws(task, reg, [seed_sequence(4, e) for e in range(6)])
    _same(*_both(lambda: simulate_states(task, res, genomes, pos0, head0)))
    _same(*_both(lambda: simulate_states(task, res, genomes, pos0, head0, regulator=reg, draws=draws)))


@njit(cache=False)
def _plugin_act(arrays, e, inputs, network, out, work):
    (w,) = arrays
    for i in range(inputs.shape[0]):
        for o in range(2):
            s = 0.0
            for b in range(inputs.shape[1]):
                s += w[e, network[i], o, b] * inputs[i, b]
            out[i, o] = math.tanh(s)


@njit(cache=False)
def _plugin_work(hidden):
    return np.empty(1)


PLUGIN = ControllerKind(
    name="lanes-plugin-test",
    summary="tanh(W · s), a kind without a laned step (a plugin written in a test)",
    genes=lambda hidden: 18,
    fixed=lambda k, hidden: {},
    draw=lambda rng, k, hidden: {},
    forward=lambda fixed, weights, hidden, inputs, network: np.tanh(
        np.einsum("nij,nj->ni", weights.reshape(len(weights), 2, 9)[network], inputs)
    ),
    kernel_arrays=lambda fixed, weights, hidden: (weights.reshape(*weights.shape[:2], 2, 9),),
    act=_plugin_act,
    work=_plugin_work,
)


def test_a_plugin_kind_without_a_laned_step_runs_per_lane_with_the_same_bits():
    controllers.register(PLUGIN)
    try:
        task = hs.Task(n_robots=20, duration=3.0, controller=PLUGIN.name)
        res = hs.draw_networks(PLUGIN.name, generator(5, 2), 2)
        genomes = random_genomes(res, 5)
        seeds = [seed_sequence(7, e) for e in range(5)]
        _same(*_both(lambda: hs.run_batch(task, res, genomes, seeds)))
    finally:
        del controllers.KINDS[PLUGIN.name]


def test_chunked_laned_batches_give_the_scalar_kernels_bits():
    """Ctrl-C is answered between kernel calls (docs/reliability.md): a block's state goes back into
    the episodes' state after each chunk, so chunks of 7 control periods give the same bits."""
    task = hs.Task(n_robots=20, duration=4.0)
    res = hs.draw_reservoirs(generator(8), 2)
    genomes = random_genomes(res, 6)
    seeds = [seed_sequence(9, e) for e in range(6)]
    reg = hs.regulator_preset("paper").with_period(1.0)
    whole = hs.run_batch(task, res, genomes, seeds, regulator=reg, trace=True)
    saved = batch.CHUNK_WORK
    try:
        batch.CHUNK_WORK = 6 * 20 * 7
        laned, scalar = _both(lambda: hs.run_batch(task, res, genomes, seeds, regulator=reg, trace=True))
    finally:
        batch.CHUNK_WORK = saved
    _same(laned, scalar)
    _same(whole, scalar)


def test_the_step_api_gives_the_same_bits_in_lanes():
    """The step API's kernel (actions from outside, one control period per call) in lanes."""
    task = hs.Task(n_robots=20, duration=2.0)
    actions = generator(10).uniform(-1.0, 1.0, (20, 5, 20, 2))
    seeds = [seed_sequence(11, e) for e in range(5)]

    def run():
        env = SwarmBatch(task, 5, record=True)
        frames = [env.reset(seeds)[0]]
        for t in range(20):
            network = (np.arange(20)[None] + t) % 2 * np.ones((5, 1), dtype=np.int64) if t % 4 == 0 else None
            frames.append(env.step(actions[t], network=network)[0])
        return np.stack(frames), env.positions, env.headings, env.result().fitness, env.trace()["positions"]

    laned, scalar = _both(run)
    for a, b in zip(laned, scalar):
        assert np.asarray(a).tobytes() == np.asarray(b).tobytes()


def test_big_swarms_take_the_scalar_grid_kernel():
    """Through the grid (N ≥ grid_from) the kernel runs one episode at a time, lanes or not."""
    task = hs.Task(n_robots=30, counts=(15, 15), duration=2.0)
    res = hs.draw_reservoirs(generator(12), 2)
    genomes = random_genomes(res, 3)
    seeds = [seed_sequence(13, e) for e in range(3)]
    laned, scalar = _both(lambda: hs.run_batch(task, res, genomes, seeds, neighbours="grid"))
    _same(laned, scalar)
    _same(laned, hs.run_batch(task, res, genomes, seeds, neighbours="all-pairs"))


@settings(max_examples=6, deadline=None)
@given(perm_seed=st.integers(0, 2**32 - 1), size=st.integers(1, 9))
def test_permuting_episodes_permutes_laned_results_exactly(perm_seed, size):
    """§9: an episode's numbers do not depend on which lane of which block it runs in."""
    res = hs.draw_reservoirs(generator(14), 2)
    task = hs.Task(duration=2.0)
    genomes = random_genomes(res, 9)
    seeds = [seed_sequence(15, e) for e in range(9)]
    full = hs.run_batch(task, res, genomes, seeds)
    order = np.random.Generator(np.random.PCG64(perm_seed)).permutation(9)[:size]
    part = hs.run_batch(task, res, genomes[order], [seeds[i] for i in order])
    for name in FIELDS:
        assert getattr(part, name).tobytes() == getattr(full, name)[order].tobytes(), name


def test_laned_sensing_takes_the_scalar_way_in_the_lanes_that_need_it():
    """§4: a neighbour at the range (within 1e-9 of it, inside or outside) or on a robot's own centre,
    in some lanes and not in the others: each lane's inputs, light and φ are the scalar kernel's."""
    task = hs.Task(n_robots=6, counts=(6,))
    n, r = 6, task.robot.sense_range
    rng = generator(21)
    pos = rng.uniform(4.0, 8.0, (lanes.LANES, n, 2))
    head = rng.uniform(-np.pi, np.pi, (lanes.LANES, n))
    pos[0, 1] = pos[0, 0] + (r, 0.0)  # at the range, up to the rounding of the sum
    pos[1, 2] = pos[1, 0] + (0.0, r * (1.0 + 4e-10))  # just outside it
    pos[2, 3] = pos[2, 4]  # one robot on another's centre: its bearing comes from −h
    pos[3, 5] = pos[3, 0] + r * (1.0 - 4e-10) / math.sqrt(2.0)  # just inside it, on a diagonal
    x, y, h = (np.ascontiguousarray(a.T) for a in (pos[:, :, 0], pos[:, :, 1], head))
    inputs = np.empty((lanes.LANES, n, 9))
    light, phi = np.empty((n, lanes.LANES)), np.empty((n, lanes.LANES))
    lanes.sense_lanes(
        x,
        y,
        h,
        fmath.cos(h),
        fmath.sin(h),
        np.ascontiguousarray(task.field.grid, dtype=np.float64),
        float(task.field.cell),
        False,
        kernel.robot_vector(task.robot),
        inputs,
        light,
        phi,
        np.empty((lanes.SCRATCH, lanes.LANES)),
        np.ones(lanes.LANES, dtype=np.bool_),
        np.empty((n, n), dtype=np.int64),
    )
    for ln in range(lanes.LANES):
        want_inputs, want_light, want_phi = kernel.sense(pos[ln], head[ln], task.field, task.robot)
        assert inputs[ln].tobytes() == want_inputs.tobytes(), ln
        assert light[:, ln].tobytes() == want_light.tobytes(), ln
        assert phi[:, ln].tobytes() == want_phi.tobytes(), ln


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), spread=st.floats(0.03, 1.5), moved=st.sampled_from([0.0, 1.0]))
def test_listed_collision_passes_are_the_all_pairs_passes(seed, spread, moved):
    """§3: the laned sensing lists the pairs i < j closer than contact + slack in some lane, in index
    order, and a collision pass over them gives the all-pairs pass's positions bit for bit: where
    the list holds, and where robots have moved past the limit since (the pass runs over all pairs
    instead, as it also does when the pushes of a heap take a robot past it)."""
    n, width = 12, lanes.LANES
    task = hs.Task(n_robots=n, counts=(n,))
    p = kernel.robot_vector(task.robot)
    rng = generator(seed)
    x, y = (5.0 + rng.uniform(-spread, spread, (n, width)) for _ in range(2))
    h = rng.uniform(-np.pi, np.pi, (n, width))
    partners = np.empty((n, n), dtype=np.int64)
    assert lanes.sense_lanes(
        x,
        y,
        h,
        fmath.cos(h),
        fmath.sin(h),
        np.ascontiguousarray(task.field.grid, dtype=np.float64),
        float(task.field.cell),
        False,
        p,
        np.empty((width, n, 9)),
        np.empty((n, width)),
        np.empty((n, width)),
        np.empty((lanes.SCRATCH, width)),
        np.ones(width, dtype=np.bool_),
        partners,
    )
    reach = lanes._reach(p)
    for i in range(n - 1):
        close = ((x[i + 1 :] - x[i]) ** 2 + (y[i + 1 :] - y[i]) ** 2 < reach**2).any(axis=1)
        assert partners[i, 1 : 1 + partners[i, 0]].tolist() == (i + 1 + np.flatnonzero(close)).tolist()
    contact = 2.0 * task.robot.radius
    all_x, all_y = x.copy(), y.copy()
    lanes.collide_lanes(all_x, all_y, contact, partners, np.zeros((n, width)))
    moved_so_far = np.full((n, width), moved)
    held = lanes.collide_listed_lanes(
        x, y, contact, partners, moved_so_far, np.empty((n, width)), np.empty((n, width)), 0.25 * lanes._slack(p)
    )
    assert not (held and moved > 0.0)
    assert x.tobytes() == all_x.tobytes() and y.tobytes() == all_y.tobytes()


def test_the_lanes_compute_sin_and_cos_in_packed_ieee_operations_without_libm_or_fma():
    """§9: the lanes' sine and cosine are `hetswarm.fmath`'s, in packed +, −, × and ÷ that IEEE 754
    rounds alike on every processor: no C-library or vector-library call (glibc's and SVML's differ
    between processors) and no fused multiply-add (it rounds once where the scalar code rounds
    twice). Compiled afresh (inspection needs code that was not loaded from the cache)."""
    arcs = njit(error_model="numpy")(lanes.arcs_lanes.py_func)
    z = np.zeros((3, lanes.LANES))
    arcs(z.copy(), z.copy(), z.copy(), z.copy(), z.copy(), 0.05, z.copy(), z.copy(), z.copy(), z.copy())
    asm = next(iter(arcs.inspect_asm().values()))
    assert "svml" not in asm.lower()
    assert not re.search(r"\b(sin|cos|sincos)\b", asm), "sin and cos should not call the C library"
    assert not re.search(r"\bv?fn?m(add|sub)", asm), "no fused multiply-add may appear"
    assert re.search(r"\bv(mul|add)pd\s+%ymm", asm), "the lanes should run in packed (ymm) instructions"


@pytest.mark.parametrize("kind", ["reservoir", "released"])
def test_the_laned_networks_run_in_packed_ieee_operations_without_libm_or_fma(kind):
    """§9: a kind's laned step computes tanh, exp and log with `hetswarm.fmath` in packed IEEE
    operations: no C-library or vector-library call, no fused multiply-add. Compiled afresh."""
    act = njit(error_model="numpy")(controllers.KINDS[kind].act_lanes.py_func)
    res = hs.draw_networks(kind, generator(8, 2), 2)
    weights = random_genomes(res, lanes.LANES).reshape(lanes.LANES, 2, -1)  # (E, K, genes)
    arrays = controllers.KINDS[kind].kernel_arrays(res.fixed, weights, 9)
    n = 3
    inputs = np.zeros((lanes.LANES, n, 9))
    network = np.zeros((lanes.LANES, n), dtype=np.int64)
    eps = np.arange(lanes.LANES, dtype=np.int64)
    act(
        arrays,
        eps,
        np.ones(lanes.LANES, dtype=np.bool_),
        inputs,
        network,
        np.empty((lanes.LANES, n, 2)),
        np.empty((22, lanes.LANES)),
    )
    asm = next(iter(act.inspect_asm().values()))
    assert "svml" not in asm.lower()
    assert not re.search(r"call\w*\s+\S*\b(tanh|exp|log|log1p|expm1)\b", asm), "no C-library call"
    assert not re.search(r"\bv?fn?m(add|sub)", asm), "no fused multiply-add may appear"
    assert re.search(r"\bv(mul|add)pd\s+%ymm", asm), "the lanes should run in packed (ymm) instructions"


@njit(cache=False)
def _lit_lanes(grid, cell, ceiling, xs, ys, rows):
    out = np.empty((xs.shape[0], lanes.LANES, 2))
    for i in range(xs.shape[0]):
        lanes.light_lanes(grid, cell, ceiling, lanes.load(xs, i), lanes.load(ys, i), rows)
        for ln in range(lanes.LANES):
            out[i, ln, 0] = rows[11, ln]
            out[i, ln, 1] = rows[10, ln]
    return out


@pytest.mark.parametrize("ceiling", [False, True])
def test_the_laned_light_lookup_is_the_scalar_one_inside_outside_and_on_the_edges(ceiling):
    """§1 (and the released lookup of docs/fidelity.md): the light and its §4 input in lanes are
    `rules._light`'s and `_finish`'s, bit for bit, for points inside the arena, on cell edges, on its
    border, outside it on every side, far outside, and NaN."""
    from hetswarm.sim.rules import _light

    rng = np.random.default_rng(4)
    grid = rng.uniform(0.0, 255.0, (40, 50))
    cell = 0.1
    points = [rng.uniform(-1.0, 6.0, 2) for _ in range(200)]
    points += [np.array(p) for p in [(0.0, 0.0), (0.1, 0.2), (4.999, 3.999), (5.0, 4.0), (-0.0, 2.0), (-1e-12, 1.0)]]
    points += [np.array(p) for p in [(1e300, 1.0), (1.0, -1e300), (math.inf, 1.0), (math.nan, 1.0), (1.0, math.nan)]]
    while len(points) % lanes.LANES:
        points.append(np.array((2.5, 2.0)))
    pts = np.array(points).reshape(-1, lanes.LANES, 2)
    xs, ys = np.ascontiguousarray(pts[..., 0]), np.ascontiguousarray(pts[..., 1])
    got = _lit_lanes(grid, cell, ceiling, xs, ys, np.zeros((lanes.SCRATCH, lanes.LANES)))
    for i in range(xs.shape[0]):
        for ln in range(lanes.LANES):
            want = _light(grid, cell, ceiling, xs[i, ln], ys[i, ln])
            assert got[i, ln, 0] == want, (xs[i, ln], ys[i, ln])
            assert got[i, ln, 1] == want / 127.5 - 1.0


def test_a_laned_sensing_scratch_too_small_is_refused():
    """numba checks no bounds, so `sense_lanes` refuses a scratch with fewer than SCRATCH rows rather
    than write past it."""
    n = 3
    z = np.zeros((n, lanes.LANES))
    with pytest.raises(ValueError, match="SCRATCH"):
        lanes.sense_lanes(
            z,
            z,
            z,
            z,
            z,
            np.zeros((4, 4)),
            0.1,
            False,
            kernel.robot_vector(hs.Task.from_dict({}).robot),
            np.zeros((lanes.LANES, n, 9)),
            z.copy(),
            z.copy(),
            np.zeros((9, lanes.LANES)),
            np.ones(lanes.LANES, dtype=np.bool_),
            np.zeros((n, n), dtype=np.int64),
        )
