"""A study's small files, copied where a repository or a paper's supplement can keep them.

A replication (`hetswarm replicate`), a reproduction or a validation directory holds two kinds of
file: the tables every number of its reports is computed from (episodes.csv, summaries, settings,
the evolution's progress.csv) and the bulk behind them (histories, traces, replays, videos,
vector figures). `export` copies the first kind, byte for byte, together with every checksum list
of the source as it is; `problems` then checks the copy against those lists, so a copy proves
itself to be what hetswarm wrote, without the files it leaves out. `replication_records`
re-derives a replication's per-seed verdicts and effects from a copy, by the same functions as
`replicate` (hetswarm.experiments.replication), for a test to compare with its replication.json.

Layout: DEST mirrors SOURCE; DEST/results.json records the source and the rule. docs/results/README.md
describes the copies the documentation is written from.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

from hetswarm import integrity
from hetswarm.errors import UserError
from hetswarm.io import read_json, write_bytes, write_json

FORMAT = "hetswarm-results"
VERSION = 1
RECORD = "results.json"
# what is copied: the tables and settings; a figure only where the study's own checksum list at its
# top names it (the replication's forest plot); never histories, traces, replays, videos or PDFs
TABLES = (".json", ".csv", ".md", ".toml")
_NAMED = "files named in a checksum list, with suffix .json, .csv, .md or .toml"
_LISTS = "every checksums.json as it is"
RULE = f"{_NAMED}; .png only where the top directory's checksum list names it; {_LISTS}"
RULE_TABLES = f"{_NAMED}; {_LISTS}"  # export(..., figures=False)


def _lists(root: Path) -> dict[Path, dict[str, dict]]:
    """Every checksum list under `root`: its folder → its entries (UserError if one is damaged)."""
    return {f.parent: integrity.read_manifest(f.parent) for f in sorted(root.rglob(integrity.FILE))}


def _kept(root: Path, folder: Path, rel: str, figures: bool) -> bool:
    suffix = Path(rel).suffix
    return suffix in TABLES or (figures and suffix == ".png" and folder == root)


def export(source, dest, *, figures: bool = True) -> list[str]:
    """Copy SOURCE's small files to DEST (see the module's docstring); returns the copied paths
    relative to DEST. DEST must be new, empty or an earlier copy of the same SOURCE, whose files are
    then brought up to date (a file SOURCE no longer lists is removed). `figures=False`: the tables
    alone, not even the figures the top checksum list names (a copy kept for one experiment's
    numbers)."""
    source, dest = Path(source), Path(dest)
    if not source.is_dir():
        raise UserError(f"study directory {str(source)!r} does not exist")
    if dest.resolve().is_relative_to(source.resolve()):
        raise UserError(f"the copy {str(dest)!r} must lie outside the study {str(source)!r}")
    previous = None
    if dest.exists():
        if (dest / RECORD).is_file():
            previous = read_json(dest / RECORD)
            if not isinstance(previous, dict) or previous.get("format") != FORMAT:
                raise UserError(f"{str(dest / RECORD)!r} is damaged: not a record hetswarm writes")
        elif any(dest.iterdir()):
            raise UserError(f"{str(dest)!r} holds files that are no copy of a study; name a new or empty folder")
    lists = _lists(source)
    if not lists:
        raise UserError(f"{str(source)!r} holds no checksum list: not a directory hetswarm wrote")
    copied, problems = [], []
    for folder, files in lists.items():
        problems += [f"{folder / rel}" for rel, e in files.items() if "pending" in e or "sha256" not in e]
        for rel in [integrity.FILE, *(r for r in files if _kept(source, folder, r, figures))]:
            copied.append(str((folder / rel).relative_to(source)))
    if problems:
        raise UserError(f"{str(source)!r} is being written ({problems[0]} is pending); copy it when it is done")
    changed = _copy(source, dest, copied, previous)
    record = {
        "format": FORMAT,
        "version": VERSION,
        "source": str(source.resolve()),
        "copied": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "rule": RULE if figures else RULE_TABLES,
        "files": sorted(copied),
    }
    if changed or previous is None or any(previous.get(k) != v for k, v in record.items() if k != "copied"):
        write_json(dest / RECORD, record)  # else the copy is as it was, and so is its date
    return sorted(copied)


def _copy(source: Path, dest: Path, rels: list[str], previous: dict | None) -> bool:
    """Each file that differs written atomically (`io.write_bytes`), then the stale ones of an earlier
    copy removed; whether anything changed."""
    changed = False
    for rel in rels:
        data = (source / rel).read_bytes()
        if not (dest / rel).is_file() or (dest / rel).read_bytes() != data:
            write_bytes(dest / rel, data)
            changed = True
    for rel in set((previous or {}).get("files", ())) - set(rels):
        changed |= (dest / rel).is_file()
        (dest / rel).unlink(missing_ok=True)
    return changed


def problems(dest) -> list[str]:
    """What is wrong with the copy at DEST, one line each: a copied file whose bytes differ from its
    source's checksum list, a file the record names but that is missing, or a file no list covers."""
    dest = Path(dest)
    if not (dest / RECORD).is_file():
        return [f"{str(dest)!r} is no copy of a study (no {RECORD})"]
    record = read_json(dest / RECORD)
    if not isinstance(record, dict) or record.get("format") != FORMAT or not isinstance(record.get("files"), list):
        return [f"{str(dest / RECORD)!r} is damaged: not a record hetswarm writes"]
    out = []
    covered = {}
    for folder, files in _lists(dest).items():
        for rel, entry in files.items():
            covered[(folder / rel).relative_to(dest).as_posix()] = entry
    for rel in record["files"]:
        path = dest / rel
        if not path.is_file():
            out.append(f"{rel}: missing")
        elif Path(rel).name != integrity.FILE:
            entry = covered.get(Path(rel).as_posix())
            if entry is None:
                out.append(f"{rel}: in no checksum list")
            elif integrity.file_digest(path) != {"size": entry["size"], "sha256": entry["sha256"]}:
                out.append(f"{rel}: not the bytes its checksum list records")
    named = set(record["files"]) | {RECORD}
    out += [
        f"{p.relative_to(dest).as_posix()}: not part of the copy"
        for p in sorted(dest.rglob("*"))
        if p.is_file() and p.relative_to(dest).as_posix() not in named
    ]
    return out


def replication_records(dest) -> tuple[dict, list[dict]]:
    """A copied replication's settings (replicate.json) and, for every seed whose validation is
    there, its record as `replicate` computes it (hetswarm.experiments.replication.validation_record),
    in the settings' seed order."""
    from hetswarm.experiments.replication import validation_record
    from hetswarm.experiments.study_dirs import ReplicationDirectory
    from hetswarm.experiments.validation_dir import ValidationDirectory

    dest = Path(dest)
    settings = read_json(dest / ReplicationDirectory.SETTINGS)
    records = []
    for seed in settings["seeds"]:
        folder = ReplicationDirectory.seed_path(dest, seed)
        if (folder / "validation" / "manifest.json").is_file() and (folder / "best.json").is_file():
            best = read_json(folder / "best.json")
            val = ValidationDirectory.read(folder / "validation")
            records.append(validation_record(val, seed, folder.name, best["fitness"]))
    return settings, records
