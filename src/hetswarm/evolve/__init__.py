"""Evolution (SPEC §7): optimisers by name over swarm genomes, resumable run directories, local or Dask evaluation."""

from __future__ import annotations

__all__ = ["finished_best", "run_experiment", "saved_config"]


def __getattr__(name: str):
    # lazy: hetswarm.config imports hetswarm.evolve.optimisers, and the loop imports hetswarm.config
    if name == "run_experiment":
        from hetswarm.evolve.loop import run_experiment

        return run_experiment
    if name == "finished_best":
        from hetswarm.evolve.directory import finished_best

        return finished_best
    if name == "saved_config":
        from hetswarm.evolve.directory import saved_config

        return saved_config
    raise AttributeError(f"module 'hetswarm.evolve' has no attribute {name!r}")
