"""Dask evaluation (SPEC §9, docs/evolution.md): bit-identical to local, and a worker killed mid-run changes nothing."""

from __future__ import annotations

import json
import logging
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from hetswarm.config import load_config
from hetswarm.evolve import run_experiment
from hetswarm.evolve.evaluate import DaskEvaluator

COMPARED = (
    "best.json",
    "runs/run_000/history.npz",
    "runs/run_000/best.json",
    "runs/run_001/history.npz",
    "runs/run_001/progress.csv",
)


def same_results(a: Path, b: Path) -> None:
    for name in COMPARED:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


OPTIMISERS = {
    "cma": {},
    "evosax-Sep_CMA_ES": {"optimiser.kind": "evosax", "optimiser.strategy": "Sep_CMA_ES"},
    "map-elites": {"optimiser.kind": "map-elites"},
}


@pytest.mark.slow
@pytest.mark.parametrize("optimiser", list(OPTIMISERS))
def test_local_cluster_of_two_processes_is_bit_identical_to_local(tmp_path, optimiser):
    """§9: --dask local:2 splits generations in chunks over 2 worker processes; the same
    numbers as local, for every optimiser kind (the optimiser runs here, the episodes there)."""
    config = load_config(
        "smoke", {"runs": 2, "n_robots": 6, "duration": 10.0, "generations": 3, "seed": 5, **OPTIMISERS[optimiser]}
    )
    run_experiment(config, tmp_path / "local", quiet=True)
    run_experiment(config, tmp_path / "dask", dask="local:2", quiet=True)
    same_results(tmp_path / "local", tmp_path / "dask")
    for run in ("run_000", "run_001"):
        state = [p.name for p in (tmp_path / "local" / "runs" / run).glob("*.npz") if p.name != "reservoirs.npz"]
        for name in state:  # the optimiser's own files (its state, an archive) too
            assert (tmp_path / "local/runs" / run / name).read_bytes() == (
                tmp_path / "dask/runs" / run / name
            ).read_bytes()


@pytest.mark.slow
def test_killing_a_worker_mid_run_still_finishes_identically(tmp_path):
    """A worker process that dies mid-generation has its chunks retried elsewhere; the run
    carries on and ends with the results of local evaluation."""
    from distributed import Client, LocalCluster

    # chunks of ~4 episodes × 6000 steps (~0.3 s each): the kill lands while one is running
    config = load_config("smoke", {"runs": 2, "popsize": 8, "reps": 2, "generations": 3, "duration": 600.0, "seed": 5})
    run_experiment(config, tmp_path / "local", quiet=True)

    cluster = LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        silence_logs=logging.CRITICAL,
        env={"NUMBA_NUM_THREADS": "1"},
    )
    client = Client(cluster)
    try:
        pids = client.run(os.getpid)  # worker address → process id
        out = tmp_path / "dask"
        killed = []

        def kill_one_worker_mid_generation():
            status = out / "runs" / "run_000" / "status.json"
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                try:
                    done = json.loads(status.read_text())["generations_done"]
                except (OSError, ValueError, KeyError):
                    done = 0
                busy = [w for w, tasks in client.processing().items() if tasks and w in pids]
                if done >= 1 and busy:
                    time.sleep(0.1)
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed.append(pids[busy[0]])
                    return
                time.sleep(0.01)

        killer = threading.Thread(target=kill_one_worker_mid_generation)
        killer.start()
        run_experiment(config, out, quiet=True, evaluator=DaskEvaluator(client))
        killer.join()
        assert killed, "no worker was killed"
        client.wait_for_workers(2, timeout=60)  # the nanny restarted it
        assert killed[0] not in client.run(os.getpid).values()
        same_results(tmp_path / "local", out)
    finally:
        client.close()
        cluster.close()
