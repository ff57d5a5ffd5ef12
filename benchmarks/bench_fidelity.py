"""The released model's cost beside the paper's (docs/fidelity.md, "Speed"):
python benchmarks/bench_fidelity.py [--episodes N] [--repeats R] [--duration S].

One generation-sized batch (default 90 episodes × 20 robots × 600 s: λ 30 × 3 repetitions) run
under each model, kernel warm (a short batch of the same model first compiles it). The models
alternate within each repeat, so a load that comes and goes on a shared machine falls on all of
them alike. Per model: median and minimum of the whole `run_batch` call and of the spawn alone
(`initial_states`, where the whole-set spawn of the `spawn` aspect does its redraws), and the ratio
to the paper model. Target: released ≤ 1.2 × paper.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

import hetswarm as hs
from hetswarm.model.controllers import draw_networks
from hetswarm.seeds import generator, seed_sequence
from hetswarm.sim.batch import initial_states, run_batch

MODELS = ("paper", "released", "paper+network", "paper+light_cell", "paper+spawn")
TARGET = 1.2  # released / paper, median batch time


def setup(model: str, episodes: int, duration: float, seed: int = 0):
    """(task, networks, genomes (E, genes), seeds) of one batch under `model`; same seeds for every model."""
    task = hs.Task(duration=duration).with_model(model)
    networks = draw_networks(task.controller, generator(seed), task.n_groups)
    genomes = generator(seed + 1).uniform(-1.0, 1.0, (episodes, networks.genome_length))
    return task, networks, genomes, list(range(1000, 1000 + episodes))


def timed(fn, *args) -> float:
    start = time.perf_counter()
    fn(*args)
    return time.perf_counter() - start


def bench(episodes: int, repeats: int, duration: float) -> dict[str, dict[str, list[float]]]:
    """Seconds per repeat for every model: {'batch': [...], 'spawn': [...]}."""
    batches = {m: setup(m, episodes, duration) for m in MODELS}
    for model in MODELS:  # warm: the first call of a controller kind compiles its kernel
        task, networks, genomes, seeds = setup(model, 2, 1.0)
        run_batch(task, networks, genomes, seeds)
    times = {m: {"batch": [], "spawn": []} for m in MODELS}
    for _ in range(repeats):
        for model in MODELS:
            task, networks, genomes, seeds = batches[model]
            times[model]["spawn"].append(timed(initial_states, task, [seed_sequence(s) for s in seeds]))
            times[model]["batch"].append(timed(run_batch, task, networks, genomes, seeds))
    return times


def table(times: dict[str, dict[str, list[float]]]) -> str:
    """A Markdown table: batch median / min, spawn median, the batch less its spawn, and the ratios
    to the paper model (medians, minima, and batch less spawn)."""

    def kernel(t):  # per repeat: the batch less its spawn
        return statistics.median(b - s for b, s in zip(t["batch"], t["spawn"]))

    paper = times["paper"]
    paper_med, paper_min, paper_kernel = statistics.median(paper["batch"]), min(paper["batch"]), kernel(paper)
    rows = [
        "| model | batch median (s) | batch min (s) | spawn median (ms) | batch − spawn (s) "
        "| median / paper | min / paper | (batch − spawn) / paper |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for model, t in times.items():
        med, low, ker = statistics.median(t["batch"]), min(t["batch"]), kernel(t)
        spawn = 1e3 * statistics.median(t["spawn"])
        rows.append(
            f"| {model} | {med:.3f} | {low:.3f} | {spawn:.1f} | {ker:.3f} "
            f"| {med / paper_med:.3f} | {low / paper_min:.3f} | {ker / paper_kernel:.3f} |"
        )
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=90, help="episodes per batch (90: one paper generation)")
    parser.add_argument("--repeats", type=int, default=5, help="timed calls per model, alternating")
    parser.add_argument("--duration", type=float, default=600.0, help="episode length in seconds")
    args = parser.parse_args()
    times = bench(args.episodes, args.repeats, args.duration)
    threads = os.environ.get("NUMBA_NUM_THREADS", "all cores")
    print(
        f"{args.episodes} episodes × 20 robots × {args.duration:g} s, {args.repeats} repeats, "
        f"NUMBA_NUM_THREADS={threads}, numpy {np.__version__}"
    )
    print(table(times))
    ratio = statistics.median(times["released"]["batch"]) / statistics.median(times["paper"]["batch"])
    verdict = "meets" if ratio <= TARGET else "misses"
    print(f"released / paper (median): {ratio:.3f} — {verdict} the target ≤ {TARGET}")


if __name__ == "__main__":
    main()
