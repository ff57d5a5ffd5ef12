"""The batched step API (hetswarm.sim.step, docs/rl.md): the same episodes as `run_batch` (SPEC §2–§6, §9)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hetswarm as hs
from hetswarm.errors import UserError
from hetswarm.model.regulator import Regulator
from hetswarm.seeds import generator
from hetswarm.sim.batch import initial_states, regulator_draws, run_batch
from hetswarm.sim.kernel import sense
from hetswarm.sim.step import SwarmBatch, observation_bounds

SEEDS = [3, 11, 42]


def short_task(counts=(10, 10), duration=3.0, **changes):
    return hs.Task(n_robots=sum(counts), counts=counts, duration=duration, **changes)


def drive(batch, networks, weights, seeds, regulator=None, draws=None):
    """Run `batch` to its end with the controller's NumPy forward pass (and the regulator's choice,
    §8.4, from outside); returns the summed team rewards (E,)."""
    obs, info = batch.reset(seeds)
    team = np.zeros(len(seeds))
    network = info["network"]
    for t in range(batch.n_steps):
        if regulator is not None and t % regulator.period_steps(0.1) == 0:
            # §8.4: each robot expresses group 0's network with P_green of the light it senses
            network = np.where(draws[:, t // regulator.period_steps(0.1)] < regulator.probability(info["light"]), 0, 1)
        actions = np.stack([networks.forward(weights[e], obs[e], network[e]) for e in range(len(seeds))])
        obs, rewards, terminated, truncated, info = batch.step(actions, network if regulator is not None else None)
        team += info["team_reward"]
        assert not terminated.any()
        assert truncated.all() == (t == batch.n_steps - 1)
    return team


def assert_same_result(got, want, team=None, steps=None):
    for name in ("fitness", "group_fitness", "order", "group_order"):
        np.testing.assert_allclose(getattr(got, name), getattr(want, name), rtol=0, atol=1e-12, err_msg=name)
    if team is not None:
        np.testing.assert_allclose(team / steps, want.light, rtol=0, atol=1e-12)


def test_reset_gives_the_sensors_of_the_run_batch_spawn():
    """§2, §4, §9: the observations after reset are the §4 inputs of `run_batch`'s spawn for the same seeds."""
    task = short_task()
    batch = SwarmBatch(task, len(SEEDS))
    obs, info = batch.reset(SEEDS)
    pos0, head0 = initial_states(task, [hs.seeds.seed_sequence(s) for s in SEEDS])
    assert obs.shape == (3, 20, 9) and obs.dtype == np.float64
    for e in range(3):
        inputs, light, phi = sense(pos0[e], head0[e], task.field, task.robot)
        np.testing.assert_array_equal(obs[e], inputs)
        np.testing.assert_array_equal(info["light"][e], light)
        np.testing.assert_array_equal(info["phi"][e], phi)
    np.testing.assert_array_equal(batch.positions, pos0)
    assert info["t"] == 0 and (info["network"] == task.groups).all()


def test_step_shapes_rewards_and_bounds():
    """§4, §6: observations (E, N, 9) within their bounds; rewards (E, N) = light / 255; team reward the mean."""
    task = short_task()
    batch = SwarmBatch(task, 2)
    batch.reset([1, 2])
    low, high = observation_bounds(task)
    rng = generator(5)
    for _ in range(5):
        obs, rewards, terminated, truncated, info = batch.step(rng.uniform(-1, 1, (2, 20, 2)))
        assert obs.shape == (2, 20, 9) and rewards.shape == (2, 20)
        assert terminated.shape == truncated.shape == (2,) and terminated.dtype == bool
        assert (obs >= low).all() and (obs <= high).all()
        np.testing.assert_array_equal(rewards, info["light"] / 255.0)
        np.testing.assert_allclose(info["team_reward"], rewards.mean(axis=1), rtol=1e-15)
        np.testing.assert_allclose(info["order"], info["phi"].mean(axis=1), rtol=1e-15)
        assert info["group_light"].shape == info["group_order"].shape == (2, 2)
        np.testing.assert_allclose(info["group_light"][:, 0], rewards[:, :10].mean(axis=1), rtol=1e-14)
    assert batch.t == 5


@pytest.mark.parametrize("counts", [(20,), (10, 10), (4, 0, 16)], ids=["K=1", "K=2", "K=3 with an empty group"])
def test_an_evolved_controller_through_the_step_api_reproduces_run_batch(counts):
    """§3–§6: the NumPy forward pass fed through `step` gives run_batch's fitness, group fitness and
    order to 1e-12 for the same seeds (and the team rewards sum to the light fitness)."""
    task = short_task(counts)
    networks = hs.draw_reservoirs(generator(1, len(counts)), len(counts))
    genomes = generator(2).uniform(-2, 2, (len(SEEDS), networks.genome_length))
    weights = [networks.weights(g) for g in genomes]
    batch = SwarmBatch(task, len(SEEDS))
    team = drive(batch, networks, weights, SEEDS)
    assert_same_result(batch.result(), run_batch(task, networks, genomes, SEEDS), team, task.n_steps)


def test_the_neighbour_grid_path_reproduces_run_batch():
    """§4: through the kernel's grid (which senses anew each call, for its collision lists) the
    step API gives run_batch's numbers too."""
    task = short_task()
    networks = hs.draw_reservoirs(generator(1, 2), 2)
    genomes = generator(2).uniform(-2, 2, (2, networks.genome_length))
    batch = SwarmBatch(task, 2, neighbours="grid")
    team = drive(batch, networks, [networks.weights(g) for g in genomes], SEEDS[:2])
    want = run_batch(task, networks, genomes, SEEDS[:2], neighbours="grid")
    assert_same_result(batch.result(), want, team, task.n_steps)


def test_another_controller_kind_reproduces_run_batch():
    """§5: any kind's NumPy forward pass (here `mlp`) drives the step API to run_batch's numbers."""
    task = short_task(controller="mlp")
    networks = hs.draw_networks("mlp", generator(4), 2)
    genomes = generator(6).uniform(-1, 1, (2, networks.genome_length))
    batch = SwarmBatch(task, 2)
    team = drive(batch, networks, [networks.weights(g) for g in genomes], SEEDS[:2])
    assert_same_result(batch.result(), run_batch(task, networks, genomes, SEEDS[:2]), team, task.n_steps)


def test_the_adaptive_regulator_driven_from_outside_reproduces_run_batch():
    """§8.4: the caller picks each robot's network with the regulator's draws and P_green(ℓ); the
    episode, its per-network metrics and order are run_batch's with that regulator, to 1e-12."""
    task = short_task(duration=4.0)
    regulator = Regulator(thresholds=(229.0, 76.0), p_green=(1.0, 0.75, 0.5), period=0.5)
    networks = hs.draw_reservoirs(generator(8), 2)
    genomes = generator(9).uniform(-2, 2, (3, networks.genome_length))
    seeds = [hs.seeds.seed_sequence(s) for s in SEEDS]
    draws = regulator_draws(task, regulator, seeds)
    batch = SwarmBatch(task, 3, n_networks=2)
    team = drive(batch, networks, [networks.weights(g) for g in genomes], seeds, regulator, draws)
    want = run_batch(task, networks, genomes, seeds, regulator=regulator)
    assert_same_result(batch.result(), want, team, task.n_steps)


def test_the_same_seed_gives_the_same_episode_wherever_it_sits_in_the_batch():
    """§9: an episode's numbers depend on its seed only: the same seeds twice, or in another order, agree."""
    task = short_task()
    actions = generator(3).uniform(-1, 1, (10, 3, 20, 2))
    runs = []
    for order in ([0, 1, 2], [0, 1, 2], [2, 0, 1]):
        batch = SwarmBatch(task, 3)
        obs, _ = batch.reset([SEEDS[i] for i in order])
        for a in actions:
            obs, *_ = batch.step(a[order])  # each episode the actions of its own seed
        runs.append(obs[np.argsort(order)])
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])


def test_recorded_frames_are_run_batch_trace():
    """§6 trace: `record=True` gives `run_batch`'s trace format, and for an evolved controller its frames."""
    task = short_task(duration=1.0)
    networks = hs.draw_reservoirs(generator(1, 2), 2)
    genome = generator(2).uniform(-2, 2, networks.genome_length)
    batch = SwarmBatch(task, 1, record=True)
    drive(batch, networks, [networks.weights(genome)], [7])
    got = batch.trace()
    want = run_batch(task, networks, genome, [7], trace=True).trace
    assert set(got) == set(want)
    for key in ("positions", "headings", "light", "swarm_light", "order", "group_light"):
        np.testing.assert_allclose(got[key], want[key], rtol=1e-5, atol=1e-5, err_msg=key)
    np.testing.assert_array_equal(got["time"], want["time"])


def test_clip_actions_saturates_out_of_range_outputs():
    """§3: with clip_actions=True an output beyond ±1 acts as ±1."""
    task = short_task(duration=1.0)
    clipped, exact = SwarmBatch(task, 1, clip_actions=True), SwarmBatch(task, 1)
    clipped.reset([1])
    exact.reset([1])
    a = generator(1).uniform(-3, 3, (1, 20, 2))
    np.testing.assert_array_equal(clipped.step(a)[0], exact.step(np.clip(a, -1, 1))[0])


def test_copy_false_returns_views_of_buffers():
    """The fast path: with copy=False the observations are the kernel's own buffer, overwritten next step."""
    batch = SwarmBatch(short_task(), 1, copy=False)
    obs0, _ = batch.reset([1])
    obs1, *_ = batch.step(np.zeros((1, 20, 2)))
    assert obs0 is obs1


# ---- bad input: one UserError, never a crash inside numba ------------------------------------------
@pytest.fixture(scope="module")
def started():
    batch = SwarmBatch(short_task(duration=0.2), 2)
    batch.reset([1, 2])
    return batch


@pytest.mark.parametrize(
    "actions, message",
    [
        (np.zeros((2, 20)), "shape"),
        (np.zeros((1, 20, 2)), "shape"),
        (np.zeros((2, 20, 3)), "shape"),
        (np.full((2, 20, 2), np.nan), "NaN"),
        (np.full((2, 20, 2), np.inf), "NaN or infinite"),
        (np.full((2, 20, 2), 1.5), r"\[-1, 1\]"),
        (np.full((2, 20, 2), "a"), "real numbers"),
        (np.full((2, 20, 2), 1 + 1j), "real numbers"),
        ([[1, 2]], "shape"),
    ],
)
def test_bad_actions_are_one_user_error(started, actions, message):
    """§3: actions must be (E, N, 2) finite reals in [−1, 1]; anything else is refused before numba."""
    with pytest.raises(UserError, match=message) as err:
        started.step(actions)
    assert "\n" not in str(err.value)
    assert started.t == 0  # nothing ran


@settings(max_examples=40, deadline=None)
@given(
    shape=st.sampled_from([(2, 20, 2), (2, 20, 1), (20, 2), (2, 2, 20)]),
    value=st.floats(allow_nan=True, allow_infinity=True, width=64),
)
def test_any_action_array_is_accepted_or_one_user_error(shape, value):
    """No action array crashes the kernel: valid ones step, the rest are a UserError."""
    batch = SwarmBatch(short_task(duration=0.2), 2)
    batch.reset([1, 2])
    valid = shape == (2, 20, 2) and abs(value) <= 1.0
    if valid:
        batch.step(np.full(shape, value))
        assert batch.t == 1
    else:
        with pytest.raises(UserError):
            batch.step(np.full(shape, value))


def test_step_before_reset_and_after_the_end_are_user_errors():
    """§6: an episode lasts T control periods; stepping before reset or past T is refused."""
    batch = SwarmBatch(short_task(duration=0.2), 1)
    with pytest.raises(UserError, match="before reset"):
        batch.step(np.zeros((1, 20, 2)))
    with pytest.raises(UserError, match="means exist at the end"):
        batch.result()
    batch.reset([1])
    for _ in range(2):
        *_, truncated, _ = batch.step(np.zeros((1, 20, 2)))
    assert truncated.all()
    with pytest.raises(UserError, match="ended at control period 2"):
        batch.step(np.zeros((1, 20, 2)))
    batch.reset([1])  # a reset starts over
    batch.step(np.zeros((1, 20, 2)))


@pytest.mark.parametrize("seeds, message", [([1], "one seed per episode"), ([1, -2], "non-negative"), ("12", "list")])
def test_bad_seeds_are_user_errors(seeds, message):
    """§9: one non-negative integer (or SeedSequence) per episode."""
    with pytest.raises(UserError, match=message):
        SwarmBatch(short_task(duration=0.2), 2).reset(seeds)


@pytest.mark.parametrize(
    "network, message",
    [(np.zeros((2, 20)), "integers"), (np.zeros((2, 19), int), "shape"), (np.full((2, 20), 2), "outside 0 … 1")],
)
def test_bad_networks_are_user_errors(started, network, message):
    """§8.4: the networks a robot can express are 0 … K − 1."""
    with pytest.raises(UserError, match=message):
        started.step(np.zeros((2, 20, 2)), network)


def test_bad_construction_is_a_user_error():
    with pytest.raises(UserError, match="Task"):
        SwarmBatch("circle", 2)
    with pytest.raises(UserError, match="episodes"):
        SwarmBatch(short_task(), 0)
    with pytest.raises(UserError, match="networks"):
        SwarmBatch(short_task(), 1, n_networks=1)
