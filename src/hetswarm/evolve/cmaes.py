"""pycma with SPEC §7's settings and a private random stream; replay of recorded tells (no pickle)."""

from __future__ import annotations

import cma
import numpy as np

from hetswarm.config import ExperimentConfig
from hetswarm.errors import UserError
from hetswarm.seeds import generator, seed_sequence

# §9 key tree under the experiment seed s, for run r: (s, r, KEY, ...)
RESERVOIR_KEY, MEAN_KEY, CMA_KEY, EPISODE_KEY = 0, 1, 2, 3


def initial_mean(config: ExperimentConfig, run: int) -> np.ndarray:
    """The run's initial mean, U[−1, 1]^L from the run's seed (§7)."""
    return generator(config.seed, run, MEAN_KEY).uniform(-1.0, 1.0, config.genome_length)


def cma_options(config: ExperimentConfig, run: int) -> dict:
    """pycma options: λ, box bounds through BoundTransform, and a private N(0, 1) stream (§7).

    pycma only seeds (and draws from) numpy's global RNG when `randn` is np.random.randn and `seed`
    is not NaN (cma 4.5.0, CMAEvolutionStrategy.__init__); with seed=NaN and our own `randn`
    nothing in it touches the global state. verb_log=0 keeps it from writing outcmaes/ files.
    """
    state = np.random.RandomState(seed_sequence(config.seed, run, CMA_KEY).generate_state(1)[0])
    opt = config.optimiser
    return {
        "popsize": opt.popsize,
        "bounds": [opt.bounds[0], opt.bounds[1]],
        "BoundaryHandler": cma.BoundTransform,
        "seed": np.nan,
        "randn": state.randn,
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
    }


def new_strategy(config: ExperimentConfig, run: int) -> cma.CMAEvolutionStrategy:
    """A fresh CMA-ES for run `run`: σ0 and initial mean from the config and the run seed."""
    return cma.CMAEvolutionStrategy(initial_mean(config, run), config.optimiser.sigma0, cma_options(config, run))


def ask(es: cma.CMAEvolutionStrategy) -> list[np.ndarray]:
    """λ candidates, the very arrays pycma will be told about."""
    return es.ask()


def tell(es: cma.CMAEvolutionStrategy, candidates: list[np.ndarray], fitness: np.ndarray) -> None:
    """Maximise f: pycma minimises, so it is told −f for the arrays `ask` returned (§7)."""
    es.tell(candidates, [-float(f) for f in fitness])


def replay(es: cma.CMAEvolutionStrategy, genomes: np.ndarray, fitness: np.ndarray, where: str = "history") -> None:
    """Re-run the recorded generations: each ask must equal the recorded genomes bit for bit (§7)."""
    for g in range(genomes.shape[0]):
        candidates = ask(es)
        asked = np.asarray(candidates, dtype=np.float64)
        if (
            asked.shape != genomes[g].shape
            or asked.tobytes() != np.ascontiguousarray(genomes[g], dtype=np.float64).tobytes()
        ):
            raise UserError(
                f"{where}: replaying generation {g} gives other genomes than recorded "
                f"(another pycma version or machine?); cannot resume this run"
            )
        tell(es, candidates, fitness[g])
