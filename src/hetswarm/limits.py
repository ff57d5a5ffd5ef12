"""The largest request one command accepts, in one place (docs/reliability.md).

Each limit keeps a request within what a workstation can hold and finish; a request past one
is refused up front, before anything is written, with the memory or time it would need.
"""

from __future__ import annotations

import math

from hetswarm.errors import UserError

MAX_ROBOTS = 10_000  # N: the all-pairs kernel costs O(N²) per control period
MAX_GROUPS = 100  # K sub-groups
MAX_HIDDEN = 1_000  # units per reservoir layer (§5: 9)
MAX_DURATION = 86_400.0  # seconds of one episode: one simulated day, 864 000 control periods
MAX_R_DIST = 100.0  # spawn distance ratio: 1 200 m from the centre, far outside any arena
MAX_EPISODES = 1_000_000  # episodes in one batch (simulate --reps, λ × reps of a generation)
MAX_REPS = 100_000  # repetitions per candidate (evolve) or per condition (validate)
MAX_POPSIZE = 10_000  # CMA-ES λ
MAX_RUNS = 1_000  # independent evolution runs
MAX_GENERATIONS = 100_000  # CMA-ES generations per run
MAX_SEED = 2**63 - 1  # seeds are non-negative 64-bit integers
MAX_OUTPUT_MB = 200.0  # a trace, replay or video larger than this is refused unless raised


def check_count(name: str, value, low: int, high: int, why: str = "") -> int:
    """`value` as an int in [low, high], or a UserError naming `name`, the value and the range."""
    if isinstance(value, bool) or not isinstance(value, int) or not (low <= value <= high):
        more = f" ({why})" if why else ""
        raise UserError(f"{name} must be an integer from {low} to {high:,}{more}, got {value!r}")
    return value


def check_number(name: str, value, low: float, high: float, *, low_open: bool = False, why: str = "") -> float:
    """`value` as a finite float in [low, high] (or (low, high]), or a UserError naming it."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > low if low_open else value >= low) and value <= high
    if not ok:
        more = f" ({why})" if why else ""
        bound = f"> {low:g}" if low_open else f"≥ {low:g}"
        raise UserError(f"{name} must be a finite number {bound} and ≤ {high:,g}{more}, got {value!r}")
    return float(value)


def megabytes(n_bytes: float) -> str:
    """'3.2 MB', '41 GB', '2.1 TB': a size for an error message."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n_bytes >= size:
            return f"{n_bytes / size:.3g} {unit}"
    return f"{n_bytes / 1e3:.3g} kB"
