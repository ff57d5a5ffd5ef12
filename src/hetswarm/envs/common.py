"""What the Gymnasium and PettingZoo environments share: the task from keywords, episode seeds, spaces, pictures.

Seeds (§9): `reset(seed=s)` makes s the episode's own seed, so the episode is `run_batch`'s for
seeds=[s]; each later `reset()` without a seed takes the next child of s, (s, 1), (s, 2), …, and a
first reset without any seed draws fresh entropy (a new SeedSequence, never numpy's global RNG).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.model.task import Task, even_counts
from hetswarm.seeds import seed_sequence
from hetswarm.sim.step import N_ACTIONS, SwarmBatch, observation_bounds

RENDER_MODES = ("rgb_array",)
RENDER_FPS = 10  # one frame per control period of 0.1 s (§3)
DTYPES = (np.float64, np.float32)


def make_task(task: Task | None, settings: dict) -> Task:
    """The environment's task: `task`, or a Task of the keyword settings (duration=10.0, counts=(10, 10), …)."""
    if task is not None and settings:
        raise UserError(f"give either a Task or task settings, not both (got task and {', '.join(settings)})")
    if task is not None:
        if not isinstance(task, Task):
            raise UserError(f"task must be a hetswarm Task, got {limits.shown(task)}")
        return task
    valid = [f.name for f in dataclasses.fields(Task)]
    unknown = sorted(set(settings) - set(valid))
    if unknown:
        raise UserError(f"unknown environment setting {unknown[0]!r}; valid: {', '.join(valid)}")
    if "counts" in settings and "n_robots" not in settings:  # §5: the counts fix N
        settings = {**settings, "n_robots": sum(settings["counts"])}
    elif "n_robots" in settings and "counts" not in settings:  # the paper's two groups, split evenly
        n = settings["n_robots"]
        settings = {**settings, "counts": even_counts(n) if isinstance(n, int) and n >= 2 else (n,)}
    return Task(**settings)


def check_dtype(dtype) -> type:
    if dtype not in DTYPES:
        raise UserError(f"dtype must be numpy.float64 or numpy.float32, got {limits.shown(dtype)}")
    return dtype


def check_render_mode(render_mode) -> str | None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise UserError(f"unknown render_mode {render_mode!r}; valid: {', '.join(RENDER_MODES)} or None")
    return render_mode


def spaces(task: Task, dtype):
    """(observation, action) Box spaces of one robot: (9,) §4 inputs and (2,) §3 outputs in [−1, 1]."""
    from gymnasium.spaces import Box

    low, high = observation_bounds(task)
    return Box(low.astype(dtype), high.astype(dtype), dtype=dtype), Box(-1.0, 1.0, (N_ACTIONS,), dtype=dtype)


def configure(env, task: Task | None, settings: dict, render_mode, render_size, dtype) -> None:
    """What every environment checks the same way, set on `env`: task, render_mode, render_size, dtype."""
    env.task = make_task(task, settings)
    env.render_mode = check_render_mode(render_mode)
    env.render_size = check_size(render_size)
    env.dtype = check_dtype(dtype)


def swarm_spaces(task: Task, dtype):
    """(observation, action) Box spaces of the whole swarm: (N, 9) and (N, 2), one robot's bounds per row."""
    from gymnasium.spaces import Box

    one_obs, _ = spaces(task, dtype)
    n = task.n_robots
    observations = Box(np.tile(one_obs.low, (n, 1)), np.tile(one_obs.high, (n, 1)), dtype=dtype)
    return observations, Box(-1.0, 1.0, (n, N_ACTIONS), dtype=dtype)


class EpisodeSeeds:
    """The seed chain of one environment (see the module docstring)."""

    def __init__(self):
        self.root: np.random.SeedSequence | None = None
        self.count = 0

    def next(self, seed=None) -> np.random.SeedSequence:
        if seed is not None:
            self.root, self.count = seed_sequence(seed), 0  # a bad seed: one UserError
            return self.root
        if self.root is None:
            self.root, self.count = np.random.SeedSequence(), 0
            return self.root
        self.count += 1
        return seed_sequence(self.root, self.count)


def pictures(batch: SwarmBatch, size: int, episodes) -> list[np.ndarray]:
    """The current frame of some episodes, as the videos draw it (report.video.frame_image)."""
    from hetswarm.report.frames import episode_view
    from hetswarm.report.video import frame_image

    trace = batch.trace()
    out = []
    for e in episodes:
        view = episode_view(trace, e)
        out.append(frame_image(view, len(view.time) - 1, size))
    return out


def check_size(size) -> int:
    limits.check_count("render_size", size, 32, 4096, "pixels of the square picture")
    return int(size)
