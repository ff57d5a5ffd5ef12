"""The throughput benchmark behind `hetswarm bench` (numbers for the README, never for tests)."""

from __future__ import annotations

import statistics
import time

import numpy as np

from hetswarm.model.controllers import draw_reservoirs
from hetswarm.model.task import Task
from hetswarm.seeds import generator, seed_sequence
from hetswarm.sim.batch import run_batch

# (name, episodes, robots): one CMA-ES generation of the paper (30 × 3), and the same with 50 robots
WORKLOADS = (("generation 90 × 20 robots", 90, 20), ("90 × 50 robots", 90, 50))  # episodes of 600 s
BENCH_SEED = 2024


def _setup(n_episodes: int, n_robots: int, duration: float):
    task = Task(n_robots=n_robots, counts=(n_robots // 2, n_robots - n_robots // 2), duration=duration)
    res = draw_reservoirs(generator(BENCH_SEED, 0), 2)
    genomes = generator(BENCH_SEED, 1).uniform(-1.0, 1.0, (n_episodes, res.genome_length))
    seeds = [seed_sequence(BENCH_SEED, 2, e) for e in range(n_episodes)]
    return task, res, genomes, seeds


def run_benchmarks(repeats: int = 3, reference_steps: int = 300, threads: int | None = None) -> dict:
    """Median wall time and rate of each workload, kernel and reference (robot-control-periods/s)."""
    import numba

    if threads is not None:
        numba.set_num_threads(threads)
    task, res, genomes, seeds = _setup(2, 20, 1.0)
    start = time.perf_counter()
    run_batch(task, res, genomes, seeds)
    warmup = time.perf_counter() - start
    rows = []
    for name, episodes, robots in WORKLOADS:
        task, res, genomes, seeds = _setup(episodes, robots, 600.0)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            run_batch(task, res, genomes, seeds)
            times.append(time.perf_counter() - start)
        kernel_s = statistics.median(times)
        kernel_rate = episodes * robots * task.n_steps / kernel_s
        short, res, genomes, seeds = _setup(1, robots, reference_steps * 0.1)
        ref_times = []
        for _ in range(max(1, min(repeats, 3))):
            start = time.perf_counter()
            run_batch(short, res, genomes, seeds, engine="reference")
            ref_times.append(time.perf_counter() - start)
        reference_rate = robots * short.n_steps / statistics.median(ref_times)
        rows.append(
            {
                "name": name,
                "episodes": episodes,
                "robots": robots,
                "steps": task.n_steps,
                "kernel_seconds": kernel_s,
                "kernel_times": times,
                "kernel_rate": kernel_rate,
                "reference_rate": reference_rate,
                "speedup": kernel_rate / reference_rate,
            }
        )
    task, res, genomes, seeds = _setup(1, 20, 600.0)
    traced = run_batch(task, res, genomes, seeds, trace=True).trace
    trace_mb = sum(np.asarray(a).nbytes for a in traced.values()) / 1e6
    return {
        "threads": numba.get_num_threads(),
        "warmup_seconds": warmup,
        "workloads": rows,
        "trace_megabytes": trace_mb,
    }
