"""The paper's path is bit-identical to the recorded one: the kernel's batch and the smoke evolution.

tests/data/golden_paper_path.json holds SHA-256 digests of the float64 bytes of the benchmark
batch (one CMA-ES generation of the paper: 90 episodes × 20 robots × 600 s, `hetswarm bench`'s
first workload; unchanged since the extension points) and of the smoke preset's evolution history
(recorded when the optimisers' arithmetic moved to fixed order, SPEC §9; `recorded_with` says
where). A change that moves any of these numbers by one bit fails here; tests/test_cross_cpu.py
checks the same digests under other BLAS kernels, SIMD dispatch and thread counts.
"""

import hashlib
import json
from pathlib import Path

import numpy as np

from hetswarm.config import load_config
from hetswarm.evolve import run_experiment
from hetswarm.sim.batch import run_batch
from hetswarm.sim.bench import _setup

GOLDEN = json.loads((Path(__file__).parent / "data" / "golden_paper_path.json").read_text())


def digest(values) -> str:
    return hashlib.sha256(np.ascontiguousarray(values, dtype=np.float64).tobytes()).hexdigest()


def test_the_benchmark_batch_is_bit_identical_to_the_recorded_one():
    """§3–§6 with the defaults: fitness, group fitness, order and group order of 90 paper episodes."""
    task, networks, genomes, seeds = _setup(90, 20, 600.0)
    result = run_batch(task, networks, genomes, seeds)
    want = GOLDEN["bench_batch"]
    assert [repr(float(x)) for x in result.fitness[:3]] == want["fitness_head"]
    for name in ("fitness", "group_fitness", "order", "group_order"):
        assert digest(getattr(result, name)) == want[name], name


def test_a_smoke_evolution_history_is_bit_identical_to_the_recorded_one(tmp_path):
    """§7 with the defaults: every genome and every repetition's fitness of the smoke preset."""
    run_experiment(load_config("smoke"), tmp_path, quiet=True)
    history = np.load(tmp_path / "runs" / "run_000" / "history.npz")
    want = GOLDEN["smoke_history"]
    assert repr(float(history["fitness"].max())) == want["best_fitness"]
    for name in ("genomes", "fitness_reps", "fitness"):
        assert digest(history[name]) == want[name], name
