"""The §9 key tree of an evolution run: under the experiment seed s, run r draws from (s, r, KEY, ...)."""

RESERVOIR_KEY = 0  # the run's fixed network arrays (§5)
MEAN_KEY = 1  # the initial mean / first population, U[−1, 1]^L (§7)
OPTIMISER_KEY = 2  # the optimiser's own random stream (pycma's N(0, 1), evosax's JAX keys, ribs' emitters)
EPISODE_KEY = 3  # episodes: (s, r, 3, generation, candidate, repetition)
CMA_KEY = OPTIMISER_KEY  # the name it had when CMA-ES was the only optimiser
