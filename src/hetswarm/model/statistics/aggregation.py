"""`aggregation`: the swarm gathers, anywhere (docs/tasks.md).

The classic aggregation task of swarm robotics (e.g. Gauci et al. 2014, who score the spread of the
robots about their centroid). Statistic `centroid_distance`: each period, the mean distance of the
robots to the swarm's centroid, in sensing ranges (§4, 2 m); per group, the mean over the group's
robots, still to the centroid of the whole swarm. Fitness `aggregation` = 1 / (1 + d̄), d̄ the
statistic's mean over the episode: 1 when every robot is at the centroid, ½ when the robots lie one
sensing range from it on average.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hetswarm.model.fitness import EpisodeMeans, fitness
from hetswarm.model.statistics.base import Periods, Statistic, add_means, group_mean_values, reference_group_means

NAME = "centroid_distance"


def constants(task, k: int) -> np.ndarray:
    return np.array([float(k), task.robot.sense_range, float(task.n_steps)])


def width(task, k: int) -> int:
    return 1 + 2 * k  # the swarm's sum over periods, then each group's sum and its periods


@njit(cache=True)
def add(acc, c, t, x, y, h, network, light, phi):
    k = int(c[0])
    reach = c[1]
    n = x.shape[0]
    cx = 0.0
    cy = 0.0
    for i in range(n):
        cx += x[i]
        cy += y[i]
    cx /= n
    cy /= n
    d = np.empty(n)
    for i in range(n):
        dx = x[i] - cx
        dy = y[i] - cy
        d[i] = math.sqrt(dx * dx + dy * dy) / reach
    add_means(acc, d, network, k)


def value(acc: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return acc[:, 0] / c[2], group_mean_values(acc, int(c[0]), 1)


def reference(periods: Periods, c: np.ndarray) -> tuple[float, np.ndarray]:
    centroid = periods.positions.mean(axis=1, keepdims=True)  # (T, 1, 2)
    d = np.sqrt(((periods.positions - centroid) ** 2).sum(axis=2)) / c[1]  # (T, N)
    return float(d.mean(axis=1).mean()), reference_group_means(d, periods.network, int(c[0]))


STATISTIC = Statistic(
    NAME,
    "mean distance of the robots to the swarm's centroid, in sensing ranges",
    constants,
    width,
    add,
    value,
    reference,
)


@fitness(
    "aggregation", "the swarm gathers anywhere: 1 / (1 + mean distance to its centroid in sensing ranges)", (NAME,)
)
def aggregation(m: EpisodeMeans) -> tuple[np.ndarray, np.ndarray]:
    swarm, groups = m.statistics[NAME]
    return 1.0 / (1.0 + swarm), 1.0 / (1.0 + groups)
