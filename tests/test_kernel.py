"""The numba kernel against the NumPy reference, and determinism (SPEC §3–§6, §9)."""

import numba
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hetswarm as hs
from conftest import random_genomes
from hetswarm.seeds import generator, seed_sequence
from hetswarm.sim.batch import simulate_states


def crowded_states(n_episodes, n_robots, seed):
    """Random swarms packed tight enough to collide, some of them straddling the arena's edge."""
    rng = generator(seed)
    centres = rng.uniform(-1.0, 31.0, (n_episodes, 1, 2))
    centres[0, 0] = (0.3, 15.0)  # half the first swarm starts outside the arena
    pos = centres + rng.uniform(-0.6, 0.6, (n_episodes, n_robots, 2))
    head = rng.uniform(-np.pi, np.pi, (n_episodes, n_robots))
    return pos, head


@pytest.mark.parametrize(
    "counts, model",
    [
        ((10, 10), "paper"),
        ((20,), "paper"),
        ((4, 0, 16), "paper"),
        ((10, 10), "released"),
        ((4, 0, 16), "paper+wheels+empty_quadrant+light_cell"),
    ],
)
def test_kernel_and_reference_agree_for_200_control_periods(counts, model):
    """§3–§6: same trajectories (positions within 1e-9) and fitness, with collisions and robots
    outside, under the paper's model and the released code's aspects (§11, docs/fidelity.md)."""
    task = hs.Task(n_robots=20, counts=counts, duration=20.0).with_model(model)
    res = hs.draw_networks(task.controller, generator(1, len(counts)), len(counts))
    genomes = random_genomes(res, 3)
    pos0, head0 = crowded_states(3, 20, 4)
    ker = simulate_states(task, res, genomes, pos0, head0, trace=True)
    ref = simulate_states(task, res, genomes, pos0, head0, trace=True, engine="reference")
    assert task.n_steps == 200
    # the trace stores float32; compare the float64 end state through a one-frame trace too
    assert np.abs(ker.trace["positions"] - ref.trace["positions"]).max() < 1e-5
    assert ker.fitness == pytest.approx(ref.fitness, rel=1e-10, abs=1e-14)
    assert ker.order == pytest.approx(ref.order, rel=1e-10)
    np.testing.assert_allclose(ker.group_fitness, ref.group_fitness, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(ker.group_order, ref.group_order, rtol=1e-10, atol=1e-14)
    outside = (ref.trace["positions"][0] < 0).any()
    assert outside, "the first swarm should have robots outside the arena"


def test_kernel_and_reference_positions_agree_to_1e_9_in_float64():
    """§3: positions after 200 control periods within 1e-9 (float64 end state, not the float32 trace)."""
    from hetswarm.model.reference import run_episode
    from hetswarm.sim.kernel import Means, Switching, Trace, World, kernel_for, robot_vector, spawned_state

    task = hs.Task(duration=20.0)
    res = hs.draw_reservoirs(generator(2), 2)
    genome = random_genomes(res, 1)[0]
    pos0, head0 = crowded_states(1, 20, 9)
    ref = run_episode(task, res, genome, pos0[0], head0[0], trace_every=200)
    end_ref = ref["frames"][-1]
    # the kernel's float64 state at the end: its state arrays, advanced in two chunks
    st = spawned_state(pos0, head0, task.groups, 2)
    st_x, st_y, st_h = st.x, st.y, st.h
    out = Means(np.empty(1), np.empty(1), np.empty((1, 2)), np.empty((1, 2)))
    no_trace = Trace(
        0,
        np.zeros((0, 0, 20, 2)),
        np.zeros((0, 0, 20)),
        np.zeros((0, 0, 20), np.int8),
        np.zeros((0, 0, 20)),
        np.zeros((0, 0, 3)),
        np.zeros((0, 0, 3)),
    )
    world = World(task.field.grid, task.field.cell, False, robot_vector(task.robot), task.n_steps, res.hidden)
    off = Switching(np.zeros(0), np.ones(1), 0, np.zeros((1, 0, 20)))
    kernel, ctrl = kernel_for(res.spec), res.kernel_arrays(res.weights(genome)[None].copy())
    for t0, t1 in ((0, 77), (77, task.n_steps)):
        kernel(ctrl, world, st, off, no_trace, out, t0, t1)
    assert np.abs(np.column_stack([st_x[0], st_y[0]]) - end_ref[0]).max() < 1e-9
    assert np.abs(np.angle(np.exp(1j * (st_h[0] - end_ref[1])))).max() < 1e-9


@settings(max_examples=8, deadline=None)
@given(work=st.integers(1, 50_000), adaptive=st.booleans(), every=st.integers(1, 7))
def test_any_chunking_of_the_time_loop_gives_identical_results(work, adaptive, every):
    """§9: a batch advanced in kernel calls of any length (Ctrl-C is answered between them) gives
    bit-identical metrics and traces to one call for the whole episode."""
    import hetswarm.sim.batch as batch

    task = hs.Task(duration=6.0)
    res = hs.draw_reservoirs(generator(3), 2)
    genomes = random_genomes(res, 3)
    seeds = [seed_sequence(4, e) for e in range(3)]
    reg = hs.regulator_preset("paper").with_period(1.0) if adaptive else None
    whole = hs.run_batch(task, res, genomes, seeds, regulator=reg, trace=True, trace_every=every)
    saved = batch.CHUNK_WORK
    try:
        batch.CHUNK_WORK = work  # 1 … 50 000 robot-periods: from one control period per call to the whole episode
        parts = hs.run_batch(task, res, genomes, seeds, regulator=reg, trace=True, trace_every=every)
    finally:
        batch.CHUNK_WORK = saved
    for name in ("fitness", "group_fitness", "order", "group_order"):
        assert getattr(whole, name).tobytes() == getattr(parts, name).tobytes()
    for name, array in whole.trace.items():
        assert np.asarray(array).tobytes() == np.asarray(parts.trace[name]).tobytes(), name


@pytest.mark.parametrize("engine", ["kernel", "reference"])
def test_same_seeds_give_identical_results(engine, reservoirs):
    """§9: same machine, same seed → identical numbers."""
    task = hs.Task(duration=5.0)
    genomes = random_genomes(reservoirs, 3)
    seeds = [seed_sequence(3, e) for e in range(3)]
    a = hs.run_batch(task, reservoirs, genomes, seeds, engine=engine)
    b = hs.run_batch(task, reservoirs, genomes, seeds, engine=engine)
    assert np.array_equal(a.fitness, b.fitness) and np.array_equal(a.order, b.order)


@settings(max_examples=10, deadline=None)
@given(perm_seed=st.integers(0, 2**32 - 1), size=st.integers(1, 6))
def test_episode_results_do_not_depend_on_batch_order_or_size(perm_seed, size):
    """§9: an episode's result depends on its seed only, not on the batch around it."""
    res = hs.draw_reservoirs(generator(5), 2)
    task = hs.Task(duration=3.0)
    genomes = random_genomes(res, 6)
    seeds = [seed_sequence(8, e) for e in range(6)]
    full = hs.run_batch(task, res, genomes, seeds)
    order = np.random.Generator(np.random.PCG64(perm_seed)).permutation(6)[:size]
    part = hs.run_batch(task, res, genomes[order], [seeds[i] for i in order])
    assert np.array_equal(part.fitness, full.fitness[order])
    assert np.array_equal(part.group_order, full.group_order[order])


def test_results_do_not_depend_on_the_thread_count(reservoirs):
    """§9: whatever the parallelism, the same numbers (numba threads 1 vs 2)."""
    task = hs.Task(duration=5.0)
    genomes = random_genomes(reservoirs, 4)
    seeds = [seed_sequence(2, e) for e in range(4)]
    before = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = hs.run_batch(task, reservoirs, genomes, seeds)
        numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
        two = hs.run_batch(task, reservoirs, genomes, seeds)
    finally:
        numba.set_num_threads(before)
    assert np.array_equal(one.fitness, two.fitness) and np.array_equal(one.group_fitness, two.group_fitness)


def test_adaptive_controller_agrees_with_reference(reservoirs, genome):
    """§8.4: the kernel's switching matches the reference's, draw for draw."""
    task = hs.Task(duration=12.0)
    reg = hs.Regulator((229.0, 76.0), (0.9, 0.6, 0.3), period=1.0)
    seeds = [seed_sequence(4, e) for e in range(2)]
    ker = hs.run_batch(task, reservoirs, genome, seeds, regulator=reg, trace=True)
    ref = hs.run_batch(task, reservoirs, genome, seeds, regulator=reg, trace=True, engine="reference")
    assert np.array_equal(ker.trace["network"], ref.trace["network"])
    assert ker.fitness == pytest.approx(ref.fitness, rel=1e-12)


def test_traced_and_untraced_runs_give_the_same_metrics(reservoirs, genome):
    """§6: tracing only records; the trace's l_t averages to the fitness."""
    task = hs.Task(duration=10.0)
    a = hs.run_batch(task, reservoirs, genome, [1, 2])
    b = hs.run_batch(task, reservoirs, genome, [1, 2], trace=True, trace_every=7)
    assert np.array_equal(a.fitness, b.fitness)
    assert b.trace["positions"].shape == (2, 100 // 7 + 1, 20, 2)
    assert b.trace["swarm_light"].mean(axis=1) / 255 == pytest.approx(a.fitness, rel=1e-6)


def test_a_traced_600_s_episode_of_20_robots_is_under_10_mb(reservoirs, genome):
    """§6: the trace of one 600 s, 20-robot episode stays under 10 MB."""
    trace = hs.run_batch(hs.Task(duration=600.0), reservoirs, genome, [0], trace=True).trace
    assert sum(np.asarray(a).nbytes for a in trace.values()) < 10e6


def test_trace_round_trips_through_npz(tmp_path, reservoirs, genome):
    trace = hs.run_batch(hs.Task(duration=2.0), reservoirs, genome, [0], trace=True).trace
    hs.save_trace(tmp_path / "t.npz", trace)
    back = hs.load_trace(tmp_path / "t.npz")
    assert set(back) == set(trace) and np.array_equal(back["positions"], trace["positions"])
    assert str(back["arena"]) == "circle"


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(n_robots=0, counts=(0,)), "positive"),
        (dict(counts=(-1, 21)), "≥ 0"),
        (dict(counts=(10, 9)), "sum"),
        (dict(r_dist=-0.5), "r_dist"),
        (dict(duration=0.0), "duration"),
        (dict(duration=1.05), "multiple"),
        (dict(arena="nowhere"), "valid"),
    ],
)
def test_bad_tasks_are_user_errors(kwargs, message):
    with pytest.raises(hs.UserError, match=message):
        hs.Task(**kwargs)


def test_genome_of_the_wrong_length_is_refused_before_running(reservoirs):
    with pytest.raises(hs.UserError, match="36"):
        hs.run_batch(hs.Task(duration=1.0), reservoirs, np.zeros(30), [0])
