"""A validation directory opened for reading (SPEC §8): verified once, its manifest parsed once, parts lazy.

`ValidationDirectory.open(path)` checks the directory's checksums (docs/reliability.md) and the
shape of its manifest; it raises one UserError naming the first damage. Its parts then load on
first use, each once, read-only: the report, the figures, the findings and the ablation and
replication tables take the opened object and never open the directory again. The results are
written through the same class (`prepare`, then `write`, each file recorded in the checksums):
hetswarm.experiments.validate's `Validation` holds one; hetswarm.experiments.selection (the
`--select` re-tests) and hetswarm.studies.validation (the drawings) write their files beside them.

The layout (EXP is an experiment of hetswarm.experiments.registry: retest, ratios, regulator,
adaptive, periods, scalability, robustness, aggregate):

    VAL/manifest.json        the settings (controller_sha256, seed, reps, duration, regulator {label,
                             thresholds, p_green, period}, model, sizes; select, elite when given), the
                             training task and where the controller came from (run, generation, candidate)
    VAL/timings.json         seconds per experiment, of the last run that computed its episodes
    VAL/machine.json         where the results were computed (hetswarm.machine)
    VAL/.lock                held by the one writer, `validate` or `report` (hetswarm.locks)
    VAL/checksums.json       size and sha256 of every file below (hetswarm.integrity)
    VAL/EXP/episodes.csv     one row per episode (hetswarm.experiments.tidy.COLUMNS)
    VAL/EXP/summary.csv      the experiment's table (hetswarm.experiments.summaries), and as Markdown:
    VAL/EXP/summary.md
    VAL/retest/trace.npz     the re-test episode's trace (hetswarm.sim.batch.save_trace's arrays)
    VAL/retest/replay.html   its browser replay, retest/retest.mp4 its video (drawn after the results)
    VAL/regulator/regulator.toml   the regulator derived from the ratio table (§8.3)
    VAL/selection/           the `--select` re-tests: settings.json, episodes.csv, summary.csv, summary.md
    VAL/figures/NAME.png     every figure the data allows, and NAME.pdf
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from hetswarm import integrity, locks, machine
from hetswarm.errors import UserError
from hetswarm.evolve.directory import ChecksumList, RunDirectory
from hetswarm.experiments.tidy import read_rows
from hetswarm.experiments.validation_settings import MANIFEST, TIMINGS, result_files
from hetswarm.io import json_bytes, read_json, read_text


def _temp(name: str) -> bool:
    return name.startswith(".") and name.endswith(".tmp")


class ValidationDirectory:
    """A validation directory, verified and its manifest parsed by `open`; see the module's docstring."""

    def __init__(self, path: Path, manifest: dict):
        self.path, self.manifest = Path(path), manifest  # (use ValidationDirectory.open: it verifies first)
        self._rows: dict[str, list[dict]] = {}

    def __repr__(self) -> str:
        return f"ValidationDirectory({str(self.path)!r})"

    @classmethod
    def open(cls, path, top=None) -> ValidationDirectory:
        """Verify the directory against its checksums and read its manifest; one UserError line if it
        holds no validation or anything is damaged (`top`: the directory `hetswarm check` is told of)."""
        path = Path(path)
        integrity.require_intact(path, (MANIFEST,), top=top)
        if not (path / MANIFEST).is_file():
            raise UserError(
                f"no validation results in {str(path)!r}; run `hetswarm validate` on its run directory first"
            )
        return cls.read(path)

    @classmethod
    def read(cls, path) -> ValidationDirectory:
        """The directory at `path`, its checksums verified by the caller (RunDirectory.open's `also`)."""
        path = Path(path)
        manifest = read_json(path / MANIFEST)
        if not isinstance(manifest, dict) or not all(
            isinstance(manifest.get(k, {}), dict) for k in ("controller", "training", "regulator")
        ):
            raise UserError(f"{str(path / MANIFEST)!r} is damaged: not the settings hetswarm writes")
        return cls(path, manifest)

    @staticmethod
    def looks_like(path) -> bool:
        """Whether `path` holds a validation's settings, damaged or not (what `hetswarm check` asks)."""
        return (Path(path) / MANIFEST).is_file()

    @staticmethod
    def checksum_lists(path) -> list[ChecksumList]:
        """What `hetswarm check` verifies of a validation directory, damaged or not (nothing is opened):
        one list of every file in it but the lock, whose note changes with every writer."""
        path = Path(path)

        def everything():
            return sorted(
                p.relative_to(path).as_posix()
                for p in path.rglob("*")
                if p.is_file() and p.name not in (integrity.FILE, locks.LOCK) and not _temp(p.name)
            )

        return [ChecksumList(path, everything, lambda: machine.read(path))]

    @cached_property
    def machine(self) -> dict | None:
        """VAL/machine.json (hetswarm.machine), or None if an older hetswarm computed the results."""
        return machine.read(self.path)

    # ---- writing: the results' (hetswarm.experiments.validate.Validation) -----------------------
    @classmethod
    def prepare(cls, path) -> ValidationDirectory:
        """A directory to write results into, maybe empty: its files verified against its checksums and
        its machine record read (a damaged one is refused before any work); `manifest` is the recorded
        settings as they are (None when there are none: the writer compares them to its own)."""
        path = Path(path)
        integrity.require_intact(path, (MANIFEST,))
        directory = cls(path, read_json(path / MANIFEST) if (path / MANIFEST).exists() else None)
        _ = directory.machine  # a damaged machine record is refused before any work (it is appended to)
        return directory

    def result_files(self) -> list[str]:
        """The result files (relative paths): what other settings must not be mixed with."""
        return result_files(self.path)

    def begin(self, command: str = "validate") -> None:
        """Sweep what a killed writer left half-written (temp files, the video's), settle the checksums,
        and record this session's machine (once, or again on another machine: hetswarm.machine)."""
        integrity.sweep_temp(self.path, recursive=True, patterns=(".*.tmp", ".retest.*.mp4"))
        integrity.settle(self.path)
        older = not (self.path / machine.FILE).exists() and bool(self.result_files())
        machine.note(self.path, command, older=older)
        self.__dict__.pop("machine", None)

    def write(self, rel: str, data: bytes) -> None:
        """Write VAL/rel atomically and record it in VAL/checksums.json (two-phase)."""
        integrity.write_file(self.path, rel, data)

    def write_files(self, items: dict[str, bytes]) -> None:
        """Several files of VAL in one two-phase step."""
        integrity.write_files(self.path, items)

    def write_manifest(self, manifest: dict) -> None:
        self.write(MANIFEST, json_bytes(manifest))
        self.manifest = manifest

    def file(self, rel: str) -> Path | None:
        """VAL/rel if it is there, else None."""
        path = self.path / rel
        return path if path.is_file() else None

    @property
    def regulator_label(self) -> str:
        """The label of the main regulator (`--regulator`): the one whose findings an ablation and a
        replication follow."""
        label = self.manifest.get("regulator", {}).get("label")
        if not isinstance(label, str):
            raise UserError(f"{str(self.path / MANIFEST)!r} is damaged: it names no regulator")
        return label

    @property
    def recorded_timings(self) -> dict:
        """timings.json as it is now ({} if absent or not a table): what a writer adds its own to."""
        data = read_json(self.path / TIMINGS) if (self.path / TIMINGS).is_file() else {}
        return data if isinstance(data, dict) else {}

    @cached_property
    def timings(self) -> dict[str, float]:
        """Seconds per experiment (timings.json), {} if there is none."""
        import math

        data = read_json(self.path / TIMINGS) if (self.path / TIMINGS).is_file() else {}
        if not isinstance(data, dict) or not all(
            isinstance(v, (int, float)) and math.isfinite(v) for v in data.values()
        ):
            raise UserError(f"{str(self.path / TIMINGS)!r} is damaged: not a table of seconds per experiment")
        return data

    def rows(self, exp: str) -> list[dict]:
        """EXP/episodes.csv's rows ([] if the experiment has none), read once."""
        if exp not in self._rows:
            self._rows[exp] = read_rows(self.path / exp / "episodes.csv")
        return self._rows[exp]

    def summary_markdown(self, exp: str) -> str | None:
        """EXP/summary.md without its heading line, or None if the experiment has no table."""
        path = self.file(f"{exp}/summary.md")
        if path is None:
            return None
        return "\n".join(line for line in read_text(path).splitlines() if not line.startswith("# ")).strip() + "\n"

    @cached_property
    def regulator(self):
        """The derived regulator (regulator/regulator.toml), or None if it was not derived here."""
        from hetswarm.experiments.regulator import load_regulator

        path = self.file("regulator/regulator.toml")
        return load_regulator(path) if path is not None else None

    @cached_property
    def trace(self) -> dict | None:
        """The re-test's trace (retest/trace.npz), or None."""
        from hetswarm.sim.batch import load_trace

        path = self.file("retest/trace.npz")
        return load_trace(path) if path is not None else None

    @cached_property
    def selection(self):
        """The `--select` re-tests (hetswarm.experiments.selection.Selection), or None if there are none."""
        from hetswarm.experiments.selection import selection_of

        return selection_of(self.path)


@dataclass(frozen=True)
class ValidatedRun:
    """A run directory and a validation inside it, both opened: what a report is written from.

    `root` is the report's folder (links in it are relative to it); `runs` is None when `root` is no
    run directory (a validation of a controller file, `validate --controller`)."""

    root: Path
    validation: ValidationDirectory
    runs: RunDirectory | None

    @property
    def evolution_machine(self) -> dict | None:
        """Where the evolution was computed: the run directory's machine record (ROOT's own, if any,
        for a validation of a controller file)."""
        return self.runs.machine if self.runs is not None else machine.read(self.root)

    @classmethod
    def open(cls, root, validation=None) -> ValidatedRun:
        """Open ROOT (if it is a run directory) and its validation (default ROOT/validation), each verified once."""
        root = Path(root)
        if not root.is_dir():
            raise UserError(f"runs directory {str(root)!r} does not exist")
        val = Path(validation) if validation is not None else root / "validation"
        scopes = [(val, (MANIFEST,))]  # verified with the run directory's: one line counts every problem
        if RunDirectory.looks_like(root):
            runs = RunDirectory.open(root, also=scopes)
        else:  # a validation of a controller file: ROOT's own checksums, if it has any
            integrity.require(RunDirectory.integrity_scopes(root) + scopes, root)
            runs = None
        if not (val / MANIFEST).is_file():
            raise UserError(f"no validation results in {str(val)!r}; run `hetswarm validate {root}` first")
        try:
            val.resolve().relative_to(root.resolve())
        except ValueError:
            raise UserError(
                f"the validation directory {str(val)!r} must lie inside {str(root)!r} for the report's links"
            ) from None
        return cls(root, ValidationDirectory.read(val), runs)
