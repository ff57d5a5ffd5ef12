"""Resume after a SIGKILL of `hetswarm evolve` mid-generation equals the uninterrupted run (§7, docs/evolution.md)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hetswarm.config import load_config
from hetswarm.evolve import run_experiment

HETSWARM = Path(sys.executable).with_name("hetswarm")
COMPARED = (
    "config.toml",
    "best.json",
    "runs/run_000/history.npz",
    "runs/run_000/progress.csv",
    "runs/run_000/best.json",
    "runs/run_000/status.json",
    "runs/run_000/reservoirs.npz",
    "runs/run_001/history.npz",
    "runs/run_001/best.json",
)


def generations_done(out: Path, run: int) -> int:
    try:
        return json.loads((out / "runs" / f"run_{run:03d}" / "status.json").read_text())["generations_done"]
    except (OSError, ValueError, KeyError):
        return 0


EVOSAX = {"optimiser.kind": "evosax", "optimiser.strategy": "SNES", "optimiser.sigma0": 0.5}
CMA_ME = {"optimiser.kind": "map-elites", "optimiser.emitter": "cma-me", "optimiser.emitters": 2}


def optimiser_files(out: Path) -> list[str]:
    """The optimiser's own files of each run (an evosax state, an archive): compared as well."""
    return sorted(str(p.relative_to(out)) for p in out.glob("runs/run_*/*.npz") if p.name != "reservoirs.npz")


@pytest.mark.slow
@pytest.mark.parametrize(
    "kind, fitness, optimiser",
    [
        ("reservoir", "light", {}),
        ("mlp", "flocking", {}),
        ("reservoir", "light", EVOSAX),
        ("reservoir", "light", CMA_ME),
    ],
    ids=["cma", "cma-mlp-flocking", "evosax-SNES", "map-elites-CMA-ME"],
)
def test_resume_after_sigkill_mid_generation_is_bit_identical(tmp_path, kind, fitness, optimiser):
    """§7: kill -9 while a generation is being evaluated; running the same command again ends
    with exactly the files of an uninterrupted run (genomes, fitnesses, bests), bit for bit —
    for the paper's controller and fitness, for another kind and fitness (docs/extending.md), and for an
    evosax strategy, whose state is restored from optimiser.npz, and for MAP-Elites (CMA-ME), whose
    archive.npz is rebuilt by replay (docs/optimisers.md)."""
    # a generation of 16 episodes × 3000 steps takes ~0.2 s here: the kill lands inside one
    config = load_config(
        "smoke",
        {
            "name": "killed",
            "runs": 2,
            "popsize": 8,
            "reps": 2,
            "generations": 4,
            "duration": 300.0,
            "seed": 11,
            "controller.kind": kind,
            "task.fitness": fitness,
            **optimiser,
        },
    )
    path = tmp_path / "killed.toml"
    path.write_text(config.to_toml())
    reference = tmp_path / "reference"
    run_experiment(config, reference, quiet=True)

    out = tmp_path / "killed"
    cmd = [str(HETSWARM), "evolve", str(path), "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while generations_done(out, 0) < 2 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
    assert 2 <= generations_done(out, 0) < 4, "the kill must interrupt the run before it finished"
    assert not (out / "best.json").exists()

    resumed = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    assert "run 0: best fitness" in resumed.stdout
    state = optimiser_files(reference)
    assert len(state) == (4 if optimiser else 2)  # history.npz of each run, and the kind's own file
    for name in [*COMPARED, *state]:
        assert (out / name).read_bytes() == (reference / name).read_bytes(), name
