"""Statistics by name (docs/tasks.md): the registry, and the built-in tasks that use them.

A statistic is one module of this package that builds a `Statistic` (see `base.py`); `STATISTICS`
registers it by name, here and only here. A fitness names the statistics it reads
(`@fitness(name, summary, statistics)` in `hetswarm.model.fitness`); the kernel then runs exactly
those, each period after the move, and the paper's fitness, which reads none, runs no extra code.
Each built-in task is one file: its statistic and its fitness (`aggregation`, `dispersion`,
`coverage`, `light-late`; `light-and-coverage` reads the coverage statistic).
"""

from __future__ import annotations

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.model.fitness import fitness_function
from hetswarm.model.statistics import aggregation, coverage, dispersion, light_coverage, light_late  # noqa: F401
from hetswarm.model.statistics.base import Periods, Statistic

__all__ = ["STATISTICS", "Layout", "Periods", "Statistic", "layout", "register", "statistic", "statistics_of"]

STATISTICS: dict[str, Statistic] = {
    s.STATISTIC.name: s.STATISTIC for s in (aggregation, dispersion, coverage, light_late)
}


def register(stat: Statistic) -> Statistic:
    """Add a statistic defined outside hetswarm (a plugin); its name must be new."""
    if stat.name in STATISTICS:
        raise UserError(f"statistic {stat.name!r} is already registered")
    STATISTICS[stat.name] = stat
    return stat


def statistic(name) -> Statistic:
    """The registered statistic called `name`, or one line listing the valid names."""
    if not isinstance(name, str) or name not in STATISTICS:
        raise UserError(f"unknown statistic {limits.shown(name)}; valid: {', '.join(STATISTICS)}")
    return STATISTICS[name]


def statistics_of(fitness_name: str) -> tuple[Statistic, ...]:
    """The statistics a fitness reads, looked up (an unknown one is one line naming the fitness)."""
    names = fitness_function(fitness_name).statistics
    try:
        return tuple(statistic(n) for n in names)
    except UserError as exc:
        raise UserError(f"fitness {fitness_name!r} reads {exc}") from None


class Layout:
    """Where each statistic of a batch keeps its constants and its accumulator.

    `constants` (C,) all statistics' constants one after another, `c_at` (S + 1,) and `acc_at`
    (S + 1,) where statistic s's constants and accumulator begin (the last: the totals). The
    kernel hands statistic s `constants[c_at[s]:c_at[s + 1]]` and `acc[acc_at[s]:acc_at[s + 1]]`.
    """

    def __init__(self, stats: tuple[Statistic, ...], task, n_groups: int):
        self.stats = stats
        parts = [np.ascontiguousarray(s.constants(task, n_groups), dtype=np.float64) for s in stats]
        widths = [int(s.width(task, n_groups)) for s in stats]
        self.constants = np.concatenate(parts) if parts else np.zeros(0)
        self.c_at = np.cumsum([0, *(len(p) for p in parts)]).astype(np.int64)
        self.acc_at = np.cumsum([0, *widths]).astype(np.int64)
        self.parts = parts

    @property
    def width(self) -> int:
        return int(self.acc_at[-1])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.stats)

    def values(self, acc: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """{name: (swarm (E,), groups (E, K))} from the accumulators (E, width)."""
        return {
            s.name: s.value(acc[:, self.acc_at[i] : self.acc_at[i + 1]], self.parts[i])
            for i, s in enumerate(self.stats)
        }


def layout(task, n_groups: int) -> Layout:
    """The statistics the task's fitness reads, laid out for `n_groups` networks."""
    return Layout(statistics_of(task.fitness), task, n_groups)
