"""A run's record (SPEC §7): everything it evaluated, as history.npz holds it, and what derives from it.

history.npz is the one source of truth of a run (hetswarm.evolve.directory: the layout): genomes
(G, λ, L), fitness_reps (G, λ, reps), fitness (G, λ) = their median, and descriptors (G, λ, D) for a
kind with measures. progress.csv and the run's best.json are derived from it at every checkpoint.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hetswarm.config import ExperimentConfig
from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.evolve import optimisers
from hetswarm.io import load_npz, npz_bytes
from hetswarm.model.controllers import Networks

HISTORY_ARRAYS = ("genomes", "fitness_reps", "fitness")  # and "descriptors" for a kind with measures
RESTART_HINT = "move the run's folder away to start that run over"


@dataclass(frozen=True)
class History:
    """Everything a run has evaluated: genomes (G, λ, L), fitness_reps (G, λ, reps), fitness (G, λ) = median,
    and descriptors (G, λ, D): the mean over repetitions of the measures the optimiser needs (D = 0 for most)."""

    genomes: np.ndarray
    fitness_reps: np.ndarray
    fitness: np.ndarray
    descriptors: np.ndarray | None = None

    def __post_init__(self):
        if self.descriptors is None:
            object.__setattr__(self, "descriptors", np.empty(self.fitness.shape + (0,)))

    @classmethod
    def empty(cls, config: ExperimentConfig) -> History:
        lam, reps, length = config.optimiser.popsize, config.optimiser.reps, config.genome_length
        d = len(optimisers.measures(config))
        return cls(np.empty((0, lam, length)), np.empty((0, lam, reps)), np.empty((0, lam)), np.empty((0, lam, d)))

    @property
    def generations(self) -> int:
        return self.genomes.shape[0]

    def append(
        self, genomes: np.ndarray, fitness_reps: np.ndarray, fitness: np.ndarray, descriptors: np.ndarray | None = None
    ) -> History:
        if descriptors is None:
            descriptors = np.empty((fitness.shape[0], 0))
        return History(
            np.concatenate([self.genomes, genomes[None]]),
            np.concatenate([self.fitness_reps, fitness_reps[None]]),
            np.concatenate([self.fitness, fitness[None]]),
            np.concatenate([self.descriptors, descriptors[None]]),
        )

    def best(self) -> tuple[int, int, float]:
        """(generation, candidate, fitness) of the highest median fitness; the first one on ties (§7)."""
        flat = int(np.argmax(self.fitness))
        g, c = divmod(flat, self.fitness.shape[1])
        return g, c, float(self.fitness[g, c])


def check_history(data: dict, config: ExperimentConfig, where: str) -> History:
    """A History from loaded arrays, or UserError saying what is wrong with them."""
    lam, reps, length = config.optimiser.popsize, config.optimiser.reps, config.genome_length
    d = len(optimisers.measures(config))
    genomes, reps_f, fit = (np.asarray(data[k]) for k in HISTORY_ARRAYS)
    g = genomes.shape[0] if genomes.ndim == 3 else -1
    desc = np.asarray(data["descriptors"]) if "descriptors" in data else np.empty((max(g, 0), lam, 0))
    problems = []
    if genomes.shape != (g, lam, length) or reps_f.shape != (g, lam, reps) or fit.shape != (g, lam):
        problems.append(
            f"shapes {genomes.shape}, {reps_f.shape}, {fit.shape} do not fit λ={lam}, reps={reps}, genome length {length}"
        )
    elif desc.shape != (g, lam, d):
        problems.append(f"its descriptors have shape {desc.shape}, not ({g}, {lam}, {d})")
    elif any(a.dtype != np.float64 for a in (genomes, reps_f, fit, desc)):
        problems.append("arrays are not float64")
    elif g > config.optimiser.generations:
        problems.append(f"it has {g} generations, more than the {config.optimiser.generations} configured")
    elif not (np.all(np.isfinite(genomes)) and np.all(np.isfinite(reps_f)) and np.all(np.isfinite(desc))):
        problems.append("it holds NaN or infinite values")
    elif not np.array_equal(np.median(reps_f, axis=2), fit):
        problems.append("its fitness is not the median of its repetitions")
    if problems:
        raise UserError(f"{where} is corrupted: {problems[0]}; {RESTART_HINT}")
    return History(genomes, reps_f, fit, desc)


def load_history(path: Path, config: ExperimentConfig) -> History:
    try:
        data = load_npz(path, required=HISTORY_ARRAYS)
    except UserError as exc:
        raise UserError(f"{exc}; the run cannot be resumed from it: {RESTART_HINT}") from None
    return check_history(data, config, str(path))


def history_bytes(history: History) -> bytes:
    # uncompressed: rewritten every generation, and at paper scale under 1 MB (speed, §7 note)
    arrays = {"genomes": history.genomes, "fitness_reps": history.fitness_reps, "fitness": history.fitness}
    if history.descriptors.shape[-1]:
        arrays["descriptors"] = history.descriptors
    return npz_bytes(compressed=False, **arrays)


def genotype_sd(genomes: np.ndarray, n_groups: int) -> np.ndarray:
    """(G, K + 1): mean over coordinates of the population's sd, per group's block and overall (§7)."""
    sd = genomes.std(axis=1)  # (G, L): sd over the λ candidates
    blocks = sd.reshape(sd.shape[0], n_groups, sd.shape[1] // n_groups).mean(axis=2)
    return np.column_stack([blocks, sd.mean(axis=1)])


def progress_table(history: History, n_groups: int) -> str:
    """progress.csv: one row per generation."""
    head = [
        "generation",
        "best",
        "mean",
        "sd",
        "best_so_far",
        *[f"genotype_sd_g{k}" for k in range(n_groups)],
        "genotype_sd",
    ]
    fit = history.fitness
    gsd = genotype_sd(history.genomes, n_groups)
    best_so_far = np.maximum.accumulate(fit.max(axis=1)) if len(fit) else fit.max(axis=1)
    rows = [",".join(head)]
    for g in range(history.generations):
        values = [fit[g].max(), fit[g].mean(), fit[g].std(), best_so_far[g], *gsd[g]]
        rows.append(",".join([str(g)] + [f"{v:.10g}" for v in values]))
    return "\n".join(rows) + "\n"


def controller_of(config: ExperimentConfig, networks: Networks, history: History, run: int) -> SavedController:
    g, c, f = history.best()
    return SavedController(history.genomes[g, c].copy(), networks, f, run, g, c, config.to_task())
