"""The PettingZoo environment (docs/rl.md): one agent per robot, all acting at once.

Agents `robot_0` … `robot_{N−1}` in the robot index order of §5 (so the first n_1 are group 0). Each
observes its own (9,) §4 inputs and sends its (2,) §3 outputs (v, w) ∈ [−1, 1]. Its reward is its own
light / 255 after the move (§6), or the team reward l_t / 255 with `shared_reward=True`; its info
holds its group (§5), the network it expresses, its light and φ, its group's light / 255 and
order, and the swarm's team reward and Φ_t. The episode truncates every agent at the duration T (`agents` is then empty); nothing
terminates. Seeds as in `SwarmEnv` (hetswarm.envs.common).
"""

from __future__ import annotations

import numpy as np
from gymnasium.spaces import Box
from pettingzoo import ParallelEnv

from hetswarm.envs.common import (
    RENDER_FPS,
    RENDER_MODES,
    EpisodeSeeds,
    configure,
    pictures,
    spaces,
)
from hetswarm.errors import UserError
from hetswarm.model.task import Task
from hetswarm.sim.step import SwarmBatch


class SwarmParallelEnv(ParallelEnv):
    """One hetswarm episode with one PettingZoo agent per robot (build it with `parallel_env`)."""

    metadata = {
        "name": "hetswarm_swarm_v0",
        "render_modes": list(RENDER_MODES),
        "render_fps": RENDER_FPS,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        task: Task | None = None,
        *,
        render_mode: str | None = None,
        render_size: int = 720,
        shared_reward: bool = False,
        clip_actions: bool = False,
        dtype=np.float64,
        engine: str = "kernel",
        **settings,
    ):
        configure(self, task, settings, render_mode, render_size, dtype)
        self.shared_reward = bool(shared_reward)
        n = self.task.n_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents: list[str] = []
        obs_space, act_space = spaces(self.task, dtype)
        # one space object per agent, the same one on every call (PettingZoo's seeding relies on it)
        self.observation_spaces = {a: Box(obs_space.low, obs_space.high, dtype=dtype) for a in self.possible_agents}
        self.action_spaces = {a: Box(-1.0, 1.0, (2,), dtype=dtype) for a in self.possible_agents}
        low = np.array([-np.inf, -np.inf, -np.pi])
        self.state_space = Box(np.tile(low, (n, 1)), np.tile(-low, (n, 1)), dtype=np.float64)
        self._groups = [int(g) for g in self.task.groups]
        self.batch = SwarmBatch(
            self.task, 1, clip_actions=clip_actions, record=render_mode is not None, threads=1, engine=engine
        )
        self._seeds = EpisodeSeeds()
        self._actions = np.zeros((1, n, 2))

    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, info = self.batch.reset([self._seeds.next(seed)])
        self.agents = list(self.possible_agents)
        return self._observations(obs), self._infos(info)

    def step(self, actions: dict):
        if not self.agents:
            raise UserError("the episode is over (or has not begun): call reset() before step()")
        if not isinstance(actions, dict):
            raise UserError(f"actions must be a dict of agent name → (v, w), got {type(actions).__name__}")
        unknown = set(actions) - set(self.possible_agents)
        if unknown:
            raise UserError(
                f"unknown agent {sorted(unknown, key=str)[0]!r}; agents are robot_0 … robot_{len(self.agents) - 1}"
            )
        buf = self._actions
        for i, agent in enumerate(self.possible_agents):
            if agent not in actions:
                raise UserError(f"no action for {agent}: every robot acts each control period")
            a = np.asarray(actions[agent])
            if a.shape != (2,) or a.dtype.kind not in "fiu":
                raise UserError(f"the action of {agent} must be 2 real numbers (v, w), got {a.dtype} {a.shape}")
            buf[0, i] = a  # finite and in [−1, 1]: checked by the step API
        obs, rewards, _, truncated, info = self.batch.step(buf)
        team = float(info["team_reward"][0])
        ended = bool(truncated[0])
        agents = self.possible_agents
        reward = dict.fromkeys(agents, team) if self.shared_reward else dict(zip(agents, rewards[0].tolist()))
        infos = self._infos(info)
        if ended:
            res = self.batch.result()
            for agent in agents:
                infos[agent]["episode_fitness"] = float(res.fitness[0])
            self.agents = []
        return (
            self._observations(obs),
            reward,
            dict.fromkeys(agents, False),
            dict.fromkeys(agents, ended),
            infos,
        )

    def state(self) -> np.ndarray:
        """(N, 3) the swarm's state now: each robot's x, y (metres) and heading (radians)."""
        return np.concatenate([self.batch.positions[0], self.batch.headings[0][:, None]], axis=1)

    def render(self):
        if self.render_mode is None:
            return None
        return pictures(self.batch, self.render_size, [0])[0]

    def close(self):
        pass

    def _observations(self, obs) -> dict:
        rows = obs[0].astype(self.dtype, copy=False)
        return {agent: rows[i] for i, agent in enumerate(self.possible_agents)}

    def _infos(self, info) -> dict:
        team, order = float(info["team_reward"][0]), float(info["order"][0])
        light, phi, network = info["light"][0].tolist(), info["phi"][0].tolist(), info["network"][0].tolist()
        group_light, group_order = info["group_light"][0].tolist(), info["group_order"][0].tolist()
        return {
            agent: {
                "group": self._groups[i],
                "network": network[i],
                "light": light[i],
                "phi": phi[i],
                "team_reward": team,
                "order": order,
                "group_light": group_light[network[i]],  # §6: its group's mean light / 255 and order
                "group_order": group_order[network[i]],
            }
            for i, agent in enumerate(self.possible_agents)
        }


def parallel_env(task: Task | None = None, **kwargs) -> SwarmParallelEnv:
    """The PettingZoo `ParallelEnv` of a hetswarm task (keywords as `SwarmParallelEnv`)."""
    return SwarmParallelEnv(task, **kwargs)
