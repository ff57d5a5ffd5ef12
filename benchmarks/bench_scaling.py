"""Cost per robot-control-period against N and threads (docs/performance.md): python benchmarks/bench_scaling.py.

Prints the JSON of `hetswarm bench --scaling --json` (without writing its files): per (N, threads)
the episodes, duration, median kernel seconds, robot-control-periods per second, ns per
robot-control-period and its ratio to N = 20's. Targets on the 2-core reference machine: ≤ 2× at
N = 1000 and ≤ 2.5× at N = 2000 (same density, docs/performance.md).
"""

import argparse
import json
import sys

from hetswarm.errors import UserError
from hetswarm.sim.bench import SCALING_SIZES, run_scaling


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(p) for p in text.split(","))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=_ints, default=SCALING_SIZES, help="e.g. 10,20,50 (default 10,…,2000)")
    parser.add_argument("--threads", type=_ints, default=None, help="e.g. 1,2 (default 1, 2, 4, … the cores)")
    parser.add_argument("--min-seconds", type=float, default=1.0, help="each point's timed batch runs this long")
    parser.add_argument("--duration", type=float, default=None, help="episode seconds (default: chosen)")
    parser.add_argument("--repeats", type=int, default=3, help="timed calls per point; the median is reported")
    args = parser.parse_args()
    progress = lambda text: print(text, file=sys.stderr)  # noqa: E731
    try:
        report = run_scaling(args.sizes, args.threads, args.min_seconds, args.duration, args.repeats, progress)
    except UserError as exc:
        sys.exit(f"error: {exc}")
    print(json.dumps(report, indent=2))
