"""The file of a quality-diversity run's archive (docs/optimisers.md): archive.npz, written with every checkpoint.

The archive is a grid over D behaviour descriptors; each occupied cell holds one elite, the best
candidate whose descriptors fall in it. archive.npz stores no genome: an elite is its row
r = g·λ + c in the run's history.npz (generation g, candidate c), whose genome, median fitness and
descriptors are there. Its arrays (all plain, no pickle):

    descriptors  (D,) <U32     the episode measures (hetswarm.evolve.measures) spanning the grid
    cells        (D,) int64    bins per descriptor; cell (i_1, …, i_D) has the flat index
                               numpy.ravel_multi_index((i_1, …, i_D), cells), as pyribs' GridArchive
    ranges       (D, 2) float64  [low, high] per descriptor; bin i spans low + i·(high − low)/cells
    popsize      () int64      λ: row r is generation r // λ, candidate r % λ
    generation, cell, row  (E,) int64   the insertion log, in order: after generation `generation`
                               (0-based), the elite of `cell` is history row `row`
    coverage, qd_score, best  (G,) float64   after each generation: the share of cells occupied,
                               the QD-score (the elites' fitness summed, minus QD_SCORE_OFFSET each),
                               the best elite's fitness
    qd_score_offset  () float64  QD_SCORE_OFFSET (0: the built-in fitness functions lie in [0, 1])

The archive after generation g is the log's entries of generations ≤ g, each cell taking the last.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hetswarm.errors import UserError
from hetswarm.io import npz_bytes

ARCHIVE = "archive.npz"
QD_SCORE_OFFSET = 0.0
ARRAYS = (
    "descriptors",
    "cells",
    "ranges",
    "popsize",
    "generation",
    "cell",
    "row",
    "coverage",
    "qd_score",
    "best",
    "qd_score_offset",
)
LABELS = {"order": "order Φ", "light": "light", "fitness": "fitness"}


def descriptor_label(name: str) -> str:
    """An axis label for a measure: 'order Φ', 'light of group 0', …"""
    base, _, group = name.partition("_g")
    return f"{LABELS.get(base, base)} of group {group}" if group else LABELS.get(base, base)


def archive_bytes(geometry: dict, popsize: int, log: np.ndarray, stats: np.ndarray) -> bytes:
    """archive.npz's bytes: `geometry` (descriptors, cells, ranges), the (E, 3) insertion log and (G, 3) stats."""
    log = np.asarray(log, dtype=np.int64).reshape(-1, 3)
    stats = np.asarray(stats, dtype=np.float64).reshape(-1, 3)
    return npz_bytes(
        descriptors=np.array(geometry["descriptors"], dtype="U32"),
        cells=np.array(geometry["cells"], dtype=np.int64),
        ranges=np.array(geometry["ranges"], dtype=np.float64).reshape(-1, 2),
        popsize=np.int64(popsize),
        generation=log[:, 0],
        cell=log[:, 1],
        row=log[:, 2],
        coverage=stats[:, 0],
        qd_score=stats[:, 1],
        best=stats[:, 2],
        qd_score_offset=np.float64(QD_SCORE_OFFSET),
    )


@dataclass(frozen=True)
class Elite:
    """One cell's elite: its genome (L,), median fitness, descriptors (D,), and where it is in the history."""

    genome: np.ndarray
    fitness: float
    descriptors: np.ndarray
    generation: int
    candidate: int


@dataclass(frozen=True, eq=False)
class Archive:
    """A run's archive over all its generations, with the run's history (genomes (G, λ, L), fitness (G, λ),
    descriptors (G, λ, D)) that the elites' rows point into."""

    descriptors: tuple[str, ...]
    cells: tuple[int, ...]
    ranges: np.ndarray
    log: np.ndarray  # (E, 3): generation, cell, row
    coverage: np.ndarray
    qd_score: np.ndarray
    best: np.ndarray
    genomes: np.ndarray
    fitness: np.ndarray
    measures: np.ndarray
    run: int = 0

    @property
    def generations(self) -> int:
        return self.fitness.shape[0]

    @property
    def popsize(self) -> int:
        return self.fitness.shape[1]

    @property
    def n_cells(self) -> int:
        return math.prod(self.cells)

    def _generation(self, generation: int | None) -> int:
        g = self.generations - 1 if generation is None else generation
        if not (isinstance(g, (int, np.integer)) and 0 <= g < self.generations):
            raise UserError(
                f"generation {generation!r} is not in run {self.run}'s archive: it has generations 0 to {self.generations - 1}"
            )
        return g

    def elites(self, generation: int | None = None) -> np.ndarray:
        """(n_cells,) int64: each cell's elite as a history row after `generation` (default the last), −1 if empty."""
        g = self._generation(generation)
        rows = np.full(self.n_cells, -1, dtype=np.int64)
        upto = self.log[self.log[:, 0] <= g]
        rows[upto[:, 1]] = upto[:, 2]  # in log order: a later insertion into a cell overwrites the earlier
        return rows

    def fitness_grid(self, generation: int | None = None) -> np.ndarray:
        """The elites' fitness as an array of shape `cells` (NaN where a cell is empty)."""
        rows = self.elites(generation)
        grid = np.full(self.n_cells, np.nan)
        grid[rows >= 0] = self.fitness.reshape(-1)[rows[rows >= 0]]
        return grid.reshape(self.cells)

    def elite(self, cell: tuple[int, ...], generation: int | None = None) -> Elite | None:
        """The elite of `cell` (one bin index per descriptor) after `generation`, or None if it is empty."""
        row = int(self.elites(generation)[np.ravel_multi_index(tuple(cell), self.cells)])
        if row < 0:
            return None
        g, c = divmod(row, self.popsize)
        return Elite(self.genomes[g, c], float(self.fitness[g, c]), self.measures[g, c], g, c)

    def entries(self, generation: int | None = None) -> dict[tuple[int, ...], Elite]:
        """Every occupied cell → its elite, after `generation` (default the last)."""
        rows = self.elites(generation)
        out = {}
        for flat in np.flatnonzero(rows >= 0):
            g, c = divmod(int(rows[flat]), self.popsize)
            cell = tuple(int(i) for i in np.unravel_index(flat, self.cells))
            out[cell] = Elite(self.genomes[g, c], float(self.fitness[g, c]), self.measures[g, c], g, c)
        return out


def read_archive(data: dict, history, where: str, run: int = 0) -> Archive:
    """An Archive from archive.npz's arrays and the run's History, or one line saying what is wrong."""
    missing = [name for name in ARRAYS if name not in data]
    g, lam = history.fitness.shape
    problem = f"it lacks {', '.join(missing)}" if missing else None
    if problem is None:
        cells, log = data["cells"], np.column_stack([data[k] for k in ("generation", "cell", "row")])
        d = cells.shape[0] if cells.ndim == 1 else -1
        n_cells = math.prod(int(c) for c in cells) if d > 0 else 0
        if d < 1 or data["descriptors"].shape != (d,) or data["ranges"].shape != (d, 2) or cells.min() < 1:
            problem = "its grid (descriptors, cells, ranges) is malformed"
        elif int(data["popsize"]) != lam or history.descriptors.shape[-1] != d:
            problem = f"it is not the archive of this history (λ {int(data['popsize'])}, {d} descriptors)"
        elif any(data[k].shape != (g,) for k in ("coverage", "qd_score", "best")):
            problem = f"its statistics do not cover the history's {g} generations"
        elif (
            log.dtype != np.int64
            or log.size
            and (
                log[:, 0].min() < 0
                or log[:, 0].max() >= g
                or np.any(np.diff(log[:, 0]) < 0)
                or log[:, 1].min() < 0
                or log[:, 1].max() >= n_cells
                or np.any(log[:, 2] // lam > log[:, 0])
                or log[:, 2].min() < 0
            )
        ):
            problem = "its insertion log points outside the grid or the history"
    if problem:
        raise UserError(f"{where} is corrupted: {problem}")
    return Archive(
        tuple(str(s) for s in data["descriptors"]),
        tuple(int(c) for c in data["cells"]),
        np.asarray(data["ranges"], dtype=np.float64),
        log.reshape(-1, 3),
        data["coverage"],
        data["qd_score"],
        data["best"],
        history.genomes,
        history.fitness,
        history.descriptors,
        run,
    )
