"""The Gymnasium and PettingZoo environments (hetswarm.envs, docs/rl.md): the libraries' own checks, seeds, pictures."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from pettingzoo.test import parallel_api_test, parallel_seed_test

import hetswarm as hs
from hetswarm.envs import ENV_ID, SwarmEnv, SwarmParallelEnv, SwarmVectorEnv, parallel_env
from hetswarm.errors import UserError
from hetswarm.report.frames import episode_view
from hetswarm.report.video import _frames, frame_image
from hetswarm.seeds import generator, seed_sequence
from hetswarm.sim.batch import run_batch
from hetswarm.sim.step import SwarmBatch

SHORT = {"duration": 3.0}


def evolved():
    networks = hs.draw_reservoirs(generator(1, 2), 2)
    return networks, generator(2).uniform(-2, 2, networks.genome_length)


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_gymnasium_check_env_passes(render_mode):
    """Gymnasium's own checker, through `gymnasium.make` (so its seed-determinism checks run too)."""
    env = gymnasium.make(ENV_ID, render_mode=render_mode, render_size=96, **SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker warns about what it dislikes: none may appear
        check_env(env.unwrapped)
    assert env.unwrapped.spec.id == ENV_ID


def test_registration_and_spaces():
    """§3, §4: `hetswarm/Swarm-v0` makes a SwarmEnv with Box (N, 9) observations and Box (N, 2) actions in [−1, 1]."""
    env = gymnasium.make(ENV_ID, counts=(4, 8), **SHORT)
    assert isinstance(env.unwrapped, SwarmEnv)
    assert env.observation_space.shape == (12, 9) and env.action_space.shape == (12, 2)
    assert (env.action_space.low == -1).all() and (env.action_space.high == 1).all()
    assert env.unwrapped.task.counts == (4, 8)
    vec = gymnasium.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", **SHORT)
    assert isinstance(vec, SwarmVectorEnv) and vec.num_envs == 3
    assert vec.single_observation_space.shape == (20, 9) and vec.observation_space.shape == (3, 20, 9)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert gymnasium.make(ENV_ID, dtype=np.float32, **SHORT).reset(seed=1)[0].dtype == np.float32
    assert isinstance(gymnasium.make_vec(ENV_ID, num_envs=2, **SHORT), SwarmVectorEnv)  # the default mode
    assert isinstance(gymnasium.make(f"hetswarm.envs:{ENV_ID}", **SHORT).unwrapped, SwarmEnv)


def test_an_episode_seeded_s_is_run_batch_episode_s():
    """§9: reset(seed=s) plays `run_batch(..., seeds=[s])`: an evolved controller gets its fitness to 1e-12;
    the rewards are the team reward and sum to T × the light fitness."""
    networks, genome = evolved()
    weights = networks.weights(genome)
    env = SwarmEnv(**SHORT)
    obs, info = env.reset(seed=7)
    total, truncated, terminated = 0.0, False, False
    while not truncated:
        obs, reward, terminated, truncated, info = env.step(networks.forward(weights, obs, info["network"]))
        assert terminated is False
        total += reward
    want = run_batch(env.task, networks, genome, [7])
    assert info["episode_result"]["fitness"] == pytest.approx(want.fitness[0], abs=1e-12)
    np.testing.assert_allclose(info["episode_result"]["group_fitness"], want.group_fitness[0], atol=1e-12)
    assert info["episode_result"]["order"] == pytest.approx(want.order[0], abs=1e-12)
    assert total / env.task.n_steps == pytest.approx(want.light[0], abs=1e-12)
    with pytest.raises(UserError, match="call reset"):
        env.step(np.zeros((20, 2)))


def test_reset_without_a_seed_continues_the_seed_chain():
    """§9: after reset(seed=s), each reset() plays the next child of s: (s, 1), (s, 2), …"""
    env = SwarmEnv(**SHORT)
    first, _ = env.reset(seed=5)
    second, _ = env.reset()
    batch = SwarmBatch(env.task, 2)
    want, _ = batch.reset([5, seed_sequence(5, 1)])
    np.testing.assert_array_equal(first, want[0])
    np.testing.assert_array_equal(second, want[1])
    np.testing.assert_array_equal(env.reset(seed=5)[0], first)


def test_the_vector_env_is_sync_vector_env_of_swarm_envs():
    """Gymnasium's vector conventions: seeds s + i, next-step autoreset and each episode's seed chain
    give exactly what `SyncVectorEnv` of `SwarmEnv`s gives, step for step, across an autoreset."""
    settings = {"duration": 0.3}
    ours = SwarmVectorEnv(3, **settings)
    sync = SyncVectorEnv([lambda: SwarmEnv(**settings)] * 3, autoreset_mode=AutoresetMode.NEXT_STEP)
    o1, _ = ours.reset(seed=10)
    o2, _ = sync.reset(seed=10)
    np.testing.assert_array_equal(o1, o2)
    actions = generator(4).uniform(-1, 1, (8, 3, 20, 2))
    for a in actions:  # 3 steps, an autoreset, 3 steps, an autoreset
        s1, s2 = ours.step(a), sync.step(a)
        for got, want in zip(s1[:4], s2[:4]):
            np.testing.assert_array_equal(got, want)
    assert s1[3].dtype == bool


def test_pettingzoo_api_and_seed_tests_pass():
    """PettingZoo's own parallel API test and its seed test (same seed, same episode)."""
    parallel_api_test(parallel_env(**SHORT), num_cycles=100)
    parallel_seed_test(lambda: parallel_env(**SHORT))


def test_pettingzoo_agents_groups_and_spaces():
    """§5: agents robot_0 … in index order, each with its sub-group in its info and its own (9,), (2,) spaces."""
    env = parallel_env(counts=(5, 15), **SHORT)
    obs, infos = env.reset(seed=3)
    assert env.agents == [f"robot_{i}" for i in range(20)]
    assert [infos[a]["group"] for a in env.agents] == [0] * 5 + [1] * 15
    light = np.array([infos[a]["light"] for a in env.agents])
    assert infos["robot_0"]["group_light"] == pytest.approx(light[:5].mean() / 255, rel=1e-14)
    assert infos["robot_7"]["group_light"] == pytest.approx(light[5:].mean() / 255, rel=1e-14)
    assert env.observation_space("robot_3").shape == (9,) and env.action_space("robot_3").shape == (2,)
    assert env.observation_space("robot_3") is env.observation_space("robot_3")
    assert obs["robot_0"].shape == (9,)
    assert env.state().shape == (20, 3)


def test_pettingzoo_plays_the_same_episode_as_swarm_env():
    """One dynamics: the per-agent env and the shared-policy env agree for the same seed and actions;
    agents' rewards are their own light / 255, or the team reward with shared_reward=True (§6)."""
    single, par, shared = SwarmEnv(**SHORT), parallel_env(**SHORT), parallel_env(shared_reward=True, **SHORT)
    single.reset(seed=9)
    par.reset(seed=9)
    shared.reset(seed=9)
    for a in generator(6).uniform(-1, 1, (5, 20, 2)):
        obs, reward, _, _, info = single.step(a)
        by_agent = {f"robot_{i}": a[i] for i in range(20)}
        pobs, prew, *_ = par.step(by_agent)
        _, srew, *_ = shared.step(by_agent)
        np.testing.assert_array_equal(np.stack([pobs[f"robot_{i}"] for i in range(20)]), obs)
        np.testing.assert_array_equal([prew[f"robot_{i}"] for i in range(20)], info["robot_rewards"])
        assert set(srew.values()) == {reward}


def test_render_is_the_video_frame_of_the_same_episode():
    """The rgb_array picture is the video's: for an evolved controller, the frame the video writer
    draws of `run_batch`'s trace of the same seed and duration."""
    networks, genome = evolved()
    weights = networks.weights(genome)
    env = SwarmEnv(duration=1.0, render_mode="rgb_array", render_size=160)
    obs, info = env.reset(seed=4)
    for _ in range(env.task.n_steps):
        obs, *_, info = env.step(networks.forward(weights, obs, info["network"]))
    image = env.render()
    assert image.shape == (160, 160, 3) and image.dtype == np.uint8
    view = episode_view(run_batch(env.task, networks, genome, [4], trace=True).trace)
    (video,) = list(_frames(view, np.array([view.time[-1]]), 160, False, ""))
    np.testing.assert_array_equal(image, video)
    np.testing.assert_array_equal(image, frame_image(episode_view(env.batch.trace()), 10, 160))


def test_vector_render_gives_one_picture_per_episode():
    vec = SwarmVectorEnv(2, render_mode="rgb_array", render_size=64, duration=0.5)
    vec.reset(seed=0)
    frames = vec.render()
    assert len(frames) == 2 and frames[0].shape == (64, 64, 3)
    assert SwarmVectorEnv(1, duration=0.5).render() is None


# ---- bad input ------------------------------------------------------------------------------------
def test_bad_actions_and_order_of_calls_are_clear_errors():
    """§3: a wrong shape or NaN is one UserError; stepping before reset is gymnasium's ResetNeeded
    through `gymnasium.make` (its order-enforcing wrapper) and a UserError on the bare env."""
    with pytest.raises(UserError, match="before reset"):
        SwarmEnv(**SHORT).step(np.zeros((20, 2)))
    with pytest.raises(gymnasium.error.ResetNeeded):
        gymnasium.make(ENV_ID, **SHORT).step(np.zeros((20, 2)))
    env = SwarmEnv(**SHORT)
    env.reset(seed=1)
    for bad, message in (
        (np.zeros((19, 2)), "shape"),
        (np.full((20, 2), np.nan), "NaN"),
        (np.ones((20, 2)) * 2, "-1, 1"),
    ):
        with pytest.raises(UserError, match=message) as err:
            env.step(bad)
        assert "\n" not in str(err.value)
    vec = SwarmVectorEnv(2, **SHORT)
    vec.reset(seed=1)
    with pytest.raises(UserError, match="shape"):
        vec.step(np.zeros((20, 2)))
    with pytest.raises(UserError, match="list of 2 seeds"):
        vec.reset(seed=[1])


def test_bad_seeds_are_clear_errors():
    """§9: a seed is a non-negative integer: gymnasium's own error for SwarmEnv (its reset seeds
    `np_random` first), one UserError for the vector and PettingZoo envs."""
    with pytest.raises((gymnasium.error.Error, UserError)):
        SwarmEnv(**SHORT).reset(seed=-1)
    with pytest.raises(UserError, match="non-negative"):
        parallel_env(**SHORT).reset(seed=-1)
    with pytest.raises(UserError, match="non-negative"):
        SwarmVectorEnv(2, **SHORT).reset(seed=[1, -1])


def test_bad_pettingzoo_actions_are_user_errors():
    env = parallel_env(duration=0.2)
    with pytest.raises(UserError, match="call reset"):
        env.step({})
    env.reset(seed=1)
    for _ in range(2):
        env.step({f"robot_{i}": np.zeros(2) for i in range(20)})
    assert env.agents == []
    with pytest.raises(UserError, match="episode is over"):
        env.step({f"robot_{i}": np.zeros(2) for i in range(20)})
    env.reset(seed=1)
    good = {f"robot_{i}": np.zeros(2) for i in range(20)}
    for bad, message in (
        ({k: v for k, v in good.items() if k != "robot_3"}, "no action for robot_3"),
        ({**good, "robot_99": np.zeros(2)}, "unknown agent"),
        ({**good, "robot_0": np.zeros(3)}, "shape|2 real numbers"),
        ({**good, "robot_0": np.array([np.nan, 0.0])}, "NaN"),
        ([0.0], "dict"),
    ):
        with pytest.raises(UserError, match=message):
            env.step(bad)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: SwarmEnv(speed=3), "unknown environment setting 'speed'"),
        (lambda: SwarmEnv(render_mode="human", **SHORT), "render_mode"),
        (lambda: SwarmEnv(dtype=np.int32, **SHORT), "dtype"),
        (lambda: SwarmEnv(hs.Task(), duration=3.0), "not both"),
        (lambda: SwarmParallelEnv(task="circle"), "Task"),
        (lambda: SwarmVectorEnv(0, **SHORT), "num_envs"),
        (lambda: SwarmEnv(duration=-1.0), "duration"),
    ],
)
def test_bad_environment_settings_are_user_errors(make, message):
    with pytest.raises(UserError, match=message):
        make()


def test_the_example_runs_every_interface_to_run_batch_fitness(capsys):
    """examples/rl_random_and_evolved.py: each evolved line prints run_batch's fitness (docs/rl.md)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "rl_random_and_evolved.py"
    spec = importlib.util.spec_from_file_location("rl_example", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.main(["--duration", "1", "--episodes", "2", "--seed", "3"])
    out = capsys.readouterr().out
    want = out.splitlines()[0].split(":")[-1].strip()
    evolved_lines = [line for line in out.splitlines() if "evolved" in line]
    assert len(evolved_lines) == 4
    assert want.strip("[]").split()[0] in evolved_lines[0]


def test_the_environments_take_the_mujoco_engine():
    """docs/physics.md: `engine="mujoco"` reaches the step API under each environment, whose
    observations are then those of `SwarmBatch(engine="mujoco")` on the same seed and actions."""
    pytest.importorskip("mujoco")
    task = hs.Task(duration=1.0)
    actions = np.random.default_rng(3).uniform(-1.0, 1.0, (3, task.n_robots, 2))
    batch = SwarmBatch(task, 1, engine="mujoco")
    batch.reset([seed_sequence(7)])
    expected = [batch.step(a[None])[0][0] for a in actions]
    env = SwarmEnv(task, engine="mujoco")
    env.reset(seed=7)
    for a, want in zip(actions, expected, strict=True):
        np.testing.assert_array_equal(env.step(a)[0], want)
    vec = SwarmVectorEnv(1, task, engine="mujoco")
    vec.reset(seed=7)
    np.testing.assert_array_equal(vec.step(actions[0][None])[0][0], expected[0])
    par = SwarmParallelEnv(task, engine="mujoco")
    obs, _ = par.reset(seed=7)
    obs = par.step({f"robot_{i}": actions[0][i] for i in range(task.n_robots)})[0]
    np.testing.assert_array_equal(np.stack([obs[f"robot_{i}"] for i in range(task.n_robots)]), expected[0])
    with pytest.raises(UserError, match="unknown engine"):
        SwarmEnv(task, engine="bullet")
