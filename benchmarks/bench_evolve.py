"""Evolution speed (docs/evolution.md): one paper-scale run, the time outside the kernel, Dask overhead.

    /work/venv/bin/python benchmarks/bench_evolve.py                 # both parts (~6 min on 2 cores)
    /work/venv/bin/python benchmarks/bench_evolve.py --generations 10 --dask-generations 3   # shorter

Part 1 runs one run of the `paper` preset (100 generations × λ 30 × 3 reps × 600 s, N 20) and splits
its wall time into the numba kernel, the rest of `run_batch` (spawns, argument checks) and the loop
(CMA-ES, bookkeeping, checkpoint writes). Part 2 evaluates the same generations with local threads and
with `--dask local:2` (workers started and warmed up before the clock starts) and compares throughput.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


class Timed:
    """Wrap a callable and sum the seconds spent in it."""

    def __init__(self, fn):
        self.fn, self.seconds, self.calls = fn, 0.0, 0

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - t0
            self.calls += 1


def paper_run(generations: int, workdir: Path) -> dict:
    import hetswarm.sim.batch as batch
    from hetswarm.config import load_config
    from hetswarm.evolve import run_experiment
    from hetswarm.evolve.evaluate import LocalEvaluator

    config = load_config("paper", {"runs": 1, "generations": generations})
    evaluator = LocalEvaluator()
    evaluator.evaluate = Timed(evaluator.evaluate)
    original = batch.kernel_for
    kernel = Timed(None)  # the time inside the kernel calls, whatever kind's kernel runs

    def timed_kernel_for(*args, **kwargs):  # whatever `kernel_for` takes (the kind, the statistics)
        kernel.fn = original(*args, **kwargs)
        return kernel

    batch.kernel_for = timed_kernel_for
    try:
        _warm_up()
        t0 = time.perf_counter()
        run_experiment(config, workdir / "paper", quiet=True, evaluator=evaluator)
        wall = time.perf_counter() - t0
    finally:
        batch.kernel_for = original
    episodes = generations * config.episodes_per_generation
    return {
        "generations": generations,
        "episodes": episodes,
        "wall_s": round(wall, 2),
        "projected_100_generations_s": round(wall * 100 / generations, 1),
        "kernel_s": round(kernel.seconds, 2),
        "run_batch_s": round(evaluator.evaluate.seconds, 2),
        "outside_kernel_pct": round(100 * (1 - kernel.seconds / wall), 2),
        "outside_run_batch_pct": round(100 * (1 - evaluator.evaluate.seconds / wall), 2),
        "episodes_per_s": round(episodes / wall, 1),
    }


def _warm_up(evaluator=None) -> None:
    """Compile / load the numba cache (in every Dask worker too) before timing."""
    from hetswarm.config import load_config
    from hetswarm.evolve.evaluate import LocalEvaluator, episode_keys
    from hetswarm.evolve.rundir import run_networks

    config = load_config("smoke", {"duration": 1.0})
    evaluator = evaluator or LocalEvaluator()
    genomes = np.zeros((12, config.genome_length))
    evaluator.evaluate(config.to_task(), run_networks(config, 0), genomes, 0, episode_keys(0, 0, 6, 2), "warm-up")


def dask_overhead(generations: int, workers: int, workdir: Path, rounds: int = 1) -> dict:
    """Local threads vs a LocalCluster of `workers` processes, alternated `rounds` times (load on a
    shared machine shifts both alike)."""
    from hetswarm.config import load_config
    from hetswarm.evolve import run_experiment
    from hetswarm.evolve.evaluate import LocalEvaluator, make_evaluator

    config = load_config("paper", {"runs": 2, "generations": generations})
    episodes = config.runs * generations * config.episodes_per_generation
    _warm_up()
    evaluator = make_evaluator(f"local:{workers}")
    local = distributed = 0.0
    try:
        for _ in range(2):  # every worker loads the kernel
            _warm_up(evaluator)
        for i in range(rounds):
            t0 = time.perf_counter()
            run_experiment(config, workdir / f"local{i}", quiet=True, evaluator=LocalEvaluator())
            local += time.perf_counter() - t0
            t0 = time.perf_counter()
            run_experiment(config, workdir / f"dask{i}", quiet=True, evaluator=evaluator)
            distributed += time.perf_counter() - t0
    finally:
        evaluator.close()
    same = all(
        (workdir / "local0" / f).read_bytes() == (workdir / f"dask{i}" / f).read_bytes()
        for f in ("runs/run_000/history.npz", "runs/run_001/history.npz")
        for i in range(rounds)
    )
    return {
        "runs": config.runs,
        "generations": generations,
        "rounds": rounds,
        "episodes": episodes * rounds,
        "workers": workers,
        "local_episodes_per_s": round(rounds * episodes / local, 1),
        "dask_episodes_per_s": round(rounds * episodes / distributed, 1),
        "dask_vs_local_pct": round(100 * (local / distributed), 1),
        "bit_identical": same,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=100, help="generations of the paper-scale run")
    parser.add_argument("--dask-generations", type=int, default=5, help="generations per run in the Dask comparison")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=1, help="alternations of local and Dask timing")
    parser.add_argument("--skip-paper", action="store_true")
    parser.add_argument("--skip-dask", action="store_true")
    args = parser.parse_args()
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        if not args.skip_paper:
            out["paper_run"] = paper_run(args.generations, Path(tmp))
            print(json.dumps({"paper_run": out["paper_run"]}), flush=True)
        if not args.skip_dask:
            out["dask"] = dask_overhead(args.dask_generations, args.workers, Path(tmp), args.rounds)
            print(json.dumps({"dask": out["dask"]}), flush=True)


if __name__ == "__main__":
    main()
