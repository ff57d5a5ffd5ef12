"""`hetswarm simulate`: one batch of episodes of a controller, its numbers, trace and replay."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import typer

from hetswarm import limits
from hetswarm.controller import MAX_WEIGHTS, load_networks
from hetswarm.errors import UserError
from hetswarm.io import ensure_dir, read_json, writable_dir
from hetswarm.model.controllers import HIDDEN, KINDS, draw_networks
from hetswarm.model.fidelity import Model
from hetswarm.model.fitness import FITNESS
from hetswarm.model.task import Task, even_counts, parse_counts
from hetswarm.seeds import generator, seed_sequence

# simulate's seed tree: reservoirs, random genome, episodes
RESERVOIR_KEY, GENOME_KEY, EPISODE_KEY = 0, 1, 2


MAX_GENOME = MAX_WEIGHTS  # the longest genome of any kind at the limits of K and H


def load_genome(path: Path) -> np.ndarray:
    """A genome from .npy (1-D array) or .json (a list, or an object with a 'genome' list)."""
    path = Path(path)
    what = f"genome in {str(path)!r}"
    if path.suffix.lower() == ".npy":
        if not path.is_file():
            raise UserError(f"genome file {str(path)!r} does not exist")
        try:
            genome = np.load(path, mmap_mode="r", allow_pickle=False)  # dtype and size checked before reading
            if not isinstance(genome, np.ndarray):
                raise UserError(f"genome file {str(path)!r} is not a .npy array")
            genome = limits.float_array(what, genome, MAX_GENOME)
        except UserError:
            raise
        except Exception as exc:
            raise UserError(f"cannot read genome file {str(path)!r}: {limits.shown(str(exc), 200)}") from None
    elif path.suffix.lower() == ".json":
        data = read_json(path)
        genome = data.get("genome") if isinstance(data, dict) else data
        if genome is None:
            raise UserError(f"genome file {str(path)!r} has no 'genome' list")
        genome = limits.float_array(what, genome, MAX_GENOME)
    else:
        raise UserError(f"genome file {str(path)!r} must be .npy or .json")
    if genome.ndim != 1:
        raise UserError(f"genome in {str(path)!r} must be a flat list of numbers, got shape {genome.shape}")
    return genome


def _summary(result, task, engine: str = "kernel") -> str:
    from hetswarm.sim.physics import CLI_ENGINES

    lines = [] if task.fitness == "light" else [f"fitness: {task.fitness}"]
    if task.model != "paper":
        lines.append(f"model: {task.model}")
    counts = task.counts
    fit = result.fitness
    sd = f" ± {fit.std(ddof=1):.4f}" if len(fit) > 1 else ""
    if engine != "kernel":
        lines.append(f"engine: {CLI_ENGINES[engine]}")
    lines.append(f"fitness  {fit.mean():.4f}{sd}  (n = {len(fit)})")
    for k, n in enumerate(counts):
        values = result.group_fitness[:, k]
        shown = "—" if np.all(np.isnan(values)) else f"{np.nanmean(values):.4f}"
        lines.append(f"  group {k} ({n} robots)  fitness {shown}")
    lines.append(f"order    {result.order.mean():.4f}")
    for name, (swarm, groups) in result.statistics.items():  # what the task's fitness reads (docs/tasks.md)
        per_group = ", ".join("—" if np.all(np.isnan(g)) else f"{np.nanmean(g):.4f}" for g in groups.T)
        lines.append(f"{name}  {swarm.mean():.4f}  (groups {per_group})")
    if len(fit) > 1:
        lines.append("episodes " + " ".join(f"{f:.4f}" for f in fit))
    return "\n".join(lines)


def _nan_to_none(values):
    return [None if (isinstance(v, float) and math.isnan(v)) else v for v in values]


def simulate(
    arena: str = typer.Option(
        "circle", help="Arena name (circle, linear, bimodal, banana) or FIELD.npy:SIDE / FIELD.png:SIDE."
    ),
    robots: int = typer.Option(20, "--robots", "-n", help="Swarm size N."),
    groups: str | None = typer.Option(None, help="Robots per sub-group, e.g. 10,10 (default: N split in two)."),
    r_dist: float = typer.Option(1.0, "--r-dist", help="Spawn distance ratio; 1.0 = 12 m from the centre of `circle`."),
    duration: float = typer.Option(600.0, help="Episode length in seconds (a multiple of 0.1)."),
    seed: int = typer.Option(0, help="Seed of the episodes (and of the reservoirs and genome when not given)."),
    reps: int = typer.Option(1, "--reps", help="Episodes to run, as one batch."),
    genome: Path | None = typer.Option(None, help="Genome file (.npy or .json); a seeded random genome if omitted."),
    reservoirs: Path | None = typer.Option(
        None, help="The networks' fixed arrays (.npz; the reservoirs w1, w2); drawn from --seed if omitted."
    ),
    controller: str | None = typer.Option(
        None, help=f"Controller kind: {', '.join(KINDS)} (default reservoir, or the model's network)."
    ),
    hidden: int = typer.Option(HIDDEN, help="Hidden units per layer of each network."),
    fitness: str = typer.Option("light", help=f"Fitness function: {', '.join(FITNESS)}."),
    model: str = typer.Option(
        "paper", help="Model: paper, released, or paper+ASPECT+… (docs/fidelity.md: network, wheels, …)."
    ),
    engine: str = typer.Option(
        "kinematic", help="What moves the robots: kinematic (SPEC §3) or mujoco (rigid bodies, docs/physics.md)."
    ),
    workers: int | None = typer.Option(None, help="Processes of the mujoco engine (default: one per core)."),
    as_json: bool = typer.Option(False, "--json", help="Print JSON instead of text."),
    trace: Path | None = typer.Option(None, help="Save the trace of every episode to this .npz file."),
    trace_every: int = typer.Option(1, help="Record one trace frame every this many control periods."),
    max_mb: float = typer.Option(
        limits.MAX_OUTPUT_MB, "--max-mb", help="Refuse a trace or replay estimated larger than this many MB."
    ),
) -> None:
    """Run episodes of a swarm and print their fitness, per-group fitness and order."""
    from hetswarm.sim.batch import run_batch, save_trace
    from hetswarm.sim.physics import CLI_ENGINES, check_engine

    limits.check_count("--robots", robots, 1, limits.MAX_ROBOTS, limits.ROBOTS_WHY)
    limits.check_count("--reps", reps, 1, limits.MAX_EPISODES, "episodes in one batch")
    limits.check_count("--seed", seed, 0, limits.MAX_SEED)
    limits.check_count("--trace-every", trace_every, 1, 10**9)
    engine = check_engine(engine, workers)
    max_mb = limits.check_max_mb(max_mb)
    # --groups lists counts (zeros allowed, §5); the default is N split in two (one group of 1 robot: 1,0)
    counts = parse_counts(groups) if groups is not None else even_counts(robots) if robots > 1 else (robots, 0)
    chosen = Model.parse(model)
    conflicts = chosen.conflicts({} if controller is None else {"controller": controller})
    if conflicts:
        raise UserError(f"{conflicts[0]}; leave --controller out or choose another --model")
    task = Task(
        arena=arena,
        n_robots=robots,
        counts=counts,
        r_dist=r_dist,
        duration=duration,
        fitness=fitness,
        controller=controller or "reservoir",
    ).with_model(chosen)
    controller = task.controller
    limits.check_count("--hidden", hidden, 1, limits.MAX_HIDDEN)
    # before the reservoirs, the genome and 10⁶ episode seeds are built (run_batch checks it again)
    limits.check_memory(
        f"a batch of {reps:,} episodes × {robots:,} robots", limits.batch_bytes(reps, robots, task.n_groups)
    )
    if trace is not None:
        if trace.suffix != ".npz":
            raise UserError(f"--trace must name an .npz file, got {str(trace)!r}")
        for target in (trace, trace.with_suffix(".html")):
            if target.is_dir():
                raise UserError(f"cannot write {str(target)!r}: it is a directory")
        writable_dir(trace.parent)  # a bad folder fails now, not after the episodes ran
        size = limits.trace_bytes(reps, robots, task.n_steps, trace_every, task.n_groups)
        limits.check_memory(
            f"the trace of {reps:,} episodes × {robots:,} robots × {task.n_steps:,} control periods", size
        )
        limits.check_output(
            f"the trace of {reps:,} episode{'s' if reps > 1 else ''} × {robots:,} robots × "
            f"{task.n_steps // trace_every + 1:,} frames (--trace-every {trace_every})",
            size,
            max_mb,
        )
        from hetswarm.report.viewer import check_replay_size

        check_replay_size(task.n_steps // trace_every + 1, robots, task.n_steps, task.n_groups, max_mb)
    if reservoirs:
        res = load_networks(
            reservoirs,
            controller,
            None if controller == "reservoir" else task.n_groups,
            None if controller == "reservoir" else hidden,
        )
    else:
        res = draw_networks(controller, generator(seed, RESERVOIR_KEY), task.n_groups, hidden)
    if genome is not None:
        weights = load_genome(genome)
        if res.n_groups == task.n_groups:  # (other K: run_batch names both)
            res.weights(weights)  # wrong length or NaN: refused before any episode runs
    else:
        weights = generator(seed, GENOME_KEY).uniform(-1.0, 1.0, res.genome_length)
    if trace is not None:
        ensure_dir(trace.parent)  # every input is checked: make the folder now, so a refusal comes before the work
    seeds = [seed_sequence(seed, EPISODE_KEY, e) for e in range(reps)]
    result = run_batch(
        task, res, weights, seeds, trace=trace is not None, trace_every=trace_every, engine=engine, workers=workers
    )
    replay = None
    if trace is not None:
        from hetswarm.report.viewer import write_replay

        save_trace(trace, result.trace)
        replay = write_replay(result.trace, trace.with_suffix(".html"), max_mb=max_mb)  # episode 0, beside the trace
    if as_json:
        typer.echo(
            json.dumps(
                {
                    "fitness": result.fitness.tolist(),
                    "group_fitness": [_nan_to_none(row) for row in result.group_fitness.tolist()],
                    "order": result.order.tolist(),
                    "group_order": [_nan_to_none(row) for row in result.group_order.tolist()],
                    "arena": task.arena_name,
                    "robots": task.n_robots,
                    "groups": list(task.counts),
                    "r_dist": task.r_dist,
                    "duration": task.duration,
                    "seed": seed,
                    "fitness_name": task.fitness,
                    "controller": task.controller,
                    "model": task.model,
                    "engine": CLI_ENGINES[engine],
                }
            )
        )
    else:
        typer.echo(_summary(result, task, engine))
        if trace is not None:
            typer.echo(f"trace written to {trace}")
            typer.echo(f"replay written to {replay}")


def register(app: typer.Typer) -> None:
    app.command()(simulate)
