"""Evolution (SPEC §7): CMA-ES over swarm genomes, resumable run directories, local or Dask evaluation."""

from hetswarm.evolve.loop import run_experiment
from hetswarm.evolve.rundir import finished_best, saved_config

__all__ = ["finished_best", "run_experiment", "saved_config"]
