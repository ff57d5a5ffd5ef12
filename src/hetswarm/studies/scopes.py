"""The checksum lists of every directory a study writes (`hetswarm check`, docs/reliability.md).

A run directory has one at its root (ROOT_FILES), one per run (RUN_FILES) and one per validation
inside it; a validation directory lists every file in it; an ablation and a replication list their
own tables and pages, then hold one run directory per variant or seed.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from hetswarm.errors import UserError

Scope = tuple[Path, Callable[[], list[str]]]


def checksum_scopes(directory: Path) -> list[Scope]:
    """(folder, files) for every checksum list a directory has or should have: the run directory's
    root, each run, each validation inside (or the validation directory itself); `files()` lists
    the files hetswarm writes there (what --accept records)."""
    from hetswarm import integrity, locks
    from hetswarm.evolve import rundir
    from hetswarm.experiments.ablation import TABLE as ABLATION_TABLE
    from hetswarm.experiments.replication import SETTINGS as REPLICATION_SETTINGS
    from hetswarm.experiments.validate import MANIFEST
    from hetswarm.report.ablation import FILES as ABLATION_FILES
    from hetswarm.report.replication import FIGURE
    from hetswarm.report.replication import FILES as REPLICATION_FILES

    REPLICATION_FIGURES = (f"{FIGURE}.png", f"{FIGURE}.pdf")

    directory = Path(directory)
    if not directory.is_dir():
        raise UserError(f"{str(directory)!r} is not a directory")

    def named(root: Path, names):
        return lambda: [n for n in names if (root / n).is_file()]

    def everything(root: Path):
        return lambda: sorted(
            p.relative_to(root).as_posix()
            for p in root.rglob("*")
            if p.is_file()
            and p.name not in (integrity.FILE, locks.LOCK)  # the lock's note changes with every writer
            and not (p.name.startswith(".") and p.name.endswith(".tmp"))
        )

    found = []
    if (directory / REPLICATION_SETTINGS).is_file():  # a replication: its own files, then each seed's run directory
        found.append((directory, named(directory, (REPLICATION_SETTINGS, *REPLICATION_FILES, *REPLICATION_FIGURES))))
        for child in sorted(directory.glob("seed-*")):
            if child.is_dir():
                found += checksum_scopes(child)
        return found
    if (directory / ABLATION_TABLE).is_file():  # an ablation: its own files, then each variant's run directory
        found.append((directory, named(directory, ABLATION_FILES)))
        for child in sorted(directory.iterdir()):
            if child.is_dir() and ((child / rundir.CONFIG).exists() or (child / integrity.FILE).exists()):
                found += checksum_scopes(child)
        return found
    if (directory / MANIFEST).is_file():
        found.append((directory, everything(directory)))
    elif (
        (directory / rundir.CONFIG).exists()
        or (directory / rundir.RUNS).is_dir()
        or (directory / integrity.FILE).exists()
    ):
        found.append((directory, named(directory, rundir.ROOT_FILES)))
        for run in sorted((directory / rundir.RUNS).glob("run_*")):
            if run.is_dir():
                found.append((run, named(run, rundir.RUN_FILES)))
        for child in sorted(directory.iterdir()):
            if child.is_dir() and (child / MANIFEST).is_file():
                found.append((child, everything(child)))
    if not found:
        raise UserError(
            f"{str(directory)!r} is not a hetswarm run or validation directory "
            f"(it has no {rundir.CONFIG}, {rundir.RUNS}/ or {MANIFEST})"
        )
    known = {root.resolve() for root, _ in found}
    for extra in sorted(directory.rglob(integrity.FILE)):  # any other checksum list (e.g. a --out inside)
        if extra.parent.resolve() not in known:
            found.append((extra.parent, lambda root=extra.parent: integrity.listed(root)))
    return found


def machine_lines(found: list[Scope], problems: list[str]) -> list[str]:
    """What each run and validation directory among `found` records of where it was made, and one line
    per difference from this process's machine (hetswarm.machine); a damaged record joins `problems`."""
    from hetswarm import machine
    from hetswarm.evolve import rundir
    from hetswarm.experiments.validate import MANIFEST

    lines = []
    for root, _ in found:
        if not any((root / name).is_file() for name in (rundir.CONFIG, MANIFEST, machine.FILE)):
            continue  # a run folder, or a replication's or ablation's own files: not where a machine is recorded
        try:
            lines += [f"{str(root)!r} {line}" for line in machine.report_lines(root)]
        except UserError as exc:
            problems.append(str(exc))
    return lines
