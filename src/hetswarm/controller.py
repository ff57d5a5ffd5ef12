"""Controller files: a saved controller (genome + networks + task + record) in one JSON file, and
the networks' fixed arrays in an .npz (a run directory's `reservoirs.npz`, `simulate --reservoirs`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.io import load_npz, read_json, save_npz, write_json
from hetswarm.model.controllers import HIDDEN, N_INPUTS, Networks, Reservoirs, controller_kind
from hetswarm.model.task import Task

MAX_WEIGHTS = limits.MAX_GROUPS * limits.MAX_HIDDEN * (limits.MAX_HIDDEN + N_INPUTS + 2)


def save_networks(path, networks: Networks) -> None:
    """The networks' fixed arrays as an .npz (w1, w2 for the paper's reservoirs; none for mlp), atomically."""
    save_npz(path, **networks.fixed)


def load_networks(path, kind: str = "reservoir", n_groups: int | None = None, hidden: int | None = None) -> Networks:
    """Networks of `kind` from the fixed arrays in an .npz, each checked before it is converted (§5).

    For reservoirs, K and H are read from w1's shape when not given (w1 is (K, H, 9)).
    """
    controller_kind(kind)  # an unknown kind: the valid ones listed
    data = load_npz(path)
    where = str(Path(path))
    try:
        fixed = {name: limits.float_array(f"{kind} array {name}", value, MAX_WEIGHTS) for name, value in data.items()}
        if kind == "reservoir" and (n_groups is None or hidden is None):
            return Reservoirs(fixed.get("w1", np.zeros(0)), fixed.get("w2", np.zeros(0)))
        n_groups = 2 if n_groups is None else n_groups
        hidden = HIDDEN if hidden is None else hidden
        return Networks(kind, n_groups, hidden, fixed)  # missing, extra or misshapen arrays: one UserError
    except UserError as exc:
        raise UserError(f"{where!r}: {exc}") from None


@dataclass(frozen=True, eq=False)
class SavedController:
    """The best controller of a run (SPEC §7): its genome, its run's networks, the task it was
    evolved on and where it came from."""

    genome: np.ndarray
    networks: Networks
    fitness: float = float("nan")
    run: int = -1
    generation: int = -1
    candidate: int = -1
    task: Task = field(default_factory=Task)

    def __post_init__(self):
        if not isinstance(self.networks, Networks) or not isinstance(self.task, Task):
            raise UserError("a SavedController needs Networks and a Task (Task.from_dict reads a task's dict form)")
        self.networks.weights(self.genome)  # wrong length or NaN → UserError
        if self.task.controller != self.networks.kind:
            raise UserError(
                f"the task's controller is {self.task.controller!r} but the networks are {self.networks.kind!r}"
            )

    def to_json(self) -> dict:
        net = self.networks
        return {
            "genome": np.asarray(self.genome, dtype=float).tolist(),
            "fitness": float(self.fitness),
            "run": int(self.run),
            "generation": int(self.generation),
            "candidate": int(self.candidate),
            "task": self.task.to_dict(),
            "networks": {
                "kind": net.kind,
                "n_groups": net.n_groups,
                "hidden": net.hidden,
                "fixed": {name: value.tolist() for name, value in net.fixed.items()},
            },
        }

    def save(self, path) -> None:
        write_json(path, self.to_json())

    @classmethod
    def load(cls, path) -> SavedController:
        where = str(Path(path))
        data = read_json(path)  # 5 000-digit numbers and deep nesting are one UserError there too
        if not isinstance(data, dict) or "genome" not in data or not ("networks" in data or "reservoirs" in data):
            raise UserError(f"{where!r} is not a controller file (needs 'genome' and 'networks')")
        try:
            networks = _networks(data)
            task = data.get("task", {})
            if isinstance(task, dict) and "controller" not in task:
                task = {**task, "controller": networks.kind}  # files written before controller kinds
            task = Task.from_dict(task)
            genome = limits.float_array("genome", data["genome"], MAX_WEIGHTS)
            record = {
                name: _record(data, name, kind)
                for name, kind in (("fitness", float), ("run", int), ("generation", int), ("candidate", int))
            }
            return cls(genome=genome, networks=networks, task=task, **record)
        except UserError as exc:
            raise UserError(f"controller file {where!r}: {exc}") from None


def _networks(data: dict) -> Networks:
    """The 'networks' object of a controller file, or the 'reservoirs' (w1, w2) of files before kinds."""
    if "networks" not in data:
        res = data["reservoirs"]
        if not isinstance(res, dict) or "w1" not in res or "w2" not in res:
            raise UserError("'reservoirs' needs 'w1' and 'w2'")
        return Reservoirs(*(limits.float_array(f"reservoir {name}", res[name], MAX_WEIGHTS) for name in ("w1", "w2")))
    res = data["networks"]
    if not isinstance(res, dict) or not isinstance(res.get("fixed"), dict):
        raise UserError(
            f"'networks' must be an object with 'kind', 'n_groups', 'hidden' and 'fixed', got {limits.shown(res)}"
        )
    for key in ("n_groups", "hidden"):
        if type(res.get(key)) is not int:
            raise UserError(f"networks {key!r} must be an integer, got {limits.shown(res.get(key))}")
    kind = res.get("kind")
    controller_kind(kind)  # unknown kinds: the valid ones listed
    fixed = {
        name: limits.float_array(f"{kind} array {name}", value, MAX_WEIGHTS) for name, value in res["fixed"].items()
    }
    return Networks(kind, res["n_groups"], res["hidden"], fixed)


def _record(data: dict, name: str, kind: type):
    """fitness (a number or null) and run, generation, candidate (integers) of a controller file."""
    value = data.get(name)
    if value is None:
        return float("nan") if kind is float else -1
    if kind is float and (isinstance(value, float) or (type(value) is int and abs(value) <= 1e308)):
        return float(value)  # NaN too: a run may record it
    if kind is int and isinstance(value, int) and not isinstance(value, bool) and abs(value) < 2**63:
        return value
    raise UserError(f"{name!r} must be {'a number' if kind is float else 'an integer'}, got {limits.shown(value)}")
