"""A saved controller: genome + reservoirs + where it came from, in one self-contained JSON file."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hetswarm.errors import UserError
from hetswarm.io import read_json, write_json
from hetswarm.model.controllers import Reservoirs, split_genome


@dataclass(frozen=True, eq=False)
class SavedController:
    """The best controller of a run (SPEC §7): its genome, its run's reservoirs and its record.

    `task` holds the training task's settings (arena, n_robots, counts, r_dist, duration).
    """

    genome: np.ndarray
    reservoirs: Reservoirs
    fitness: float = float("nan")
    run: int = -1
    generation: int = -1
    candidate: int = -1
    task: dict = field(default_factory=dict)

    def __post_init__(self):
        split_genome(self.genome, self.reservoirs)  # wrong length or NaN → UserError

    def to_json(self) -> dict:
        return {
            "genome": np.asarray(self.genome, dtype=float).tolist(),
            "fitness": float(self.fitness),
            "run": int(self.run),
            "generation": int(self.generation),
            "candidate": int(self.candidate),
            "task": self.task,
            "reservoirs": {"w1": self.reservoirs.w1.tolist(), "w2": self.reservoirs.w2.tolist()},
        }

    def save(self, path) -> None:
        write_json(path, self.to_json())

    @classmethod
    def load(cls, path) -> "SavedController":
        data = read_json(path)
        where = str(Path(path))
        if not isinstance(data, dict) or "genome" not in data or "reservoirs" not in data:
            raise UserError(f"{where!r} is not a controller file (needs 'genome' and 'reservoirs')")
        try:
            res = data["reservoirs"]
            reservoirs = Reservoirs(np.asarray(res["w1"], dtype=np.float64), np.asarray(res["w2"], dtype=np.float64))
            genome = np.asarray(data["genome"], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as exc:
            raise UserError(f"controller file {where!r} is malformed: {exc}") from None
        try:
            return cls(
                genome=genome, reservoirs=reservoirs, fitness=float(data.get("fitness", float("nan"))),
                run=int(data.get("run", -1)), generation=int(data.get("generation", -1)),
                candidate=int(data.get("candidate", -1)), task=dict(data.get("task", {})),
            )
        except UserError as exc:
            raise UserError(f"controller file {where!r}: {exc}") from None
