"""What an episode is about, described once (SPEC §2–§6): arena, swarm, spawn, duration, robot,
fitness, controller kind and model (the paper's or the released code's, aspect by aspect).
The config, the evaluators, the run directory and the validation
experiments all pass this one `Task` (or its `to_dict` form, in TOML and JSON files)."""

from __future__ import annotations

import dataclasses
import operator
from dataclasses import dataclass, field

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.model.arenas import Arena
from hetswarm.model.arenas import arena as get_arena
from hetswarm.model.controllers import controller_kind
from hetswarm.model.fidelity import Model
from hetswarm.model.robot import RobotParams
from hetswarm.model.spawn import check_whole_set
from hetswarm.model.statistics import statistics_of


def parse_counts(text: str) -> tuple[int, ...]:
    """'10,10' → (10, 10)."""
    parts = str(text).split(",")
    if len(parts) > limits.MAX_GROUPS or not all(p.strip().isdigit() and len(p.strip()) <= 9 for p in parts):
        shown = text if len(str(text)) <= 40 else str(text)[:37] + "…"
        raise UserError(
            f"groups must be comma-separated counts ≥ 0 like 10,10 (at most {limits.MAX_GROUPS} groups), got {shown!r}"
        )
    return tuple(int(p) for p in parts)


def even_counts(n_robots: int, n_groups: int = 2) -> tuple[int, ...]:
    """n_robots split as evenly as possible over n_groups, larger groups first (10, 10 for 20).

    §5 allows an empty group only when it is asked for by counts (20,0): an even split of N robots
    into K > N groups would leave groups empty without a word, so it is refused.
    """
    if n_groups > n_robots:
        raise UserError(
            f"cannot split {n_robots} robot{'s' if n_robots != 1 else ''} evenly into {n_groups} groups "
            f"({n_groups - n_robots} would be empty): use at most {n_robots} groups, or give the robots "
            f"per group as counts, e.g. 20,0 for a group left empty on purpose"
        )
    base, extra = divmod(n_robots, n_groups)
    return tuple(base + (1 if k < extra else 0) for k in range(n_groups))


@dataclass(frozen=True)
class Task:
    """One episode's setting; `counts` are the robots per sub-group, in index order (§5).

    `fitness` names a function of `hetswarm.model.fitness.FITNESS`, `controller` a kind of
    `hetswarm.model.controllers.KINDS`; `robot` holds the constants of §3–§4; `model` names the
    aspects that follow the authors' released code (`hetswarm.model.fidelity`), whose settings
    (robot constants, controller kind) the task must then hold: `with_model` sets them.
    """

    arena: str | Arena = "circle"
    n_robots: int = 20
    counts: tuple[int, ...] = (10, 10)
    r_dist: float = 1.0
    duration: float = 600.0
    robot: RobotParams = field(default_factory=RobotParams)
    fitness: str = "light"
    controller: str = "reservoir"
    model: str = "paper"

    def __post_init__(self):
        if not isinstance(self.robot, RobotParams):
            raise UserError(f"robot must be RobotParams, got {limits.shown(self.robot)}")
        statistics_of(self.fitness)  # unknown names fail with the valid ones listed, and the statistics it reads
        controller_kind(self.controller)
        try:
            counts = tuple(operator.index(c) for c in self.counts)  # ints (numpy ints too), never 2.5
        except TypeError:
            raise UserError(f"groups must be a list of integer counts, got {self.counts!r}") from None
        object.__setattr__(self, "counts", counts)
        object.__setattr__(self, "arena", self.arena if isinstance(self.arena, Arena) else str(self.arena))
        get_arena(self.arena)  # unknown names fail here, with the valid ones listed
        limits.check_count("number of robots", self.n_robots, 1, limits.MAX_ROBOTS, limits.ROBOTS_WHY)
        if not self.counts:
            raise UserError("groups must list at least one count")
        if len(self.counts) > limits.MAX_GROUPS:
            raise UserError(f"at most {limits.MAX_GROUPS} groups, got {len(self.counts)}")
        if any(c < 0 for c in self.counts):
            raise UserError(f"group counts must be ≥ 0, got {list(self.counts)}")
        if sum(self.counts) != self.n_robots:
            raise UserError(
                f"group counts {list(self.counts)} sum to {sum(self.counts)}, not to the {self.n_robots} robots"
            )
        limits.check_number(
            "r_dist",
            self.r_dist,
            0.0,
            limits.MAX_R_DIST,
            why=f"1.0 is the training distance; {limits.MAX_R_DIST:g} is far outside any arena",
        )
        limits.check_number(
            "duration",
            self.duration,
            0.0,
            limits.MAX_DURATION,
            low_open=True,
            why="seconds; the limit is one simulated day",
        )
        steps = self.duration / self.robot.control_dt
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps) or round(steps) < 1:
            raise UserError(
                f"duration {self.duration} s is not a multiple of the control period {self.robot.control_dt} s"
            )
        object.__setattr__(self, "r_dist", float(self.r_dist))
        object.__setattr__(self, "duration", float(self.duration))
        model = Model.parse(self.model)
        object.__setattr__(self, "model", model.name)
        conflicts = model.conflicts({"controller": self.controller, **dataclasses.asdict(self.robot)})
        if conflicts:
            raise UserError(f"{conflicts[0]}; Task.with_model sets it")
        if model.whole_set_spawn:
            check_whole_set(self.n_robots)  # a hopeless whole-set spawn fails here, not in a hang

    def replace(self, **changes) -> Task:
        """This task with some settings changed (and checked again)."""
        return dataclasses.replace(self, **changes)

    @property
    def fidelity(self) -> Model:
        """The task's model as a `Model` (which aspects follow the released code)."""
        return Model.parse(self.model)

    def with_model(self, model: str | Model) -> Task:
        """This task under another model: each aspect switched to released takes the released code's
        setting, each switched back to paper the paper's; aspects the two models share keep the
        task's own (a custom robot constant stays)."""
        new = Model.parse(model)
        robot = new.settings(since=self.fidelity)
        controller = robot.pop("controller", self.controller)
        return self.replace(robot=dataclasses.replace(self.robot, **robot), controller=controller, model=new.name)

    def to_dict(self) -> dict:
        """Plain JSON/TOML values; `Task.from_dict(task.to_dict()) == task` for named arenas."""
        return {
            "arena": self.arena_name,
            "n_robots": self.n_robots,
            "counts": list(self.counts),
            "r_dist": self.r_dist,
            "duration": self.duration,
            "fitness": self.fitness,
            "controller": self.controller,
            "model": self.model,
            "robot": dataclasses.asdict(self.robot),
        }

    @classmethod
    def from_dict(cls, data: dict) -> Task:
        """A Task from `to_dict`'s form; missing keys take the defaults (files older than `fitness`,
        `controller`, `robot` and `model` lack them), an unknown key or a wrong type is one UserError."""
        if not isinstance(data, dict):
            raise UserError(f"a task must be a table of settings, got {limits.shown(data)}")
        unknown = sorted(set(data) - set(TASK_TYPES))
        if unknown:
            raise UserError(f"unknown task setting {unknown[0]!r}; valid: {', '.join(TASK_TYPES)}")
        for key, types in TASK_TYPES.items():
            value = data.get(key)
            if key in data and (isinstance(value, bool) or not isinstance(value, types)):  # null too
                raise UserError(f"task {key!r} has the wrong type: {limits.shown(value)}")
        counts = data.get("counts", [10, 10])
        if not all(type(c) is int for c in counts):
            raise UserError(f"task 'counts' must be a list of integers, got {limits.shown(counts)}")
        robot = data.get("robot", {})
        robot_fields = {f.name: f.type for f in dataclasses.fields(RobotParams)}
        for key, value in robot.items():
            if key not in robot_fields:
                raise UserError(f"unknown robot parameter {key!r}; valid: {', '.join(robot_fields)}")
            wanted = int if robot_fields[key] in (int, "int") else (int, float)
            if isinstance(value, bool) or not isinstance(value, wanted):
                raise UserError(f"robot parameter {key!r} has the wrong type: {limits.shown(value)}")
        settings = {k: v for k, v in data.items() if k not in ("counts", "robot")}
        return cls(counts=tuple(counts), robot=RobotParams(**robot), **settings)

    @property
    def field(self) -> Arena:
        return get_arena(self.arena)

    @property
    def arena_name(self) -> str:
        return self.arena.name if isinstance(self.arena, Arena) else self.arena

    @property
    def n_groups(self) -> int:
        return len(self.counts)

    @property
    def n_steps(self) -> int:
        """Control periods T in the episode (6000 for 600 s)."""
        return int(round(self.duration / self.robot.control_dt))

    @property
    def groups(self) -> np.ndarray:
        """(N,) group index per robot: the first n_1 robots are group 0, the next n_2 group 1, … (§5)."""
        return np.repeat(np.arange(self.n_groups), self.counts)


_NUMBER = (int, float)
TASK_TYPES = {
    "arena": (str,),
    "n_robots": (int,),
    "counts": (list, tuple),
    "r_dist": _NUMBER,
    "duration": _NUMBER,
    "fitness": (str,),
    "controller": (str,),
    "model": (str,),
    "robot": (dict,),
}
