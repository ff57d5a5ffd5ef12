"""The laned kernel against the scalar one, alternating in one process (docs/performance.md, "Lanes").

    python benchmarks/bench_lanes.py [--rounds 5] [--threads 1,2] [--workloads paper,n50,grid,step]

Each round times every workload once with the scalar kernel (`kernel.LANED = False`, the kernel of
the commit before lanes: `_episode` is unchanged) and once with lanes, in alternating order, so a
busy shared machine slows both alike; the medians of the rounds and their ratio are printed as
JSON, with robot-control-periods per second (rcp/s). Both kernels must give the same bits: every
round's fitness of the two is compared and a difference stops the run.

Workloads: `paper` one CMA-ES generation of the paper (90 episodes × 20 robots × 600 s), `n50`
90 × 50 robots × 600 s, `grid` 4 × 1000 robots × 20 s (the grid, which lanes leave scalar),
`step` the step API at 90 × 20 (600 steps of `SwarmBatch.step`, agent-steps/s).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numba
import numpy as np

import hetswarm.sim.kernel as kernel
from hetswarm.sim.batch import run_batch
from hetswarm.sim.bench import _setup

WORKLOADS = {"paper": (90, 20, 600.0), "n50": (90, 50, 600.0), "grid": (4, 1000, 20.0), "step": (90, 20, 60.0)}


def _time_batch(setup, laned):
    kernel.LANED = laned
    task, res, genomes, seeds = setup
    start = time.perf_counter()
    result = run_batch(task, res, genomes, seeds)
    return time.perf_counter() - start, result.fitness


def _time_step(setup, laned):
    from hetswarm.sim.step import SwarmBatch  # noqa: PLC0415 (only this workload needs it)

    kernel.LANED = laned
    task, _, _, seeds = setup
    env = SwarmBatch(task, len(seeds), threads=None)
    env.reset(seeds)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, (len(seeds), task.n_robots, 2))
    start = time.perf_counter()
    for _ in range(task.n_steps):
        obs = env.step(actions)[0]
    return time.perf_counter() - start, obs.ravel()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--threads", default="1,2")
    parser.add_argument("--workloads", default="paper,n50,grid,step")
    args = parser.parse_args()
    report = {"cpu_threads_available": numba.config.NUMBA_NUM_THREADS, "lanes": 4, "rounds": args.rounds, "points": []}
    names = args.workloads.split(",")
    for name in names:  # compile (or load from the cache) both kernels before timing
        e, n, duration = WORKLOADS[name]
        setup = _setup(min(e, 5), n, 0.2)
        for laned in (False, True):
            (_time_step if name == "step" else _time_batch)(setup, laned)
    for threads in (int(t) for t in args.threads.split(",")):
        numba.set_num_threads(threads)
        for name in names:
            e, n, duration = WORKLOADS[name]
            setup = _setup(e, n, duration)
            timer = _time_step if name == "step" else _time_batch
            times = {False: [], True: []}
            for r in range(args.rounds):
                order = (False, True) if r % 2 == 0 else (True, False)
                got = {}
                for laned in order:
                    seconds, got[laned] = timer(setup, laned)
                    times[laned].append(seconds)
                if not np.array_equal(got[False], got[True], equal_nan=True):
                    raise SystemExit(f"{name}: the laned kernel's numbers differ from the scalar kernel's")
            work = e * n * round(duration / 0.1)
            old, new = statistics.median(times[False]), statistics.median(times[True])
            point = {
                "workload": name,
                "episodes": e,
                "robots": n,
                "seconds": duration,
                "threads": threads,
                "scalar_s": old,
                "laned_s": new,
                "scalar_Mrcp_s": work / old / 1e6,
                "laned_Mrcp_s": work / new / 1e6,
                "ratio": old / new,
                "scalar_times": times[False],
                "laned_times": times[True],
            }
            report["points"].append(point)
            print(json.dumps({k: v for k, v in point.items() if not k.endswith("_times")}), flush=True)
    kernel.LANED = True
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
