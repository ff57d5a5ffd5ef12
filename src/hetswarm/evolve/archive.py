"""A quality-diversity run's archives in an opened run directory (docs/optimisers.md): `--elite CELL`.

Each run's archive is `RunDirectory.run(r).archive` (hetswarm.evolve.directory); the file's format
is hetswarm.evolve.optimisers.qd_archive (written by the map-elites kind).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hetswarm.errors import UserError

if TYPE_CHECKING:
    from hetswarm.evolve.directory import RunDirectory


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


def elite_controller(runs: RunDirectory, text: str, run: int | None = None):
    """(SavedController, cell) of `--elite CELL` in the final archives of the finished runs: that cell's
    elite in run `run`, or by default in the run whose elite there is best (the lowest run on ties);
    'best' is the best elite of all. One line for a run directory without archives, a bad or empty cell."""
    from hetswarm.controller import SavedController

    config = runs.config
    runs.require_archive()
    finished = runs.finished_runs
    if run is not None:
        chosen_run = runs.run(run, "--run")
        if not chosen_run.finished:
            raise UserError(
                f"run {run} of {str(runs.path)!r} has not finished; run `hetswarm evolve` on it to finish it"
            )
        finished = [chosen_run]
    if not finished:
        raise UserError(f"no run in {str(runs.path)!r} has finished yet; run `hetswarm evolve` on it to finish one")
    opt = config.optimiser
    cell = parse_cell(text, tuple(opt.cells), tuple(opt.descriptors))
    found = []  # (elite, run, cell)
    for r in finished:
        arch = r.archive
        grid = arch.fitness_grid()
        if cell is None and np.any(~np.isnan(grid)):
            best = tuple(int(i) for i in np.unravel_index(int(np.nanargmax(grid)), arch.cells))
            found.append((arch.elite(best), r, best))
        elif cell is not None and arch.elite(cell) is not None:
            found.append((arch.elite(cell), r, cell))
    if not found:
        where = (
            f"run {finished[0].index}'s final archive" if run is not None else "the final archive of every finished run"
        )
        raise UserError(
            f"--elite {text}: cell {cell} is empty in {where}; `hetswarm plot archive` shows the full cells"
        )
    elite, r, chosen = max(found, key=lambda item: (item[0].fitness, -item[1].index))
    ctrl = SavedController(
        elite.genome.copy(), r.networks, elite.fitness, r.index, elite.generation, elite.candidate, config.to_task()
    )
    return ctrl, chosen
