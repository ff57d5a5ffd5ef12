"""`hetswarm plot archive` (docs/optimisers.md): a quality-diversity run's archive as the QD literature draws it.

Each cell of the grid over the behaviour descriptors is coloured by its elite's fitness (empty cells
blank), like pyribs' grid_archive_heatmap, drawn here with matplotlib alone (no pyribs needed). Two
descriptors give one panel; more give one panel per pair, each cell there the best elite over the
other descriptors' bins; one descriptor gives a strip.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hetswarm.errors import UserError

if TYPE_CHECKING:
    from hetswarm.evolve.directory import Run, RunDirectory

ARCHIVE_CMAP = "viridis"  # perceptually uniform and colour-blind safe, as pyribs' heat-maps


def projection(grid: np.ndarray, i: int, j: int) -> np.ndarray:
    """(cells_i, cells_j): the best fitness over every other descriptor's bins; NaN where all are empty."""
    others = tuple(k for k in range(grid.ndim) if k not in (i, j))
    filled = np.where(np.isnan(grid), -np.inf, grid)
    best = filled.max(axis=others) if others else filled
    best = best if i < j else best.T
    return np.where(np.isneginf(best), np.nan, best)


def default_run(runs: RunDirectory) -> Run:
    """The run whose last archive holds the best elite (the lowest run on ties)."""
    recorded = runs.archived_runs
    if not recorded:
        raise UserError(f"{str(runs.path)!r} has no generation recorded yet; nothing to plot")
    return max(recorded, key=lambda r: (r.archive.best[-1], -r.index))


def plot_archive(runs: RunDirectory, stem, run: int | None = None, generation: int | None = None) -> list[Path]:
    """Write the archive of run `run` (default: the run with the best elite) after `generation` (0-based,
    default the last) as STEM.png and STEM.pdf; return the two paths."""
    from hetswarm.evolve.optimisers.qd_archive import descriptor_label
    from hetswarm.report import style

    runs.require_archive()
    stem = Path(stem)
    if not stem.parent.is_dir():
        raise UserError(f"cannot write the figure: directory {str(stem.parent)!r} does not exist")
    chosen = default_run(runs) if run is None else runs.run(run)
    arch = chosen.archive
    g = arch.generations - 1 if generation is None else generation
    grid = arch.fitness_grid(g)  # (a generation outside the record is one line there)
    d = len(arch.descriptors)
    pairs = list(itertools.combinations(range(d), 2)) if d > 1 else [(0, None)]
    labels = [descriptor_label(name) for name in arch.descriptors]
    style.apply()
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap(ARCHIVE_CMAP).with_extremes(bad="white")  # empty cells
    filled = grid[~np.isnan(grid)]
    vmin, vmax = (float(filled.min()), float(filled.max())) if filled.size else (0.0, 1.0)
    vmax = vmax if vmax > vmin else vmin + 1e-9
    cols = min(len(pairs), 3)
    rows = -(-len(pairs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols + 0.8, 3.2 * rows), squeeze=False, constrained_layout=True)
    image = None
    for ax, (i, j) in zip(axes.flat, pairs):
        (xlo, xhi) = arch.ranges[i]
        if j is None:  # one descriptor: a strip
            data, extent = grid.reshape(1, -1), (xlo, xhi, 0.0, 1.0)
            ax.set_yticks([])
        else:
            (ylo, yhi) = arch.ranges[j]
            data, extent = projection(grid, i, j).T, (xlo, xhi, ylo, yhi)  # rows are the y descriptor
            ax.set_ylabel(labels[j])
            if d > 2:
                rest = [labels[k] for k in range(d) if k not in (i, j)]
                ax.set_title(f"best over {', '.join(rest)}", fontsize=8)
        image = ax.imshow(
            np.ma.masked_invalid(data),
            origin="lower",
            extent=extent,
            aspect="auto",
            cmap=cmap,
            vmin=vmin,
            vmax=vmax,
            interpolation="nearest",
        )
        ax.set_xlabel(labels[i])
        ax.grid(False)
    for ax in list(axes.flat)[len(pairs) :]:
        ax.set_visible(False)
    fig.colorbar(image, ax=axes.ravel().tolist(), label=f"fitness ({runs.config.task.fitness})", shrink=0.9)
    occupied = int(np.sum(~np.isnan(grid)))
    fig.suptitle(
        f"Archive of run {chosen.index} after generation {g}: coverage {100 * arch.coverage[g]:.1f} % "
        f"({occupied} of {arch.n_cells} cells), QD-score {arch.qd_score[g]:.4g}, best {arch.best[g]:.4f}",
        fontsize=9,
    )
    paths = style.save(fig, stem)
    plt.close(fig)
    return paths
