"""`kind = "map-elites"` (docs/optimisers.md): quality-diversity with pyribs, a grid of behaviour cells each keeping its elite.

The behaviour descriptors are episode measures the kernel already has (hetswarm.evolve.measures), by
default the mean order Φ and the mean light of groups 0 and 1: a map of specialisations. Emitters
(pyribs' GaussianEmitter, IsoLineEmitter, or EvolutionStrategyEmitter with CMA-ES: CMA-ME) propose
λ genomes a generation from the archive's elites; the run's initial mean (§7) is their x0 while the
archive is empty. Every random draw comes from SeedSequence children of (seed, run, OPTIMISER_KEY):
child 0 seeds the archive's sampling of elites, child 1 + i emitter i (§9).

Resume replays the recorded tells (pyribs is deterministic given its seeds and what it is told), each
replayed ask checked against the record. The archive after every generation is written to
archive.npz (hetswarm.evolve.archive), derived from history.npz like progress.csv.

pyribs is an optional extra (`pip install 'hetswarm[qd]'`): loading a config or a finished run
directory of this kind does not import it; evolving does.
"""

from __future__ import annotations

import math
from importlib import metadata
from typing import Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.evolve import measures as episode_measures
from hetswarm.evolve.keys import OPTIMISER_KEY
from hetswarm.evolve.optimisers import fixed_order
from hetswarm.evolve.optimisers import qd_archive as archive_file
from hetswarm.evolve.optimisers.base import MAX_SIGMA0, CommonOptions, History, Optimiser, finite, replay
from hetswarm.evolve.optimisers.cma_es import initial_mean
from hetswarm.seeds import seed_sequence

KIND = "map-elites"
HAS_ARCHIVE = True  # hetswarm.evolve.archive: this kind's run folders hold archive.npz
EMITTERS = ("gaussian", "iso-line", "cma-me")
MAX_DESCRIPTORS = 6
MAX_BINS = 10_000  # cells along one descriptor
DEFAULT_BINS, DEFAULT_RANGE = 10, [0.0, 1.0]  # every built-in measure lies in [0, 1]
ROW = "history_row"  # the archive's extra field: an elite's row g·λ + c in the run's history
EXTRA = "pip install 'hetswarm[qd]'"


def default_descriptors(n_groups: int) -> list[str]:
    """Mean order Φ and the mean light of groups 0 and 1 (of group 0 alone when K = 1): a map of specialisations."""
    return ["order", "light_g0", "light_g1"] if n_groups >= 2 else ["order", "light_g0"]


class Options(CommonOptions):
    """MAP-Elites: the descriptors, the grid over them, and the emitters that propose λ genomes a generation."""

    kind: Literal["map-elites"] = "map-elites"
    descriptors: list[str] = Field(
        default_factory=lambda: default_descriptors(2), min_length=1, max_length=MAX_DESCRIPTORS
    )
    cells: list[int] = Field(default_factory=lambda: [DEFAULT_BINS] * 3, min_length=1, max_length=MAX_DESCRIPTORS)
    ranges: list[list[float]] = Field(
        default_factory=lambda: [list(DEFAULT_RANGE)] * 3, min_length=1, max_length=MAX_DESCRIPTORS
    )
    emitter: Literal["gaussian", "iso-line", "cma-me"] = "gaussian"
    emitters: int = Field(1, ge=1, le=limits.MAX_POPSIZE)
    sigma: float = Field(0.5, gt=0.0, le=MAX_SIGMA0)  # Gaussian σ, iso-line iso_sigma, CMA-ME σ0
    line_sigma: float = Field(0.2, ge=0.0, le=MAX_SIGMA0)  # iso-line only: the step along the line between elites

    @field_validator("sigma", "line_sigma")
    @classmethod
    def _finite(cls, value: float, info) -> float:
        return finite(value, info.field_name)

    @field_validator("cells")
    @classmethod
    def _bins(cls, cells: list[int]) -> list[int]:
        if any(not 1 <= c <= MAX_BINS for c in cells):
            raise ValueError(f"cells must be whole numbers of bins from 1 to {MAX_BINS:,}, one per descriptor")
        return cells

    @field_validator("ranges")
    @classmethod
    def _intervals(cls, ranges: list[list[float]]) -> list[list[float]]:
        for r in ranges:
            if len(r) != 2 or not (math.isfinite(r[0]) and math.isfinite(r[1]) and r[0] < r[1]):
                raise ValueError(
                    f"ranges must be [low, high] pairs with finite low < high, one per descriptor; got {r}"
                )
        return ranges

    @model_validator(mode="after")
    def _shapes(self) -> Options:
        d = len(self.descriptors)
        if len(set(self.descriptors)) != d:
            raise ValueError(f"descriptors {self.descriptors} name one measure twice")
        for name in ("cells", "ranges"):
            if len(getattr(self, name)) != d:
                raise ValueError(
                    f"{name} has {len(getattr(self, name))} entries but there are {d} descriptors "
                    f"({', '.join(self.descriptors)}): give one per descriptor"
                )
        if self.popsize % self.emitters:
            raise ValueError(
                f"popsize {self.popsize} is not divisible by emitters {self.emitters}: each emitter proposes "
                f"popsize / emitters genomes; choose a divisor of {self.popsize}"
            )
        if self.emitter == "cma-me" and self.popsize // self.emitters < 2:
            raise ValueError(
                f"cma-me needs at least 2 genomes per emitter, got popsize {self.popsize} / emitters "
                f"{self.emitters} = {self.popsize // self.emitters}"
            )
        return self


def complete(section: dict, experiment: dict) -> dict:
    """The raw [optimiser] table with the defaults that depend on the experiment filled in: descriptors
    for its K (controller.n_groups), then 10 bins over [0, 1] per descriptor (ExperimentConfig's hook)."""
    ctrl = experiment.get("controller", {})
    k = ctrl.get("n_groups", 2) if isinstance(ctrl, dict) else 2
    if "descriptors" not in section and type(k) is int and k >= 1:
        section["descriptors"] = default_descriptors(k)
    names = section.get("descriptors")
    if isinstance(names, list) and 1 <= len(names) <= MAX_DESCRIPTORS:
        section.setdefault("cells", [DEFAULT_BINS] * len(names))
        section.setdefault("ranges", [list(DEFAULT_RANGE) for _ in names])
    return section


def validate(config) -> None:
    """What needs the whole experiment (ExperimentConfig's hook): the descriptors for its K, the grid's memory."""
    opt = config.optimiser
    try:
        episode_measures.check(opt.descriptors, config.controller.n_groups)
    except UserError as exc:
        raise ValueError(f"optimiser.descriptors: {exc}") from None
    for name in opt.descriptors:  # a group with no robots has no group light or order (§6): NaN every episode
        group = episode_measures.group_of(name)
        if group is not None and config.task.counts[group] == 0:
            raise ValueError(
                f"optimiser.descriptors: {name!r} measures group {group}, which task.counts "
                f"{list(config.task.counts)} leaves without robots (SPEC §6); give it robots or choose another"
            )
    n_cells = math.prod(opt.cells)
    limits.check_memory(
        f"a MAP-Elites grid of {n_cells:,} cells ({'×'.join(map(str, opt.cells))}) of genomes of {config.genome_length:,}",
        8.0 * n_cells * (config.genome_length + len(opt.descriptors) + 4),
    )


def _ribs():
    """pyribs, imported when a run is created or checked, or one line saying how to install it."""
    try:
        import ribs.archives
        import ribs.emitters
        import ribs.schedulers
    except ImportError:
        raise UserError(f"[optimiser] kind = {KIND!r} needs pyribs, an optional extra: {EXTRA}") from None
    return ribs


def ribs_version() -> str:
    try:
        return metadata.version("ribs")
    except metadata.PackageNotFoundError:
        return "not installed"


class MapElites(Optimiser):
    """pyribs' Scheduler over a GridArchive, told fitness (maximised, as is) and the descriptors of what it asked.

    After every tell it notes which cells got a new elite (the insertion log of archive.npz) and the
    archive's coverage, QD-score and best fitness.
    """

    def __init__(self, scheduler, grid, popsize: int, measures: tuple[str, ...], geometry: dict):
        self.scheduler, self.grid, self.popsize, self.measures = scheduler, grid, popsize, measures
        self.geometry = geometry  # descriptors, cells, ranges: as archive.npz records them
        self.n_cells = math.prod(geometry["cells"])
        self._elites = np.full(self.n_cells, -1, dtype=np.int64)  # the history row of each cell's elite
        self._log: list[np.ndarray] = []  # (E_g, 3) per generation: generation, cell, row
        self._stats: list[tuple[float, float, float]] = []  # coverage, QD-score, best

    @property
    def generations(self) -> int:
        return len(self._stats)

    def ask(self) -> np.ndarray:
        with fixed_order.fixed_order():  # CMA-ME's emitters run pycma
            return np.array(self.scheduler.ask(), dtype=np.float64)

    def tell(self, fitness: np.ndarray, descriptors: np.ndarray | None = None) -> None:
        if descriptors is None:
            raise RuntimeError("map-elites needs the descriptors of what it asked")
        g = self.generations
        rows = g * self.popsize + np.arange(self.popsize, dtype=np.int64)
        fitness = np.asarray(fitness, dtype=np.float64)
        descriptors = np.asarray(descriptors, dtype=np.float64)
        if not np.all(np.isfinite(descriptors)):  # a group with no robots has no group measure (§6)
            raise UserError(
                "map-elites: a measure is NaN (a group with no robots has no group light or order, SPEC §6); "
                "give every group robots or choose measures of the whole swarm"
            )
        with fixed_order.fixed_order():
            self.scheduler.tell(fitness, descriptors, **{ROW: rows})
        data = self.grid.data(["index", ROW, "objective"])
        now = np.full(self.n_cells, -1, dtype=np.int64)
        now[data["index"]] = data[ROW]
        changed = np.flatnonzero(now != self._elites)
        self._log.append(np.column_stack([np.full(changed.size, g), changed, now[changed]]).astype(np.int64))
        self._elites = now
        objective = data["objective"]
        self._stats.append(
            (
                objective.size / self.n_cells,
                float(np.sum(objective)) - archive_file.QD_SCORE_OFFSET * objective.size,
                float(objective.max()) if objective.size else float("nan"),
            )
        )

    def resume(self, history: History, saved: dict, where: str) -> None:
        replay(self, history, where)  # archive.npz is derived from the history: rewritten, not read

    def state_files(self, history: History) -> dict[str, bytes]:
        g = history.generations
        log = np.concatenate(self._log[:g]) if g else np.empty((0, 3), dtype=np.int64)
        stats = np.asarray(self._stats[:g], dtype=np.float64).reshape(g, 3)
        return {archive_file.ARCHIVE: archive_file.archive_bytes(self.geometry, self.popsize, log, stats)}


def create(config, run: int) -> MapElites:
    ribs = _ribs()
    opt, length = config.optimiser, config.genome_length

    def keys(i: int):  # §9: child 0 the archive's sampling, child 1 + i emitter i
        return seed_sequence(config.seed, run, OPTIMISER_KEY, i)

    grid = ribs.archives.GridArchive(
        solution_dim=length,
        dims=list(opt.cells),
        ranges=[tuple(r) for r in opt.ranges],
        seed=keys(0),
        solution_dtype=np.float64,
        objective_dtype=np.float64,
        measures_dtype=np.float64,
        extra_fields={ROW: ((), np.int64)},
    )
    x0 = initial_mean(config, run)  # the same U[−1, 1]^L draw as CMA-ES's initial mean (§7)
    common = {"x0": x0, "bounds": [tuple(opt.bounds)] * length, "batch_size": opt.popsize // opt.emitters}
    emitters = []
    for i in range(opt.emitters):
        if opt.emitter == "gaussian":
            emitter = ribs.emitters.GaussianEmitter(grid, sigma=opt.sigma, seed=keys(1 + i), **common)
        elif opt.emitter == "iso-line":
            emitter = ribs.emitters.IsoLineEmitter(
                grid, iso_sigma=opt.sigma, line_sigma=opt.line_sigma, seed=keys(1 + i), **common
            )
        else:  # CMA-ME (Fontaine et al. 2020): CMA-ES emitters ranked by improvement of the archive
            # pycma, not pyribs' own CMA-ES (which multiplies through BLAS): its arithmetic runs in
            # fixed order (fixed_order), so the emitters propose the same genomes on every CPU (§9)
            emitter = ribs.emitters.EvolutionStrategyEmitter(
                grid,
                sigma0=opt.sigma,
                ranker="2imp",
                es="pycma_es",
                es_kwargs={"opts": {"CMA_eigenmethod": fixed_order.eigh, "verb_log": 0, "verb_disp": 0}},
                seed=keys(1 + i),
                **common,
            )
        emitters.append(emitter)
    geometry = {"descriptors": list(opt.descriptors), "cells": list(opt.cells), "ranges": opt.ranges}
    return MapElites(ribs.schedulers.Scheduler(grid, emitters), grid, opt.popsize, measures(config), geometry)


def label(config) -> str:
    opt = config.optimiser
    name = "CMA-ME" if opt.emitter == "cma-me" else "MAP-Elites"
    return (
        f"{name} (pyribs {ribs_version()}, {opt.emitter} emitter ×{opt.emitters}, "
        f"{'×'.join(map(str, opt.cells))} cells over {', '.join(opt.descriptors)})"
    )


def measures(config) -> tuple[str, ...]:
    return tuple(config.optimiser.descriptors)


def check(config) -> None:
    """pyribs must be installed to evolve (not to read a finished run)."""
    _ribs()
