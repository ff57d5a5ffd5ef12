"""`kind = "evosax"`: any strategy of evosax's registry (`strategy = "SNES"`, "Open_ES", "Sep_CMA_ES", …) on JAX's CPU.

Optional extra `pip install 'hetswarm[evosax]'`. The strategy object holds no run state (evosax's
design): `init → state`, `ask(key, state, params)`, `tell(key, population, fitness, state, params)`.
That state, a tree of JAX arrays, is written to the run directory after every generation
(`optimiser.npz`, one array per leaf, float64 bytes as they are) and read back on resume, so a
resumed run continues from exactly the state it stopped at. JAX runs with 64-bit floats.

Keys: every JAX key comes from the §9 key tree, (seed, run, OPTIMISER_KEY, 0) for `init` and
(seed, run, OPTIMISER_KEY, 1 + g, 0 | 1) for generation g's ask | tell: a key depends on what it is
for, never on the state, so the same seed gives the same run on any machine layout.

Population-based strategies (DifferentialEvolution, PSO, SimpleGA, …) are initialised from an
evaluated population: their generation 0 asks the initial population, mean + σ0·N(0, I), and its tell
is their `init`. evosax minimises; it is told −f. Genomes outside the bounds are clipped before they
are evaluated (and recorded clipped); the strategy is told about the population it asked.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import os
import platform
import threading
import types
from contextlib import contextmanager
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from hetswarm.errors import UserError
from hetswarm.evolve.keys import OPTIMISER_KEY
from hetswarm.evolve.optimisers import fixed_order
from hetswarm.evolve.optimisers.base import MAX_SIGMA0, CommonOptions, History, Optimiser, finite
from hetswarm.evolve.optimisers.cma_es import initial_mean
from hetswarm.io import npz_bytes
from hetswarm.seeds import seed_sequence

KIND = "evosax"
STATE_FILE = "optimiser.npz"  # hetswarm.evolve.run_folder.OPTIMISER_STATE
EXTRA = "pip install 'hetswarm[evosax]'"
PlainValue = bool | int | float | str | list[float]


class Options(CommonOptions):
    """An evosax strategy by its registry name, σ0, and its own settings passed through."""

    kind: Literal["evosax"] = "evosax"
    strategy: str = "SNES"
    sigma0: float = Field(1.0, gt=0.0, le=MAX_SIGMA0)  # the strategy's std_init; population-based: initial spread
    params: dict[str, PlainValue] = Field(default_factory=dict)  # fields of the strategy's Params (hyper-parameters)
    options: dict[str, PlainValue] = Field(default_factory=dict)  # its constructor's keyword arguments of plain types
    optimizer: dict[str, PlainValue] = Field(
        default_factory=dict
    )  # an optax optimiser: {name = "adam", learning_rate = 0.05}

    @field_validator("sigma0")
    @classmethod
    def _finite(cls, value: float) -> float:
        return finite(value, "sigma0")


# XLA compiles for the processor it runs on: with AVX2 it fuses multiplies and adds (FMA) and takes
# wider vectors, and the same strategy evolves other genomes than on a processor without (measured:
# SNES and CMA_ES digests differ between --xla_cpu_max_isa=AVX and AVX2). Every x86-64 processor of
# the last 15 years has SSE4.2; compiled for it, the bits are the same on all of them (§9).
XLA_ISA_FLAG = "--xla_cpu_max_isa=SSE4_2"
# evosax modules whose jnp.linalg.eigh goes to LAPACK, whose BLAS kernels depend on the processor
EIGH_MODULES = ("evosax.algorithms.distribution_based.cma_es",)


def _pin_xla_isa() -> None:
    """XLA_FLAGS gains XLA_ISA_FLAG on x86-64 (before JAX starts its CPU backend), unless the user set an ISA."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_max_isa" not in flags:
        os.environ["XLA_FLAGS"] = f"{flags} {XLA_ISA_FLAG}".strip()


def _libraries():
    """jax (CPU, 64-bit floats) and evosax's algorithms, or one line saying how to install them."""
    os.environ.setdefault("JAX_PLATFORMS", "cpu")  # before jax is first imported: the CPU backend, no probing
    _pin_xla_isa()
    try:
        import evosax.algorithms as algorithms  # noqa: I001 (jax first: its platform is set above)
        import jax
    except ImportError as exc:
        raise UserError(f"optimiser kind 'evosax' needs the optional extra: {EXTRA} ({exc})") from None
    jax.config.update("jax_enable_x64", True)  # genomes and state in float64, as pycma's
    return jax, algorithms


class _Jnp(types.ModuleType):
    """jax.numpy with `linalg.eigh` computed by fixed_order.eigh on the host (a pure callback)."""

    def __init__(self, jax, jnp):
        super().__init__("jax.numpy")

        def eigh(matrix, *args, **kwargs):
            shapes = (
                jax.ShapeDtypeStruct(matrix.shape[-1:], matrix.dtype),
                jax.ShapeDtypeStruct(matrix.shape, matrix.dtype),
            )
            values, vectors = jax.pure_callback(
                lambda m: tuple(np.asarray(a, dtype=m.dtype) for a in fixed_order.eigh(m)), shapes, matrix
            )
            return values, vectors

        self._jnp = jnp
        self.linalg = types.SimpleNamespace(**{**vars(jnp.linalg), "eigh": eigh})

    def __getattr__(self, name):
        return getattr(self._jnp, name)


_eigh_lock = threading.RLock()


@contextmanager
def _fixed_order_eigh(jax):
    """Within this block (where evosax traces ask and tell), evosax's eigh runs in fixed order (§9)."""
    with _eigh_lock:
        modules = [importlib.import_module(name) for name in EIGH_MODULES]
        saved = [module.jnp for module in modules]
        for module in modules:
            module.jnp = _Jnp(jax, saved[0])
        try:
            yield
        finally:
            for module, original in zip(modules, saved):
                module.jnp = original


# registry entries one run of one population cannot drive, and why
UNSUPPORTED = {
    "RandomSearch": "it needs a sampling function, which a config cannot give",
    "SV_CMA_ES": "it evolves several populations at once (Stein variational); use runs = N for N searches",
    "SV_Open_ES": "it evolves several populations at once (Stein variational); use runs = N for N searches",
}


def strategies() -> list[str]:
    """The names `strategy` accepts: evosax's registry, less UNSUPPORTED."""
    _, algorithms = _libraries()
    return [name for name in algorithms.algorithms if name not in UNSUPPORTED]


def strategy_class(name: str):
    """The evosax algorithm class of registry name `name`, or one line listing the valid names."""
    _, algorithms = _libraries()
    registry = algorithms.algorithms
    loose = {k.replace("_", "").lower(): k for k in registry}
    name = loose.get(name.replace("_", "").lower(), name)  # OpenES → Open_ES, sep_cma_es → Sep_CMA_ES
    if name in UNSUPPORTED:
        raise UserError(f"evosax strategy {name} is not supported: {UNSUPPORTED[name]}")
    if name in registry:
        return registry[name]
    raise UserError(f"unknown evosax strategy {name!r}; valid: {', '.join(strategies())}")


def _optax(spec: dict):
    import optax

    spec = dict(spec)
    name = spec.pop("name", None)
    maker = getattr(optax, name, None) if isinstance(name, str) and not name.startswith("_") else None
    if not callable(maker):
        raise UserError(f"optimizer.name must name an optax optimiser (sgd, adam, adamw, …), got {name!r}")
    for key, value in spec.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise UserError(f"optimizer.{key} must be a number, got {value!r}")
    try:
        return maker(**spec)
    except TypeError as exc:
        raise UserError(f"optimizer {name!r}: {exc}") from None


def _constructor_kwargs(cls, opts: Options) -> dict:
    """`options` and `optimizer` checked against the strategy's constructor: plain keywords it takes."""
    sig = inspect.signature(cls.__init__)
    taken = {n: p for n, p in sig.parameters.items() if n not in ("self", "population_size", "solution")}
    required = [n for n, p in taken.items() if p.default is inspect.Parameter.empty]
    plain = [n for n, p in taken.items() if isinstance(p.default, bool | int | float | str)]
    plain += [n for n in required if n.startswith("num_")]  # counts without a default (SV_*'s num_populations)
    kwargs = {}
    for name, value in opts.options.items():
        if name not in plain:
            raise UserError(
                f"evosax strategy {cls.__name__} takes no option {name!r}; valid: {', '.join(plain) or 'none'}"
            )
        default = taken[name].default
        want = int if default is inspect.Parameter.empty else type(default)
        if not (type(value) is want or (want is float and type(value) is int)):
            raise UserError(f"option {name!r} of {cls.__name__} must be {want.__name__}, got {value!r}")
        kwargs[name] = value
    if "std_schedule" in taken and "std_schedule" not in kwargs:  # Open_ES & co: σ0 is their constant std
        import optax

        kwargs["std_schedule"] = optax.constant_schedule(opts.sigma0)
    if opts.optimizer:
        if "optimizer" not in taken:
            raise UserError(f"evosax strategy {cls.__name__} takes no optax optimizer; leave [optimiser] optimizer out")
        kwargs["optimizer"] = _optax(opts.optimizer)
    missing = [n for n in required if n not in kwargs]
    if any(n in plain for n in missing):
        given = ", ".join(f"options.{n}" for n in missing if n in plain)
        raise UserError(f"evosax strategy {cls.__name__} needs {given} in [optimiser]")
    if missing:
        raise UserError(
            f"evosax strategy {cls.__name__} needs {', '.join(missing)}, a function a config cannot give; "
            f"choose another strategy"
        )
    return kwargs


def _params(jnp, default, opts: Options, name: str):
    """The strategy's default Params with `params` (and σ0 as std_init) put in, each of its own shape."""
    fields = {f.name for f in dataclasses.fields(default)}
    changes = dict(opts.params)
    if "std_init" in fields:
        changes.setdefault("std_init", opts.sigma0)
    for key, value in changes.items():
        if key not in fields:
            raise UserError(
                f"evosax strategy {name} has no hyper-parameter {key!r}; valid: {', '.join(sorted(fields))}"
            )
        old = getattr(default, key)
        if isinstance(value, str) or (isinstance(value, list) and not all(isinstance(v, int | float) for v in value)):
            raise UserError(f"hyper-parameter {key!r} of {name} must be a number or a list of numbers, got {value!r}")
        new = jnp.asarray(value, dtype=jnp.asarray(old).dtype)
        if new.shape != jnp.shape(old):
            new = jnp.broadcast_to(new, jnp.shape(old)) if new.ndim == 0 else None
            if new is None:
                raise UserError(f"hyper-parameter {key!r} of {name} has shape {jnp.shape(old)}, got {np.shape(value)}")
        changes[key] = new
    return default.replace(**changes)


class Evosax(Optimiser):
    """One run of an evosax strategy; its state is explicit and saved whole after every generation."""

    def __init__(self, config, run: int):
        jax, algorithms = _libraries()
        import jax.numpy as jnp

        self.jax, self.jnp = jax, jnp
        opts = config.optimiser
        cls = strategy_class(opts.strategy)
        self.name = cls.__name__
        length, lam = config.genome_length, opts.popsize
        kwargs = _constructor_kwargs(cls, opts)
        try:
            self.algo = cls(population_size=lam, solution=jnp.zeros(length), **kwargs)
        except (AssertionError, ValueError, TypeError) as exc:  # e.g. Open_ES's even population
            raise UserError(f"evosax strategy {self.name} with popsize {lam}: {exc or 'refused'}") from None
        self.params = _params(jnp, self.algo.default_params, opts, self.name)
        self.population_based = isinstance(self.algo, algorithms.population_based.base.PopulationBasedAlgorithm)
        self.bounds, self.sigma0, self.lam = opts.bounds, opts.sigma0, lam
        self.seed, self.run, self.generation = config.seed, run, 0
        self.mean = jnp.asarray(initial_mean(config, run))
        self.state = None if self.population_based else self._algo("init", self._key(0), self.mean, self.params)
        self._asked = None

    def _algo(self, method: str, *args):
        """The strategy's init / ask / tell, traced and run with the fixed-order eigh."""
        with _fixed_order_eigh(self.jax):
            return getattr(self.algo, method)(*args)

    def _key(self, *path: int):
        words = seed_sequence(self.seed, self.run, OPTIMISER_KEY, *path).generate_state(2, dtype=np.uint32)
        return self.jax.random.wrap_key_data(self.jnp.asarray(words, dtype=self.jnp.uint32))

    def ask(self) -> np.ndarray:
        key = self._key(1 + self.generation, 0)
        if self.state is None:  # a population-based strategy's first generation: its initial population
            z = self.jax.random.normal(key, (self.lam, self.mean.shape[0]))
            population = self.mean + self.sigma0 * z
        else:
            population, self.state = self._algo("ask", key, self.state, self.params)
        if population.shape != (self.lam, self.mean.shape[0]):
            raise UserError(f"evosax strategy {self.name} asked {population.shape} genomes, not ({self.lam}, L)")
        genomes = np.asarray(population, dtype=np.float64)
        if not np.all(np.isfinite(genomes)):
            raise UserError(
                f"evosax strategy {self.name} asked non-finite genomes in generation {self.generation} (it "
                f"diverged); the generations before are kept: try a smaller sigma0 or learning rate in a new run"
            )
        self._asked = population
        return np.clip(genomes, *self.bounds)

    def tell(self, fitness: np.ndarray, descriptors: np.ndarray | None = None) -> None:
        if self._asked is None:
            raise RuntimeError("tell() before ask()")
        key, f = self._key(1 + self.generation, 1), -self.jnp.asarray(fitness, dtype=self.jnp.float64)
        if self.state is None:
            self.state = self._algo("init", key, self._asked, f, self.params)
        else:
            self.state, _ = self._algo("tell", key, self._asked, f, self.state, self.params)
        self._asked, self.generation = None, self.generation + 1

    # --- the state, saved and restored exactly -------------------------------------------------------

    def _leaves(self, state):
        flat, treedef = self.jax.tree_util.tree_flatten_with_path(state)
        return [self.jax.tree_util.keystr(path) for path, _ in flat], [leaf for _, leaf in flat], treedef

    def _template(self):
        """A state of the right structure (the values are replaced on restore)."""
        if not self.population_based:
            return self._algo("init", self._key(0), self.mean, self.params)
        population = self.jnp.zeros((self.lam, self.mean.shape[0]))
        return self._algo("init", self._key(0), population, self.jnp.zeros(self.lam), self.params)

    def state_files(self, history: History) -> dict[str, bytes]:
        if self.state is None:
            return {}
        names, leaves, _ = self._leaves(self.state)
        arrays = {"generation": np.array(self.generation), "paths": np.array(names, dtype=str)}
        for i, leaf in enumerate(leaves):
            if self.jnp.issubdtype(self.jnp.asarray(leaf).dtype, self.jax.dtypes.prng_key):
                leaf = self.jax.random.key_data(leaf)
            arrays[f"leaf_{i:04d}"] = np.asarray(leaf)
        return {STATE_FILE: npz_bytes(compressed=False, **arrays)}

    def resume(self, history: History, saved: dict, where: str) -> None:
        if history.generations == 0:
            return
        data = saved.get(STATE_FILE)
        fail = f"{where}: the evosax state {STATE_FILE} beside it"
        if data is None:
            raise UserError(f"{fail} is missing; cannot resume this run")
        names, leaves, treedef = self._leaves(self._template())
        recorded = [str(p) for p in np.asarray(data.get("paths", np.array([], dtype=str)))]
        if recorded != names or int(data.get("generation", -1)) != history.generations:
            raise UserError(f"{fail} is not the state of {self.name} after generation {history.generations}")
        restored = []
        for i, leaf in enumerate(leaves):
            value = np.asarray(data[f"leaf_{i:04d}"])
            if self.jnp.issubdtype(self.jnp.asarray(leaf).dtype, self.jax.dtypes.prng_key):
                restored.append(self.jax.random.wrap_key_data(self.jnp.asarray(value)))
                continue
            restored.append(self.jnp.asarray(value))  # its dtype as saved: some strategies change it after init
        self.state = self.jax.tree_util.tree_unflatten(treedef, restored)
        self.generation = history.generations


def create(config, run: int) -> Evosax:
    return Evosax(config, run)


def label(config) -> str:
    opts = config.optimiser
    try:
        from importlib.metadata import version

        lib = f"evosax {version('evosax')}"
    except Exception:  # not installed: the label of a finished run's report still reads
        lib = "evosax"
    return f"{opts.strategy} ({lib}, σ0 {opts.sigma0:g})"


def measures(config) -> tuple[str, ...]:
    return ()


def check(config) -> None:
    """The strategy's name, constructor options and hyper-parameters, refused before anything is written."""
    Evosax(config, 0)
