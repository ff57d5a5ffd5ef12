"""Kernel and reference throughput: python benchmarks/bench_kernel.py [repeats].

Prints the JSON of `hetswarm bench --json`: per workload the median kernel time of `repeats` runs,
robot-control-periods per second for the kernel and for the NumPy reference, and their ratio.
Targets on the 2-core reference machine: one paper generation (90 × 20 robots × 600 s) ≤ 2 s,
≥ 5 M robot-control-periods/s, kernel ≥ 50× the reference.
"""

import json
import sys

from hetswarm.sim.bench import run_benchmarks

if __name__ == "__main__":
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    print(json.dumps(run_benchmarks(repeats=repeats), indent=2))
