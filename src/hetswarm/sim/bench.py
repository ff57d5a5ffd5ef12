"""The throughput benchmarks behind `hetswarm bench` and `hetswarm bench --scaling` (numbers for the
README and docs/performance.md, never for tests)."""

from __future__ import annotations

import math
import statistics
import time

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.model.controllers import draw_reservoirs
from hetswarm.model.spawn import spawn_box_side
from hetswarm.model.task import Task
from hetswarm.seeds import generator, seed_sequence
from hetswarm.sim.batch import initial_states, run_batch, simulate_states

# (name, episodes, robots): one CMA-ES generation of the paper (30 × 3), and the same with 50 robots
WORKLOADS = (("generation 90 × 20 robots", 90, 20), ("90 × 50 robots", 90, 50))  # episodes of 600 s
BENCH_SEED = 2024


def _setup(n_episodes: int, n_robots: int, duration: float):
    task = Task(n_robots=n_robots, counts=(n_robots // 2, n_robots - n_robots // 2), duration=duration)
    res = draw_reservoirs(generator(BENCH_SEED, 0), 2)
    genomes = generator(BENCH_SEED, 1).uniform(-1.0, 1.0, (n_episodes, res.genome_length))
    seeds = [seed_sequence(BENCH_SEED, 2, e) for e in range(n_episodes)]
    return task, res, genomes, seeds


def run_benchmarks(repeats: int = 3, reference_steps: int = 300, threads: int | None = None) -> dict:
    """Median wall time and rate of each workload, kernel and reference (robot-control-periods/s)."""
    import numba

    if threads is not None:
        numba.set_num_threads(threads)
    task, res, genomes, seeds = _setup(2, 20, 1.0)
    start = time.perf_counter()
    run_batch(task, res, genomes, seeds)
    warmup = time.perf_counter() - start
    rows = []
    for name, episodes, robots in WORKLOADS:
        task, res, genomes, seeds = _setup(episodes, robots, 600.0)
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            run_batch(task, res, genomes, seeds)
            times.append(time.perf_counter() - start)
        kernel_s = statistics.median(times)
        kernel_rate = episodes * robots * task.n_steps / kernel_s
        short, res, genomes, seeds = _setup(1, robots, reference_steps * 0.1)
        ref_times = []
        for _ in range(max(1, min(repeats, 3))):
            start = time.perf_counter()
            run_batch(short, res, genomes, seeds, engine="reference")
            ref_times.append(time.perf_counter() - start)
        reference_rate = robots * short.n_steps / statistics.median(ref_times)
        rows.append(
            {
                "name": name,
                "episodes": episodes,
                "robots": robots,
                "steps": task.n_steps,
                "kernel_seconds": kernel_s,
                "kernel_times": times,
                "kernel_rate": kernel_rate,
                "reference_rate": reference_rate,
                "speedup": kernel_rate / reference_rate,
            }
        )
    task, res, genomes, seeds = _setup(1, 20, 600.0)
    traced = run_batch(task, res, genomes, seeds, trace=True).trace
    trace_mb = sum(np.asarray(a).nbytes for a in traced.values()) / 1e6
    return {
        "threads": numba.get_num_threads(),
        "warmup_seconds": warmup,
        "workloads": rows,
        "trace_megabytes": trace_mb,
        "roofline": _roofline(task, res, rows[0], traced["positions"]),
    }


def _roofline(task: Task, res, row: dict, positions: np.ndarray) -> dict:
    """docs/performance.md, "Roofline": the paper workload's flops and bytes per robot-control-period
    (the neighbours in range from a traced paper episode), its GFLOP/s, and the measured peaks."""
    from hetswarm.sim import roofline

    in_range = roofline.neighbours_in_range(positions, task.robot.sense_range)
    flops = roofline.flops_per_rcp(row["robots"], res.hidden, task.robot.substeps, in_range)
    achieved = flops["total"] * row["kernel_rate"] / 1e9
    peak = roofline.peak_gflops()
    return {
        "neighbours_in_range": in_range,
        "flops_per_rcp": flops,
        "bytes_per_rcp": roofline.bytes_per_rcp(row["robots"], res.hidden, task.robot.substeps, in_range),
        "achieved_gflops": achieved,
        "peak_gflops": peak,
        "fraction_of_mul_add_peak": achieved / peak["mul_add"],
        "fraction_of_fma_peak": achieved / peak["fma"],
    }


# ---- scaling: cost per robot-control-period against N and the number of threads (docs/performance.md) ----

SCALING_SIZES = (10, 20, 50, 100, 200, 500, 1000, 2000)
REFERENCE_ROBOTS = 20  # the paper's swarm: every size's cost is given relative to it
TARGETS = {1000: 2.0, 2000: 2.5}  # docs/performance.md: cost per robot-control-period at most this × N = 20's
PAPER_STEPS = 6_000  # §6: a 600 s episode
MIN_AUTO_STEPS = 100  # an automatic duration is never shorter than 10 s (call overheads, the spawn phase)
MAX_MIN_SECONDS = 600.0  # a point's timed batch: 10 min at most
SCALING_MEMORY_MB = 1_000.0  # one point's batch arrays: more episodes than this holds are not run
MARGIN = 1.2  # planned work over min_seconds, so that the estimate's error rarely falls short


def default_threads() -> tuple[int, ...]:
    """1, 2, 4, … up to the cores numba sees, and that count: (1, 2) on a 2-core machine."""
    import numba

    most = numba.config.NUMBA_NUM_THREADS
    counts = {most}
    t = 1
    while t < most:
        counts.add(t)
        t *= 2
    return tuple(sorted(counts))


def check_threads(threads, name: str = "threads") -> tuple[int, ...]:
    """Thread counts as distinct ints from 1 to the cores numba sees."""
    import numba

    threads = tuple(threads)
    if not threads:
        raise UserError(f"{name} must list at least one thread count")
    most = min(limits.MAX_THREADS, numba.config.NUMBA_NUM_THREADS)
    threads = tuple(
        limits.check_count(name, t, 1, most, "numba threads: at most the cores numba sees") for t in threads
    )
    if len(set(threads)) != len(threads):
        raise UserError(f"{name} lists a thread count more than once: {', '.join(map(str, threads))}")
    return threads


def _timed(task: Task, res, genomes, pos0, head0) -> float:
    """Seconds of the kernel (simulate_states: everything run_batch does after the spawn)."""
    start = time.perf_counter()
    simulate_states(task, res, genomes, pos0, head0)
    return time.perf_counter() - start


def _spawned(n_episodes: int, n_robots: int, steps: int, dt: float):
    """The benchmark's batch (`_setup`) with its spawns, and the seconds the spawn took."""
    task, res, genomes, seeds = _setup(n_episodes, n_robots, round(steps * dt, 9))
    start = time.perf_counter()
    pos0, head0 = initial_states(task, seeds)
    return (task, res, genomes, pos0, head0), time.perf_counter() - start


def _with_steps(batch, steps: int, dt: float, episodes: int | None = None):
    """The same batch, `steps` control periods long (and its first `episodes` only)."""
    task, res, genomes, pos0, head0 = batch
    e = len(pos0) if episodes is None else episodes
    return task.replace(duration=round(steps * dt, 9)), res, genomes[:e], pos0[:e], head0[:e]


def _seconds_per_step(batch, threads: int, probe_seconds: float, dt: float) -> float:
    """Seconds per control period of a batch of one episode per thread, from probes that grow to
    probe_seconds (the kernel warm)."""
    steps = 1
    while True:
        elapsed = _timed(*_with_steps(batch, steps, dt, threads))
        if elapsed >= probe_seconds or steps >= PAPER_STEPS:
            return elapsed / steps
        grow = probe_seconds / max(elapsed, 1e-9)
        steps = min(PAPER_STEPS, max(steps + 1, int(steps * min(10.0, grow))))


def _planned_episodes(threads: int, n_robots: int, step_s: float, steps: int, min_seconds: float) -> int:
    """Episodes (a multiple of `threads`) whose batch should run ≥ min_seconds, within the memory cap."""
    rounds = max(1, math.ceil(MARGIN * min_seconds / (step_s * steps)))
    most = limits.MAX_EPISODES
    while most > threads and limits.batch_bytes(most, n_robots) > SCALING_MEMORY_MB * 1e6:
        most //= 2
    return max(threads, min(rounds * threads, most // threads * threads))


def run_scaling(
    sizes=SCALING_SIZES,
    threads=None,
    min_seconds: float = 1.0,
    duration: float | None = None,
    repeats: int = 3,
    progress=None,
) -> dict:
    """Cost per robot-control-period (rcp) against the swarm size N and the number of numba threads.

    Every N runs the paper's task (circle arena, counts in two halves, r_dist 1) at the paper's
    density: the spawn box grows with √N (§2). All points share one episode duration: `duration`,
    or else the longest of at most 600 s (and at least 10 s) for which one episode per thread at the
    slowest N runs within min_seconds. Each point's episodes (a multiple of its thread count) are
    chosen from a probe so that the timed kernel call runs ≥ min_seconds; the median of `repeats`
    calls is reported, the first (compile) call excluded. `progress(text)` hears of each point.
    """
    import numba

    sizes = limits.swarm_sizes("sizes", sizes)
    threads = check_threads(default_threads() if threads is None else threads)
    min_seconds = limits.check_number(
        "min_seconds", min_seconds, 0.0, MAX_MIN_SECONDS, low_open=True, why="seconds each point runs at least"
    )
    repeats = limits.check_count("repeats", repeats, 1, 1_000)
    dt = Task().robot.control_dt
    if duration is not None:
        steps = Task(duration=duration).n_steps  # a duration that is no multiple of 0.1 s fails here
    say = progress or (lambda text: None)
    before = numba.get_num_threads()
    try:
        start = time.perf_counter()
        step_s = {}
        for i, n in enumerate(sizes):
            probe, _ = _spawned(max(threads), n, 1, dt)
            if i == 0:
                numba.set_num_threads(max(threads))
                warmup = _timed(*probe)  # the first call compiles (or loads the cache): never timed
            for t in threads:
                numba.set_num_threads(t)
                _timed(*probe)  # warm at this N and thread count
                step_s[n, t] = _seconds_per_step(probe, t, min(0.2, 0.1 * min_seconds), dt)
        if duration is None:
            fit = min(min_seconds / s for s in step_s.values())
            steps = int(min(PAPER_STEPS, max(MIN_AUTO_STEPS, fit // 100 * 100)))
        rows = []
        for n in sizes:
            for t in threads:
                numba.set_num_threads(t)
                rows.append(_point(n, t, steps, dt, step_s[n, t], min_seconds, repeats))
                say(
                    f"N = {n:,}, {t} thread{'s' if t > 1 else ''}: {rows[-1]['episodes']:,} episodes, "
                    f"{rows[-1]['ns_per_rcp']:.1f} ns per robot-control-period"
                )
    finally:
        numba.set_num_threads(before)
    _relative(rows)
    return {
        "sizes": list(sizes),
        "threads": list(threads),
        "min_seconds": min_seconds,
        "repeats": repeats,
        "duration": round(steps * dt, 9),
        "duration_rule": "given" if duration is not None else "automatic",
        "steps": steps,
        "arena": Task().arena_name,
        "model": Task().model,
        "reference_robots": REFERENCE_ROBOTS,
        "targets": {str(n): x for n, x in TARGETS.items()},
        "numba_threads_available": numba.config.NUMBA_NUM_THREADS,
        "warmup_seconds": warmup,
        "seconds": time.perf_counter() - start,
        "points": rows,
    }


def _point(n: int, threads: int, steps: int, dt: float, step_s: float, min_seconds: float, repeats: int) -> dict:
    """One (N, threads) point: the median kernel time of `repeats` calls of a batch that runs ≥ min_seconds."""
    episodes = _planned_episodes(threads, n, step_s, steps, min_seconds)
    for _ in range(3):  # a probe that misjudged (the swarm's spread changes its cost): plan again, once or twice
        batch, spawn_s = _spawned(episodes, n, steps, dt)
        times = [_timed(*batch)]
        planned = _planned_episodes(threads, n, times[0] / (episodes / threads * steps), steps, min_seconds)
        if times[0] >= min_seconds or planned <= episodes:
            break
        episodes = planned
    times += [_timed(*batch) for _ in range(repeats - 1)]
    kernel_s = statistics.median(times)
    rcp = episodes * n * steps
    side = spawn_box_side(n)
    return {
        "robots": n,
        "threads": threads,
        "episodes": episodes,
        "duration": round(steps * dt, 9),
        "steps": steps,
        "robot_control_periods": rcp,
        "kernel_seconds": kernel_s,
        "kernel_times": times,
        "spawn_seconds": spawn_s,
        "rcp_per_second": rcp / kernel_s,
        "ns_per_rcp": kernel_s / rcp * 1e9,
        "run_batch_rcp_per_second": rcp / (kernel_s + spawn_s),
        "spawn_share": spawn_s / (kernel_s + spawn_s),
        "spawn_box_side": side,
        "spawn_density": n / side**2,
        "relative_to_20": None,
        "target": TARGETS.get(n),
        "meets_target": None,
    }


def _relative(rows: list[dict]) -> None:
    """Each point's cost over N = 20's at the same thread count, and whether it meets its target."""
    reference = {r["threads"]: r["ns_per_rcp"] for r in rows if r["robots"] == REFERENCE_ROBOTS}
    for r in rows:
        if r["threads"] in reference:
            r["relative_to_20"] = r["ns_per_rcp"] / reference[r["threads"]]
            if r["target"] is not None:
                r["meets_target"] = r["relative_to_20"] <= r["target"]


SCALING_COLUMNS = (
    "robots",
    "threads",
    "episodes",
    "duration",
    "steps",
    "robot_control_periods",
    "kernel_seconds",
    "spawn_seconds",
    "rcp_per_second",
    "ns_per_rcp",
    "run_batch_rcp_per_second",
    "spawn_share",
    "spawn_box_side",
    "spawn_density",
    "relative_to_20",
    "target",
    "meets_target",
)


def scaling_rows(report: dict) -> list[list]:
    """The points of a `run_scaling` report as table rows of SCALING_COLUMNS ('' where there is none)."""
    return [["" if r[c] is None else r[c] for c in SCALING_COLUMNS] for r in report["points"]]
