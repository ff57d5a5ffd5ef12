"""The evolutionary loop (§7): ask → one batch of λ × reps episodes → median → tell, checkpointed."""

from __future__ import annotations

import contextlib
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hetswarm import interrupt
from hetswarm.config import ExperimentConfig
from hetswarm.errors import UserError
from hetswarm.evolve import optimisers
from hetswarm.evolve.dask_watch import DEFAULT_TIMEOUT, DaskLost, quiet_distributed
from hetswarm.evolve.directory import RunDirectory
from hetswarm.evolve.evaluate import DaskEvaluator, LocalEvaluator, episode_keys, make_evaluator
from hetswarm.evolve.progress import EvolutionProgress
from hetswarm.evolve.run_folder import BEST, HISTORY, Run, run_path


@dataclass
class RunSummary:
    """What one run did in this call; `eval_s` is the time spent evaluating episodes."""

    run: int
    generations: int
    new_generations: int
    best: tuple[int, int, float]
    wall_s: float
    eval_s: float

    def line(self, out_dir: Path) -> str:
        g, c, f = self.best
        where = run_path(out_dir, self.run) / BEST
        if self.new_generations == 0:
            return f"run {self.run}: already finished, best fitness {f:.4f} (generation {g}, candidate {c}) → {where}"
        rate = self.new_generations / max(self.wall_s, 1e-9)
        return (
            f"run {self.run}: best fitness {f:.4f} (generation {g}, candidate {c}) after {self.generations} "
            f"generations; {self.new_generations} in {self.wall_s:.1f} s ({rate:.2f} generations/s, "
            f"{100 * (1 - self.eval_s / max(self.wall_s, 1e-9)):.1f} % outside evaluation) → {where}"
        )


def evaluate_generation(
    evaluator, config: ExperimentConfig, networks, genomes: np.ndarray, run: int, generation: int, measures=()
):
    """(λ, reps) fitness: every candidate in `reps` independent episodes, all in one batch (§7).

    With `measures` (hetswarm.evolve.measures), also their (λ, reps, M) values: ((λ, reps), (λ, reps, M)).
    """
    lam, reps = config.optimiser.popsize, config.optimiser.reps
    keys = episode_keys(run, generation, lam, reps)
    rows = np.repeat(genomes, reps, axis=0)  # candidate-major, matching the keys
    label = f"run{run}-gen{generation}"
    if not measures:
        fit = evaluator.evaluate(config.to_task(), networks, rows, config.seed, keys, label)
        return np.asarray(fit, dtype=np.float64).reshape(lam, reps)
    out = evaluator.evaluate(config.to_task(), networks, rows, config.seed, keys, label, measures=tuple(measures))
    out = np.asarray(out, dtype=np.float64).reshape(lam, reps, 1 + len(measures))
    return out[:, :, 0], out[:, :, 1:]


def run_one(record: Run, evaluator, progress: EvolutionProgress) -> RunSummary:
    """Run (or resume) the run `record` (of a prepared RunDirectory) to the configured number of generations."""
    started = time.perf_counter()
    config, run = record.config, record.index
    total = config.optimiser.generations
    networks, history = record.resume()
    optimiser = optimisers.create(config, run)
    where = str(record.path / HISTORY)
    # resume: replay the record (each replayed ask must equal it) or restore the state the kind saved
    optimiser.resume(history, record.optimiser_files() if history.generations else {}, where)
    record.start()
    done_before = history.generations
    if done_before:  # heal files a crash left one generation behind
        record.checkpoint(networks, history, optimiser.state_files(history))
    progress.start(run, done_before, total)
    eval_s = 0.0
    for generation in range(done_before, total):
        interrupt.check()  # another thread got the signal: stop at this checkpoint
        genomes = optimiser.ask()
        t0 = time.perf_counter()
        if optimiser.measures:
            fitness_reps, measured = evaluate_generation(
                evaluator, config, networks, genomes, run, generation, optimiser.measures
            )
            descriptors = measured.mean(axis=1)  # a candidate's behaviour: its measures' mean over repetitions
        else:
            fitness_reps = evaluate_generation(evaluator, config, networks, genomes, run, generation)
            descriptors = None
        dt = time.perf_counter() - t0
        eval_s += dt
        fitness = np.median(fitness_reps, axis=1)  # §7: a candidate's fitness is the median of its repetitions
        optimiser.tell(fitness, descriptors)
        history = history.append(genomes, fitness_reps, fitness, descriptors)
        record.checkpoint(networks, history, optimiser.state_files(history))
        progress.generation(
            run, generation + 1, total, fitness.max(), fitness.mean(), fitness_reps.size / max(dt, 1e-9)
        )
    return RunSummary(run, total, total - done_before, history.best(), time.perf_counter() - started, eval_s)


def run_experiment(
    config: ExperimentConfig,
    out_dir: Path,
    *,
    dask: str | None = None,
    quiet: bool = False,
    dask_timeout: float = DEFAULT_TIMEOUT,
    evaluator=None,
) -> Path:
    """Run or resume every run of `config` in `out_dir`; return `out_dir` (§7).

    `dask`: None (numba threads here), 'local:N' (a LocalCluster of N processes) or a scheduler
    address. With Dask the runs go concurrently, each generation in chunks; results are the same.
    A cluster that fails (docs/reliability.md, "Dask faults") raises `DaskLost` naming `out_dir`,
    where the finished generations are; `dask_timeout` is the longest wait without a worker.
    """
    out_dir = Path(out_dir)
    optimisers.check(config)  # all refusals before the first write: the kind's own, then the directory's
    directory = RunDirectory.prepare(out_dir, config)
    for record in directory.runs:
        if record.path.exists():
            record.resume()  # a corrupted run is reported before anything runs
    own = evaluator is None
    # our own line says what a failing cluster means; distributed's tracebacks would bury it
    with quiet_distributed() if own and dask is not None else contextlib.nullcontext():
        evaluator = make_evaluator(dask, dask_timeout) if own else evaluator
        try:
            progress = evolve_all(directory, evaluator, quiet)
        except DaskLost as exc:
            raise exc.keeping(out_dir) from None
        finally:
            if own:
                evaluator.close()
    best = directory.write_best()
    if best is None:
        raise UserError(f"no run of {str(out_dir)!r} finished")
    progress.summary(
        f"best of {config.runs} run{'s' if config.runs > 1 else ''}: fitness {best.fitness:.4f} "
        f"(run {best.run}, generation {best.generation}, candidate {best.candidate}) → {out_dir / BEST}"
    )
    return out_dir


def evolve_all(directory: RunDirectory, evaluator, quiet: bool) -> EvolutionProgress:
    """Every run of the prepared `directory`, locked, on `evaluator`: one after the other locally,
    concurrently on Dask. Returns the progress reporter, for the closing line."""
    config, out_dir = directory.config, directory.path
    lock = threading.Lock()
    held = None
    try:
        directory.create()
        held = directory.lock()
        with EvolutionProgress(quiet) as progress:
            if isinstance(evaluator, DaskEvaluator):
                evaluator.notify = progress.warn  # its waiting lines, above the bars and also with --quiet
            opt = config.optimiser
            where = getattr(evaluator, "name", type(evaluator).__name__)
            progress.note(
                f"evolving {config.name!r} → {out_dir}: {config.runs} run(s) × {opt.generations} generations × "
                f"{opt.popsize} candidates × {opt.reps} episodes of {config.task.duration:g} s, "
                f"{optimisers.label(config)}, on {where}"
            )

            def one(run: int) -> RunSummary:
                summary = run_one(directory.runs[run], evaluator, progress)
                with lock:
                    progress.summary(summary.line(out_dir))
                    directory.write_best()
                return summary

            if isinstance(evaluator, LocalEvaluator) or config.runs == 1:
                for run in range(config.runs):
                    one(run)
            else:
                with ThreadPoolExecutor(max_workers=config.runs, thread_name_prefix="hetswarm-run") as pool:
                    for future in [pool.submit(one, run) for run in range(config.runs)]:
                        future.result()
    finally:
        if held is not None:
            held.close()
    return progress
