"""The numba kernel, the batch episode runner and the step API."""

from hetswarm.sim.batch import BatchResult, load_trace, run_batch, save_trace
from hetswarm.sim.step import SwarmBatch

__all__ = ["BatchResult", "SwarmBatch", "load_trace", "run_batch", "save_trace"]
