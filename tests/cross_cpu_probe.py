"""What tests/test_cross_cpu.py runs in a subprocess under another BLAS kernel, SIMD dispatch or thread count.

`python tests/cross_cpu_probe.py [PROBE …]` prints one JSON object: for each probe, SHA-256 digests of
the float64 bytes it produced. The probes are the arithmetic that decides what is evolved (SPEC §7, §9):

- `smoke`: the smoke preset's evolution (the kernel and CMA-ES together), its history.npz;
- `quick`: run 0 of the quick preset (50 generations of λ 20 at the paper's episodes), likewise;
- `cma`: 300 generations of the default optimiser at the paper's size (36 genes, λ 30) on the
  Rosenbrock function: long enough that pycma's covariance update and eigendecomposition run
  hundreds of times, with no simulation in the way;
- `cma-me`: 100 generations of MAP-Elites with two CMA-ES emitters (needs pyribs);
- `evosax-snes`, `evosax-cma`: 60 generations of evosax's SNES and CMA_ES (need evosax).
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

import numpy as np


def digest(values) -> str:
    return hashlib.sha256(np.ascontiguousarray(values, dtype=np.float64).tobytes()).hexdigest()


def rosenbrock(x: np.ndarray) -> np.ndarray:
    """(λ,) fitness to maximise: −Rosenbrock of each row of x (λ, L)."""
    return -np.sum(100.0 * (x[:, 1:] - x[:, :-1] ** 2) ** 2 + (1.0 - x[:, :-1]) ** 2, axis=1)


def _drive(optimiser, generations: int, descriptors=None) -> str:
    """Ask and tell `generations` times; the digest of every genome asked."""
    h = hashlib.sha256()
    for _ in range(generations):
        x = optimiser.ask()
        h.update(np.ascontiguousarray(x, dtype=np.float64).tobytes())
        optimiser.tell(rosenbrock(x), None if descriptors is None else descriptors(x))
    return h.hexdigest()


def evolution(preset: str, overrides: dict | None = None) -> dict:
    """Digests of run 0's history.npz after evolving `preset` (with `overrides`)."""
    from hetswarm.config import load_config
    from hetswarm.evolve import run_experiment

    with tempfile.TemporaryDirectory() as folder:
        run_experiment(load_config(preset, overrides), Path(folder), quiet=True)
        history = np.load(Path(folder) / "runs" / "run_000" / "history.npz")
        out = {name: digest(history[name]) for name in ("genomes", "fitness_reps", "fitness")}
        out["best_fitness"] = repr(float(history["fitness"].max()))
    return out


def _paper_config(folder: Path, optimiser: dict):
    import tomllib
    from importlib import resources

    import tomli_w

    from hetswarm.config import load_config

    raw = tomllib.loads((resources.files("hetswarm") / "presets" / "paper.toml").read_text(encoding="utf-8"))
    raw["optimiser"] = optimiser
    path = folder / "probe.toml"
    path.write_text(tomli_w.dumps(raw), encoding="utf-8")
    return load_config(path)


def cma() -> str:
    from hetswarm.config import load_config
    from hetswarm.evolve.optimisers import cma_es

    return _drive(cma_es.create(load_config("paper"), 0), 300)


def cma_me() -> str:
    from hetswarm.evolve.optimisers import map_elites

    with tempfile.TemporaryDirectory() as folder:
        config = _paper_config(
            Path(folder), {"kind": "map-elites", "emitter": "cma-me", "emitters": 2, "popsize": 20, "reps": 1}
        )

    def descriptors(x):  # three measures in [0, 1] of each genome
        return np.column_stack([np.abs(np.sin(x[:, 0])), 1.0 / (1.0 + np.abs(x[:, 1])), np.abs(np.cos(x[:, 2]))])

    return _drive(map_elites.create(config, 0), 100, descriptors)


def evosax(strategy: str) -> str:
    from hetswarm.evolve.optimisers import evosax_es

    with tempfile.TemporaryDirectory() as folder:
        config = _paper_config(Path(folder), {"kind": "evosax", "strategy": strategy, "popsize": 30})
    return _drive(evosax_es.create(config, 0), 60)


PROBES = {
    "smoke": lambda: evolution("smoke"),
    "quick": lambda: evolution("quick", {"runs": 1}),
    "cma": cma,
    "cma-me": cma_me,
    "evosax-snes": lambda: evosax("SNES"),
    "evosax-cma": lambda: evosax("CMA_ES"),
}


def main(names: list[str]) -> None:
    unknown = [n for n in names if n not in PROBES]
    if unknown:
        raise SystemExit(f"unknown probe(s) {unknown}; known: {', '.join(PROBES)}")
    print(json.dumps({name: PROBES[name]() for name in names or list(PROBES)}))


if __name__ == "__main__":
    main(sys.argv[1:])
