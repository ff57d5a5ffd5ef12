"""The run directory (§7): resolved config, per-run reservoirs, history, progress, status and bests.

DIR/config.toml, DIR/best.json, DIR/runs/run_RRR/{reservoirs.npz, history.npz, progress.csv,
best.json, status.json}. history.npz is the one source of truth: the other files of a run are
derived from it and rewritten after every generation, so after each generation (and after a
crash anywhere) the directory is a valid checkpoint. Every write is atomic (hetswarm.io).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hetswarm.config import ExperimentConfig, differences, load_config
from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.io import load_npz, read_json, save_npz, write_json, write_text
from hetswarm.model.controllers import Reservoirs, draw_reservoirs
from hetswarm.seeds import generator

from hetswarm.evolve.cmaes import RESERVOIR_KEY

CONFIG, BEST, RUNS, LOCK = "config.toml", "best.json", "runs", ".lock"
HISTORY, RESERVOIRS, PROGRESS, STATUS = "history.npz", "reservoirs.npz", "progress.csv", "status.json"
HISTORY_ARRAYS = ("genomes", "fitness_reps", "fitness")
RESTART_HINT = "move the run's folder away to start that run over"


def run_path(out_dir: Path, run: int) -> Path:
    return Path(out_dir) / RUNS / f"run_{run:03d}"


@dataclass(frozen=True)
class History:
    """Everything a run has evaluated: genomes (G, λ, L), fitness_reps (G, λ, reps), fitness (G, λ) = median."""

    genomes: np.ndarray
    fitness_reps: np.ndarray
    fitness: np.ndarray

    @classmethod
    def empty(cls, config: ExperimentConfig) -> "History":
        lam, reps, length = config.optimiser.popsize, config.optimiser.reps, config.genome_length
        return cls(np.empty((0, lam, length)), np.empty((0, lam, reps)), np.empty((0, lam)))

    @property
    def generations(self) -> int:
        return self.genomes.shape[0]

    def append(self, genomes: np.ndarray, fitness_reps: np.ndarray, fitness: np.ndarray) -> "History":
        return History(
            np.concatenate([self.genomes, genomes[None]]),
            np.concatenate([self.fitness_reps, fitness_reps[None]]),
            np.concatenate([self.fitness, fitness[None]]),
        )

    def best(self) -> tuple[int, int, float]:
        """(generation, candidate, fitness) of the highest median fitness; the first one on ties (§7)."""
        flat = int(np.argmax(self.fitness))
        g, c = divmod(flat, self.fitness.shape[1])
        return g, c, float(self.fitness[g, c])


def check_history(data: dict, config: ExperimentConfig, where: str) -> History:
    """A History from loaded arrays, or UserError saying what is wrong with them."""
    lam, reps, length = config.optimiser.popsize, config.optimiser.reps, config.genome_length
    genomes, reps_f, fit = (np.asarray(data[k]) for k in HISTORY_ARRAYS)
    g = genomes.shape[0] if genomes.ndim == 3 else -1
    problems = []
    if genomes.shape != (g, lam, length) or reps_f.shape != (g, lam, reps) or fit.shape != (g, lam):
        problems.append(
            f"shapes {genomes.shape}, {reps_f.shape}, {fit.shape} do not fit λ={lam}, reps={reps}, genome length {length}"
        )
    elif any(a.dtype != np.float64 for a in (genomes, reps_f, fit)):
        problems.append("arrays are not float64")
    elif g > config.optimiser.generations:
        problems.append(f"it has {g} generations, more than the {config.optimiser.generations} configured")
    elif not (np.all(np.isfinite(genomes)) and np.all(np.isfinite(reps_f))):
        problems.append("it holds NaN or infinite values")
    elif not np.array_equal(np.median(reps_f, axis=2), fit):
        problems.append("its fitness is not the median of its repetitions")
    if problems:
        raise UserError(f"{where} is corrupted: {problems[0]}; {RESTART_HINT}")
    return History(genomes, reps_f, fit)


def load_history(path: Path, config: ExperimentConfig) -> History:
    try:
        data = load_npz(path, required=HISTORY_ARRAYS)
    except UserError as exc:
        raise UserError(f"{exc}; the run cannot be resumed from it: {RESTART_HINT}") from None
    return check_history(data, config, str(path))


def save_history(path: Path, history: History) -> None:
    # uncompressed: rewritten every generation, and at paper scale under 1 MB (speed, §7 note)
    save_npz(path, compressed=False, genomes=history.genomes, fitness_reps=history.fitness_reps, fitness=history.fitness)


def genotype_sd(genomes: np.ndarray, n_groups: int) -> np.ndarray:
    """(G, K + 1): mean over coordinates of the population's sd, per group's block and overall (§7)."""
    sd = genomes.std(axis=1)  # (G, L): sd over the λ candidates
    blocks = sd.reshape(sd.shape[0], n_groups, -1).mean(axis=2)
    return np.column_stack([blocks, sd.mean(axis=1)])


def progress_table(history: History, n_groups: int) -> str:
    """progress.csv: one row per generation."""
    head = ["generation", "best", "mean", "sd", "best_so_far", *[f"genotype_sd_g{k}" for k in range(n_groups)], "genotype_sd"]
    fit = history.fitness
    gsd = genotype_sd(history.genomes, n_groups)
    best_so_far = np.maximum.accumulate(fit.max(axis=1)) if len(fit) else fit.max(axis=1)
    rows = [",".join(head)]
    for g in range(history.generations):
        values = [fit[g].max(), fit[g].mean(), fit[g].std(), best_so_far[g], *gsd[g]]
        rows.append(",".join([str(g)] + [f"{v:.10g}" for v in values]))
    return "\n".join(rows) + "\n"


def read_status(path: Path) -> dict | None:
    if not path.exists():
        return None
    status = read_json(path)
    if not isinstance(status, dict) or not isinstance(status.get("generations_done"), int):
        raise UserError(f"{str(path)!r} is corrupted: no 'generations_done' count; {RESTART_HINT}")
    return status


def controller_of(config: ExperimentConfig, reservoirs: Reservoirs, history: History, run: int) -> SavedController:
    g, c, f = history.best()
    return SavedController(history.genomes[g, c].copy(), reservoirs, f, run, g, c, config.task_dict())


def checkpoint(run_dir: Path, config: ExperimentConfig, reservoirs: Reservoirs, history: History, run: int) -> None:
    """Write the history first (the truth), then what derives from it."""
    save_history(run_dir / HISTORY, history)
    write_text(run_dir / PROGRESS, progress_table(history, config.controller.n_groups))
    if history.generations:
        controller_of(config, reservoirs, history, run).save(run_dir / BEST)
    done, total = history.generations, config.optimiser.generations
    write_json(run_dir / STATUS, {"generations_done": done, "generations": total, "finished": done == total})


def run_reservoirs(config: ExperimentConfig, run: int) -> Reservoirs:
    """The run's reservoirs, drawn from the run's seed (§5, §9)."""
    return draw_reservoirs(generator(config.seed, run, RESERVOIR_KEY), config.controller.n_groups, config.controller.hidden)


def open_run(out_dir: Path, config: ExperimentConfig, run: int) -> tuple[Reservoirs, History]:
    """The run's reservoirs and recorded history (empty for a new run), checked against the config."""
    run_dir = run_path(out_dir, run)
    reservoirs = run_reservoirs(config, run)
    history = History.empty(config)
    if not run_dir.exists():
        return reservoirs, history
    res_file, hist_file = run_dir / RESERVOIRS, run_dir / HISTORY
    if res_file.exists():
        try:
            saved = Reservoirs.load(res_file)
        except UserError as exc:
            raise UserError(f"{exc}; {RESTART_HINT}") from None
        if saved.w1.tobytes() != reservoirs.w1.tobytes() or saved.w2.tobytes() != reservoirs.w2.tobytes():
            raise UserError(f"{str(res_file)!r} is not the reservoirs of run {run} of this config; {RESTART_HINT}")
    status = read_status(run_dir / STATUS)
    if hist_file.exists():
        history = load_history(hist_file, config)
    done = status["generations_done"] if status else 0
    if done > history.generations:
        raise UserError(
            f"{str(hist_file)!r} holds {history.generations} generations but status.json records {done}: "
            f"the history is truncated; {RESTART_HINT}"
        )
    return reservoirs, history


def start_run(out_dir: Path, config: ExperimentConfig, run: int, reservoirs: Reservoirs) -> Path:
    run_dir = run_path(out_dir, run)
    run_dir.mkdir(parents=True, exist_ok=True)
    for stale in run_dir.glob(".*.tmp"):  # half-written temp files of a killed process (never the real files)
        stale.unlink(missing_ok=True)
    if not (run_dir / RESERVOIRS).exists():
        reservoirs.save(run_dir / RESERVOIRS)
    return run_dir


def check_out_dir(out_dir: Path, config: ExperimentConfig) -> bool:
    """Refuse a path that is a file, a foreign folder or a run of another config; True if it is a resume.

    Writes nothing: every check on the output comes before the first write.
    """
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserError(f"output path {str(out_dir)!r} is a file, not a directory")
    if not out_dir.exists():
        return False
    cfg = out_dir / CONFIG
    if not cfg.is_file():
        if any(out_dir.iterdir()):
            raise UserError(f"output directory {str(out_dir)!r} is not empty and holds no {CONFIG}: not a hetswarm run directory")
        return False
    old = saved_config(out_dir)
    diff = differences(old, config)
    if diff:
        raise UserError(
            f"{str(out_dir)!r} was made with another config ({'; '.join(diff)}); "
            f"choose another --out or the same settings"
        )
    return True


def saved_config(out_dir: Path) -> ExperimentConfig:
    """The resolved config a run directory was made with."""
    path = Path(out_dir) / CONFIG
    if not path.is_file():
        raise UserError(f"{str(out_dir)!r} is not a run directory: it has no {CONFIG}")
    try:
        tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise UserError(f"{str(path)!r} is corrupted: {exc}") from None
    return load_config(path)


def create_out_dir(out_dir: Path, config: ExperimentConfig) -> None:
    out_dir = Path(out_dir)
    (out_dir / RUNS).mkdir(parents=True, exist_ok=True)
    if not (out_dir / CONFIG).exists():
        write_text(out_dir / CONFIG, config.to_toml())


def lock(out_dir: Path):
    """An exclusive lock on DIR/.lock for this process (released by the OS even on SIGKILL)."""
    import fcntl

    handle = open(Path(out_dir) / LOCK, "a")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise UserError(f"another `hetswarm evolve` is writing {str(out_dir)!r}; wait for it or use another --out") from None
    return handle


def finished_runs(out_dir: Path, config: ExperimentConfig) -> list[int]:
    done = []
    for run in range(config.runs):
        status = read_status(run_path(out_dir, run) / STATUS)
        if status and status.get("finished"):
            done.append(run)
    return done


def write_overall_best(out_dir: Path, config: ExperimentConfig) -> SavedController | None:
    """DIR/best.json: the highest median fitness over all finished runs and generations (§7)."""
    best = None
    for run in finished_runs(out_dir, config):
        ctrl = SavedController.load(run_path(out_dir, run) / BEST)
        if best is None or ctrl.fitness > best.fitness:
            best = ctrl
    if best is not None:
        best.save(Path(out_dir) / BEST)
    return best


def finished_best(out_dir) -> SavedController:
    """The overall best controller of a run directory (DIR/best.json); UserError if no run has finished."""
    out_dir = Path(out_dir)
    config = saved_config(out_dir)
    if not finished_runs(out_dir, config):
        raise UserError(f"no run in {str(out_dir)!r} has finished yet; run `hetswarm evolve` on it to finish one")
    if not (out_dir / BEST).is_file():
        raise UserError(f"{str(out_dir / BEST)!r} is missing; run `hetswarm evolve` on {str(out_dir)!r} again to rewrite it")
    return SavedController.load(out_dir / BEST)
