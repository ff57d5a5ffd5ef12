"""`light-late`: the paper's light fitness over the episode's last minute only (docs/tasks.md).

The paper's fitness (§6) averages the light over the whole episode, so the way to the source counts
as much as being there; this one asks only where the swarm is at the end. Statistic `late_light`:
the mean over the last LATE = 60 s of control periods (the whole episode if it is shorter) of the
swarm's mean light / 255, and of each group's (over those periods in which it has robots). Fitness
`light-late` is the statistic.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from hetswarm.model.fitness import EpisodeMeans, fitness
from hetswarm.model.metrics import G_MAX
from hetswarm.model.statistics.base import Periods, Statistic, add_means, group_mean_values, reference_group_means

NAME = "late_light"
LATE = 60.0  # seconds


def _start(task) -> int:
    return max(0, task.n_steps - int(round(LATE / task.robot.control_dt)))


def constants(task, k: int) -> np.ndarray:
    return np.array([float(k), float(task.n_steps), float(_start(task))])


def width(task, k: int) -> int:
    return 1 + 2 * k


@njit(cache=True)
def add(acc, c, t, x, y, h, network, light, phi):
    if t < c[2]:
        return
    k = int(c[0])
    n = light.shape[0]
    scaled = np.empty(n)
    for i in range(n):
        scaled[i] = light[i] / G_MAX
    add_means(acc, scaled, network, k)


def value(acc: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return acc[:, 0] / (c[1] - c[2]), group_mean_values(acc, int(c[0]), 1)


def reference(periods: Periods, c: np.ndarray) -> tuple[float, np.ndarray]:
    late = periods.light[int(c[2]) :] / G_MAX
    return float(late.mean(axis=1).mean()), reference_group_means(late, periods.network[int(c[2]) :], int(c[0]))


STATISTIC = Statistic(
    NAME, f"the swarm's mean light / 255 over the last {LATE:g} s", constants, width, add, value, reference
)


@fitness("light-late", f"the paper's light fitness over the last {LATE:g} s of the episode only", (NAME,))
def light_late(m: EpisodeMeans) -> tuple[np.ndarray, np.ndarray]:
    return m.statistics[NAME]
