"""One experiment in one TOML file: task, robot, controller, optimiser, runs and seed (SPEC §7), validated.

The sections are the file's schema; `ExperimentConfig.to_task()` turns [task], [robot] and the
controller's kind into the one `Task` that the evaluators, the run directory and the validation
experiments pass on.

`load_config("quick")` reads a built-in preset (`src/hetswarm/presets/*.toml`), `load_config("my.toml")`
a file; `overrides` set single values (`{"generations": 5}` or `{"optimiser.generations": 5}`).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import Field, ValidationError, create_model, field_validator, model_validator

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.evolve.optimisers import KINDS as OPTIMISERS
from hetswarm.evolve.optimisers import OptimiserOptions
from hetswarm.evolve.optimisers import complete as complete_optimiser
from hetswarm.evolve.optimisers import validate as validate_optimiser
from hetswarm.evolve.optimisers.cma_es import Options as CmaOptions
from hetswarm.model.controllers import controller_kind
from hetswarm.model.fidelity import Model
from hetswarm.model.fitness import fitness_function
from hetswarm.model.robot import RobotParams
from hetswarm.model.task import Task, even_counts
from hetswarm.schema import Section

_Section = Section


class TaskConfig(_Section):
    """The training task (§6): arena, swarm size N, robots per sub-group, spawn distance, seconds."""

    arena: str = "circle"
    n_robots: int = Field(20, ge=1, le=limits.MAX_ROBOTS)
    counts: list[int] = Field(default_factory=lambda: [10, 10], min_length=1, max_length=limits.MAX_GROUPS)
    r_dist: float = Field(1.0, ge=0.0, le=limits.MAX_R_DIST)
    duration: float = Field(600.0, gt=0.0, le=limits.MAX_DURATION)
    fitness: str = "light"

    @field_validator("fitness")
    @classmethod
    def _known_fitness(cls, name: str) -> str:
        fitness_function(name)  # an unknown name: the valid ones listed
        return name


# [robot]: the constants of §3–§4, one key per RobotParams field with its default; RobotParams checks values
RobotConfig = create_model(
    "RobotConfig",
    __base__=_Section,
    **{f.name: (int if f.type in (int, "int") else float, f.default) for f in dataclasses.fields(RobotParams)},
)


class ControllerConfig(_Section):
    """The controller kind (hetswarm.model.controllers.KINDS) and K sub-groups of `hidden` units per layer (§5)."""

    kind: str = "reservoir"
    n_groups: int = Field(2, ge=1, le=limits.MAX_GROUPS)
    hidden: int = Field(9, ge=1, le=limits.MAX_HIDDEN)

    @field_validator("kind")
    @classmethod
    def _known_kind(cls, name: str) -> str:
        controller_kind(name)  # an unknown kind: the valid ones listed
        return name


class ModelConfig(_Section):
    """Which aspects follow the authors' released code instead of the paper (docs/fidelity.md):
    `name` = paper (default), released, paper+network+spawn, released-network, …"""

    name: str = "paper"

    @field_validator("name")
    @classmethod
    def _known_model(cls, name: str) -> str:
        return Model.parse(name).name  # unknown names and aspects: the valid ones listed


class ExperimentConfig(_Section):
    """A whole evolutionary experiment: `runs` independent optimiser runs from experiment seed `seed`."""

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", max_length=100)
    seed: int = Field(0, ge=0, le=limits.MAX_SEED)
    runs: int = Field(1, ge=1, le=limits.MAX_RUNS)
    task: TaskConfig = Field(default_factory=TaskConfig)
    robot: RobotConfig = Field(default_factory=RobotConfig)
    controller: ControllerConfig = Field(default_factory=ControllerConfig)
    optimiser: OptimiserOptions = Field(default_factory=CmaOptions)  # [optimiser] kind: hetswarm.evolve.optimisers
    model: ModelConfig = Field(default_factory=ModelConfig)

    @model_validator(mode="before")
    @classmethod
    def _optimiser_defaults(cls, data):
        # a kind's defaults may depend on the rest of the experiment (map-elites: its descriptors on K)
        if isinstance(data, dict) and isinstance(data.get("optimiser"), dict):
            data = {**data, "optimiser": complete_optimiser(data["optimiser"], data)}
        return data

    @model_validator(mode="after")
    def _consistent(self) -> ExperimentConfig:
        if len(self.task.counts) != self.controller.n_groups:
            raise ValueError(
                f"task.counts {self.task.counts} lists {len(self.task.counts)} groups but "
                f"controller.n_groups is {self.controller.n_groups}"
            )
        self.to_task()  # arena name, counts summing to N, duration a multiple of 0.1 s: Task checks them
        opt, n, k, h = self.optimiser, self.task.n_robots, self.controller.n_groups, self.controller.hidden
        episodes = opt.popsize * opt.reps
        if episodes > limits.MAX_EPISODES:
            raise ValueError(
                f"a generation of popsize {opt.popsize:,} × reps {opt.reps:,} = {episodes:,} episodes "
                f"is more than the {limits.MAX_EPISODES:,} one batch may hold"
            )
        limits.check_memory(
            f"a generation of {episodes:,} episodes × {n:,} robots", limits.batch_bytes(episodes, n, k, h)
        )
        history = 8.0 * opt.generations * opt.popsize * (self.genome_length + opt.reps + 1)
        limits.check_memory(
            f"the history of one run ({opt.generations:,} generations × {opt.popsize:,} genomes of "
            f"{self.genome_length:,} numbers)",
            history,
        )
        fixed = sum(math.prod(shape) for shape in controller_kind(self.controller_kind).fixed(k, h).values())
        limits.check_memory(f"the fixed arrays of {k} {self.controller_kind} networks of {h} units", 8.0 * fixed)
        validate_optimiser(self)  # the kind's own checks against the whole experiment
        if opt.kind == "cma":
            limits.check_memory(
                f"CMA-ES's covariance matrices for a genome of {self.genome_length:,} numbers",
                3 * 8.0 * self.genome_length**2,
            )
        return self

    @cached_property
    def _task(self) -> Task:
        t = self.task
        model = Model.parse(self.model.name)
        given = {name: getattr(self.robot, name) for name in self.robot.model_fields_set}
        if "kind" in self.controller.model_fields_set:
            given["controller"] = self.controller.kind
        conflicts = model.conflicts(given)
        if conflicts:  # a setting the model decides, given otherwise: say so rather than pick one
            raise ValueError(f"{conflicts[0]}; leave it out or choose another [model] name")
        try:
            robot = RobotParams(**self.robot.model_dump())
        except UserError as exc:
            raise ValueError(f"robot: {exc}") from None
        task = Task(
            arena=t.arena,
            n_robots=t.n_robots,
            counts=tuple(t.counts),
            r_dist=t.r_dist,
            duration=t.duration,
            robot=robot,
            fitness=t.fitness,
            controller=self.controller.kind,
        )
        return task.with_model(model) if model.released else task

    def to_task(self) -> Task:
        """The training task: [task], [robot], the controller's kind and the [model] as the one `Task`."""
        return self._task

    @property
    def controller_kind(self) -> str:
        """The controller kind the runs evolve: [controller] kind, or `released` under the released network."""
        return self.to_task().controller

    @property
    def genome_length(self) -> int:
        """Genome length of the configured networks (the kind's genes per group × K)."""
        return controller_kind(self.controller_kind).genes(self.controller.hidden) * self.controller.n_groups

    @property
    def episodes_per_generation(self) -> int:
        return self.optimiser.popsize * self.optimiser.reps

    def settings(self) -> dict:
        """Every setting as plain values, with the robot constants and controller kind the task has
        (a [model] aspect sets them): what config.toml holds, so that reading it back gives this task."""
        data = self.model_dump()
        task = self.to_task()
        data["robot"] = dataclasses.asdict(task.robot)
        data["controller"]["kind"] = task.controller
        return data

    def to_toml(self) -> str:
        import tomli_w

        return tomli_w.dumps(self.settings())


SECTIONS = {
    "task": TaskConfig,
    "robot": RobotConfig,
    "controller": ControllerConfig,
    "optimiser": None,  # one of the kinds' Options: every kind's keys are settable (section_fields)
    "model": ModelConfig,
}


def section_fields(section: str) -> list[str]:
    """The keys of a config section; of [optimiser], those of every kind (kind first), in order."""
    if section != "optimiser":
        return list(SECTIONS[section].model_fields)
    names = ["kind"]
    for kind in OPTIMISERS.values():
        names += [f for f in kind.Options.model_fields if f not in names]
    return names


TOP_LEVEL = ("name", "seed", "runs")


def presets() -> tuple[str, ...]:
    """Names of the built-in presets (one TOML file each in hetswarm/presets)."""
    folder = resources.files("hetswarm") / "presets"
    return tuple(sorted(p.name[: -len(".toml")] for p in folder.iterdir() if p.name.endswith(".toml")))


def _read_source(source: str | Path) -> tuple[dict, str]:
    """The raw TOML table of a preset name or a file path, and a name for messages."""
    if isinstance(source, str) and source in presets():
        text = (resources.files("hetswarm") / "presets" / f"{source}.toml").read_text(encoding="utf-8")
        where = f"preset {source!r}"
    else:
        path = Path(source)
        if not path.is_file():
            hint = "" if path.suffix == ".toml" else f"; built-in presets: {', '.join(presets())}"
            raise UserError(f"config {str(source)!r} is neither a preset nor an existing TOML file{hint}")
        try:
            text = path.read_text(encoding="utf-8-sig")  # a BOM some editors write is fine
        except (OSError, UnicodeDecodeError) as exc:
            raise UserError(f"cannot read config {str(path)!r}: {exc}") from None
        where = f"config {str(path)!r}"
    try:
        return tomllib.loads(text), where
    except (tomllib.TOMLDecodeError, ValueError, RecursionError) as exc:  # ValueError: an int of > 4300 digits
        raise UserError(f"{where} is not valid TOML: {limits.shown(str(exc), 300)}") from None


def _resolve_key(key: str) -> tuple[str, ...]:
    """'generations' or 'optimiser.generations' → ('optimiser', 'generations')."""
    parts = tuple(key.split("."))
    if len(parts) == 1:
        if key in TOP_LEVEL:
            return parts
        owners = [name for name in SECTIONS if key in section_fields(name)]
        if len(owners) == 1:
            return (owners[0], key)
    elif len(parts) == 2 and parts[0] in SECTIONS and parts[1] in section_fields(parts[0]):
        return parts
    valid = list(TOP_LEVEL) + [f"{s}.{f}" for s in SECTIONS for f in section_fields(s)]
    raise UserError(f"unknown config setting {key!r}; valid: {', '.join(valid)}")


def _apply(raw: dict, overrides: dict) -> dict:
    data = {k: (dict(v) if isinstance(v, dict) else v) for k, v in raw.items()}
    touched = set()
    for key, value in overrides.items():
        if value is None:
            continue
        path = _resolve_key(key)
        touched.add(path[-1])
        if len(path) == 1:
            data[path[0]] = value
        else:
            section = data.setdefault(path[0], {})
            if not isinstance(section, dict):
                raise UserError(f"config section {path[0]!r} must be a table, got {section!r}")
            section[path[1]] = value
    task, ctrl = data.get("task", {}), data.get("controller", {})
    if isinstance(task, dict) and isinstance(ctrl, dict):
        # a new K or N without explicit counts means an even split; new counts without K set K
        if "counts" in touched and "n_groups" not in touched and isinstance(task.get("counts"), list):
            ctrl["n_groups"] = len(task["counts"])
            data["controller"] = ctrl
        elif "counts" not in touched and touched & {"n_groups", "n_robots"}:
            n = task.get("n_robots", TaskConfig.model_fields["n_robots"].default)
            k = ctrl.get("n_groups", ControllerConfig.model_fields["n_groups"].default)
            ok = all(isinstance(v, int) and not isinstance(v, bool) for v in (n, k))
            if ok and 1 <= n <= limits.MAX_ROBOTS and 1 <= k <= limits.MAX_GROUPS:
                task["counts"] = list(even_counts(n, k))
                data["task"] = task
    return data


def _describe(exc: ValidationError, where: str) -> str:
    problems = []
    for err in exc.errors():
        parts, kind = list(err["loc"]), None
        if parts[:1] == ["optimiser"] and len(parts) > 1 and parts[1] in OPTIMISERS:
            kind = parts.pop(1)  # the union's tag: say it in words, not in the key's path
        loc = ".".join(str(p) for p in parts)
        if err["type"] in ("union_tag_invalid", "union_tag_not_found"):
            tag = err.get("ctx", {}).get("tag", "none")
            problems.append(f"optimiser.kind: unknown optimiser kind {tag!r}; valid: {', '.join(OPTIMISERS)}")
            continue
        if err["type"] == "extra_forbidden":
            if kind is not None:
                valid = ", ".join(OPTIMISERS[kind].Options.model_fields)
                problems.append(f"unknown key {loc!r} for optimiser kind {kind!r}; valid: {valid}")
            else:
                problems.append(f"unknown key {loc!r}")
            continue
        msg = err["msg"].removeprefix("Value error, ")
        value = err.get("input")
        shown = "" if isinstance(value, dict) or err["type"] == "missing" else f" (got {limits.shown(value)})"
        problems.append(f"{loc}: {msg}{shown}" if loc else msg)
    return f"{where}: " + "; ".join(problems)


def load_config(source: str | Path, overrides: dict | None = None) -> ExperimentConfig:
    """The validated experiment of a preset name or TOML path, with single values overridden."""
    raw, where = _read_source(source)
    data = _apply(raw, overrides or {})
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise UserError(_describe(exc, where)) from None


def differences(old: ExperimentConfig, new: ExperimentConfig) -> list[str]:
    """'key: old → new' for every setting that differs (dotted keys)."""

    def flat(d: dict, prefix: str = "") -> dict[str, Any]:
        out = {}
        for k, v in d.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    a, b = flat(old.settings()), flat(new.settings())
    return [f"{k}: {a.get(k)!r} → {b.get(k)!r}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
