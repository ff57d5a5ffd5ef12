"""`kind = "cma"` (the default, SPEC §7): pycma with the paper's settings and a private random stream.

pycma computes with `fixed_order`'s linear algebra (its eigendecomposition through the CMA_eigenmethod
option, its products inside `fixed_order()`), so that a run evolves the same genomes on every CPU (§9).
Resume replays the recorded tells (no pickle): pycma's state is rebuilt exactly by asking and telling
again, and every replayed ask is checked against the recorded genomes.
"""

from __future__ import annotations

from typing import Literal

import cma
import numpy as np
from pydantic import Field, field_validator

from hetswarm.evolve.keys import MEAN_KEY, OPTIMISER_KEY
from hetswarm.evolve.optimisers import fixed_order
from hetswarm.evolve.optimisers.base import MAX_SIGMA0, CommonOptions, History, Optimiser, finite, replay
from hetswarm.seeds import generator, standard_normal

KIND = "cma"


class Options(CommonOptions):
    """CMA-ES (§7): λ, σ0, box bounds, generations, repetitions per candidate."""

    kind: Literal["cma"] = "cma"
    sigma0: float = Field(1.0, gt=0.0, le=MAX_SIGMA0)

    @field_validator("sigma0")
    @classmethod
    def _finite(cls, value: float) -> float:
        return finite(value, "sigma0")


def initial_mean(config, run: int) -> np.ndarray:
    """The run's initial mean, U[−1, 1]^L from the run's seed (§7)."""
    return generator(config.seed, run, MEAN_KEY).uniform(-1.0, 1.0, config.genome_length)


def cma_options(config, run: int) -> dict:
    """pycma options: λ, box bounds through BoundTransform, a private N(0, 1) stream (§7, §9), and the
    fixed-order eigendecomposition.

    pycma only seeds (and draws from) numpy's global RNG when `randn` is np.random.randn and `seed`
    is not NaN (cma 4.5.0, CMAEvolutionStrategy.__init__); with seed=NaN and our own `randn`
    nothing in it touches the global state. verb_log=0 keeps it from writing outcmaes/ files.
    """
    rng = generator(config.seed, run, OPTIMISER_KEY)
    opt = config.optimiser
    return {
        "popsize": opt.popsize,
        "bounds": [opt.bounds[0], opt.bounds[1]],
        "BoundaryHandler": cma.BoundTransform,
        "seed": np.nan,
        "randn": lambda *shape: standard_normal(rng, shape),  # pycma asks randn(λ, N)
        "CMA_eigenmethod": fixed_order.eigh,
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
    }


def new_strategy(config, run: int) -> cma.CMAEvolutionStrategy:
    """A fresh CMA-ES for run `run`: σ0 and initial mean from the config and the run seed."""
    with fixed_order.fixed_order():
        return cma.CMAEvolutionStrategy(initial_mean(config, run), config.optimiser.sigma0, cma_options(config, run))


class CMA(Optimiser):
    """pycma's CMAEvolutionStrategy, told −f of the very arrays it asked (it minimises; we maximise, §7)."""

    def __init__(self, es: cma.CMAEvolutionStrategy):
        self.es = es
        self._asked: list[np.ndarray] | None = None

    def ask(self) -> np.ndarray:
        with fixed_order.fixed_order():
            self._asked = self.es.ask()
        return np.asarray(self._asked, dtype=np.float64)

    def tell(self, fitness: np.ndarray, descriptors: np.ndarray | None = None) -> None:
        if self._asked is None:
            raise RuntimeError("tell() before ask()")
        with fixed_order.fixed_order():
            self.es.tell(self._asked, [-float(f) for f in fitness])
        self._asked = None

    def resume(self, history: History, saved: dict, where: str) -> None:
        replay(self, history, where)


def create(config, run: int) -> CMA:
    return CMA(new_strategy(config, run))


def label(config) -> str:
    return f"CMA-ES (pycma {cma.__version__.split()[0]}, σ0 {config.optimiser.sigma0:g})"


def measures(config) -> tuple[str, ...]:
    return ()


def check(config) -> None:
    """Nothing beyond the options' own validation."""
