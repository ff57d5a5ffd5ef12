"""The batch API: a task, networks, genomes and episode seeds in; metrics and traces out."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numba
import numpy as np

from hetswarm import interrupt, limits
from hetswarm.errors import UserError
from hetswarm.io import load_npz, save_npz
from hetswarm.model import statistics
from hetswarm.model.controllers import Networks
from hetswarm.model.fitness import EpisodeMeans, fitness_function
from hetswarm.model.metrics import G_MAX
from hetswarm.model.reference import run_episode
from hetswarm.model.regulator import Regulator
from hetswarm.model.spawn import spawn
from hetswarm.model.task import Task
from hetswarm.seeds import REGULATOR, SPAWN, generator, seed_sequence
from hetswarm.sim import kernel as _kernel_module
from hetswarm.sim.kernel import (
    GRID_FROM,
    Means,
    Switching,
    Trace,
    World,
    grid_from,
    kernel_for,
    robot_vector,
    spawned_state,
)

# kernel: the numba kernel of §3's kinematics ("kinematic" names it too); reference: the same model in
# NumPy; mujoco: MuJoCo's rigid bodies moving the reference's robots (docs/physics.md)
ENGINES = ("kernel", "reference", "mujoco", "kinematic")
# robot-control-periods of one kernel call (≈ 0.3 s on 2 cores): Ctrl-C is answered between calls
CHUNK_WORK = 2_000_000


def chunk_steps(n_episodes: int, n_robots: int, n_steps: int) -> int:
    """Control periods per kernel call: about CHUNK_WORK robot-periods of the paper's 20 robots,
    weighted by what a robot costs against one of them (docs/performance.md, "Scaling"): over all
    pairs in lanes ≈ N / 50 (50 robots 1.4×, 100 2.2×, 200 3.9×, 400 ≈ 8×), on the grid flat at
    ≈ 9× (500 … 2 000 robots: 8–10×). A weight too high cuts an episode into needlessly short
    calls, each of whose blocks starts its collisions over all pairs."""
    per_step = n_episodes * n_robots * (max(1.0, n_robots / 50.0) if n_robots < GRID_FROM else 9.0)
    return int(min(n_steps, max(1, CHUNK_WORK // per_step)))


@dataclass
class BatchResult:
    """Per-episode metrics of §6: fitness (E,) and group_fitness (E, K) by the task's fitness
    function, order (E,), group_order (E, K), and the light fitness light (E,), group_light (E, K)
    whatever the task's fitness is; statistics {name: (swarm (E,), groups (E, K))} the values of the
    statistics the fitness reads (docs/tasks.md), none for the paper's."""

    fitness: np.ndarray
    group_fitness: np.ndarray
    order: np.ndarray
    group_order: np.ndarray
    light: np.ndarray
    group_light: np.ndarray
    trace: dict[str, np.ndarray] | None = field(default=None, repr=False)
    statistics: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, task: Task, means: EpisodeMeans) -> BatchResult:
        fit, group_fit = fitness_function(task.fitness).of(means)
        return cls(
            fit,
            group_fit,
            means.order,
            means.group_order,
            means.light / G_MAX,
            means.group_light / G_MAX,
            statistics=means.statistics,
        )


def initial_states(task: Task, seeds) -> tuple[np.ndarray, np.ndarray]:
    """Spawn positions (E, N, 2) and headings (E, N), each from its episode's own seed (§2, §9)."""
    limits.check_count("episodes in a batch", len(seeds), 1, limits.MAX_EPISODES)
    limits.check_memory(
        f"a batch of {len(seeds):,} episodes × {task.n_robots:,} robots",
        limits.batch_bytes(len(seeds), task.n_robots, task.n_groups),
    )
    pos = np.empty((len(seeds), task.n_robots, 2))
    head = np.empty((len(seeds), task.n_robots))
    whole_set = task.fidelity.whole_set_spawn

    def place(e: int) -> None:
        pos[e], head[e] = spawn(task.field, task.n_robots, task.r_dist, generator(seeds[e], SPAWN), whole_set)

    if whole_set and len(seeds) > 1 and numba.get_num_threads() > 1:
        # the released spawn's redraws (≈ 7 ms per swarm of 20) run in numba without the GIL: one
        # episode per thread, each from its own generator, so the result is the sequential one
        with ThreadPoolExecutor(max_workers=numba.get_num_threads()) as pool:
            list(pool.map(place, range(len(seeds))))
    else:
        for e in range(len(seeds)):
            place(e)
    return pos, head


def regulator_draws(task: Task, regulator: Regulator, seeds) -> np.ndarray:
    """The adaptive controller's U[0, 1) numbers (E, updates, N), from each episode's seed (§8.4)."""
    period = regulator.period_steps(task.robot.control_dt)
    updates = -(-task.n_steps // period)
    limits.check_memory(
        f"the adaptive controller's draws ({len(seeds)} episodes × {updates} updates × {task.n_robots} robots)",
        8.0 * len(seeds) * updates * task.n_robots,
    )
    return np.stack([generator(s, REGULATOR).random((updates, task.n_robots)) for s in seeds])


def _check(task, networks, genomes, n_episodes, regulator, engine, trace, trace_every) -> np.ndarray:
    """Every argument check of a batch, before the kernel runs; returns the weights (E, K, genes)."""
    if engine not in ENGINES:
        raise UserError(f"unknown engine {engine!r}; valid: {', '.join(ENGINES)}")
    if not isinstance(networks, Networks):
        raise UserError(f"networks must be hetswarm Networks (draw_networks, Reservoirs), got {limits.shown(networks)}")
    if networks.kind != task.controller:
        raise UserError(f"the task's controller is {task.controller!r} but the networks are {networks.kind!r}")
    if trace:
        if isinstance(trace_every, bool) or int(trace_every) != trace_every or trace_every < 1:
            raise UserError(f"trace_every must be a positive integer, got {trace_every!r}")
        limits.check_memory(
            f"the trace of {n_episodes:,} episodes × {task.n_robots:,} robots × {task.n_steps:,} control periods",
            limits.trace_bytes(n_episodes, task.n_robots, task.n_steps, int(trace_every), networks.n_groups),
        )
    if regulator is not None:
        if networks.n_groups != 2:
            raise UserError(
                f"the adaptive controller switches between 2 networks; these networks have {networks.n_groups}"
            )
    elif networks.n_groups != task.n_groups:
        raise UserError(f"the task has {task.n_groups} groups but the networks {networks.n_groups}")
    genomes = np.asarray(genomes, dtype=np.float64)
    if genomes.ndim == 1:
        genomes = np.broadcast_to(genomes, (n_episodes, genomes.size))
    if genomes.ndim != 2 or genomes.shape[0] != n_episodes:
        raise UserError(
            f"genomes must be (episodes, length) with one row per episode; got {genomes.shape} for {n_episodes}"
        )
    return np.stack([networks.weights(g) for g in genomes])  # wrong length or NaN → UserError


def run_batch(
    task: Task,
    networks: Networks,
    genomes,
    seeds,
    *,
    regulator: Regulator | None = None,
    trace: bool = False,
    trace_every: int = 1,
    engine: str = "kernel",
    neighbours: str = "auto",
    workers: int | None = None,
) -> BatchResult:
    """Run one episode per seed with the genome of the same row (a single genome serves all).

    With a `regulator`, every robot carries both networks and switches between them (§8.4);
    `task.counts` then only fixes N. With `trace=True` the result carries the trace of §6,
    one frame every `trace_every` control periods (plus the spawn). `neighbours`: how the kernel
    finds each robot's neighbours, `auto` (all pairs for small swarms, the grid for big ones),
    `grid` or `all-pairs`; the numbers are the same whichever (docs/performance.md). `workers`:
    the processes of the mujoco engine (default one per core; the numbers are the same whichever).
    """
    grid_from(neighbours)  # a bad choice fails before the spawns are drawn
    seeds = [seed_sequence(s) for s in seeds]
    if not seeds:
        raise UserError("a batch needs at least one episode seed")
    pos0, head0 = initial_states(task, seeds)
    draws = regulator_draws(task, regulator, seeds) if regulator is not None else None
    return simulate_states(
        task,
        networks,
        genomes,
        pos0,
        head0,
        regulator=regulator,
        draws=draws,
        trace=trace,
        trace_every=trace_every,
        engine=engine,
        neighbours=neighbours,
        workers=workers,
    )


def simulate_states(
    task: Task,
    networks: Networks,
    genomes: np.ndarray,
    pos0: np.ndarray,
    head0: np.ndarray,
    *,
    regulator: Regulator | None = None,
    draws: np.ndarray | None = None,
    trace: bool = False,
    trace_every: int = 1,
    engine: str = "kernel",
    neighbours: str = "auto",
    workers: int | None = None,
) -> BatchResult:
    """Like `run_batch`, from given spawns pos0 (E, N, 2), head0 (E, N) and regulator draws (E, updates, N)."""
    e, n, k, steps = len(pos0), task.n_robots, networks.n_groups, task.n_steps
    weights = _check(task, networks, genomes, e, regulator, engine, trace, trace_every)
    if pos0.shape != (e, n, 2) or head0.shape != (e, n):
        raise UserError(f"spawn arrays must be (E, {n}, 2) and (E, {n}); got {pos0.shape} and {head0.shape}")
    if draws is None:
        draws = np.zeros((e, 0, n))
    pos0 = np.ascontiguousarray(pos0, dtype=np.float64)
    head0 = np.ascontiguousarray(head0, dtype=np.float64)
    if engine in ("reference", "mujoco"):
        genomes = weights.reshape(e, -1)
        every = trace_every if trace else 0
        if engine == "reference":
            runs = [
                run_episode(task, networks, genomes[i], pos0[i], head0[i], draws[i], regulator, every) for i in range(e)
            ]
        else:
            from hetswarm.sim.physics import physics_episodes

            runs = physics_episodes(task, networks, genomes, pos0, head0, draws, regulator, every, workers)
        return _collect(task, regulator, runs, every)
    every = int(trace_every) if trace else 0
    frames = steps // every + 1 if trace else 0
    e_tr = e if trace else 0
    tr_lt = np.zeros((e_tr, steps if trace else 0, k + 1), dtype=np.float32)
    tr = Trace(
        every,
        np.zeros((e_tr, frames, n, 2), dtype=np.float32),
        np.zeros((e_tr, frames, n), dtype=np.float32),
        np.zeros((e_tr, frames, n), dtype=np.int8),
        np.zeros((e_tr, frames, n), dtype=np.float32),
        tr_lt,
        np.zeros_like(tr_lt),
    )
    out = Means(np.empty(e), np.empty(e), np.empty((e, k)), np.empty((e, k)))
    sw = Switching(
        np.asarray(regulator.thresholds if regulator else (), dtype=np.float64),
        np.asarray(regulator.p_green if regulator else (1.0,), dtype=np.float64),
        regulator.period_steps(task.robot.control_dt) if regulator else 0,
        np.ascontiguousarray(draws, dtype=np.float64),
    )
    stats = statistics.layout(task, k)  # what the fitness reads beside §6's means (docs/tasks.md)
    world = task_world(task, networks.hidden, neighbours, stats)
    # the episodes' state between chunks (run_kernel): positions, headings, networks, running sums
    st = spawned_state(pos0, head0, task.groups, k, stats.width)
    ctrl, kernel = networks.kernel_arrays(weights), kernel_for(networks.spec, stats.stats)
    chunk = chunk_steps(e, n, steps)
    for t0 in range(0, steps, chunk):
        kernel(ctrl, world, st, sw, tr, out, t0, min(t0 + chunk, steps))
        interrupt.check()  # a signal stops the batch here, within one chunk (docs/reliability.md)
    means = EpisodeMeans(out.light, out.order, out.group_light, out.group_order, stats.values(st.stats))
    result = BatchResult.of(task, means)
    if trace:
        result.trace = _trace_arrays(
            task, regulator, every, result, tr.pos, tr.head, tr.network, tr.light, tr.lt, tr.phi
        )
    return result


def task_world(task: Task, hidden: int, neighbours: str = "auto", stats: statistics.Layout | None = None) -> World:
    """The kernel's `World` of a task: its light grid and lookup rule, robot constants, T, hidden
    units, and the constants and layout of the statistics `stats` (none if None)."""
    if stats is None:
        stats = statistics.Layout((), task, 0)
    return World(
        np.ascontiguousarray(task.field.grid, dtype=np.float64),
        float(task.field.cell),
        task.fidelity.light_ceil,
        robot_vector(task.robot),
        task.n_steps,
        hidden,
        grid_from(neighbours),
        _kernel_module.LANED,
        stats.constants,
        stats.c_at,
        stats.acc_at,
    )


def _collect(task, regulator, runs: list[dict], trace_every: int) -> BatchResult:
    """The batch result of episodes run one by one (`run_episode`'s dicts)."""
    column = lambda key: np.array([r[key] for r in runs])  # noqa: E731
    out = BatchResult(
        *(column(key) for key in ("fitness", "group_fitness", "order", "group_order", "light", "group_light")),
        statistics={
            name: (
                np.array([r["statistics"][name][0] for r in runs]),
                np.array([r["statistics"][name][1] for r in runs]),
            )
            for name in runs[0]["statistics"]
        },
    )
    if trace_every:
        stack = lambda i, dtype: np.array([[f[i] for f in r["frames"]] for r in runs], dtype=dtype)  # noqa: E731
        tr_lt = np.array([np.column_stack([r["light_t"], r["group_light_t"]]) for r in runs], dtype=np.float32)
        tr_phi = np.array([np.column_stack([r["order_t"], r["group_order_t"]]) for r in runs], dtype=np.float32)
        out.trace = _trace_arrays(
            task,
            regulator,
            trace_every,
            out,
            stack(0, np.float32),
            stack(1, np.float32),
            stack(2, np.int8),
            stack(3, np.float32),
            tr_lt,
            tr_phi,
        )
    return out


def _trace_arrays(task, regulator, every, out, pos, head, net, light, lt, phi) -> dict[str, np.ndarray]:
    """The trace of §6 as plain arrays, ready for `save_trace` and the viewer."""
    dt = task.robot.control_dt
    arena = task.field
    return {
        "positions": pos,
        "headings": head,
        "network": net,
        "light": light,
        "time": (np.arange(pos.shape[1]) * every * dt).astype(np.float32),
        "groups": task.groups.astype(np.int8),
        "counts": np.asarray(task.counts, dtype=np.int64),
        "adaptive": np.asarray(regulator is not None),
        "swarm_light": lt[..., 0],
        "group_light": lt[..., 1:],
        "order": phi[..., 0],
        "group_order": phi[..., 1:],
        "metric_time": (np.arange(1, lt.shape[1] + 1) * dt).astype(np.float32),
        "fitness": out.fitness,
        "group_fitness": out.group_fitness,
        "fitness_name": np.asarray(task.fitness),
        "field": arena.grid.astype(np.float32),
        "cell": np.asarray(arena.cell),
        "source": arena.source,
        "arena": np.asarray(arena.name),
        "dt": np.asarray(dt),
        "sense_range": np.asarray(task.robot.sense_range),
        "radius": np.asarray(task.robot.radius),
        "r_dist": np.asarray(task.r_dist),
    }


TRACE_REQUIRED = ("positions", "headings", "network", "time", "groups", "swarm_light", "order", "field", "cell")


def save_trace(path, trace: dict[str, np.ndarray]) -> None:
    """Write a trace as a compressed .npz (no pickle), atomically."""
    save_npz(path, **trace)


def load_trace(path) -> dict[str, np.ndarray]:
    """Read a trace written by `save_trace`, checking the arrays a viewer needs."""
    return load_npz(path, required=TRACE_REQUIRED)
