"""A run directory opened for reading (SPEC §7): verified once, its config parsed once, its parts loaded lazily.

`RunDirectory.open(path)` checks every checksum list of the directory (the root's and each run's,
docs/reliability.md) and parses config.toml; it raises one UserError naming the first damage. Its
parts then load on first use, each once, read-only: a reader (the report, the figures, `--select`,
`--elite`) takes the opened object and never opens the directory again. Writing goes through the
same classes, so that the layout and the checksums are kept here only: `RunDirectory.prepare` checks
a target before anything is written (a fresh folder, or a resume of the same config), `create` makes
it, `Run.resume` and `Run.checkpoint` (hetswarm.evolve.run_folder) read and write one run, one
generation at a time, two-phase with the checksums, and `write_best` the overall best.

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

import threading
import tomllib
from collections.abc import Callable
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

from hetswarm import integrity, locks, machine
from hetswarm.config import ExperimentConfig, differences, load_config
from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.evolve import optimisers
from hetswarm.evolve.run_folder import BEST, RUN_FILES, RUNS, STATUS, Run, read_status
from hetswarm.io import ensure_dir, json_bytes, read_text

CONFIG, LOCK = "config.toml", ".lock"
ROOT_FILES = (CONFIG, BEST, machine.FILE)  # listed in DIR/checksums.json
_root_lock = threading.Lock()  # runs under Dask checkpoint from threads; the first one writes config.toml


class ChecksumList(NamedTuple):
    """One checksum list a directory has or should have (`hetswarm check`): its folder, the files hetswarm
    writes there (`files()`, what --accept records), and `machine()`, its machine record (hetswarm.machine)
    when the folder keeps one, else None."""

    root: Path
    files: Callable[[], list[str]]
    machine: Callable[[], dict | None] | None = None


def _named(root: Path, names):
    return lambda: [n for n in names if (root / n).is_file()]


def saved_config(out_dir: Path) -> ExperimentConfig:
    """The resolved config a run directory was made with."""
    path = Path(out_dir) / CONFIG
    if not path.is_file():
        raise UserError(f"{str(out_dir)!r} is not a run directory: it has no {CONFIG}")
    try:
        tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"{str(path)!r} is corrupted: {exc}") from None
    return load_config(path)


def has_work(out_dir: Path) -> bool:
    """Whether any run of the directory has written a file of its own (its first checkpoint)."""
    runs = Path(out_dir) / RUNS
    return runs.is_dir() and any((run / name).exists() for run in runs.glob("run_*") for name in RUN_FILES)


def _temp(name: str) -> bool:
    return name.startswith(".") and name.endswith(".tmp")


def _leftovers_only(out_dir: Path) -> bool:
    """True if `out_dir` holds only what a command that failed before its first generation leaves:
    the lock file, temp files, and empty run folders."""
    for entry in out_dir.iterdir():  # (a checksums.json with only pending entries was verified before)
        if entry.name in (LOCK, integrity.FILE) or _temp(entry.name):
            continue
        if entry.name == RUNS and entry.is_dir():
            for run in entry.iterdir():
                if not (run.is_dir() and run.name.startswith("run_")):
                    return False
                if any(not (f.name == integrity.FILE or _temp(f.name)) for f in run.iterdir()):
                    return False
            continue
        return False
    return True


class RunDirectory:
    """A run directory: opened (verified, its config parsed) by `open`, or prepared for writing with a
    config by `prepare`; see the module's docstring for the files."""

    def __init__(self, path: Path, config: ExperimentConfig, resuming: bool = False):
        # (use RunDirectory.open or .prepare: they verify the files first)
        self.path, self.config, self.resuming = Path(path), config, resuming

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
        integrity.require(cls.integrity_scopes(path) + list(also), path)
        return cls(path, saved_config(path))

    @staticmethod
    def integrity_scopes(path) -> list[tuple[Path, tuple[str, ...]]]:
        """The directory's checksum lists (hetswarm.integrity): its root, then each run folder."""
        path = Path(path)
        runs = sorted(p for p in (path / RUNS).glob("run_*") if p.is_dir()) if (path / RUNS).is_dir() else []
        return [(path, ROOT_FILES)] + [(run, RUN_FILES) for run in runs]

    @staticmethod
    def looks_like(path) -> bool:
        """Whether `path` is (or was started as) a run directory, damaged or not: what `check` and the report ask."""
        path = Path(path)
        return (path / CONFIG).exists() or (path / RUNS).is_dir()

    @staticmethod
    def checksum_lists(path) -> list[ChecksumList]:
        """What `hetswarm check` verifies of a run directory, damaged or not (nothing is opened): its root's
        list, each run's; the validations inside are the caller's (hetswarm.studies.scopes)."""
        path = Path(path)
        keeps = any((path / name).is_file() for name in (CONFIG, machine.FILE))  # else: a start that wrote nothing
        found = [ChecksumList(path, _named(path, ROOT_FILES), (lambda: machine.read(path)) if keeps else None)]
        for run in sorted((path / RUNS).glob("run_*")):
            if run.is_dir():
                found.append(ChecksumList(run, _named(run, RUN_FILES)))
        return found

    @cached_property
    def machine(self) -> dict | None:
        """DIR/machine.json (hetswarm.machine), or None if an older hetswarm made the directory."""
        return machine.read(self.path)

    @cached_property
    def config_text(self) -> str:
        """config.toml as written (the report quotes it)."""
        return read_text(self.path / CONFIG)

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
        path = self.path / BEST
        if not path.is_file():
            raise UserError(
                f"{str(path)!r} is missing; run `hetswarm evolve` on {str(self.path)!r} again to rewrite it"
            )
        return SavedController.load(path)

    # ---- writing: the evolution's --------------------------------------------------------------
    @classmethod
    def prepare(cls, path, config: ExperimentConfig) -> RunDirectory:
        """The target of an evolution of `config`, checked, nothing written: a path that is a file, a foreign
        folder or a run of another config is refused; `resuming` says whether it holds this config's work."""
        path = Path(path)
        if path.exists() and not path.is_dir():
            raise UserError(f"output path {str(path)!r} is a file, not a directory")
        if not path.exists():
            return cls(path, config)
        if (path / integrity.FILE).exists() or (path / CONFIG).exists():
            integrity.require(cls.integrity_scopes(path), path)  # a resume reads only what hetswarm wrote
        if not (path / CONFIG).is_file():
            if not _leftovers_only(path):
                raise UserError(
                    f"output directory {str(path)!r} is not empty and holds no {CONFIG}: not a hetswarm run directory"
                )
            return cls(path, config)
        old = saved_config(path)
        directory = cls(path, config)
        _ = directory.machine  # a damaged record is refused here, before any work (it is appended to later)
        diff = differences(old, config)
        if diff and not has_work(path):
            return (
                directory  # a start killed in its first checkpoint: no run recorded anything, the new config is taken
            )
        if diff:
            raise UserError(
                f"{str(path)!r} was made with another config ({'; '.join(diff)}); "
                f"choose another --out or the same settings"
            )
        directory.resuming = True
        return directory

    def create(self) -> RunDirectory:
        """DIR and DIR/runs; config.toml comes with the first checkpoint (a failed start leaves no file)."""
        ensure_dir(self.path / RUNS)
        integrity.sweep_temp(self.path)
        if (
            (self.path / CONFIG).is_file()
            and not has_work(self.path)
            and differences(saved_config(self.path), self.config)
        ):
            integrity.write_file(self.path, CONFIG, self.config.to_toml().encode("utf-8"))  # no run used the old one
        return self

    def lock(self):
        """An exclusive lock on DIR/.lock for this process (released by the OS even on SIGKILL), with this
        process's pid in it; a second writer, or a reader (validate, report) now, is refused naming the other."""
        return locks.hold(self.path, "evolve", hint="wait for it to finish, or use another --out")

    def note_session(self) -> None:
        """DIR/config.toml if not written yet, and DIR/machine.json: this session's machine, once, or again
        when a resume runs on another (hetswarm.machine); at every checkpoint, where a session first writes."""
        with _root_lock:
            if not (self.path / CONFIG).exists():
                integrity.write_file(self.path, CONFIG, self.config.to_toml().encode("utf-8"))
            older = not (self.path / machine.FILE).exists() and has_work(self.path)  # made by an older hetswarm
            machine.note(self.path, "evolve", older=older)

    def write_best(self) -> SavedController | None:
        """DIR/best.json: the highest median fitness over all finished runs and generations (§7), read afresh."""
        best = None
        for run in self.runs:
            status = read_status(run.path / STATUS)
            if not (status and status.get("finished")):
                continue
            ctrl = SavedController.load(run.path / BEST)
            if best is None or ctrl.fitness > best.fitness:
                best = ctrl
        if best is not None:
            data = json_bytes(best.to_json())
            if not (self.path / BEST).is_file() or (self.path / BEST).read_bytes() != data:
                integrity.write_file(self.path, BEST, data)
        return best


def finished_best(path) -> SavedController:
    """The overall best controller of the run directory at `path` (opened and verified)."""
    return RunDirectory.open(path).best
