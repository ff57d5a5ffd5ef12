"""`coverage`: the swarm visits as much of the arena as it can (docs/tasks.md).

Area coverage, the task of exploration and search (e.g. the survey by Galceran and Carreras 2013).
Statistic `coverage`: the arena (30 m × 30 m for the built-in ones) is cut into square cells of
CELL = 0.5 m; a cell is visited when a robot's centre lies in it after a move (§6's moment), and
the statistic is the fraction of the arena's cells visited during the episode: an accumulator with
state, not a mean over periods. Per group: the fraction visited by the robots expressing its
network (NaN if it never had one). Fitness `coverage` is the swarm's fraction.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hetswarm.model.fitness import EpisodeMeans, fitness
from hetswarm.model.statistics.base import Periods, Statistic

NAME = "coverage"
CELL = 0.5  # metres: a robot's diameter is 0.11 m, its sensing range 2 m (§4)


def _cells(task) -> tuple[int, int]:
    rows, cols = task.field.grid.shape
    return int(math.ceil(rows * task.field.cell / CELL - 1e-9)), int(math.ceil(cols * task.field.cell / CELL - 1e-9))


def constants(task, k: int) -> np.ndarray:
    rows, cols = _cells(task)
    return np.array([float(k), CELL, float(cols), float(rows)])


def width(task, k: int) -> int:
    rows, cols = _cells(task)
    return (k + 1) * rows * cols + k  # a flag per cell for the swarm and each group, then whether each group was seen


@njit(cache=True)
def add(acc, c, t, x, y, h, network, light, phi):
    k = int(c[0])
    cell = c[1]
    cols = int(c[2])
    rows = int(c[3])
    cells = rows * cols
    for i in range(x.shape[0]):
        g = network[i]
        acc[(k + 1) * cells + g] = 1.0
        col = math.floor(x[i] / cell)
        row = math.floor(y[i] / cell)
        if 0 <= col < cols and 0 <= row < rows:
            at = int(row) * cols + int(col)
            acc[at] = 1.0
            acc[(1 + g) * cells + at] = 1.0


def value(acc: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    k, cells = int(c[0]), int(c[2]) * int(c[3])
    swarm = acc[:, :cells].sum(axis=1) / cells
    groups = acc[:, cells : (k + 1) * cells].reshape(len(acc), k, cells).sum(axis=2) / cells
    seen = acc[:, (k + 1) * cells :] > 0
    return swarm, np.where(seen, groups, np.nan)


def reference(periods: Periods, c: np.ndarray) -> tuple[float, np.ndarray]:
    k, cell, cols, rows = int(c[0]), c[1], int(c[2]), int(c[3])
    col = np.floor(periods.positions[..., 0] / cell)
    row = np.floor(periods.positions[..., 1] / cell)
    inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
    index = np.where(inside, row * cols + col, -1).astype(np.int64)  # (T, N)

    def visited(mask) -> float:
        return len(np.unique(index[mask & inside])) / (rows * cols)

    groups = np.array([visited(periods.network == g) if (periods.network == g).any() else np.nan for g in range(k)])
    return visited(np.ones_like(inside)), groups


STATISTIC = Statistic(
    NAME,
    f"fraction of the arena's {CELL:g} m cells visited during the episode",
    constants,
    width,
    add,
    value,
    reference,
)


@fitness("coverage", f"the fraction of the arena's {CELL:g} m cells any robot visits during the episode", (NAME,))
def coverage(m: EpisodeMeans) -> tuple[np.ndarray, np.ndarray]:
    return m.statistics[NAME]
