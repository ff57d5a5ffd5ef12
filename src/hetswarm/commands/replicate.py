"""`hetswarm replicate` (issue 14, docs/replication.md): `reproduce` over several evolution seeds, then
every finding's verdict per seed and its effect with intervals, pooled across the seeds.

OUT/seed-<s> is exactly the run directory `reproduce --evolution-seed s` writes (same stages, same
resume, its own report); the validation seed is one for all, so the seeds differ only in evolution.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from hetswarm.commands.evolve import dask_timeout_option
from hetswarm.commands.experiments import _check_pipeline, _check_scale, _pipeline, check_dask
from hetswarm.evolve.dask_watch import DEFAULT_TIMEOUT
from hetswarm.io import writable_dir


def replication_settings(scale: str, model: str, seeds, seed: int, select: str) -> dict:
    """What a replication directory is made with (OUT/replicate.json): a resume must match it."""
    return {"scale": scale, "model": model, "seeds": list(seeds), "seed": seed, "select": select}


def check_replication(target: Path, settings: dict, reeval_reps: int | None) -> tuple[dict, dict]:
    """Every setting of every seed's stages checked before anything is written; returns (configs, re-tests)."""
    from hetswarm.config import load_config
    from hetswarm.experiments.replication import check_settings, seed_dir

    writable_dir(target)
    configs = {
        s: load_config(settings["scale"], {"model.name": settings["model"], "seed": s}) for s in settings["seeds"]
    }
    check_settings(target, settings)
    reeval = {
        s: _check_pipeline(
            configs[s], seed_dir(target, s), settings["scale"], settings["seed"], settings["select"], reeval_reps
        )
        for s in settings["seeds"]
    }
    return configs, reeval


def run_replication(
    target: Path, settings: dict, configs, reeval, *, quiet=False, dask=None, dask_timeout=DEFAULT_TIMEOUT, prefix=""
) -> Path:
    """Record the settings, run (or resume) each seed's `reproduce` stages, then write the replication report."""
    from hetswarm import integrity
    from hetswarm.experiments.replication import SETTINGS, seed_dir
    from hetswarm.io import json_bytes

    if not (target / SETTINGS).is_file():
        integrity.write_files(target, {SETTINGS: json_bytes(settings)})
    seeds = settings["seeds"]
    for i, s in enumerate(seeds):
        typer.echo(f"{prefix}== evolution seed {s} ({i + 1}/{len(seeds)})")
        _pipeline(
            configs[s],
            seed_dir(target, s),
            settings["scale"],
            settings["seed"],
            settings["select"],
            reeval[s],
            quiet=quiet,
            dask=dask,
            dask_timeout=dask_timeout,
            prefix=prefix + "  ",
        )
    return write_replication(target, settings)


def write_replication(target: Path, settings: dict) -> Path:
    """OUT/replication.json, .md, .html and the forest plot from the seeds' validations."""
    from hetswarm.experiments.replication import seed_dir, seed_record, summarise
    from hetswarm.report.replication import write_replication_report
    from hetswarm.report.report import write_report

    records = [seed_record(target, s) for s in settings["seeds"]]
    page = write_replication_report(target, records, summarise(records), settings)
    for s in settings["seeds"]:  # each seed's report again, now with "holds in k of n" per finding
        write_report(seed_dir(target, s))
    return page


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

    _check_scale(scale)
    check_dask(dask, dask_timeout)
    limits.check_count("--seed", seed, 0, limits.MAX_SEED, "the validation seed")
    chosen = parse_seeds(seeds, load_config(scale).seed)
    target = out if out is not None else Path("runs") / f"replicate-{scale}"
    settings = replication_settings(scale, model, chosen, seed, "training")
    configs, reeval = check_replication(target, settings, None)
    start = time.perf_counter()
    page = run_replication(target, settings, configs, reeval, quiet=quiet, dask=dask, dask_timeout=dask_timeout)
    typer.echo(f"done in {time.perf_counter() - start:.0f} s; replication: {page}")


def ablate_seeds(
    target: Path,
    names,
    scale,
    seeds,
    seed,
    select,
    reeval_reps,
    *,
    quiet=False,
    dask=None,
    dask_timeout=DEFAULT_TIMEOUT,
) -> None:
    """`ablate --seeds`: one replication directory per variant (OUT/<model>/seed-<s>, all checked before
    anything is written), then the ablation table of pooled effects and 'holds in k of n' (issue 14)."""
    from hetswarm.config import load_config
    from hetswarm.experiments.ablation import replication_row, variant_dir
    from hetswarm.experiments.replication import parse_seeds
    from hetswarm.report.ablation import write_ablation_report

    chosen = parse_seeds(seeds, load_config(scale).seed)
    settings = {m: replication_settings(scale, m, chosen, seed, select) for m in names}
    plans = {m: check_replication(variant_dir(target, m), settings[m], reeval_reps) for m in names}
    start = time.perf_counter()
    for i, m in enumerate(names):
        typer.echo(f"== variant {i + 1}/{len(names)}: model {m}, evolution seeds {', '.join(map(str, chosen))}")
        run_replication(
            variant_dir(target, m),
            settings[m],
            *plans[m],
            quiet=quiet,
            dask=dask,
            dask_timeout=dask_timeout,
            prefix="  ",
        )
    rows = [replication_row(target, m) for m in names]
    page = write_ablation_report(target, rows, {"scale": scale, "seed": seed, "select": select, "seeds": list(chosen)})
    typer.echo(f"done in {time.perf_counter() - start:.0f} s; ablation: {page}")


def register(app: typer.Typer) -> None:
    app.command()(replicate)
