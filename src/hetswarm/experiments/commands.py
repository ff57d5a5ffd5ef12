"""`hetswarm validate`, `hetswarm report` and `hetswarm reproduce` (SPEC §8, issue 4)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Optional

import typer

from hetswarm.errors import UserError
from hetswarm.io import writable_dir

SCALES = ("smoke", "quick", "paper")


def validate(
    runs_dir: Path = typer.Argument(..., help="A run directory written by `hetswarm evolve` (its best controller is validated)."),
    controller: Optional[Path] = typer.Option(None, help="Validate this controller file (.json, a SavedController) instead."),
    reps: int = typer.Option(60, help="Episodes per condition (SPEC §8: 60)."),
    seed: int = typer.Option(0, help="Experiment seed: episode seeds are (seed, experiment, configuration, repetition)."),
    only: Optional[str] = typer.Option(None, help="Comma-separated experiments: retest, ratios, regulator, adaptive, "
                                                  "periods, scalability, robustness, aggregate (default: all)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Output directory (default RUNS_DIR/validation)."),
    duration: Optional[float] = typer.Option(None, help="Episode length in seconds (default: the training task's)."),
    regulator: str = typer.Option("derived", help="Regulator of the adaptive controller: derived (from the ratio "
                                                  "results), paper, or a regulator .toml file."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Only the last line."),
) -> None:
    """Run the validation experiments of SPEC §8 on the best controller; resumes an interrupted run."""
    from hetswarm.experiments.registry import parse_only
    from hetswarm.experiments.validate import load_controller, run_validation

    parse_only(only)
    ctrl = load_controller(runs_dir, controller)
    target = out if out is not None else Path(runs_dir) / "validation"
    start = time.perf_counter()
    run_validation(ctrl, target, reps=reps, seed=seed, only=only, duration=duration, regulator=regulator,
                   echo=(lambda _: None) if quiet else typer.echo)
    typer.echo(f"validation done in {time.perf_counter() - start:.1f} s: {target}")


def report(
    runs_dir: Path = typer.Argument(..., help="A run directory with a validation (see `hetswarm validate`)."),
    validation: Optional[Path] = typer.Option(None, help="Validation directory inside RUNS_DIR (default RUNS_DIR/validation)."),
) -> None:
    """Write RUNS_DIR/report.md and a self-contained RUNS_DIR/report.html."""
    from hetswarm.report.report import write_report

    md, page = write_report(runs_dir, validation)
    typer.echo(f"report: {page} (and {md})")


def reproduce(
    scale: str = typer.Option("quick", help="smoke (≤ 1 min), quick (≈ 5 min) or paper (SPEC's values everywhere)."),
    out: Optional[Path] = typer.Option(None, "--out", "-o", help="Run directory (default runs/reproduce-<scale>)."),
    seed: int = typer.Option(0, help="Validation seed."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Fewer progress lines."),
) -> None:
    """Evolve, validate and report in one go: the paper's whole pipeline at the chosen scale."""
    if scale not in SCALES:
        raise UserError(f"unknown scale {scale!r}; valid: {', '.join(SCALES)}")
    from hetswarm.config import load_config
    from hetswarm.evolve import finished_best, run_experiment
    from hetswarm.experiments.scales import validation_scale
    from hetswarm.experiments.validate import run_validation
    from hetswarm.report.report import write_report

    target = out if out is not None else Path("runs") / f"reproduce-{scale}"
    writable_dir(target)  # created with its parents when the first file is written
    config = load_config(scale)
    vscale = validation_scale(scale)
    start = time.perf_counter()
    echo = (lambda _: None) if quiet else typer.echo
    typer.echo(f"[1/3] evolution ({scale}: {config.runs} run(s) × {config.optimiser.generations} generations) → {target}")
    run_experiment(config, target, quiet=quiet)
    t_evolve = time.perf_counter() - start
    typer.echo(f"[2/3] validation ({vscale.reps} repetitions per condition) after {t_evolve:.0f} s")
    run_validation(finished_best(target), target / "validation", reps=vscale.reps, seed=seed,
                   duration=vscale.duration, echo=echo)
    t_validate = time.perf_counter() - start - t_evolve
    typer.echo(f"[3/3] report after {time.perf_counter() - start:.0f} s (evolution {t_evolve:.0f} s, validation {t_validate:.0f} s)")
    md, page = write_report(target)
    typer.echo(f"done in {time.perf_counter() - start:.0f} s; report: {page}")


def register(app: typer.Typer) -> None:
    app.command()(validate)
    app.command()(report)
    app.command()(reproduce)
