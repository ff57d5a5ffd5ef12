"""What a statistic is (docs/tasks.md): one per-period quantity of the swarm, accumulated by the kernel.

A statistic is computed once per control period, after the move (SPEC §6), from the swarm's state:
positions, headings, the network each robot expresses, its light and its φ. The kernel calls its
numba `add` with the episode's own accumulator (a float64 vector); `value` turns the accumulators
of E episodes into a per-episode value for the swarm and for each group; `reference` computes the
same from the episode's per-period arrays in NumPy (the readable definition the tests hold the
kernel to).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit


class Periods(NamedTuple):
    """An episode's state after each of its T moves (what `add` saw), for `reference`.

    positions (T, N, 2), headings (T, N), network (T, N) the network each robot expressed, light
    (T, N) the light G at each robot (0 … 255), phi (T, N) each robot's φ (§6).
    """

    positions: np.ndarray
    headings: np.ndarray
    network: np.ndarray
    light: np.ndarray
    phi: np.ndarray


@dataclass(frozen=True)
class Statistic:
    """One statistic, registered by `name` in `hetswarm.model.statistics.STATISTICS`.

    - `constants(task, n_groups)`: the float64 vector `add` reads (sizes, ranges, T, K …).
    - `width(task, n_groups)`: how many floats the accumulator of one episode holds; the kernel
      starts it at zeros.
    - `add(acc, c, t, x, y, h, network, light, phi)`: numba, once per control period t after the
      move, adding into the episode's accumulator `acc` (width,); c the constants; x, y, h (N,)
      positions and headings; network (N,) int64 the network each robot expresses; light (N,)
      the light G at each robot; phi (N,) each robot's φ. It must not write anything else.
    - `value(acc, c)`: acc (E, width) → the swarm's value (E,) and each group's (E, K), NaN for a
      group that never had a robot; at any period it is the value of the periods added so far
      (the step API's rewards follow it, docs/rl.md).
    - `reference(periods, c)`: the same values for one episode, in NumPy, from its `Periods`:
      (a float, (K,)).
    """

    name: str
    summary: str
    constants: Callable[[Any, int], np.ndarray]
    width: Callable[[Any, int], int]
    add: Any  # a numba dispatcher
    value: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    reference: Callable[[Periods, np.ndarray], tuple[float, np.ndarray]]


@njit(cache=True)
def add_means(acc, values, network, k):
    """Add one period's mean of `values` (N,) over the swarm into acc[0] and over each group's robots
    into acc[1 + 2g], counting the period in acc[2 + 2g] where the group has robots (§6)."""
    n = values.shape[0]
    total = 0.0
    for i in range(n):
        total += values[i]
    acc[0] += total / n
    for g in range(k):
        s = 0.0
        m = 0
        for i in range(n):
            if network[i] == g:
                s += values[i]
                m += 1
        if m > 0:
            acc[1 + 2 * g] += s / m
            acc[2 + 2 * g] += 1.0


def group_mean_values(acc: np.ndarray, k: int, at: int) -> np.ndarray:
    """(E, K) means of per-period group values summed at acc[:, at + 2g] over acc[:, at + 2g + 1] periods."""
    sums = acc[:, at : at + 2 * k : 2]
    periods = acc[:, at + 1 : at + 2 * k : 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(periods > 0, sums / np.where(periods > 0, periods, 1.0), np.nan)


def reference_group_means(per_robot: np.ndarray, network: np.ndarray, k: int) -> np.ndarray:
    """(K,) the mean over periods of each group's mean of `per_robot` (T, N), over the periods in
    which the group has robots (§6), NaN for a group that never has one."""
    out = np.full(k, np.nan)
    for g in range(k):
        mine = network == g
        present = mine.any(axis=1)
        if present.any():
            sums = np.where(mine, per_robot, 0.0).sum(axis=1)
            out[g] = np.mean(sums[present] / mine.sum(axis=1)[present])
    return out
