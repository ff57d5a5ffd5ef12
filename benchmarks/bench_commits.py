"""Two versions of hetswarm timed against each other, alternating (benchmarks/NOTES.md, docs/performance.md).

    git worktree add /tmp/old <commit>
    python benchmarks/bench_commits.py /tmp/old/src src [--rounds 5] [--threads 1,2] [--workloads paper,n50,grid,step]

Each round runs every workload once under each source tree, in a fresh subprocess
(PYTHONPATH=<tree>), old and new in alternating order, so that a busy shared machine slows both
alike. A subprocess runs the workload once to compile (or load its numba cache) and times the
second run. Printed as JSON: per workload and thread count the median seconds of the rounds under
each tree, robot-control-periods per second (rcp/s; agent-steps/s for `step`) and new / old speed.

Workloads, as benchmarks/bench_lanes.py's: `paper` one CMA-ES generation of the paper (90 episodes
× 20 robots × 600 s), `released` the same generation under `--model released` (its network, wheels, regulator, …),
`n50` 90 × 50 robots × 600 s, `grid` 4 × 1000 robots × 20 s, `step` the step
API at 90 × 20 (600 steps).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

WORKLOADS = {
    "paper": (90, 20, 600.0),
    "released": (90, 20, 600.0),
    "n50": (90, 50, 600.0),
    "grid": (4, 1000, 20.0),
    "step": (90, 20, 60.0),
}

# run inside the subprocess: the tree's own code, the same workload definitions
_CHILD = r"""
import json, sys, time
import numpy as np
from hetswarm.sim.batch import run_batch
from hetswarm.sim.bench import _setup
name, n_ep, n_robots, duration = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
setup = _setup(n_ep, n_robots, duration)
if name == "released":  # the paper's generation under the released code's model (docs/fidelity.md)
    from hetswarm import draw_networks
    from hetswarm.seeds import generator
    task = setup[0].with_model("released")
    res = draw_networks(task.controller, generator(2024, 0), 2)
    genomes = generator(2024, 1).uniform(-1.0, 1.0, (n_ep, res.genome_length))
    setup = (task, res, genomes, setup[3])
def once():
    task, res, genomes, seeds = setup
    if name != "step":
        start = time.perf_counter()
        run_batch(task, res, genomes, seeds)
        return time.perf_counter() - start
    from hetswarm.sim.step import SwarmBatch
    env = SwarmBatch(task, len(seeds), threads=None)
    env.reset(seeds)
    actions = np.random.Generator(np.random.PCG64(0)).uniform(-1.0, 1.0, (len(seeds), task.n_robots, 2))
    start = time.perf_counter()
    for _ in range(task.n_steps):
        env.step(actions)
    return time.perf_counter() - start
once()
print(json.dumps({"seconds": once(), "periods": n_ep * n_robots * setup[0].n_steps}))
"""


def _run(tree: Path, workload: str, threads: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_NUM_THREADS=threads, OPENBLAS_NUM_THREADS="1")
    args = [str(v) for v in (workload, *WORKLOADS[workload])]
    done = subprocess.run([sys.executable, "-c", _CHILD, *args], env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        sys.exit(f"bench_commits: {workload} under {tree} failed: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path, help="the old version's src/ directory")
    parser.add_argument("new", type=Path, help="the new version's src/ directory")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--threads", default="1,2")
    parser.add_argument("--workloads", default="paper,n50,grid,step")
    args = parser.parse_args()
    for tree in (args.old, args.new):
        if not (tree / "hetswarm" / "__init__.py").is_file():
            sys.exit(f"bench_commits: {tree} is not a src/ directory holding hetswarm")
    workloads = [w.strip() for w in args.workloads.split(",")]
    unknown = [w for w in workloads if w not in WORKLOADS]
    if unknown:
        sys.exit(f"bench_commits: unknown workload {unknown[0]!r}; valid: {', '.join(WORKLOADS)}")
    out = {}
    for threads in args.threads.split(","):
        for workload in workloads:
            times = {"old": [], "new": []}
            periods = 0
            for r in range(args.rounds):
                order = ("old", "new") if r % 2 == 0 else ("new", "old")
                for which in order:
                    got = _run(getattr(args, which), workload, threads)
                    times[which].append(got["seconds"])
                    periods = got["periods"]
            old, new = statistics.median(times["old"]), statistics.median(times["new"])
            label = f"{workload}, {threads} thread(s)"
            out[label] = {
                "old_s": round(old, 4),
                "new_s": round(new, 4),
                "old_rcp_per_s": round(periods / old),
                "new_rcp_per_s": round(periods / new),
                "speedup": round(old / new, 3),
            }
            print(json.dumps({label: out[label]}), file=sys.stderr, flush=True)  # progress
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
