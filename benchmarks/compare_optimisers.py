"""CMA-ES, two evosax strategies and MAP-Elites on the quick task, equal evaluation budgets (docs/optimisers.md).

    .venv/bin/python benchmarks/compare_optimisers.py                      # 5 runs each, ~15 min on 2 cores
    .venv/bin/python benchmarks/compare_optimisers.py --runs 3 --out /tmp/compare
    .venv/bin/python benchmarks/compare_optimisers.py --only cma,map-elites

Every optimiser gets the `quick` preset's task and budget: λ = 20 genomes × 2 episodes × 50
generations = 2 000 episodes of 20 robots × 600 s per run, and the same runs (seeds, reservoirs:
run r of every optimiser has the same networks and initial mean). Each optimiser's runs go to
OUT/NAME, an ordinary run directory: an interrupted comparison resumes where it stopped.

Writes OUT/compare.png and .pdf (best fitness so far against episodes evaluated: median over runs,
the band from the lowest to the highest run) and OUT/compare.json (per optimiser, the final best
fitness of each run, its median, and a two-sided Mann–Whitney U test against CMA-ES).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

OPTIMISERS = {
    "cma": ("CMA-ES (pycma)", {}),
    "SNES": ("SNES (evosax)", {"optimiser.kind": "evosax", "optimiser.strategy": "SNES"}),
    "Sep_CMA_ES": ("Sep-CMA-ES (evosax)", {"optimiser.kind": "evosax", "optimiser.strategy": "Sep_CMA_ES"}),
    "map-elites": ("MAP-Elites (pyribs)", {"optimiser.kind": "map-elites"}),
}


def run(name: str, runs: int, out: Path) -> Path:
    from hetswarm.config import load_config
    from hetswarm.evolve import run_experiment

    _, overrides = OPTIMISERS[name]
    config = load_config("quick", {"name": f"compare-{name}", "runs": runs, **overrides})
    t0 = time.perf_counter()
    run_experiment(config, out / name, quiet=True)
    print(f"{name}: {runs} run(s) in {time.perf_counter() - t0:.0f} s → {out / name}")
    return out / name


def best_so_far(run_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """Episodes evaluated after each generation (G,), and each run's best median fitness so far (R, G)."""
    from hetswarm.evolve import rundir

    config = rundir.saved_config(run_dir)
    curves = []
    for r in range(config.runs):
        history = rundir.load_history(rundir.run_path(run_dir, r) / rundir.HISTORY, config)
        curves.append(np.maximum.accumulate(history.fitness.max(axis=1)))
    opt = config.optimiser
    episodes = opt.popsize * opt.reps * np.arange(1, opt.generations + 1)
    return episodes, np.array(curves)


def figure(results: dict, stem: Path) -> list[Path]:
    from hetswarm.report import style

    style.apply()
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    colours = ("#000000", "#0072B2", "#E69F00", "#CC79A7")
    for (name, (episodes, curves)), colour in zip(results.items(), colours):
        ax.fill_between(episodes, curves.min(axis=0), curves.max(axis=0), color=colour, alpha=0.15, linewidth=0)
        ax.plot(episodes, np.median(curves, axis=0), color=colour, label=f"{OPTIMISERS[name][0]}, {len(curves)} runs")
    ax.set_xlabel("episodes evaluated")
    ax.set_ylabel("best fitness so far (median of its episodes)")
    ax.set_title("Equal budgets on the quick task: median over runs, band = lowest to highest run")
    ax.legend(loc="upper left")
    return style.save(fig, stem)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/out/compare"))
    parser.add_argument("--only", default=",".join(OPTIMISERS), help=f"comma-separated, of {', '.join(OPTIMISERS)}")
    args = parser.parse_args()
    names = [n.strip() for n in args.only.split(",")]
    unknown = [n for n in names if n not in OPTIMISERS]
    if unknown:
        raise SystemExit(f"unknown optimiser {unknown[0]!r}; valid: {', '.join(OPTIMISERS)}")
    args.out.mkdir(parents=True, exist_ok=True)
    results = {name: best_so_far(run(name, args.runs, args.out)) for name in names}

    from scipy.stats import mannwhitneyu

    table = {}
    for name, (_, curves) in results.items():
        final = curves[:, -1]
        row = {"label": OPTIMISERS[name][0], "final_best": final.tolist(), "median": float(np.median(final))}
        if name != "cma" and "cma" in results:
            row["mann_whitney_p_vs_cma"] = float(mannwhitneyu(final, results["cma"][1][:, -1]).pvalue)
        table[name] = row
        print(f"{OPTIMISERS[name][0]:22s} final best: median {row['median']:.4f}, runs {np.round(final, 4).tolist()}")
    (args.out / "compare.json").write_text(json.dumps(table, indent=2) + "\n")
    for path in figure(results, args.out / "compare"):
        print(path)


if __name__ == "__main__":
    main()
