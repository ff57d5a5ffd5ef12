"""`hetswarm validate` and `hetswarm report` (SPEC §8, §10): options in, a validation and a report out.

The validation's stages are hetswarm.studies.validation's (the `--select` pick, the simulation,
the drawings); this module parses the options and prints.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from hetswarm.errors import UserError


def validate(
    runs_dir: Path = typer.Argument(
        ..., help="A run directory written by `hetswarm evolve` (its best controller is validated)."
    ),
    controller: Path | None = typer.Option(
        None, help="Validate this controller file (.json, a SavedController) instead."
    ),
    reps: int = typer.Option(60, help="Episodes per condition (SPEC §8: 60)."),
    seed: int = typer.Option(
        0, help="Experiment seed: episode seeds are (seed, experiment, configuration, repetition)."
    ),
    only: str | None = typer.Option(
        None,
        help="Comma-separated experiments: retest, ratios, regulator, adaptive, "
        "periods, scalability, robustness, aggregate (default: all of these), transfer (docs/physics.md: "
        "under both engines; only when named).",
    ),
    out: Path | None = typer.Option(None, "--out", "-o", help="Output directory (default RUNS_DIR/validation)."),
    duration: float | None = typer.Option(None, help="Episode length in seconds (default: the training task's)."),
    regulator: str | None = typer.Option(
        None,
        help="Regulator of the adaptive controller: derived (from the ratio results; the default), "
        "paper, released (the default under the released regulator aspect), or a regulator .toml file.",
    ),
    model: str | None = typer.Option(
        None,
        help="Model to validate under (docs/fidelity.md): default the one the controller was evolved under; "
        "any aspect but the network may change.",
    ),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Only the last line."),
    select: str = typer.Option(
        "training",
        help="Which controller: training (the highest training fitness, as the paper) or reeval (the best "
        "mean of the runs' top candidates re-tested on --reeval-reps episodes); both are re-tested.",
    ),
    reeval_reps: int = typer.Option(60, help="Re-test episodes per candidate for --select (the same for all)."),
    sizes: str | None = typer.Option(
        None,
        help="Comma-separated swarm sizes of the scalability experiment (§8.5), run in ascending order "
        "(default: the paper's 10,20,50); the spawn box grows with √N (§2).",
    ),
    elite: str | None = typer.Option(
        None,
        help="Validate an elite of a map-elites run's final archive: its cell, one bin index per descriptor "
        "(e.g. 3,7,2), or best; from the run whose elite there is best unless --run is given.",
    ),
    run: int | None = typer.Option(None, help="With --elite: the run whose archive the elite is taken from."),
    engine: str = typer.Option(
        "kinematic", help="What moves the robots: kinematic (SPEC §3) or mujoco (rigid bodies, docs/physics.md)."
    ),
    workers: int | None = typer.Option(None, help="Processes of the mujoco engine (default: one per core)."),
) -> None:
    """Run the validation experiments of SPEC §8 on the best controller; resumes an interrupted run."""
    from hetswarm import limits
    from hetswarm.controller import SavedController
    from hetswarm.evolve.directory import RunDirectory
    from hetswarm.experiments.registry import parse_only, parse_sizes
    from hetswarm.experiments.selection import check_select
    from hetswarm.sim.physics import check_engine
    from hetswarm.studies.validation import reading_run, select_controller, validate_and_draw, writing_validation

    parse_only(only)
    swarm_sizes = parse_sizes(sizes)
    # transfer runs MuJoCo whatever --engine says: its import is checked before anything runs
    engine_name = check_engine(engine, workers, needed="transfer" in parse_only(only))
    check_select(select)
    limits.check_count("--reeval-reps", reeval_reps, 1, limits.MAX_REPS, "re-test episodes per candidate")
    if controller is not None and select == "reeval":
        raise UserError(
            "--select reeval re-tests a run directory's best candidates, and --controller FILE has none "
            "to re-evaluate: drop one of the two options"
        )
    check_elite_options(elite, run, controller, select)
    if model is not None:
        from hetswarm.model.fidelity import Model

        Model.parse(model)  # a bad name fails before the run directory is read
    target = out if out is not None else Path(runs_dir) / "validation"
    settings = {
        "reps": reps,
        "seed": seed,
        "duration": duration,
        "regulator": regulator,
        "model": model,
        "sizes": swarm_sizes,
        "engine": engine_name,
        "workers": workers,
    }
    with reading_run(runs_dir, "validate", target):
        runs = RunDirectory.open(runs_dir) if controller is None else None  # verified once, read by every stage
        if elite is not None:
            from hetswarm.evolve.archive import elite_controller

            ctrl, cell = elite_controller(runs, elite, run)
            (typer.echo if not quiet else (lambda _: None))(
                f"elite of cell {','.join(map(str, cell))}: run {ctrl.run} generation {ctrl.generation} "
                f"candidate {ctrl.candidate}, training fitness {ctrl.fitness:.4f}"
            )
        else:
            ctrl = runs.best if runs is not None else SavedController.load(controller)
        start = time.perf_counter()
        echo = (lambda _: None) if quiet else typer.echo
        picked = controller is None and elite is None  # the run directory's pick, by --select
        with writing_validation(ctrl, target, "validate", settings):
            if picked:
                ctrl = select_controller(runs, target, select=select, reeval_reps=reeval_reps, echo=echo, **settings)
            validate_and_draw(
                ctrl, target, only=only, echo=echo, select=select if picked else None, elite=elite, **settings
            )
    typer.echo(f"validation done in {time.perf_counter() - start:.1f} s: {target}")


def check_elite_options(elite: str | None, run: int | None, controller, select: str) -> None:
    """`--elite` picks the controller itself: not with --controller or --select reeval; --run only with it."""
    if elite is None:
        if run is not None:
            raise UserError("--run chooses the archive of --elite: give --elite CELL too, or drop --run")
        return
    if controller is not None:
        raise UserError(
            "--elite picks an elite of the run directory's archive and --controller FILE gives another "
            "controller: drop one of the two options"
        )
    if select == "reeval":
        raise UserError(
            "--elite picks the elite of an archive cell and --select reeval the best re-tested candidate: "
            "drop one of the two options"
        )


def report(
    runs_dir: Path = typer.Argument(..., help="A run directory with a validation (see `hetswarm validate`)."),
    validation: Path | None = typer.Option(
        None, help="Validation directory inside RUNS_DIR (default RUNS_DIR/validation)."
    ),
) -> None:
    """Write RUNS_DIR/report.md and a self-contained RUNS_DIR/report.html."""
    from hetswarm.report.report import report_directory

    md, page = report_directory(runs_dir, validation)
    typer.echo(f"report: {page} (and {md})")


def register(app: typer.Typer) -> None:
    app.command()(validate)
    app.command()(report)
