"""What an episode is about: arena, swarm, spawn distance and duration (SPEC §6)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hetswarm.errors import UserError
from hetswarm.model.arenas import Arena, arena as get_arena
from hetswarm.model.robot import RobotParams


def parse_counts(text: str) -> tuple[int, ...]:
    """'10,10' → (10, 10)."""
    try:
        counts = tuple(int(part) for part in str(text).split(","))
    except ValueError:
        raise UserError(f"groups must be comma-separated integers like 10,10, got {text!r}") from None
    return counts


def even_counts(n_robots: int, n_groups: int = 2) -> tuple[int, ...]:
    """n_robots split as evenly as possible over n_groups, larger groups first (10, 10 for 20)."""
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
        object.__setattr__(self, "counts", tuple(int(c) for c in self.counts))
        object.__setattr__(self, "arena", self.arena if isinstance(self.arena, Arena) else str(self.arena))
        get_arena(self.arena)  # unknown names fail here, with the valid ones listed
        if int(self.n_robots) != self.n_robots or self.n_robots <= 0:
            raise UserError(f"number of robots must be a positive integer, got {self.n_robots!r}")
        if not self.counts:
            raise UserError("groups must list at least one count")
        if any(c < 0 for c in self.counts):
            raise UserError(f"group counts must be ≥ 0, got {list(self.counts)}")
        if sum(self.counts) != self.n_robots:
            raise UserError(f"group counts {list(self.counts)} sum to {sum(self.counts)}, not to the {self.n_robots} robots")
        if not (math.isfinite(self.r_dist) and self.r_dist >= 0):
            raise UserError(f"r_dist must be ≥ 0, got {self.r_dist!r}")
        steps = self.duration / self.robot.control_dt
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise UserError(f"duration must be > 0 seconds, got {self.duration!r}")
        if abs(steps - round(steps)) > 1e-6 * max(1.0, steps) or round(steps) < 1:
            raise UserError(f"duration {self.duration} s is not a multiple of the control period {self.robot.control_dt} s")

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
