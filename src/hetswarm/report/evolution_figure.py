"""Figure 5 of the paper: population fitness over generations (all runs), genotype sd of the best run;
for a quality-diversity kind (map-elites) also the archive's coverage and QD-score over generations."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hetswarm.errors import UserError

if TYPE_CHECKING:
    from hetswarm.evolve.directory import RunDirectory


def evolution_curves(runs: RunDirectory) -> dict[str, np.ndarray]:
    """The figure's numbers from a run directory's histories (generations 1 … G, runs that have any).

    mean, sd, best (G,): the population's mean and sd of median fitness and its maximum, each averaged
    over the runs that reached that generation; genotype_sd (G_best, K + 1) of the best run, whose index
    is `best_run`.
    """
    from hetswarm.evolve.history import genotype_sd

    histories = {run.index: run.history for run in runs.runs if run.history.generations}
    if not histories:
        raise UserError(f"{str(runs.path)!r} has no generation recorded yet; nothing to plot")
    longest = max(h.generations for h in histories.values())
    stats = np.full((3, len(histories), longest), np.nan)
    for i, h in enumerate(histories.values()):
        g = h.generations
        stats[0, i, :g], stats[1, i, :g], stats[2, i, :g] = h.fitness.mean(1), h.fitness.std(1), h.fitness.max(1)
    best_run = max(histories, key=lambda r: (histories[r].best()[2], -r))
    curves = {
        "generation": np.arange(1, longest + 1),
        "mean": np.nanmean(stats[0], axis=0),
        "sd": np.nanmean(stats[1], axis=0),
        "best": np.nanmean(stats[2], axis=0),
        "runs": np.array([np.sum(~np.isnan(stats[0, :, g])) for g in range(longest)]),
        "genotype_sd": genotype_sd(histories[best_run].genomes, runs.config.controller.n_groups),
        "best_run": np.asarray(best_run),
    }
    curves.update(archive_curves(runs, histories, longest))
    return curves


def archive_curves(runs: RunDirectory, histories: dict, longest: int) -> dict[str, np.ndarray]:
    """coverage and qd_score (G,) averaged over the runs that reached each generation, for a kind with an
    archive (docs/optimisers.md); none for the evolution strategies."""
    if not runs.keeps_archive:
        return {}
    stats = np.full((2, len(histories), longest), np.nan)
    for i, run in enumerate(histories):
        arch = runs.run(run).archive
        stats[0, i, : arch.generations], stats[1, i, : arch.generations] = arch.coverage, arch.qd_score
    return {"coverage": np.nanmean(stats[0], axis=0), "qd_score": np.nanmean(stats[1], axis=0)}


def plot_evolution(runs: RunDirectory, stem) -> list[Path]:
    """Write Figure 5 as STEM.png and STEM.pdf; return the two paths."""
    from hetswarm.report import style

    curves = evolution_curves(runs)
    stem = Path(stem)
    if not stem.parent.is_dir():
        raise UserError(f"cannot write the figure: directory {str(stem.parent)!r} does not exist")
    style.apply()
    import matplotlib.pyplot as plt

    gen, mean, sd = curves["generation"], curves["mean"], curves["sd"]
    qd = "coverage" in curves
    fig, axes = plt.subplots(4 if qd else 2, 1, figsize=(7.2, 9.6 if qd else 5.2), sharex=True, constrained_layout=True)
    top, bottom = axes[0], axes[1]
    n_runs = int(curves["runs"].max())
    top.fill_between(gen, mean - sd, mean + sd, color=style.SWARM_COLOUR, alpha=0.15, linewidth=0, label="± sd")
    top.plot(gen, mean, color=style.SWARM_COLOUR, label="population mean")
    top.plot(gen, curves["best"], "o", color=style.group_colour(2), markersize=3, label="generation maximum")
    top.set_ylabel("fitness")
    top.set_title(f"Population fitness, averaged over {n_runs} run{'s' if n_runs > 1 else ''}")
    top.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    gsd = curves["genotype_sd"]
    g_best = np.arange(1, gsd.shape[0] + 1)
    for k in range(gsd.shape[1] - 1):
        bottom.plot(g_best, gsd[:, k], color=style.group_colour(k), label=f"group {k}")
    bottom.plot(g_best, gsd[:, -1], color=style.SWARM_COLOUR, linestyle="--", label="all")
    bottom.set_ylabel("genotype sd")
    axes[-1].set_xlabel("generation")
    bottom.set_title(f"Genotype variation of the best run (run {int(curves['best_run'])})")
    bottom.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    if qd:
        runs_note = f"averaged over {n_runs} run{'s' if n_runs > 1 else ''}"
        axes[2].plot(gen, 100 * curves["coverage"], color=style.SWARM_COLOUR)
        axes[2].set_ylabel("coverage (% of cells)")
        axes[2].set_title(f"Archive coverage, {runs_note}")
        axes[3].plot(gen, curves["qd_score"], color=style.SWARM_COLOUR)
        axes[3].set_ylabel("QD-score")
        axes[3].set_title(f"QD-score (sum of the elites' fitness), {runs_note}")
    paths = style.save(fig, stem)
    plt.close(fig)
    return paths
