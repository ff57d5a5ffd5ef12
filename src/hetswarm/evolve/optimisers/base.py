"""What every optimiser kind is: options shared by all kinds, and the ask / tell interface over explicit state.

A kind is one module of this package with
(`config` below is always a hetswarm.config.ExperimentConfig, which is made of these options, so the
modules here name it without importing it.)
- `KIND`, its name in `[optimiser] kind`;
- `Options`, a `CommonOptions` subclass whose `kind` field is `Literal[KIND]` (one arm of the config's
  discriminated union);
- `create(config, run) -> Optimiser`, the run's optimiser at generation 0, seeded from the §9 key tree;
- `measures(config)`, the episode measures `tell` needs beside fitness (hetswarm.evolve.measures);
- `label(config)`, what the log and the report call it, e.g. 'CMA-ES (pycma 4.5.0)';
- `check(config)`, refusing (UserError) what only the kind's library can judge, before anything is written.

Resume (§7): `Optimiser.resume` brings a fresh optimiser to where the run's recorded history ends,
either by replaying the recorded tells (`replay`, checked bit for bit against the recorded asks) or by
restoring the state the kind wrote with the last checkpoint (`state_files`).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Protocol

import numpy as np
from pydantic import Field, field_validator

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.schema import Section

MAX_SIGMA0 = 1e3  # step size; weights this far apart already saturate every tanh (§5)
MAX_BOUND = 1e6  # |box bound| on a genome coordinate


def finite(value: float, name: str) -> float:
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value}")
    return value


class CommonOptions(Section):
    """What every kind shares (§7): λ genomes per generation, box bounds, generations, repetitions per candidate."""

    kind: str  # each kind's Options narrows it to Literal[KIND] (the union's tag; first in config.toml)
    popsize: int = Field(30, ge=2, le=limits.MAX_POPSIZE)
    bounds: list[float] = Field(default_factory=lambda: [-5.0, 5.0], min_length=2, max_length=2)
    generations: int = Field(100, ge=1, le=limits.MAX_GENERATIONS)
    reps: int = Field(3, ge=1, le=limits.MAX_REPS)

    @field_validator("bounds")
    @classmethod
    def _low_below_high(cls, bounds: list[float]) -> list[float]:
        low, high = bounds
        if not (math.isfinite(low) and math.isfinite(high) and -MAX_BOUND <= low < high <= MAX_BOUND):
            raise ValueError(f"bounds must be [low, high] with finite low < high, both within ±{MAX_BOUND:g}")
        return bounds


class History(Protocol):
    """What an optimiser reads of a run's record (hetswarm.evolve.history.History): per generation g,
    genomes[g] (λ, L), fitness[g] (λ,) and descriptors[g] (λ, D)."""

    genomes: np.ndarray
    fitness: np.ndarray
    descriptors: np.ndarray

    @property
    def generations(self) -> int: ...


class Optimiser(ABC):
    """One run's search over genomes of length L: `ask` λ genomes, `tell` their fitness (maximised).

    `measures` names the per-episode metrics `tell` needs beside fitness (the behaviour descriptors of
    quality-diversity, hetswarm.evolve.measures); the evolution strategies need none.
    """

    measures: tuple[str, ...] = ()

    @abstractmethod
    def ask(self) -> np.ndarray:
        """(λ, L) float64 genomes to evaluate next, within the bounds."""

    @abstractmethod
    def tell(self, fitness: np.ndarray, descriptors: np.ndarray | None = None) -> None:
        """The (λ,) fitness of the last `ask`'s genomes, and their (λ, D) descriptors if `measures`."""

    @abstractmethod
    def resume(self, history: History, saved: dict[str, dict[str, np.ndarray]], where: str) -> None:
        """Bring this fresh optimiser to the end of `history`; `saved` holds the files `state_files` wrote."""

    def state_files(self, history: History) -> dict[str, bytes]:
        """Files (name → bytes) written with each checkpoint beside history.npz; none by default."""
        return {}


def replay(optimiser: Optimiser, history: History, where: str) -> None:
    """Re-run the recorded generations: each ask must equal the recorded genomes bit for bit (§7)."""
    for g in range(history.generations):
        asked = np.ascontiguousarray(optimiser.ask(), dtype=np.float64)
        recorded = np.ascontiguousarray(history.genomes[g], dtype=np.float64)
        if asked.shape != recorded.shape or asked.tobytes() != recorded.tobytes():
            raise UserError(
                f"{where}: replaying generation {g} gives other genomes than recorded "
                f"(another library version or machine?); cannot resume this run"
            )
        descriptors = history.descriptors[g] if optimiser.measures else None
        optimiser.tell(history.fitness[g], descriptors)
