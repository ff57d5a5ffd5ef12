"""A saved controller: genome + reservoirs + where it came from, in one self-contained JSON file."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hetswarm import limits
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
        where = str(Path(path))
        data = read_json(path)  # 5 000-digit numbers and deep nesting are one UserError there too
        if not isinstance(data, dict) or "genome" not in data or "reservoirs" not in data:
            raise UserError(f"{where!r} is not a controller file (needs 'genome' and 'reservoirs')")
        res = data["reservoirs"]
        if not isinstance(res, dict) or "w1" not in res or "w2" not in res:
            raise UserError(f"controller file {where!r} is malformed: 'reservoirs' needs 'w1' and 'w2'")
        task = data.get("task", {})
        if not isinstance(task, dict):
            raise UserError(f"controller file {where!r} is malformed: 'task' must be an object, got {limits.shown(task)}")
        try:
            reservoirs = Reservoirs(limits.float_array(f"reservoir w1 in {where!r}", res["w1"], MAX_WEIGHTS),
                                    limits.float_array(f"reservoir w2 in {where!r}", res["w2"], MAX_WEIGHTS))
            genome = limits.float_array(f"genome in {where!r}", data["genome"], MAX_WEIGHTS)
            record = {name: _record(data, name, kind, where) for name, kind in
                      (("fitness", float), ("run", int), ("generation", int), ("candidate", int))}
            _check_task(task)
            return cls(genome=genome, reservoirs=reservoirs, task=dict(task), **record)
        except UserError as exc:
            raise UserError(f"controller file {where!r}: {exc}") from None


MAX_WEIGHTS = limits.MAX_GROUPS * limits.MAX_HIDDEN * (limits.MAX_HIDDEN + 9)


def _record(data: dict, name: str, kind: type, where: str):
    """fitness (a number or null) and run, generation, candidate (integers) of a controller file."""
    value = data.get(name)
    if value is None:
        return float("nan") if kind is float else -1
    if kind is float and (isinstance(value, float) or (type(value) is int and abs(value) <= 1e308)):
        return float(value)  # NaN too: a run may record it
    if kind is int and isinstance(value, int) and not isinstance(value, bool) and abs(value) < 2**63:
        return value
    raise UserError(f"{name!r} must be {'a number' if kind is float else 'an integer'}, got {limits.shown(value)}")


def _check_task(task: dict) -> None:
    """The training task a controller records: the types `Training.from_task` expects, and a valid Task (§6)."""
    if not task:
        return
    number = (int, float)
    kinds = {"arena": (str,), "n_robots": (int,), "counts": (list,), "r_dist": number, "duration": number}
    for key, types in kinds.items():
        value = task.get(key)
        if key in task and (isinstance(value, bool) or not isinstance(value, types)):  # null too
            raise UserError(f"task {key!r} has the wrong type: {limits.shown(value)}")
    counts = task.get("counts", [10, 10])
    if not all(type(c) is int for c in counts):
        raise UserError(f"task 'counts' must be a list of integers, got {limits.shown(counts)}")
    from hetswarm.model.task import Task

    Task(arena=task.get("arena", "circle"), n_robots=task.get("n_robots", 20), counts=tuple(counts),
         r_dist=task.get("r_dist", 1.0), duration=task.get("duration", 600.0))
