"""The batched step API (docs/rl.md): E episodes of one task, advanced one control period per `step`.

Arrays in, arrays out, batch first, no per-robot Python: `reset(seeds)` → observations (E, N, 9),
the inputs of SPEC §4; `step(actions)` with actions (E, N, 2), the outputs (v, w) ∈ [−1, 1]² of §3
→ observations, per-robot rewards (E, N), terminated, truncated (E,) and an info dict. The dynamics
are `run_batch`'s own: the kernel's `_episode` compiled once more with an act step that copies in the
given outputs (`kernel.step_kernel`), run for one control period over all episodes in parallel, so
sense, wheels, arcs, collisions and the §6 sums are the same code. Spawns come from the episode
seeds exactly as in `run_batch` (§2, §9); an evolved controller's actions reproduce its results
(tests/test_rl_step.py). docs/rl.md describes the API; `hetswarm.envs` wraps it for Gymnasium and
PettingZoo.
"""

from __future__ import annotations

from types import SimpleNamespace

import numba
import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.model import statistics
from hetswarm.model.fitness import EpisodeMeans, fitness_function
from hetswarm.model.metrics import G_MAX
from hetswarm.model.sensors import N_INPUTS
from hetswarm.model.task import Task
from hetswarm.seeds import seed_sequence
from hetswarm.sim.batch import BatchResult, _trace_arrays, initial_states, task_world
from hetswarm.sim.kernel import Means, Switching, Trace, spawned_state, step_kernel

N_ACTIONS = 2  # (v, w), §3


def observation_bounds(task: Task) -> tuple[np.ndarray, np.ndarray]:
    """(9,) low and high of the §4 inputs: d − 1 ∈ [−1, max(range, 2.01) − 1], θ/π ∈ [−1, 1], ℓ/127.5 − 1 ∈ [−1, 1]."""
    far = max(task.robot.sense_range, task.robot.empty_distance) - 1.0
    return np.full(N_INPUTS, -1.0), np.array([far] * 4 + [1.0] * 5)


class SwarmBatch:
    """E episodes of `task` stepped together (docs/rl.md).

    `n_networks`: how many networks a robot can express, the groups of the §6 per-group metrics
    (default the task's K; 2 for the adaptive controller of §8.4, whose choice the caller passes to
    `step` as `network`). `clip_actions`: clip actions outside [−1, 1] instead of refusing them.
    `copy`: return new arrays every call (False: views of buffers the next call overwrites).
    `record`: keep every frame, for `trace()` and the environments' pictures (E × T × N memory).
    `threads`: numba threads of each step (default 1; None: numba's setting, all cores). One control
    period is little work per call, and each call's threads must all be scheduled before it ends: on
    an idle machine two threads double the throughput, on a busy one (an RL learner's own threads
    beside it) they can lose several times over, while one thread holds (docs/rl.md).
    `engine`: "kernel" (§3's kinematics, the default) or "mujoco" (MuJoCo's rigid bodies, one swarm
    per episode in this process: `hetswarm.sim.physics_step`, docs/physics.md).
    """

    def __init__(
        self,
        task: Task,
        n_episodes: int,
        *,
        n_networks: int | None = None,
        clip_actions: bool = False,
        copy: bool = True,
        record: bool = False,
        threads: int | None = 1,
        neighbours: str = "auto",
        engine: str = "kernel",
    ):
        if not isinstance(task, Task):
            raise UserError(f"a SwarmBatch needs a hetswarm Task, got {limits.shown(task)}")
        limits.check_count("episodes in a batch", n_episodes, 1, limits.MAX_EPISODES)
        k = task.n_groups if n_networks is None else n_networks
        limits.check_count("number of networks", k, max(1, int(task.groups.max()) + 1), limits.MAX_GROUPS)
        self.task, self.n_episodes, self.n_robots, self.n_networks = task, int(n_episodes), task.n_robots, int(k)
        self.n_steps = task.n_steps
        self.clip_actions, self.copy, self.record = bool(clip_actions), bool(copy), bool(record)
        if threads is not None:
            limits.check_count("numba threads", threads, 1, numba.config.NUMBA_NUM_THREADS)
        self.threads = threads
        e, n = self.n_episodes, self.n_robots
        if self.record:
            limits.check_memory(
                f"the recorded frames of {e:,} episodes × {n:,} robots × {self.n_steps:,} control periods",
                limits.trace_bytes(e, n, self.n_steps, 1, k),
            )
        self._stats = statistics.layout(task, k)  # what the fitness reads beside §6's means (docs/tasks.md)
        self._world = task_world(task, 0, neighbours, self._stats)  # no hidden units: the act step has no network
        self._kernel = step_kernel(self._stats.stats)
        self._fitness_so_far = np.zeros(e)  # F of the periods so far, for the team reward (`_team_reward`)
        self._actions = np.zeros((e, n, N_ACTIONS))
        self._scratch = np.empty((e, n, N_ACTIONS))
        self._ctrl = (self._actions,)
        self._sw = Switching(np.zeros(0), np.ones(1), 0, np.zeros((e, 0, n)))  # §8.4 from outside, never inside
        self._tr = Trace(0, np.zeros((0, 0, n, 2), np.float32), *_no_frames(n, k))
        self._out = Means(np.empty(e), np.empty(e), np.empty((e, k)), np.empty((e, k)))
        members = task.groups[:, None] == np.arange(k)
        with np.errstate(invalid="ignore", divide="ignore"):  # §6: an empty group's mean is NaN
            self._group_weights = members / members.sum(axis=0)
        self._st = None
        if engine not in ("kernel", "kinematic", "mujoco"):
            raise UserError(f"unknown engine {limits.shown(engine)}; valid: kernel (kinematic), mujoco")
        self._physics = None
        if engine == "mujoco":
            from hetswarm.sim.physics_step import PhysicsStep

            self._physics = PhysicsStep(task, e)
        self._network_given = False
        self.t = 0
        self.seeds: list[np.random.SeedSequence] = []

    # ---- the episode's state ------------------------------------------------------------------
    def reset(self, seeds) -> tuple[np.ndarray, dict]:
        """Spawn one episode per seed (ints or SeedSequences, §9) → observations (E, N, 9), info."""
        if isinstance(seeds, (str, bytes)) or not hasattr(seeds, "__len__"):
            raise UserError(f"seeds must be a list of {self.n_episodes} episode seeds, got {limits.shown(seeds)}")
        if len(seeds) != self.n_episodes:
            raise UserError(f"reset needs one seed per episode: {self.n_episodes} seeds, got {len(seeds)}")
        self.seeds = [seed_sequence(s) for s in seeds]  # a bad seed: one UserError naming it
        pos0, head0 = initial_states(self.task, self.seeds)
        self._st = spawned_state(pos0, head0, self.task.groups, self.n_networks, self._stats.width)
        if self._physics is not None:
            self._physics.reset(self._st)
        self._fitness_so_far = np.zeros(self.n_episodes)
        self._network_given = False
        self.t = 0
        self._call(0, 0)  # senses the spawn: the inputs of step 0
        if self.record:
            e, n, steps, k = self.n_episodes, self.n_robots, self.n_steps, self.n_networks
            self._frames = SimpleNamespace(
                pos=np.zeros((e, steps + 1, n, 2), np.float32),
                head=np.zeros((e, steps + 1, n), np.float32),
                network=np.zeros((e, steps + 1, n), np.int8),
                light=np.zeros((e, steps + 1, n), np.float32),
                lt=np.zeros((e, steps, k + 1), np.float32),
                phi=np.zeros((e, steps, k + 1), np.float32),
            )
            self._keep_frame(None)
        return self._observation(), self._info()

    def step(self, actions, network=None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """One control period (§6: sense → act → move → metrics) of every episode.

        actions (E, N, 2): each robot's (v, w) ∈ [−1, 1] (§3). network (E, N) ints, optional: the
        network each robot expresses this period, its group in the §6 metrics (the adaptive
        controller's choice, §8.4); by default each robot's own group (§5), or the last one given.
        Returns observations (E, N, 9), rewards (E, N) = light / 255 under the paper's fitness (the
        team reward otherwise, docs/rl.md), terminated (E,) (never: the task has no terminal state),
        truncated (E,) (at the duration T), info (see `_info`).
        """
        st = self._st
        if st is None:
            raise UserError("step before reset: call reset(seeds) first")
        if self.t >= self.n_steps:
            raise UserError(
                f"the episodes ended at control period {self.n_steps} ({self.task.duration:g} s); "
                "call reset(seeds) before stepping again"
            )
        self._take_actions(actions)
        if network is not None:
            st.network[...] = self._check_network(network)
            self._network_given = True
        self._call(self.t, self.t + 1)
        self.t += 1
        obs, info = self._observation(), self._info()
        if self.record:
            self._keep_frame(info)  # the frame's metrics are this step's info: computed once
        if self.task.fitness == "light":
            rewards = info["light"] / G_MAX  # the robot's own light, in [0, 1] (§6)
        else:  # a group-level fitness: every robot gets the swarm's reward
            rewards = np.repeat(info["team_reward"][:, None], self.n_robots, axis=1)
        terminated = np.zeros(self.n_episodes, dtype=bool)
        truncated = np.full(self.n_episodes, self.t == self.n_steps)
        return obs, rewards, terminated, truncated, info

    def result(self) -> BatchResult:
        """The episodes' §6 means as `run_batch` gives them (fitness by the task's fitness function), at t = T."""
        if self._st is None or self.t < self.n_steps:
            raise UserError(
                f"the episodes are at control period {self.t} of {self.n_steps}: their §6 means exist at the end"
            )
        out = self._out
        means = EpisodeMeans(
            out.light.copy(),
            out.order.copy(),
            out.group_light.copy(),
            out.group_order.copy(),
            self._stats.values(self._st.stats),
        )
        return BatchResult.of(self.task, means)

    def _team_reward(self, light: np.ndarray) -> np.ndarray:
        """(E,) the swarm's reward of the period just done: l_t / 255 under the paper's light fitness;
        under any other, T · (F_t − F_{t−1}) with F_t the fitness of the periods so far (F_0 = 0),
        so that over an episode the rewards add up to T × the fitness, as the light's do."""
        if self.task.fitness == "light":
            return light.mean(axis=1) / G_MAX  # l_t / 255: the swarm's mean (§6)
        if self.t == 0:
            return np.zeros(self.n_episodes)
        st = self._st
        with np.errstate(invalid="ignore", divide="ignore"):  # a group not yet seen: NaN (§6)
            means = EpisodeMeans(
                st.acc[:, 0] / self.n_steps,
                st.acc[:, 1] / self.n_steps,
                st.g_acc[:, :, 0] / st.g_steps,
                st.g_acc[:, :, 1] / st.g_steps,
                self._stats.values(st.stats),
            )
        now = fitness_function(self.task.fitness).of(means)[0]
        reward = self.n_steps * (now - self._fitness_so_far)
        self._fitness_so_far = now
        return reward

    def trace(self) -> dict[str, np.ndarray]:
        """The frames so far in `run_batch`'s trace format (§6: one frame per control period), for
        `save_trace`, the viewer and the videos; needs `record=True`."""
        if not self.record or self._st is None:
            raise UserError("trace() needs a SwarmBatch made with record=True, after reset")
        f, t = self._frames, self.t
        done = self.t == self.n_steps
        nan = np.full(self.n_episodes, np.nan)
        res = self.result() if done else SimpleNamespace(fitness=nan, group_fitness=np.full((len(nan), 1), np.nan))
        return _trace_arrays(
            self.task,
            True if self._network_given else None,  # `adaptive`: the caller chose the networks
            1,
            res,
            f.pos[:, : t + 1],
            f.head[:, : t + 1],
            f.network[:, : t + 1],
            f.light[:, : t + 1],
            f.lt[:, :t],
            f.phi[:, :t],
        )

    @property
    def positions(self) -> np.ndarray:
        """(E, N, 2) positions now, metres (a copy)."""
        self._started()
        return np.stack([self._st.x, self._st.y], axis=-1)

    @property
    def headings(self) -> np.ndarray:
        """(E, N) headings now, radians in [−π, π) (a copy)."""
        self._started()
        return self._st.h.copy()

    # ---- inside -------------------------------------------------------------------------------
    def _call(self, t0: int, t1: int) -> None:
        if self._physics is not None:  # MuJoCo moves the robots; the same State, sums and outputs
            self._physics.call(self._st, self._actions, self._out, t0, t1)
            return
        if self.threads is None:
            self._kernel(self._ctrl, self._world, self._st, self._sw, self._tr, self._out, t0, t1)
            return
        before = numba.get_num_threads()
        numba.set_num_threads(self.threads)
        try:
            self._kernel(self._ctrl, self._world, self._st, self._sw, self._tr, self._out, t0, t1)
        finally:
            numba.set_num_threads(before)

    def _started(self) -> None:
        if self._st is None:
            raise UserError("the episodes have not started: call reset(seeds) first")

    def _take_actions(self, actions) -> None:
        """Check (v, w) in NumPy and copy them into the kernel's buffer: nothing bad reaches numba."""
        a = actions if isinstance(actions, np.ndarray) else np.asarray(actions)
        if a.shape != self._actions.shape:
            raise UserError(f"actions must have shape {self._actions.shape} (episodes, robots, (v, w)), got {a.shape}")
        if a.dtype.kind not in "fiu":
            raise UserError(f"actions must be real numbers, got dtype {a.dtype}")
        buf = self._actions
        np.copyto(buf, a, casting="unsafe")
        top = np.abs(buf, out=self._scratch).max()
        if top <= 1.0:
            return
        bad = ~np.isfinite(buf)
        if bad.any():
            e, i, c = np.argwhere(bad)[0]
            raise UserError(f"actions hold NaN or infinite values (first at episode {e}, robot {i}: {buf[e, i, c]})")
        if self.clip_actions:
            np.clip(buf, -1.0, 1.0, out=buf)
            return
        e, i, c = np.argwhere(np.abs(buf) > 1.0)[0]
        raise UserError(
            f"actions must lie in [-1, 1] (§3 outputs (v, w)); got {buf[e, i, c]:g} at episode {e}, robot {i} "
            "(clip them, or make the environment with clip_actions=True)"
        )

    def _check_network(self, network) -> np.ndarray:
        net = np.asarray(network)
        want = (self.n_episodes, self.n_robots)
        if net.shape != want or net.dtype.kind not in "iu":
            raise UserError(f"network must be integers of shape {want}, got {net.dtype} {net.shape}")
        if net.min() < 0 or net.max() >= self.n_networks:
            raise UserError(f"network holds indices outside 0 … {self.n_networks - 1}")
        return net

    def _observation(self) -> np.ndarray:
        return self._st.inputs.copy() if self.copy else self._st.inputs

    def _info(self) -> dict:
        """Φ_t, l_t and the per-group metrics of the state now (§6), and what the caller may need."""
        st = self._st
        light = st.light.copy()
        phi = st.phi.copy()
        if self._network_given:  # the caller's networks: each episode's groups of its own
            members = st.network[:, :, None] == np.arange(self.n_networks)
            counts = members.sum(axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                group_light = np.einsum("en,enk->ek", light, members) / counts
                group_order = np.einsum("en,enk->ek", phi, members) / counts
        else:
            group_light, group_order = light @ self._group_weights, phi @ self._group_weights
        return {
            "t": self.t,
            "team_reward": self._team_reward(light),
            "order": phi.mean(axis=1),  # Φ_t (§6)
            "group_light": group_light / G_MAX,
            "group_order": group_order,
            "light": light,  # G at each robot's cell, 0–255 (§1): what the regulator reads (§8.4)
            "phi": phi,  # φ_n (§6)
            "network": st.network.copy(),
        }

    def _keep_frame(self, info: dict | None) -> None:
        """Record the state now as frame t; `info` (this step's `_info`) gives the metrics of period t − 1."""
        f, st, t = self._frames, self._st, self.t
        f.pos[:, t, :, 0] = st.x
        f.pos[:, t, :, 1] = st.y
        f.head[:, t] = st.h
        f.network[:, t] = st.network
        f.light[:, t] = st.light
        if t > 0:
            f.lt[:, t - 1, 0] = (
                info["light"].mean(axis=1) / G_MAX * G_MAX
            )  # l_t, as the team reward of `light` rounds it
            f.lt[:, t - 1, 1:] = info["group_light"] * G_MAX
            f.phi[:, t - 1, 0] = info["order"]
            f.phi[:, t - 1, 1:] = info["group_order"]


def _no_frames(n: int, k: int) -> tuple:
    """The rest of an empty `Trace` (tr.every = 0: the kernel records nothing)."""
    return (
        np.zeros((0, 0, n), np.float32),
        np.zeros((0, 0, n), np.int8),
        np.zeros((0, 0, n), np.float32),
        np.zeros((0, 0, k + 1), np.float32),
        np.zeros((0, 0, k + 1), np.float32),
    )
