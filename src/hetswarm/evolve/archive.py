"""A quality-diversity run's archive read from its run directory (issue 12): the elites of a cell, `--elite`.

The file's format is hetswarm.evolve.optimisers.qd_archive (written by the map-elites kind).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hetswarm.errors import UserError
from hetswarm.evolve.optimisers.qd_archive import ARCHIVE, Archive, read_archive
from hetswarm.io import load_npz


def has_archive(config) -> bool:
    """Whether the config's optimiser kind keeps an archive (a module attribute HAS_ARCHIVE of the kind)."""
    from hetswarm.evolve import optimisers

    return bool(getattr(optimisers.optimiser_kind(config.optimiser.kind), "HAS_ARCHIVE", False))


def require_archive(out_dir, config) -> None:
    """One line for a run directory whose kind keeps no archive."""
    if not has_archive(config):
        raise UserError(f"{str(out_dir)!r} has no archive: it was evolved with kind {config.optimiser.kind!r}")


def load_archive(out_dir, run: int = 0, config=None) -> Archive:
    """Run `run`'s archive in the run directory `out_dir` (checked against its files, issue 8); needs no pyribs."""
    from hetswarm.evolve import rundir

    out_dir = Path(out_dir)
    config = rundir.saved_config(out_dir) if config is None else config
    require_archive(out_dir, config)
    if not (isinstance(run, int) and 0 <= run < config.runs):
        raise UserError(f"run {run!r} is not a run of {str(out_dir)!r}: it has runs 0 to {config.runs - 1}")
    _, history = rundir.open_run(out_dir, config, run)
    path = rundir.run_path(out_dir, run) / ARCHIVE
    if not history.generations or not path.is_file():
        raise UserError(f"run {run} of {str(out_dir)!r} has no generation recorded yet: its archive is empty")
    arch = read_archive(load_npz(path), history, repr(str(path)), run)
    opt = config.optimiser
    if arch.descriptors != tuple(opt.descriptors) or arch.cells != tuple(opt.cells):
        raise UserError(f"{str(path)!r} is corrupted: its grid is not the config's ({', '.join(opt.descriptors)})")
    return arch


def recorded_runs(out_dir, config) -> list[int]:
    """The runs of `out_dir` that have an archive (≥ 1 generation)."""
    from hetswarm.evolve import rundir

    return [r for r in range(config.runs) if (rundir.run_path(out_dir, r) / ARCHIVE).is_file()]


def parse_cell(text: str, cells: tuple[int, ...], names: tuple[str, ...]) -> tuple[int, ...] | None:
    """`--elite CELL`: one bin index per descriptor, comma-separated ('3,7,2'), or 'best' (None)."""
    text = str(text).strip()
    if text == "best":
        return None
    example = ",".join(str(c // 2) for c in cells)
    parts = [p.strip() for p in text.split(",")]
    if not all(p.isdigit() and len(p) <= 9 for p in parts):
        raise UserError(f"--elite must be one cell index per descriptor like {example}, or best; got {text!r}")
    if len(parts) != len(cells):
        raise UserError(
            f"--elite {text} gives {len(parts)} cell indices but the archive has {len(cells)} descriptors "
            f"({', '.join(names)}): give {len(cells)}, like {example}, or best"
        )
    cell = tuple(int(p) for p in parts)
    for i, n, name in zip(cell, cells, names):
        if i >= n:
            raise UserError(f"--elite {text}: cell index {i} of {name} is outside 0 to {n - 1}")
    return cell


def elite_controller(out_dir, text: str, run: int | None = None):
    """(SavedController, cell) of `--elite CELL` in the final archives of `out_dir`'s finished runs: that
    cell's elite in run `run`, or by default in the run whose elite there is best (the lowest run on ties);
    'best' is the best elite of all. One line for a run directory without archives, a bad or empty cell."""
    from hetswarm.controller import SavedController
    from hetswarm.evolve import rundir

    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise UserError(f"runs directory {str(out_dir)!r} does not exist")
    rundir.verify_run_dir(out_dir)
    config = rundir.saved_config(out_dir)
    require_archive(out_dir, config)
    runs = rundir.finished_runs(out_dir, config)
    if run is not None:
        if not (isinstance(run, int) and 0 <= run < config.runs):
            raise UserError(f"--run {run!r} is not a run of {str(out_dir)!r}: it has runs 0 to {config.runs - 1}")
        if run not in runs:
            raise UserError(f"run {run} of {str(out_dir)!r} has not finished; run `hetswarm evolve` on it to finish it")
        runs = [run]
    if not runs:
        raise UserError(f"no run in {str(out_dir)!r} has finished yet; run `hetswarm evolve` on it to finish one")
    opt = config.optimiser
    cell = parse_cell(text, tuple(opt.cells), tuple(opt.descriptors))
    found = []  # (fitness, -run, cell, run, elite)
    for r in runs:
        arch = load_archive(out_dir, r, config)
        grid = arch.fitness_grid()
        if cell is None and np.any(~np.isnan(grid)):
            best = tuple(int(i) for i in np.unravel_index(int(np.nanargmax(grid)), arch.cells))
            found.append((arch.elite(best), r, best))
        elif cell is not None and arch.elite(cell) is not None:
            found.append((arch.elite(cell), r, cell))
    if not found:
        where = f"run {runs[0]}'s final archive" if run is not None else "the final archive of every finished run"
        raise UserError(
            f"--elite {text}: cell {cell} is empty in {where}; `hetswarm plot archive` shows the full cells"
        )
    elite, r, chosen = max(found, key=lambda item: (item[0].fitness, -item[1]))
    networks, _ = rundir.open_run(out_dir, config, r)
    ctrl = SavedController(
        elite.genome.copy(), networks, elite.fitness, r, elite.generation, elite.candidate, config.to_task()
    )
    return ctrl, chosen
