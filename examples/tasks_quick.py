"""Each built-in task evolved at quick scale, for docs/tasks.md: curves, snapshots and the numbers.

    python examples/tasks_quick.py [--out runs/tasks-quick] [--tasks aggregation,coverage,…]

For each task: `hetswarm evolve --preset quick --fitness TASK` (2 runs × 50 generations × 20 candidates × 2
episodes of 600 s; resumable: run again to go on), `hetswarm plot evolution`, and `hetswarm validate
--only retest` (the validated controller's re-test, traced: its snapshot figure). The figures go to
docs/figures/tasks/TASK-evolution.png and TASK-snapshots.png; the numbers docs/tasks.md quotes
(first and last generation's best, the re-test's fitness, order and statistics per group) to
docs/figures/tasks/tasks.json.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

TASKS = ("aggregation", "dispersion", "coverage", "light-late", "light-and-coverage")
FIGURES = Path(__file__).resolve().parent.parent / "docs" / "figures" / "tasks"


def hetswarm(*args: str) -> None:
    done = subprocess.run([sys.executable, "-m", "hetswarm", *args], check=False)
    if done.returncode != 0:
        sys.exit(f"tasks_quick: `hetswarm {' '.join(args)}` exited {done.returncode}")


def numbers(run: Path) -> dict:
    """The curve's ends and the re-test's values from the files the commands wrote."""
    best = []
    for progress in sorted(run.glob("runs/run_*/progress.csv")):
        with progress.open(encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        best.append((float(rows[0]["best"]), float(rows[-1]["best_so_far"])))
    with (run / "validation" / "retest" / "episodes.csv").open(encoding="utf-8") as f:
        retest = next(csv.DictReader(f))
    skip = {
        "experiment",
        "condition",
        "arena",
        "counts",
        "controller",
        "regulator",
        "episode_seed",
        "fitness_name",
        "model",
    }
    return {
        "first_generation_best": [b[0] for b in best],
        "best_so_far": [b[1] for b in best],
        "retest": {k: float(v) for k, v in retest.items() if k not in skip and v not in ("", "nan")},
    }


STATISTIC = {"aggregation": "centroid_distance", "dispersion": "nearest_neighbour", "coverage": "coverage"}
STATISTIC |= {"light-late": "late_light", "light-and-coverage": "coverage"}


def markdown(found: dict) -> str:
    """docs/tasks.md's measured section from tasks.json: one table row and two figures per task."""
    lines = [
        "| task | best of generation 0 (run 0, run 1) | best after 50 generations | re-test: fitness (group 0, group 1) "
        "| order Φ (group 0, group 1) | statistic (group 0, group 1) |",
        "|---|---|---|---|---|---|",
    ]
    figures = []
    for task, got in found.items():
        r, stat = got["retest"], STATISTIC[task]
        lines.append(
            f"| `{task}` | {', '.join(f'{b:.3f}' for b in got['first_generation_best'])} "
            f"| {', '.join(f'{b:.3f}' for b in got['best_so_far'])} "
            f"| {r['fitness']:.3f} ({r['fitness_g0']:.3f}, {r['fitness_g1']:.3f}) "
            f"| {r['order']:.3f} ({r['order_g0']:.3f}, {r['order_g1']:.3f}) "
            f"| `{stat}` {r[stat]:.3f} ({r[stat + '_g0']:.3f}, {r[stat + '_g1']:.3f}) |"
        )
        figures.append(
            f"![{task}: best and mean fitness per generation](figures/tasks/{task}-evolution.png)\n"
            f"![{task}: the re-tested controller's episode](figures/tasks/{task}-snapshots.png)\n"
        )
    return "\n".join(lines) + "\n\n" + "\n".join(figures)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("runs/tasks-quick"))
    parser.add_argument("--tasks", default=",".join(TASKS))
    parser.add_argument(
        "--markdown", action="store_true", help="print docs/tasks.md's section from tasks.json, run nothing"
    )
    args = parser.parse_args()
    if args.markdown:
        print(markdown(json.loads((FIGURES / "tasks.json").read_text(encoding="utf-8"))))
        return
    FIGURES.mkdir(parents=True, exist_ok=True)
    record = FIGURES / "tasks.json"
    found = json.loads(record.read_text(encoding="utf-8")) if record.is_file() else {}
    for task in args.tasks.split(","):
        run = args.out / task
        hetswarm("evolve", "--preset", "quick", "--fitness", task, "--out", str(run), "--quiet")
        hetswarm("plot", "evolution", str(run), "--out", str(FIGURES / f"{task}-evolution"))
        (FIGURES / f"{task}-evolution.pdf").unlink(missing_ok=True)  # the docs show PNGs
        if not (run / "validation" / "retest" / "episodes.csv").is_file():
            hetswarm("validate", str(run), "--only", "retest", "--out", str(run / "validation"))
        shutil.copyfile(run / "validation" / "figures" / "snapshots.png", FIGURES / f"{task}-snapshots.png")
        found[task] = numbers(run)
        tmp = record.with_suffix(".tmp")
        tmp.write_text(json.dumps(found, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, record)
        print(f"{task}: {json.dumps(found[task])}", flush=True)


if __name__ == "__main__":
    main()
