"""`hetswarm evolve`, `hetswarm plot evolution` and `hetswarm plot archive`."""

from __future__ import annotations

from pathlib import Path

import typer

from hetswarm import locks
from hetswarm.commands import dask_timeout_option
from hetswarm.errors import UserError
from hetswarm.evolve.dask_watch import check_timeout
from hetswarm.io import ensure_dir

# `hetswarm plot …`: a new figure of a run directory is one more command on this group, here
plot_app = typer.Typer(name="plot", help="Figures from a run directory.", no_args_is_help=True)


def _groups(text: str) -> dict:
    """--groups K (an even split of N) or --groups 10,10 (robots per group)."""
    from hetswarm.model.task import parse_counts

    text = text.strip()
    if "," in text:
        return {"counts": list(parse_counts(text))}
    if not text.isdigit() or len(text) > 9 or int(text) < 1:
        raise UserError(f"--groups must be a number of groups ≥ 1 (e.g. 2) or counts like 10,10, got {text!r}")
    return {"n_groups": int(text)}


def evolve(
    config: str | None = typer.Argument(None, help="Experiment TOML file, or a preset name (paper, quick, smoke)."),
    preset: str | None = typer.Option(None, help="Built-in preset: paper, quick or smoke."),
    generations: int | None = typer.Option(None, help="Generations per run."),
    runs: int | None = typer.Option(None, help="Independent runs (seeds, reservoirs)."),
    popsize: int | None = typer.Option(None, help="Population size λ: genomes per generation."),
    reps: int | None = typer.Option(None, help="Episodes per candidate; its fitness is their median."),
    groups: str | None = typer.Option(None, help="Sub-groups: K (N split evenly) or robots per group, e.g. 10,10."),
    duration: float | None = typer.Option(None, help="Episode length in seconds."),
    seed: int | None = typer.Option(None, help="Experiment seed."),
    controller: str | None = typer.Option(None, help="Controller kind (\\[controller] kind): reservoir, mlp, …"),
    fitness: str | None = typer.Option(None, help="Fitness function (\\[task] fitness): light, flocking, …"),
    model: str | None = typer.Option(
        None, help="Model (\\[model] name): paper, released, or paper+ASPECT+… (docs/fidelity.md)."
    ),
    optimiser: str | None = typer.Option(
        None,
        "--optimiser",
        help="Optimiser (\\[optimiser] kind): cma (the paper's), evosax, map-elites (docs/optimisers.md); "
        "its other options come from the config file.",
    ),
    out: Path | None = typer.Option(None, "--out", "-o", help="Run directory (default runs/<config name>)."),
    dask: str | None = typer.Option(None, help="Evaluate on Dask: a scheduler address, or local:N worker processes."),
    dask_timeout: float = dask_timeout_option(),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars or log lines; one summary line per run."),
) -> None:
    """Evolve swarm controllers (SPEC §7; CMA-ES unless \\[optimiser] kind says otherwise); run again on the same
    --out to resume."""
    from hetswarm.config import load_config
    from hetswarm.evolve.loop import run_experiment

    if config is not None and preset is not None:
        raise UserError("give either a config file or --preset, not both")
    source = preset if preset is not None else config
    if source is None:
        raise UserError("give a config TOML file or --preset (paper, quick, smoke)")
    overrides = {
        "generations": generations,
        "runs": runs,
        "popsize": popsize,
        "reps": reps,
        "duration": duration,
        "seed": seed,
        "controller.kind": controller,
        "task.fitness": fitness,
        "model.name": model,
        "optimiser.kind": optimiser,
    }
    if groups is not None:
        overrides.update(_groups(groups))
    check_timeout(dask_timeout)
    experiment = load_config(source, overrides)
    out_dir = out if out is not None else Path("runs") / experiment.name
    created = not out_dir.exists()  # (an existing one is the run directory's to check)
    if created:
        ensure_dir(out_dir)  # a file in the way or a place like /proc fails here, before any work
    try:
        run_experiment(experiment, out_dir, dask=dask, quiet=quiet, dask_timeout=dask_timeout)
    except BaseException:
        if created and out_dir.is_dir() and {p.name for p in out_dir.iterdir()} <= {locks.LOCK}:
            (out_dir / locks.LOCK).unlink(missing_ok=True)  # refused before any result was written:
            out_dir.rmdir()  # leave no folder behind, nor the lock of a writer that has gone
        raise


@plot_app.command("evolution")
def plot_evolution_command(
    run_dir: Path = typer.Argument(..., help="A run directory written by `hetswarm evolve`."),
    out: Path | None = typer.Option(
        None, "--out", "-o", help="Output STEM: writes STEM.png and STEM.pdf (default DIR/evolution)."
    ),
) -> None:
    """Figure 5 of the paper: population fitness over generations, and genotype sd per group."""
    from hetswarm.evolve.directory import RunDirectory
    from hetswarm.report.evolution_figure import plot_evolution

    for path in plot_evolution(RunDirectory.open(run_dir), out if out is not None else Path(run_dir) / "evolution"):
        typer.echo(str(path))


@plot_app.command("archive")
def plot_archive_command(
    run_dir: Path = typer.Argument(..., help="A run directory of a quality-diversity kind (map-elites)."),
    run: int | None = typer.Option(None, help="Which run's archive (default: the run with the best elite)."),
    generation: int | None = typer.Option(
        None, help="The archive after this generation (0-based, as best.json counts; default the last)."
    ),
    out: Path | None = typer.Option(
        None, "--out", "-o", help="Output STEM: writes STEM.png and STEM.pdf (default DIR/archive)."
    ),
) -> None:
    """The archive as a heat-map over the behaviour descriptors: each cell its elite's fitness (docs/optimisers.md)."""
    from hetswarm.evolve.directory import RunDirectory
    from hetswarm.report.archive_figure import plot_archive

    stem = out if out is not None else Path(run_dir) / "archive"
    for path in plot_archive(RunDirectory.open(run_dir), stem, run=run, generation=generation):
        typer.echo(str(path))


def register(app: typer.Typer) -> None:
    app.command()(evolve)
    app.add_typer(plot_app, name="plot")
