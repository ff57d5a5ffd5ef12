"""What an episode is about: arena, swarm, spawn distance and duration (SPEC §6)."""

from __future__ import annotations

import operator
from dataclasses import dataclass, field

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.model.arenas import Arena, arena as get_arena
from hetswarm.model.robot import RobotParams


def parse_counts(text: str) -> tuple[int, ...]:
    """'10,10' → (10, 10)."""
    parts = str(text).split(",")
    if len(parts) > limits.MAX_GROUPS or not all(p.strip().isdigit() and len(p.strip()) <= 9 for p in parts):
        shown = text if len(str(text)) <= 40 else str(text)[:37] + "…"
        raise UserError(f"groups must be comma-separated counts ≥ 0 like 10,10 (at most {limits.MAX_GROUPS} "
                        f"groups), got {shown!r}")
    return tuple(int(p) for p in parts)


def even_counts(n_robots: int, n_groups: int = 2) -> tuple[int, ...]:
    """n_robots split as evenly as possible over n_groups, larger groups first (10, 10 for 20).

    §5 allows an empty group only when it is asked for by counts (20,0): an even split of N robots
    into K > N groups would leave groups empty without a word, so it is refused.
    """
    if n_groups > n_robots:
        raise UserError(f"cannot split {n_robots} robot{'s' if n_robots != 1 else ''} evenly into {n_groups} groups "
                        f"({n_groups - n_robots} would be empty): use at most {n_robots} groups, or give the robots "
                        f"per group as counts, e.g. 20,0 for a group left empty on purpose")
    base, extra = divmod(n_robots, n_groups)
    return tuple(base + (1 if k < extra else 0) for k in range(n_groups))


@dataclass(frozen=True)
class Task:
    """One episode's setting; `counts` are the robots per sub-group, in index order (§5)."""

    arena: str | Arena = "circle"
    n_robots: int = 20
    counts: tuple[int, ...] = (10, 10)
    r_dist: float = 1.0
    duration: float = 600.0
    robot: RobotParams = field(default_factory=RobotParams)

    def __post_init__(self):
        try:
            counts = tuple(operator.index(c) for c in self.counts)  # ints (numpy ints too), never 2.5
        except TypeError:
            raise UserError(f"groups must be a list of integer counts, got {self.counts!r}") from None
        object.__setattr__(self, "counts", counts)
        object.__setattr__(self, "arena", self.arena if isinstance(self.arena, Arena) else str(self.arena))
        get_arena(self.arena)  # unknown names fail here, with the valid ones listed
        limits.check_count("number of robots", self.n_robots, 1, limits.MAX_ROBOTS,
                           "the kernel's cost grows with N² per control period")
        if not self.counts:
            raise UserError("groups must list at least one count")
        if len(self.counts) > limits.MAX_GROUPS:
            raise UserError(f"at most {limits.MAX_GROUPS} groups, got {len(self.counts)}")
        if any(c < 0 for c in self.counts):
            raise UserError(f"group counts must be ≥ 0, got {list(self.counts)}")
        if sum(self.counts) != self.n_robots:
            raise UserError(f"group counts {list(self.counts)} sum to {sum(self.counts)}, not to the {self.n_robots} robots")
        limits.check_number("r_dist", self.r_dist, 0.0, limits.MAX_R_DIST,
                            why=f"1.0 is the training distance; {limits.MAX_R_DIST:g} is far outside any arena")
        limits.check_number("duration", self.duration, 0.0, limits.MAX_DURATION, low_open=True,
                            why="seconds; the limit is one simulated day")
        steps = self.duration / self.robot.control_dt
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps) or round(steps) < 1:
            raise UserError(f"duration {self.duration} s is not a multiple of the control period {self.robot.control_dt} s")
        object.__setattr__(self, "r_dist", float(self.r_dist))
        object.__setattr__(self, "duration", float(self.duration))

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
        return np.repeat(np.arange(self.n_groups), self.counts)
