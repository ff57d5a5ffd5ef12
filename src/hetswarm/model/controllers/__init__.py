"""Controllers by name (SPEC §5): the registry of kinds and the `Networks` a run evolves the genome of.

A kind is one module of this package that builds a `ControllerKind` (see `base.py`); `KINDS`
registers it by name, here and only here. `[controller] kind = "mlp"` in an experiment's TOML,
`Task(controller="mlp")` and `draw_networks("mlp", …)` all look it up in `KINDS`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.model.controllers import mlp, released, reservoir
from hetswarm.model.controllers.base import HIDDEN, N_INPUTS, N_OUTPUTS, ControllerKind

__all__ = [
    "HIDDEN",
    "KINDS",
    "N_INPUTS",
    "N_OUTPUTS",
    "ControllerKind",
    "Networks",
    "Reservoirs",
    "controller_kind",
    "draw_networks",
    "draw_reservoirs",
    "register",
]

KINDS: dict[str, ControllerKind] = {k.name: k for k in (reservoir.KIND, mlp.KIND, released.KIND)}


def register(kind: ControllerKind) -> ControllerKind:
    """Add a controller kind defined outside hetswarm (a plugin); its name must be new."""
    if kind.name in KINDS:
        raise UserError(f"controller kind {kind.name!r} is already registered")
    KINDS[kind.name] = kind
    return kind


def controller_kind(name) -> ControllerKind:
    """The registered kind called `name`, or one line listing the valid names."""
    if not isinstance(name, str) or name not in KINDS:
        raise UserError(f"unknown controller kind {limits.shown(name)}; valid: {', '.join(KINDS)}")
    return KINDS[name]


@dataclass(frozen=True, eq=False)
class Networks:
    """The K networks of one controller kind with H hidden units: everything but the genome (§5).

    `fixed` holds the arrays the kind draws once per run and never evolves (the paper's
    reservoirs `w1`, `w2`; none for `mlp`).
    """

    kind: str = "reservoir"
    n_groups: int = 2
    hidden: int = HIDDEN
    fixed: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self):
        spec = controller_kind(self.kind)
        limits.check_count("number of groups", self.n_groups, 1, limits.MAX_GROUPS)
        limits.check_count("hidden layer size", self.hidden, 1, limits.MAX_HIDDEN)
        shapes = spec.fixed(self.n_groups, self.hidden)
        if set(self.fixed) != set(shapes):
            need = ", ".join(shapes) or "none"
            raise UserError(f"{self.kind} networks need the fixed arrays {need}; got {', '.join(self.fixed) or 'none'}")
        arrays = {}
        for name, shape in shapes.items():
            value = np.array(self.fixed[name], dtype=np.float64)  # our own copy, frozen below
            if value.shape != shape:
                raise UserError(f"{self.kind} array {name} must have shape {shape}, got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise UserError(f"{self.kind} array {name} contains NaN or infinite values")
            value.setflags(write=False)  # a run's networks never change after they are drawn (§5)
            arrays[name] = value
        object.__setattr__(self, "fixed", MappingProxyType(arrays))

    @property
    def spec(self) -> ControllerKind:
        return KINDS[self.kind]

    @property
    def genes_per_group(self) -> int:
        return self.spec.genes(self.hidden)

    @property
    def genome_length(self) -> int:
        """K blocks of `genes_per_group` (18 per group for the paper's networks, §5)."""
        return self.n_groups * self.genes_per_group

    def weights(self, genome) -> np.ndarray:
        """The genome as (K, genes): group k's block is x[genes·k : genes·(k+1)] (§5)."""
        genome = np.asarray(genome, dtype=np.float64)
        if genome.ndim != 1:
            raise UserError(
                f"a genome must be a flat list of {self.genome_length} numbers, got an array of shape {genome.shape}"
            )
        if genome.size != self.genome_length:
            raise UserError(
                f"genome has {genome.size} numbers; these {self.kind} networks ({self.n_groups} groups × "
                f"{self.genes_per_group}) need {self.genome_length}"
            )
        if not np.all(np.isfinite(genome)):
            raise UserError("genome contains NaN or infinite values")
        return genome.reshape(self.n_groups, self.genes_per_group)

    def forward(self, weights: np.ndarray, inputs: np.ndarray, network: np.ndarray) -> np.ndarray:
        """(N, 2) outputs of each robot's network (the reference); `network` (N,) indexes the groups."""
        return self.spec.forward(self.fixed, weights, self.hidden, inputs, network)

    def kernel_arrays(self, weights: np.ndarray) -> tuple:
        """What the kernel's act step reads, from weights (E, K, genes)."""
        return self.spec.kernel_arrays(self.fixed, weights, self.hidden)

    def to_dict(self) -> dict:
        """Plain values (the arrays stay arrays): what Dask ships and `from_dict` reads back."""
        return {"kind": self.kind, "n_groups": self.n_groups, "hidden": self.hidden, "fixed": dict(self.fixed)}

    @classmethod
    def from_dict(cls, data: dict) -> Networks:
        return cls(data["kind"], data["n_groups"], data["hidden"], dict(data["fixed"]))


def draw_networks(kind: str, rng: np.random.Generator, n_groups: int, hidden: int = HIDDEN) -> Networks:
    """The networks of one run: the kind's fixed arrays drawn from the run's generator (§5, §9)."""
    spec = controller_kind(kind)
    limits.check_count("number of groups", n_groups, 1, limits.MAX_GROUPS)
    limits.check_count("hidden layer size", hidden, 1, limits.MAX_HIDDEN)
    return Networks(kind, n_groups, hidden, spec.draw(rng, n_groups, hidden))


def draw_reservoirs(rng: np.random.Generator, n_groups: int, hidden: int = HIDDEN) -> Networks:
    """The paper's K reservoirs with every weight from U[−1, 1], drawn once per run (§5)."""
    return draw_networks("reservoir", rng, n_groups, hidden)


def Reservoirs(w1, w2) -> Networks:  # noqa: N802 - reads as the paper's object
    """The paper's networks from given reservoirs w1 (K, H, 9) and w2 (K, H, H)."""
    w1, w2 = np.asarray(w1, dtype=np.float64), np.asarray(w2, dtype=np.float64)
    if w1.ndim != 3 or w1.shape[2] != N_INPUTS:
        raise UserError(f"reservoir w1 must have shape (K, H, {N_INPUTS}), got {w1.shape}")
    k, h, _ = w1.shape
    if w2.shape != (k, h, h):
        raise UserError(f"reservoir w2 must have shape {(k, h, h)}, got {w2.shape}")
    return Networks("reservoir", k, h, {"w1": w1, "w2": w2})
