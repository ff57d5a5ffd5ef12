"""A run directory opened for reading (SPEC §7): verified once, its config parsed once, its parts loaded lazily.

`RunDirectory.open(path)` checks every checksum list of the directory (the root's and each run's,
docs/reliability.md) and parses config.toml; it raises one UserError naming the first damage. Its
parts then load on first use, each once, read-only: a reader (the report, the figures, `--select`,
`--elite`) takes the opened object and never opens the directory again. The writer is
hetswarm.evolve.rundir (`checkpoint`, one generation at a time, two-phase with the checksums).

The layout (R is the run's index, three digits; G generations done, λ the population, L the genome):

    DIR/config.toml          the resolved ExperimentConfig (hetswarm.config), written with the first checkpoint
    DIR/best.json            the best controller of the finished runs (hetswarm.controller.SavedController)
    DIR/machine.json         where the directory was made, and each later session's machine if it differs
                             (hetswarm.machine)
    DIR/checksums.json       size and sha256 of the three files above (hetswarm.integrity)
    DIR/.lock                held by the one writer, `hetswarm evolve`, or shared by its readers (hetswarm.locks)
    DIR/runs/run_R/
        reservoirs.npz       the fixed arrays of the run's networks (w1, w2 of the paper's reservoirs; none for
                             kinds that evolve every weight), drawn once from the run's seed (§5, §9)
        history.npz          genomes (G, λ, L), fitness_reps (G, λ, reps), fitness (G, λ) = their median, and
                             descriptors (G, λ, D) for a kind with measures: the one source of truth
        progress.csv         per generation: best, mean, sd, best_so_far, genotype_sd_g<k>…, genotype_sd
        best.json            the run's best controller so far
        status.json          {"generations_done": G, "generations": …, "finished": …}
        optimiser.npz        the optimiser's state, for the kinds that keep one (docs/optimisers.md)
        archive.npz          a quality-diversity kind's archive (hetswarm.evolve.optimisers.qd_archive)
        checksums.json       size and sha256 of the run's files
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

from hetswarm import integrity
from hetswarm.config import ExperimentConfig
from hetswarm.controller import SavedController, load_networks
from hetswarm.errors import UserError
from hetswarm.evolve import optimisers, rundir
from hetswarm.evolve.optimisers.qd_archive import ARCHIVE, Archive, read_archive
from hetswarm.io import load_npz, read_text
from hetswarm.model.controllers import Networks


class Run:
    """One run of an opened run directory (DIR/runs/run_R); each part is read on first use."""

    def __init__(self, directory: RunDirectory, index: int):
        self.directory, self.index = directory, index
        self.path = rundir.run_path(directory.path, index)

    def __repr__(self) -> str:
        return f"Run({str(self.path)!r})"

    @property
    def config(self) -> ExperimentConfig:
        return self.directory.config

    @cached_property
    def status(self) -> dict | None:
        """status.json, or None before the run's first checkpoint."""
        return rundir.read_status(self.path / rundir.STATUS)

    @property
    def finished(self) -> bool:
        return bool(self.status and self.status.get("finished"))

    @cached_property
    def history(self) -> rundir.History:
        """history.npz checked against the config (empty before the first checkpoint)."""
        path = self.path / rundir.HISTORY
        return rundir.load_history(path, self.config) if path.is_file() else rundir.History.empty(self.config)

    @cached_property
    def networks(self) -> Networks:
        """The run's networks as reservoirs.npz holds them (drawn from the run's seed before its first checkpoint)."""
        path = self.path / rundir.RESERVOIRS
        if not path.is_file():
            return rundir.run_networks(self.config, self.index)
        ctrl = self.config.controller
        return load_networks(path, self.config.controller_kind, ctrl.n_groups, ctrl.hidden)

    @cached_property
    def best(self) -> SavedController:
        """The run's best controller so far (its best.json)."""
        return SavedController.load(self.path / rundir.BEST)

    @property
    def has_archive(self) -> bool:
        return (self.path / ARCHIVE).is_file()

    @cached_property
    def archive(self) -> Archive:
        """The run's quality-diversity archive, read with its history (no pyribs needed)."""
        where = f"run {self.index} of {str(self.directory.path)!r}"
        self.directory.require_archive()
        path = self.path / ARCHIVE
        if not self.history.generations or not path.is_file():
            raise UserError(f"{where} has no generation recorded yet: its archive is empty")
        arch = read_archive(load_npz(path), self.history, repr(str(path)), self.index)
        opt = self.config.optimiser
        if arch.descriptors != tuple(opt.descriptors) or arch.cells != tuple(opt.cells):
            raise UserError(f"{str(path)!r} is corrupted: its grid is not the config's ({', '.join(opt.descriptors)})")
        return arch


class RunDirectory:
    """A run directory, verified and its config parsed by `open`; see the module's docstring for the files."""

    def __init__(self, path: Path, config: ExperimentConfig):
        self.path, self.config = Path(path), config  # (use RunDirectory.open: it verifies the files first)

    def __repr__(self) -> str:
        return f"RunDirectory({str(self.path)!r})"

    @classmethod
    def open(cls, path, also=()) -> RunDirectory:
        """Verify every checksum list of the directory, parse its config; one UserError line otherwise.

        `also`: more (folder, tracked names) checksum lists (hetswarm.integrity.require) verified in
        the same pass, so that the one line counts every problem (a validation inside, for the report)."""
        path = Path(path)
        if not path.is_dir():
            raise UserError(f"runs directory {str(path)!r} does not exist")
        integrity.require(rundir.integrity_scopes(path) + list(also), path)
        return cls(path, rundir.saved_config(path))

    @cached_property
    def config_text(self) -> str:
        """config.toml as written (the report quotes it)."""
        return read_text(self.path / rundir.CONFIG)

    @cached_property
    def runs(self) -> tuple[Run, ...]:
        """Every run of the config, in order (a run not started yet has no status and an empty history)."""
        return tuple(Run(self, r) for r in range(self.config.runs))

    def run(self, index, option: str = "run") -> Run:
        """Run `index`, or one line naming the valid indices (`option` is how the user gave it)."""
        if not (isinstance(index, int) and 0 <= index < self.config.runs):
            raise UserError(
                f"{option} {index!r} is not a run of {str(self.path)!r}: it has runs 0 to {self.config.runs - 1}"
            )
        return self.runs[index]

    @property
    def finished_runs(self) -> list[Run]:
        return [run for run in self.runs if run.finished]

    @property
    def keeps_archive(self) -> bool:
        """Whether the config's optimiser kind keeps a quality-diversity archive (its module's HAS_ARCHIVE)."""
        return bool(getattr(optimisers.optimiser_kind(self.config.optimiser.kind), "HAS_ARCHIVE", False))

    def require_archive(self) -> None:
        """One line for a run directory whose optimiser kind keeps no archive."""
        if not self.keeps_archive:
            raise UserError(
                f"{str(self.path)!r} has no archive: it was evolved with kind {self.config.optimiser.kind!r}"
            )

    @property
    def archived_runs(self) -> list[Run]:
        """The runs with an archive on disk (≥ 1 generation recorded)."""
        return [run for run in self.runs if run.has_archive]

    @cached_property
    def best(self) -> SavedController:
        """The overall best controller (DIR/best.json); one line if no run has finished or the file is missing."""
        if not self.finished_runs:
            raise UserError(f"no run in {str(self.path)!r} has finished yet; run `hetswarm evolve` on it to finish one")
        path = self.path / rundir.BEST
        if not path.is_file():
            raise UserError(
                f"{str(path)!r} is missing; run `hetswarm evolve` on {str(self.path)!r} again to rewrite it"
            )
        return SavedController.load(path)


def finished_best(path) -> SavedController:
    """The overall best controller of the run directory at `path` (opened and verified)."""
    return RunDirectory.open(path).best
