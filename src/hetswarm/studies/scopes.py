"""The checksum lists of every directory a study writes (`hetswarm check`, docs/reliability.md).

Each kind of directory says which lists it has (its class's `checksum_lists`, which opens nothing, so
that a damaged directory is still listed): a run directory one at its root and one per run, then one
per validation inside it; a validation directory one of every file in it; an ablation and a
replication one of their own tables and pages, then one run directory per variant or seed.
"""

from __future__ import annotations

from pathlib import Path

from hetswarm.errors import UserError


def checksum_scopes(directory: Path) -> list:
    """Every checksum list (hetswarm.evolve.directory.ChecksumList) a directory has or should have: the run
    directory's root, each run, each validation inside (or the validation directory itself), and any
    other checksums.json below; `files()` lists the files hetswarm writes there (what --accept records)."""
    from hetswarm import integrity
    from hetswarm.evolve.directory import CONFIG, ChecksumList, RunDirectory
    from hetswarm.evolve.run_folder import RUNS
    from hetswarm.experiments.study_dirs import AblationDirectory, ReplicationDirectory
    from hetswarm.experiments.validation_dir import ValidationDirectory
    from hetswarm.experiments.validation_settings import MANIFEST

    directory = Path(directory)
    if not directory.is_dir():
        raise UserError(f"{str(directory)!r} is not a directory")
    for study in (ReplicationDirectory, AblationDirectory):  # their own files, then each member's run directory
        if study.looks_like(directory):
            found = study.checksum_lists(directory)
            for member in study.members(directory):
                found += checksum_scopes(member)
            return found
    found = []
    if ValidationDirectory.looks_like(directory):
        found += ValidationDirectory.checksum_lists(directory)
    elif RunDirectory.looks_like(directory) or (directory / integrity.FILE).exists():
        found += RunDirectory.checksum_lists(directory)
        for child in sorted(directory.iterdir()):
            if child.is_dir() and ValidationDirectory.looks_like(child):
                found += ValidationDirectory.checksum_lists(child)
    if not found:
        raise UserError(
            f"{str(directory)!r} is not a hetswarm run or validation directory "
            f"(it has no {CONFIG}, {RUNS}/ or {MANIFEST})"
        )
    known = {scope.root.resolve() for scope in found}
    for extra in sorted(directory.rglob(integrity.FILE)):  # any other checksum list (e.g. a --out inside)
        root = extra.parent
        if root.resolve() not in known:
            kind = ValidationDirectory if ValidationDirectory.looks_like(root) else RunDirectory
            record = kind.checksum_lists(root)[0].machine  # its machine record, if it keeps one
            found.append(ChecksumList(root, lambda root=root: integrity.listed(root), record))
    return found


def machine_lines(found: list, problems: list[str]) -> list[str]:
    """What each run and validation directory among `found` records of where it was made, and one line
    per difference from this process's machine (hetswarm.machine); a damaged record joins `problems`."""
    from hetswarm import machine

    lines = []
    for scope in found:
        if scope.machine is None:
            continue  # a run folder, or a replication's or ablation's own files: not where a machine is recorded
        try:
            lines += [f"{str(scope.root)!r} {line}" for line in machine.report_lines(scope.machine())]
        except UserError as exc:
            problems.append(str(exc))
    return lines
