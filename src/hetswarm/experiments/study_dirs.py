"""The directories of the studies made of run directories: a replication and an ablation (docs/replication.md,
docs/fidelity.md). Like a run directory (hetswarm.evolve.directory), each is one class: `open` verifies
its own checksums once (docs/reliability.md) and its table loads on first use, read-only; its members
(the seeds' or variants' run directories) open on demand as ValidatedRun; writes go through it.

A replication (`hetswarm replicate`):

    OUT/replicate.json       the settings it was made with (scale, model, seeds, seed, select): a resume must match
    OUT/replication.json     every number of its report: settings, one record per seed, the summary
    OUT/replication.md       the report, and as a self-contained page:
    OUT/replication.html
    OUT/figures/forest.png   the forest plot, and forest.pdf
    OUT/checksums.json       size and sha256 of the files above (hetswarm.integrity)
    OUT/seed-<s>/            one `reproduce` run directory per evolution seed

An ablation (`hetswarm ablate`):

    OUT/ablation.json        the table's numbers: settings and one row per variant (what a report reads
                             to say "holds under")
    OUT/ablation.md          the table, and as a self-contained page:
    OUT/ablation.html
    OUT/checksums.json       size and sha256 of the three files above
    OUT/<model>/             one run directory per model variant, or with --seeds one replication
"""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

from hetswarm import integrity
from hetswarm.errors import UserError
from hetswarm.evolve.directory import CONFIG, ChecksumList
from hetswarm.experiments.validation_dir import ValidatedRun
from hetswarm.io import json_bytes, read_json


def _named(root: Path, names):
    return lambda: [n for n in names if (root / n).is_file()]


class _StudyDirectory:
    """What a replication and an ablation share: their own table, verified once, and their writes."""

    TABLE = ""  # the subclass's table file
    FILES: tuple[str, ...] = ()  # its own files, all in OUT/checksums.json

    def __init__(self, path, settings: dict | None = None):
        self.path, self.settings = Path(path), settings  # (to read, use `open`: it verifies first)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({str(self.path)!r})"

    @classmethod
    def open(cls, path):
        """Verify the directory's own checksums; one line if it holds no table or anything is damaged."""
        path = Path(path)
        if not (path / cls.TABLE).is_file():
            raise UserError(f"{str(path)!r} holds no {cls.TABLE}: run the same command again")
        integrity.require_intact(path, (cls.TABLE,))
        return cls(path)

    @classmethod
    def around(cls, run_dir):
        """The study `run_dir` is a member of (its parent, opened), or None when the parent holds no such table."""
        parent = Path(run_dir).parent
        return cls.open(parent) if (parent / cls.TABLE).is_file() else None

    @classmethod
    def checksum_lists(cls, path) -> list[ChecksumList]:
        """What `hetswarm check` verifies of the study's own files, damaged or not (nothing is opened)."""
        return [ChecksumList(Path(path), _named(Path(path), cls.FILES))]

    @cached_property
    def data(self) -> dict:
        """The table's file, parsed once."""
        data = read_json(self.path / self.TABLE)
        if not (isinstance(data, dict) and self._valid(data)):
            raise UserError(f"{str(self.path / self.TABLE)!r} is damaged: not the {self.KIND} table hetswarm writes")
        return data

    def write_table(self, data: dict, pages: dict[str, bytes]) -> None:
        """The table and its pages in one two-phase step with the checksums."""
        integrity.write_files(self.path, {self.TABLE: json_bytes(data), **pages})
        self.__dict__.pop("data", None)


class ReplicationDirectory(_StudyDirectory):
    """A replication directory; see the module's docstring for the files."""

    KIND = "replication"
    SETTINGS, TABLE = "replicate.json", "replication.json"
    PAGES = ("replication.md", "replication.html")
    FIGURE = "figures/forest"  # .png and .pdf
    FILES = (SETTINGS, TABLE, *PAGES, f"{FIGURE}.png", f"{FIGURE}.pdf")

    @staticmethod
    def _valid(data: dict) -> bool:
        return isinstance(data.get("seeds"), list) and "summary" in data

    @classmethod
    def looks_like(cls, path) -> bool:
        return (Path(path) / cls.SETTINGS).is_file()

    @staticmethod
    def members(path) -> list[Path]:
        return [p for p in sorted(Path(path).glob("seed-*")) if p.is_dir()]

    @staticmethod
    def seed_path(path, seed: int) -> Path:
        return Path(path) / f"seed-{seed}"

    def seed(self, seed: int) -> ValidatedRun:
        """Seed `seed`'s run directory and its validation, each verified once."""
        return ValidatedRun.open(self.seed_path(self.path, seed))

    @property
    def table(self) -> dict:
        return self.data

    @classmethod
    def prepare(cls, path, settings: dict):
        """A replication to write with `settings`, checked, nothing written: a directory made with other
        settings or not by `replicate` is refused; `resuming` says whether it holds this one's work."""
        out = Path(path)
        if out.exists() and not out.is_dir():
            raise UserError(f"output path {str(out)!r} is a file, not a directory")
        directory = cls(out, settings)
        directory.resuming = out.is_dir() and any(out.iterdir())
        if not directory.resuming:
            return directory
        if not cls.looks_like(out):
            raise UserError(f"{str(out)!r} is not empty and holds no {cls.SETTINGS}: not a replication directory")
        old = read_json(out / cls.SETTINGS)
        if not isinstance(old, dict):
            raise UserError(f"{str(out / cls.SETTINGS)!r} is damaged: not the settings hetswarm writes")
        diff = [f"{k}: {old.get(k)!r} → {v!r}" for k, v in settings.items() if old.get(k) != v]
        if diff:
            raise UserError(
                f"{str(out)!r} was made with other settings ({'; '.join(diff)}); choose another --out or the same settings"
            )
        return directory

    def write_settings(self) -> None:
        """OUT/replicate.json, once (a resume keeps the first)."""
        if not (self.path / self.SETTINGS).is_file():
            integrity.write_files(self.path, {self.SETTINGS: json_bytes(self.settings)})

    def writing_figure(self):
        """The forest plot's files, written inside this context two-phase with the checksums."""
        return integrity.writing(self.path, [f"{self.FIGURE}.png", f"{self.FIGURE}.pdf"])


class AblationDirectory(_StudyDirectory):
    """An ablation directory; see the module's docstring for the files."""

    KIND = "ablation"
    TABLE = "ablation.json"
    PAGES = ("ablation.md", "ablation.html")
    FILES = (TABLE, *PAGES)

    @staticmethod
    def _valid(data: dict) -> bool:
        rows = data.get("variants")
        return isinstance(rows, list) and all(isinstance(r, dict) and isinstance(r.get("verdicts"), dict) for r in rows)

    @classmethod
    def looks_like(cls, path) -> bool:
        return (Path(path) / cls.TABLE).is_file()

    @staticmethod
    def members(path) -> list[Path]:
        return [
            child
            for child in sorted(Path(path).iterdir())
            if child.is_dir() and ((child / CONFIG).exists() or (child / integrity.FILE).exists())
        ]

    @staticmethod
    def variant_path(path, model: str) -> Path:
        return Path(path) / model

    def variant(self, model: str) -> ValidatedRun:
        """Variant `model`'s run directory and its validation, each verified once."""
        return ValidatedRun.open(self.variant_path(self.path, model))

    def replication(self, model: str) -> ReplicationDirectory:
        """Variant `model`'s replication (`ablate --seeds`), verified."""
        return ReplicationDirectory.open(self.variant_path(self.path, model))

    @property
    def rows(self) -> list[dict]:
        return self.data["variants"]
