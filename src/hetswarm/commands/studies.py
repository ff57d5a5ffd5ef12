"""`hetswarm reproduce`, `ablate` and `replicate` (SPEC §7–§10, docs/fidelity.md, docs/replication.md).

Each turns its options into a checked study of hetswarm.studies (every setting of every stage
checked before anything is written), runs it with the progress lines printed, and names its page.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from hetswarm.commands import dask_timeout_option
from hetswarm.io import writable_dir


def check_dask(dask: str | None, dask_timeout: float) -> None:
    """--dask and --dask-timeout checked before any stage writes (the scheduler is reached by the evolution)."""
    from hetswarm.evolve.dask_watch import check_timeout
    from hetswarm.evolve.evaluate import parse_dask

    check_timeout(dask_timeout)
    if dask is not None:
        parse_dask(dask)


def reproduce(
    scale: str = typer.Option("quick", help="smoke (≤ 1 min), quick (≈ 5 min) or paper (SPEC's values everywhere)."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Run directory (default runs/reproduce-<scale>)."),
    seed: int = typer.Option(0, help="Validation seed."),
    evolution_seed: int | None = typer.Option(
        None, help="Evolution seed (default: the scale's, e.g. 2024); `replicate` runs several (docs/replication.md)."
    ),
    model: str = typer.Option("paper", help="Model: paper, released, or paper+ASPECT+… (docs/fidelity.md)."),
    fitness: str = typer.Option("light", help="The task: light (the paper's), or a fitness of docs/tasks.md."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Fewer progress lines."),
    select: str = typer.Option("training", help="Which controller is validated: training or reeval (see validate)."),
    reeval_reps: int | None = typer.Option(
        None, help="Re-test episodes per candidate for --select (default: the scale's; smoke 3, else 60)."
    ),
    sizes: str | None = typer.Option(
        None, help="Swarm sizes of the scalability experiment, e.g. 10,20,50,200 (see validate; default 10,20,50)."
    ),
    dask: str | None = typer.Option(None, help="Evaluate the evolution on Dask: a scheduler address or local:N."),
    dask_timeout: float = dask_timeout_option(),
) -> None:
    """Evolve, validate and report in one go: the paper's whole pipeline at the chosen scale."""
    from hetswarm.config import load_config
    from hetswarm.experiments.registry import parse_sizes
    from hetswarm.studies.reproduction import Reproduction, check_scale

    check_scale(scale)
    check_dask(dask, dask_timeout)
    swarm_sizes = parse_sizes(sizes)
    target = out if out is not None else Path("runs") / f"reproduce-{scale}"
    writable_dir(target)  # created with its parents when the first file is written
    overrides = {"model.name": model, "task.fitness": fitness}
    overrides |= {"seed": evolution_seed} if evolution_seed is not None else {}
    config = load_config(scale, overrides)  # the evolution seed is the config's (SPEC §9), validated there
    study = Reproduction.plan(
        config, target, scale, seed=seed, select=select, reeval_reps=reeval_reps, sizes=swarm_sizes
    )
    start = time.perf_counter()
    study.run(echo=typer.echo, quiet=quiet, dask=dask, dask_timeout=dask_timeout)
    typer.echo(f"done in {time.perf_counter() - start:.0f} s; report: {target / 'report.html'}")


def ablate(
    scale: str = typer.Option(
        "quick", help="smoke (≈ 1 min), quick (≈ 17 min on 2 cores) or paper (a cluster's work: --dask)."
    ),
    aspects: str | None = typer.Option(
        None, help="Comma-separated aspects to switch one at a time (default all six: network, wheels, …)."
    ),
    out: Path | None = typer.Option(None, "--out", "-o", help="Ablation directory (default runs/ablate-<scale>)."),
    seed: int = typer.Option(
        0, help="Validation seed (the evolution seeds are the scale's, the same for every variant)."
    ),
    select: str = typer.Option("training", help="Which controller each variant validates: training or reeval."),
    reeval_reps: int | None = typer.Option(
        None, help="Re-test episodes per candidate (default: the scale's; smoke 3, else 60)."
    ),
    dask: str | None = typer.Option(None, help="Evaluate the evolutions on Dask: a scheduler address or local:N."),
    dask_timeout: float = dask_timeout_option(),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Fewer progress lines."),
    seeds: str | None = typer.Option(
        None,
        help="Run every variant over several evolution seeds (a count, or a list such as 1,2,7; see `replicate`): "
        "the table then shows per variant 'holds in k of n' and the pooled effects (docs/replication.md).",
    ),
) -> None:
    """Which difference from the authors' released code moves which finding (docs/fidelity.md).

    For the paper's model, each aspect alone switched to the released code's, and all of them
    together, it evolves (same seeds), validates and reports one run directory per variant, then
    writes OUT/ablation.md and OUT/ablation.html; run again on the same --out to resume.
    """
    from hetswarm.config import load_config
    from hetswarm.experiments.ablation import parse_aspects, variants
    from hetswarm.experiments.replication import parse_seeds
    from hetswarm.studies.ablation import Ablation
    from hetswarm.studies.reproduction import check_scale

    check_scale(scale)
    check_dask(dask, dask_timeout)
    names = variants(parse_aspects(aspects))
    target = out if out is not None else Path("runs") / f"ablate-{scale}"
    writable_dir(target)
    chosen = parse_seeds(seeds, load_config(scale).seed) if seeds is not None else None
    study = Ablation.plan(target, names, scale, seed=seed, select=select, reeval_reps=reeval_reps, seeds=chosen)
    start = time.perf_counter()
    page = study.run(echo=typer.echo, quiet=quiet, dask=dask, dask_timeout=dask_timeout)
    typer.echo(f"done in {time.perf_counter() - start:.0f} s; ablation: {page}")


def replicate(
    scale: str = typer.Option("quick", help="smoke (≈ 25 s a seed), quick (≈ 2 min a seed on 2 cores) or paper."),
    seeds: str = typer.Option(
        "5",
        help="Evolution seeds: a count N (the scale's own seed, then 1, 2, … skipping it) or a list, e.g. 1,2,7.",
    ),
    model: str = typer.Option("paper", help="Model: paper, released, or paper+ASPECT+… (docs/fidelity.md)."),
    out: Path | None = typer.Option(
        None, "--out", "-o", help="Replication directory (default runs/replicate-<scale>)."
    ),
    seed: int = typer.Option(0, help="Validation seed, the same for every evolution seed."),
    dask: str | None = typer.Option(None, help="Evaluate the evolutions on Dask: a scheduler address or local:N."),
    dask_timeout: float = dask_timeout_option(),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="Fewer progress lines."),
) -> None:
    """`reproduce` once per evolution seed, then each finding across the seeds: verdicts, 'holds in k of n',
    effects with 95 % intervals, a random-effects mean and a forest plot; run again on the same --out to resume."""
    from hetswarm import limits
    from hetswarm.config import load_config
    from hetswarm.experiments.replication import parse_seeds
    from hetswarm.studies.replication import Replication, replication_settings
    from hetswarm.studies.reproduction import check_scale

    check_scale(scale)
    check_dask(dask, dask_timeout)
    limits.check_count("--seed", seed, 0, limits.MAX_SEED, "the validation seed")
    chosen = parse_seeds(seeds, load_config(scale).seed)
    target = out if out is not None else Path("runs") / f"replicate-{scale}"
    study = Replication.plan(target, replication_settings(scale, model, chosen, seed, "training"))
    start = time.perf_counter()
    page = study.run(echo=typer.echo, quiet=quiet, dask=dask, dask_timeout=dask_timeout)
    typer.echo(f"done in {time.perf_counter() - start:.0f} s; replication: {page}")


def register(app: typer.Typer) -> None:
    app.command()(reproduce)
    app.command()(ablate)
    app.command()(replicate)
