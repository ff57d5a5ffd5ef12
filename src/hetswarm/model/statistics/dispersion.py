"""`dispersion`: the robots spread out without losing contact (docs/tasks.md).

The dispersion task of swarm robotics (e.g. Howard, Matarić and Sukhatme 2002; McLurkin and Smith
2004): each robot keeps its neighbours as far as it can while still sensing one. Statistic
`nearest_neighbour`: each period, the mean over robots of the distance to the nearest other robot,
capped at the sensing range R (§4, 2 m) and divided by it, so 1 when every robot's nearest
neighbour is at R or beyond, and losing contact earns nothing more; per group, the mean over the
group's robots (their nearest neighbour may be of any group). Fitness `dispersion` is the statistic.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hetswarm.model.fitness import EpisodeMeans, fitness
from hetswarm.model.statistics.base import Periods, Statistic, add_means, group_mean_values, reference_group_means

NAME = "nearest_neighbour"


def constants(task, k: int) -> np.ndarray:
    return np.array([float(k), task.robot.sense_range, float(task.n_steps)])


def width(task, k: int) -> int:
    return 1 + 2 * k


@njit(cache=True)
def _spacing(x, y, i, reach):
    """min(distance from robot i to its nearest other robot, reach) / reach."""
    nearest = reach * reach
    for j in range(x.shape[0]):
        if j != i:
            dx = x[j] - x[i]
            dy = y[j] - y[i]
            nearest = min(nearest, dx * dx + dy * dy)
    return math.sqrt(nearest) / reach


@njit(cache=True)
def add(acc, c, t, x, y, h, network, light, phi):
    k = int(c[0])
    reach = c[1]
    n = x.shape[0]
    spacing = np.empty(n)
    for i in range(n):
        spacing[i] = _spacing(x, y, i, reach)
    add_means(acc, spacing, network, k)


def value(acc: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return acc[:, 0] / c[2], group_mean_values(acc, int(c[0]), 1)


def reference(periods: Periods, c: np.ndarray) -> tuple[float, np.ndarray]:
    p = periods.positions  # (T, N, 2)
    d = np.sqrt(((p[:, :, None, :] - p[:, None, :, :]) ** 2).sum(axis=3))  # (T, N, N)
    n = p.shape[1]
    d[:, np.arange(n), np.arange(n)] = np.inf  # a robot is not its own neighbour
    spacing = np.minimum(d.min(axis=2), c[1]) / c[1]  # (T, N)
    return float(spacing.mean(axis=1).mean()), reference_group_means(spacing, periods.network, int(c[0]))


STATISTIC = Statistic(
    NAME,
    "mean distance to the nearest other robot, capped at the sensing range, / the range",
    constants,
    width,
    add,
    value,
    reference,
)


@fitness(
    "dispersion",
    "the robots spread without losing contact: mean nearest-neighbour distance up to the sensing range",
    (NAME,),
)
def dispersion(m: EpisodeMeans) -> tuple[np.ndarray, np.ndarray]:
    return m.statistics[NAME]
