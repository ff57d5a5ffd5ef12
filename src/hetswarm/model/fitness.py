"""Fitness functions by name (SPEC §6, §7): what evolution maximises, from an episode's means.

A fitness is a function of an episode's means: the per-period swarm and per-group metrics of §6,
averaged over the episode (the mean light l_t and order Φ_t of the swarm and of each group, which
the kernel always accumulates), and the values of the statistics it names (docs/tasks.md,
`hetswarm.model.statistics`), which the kernel computes only for a fitness that reads them. A new
fitness is one function, added with `@fitness("name", "what it rewards", statistics=(…))`: it
returns the swarm's fitness (E,) and each group's (E, K), NaN for a group that was never expressed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.model.metrics import G_MAX


@dataclass(frozen=True)
class EpisodeMeans:
    """Means over an episode's T control periods of the §6 metrics, for E episodes and K groups.

    light (E,) mean of l_t, the swarm's mean light (0 … 255); order (E,) mean of Φ_t;
    group_light, group_order (E, K) the same per group, over the periods in which the group has
    robots (NaN if it never has). statistics: {name: (swarm (E,), groups (E, K))} the values of the
    statistics the fitness reads (docs/tasks.md).
    """

    light: np.ndarray
    order: np.ndarray
    group_light: np.ndarray
    group_order: np.ndarray
    statistics: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)


@dataclass(frozen=True)
class Fitness:
    name: str
    summary: str
    of: Callable[[EpisodeMeans], tuple[np.ndarray, np.ndarray]]
    statistics: tuple[str, ...] = ()  # the statistics `of` reads (hetswarm.model.statistics)


FITNESS: dict[str, Fitness] = {}


def fitness(name: str, summary: str, statistics: tuple[str, ...] = ()):
    """Register the decorated function as the fitness `name` (a plugin may use it too), reading
    the named statistics (`EpisodeMeans.statistics`) beside the §6 means."""

    def add(function: Callable[[EpisodeMeans], tuple[np.ndarray, np.ndarray]]):
        if name in FITNESS:
            raise UserError(f"fitness {name!r} is already registered")
        FITNESS[name] = Fitness(name, summary, function, tuple(statistics))
        return function

    return add


def fitness_function(name) -> Fitness:
    """The registered fitness called `name`, or one line listing the valid names."""
    if not isinstance(name, str) or name not in FITNESS:
        raise UserError(f"unknown fitness {limits.shown(name)}; valid: {', '.join(FITNESS)}")
    return FITNESS[name]


@fitness("light", "the paper's: the swarm's mean light over the episode, / 255 (§6)")
def light(m: EpisodeMeans) -> tuple[np.ndarray, np.ndarray]:
    return m.light / G_MAX, m.group_light / G_MAX


@fitness("flocking", "the mean order Φ over the episode: aligned neighbours, wherever the swarm is (§6)")
def flocking(m: EpisodeMeans) -> tuple[np.ndarray, np.ndarray]:
    return m.order, m.group_order
