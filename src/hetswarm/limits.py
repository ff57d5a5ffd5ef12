"""The largest request one command accepts, in one place (docs/reliability.md).

Each limit keeps a request within what a workstation can hold and finish; a request past one
is refused up front, before anything is written, with the memory or time it would need.
"""

from __future__ import annotations

import math
import numbers
import operator

import numpy as np

from hetswarm.errors import UserError

MAX_ROBOTS = 10_000  # N: the spawn grows faster than N, and a heap sends collisions over all pairs
# The refusal's reason. The kernel is not it: from 400 robots its neighbour grid costs ∝ N per control
# period at a fixed density (docs/performance.md, "How the cost grows"); the spawn grows faster than N,
# and a heap of robots (more than 16 collision partners each) sends collisions over all pairs.
ROBOTS_WHY = "placing the robots grows faster than N, and a heap of robots sends collisions over all pairs"
MAX_GROUPS = 100  # K sub-groups
MAX_HIDDEN = 1_000  # units per reservoir layer (§5: 9)
MAX_DURATION = 86_400.0  # seconds of one episode: one simulated day, 864 000 control periods
MAX_R_DIST = 100.0  # spawn distance ratio: 1 200 m from the centre, far outside any arena
MAX_FIELD_SIDE = 100_000.0  # metres spanned by a user's field file (FIELD.npy:SIDE)
MAX_EPISODES = 1_000_000  # episodes in one batch (simulate --reps, λ × reps of a generation)
MAX_REPS = 100_000  # repetitions per candidate (evolve) or per condition (validate)
MAX_POPSIZE = 10_000  # CMA-ES λ
MAX_RUNS = 1_000  # independent evolution runs
MAX_GENERATIONS = 100_000  # CMA-ES generations per run
MAX_SEED = 2**63 - 1  # seeds are non-negative 64-bit integers
MAX_THREADS = 1_024  # numba threads (bench --threads); also at most the cores numba sees
MAX_OUTPUT_MB = 200.0  # a trace, replay or video larger than this is refused unless raised
MAX_MEMORY_MB = 16_000.0  # arrays one request may allocate at once (a batch, a run's history)
MAX_DASK_TIMEOUT = 86_400.0  # seconds `--dask-timeout` may wait for a Dask worker: a day in a batch queue


def check_count(name: str, value, low: int, high: int, why: str = "") -> int:
    """`value` as an int in [low, high], or a UserError naming `name`, the value and the range."""
    ok = not isinstance(value, bool)
    if ok:
        try:
            value = operator.index(value)  # ints and numpy integers, never floats or strings
        except TypeError:
            ok = False
    if not ok or not (low <= value <= high):
        more = f" ({why})" if why else ""
        kind = {0: "a non-negative integer", 1: "a positive integer"}.get(low, f"an integer ≥ {low:,}")
        raise UserError(f"{name} must be {kind} ≤ {high:,}{more}, got {shown(value)}")
    return int(value)


MAX_SIZES = 100  # swarm sizes in one list (`validate --sizes`, `bench --scaling --sizes`)


def int_list(option: str, text) -> list[int]:
    """'10,20,50' as [10, 20, 50]; an entry that is not a plain non-negative integer is one line naming it."""
    words = [w.strip() for w in str(text).split(",")]
    bad = [w for w in words if not (w.isascii() and w.isdigit())]
    if bad:
        what = repr(bad[0]) if bad[0] else "an empty entry"
        raise UserError(
            f"{option} must be comma-separated positive integers (e.g. 10,20,50), got {what} in {shown(text)}"
        )
    return [int(w) for w in words]


def swarm_sizes(option: str, sizes) -> tuple[int, ...]:
    """Swarm sizes as distinct ints from 1 to MAX_ROBOTS, in the order given, or a UserError naming `option`."""
    if isinstance(sizes, str) or not hasattr(sizes, "__iter__"):
        raise UserError(f"{option} must be a list of swarm sizes, got {shown(sizes)}")
    sizes = [check_count(option, n, 1, MAX_ROBOTS, "robots per swarm") for n in sizes]
    if not 1 <= len(sizes) <= MAX_SIZES:
        raise UserError(f"{option} must name 1 to {MAX_SIZES} swarm sizes (e.g. 10,20,50), got {len(sizes)}")
    twice = sorted({n for n in sizes if sizes.count(n) > 1})
    if twice:
        raise UserError(f"{option} names {', '.join(map(str, twice))} more than once; give each swarm size once")
    return tuple(sizes)


def check_number(name: str, value, low: float, high: float, *, low_open: bool = False, why: str = "") -> float:
    """`value` as a finite float in [low, high] (or (low, high]), or a UserError naming it."""
    ok = isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))  # numpy scalars too
    if ok:
        try:
            ok = math.isfinite(float(value))
        except OverflowError:  # an int too large for a float
            ok = False
    ok = ok and (value > low if low_open else value >= low) and value <= high
    if not ok:
        more = f" ({why})" if why else ""
        bound = f"> {low:g}" if low_open else f"≥ {low:g}"
        raise UserError(f"{name} must be a finite number {bound} and ≤ {high:,g}{more}, got {shown(value)}")
    return float(value)


def shown(value, width: int = 40) -> str:
    """A value for a message, shortened: a 400-digit integer is shown by its size."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**width:
        return f"an integer of {len(str(abs(value)))} digits"
    text = value if isinstance(value, str) and width > 40 else repr(value)
    return text if len(text) <= width else text[: width - 1] + "…"


def megabytes(n_bytes: float) -> str:
    """'3.2 MB', '41 GB', '2.1 TB': a size for an error message."""
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n_bytes >= size:
            return f"{n_bytes / size:.3g} {unit}"
    return f"{n_bytes / 1e3:.3g} kB"


def check_memory(what: str, n_bytes: float, limit_mb: float = MAX_MEMORY_MB) -> None:
    """Refuse a request whose arrays would need more than `limit_mb` megabytes, saying how much."""
    if n_bytes > limit_mb * 1e6:
        raise UserError(
            f"{what} needs ≈ {megabytes(n_bytes)} of memory, more than the "
            f"{megabytes(limit_mb * 1e6)} one request may use; ask for less"
        )


def check_output(what: str, n_bytes: float, limit_mb: float, option: str = "--max-mb") -> None:
    """Refuse an output file estimated larger than `limit_mb` megabytes, naming the option that raises it."""
    if n_bytes > limit_mb * 1e6:
        raise UserError(
            f"{what} would be ≈ {megabytes(n_bytes)}, more than the {limit_mb:g} MB limit; "
            f"ask for less, or raise the limit with {option}"
        )


def check_max_mb(value, option: str = "--max-mb") -> float:
    """The output-size limit a user gave: a positive number of megabytes."""
    return check_number(option, value, 0.0, 1e9, low_open=True, why="megabytes")


def batch_bytes(n_episodes: int, n_robots: int, n_groups: int = 2, hidden: int = 9) -> float:
    """Bytes of the arrays one batch holds per its episodes: spawns (E, N, 3), W_out, metrics, and
    the kernel state's last sensing (E, N, 9 + 4)."""
    e, n = float(n_episodes), float(n_robots)
    return e * n * 24.0 + e * n_groups * (2 * hidden * 8.0 + 16.0) + e * 16.0 + e * n * (36.0 + 104.0)  # + spawn work


def trace_bytes(n_episodes: int, n_robots: int, n_steps: int, every: int, n_groups: int) -> float:
    """Bytes of a batch's trace (§6): per frame positions, heading, light (float32), network (int8);
    per control period l_t and Φ_t for the swarm and each group (float32)."""
    frames = n_steps // max(1, every) + 1
    return float(n_episodes) * (frames * n_robots * 17.0 + n_steps * (n_groups + 1) * 8.0)


def float_array(what: str, value, max_size: int = 10_000_000) -> np.ndarray:
    """A file's array (or nested list) as float64, or a UserError: numbers only (no strings, bools,
    complex, None, objects), at most `max_size` of them, each finite-or-NaN representable."""
    dtype = getattr(value, "dtype", None)
    if dtype is not None:
        if dtype.kind not in "iuf":
            raise UserError(f"{what} must hold numbers, got an array of dtype {dtype}")
        if value.size > max_size:
            raise UserError(f"{what} has {value.size:,} numbers; at most {max_size:,} are accepted")
    else:

        def numbers(v, depth: int = 0) -> bool:
            if isinstance(v, list) and depth < 8:
                return all(numbers(x, depth + 1) for x in v)  # rectangular or not: np.array tells
            if isinstance(v, float):
                return True  # NaN and inf too: finiteness is the caller's rule
            return isinstance(v, int) and not isinstance(v, bool) and abs(v) <= 1e308

        if not isinstance(value, list) or len(value) > max_size or not numbers(value):
            raise UserError(f"{what} must be a list of numbers (at most {max_size:,})")
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):  # ragged nested lists
        raise UserError(f"{what} must be a rectangular array of numbers") from None


MAX_REPLICATES = 100  # evolution seeds of one `replicate` (each a whole `reproduce`: 100 quick runs ≈ 4 h on 2 cores)
