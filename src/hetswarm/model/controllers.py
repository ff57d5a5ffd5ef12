"""Reservoir networks, sub-groups and the genome layout (SPEC §5)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hetswarm.errors import UserError
from hetswarm.model.sensors import N_INPUTS

N_OUTPUTS = 2  # (v, w)
HIDDEN = 9  # §5: both hidden layers have the input's size


@dataclass(frozen=True, eq=False)
class Reservoirs:
    """The fixed hidden weights of K networks: w1 (K, H, 9), w2 (K, H, H)."""

    w1: np.ndarray
    w2: np.ndarray

    def __post_init__(self):
        if self.w1.ndim != 3 or self.w1.shape[2] != N_INPUTS:
            raise UserError(f"reservoir w1 must have shape (K, H, {N_INPUTS}), got {self.w1.shape}")
        k, h, _ = self.w1.shape
        if self.w2.shape != (k, h, h):
            raise UserError(f"reservoir w2 must have shape {(k, h, h)}, got {self.w2.shape}")
        for name in ("w1", "w2"):
            if not np.all(np.isfinite(getattr(self, name))):
                raise UserError(f"reservoir {name} contains NaN or infinite values")

    @property
    def n_groups(self) -> int:
        return self.w1.shape[0]

    @property
    def hidden(self) -> int:
        return self.w1.shape[1]

    @property
    def genome_length(self) -> int:
        """18 per group for the paper's networks (§5)."""
        return self.n_groups * N_OUTPUTS * self.hidden

    def save(self, path) -> None:
        from hetswarm.io import save_npz

        save_npz(path, w1=self.w1, w2=self.w2)

    @classmethod
    def load(cls, path) -> "Reservoirs":
        from hetswarm.io import load_npz

        data = load_npz(path, required=("w1", "w2"))
        return cls(np.asarray(data["w1"], dtype=np.float64), np.asarray(data["w2"], dtype=np.float64))


def draw_reservoirs(rng: np.random.Generator, n_groups: int, hidden: int = HIDDEN) -> Reservoirs:
    """K reservoirs with every weight from U[−1, 1], drawn once per run (§5)."""
    if n_groups < 1:
        raise UserError(f"number of groups must be ≥ 1, got {n_groups}")
    if hidden < 1:
        raise UserError(f"hidden layer size must be ≥ 1, got {hidden}")
    w1 = rng.uniform(-1.0, 1.0, size=(n_groups, hidden, N_INPUTS))
    w2 = rng.uniform(-1.0, 1.0, size=(n_groups, hidden, hidden))
    return Reservoirs(w1, w2)


def split_genome(genome, reservoirs: Reservoirs) -> np.ndarray:
    """W_out of every group, (K, 2, H): x[2H·k : 2H·(k+1)] row-major, first H weights → v (§5)."""
    genome = np.asarray(genome, dtype=np.float64)
    if genome.ndim != 1 or genome.size != reservoirs.genome_length:
        raise UserError(
            f"genome has {genome.size} numbers; these reservoirs ({reservoirs.n_groups} groups × "
            f"{N_OUTPUTS}×{reservoirs.hidden}) need {reservoirs.genome_length}"
        )
    if not np.all(np.isfinite(genome)):
        raise UserError("genome contains NaN or infinite values")
    return genome.reshape(reservoirs.n_groups, N_OUTPUTS, reservoirs.hidden)


def forward(reservoirs: Reservoirs, w_out: np.ndarray, inputs: np.ndarray, network: np.ndarray) -> np.ndarray:
    """(N, 2) outputs y = tanh(W_out · ReLU(W_2 · ReLU(W_1 · s))) of each robot's network (§5).

    `inputs` (N, 9); `network` (N,) the index of the network each robot expresses.
    """
    w1 = reservoirs.w1[network]  # (N, H, 9)
    w2 = reservoirs.w2[network]
    h1 = np.maximum(0.0, np.einsum("nij,nj->ni", w1, inputs))
    h2 = np.maximum(0.0, np.einsum("nij,nj->ni", w2, h1))
    return np.tanh(np.einsum("nij,nj->ni", w_out[network], h2))


def group_of_robots(counts) -> np.ndarray:
    """(N,) group index per robot: the first n_1 robots are group 0, the next n_2 group 1, … (§5)."""
    return np.repeat(np.arange(len(counts)), counts)
