"""`hetswarm simulate` and `hetswarm bench`."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from hetswarm.errors import UserError
from hetswarm.io import load_npz, read_json
from hetswarm.model.controllers import Reservoirs, draw_reservoirs
from hetswarm.model.task import Task, even_counts, parse_counts
from hetswarm.seeds import generator, seed_sequence

# simulate's seed tree: reservoirs, random genome, episodes
RESERVOIR_KEY, GENOME_KEY, EPISODE_KEY = 0, 1, 2


def load_genome(path: Path) -> np.ndarray:
    """A genome from .npy (1-D array) or .json (a list, or an object with a 'genome' list)."""
    path = Path(path)
    if path.suffix.lower() == ".npy":
        if not path.is_file():
            raise UserError(f"genome file {str(path)!r} does not exist")
        try:
            genome = np.load(path, allow_pickle=False)
        except Exception as exc:
            raise UserError(f"cannot read genome file {str(path)!r}: {exc}") from None
    elif path.suffix.lower() == ".json":
        data = read_json(path)
        genome = data.get("genome") if isinstance(data, dict) else data
        if genome is None:
            raise UserError(f"genome file {str(path)!r} has no 'genome' list")
        try:
            genome = np.asarray(genome, dtype=np.float64)
        except (TypeError, ValueError):
            raise UserError(f"genome in {str(path)!r} is not a list of numbers") from None
    else:
        raise UserError(f"genome file {str(path)!r} must be .npy or .json")
    if genome.ndim != 1:
        raise UserError(f"genome in {str(path)!r} must be a flat list of numbers, got shape {genome.shape}")
    return genome.astype(np.float64)


def load_reservoirs(path: Path) -> Reservoirs:
    data = load_npz(path, required=("w1", "w2"))
    return Reservoirs(np.asarray(data["w1"], dtype=np.float64), np.asarray(data["w2"], dtype=np.float64))


def _summary(result, counts) -> str:
    lines = []
    fit = result.fitness
    sd = f" ± {fit.std(ddof=1):.4f}" if len(fit) > 1 else ""
    lines.append(f"fitness  {fit.mean():.4f}{sd}  (n = {len(fit)})")
    for k, n in enumerate(counts):
        values = result.group_fitness[:, k]
        shown = "—" if np.all(np.isnan(values)) else f"{np.nanmean(values):.4f}"
        lines.append(f"  group {k} ({n} robots)  fitness {shown}")
    lines.append(f"order    {result.order.mean():.4f}")
    if len(fit) > 1:
        lines.append("episodes " + " ".join(f"{f:.4f}" for f in fit))
    return "\n".join(lines)


def _nan_to_none(values):
    return [None if (isinstance(v, float) and math.isnan(v)) else v for v in values]


def simulate(
    arena: str = typer.Option("circle", help="Arena name (circle, linear, bimodal, banana) or FIELD.npy:SIDE / FIELD.png:SIDE."),
    robots: int = typer.Option(20, "--robots", "-n", help="Swarm size N."),
    groups: Optional[str] = typer.Option(None, help="Robots per sub-group, e.g. 10,10 (default: N split in two)."),
    r_dist: float = typer.Option(1.0, "--r-dist", help="Spawn distance ratio; 1.0 = 12 m from the centre of `circle`."),
    duration: float = typer.Option(600.0, help="Episode length in seconds (a multiple of 0.1)."),
    seed: int = typer.Option(0, help="Seed of the episodes (and of the reservoirs and genome when not given)."),
    reps: int = typer.Option(1, "--reps", help="Episodes to run, as one batch."),
    genome: Optional[Path] = typer.Option(None, help="Genome file (.npy or .json); a seeded random genome if omitted."),
    reservoirs: Optional[Path] = typer.Option(None, help="Reservoirs (.npz with w1, w2); drawn from --seed if omitted."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of text."),
    trace: Optional[Path] = typer.Option(None, help="Save the trace of every episode to this .npz file."),
    trace_every: int = typer.Option(1, help="Record one trace frame every this many control periods."),
) -> None:
    """Run episodes of a swarm and print their fitness, per-group fitness and order."""
    from hetswarm.sim.batch import run_batch, save_trace

    counts = parse_counts(groups) if groups is not None else even_counts(robots) if robots > 0 else (robots,)
    task = Task(arena=arena, n_robots=robots, counts=counts, r_dist=r_dist, duration=duration)
    if reps < 1:
        raise UserError(f"--reps must be ≥ 1, got {reps}")
    if seed < 0:
        raise UserError(f"--seed must be ≥ 0, got {seed}")
    if trace is not None and trace.suffix != ".npz":
        raise UserError(f"--trace must name an .npz file, got {str(trace)!r}")
    if trace is not None and not trace.parent.is_dir():
        raise UserError(f"--trace directory {str(trace.parent)!r} does not exist")
    res = load_reservoirs(reservoirs) if reservoirs else draw_reservoirs(generator(seed, RESERVOIR_KEY), task.n_groups)
    if genome is not None:
        weights = load_genome(genome)
    else:
        weights = generator(seed, GENOME_KEY).uniform(-1.0, 1.0, res.genome_length)
    seeds = [seed_sequence(seed, EPISODE_KEY, e) for e in range(reps)]
    result = run_batch(task, res, weights, seeds, trace=trace is not None, trace_every=trace_every)
    replay = None
    if trace is not None:
        from hetswarm.report.viewer import write_replay

        save_trace(trace, result.trace)
        replay = write_replay(result.trace, trace.with_suffix(".html"))  # episode 0, beside the trace
    if as_json:
        typer.echo(json.dumps({
            "fitness": result.fitness.tolist(),
            "group_fitness": [_nan_to_none(row) for row in result.group_fitness.tolist()],
            "order": result.order.tolist(),
            "group_order": [_nan_to_none(row) for row in result.group_order.tolist()],
            "arena": task.arena_name, "robots": task.n_robots, "groups": list(task.counts),
            "r_dist": task.r_dist, "duration": task.duration, "seed": seed,
        }))
    else:
        typer.echo(_summary(result, task.counts))
        if trace is not None:
            typer.echo(f"trace written to {trace}")
            typer.echo(f"replay written to {replay}")


def bench(
    repeats: int = typer.Option(3, help="Timed runs per workload; the median is reported."),
    reference_steps: int = typer.Option(300, help="Control periods of the one reference episode timed per workload."),
    threads: Optional[int] = typer.Option(None, help="numba threads (default: all cores)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of a table."),
) -> None:
    """Throughput of the kernel and of the NumPy reference, in robot-control-periods per second."""
    from hetswarm.sim.bench import run_benchmarks

    if repeats < 1 or reference_steps < 1:
        raise UserError("--repeats and --reference-steps must be ≥ 1")
    report = run_benchmarks(repeats=repeats, reference_steps=reference_steps, threads=threads)
    if as_json:
        typer.echo(json.dumps(report, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"hetswarm bench: 600 s episodes, {report['threads']} numba threads, median of {repeats}")
    for col in ("workload", "kernel s", "kernel Mrcp/s", "reference Mrcp/s", "speed-up"):
        table.add_column(col, justify="right" if col != "workload" else "left")
    for row in report["workloads"]:
        table.add_row(row["name"], f"{row['kernel_seconds']:.2f}", f"{row['kernel_rate'] / 1e6:.2f}",
                      f"{row['reference_rate'] / 1e6:.4f}", f"{row['speedup']:.0f}×")
    console = Console()
    console.print(table)
    console.print(f"first kernel call (compile or cache load): {report['warmup_seconds']:.2f} s; "
                  f"traced 600 s episode of 20 robots: {report['trace_megabytes']:.2f} MB in memory")


def register(app: typer.Typer) -> None:
    app.command()(simulate)
    app.command()(bench)
