"""Gymnasium environments over the step API (docs/rl.md): one shared policy drives all N robots.

`SwarmEnv` is one episode: observation Box (N, 9) of the §4 inputs, action Box (N, 2) of the §3
outputs (v, w) ∈ [−1, 1], reward the team reward l_t / 255 (the swarm's mean light after the move,
§6, so the return over an episode is T × the light fitness). The task has no terminal state:
`terminated` is always False and `truncated` becomes True at the duration T (a time limit, so a
learner should bootstrap from the final observation). `SwarmVectorEnv` runs E such episodes in
one `SwarmBatch`, with Gymnasium's next-step autoreset.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hetswarm import limits
from hetswarm.envs.common import (
    RENDER_FPS,
    RENDER_MODES,
    EpisodeSeeds,
    configure,
    pictures,
    swarm_spaces,
)
from hetswarm.errors import UserError
from hetswarm.model.task import Task
from hetswarm.sim.step import SwarmBatch

# per-step info keys: per robot (N,) or per group (K,) arrays, or one number per episode
_INFO = ("order", "group_light", "group_order", "light", "phi", "network")


class SwarmEnv(gym.Env):
    """One hetswarm episode as a Gymnasium environment (`gymnasium.make("hetswarm/Swarm-v0")`).

    `task`: a `hetswarm.Task`, or its settings as keywords (duration=60.0, counts=(10, 10), arena=…);
    default the paper's task (600 s, 20 robots). `dtype` of observations and actions: float64 (the
    kernel's own numbers) or float32. `clip_actions`: clip actions outside [−1, 1] instead of refusing
    them. `render_mode="rgb_array"`: `render()` gives the video's picture of the frame now.
    `engine="mujoco"`: the robots are MuJoCo's rigid bodies instead of §3's kinematics (docs/physics.md).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS}

    def __init__(
        self,
        task: Task | None = None,
        *,
        render_mode: str | None = None,
        render_size: int = 720,
        clip_actions: bool = False,
        dtype=np.float64,
        engine: str = "kernel",
        **settings,
    ):
        configure(self, task, settings, render_mode, render_size, dtype)
        self.observation_space, self.action_space = swarm_spaces(self.task, dtype)
        # one episode is little work per step: one thread spares the cost of waking a second
        self.batch = SwarmBatch(
            self.task, 1, clip_actions=clip_actions, record=render_mode is not None, threads=1, engine=engine
        )
        self._seeds = EpisodeSeeds()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """A new episode: with `seed`, the episode of `run_batch(..., seeds=[seed])`; without, the next of the chain."""
        super().reset(seed=seed)
        obs, info = self.batch.reset([self._seeds.next(seed)])
        return self._obs(obs), _one(info, 0)

    def step(self, action):
        a = action if isinstance(action, np.ndarray) else np.asarray(action)
        if a.shape != self.action_space.shape:
            raise UserError(f"action must have shape {self.action_space.shape} (robots, (v, w)), got {a.shape}")
        obs, rewards, _, truncated, info = self.batch.step(a[None])
        one = _one(info, 0)
        one["robot_rewards"] = rewards[0]
        if truncated[0]:
            one["episode_result"] = _result(self.batch, 0)
        return self._obs(obs), float(info["team_reward"][0]), False, bool(truncated[0]), one

    def render(self):
        if self.render_mode is None:
            return None
        return pictures(self.batch, self.render_size, [0])[0]

    def _obs(self, obs):
        return obs[0].astype(self.dtype, copy=False)


class SwarmVectorEnv(VectorEnv):
    """E hetswarm episodes stepped together by the batched kernel (`gymnasium.make_vec("hetswarm/Swarm-v0", E)`).

    Observations (E, N, 9), actions (E, N, 2), rewards (E,) the team rewards. All episodes last
    T control periods, so all end together; the step after they end resets every episode (next-step
    autoreset) and ignores its actions. `reset(seed=s)` seeds episode i with s + i, as
    `gymnasium.vector.SyncVectorEnv` of `SwarmEnv`s does, and each episode then runs the same seed
    chain as that `SwarmEnv` (docs/rl.md). `threads`: numba threads per step (default 1, see `SwarmBatch`).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": RENDER_FPS, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self,
        num_envs: int = 1,
        task: Task | None = None,
        *,
        render_mode: str | None = None,
        render_size: int = 720,
        clip_actions: bool = False,
        dtype=np.float64,
        threads: int | None = 1,
        engine: str = "kernel",
        **settings,
    ):
        limits.check_count("num_envs", num_envs, 1, limits.MAX_EPISODES)
        configure(self, task, settings, render_mode, render_size, dtype)
        self.num_envs = int(num_envs)
        self.single_observation_space, self.single_action_space = swarm_spaces(self.task, dtype)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.batch = SwarmBatch(
            self.task,
            self.num_envs,
            clip_actions=clip_actions,
            record=render_mode is not None,
            threads=threads,
            engine=engine,
        )
        self._seeds = [EpisodeSeeds() for _ in range(self.num_envs)]
        self._ended = False

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]  # SyncVectorEnv's rule
        else:
            seeds = list(seed) if isinstance(seed, (list, tuple)) else None
            if seeds is None or len(seeds) != self.num_envs:
                raise UserError(
                    f"seed must be None, an integer or a list of {self.num_envs} seeds, got {limits.shown(seed)}"
                )
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seeds[0])
        obs, info = self.batch.reset([chain.next(s) for chain, s in zip(self._seeds, seeds)])
        self._ended = False
        return self._obs(obs), self._infos(info)

    def step(self, actions):
        if self._ended:  # next-step autoreset: these actions are not used
            obs, info = self.batch.reset([chain.next() for chain in self._seeds])
            self._ended = False
            zeros = np.zeros(self.num_envs, dtype=bool)
            return self._obs(obs), np.zeros(self.num_envs), zeros, zeros.copy(), self._infos(info)
        obs, rewards, terminated, truncated, info = self.batch.step(actions)
        infos = self._infos(info)
        infos["robot_rewards"], infos["_robot_rewards"] = rewards, np.ones(self.num_envs, dtype=bool)
        self._ended = bool(truncated.all())
        if self._ended:
            infos["episode_result"] = {
                name: getattr(self.batch.result(), name)
                for name in ("fitness", "group_fitness", "order", "group_order")
            }
            infos["_episode_result"] = np.ones(self.num_envs, dtype=bool)
        return self._obs(obs), info["team_reward"], terminated, truncated, infos

    def render(self):
        """The picture of every episode now, as the videos draw it (a tuple of (size, size, 3) arrays)."""
        if self.render_mode is None:
            return None
        return tuple(pictures(self.batch, self.render_size, range(self.num_envs)))

    def _obs(self, obs):
        return obs.astype(self.dtype, copy=False)

    def _infos(self, info: dict) -> dict:
        """Gymnasium's vector info: each key's values per episode, and a `_key` mask (all True)."""
        out = {"t": np.full(self.num_envs, info["t"])}
        out.update({key: info[key] for key in _INFO})
        mask = np.ones(self.num_envs, dtype=bool)
        out.update({f"_{key}": mask.copy() for key in list(out)})
        return out


def _one(info: dict, e: int) -> dict:
    """Episode e's part of the step API's info."""
    return {"t": info["t"], **{key: info[key][e] for key in _INFO}}


def _result(batch: SwarmBatch, e: int) -> dict:
    """Episode e's §6 means at its end (run_batch's numbers): fitness, group fitness, order, group order."""
    res = batch.result()
    return {
        "fitness": float(res.fitness[e]),
        "group_fitness": res.group_fitness[e].copy(),
        "order": float(res.order[e]),
        "group_order": res.group_order[e].copy(),
    }
