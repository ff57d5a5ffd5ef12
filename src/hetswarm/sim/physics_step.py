"""The step API under the mujoco engine (docs/physics.md, docs/rl.md): `SwarmBatch(..., engine="mujoco")`.

`SwarmBatch` keeps its episodes in the kernel's `State` and advances them with one kernel call per
control period; under MuJoCo that call is `PhysicsStep.call`: the caller's actions → §3's wheel
commands → MuJoCo's motion (`hetswarm.sim.physics.Physics`, one per episode) → the reference's
sensing (§4) and §6 sums, written into the same `State` fields, so that every other part of
`SwarmBatch` (observations, rewards, info, `result`, `trace`) is the kinematic one's.
"""

from __future__ import annotations

import numpy as np

from hetswarm.errors import UserError
from hetswarm.model.metrics import group_means, order_per_robot
from hetswarm.model.robot import wheel_commands
from hetswarm.model.sensors import neighbours, observe
from hetswarm.model.statistics import statistics_of
from hetswarm.model.task import Task
from hetswarm.sim.physics import THYMIO, Physics, Thymio


class PhysicsStep:
    """E MuJoCo swarms behind a `SwarmBatch`: `reset(st)` at the spawn, `call(st, actions, out, t0, t1)`."""

    def __init__(self, task: Task, n_episodes: int, body: Thymio = THYMIO):
        if statistics_of(task.fitness):
            raise UserError(
                f"the step API's mujoco engine scores §6's light and order; fitness {task.fitness!r} reads "
                "statistics (docs/tasks.md) it does not keep: use the kinematic engine, or run_batch(engine='mujoco')"
            )
        self.task = task
        self.motions = [Physics(task, body) for _ in range(n_episodes)]

    def reset(self, st) -> None:
        """Put each episode's robots at its spawn (the `State` spawned_state made)."""
        for e, motion in enumerate(self.motions):
            motion.reset(np.stack([st.x[e], st.y[e]], axis=1), st.h[e])

    def _sense(self, st, e: int) -> None:
        """§4 inputs, §1 light and §6 φ of episode e's state now, into `st` (the reference's functions)."""
        task = self.task
        pos = np.stack([st.x[e], st.y[e]], axis=1)
        ceil = task.fidelity.light_ceil
        st.inputs[e] = observe(pos, st.h[e], task.field, task.robot, ceil)
        st.light[e] = task.field.light(pos, ceil)
        st.phi[e] = order_per_robot(st.h[e], neighbours(pos, task.robot.sense_range))

    def _add_metrics(self, st, e: int) -> None:
        """§6 of the period just moved: l_t and Φ_t into st.acc, each group's means (`group_means`, as the
        reference's) into st.g_acc and the periods a group had robots into st.g_steps."""
        st.acc[e, 0] += st.light[e].mean()
        st.acc[e, 1] += st.phi[e].mean()
        k = st.g_steps.shape[1]
        present = np.bincount(st.network[e], minlength=k) > 0
        for c, values in enumerate((st.light[e], st.phi[e])):
            st.g_acc[e, present, c] += group_means(values, st.network[e], k)[present]
        st.g_steps[e, present] += 1

    def call(self, st, actions: np.ndarray, out, t0: int, t1: int) -> None:
        """Control periods t0 … t1 − 1 with the held actions (E, N, 2); t0 = t1 senses the state only."""
        params, n_steps = self.task.robot, self.task.n_steps
        for e, motion in enumerate(self.motions):
            if t1 == t0:
                self._sense(st, e)
            for _ in range(t0, t1):
                pos, head = motion.move(*wheel_commands(actions[e], params))
                st.x[e], st.y[e], st.h[e] = pos[:, 0], pos[:, 1], head
                self._sense(st, e)
                self._add_metrics(st, e)
            if t1 == n_steps and t1 > t0:
                out.light[e], out.order[e] = st.acc[e, 0] / n_steps, st.acc[e, 1] / n_steps
                with np.errstate(invalid="ignore", divide="ignore"):  # §6: an empty group's mean is NaN
                    steps = np.where(st.g_steps[e] > 0, st.g_steps[e], np.nan)
                    out.group_light[e], out.group_order[e] = st.g_acc[e, :, 0] / steps, st.g_acc[e, :, 1] / steps
