"""The optimiser's own time per generation against a paper-scale generation's evaluation (docs/optimisers.md).

    .venv/bin/python benchmarks/bench_optimisers.py                  # λ 30 and 100, ~2 min on 2 cores
    .venv/bin/python benchmarks/bench_optimisers.py --popsizes 30 --generations 10 --json out.json

For each optimiser kind (CMA-ES; evosax SNES, Sep_CMA_ES, CMA_ES, Open_ES; MAP-Elites when pyribs is
installed) on the paper's genome (L = 36), one generation's own work is `ask`, `tell` and the bytes of
its state files (what the loop does besides evaluating), timed over --generations generations after
two warm-up generations (JAX compiles its ask and tell in the first; that one-off cost is reported
apart). Fitness and descriptors are random: an optimiser's cost does not depend on their values.

The yardstick is one paper-scale generation of the same λ: λ × 3 episodes of 20 robots × 600 s,
evaluated here by `run_batch` in the same process (medians of --repeats). The target: the optimiser's
time ≤ 5 % of that generation for λ ≤ 100.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

KINDS = {
    "cma": {},
    "evosax SNES": {"optimiser.kind": "evosax", "optimiser.strategy": "SNES"},
    "evosax Sep_CMA_ES": {"optimiser.kind": "evosax", "optimiser.strategy": "Sep_CMA_ES"},
    "evosax CMA_ES": {"optimiser.kind": "evosax", "optimiser.strategy": "CMA_ES"},
    "evosax Open_ES": {"optimiser.kind": "evosax", "optimiser.strategy": "Open_ES"},
    "map-elites": {"optimiser.kind": "map-elites"},
}


class Record:
    """A growing History for optimisers whose state files read it (the QD archive)."""

    def __init__(self, lam: int, length: int, d: int):
        self.genomes = np.empty((0, lam, length))
        self.fitness = np.empty((0, lam))
        self.descriptors = np.empty((0, lam, d))

    @property
    def generations(self) -> int:
        return self.genomes.shape[0]

    def add(self, genomes, fitness, descriptors):
        self.genomes = np.concatenate([self.genomes, genomes[None]])
        self.fitness = np.concatenate([self.fitness, fitness[None]])
        self.descriptors = np.concatenate([self.descriptors, descriptors[None]])


def optimiser_seconds(overrides: dict, lam: int, generations: int) -> dict | None:
    """Median seconds of ask + tell + state files per generation, and the first generation's."""
    from hetswarm.config import load_config
    from hetswarm.errors import UserError
    from hetswarm.evolve import optimisers

    try:
        config = load_config("paper", {"popsize": lam, **overrides})
        opt = optimisers.create(config, 0)
    except UserError as exc:  # a kind whose optional library is absent, or not registered
        print(f"  skipped: {exc}")
        return None
    rng = np.random.default_rng(0)
    record = Record(lam, config.genome_length, len(opt.measures))
    times = []
    for _ in range(generations + 2):
        t0 = time.perf_counter()
        genomes = opt.ask()
        fitness = rng.uniform(0.2, 0.5, lam)
        descriptors = rng.uniform(0, 1, (lam, len(opt.measures))) if opt.measures else None
        opt.tell(fitness, descriptors)
        record.add(genomes, fitness, descriptors if descriptors is not None else np.empty((lam, 0)))
        opt.state_files(record)
        times.append(time.perf_counter() - t0)
    return {"first_s": times[0], "median_s": statistics.median(times[2:])}


def generation_seconds(lam: int, repeats: int) -> float:
    """Median seconds to evaluate one paper-scale generation of λ × 3 episodes (run_batch, numba threads)."""
    from hetswarm.config import load_config
    from hetswarm.evolve.evaluate import LocalEvaluator, episode_keys
    from hetswarm.evolve.rundir import run_networks

    config = load_config("paper", {"popsize": lam})
    networks, task = run_networks(config, 0), config.to_task()
    genomes = np.random.default_rng(1).uniform(-1, 1, (lam * 3, config.genome_length))
    keys = episode_keys(0, 0, lam, 3)
    evaluator = LocalEvaluator()
    evaluator.evaluate(task, networks, genomes[:6], 0, keys[:6], "warm-up")
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        evaluator.evaluate(task, networks, genomes, 0, keys, "bench")
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--popsizes", default="30,100")
    parser.add_argument("--generations", type=int, default=20, help="timed generations per optimiser")
    parser.add_argument("--repeats", type=int, default=3, help="timed paper-scale generations per λ")
    parser.add_argument("--json", default=None, help="also write the results here")
    args = parser.parse_args()
    results = []
    for lam in [int(x) for x in args.popsizes.split(",")]:
        gen = generation_seconds(lam, args.repeats)
        print(f"λ = {lam}: a paper-scale generation ({lam} × 3 episodes × 20 robots × 600 s) takes {gen:.3f} s")
        for name, overrides in KINDS.items():
            measured = optimiser_seconds(overrides, lam, args.generations)
            if measured is None:
                continue
            share = measured["median_s"] / gen
            results.append({"popsize": lam, "optimiser": name, "generation_s": gen, **measured, "share": share})
            print(
                f"  {name:18s} {1e3 * measured['median_s']:8.2f} ms per generation = {100 * share:5.2f} % "
                f"{'✔' if share <= 0.05 else '✘'}  (first generation {1e3 * measured['first_s']:.0f} ms)"
            )
    if args.json:
        from pathlib import Path

        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
