"""The numba kernel and the batch episode runner."""

from hetswarm.sim.batch import BatchResult, load_trace, run_batch, save_trace

__all__ = ["BatchResult", "load_trace", "run_batch", "save_trace"]
