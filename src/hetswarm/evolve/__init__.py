"""Evolution (SPEC §7): optimisers by name over swarm genomes, resumable run directories, local or Dask evaluation."""

from __future__ import annotations

__all__ = ["finished_best", "run_experiment", "saved_config"]


def __getattr__(name: str):
    # lazy: hetswarm.config imports hetswarm.evolve.optimisers, and the loop imports hetswarm.config
    if name == "run_experiment":
        from hetswarm.evolve.loop import run_experiment

        return run_experiment
    if name in ("finished_best", "saved_config"):
        from hetswarm.evolve import rundir

        return getattr(rundir, name)
    raise AttributeError(f"module 'hetswarm.evolve' has no attribute {name!r}")
