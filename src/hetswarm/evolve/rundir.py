"""The run directory (§7): resolved config, per-run networks, history, progress, status and bests.

DIR/config.toml, DIR/best.json, DIR/runs/run_RRR/{reservoirs.npz, history.npz, progress.csv,
best.json, status.json}, and the files the run's optimiser kind writes with each checkpoint (its state,
optimiser.npz; a quality-diversity archive, archive.npz: docs/optimisers.md); reservoirs.npz holds the fixed arrays of the run's networks (the paper's
reservoirs w1, w2; no arrays for kinds that evolve every weight). history.npz is the one source of truth: the other files of a run are
derived from it and rewritten after every generation, so after each generation (and after a
crash anywhere) the directory is a valid checkpoint. Every write is atomic (hetswarm.io).

DIR/machine.json records where the directory was made, and the later sessions' machines when they
differ (hetswarm.machine); it is written with the first checkpoint of each session.

Integrity (docs/reliability.md): DIR/checksums.json lists config.toml, best.json and machine.json, and each run folder's own
checksums.json lists that run's files (so concurrent runs never write the same manifest); both are
updated two-phase with every checkpoint (hetswarm.integrity). Resuming verifies them first.
Nothing is written before the first generation is done: a command that fails before then leaves at
most empty folders and the lock file, which a later, corrected command treats as a fresh directory.
"""

from __future__ import annotations

import threading
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hetswarm import integrity, locks, machine
from hetswarm.config import ExperimentConfig, differences, load_config
from hetswarm.controller import SavedController, load_networks
from hetswarm.errors import UserError
from hetswarm.evolve import optimisers
from hetswarm.evolve.keys import RESERVOIR_KEY
from hetswarm.evolve.optimisers.qd_archive import ARCHIVE
from hetswarm.io import ensure_dir, json_bytes, load_npz, npz_bytes, read_json
from hetswarm.model.controllers import Networks, draw_networks
from hetswarm.seeds import generator

CONFIG, BEST, RUNS, LOCK = "config.toml", "best.json", "runs", ".lock"
HISTORY, RESERVOIRS, PROGRESS, STATUS = "history.npz", "reservoirs.npz", "progress.csv", "status.json"
OPTIMISER_STATE = "optimiser.npz"  # written by the kinds that need them; ARCHIVE by quality-diversity kinds
HISTORY_ARRAYS = ("genomes", "fitness_reps", "fitness")  # and "descriptors" for a kind with measures
RESTART_HINT = "move the run's folder away to start that run over"
ROOT_FILES = (CONFIG, BEST, machine.FILE)  # listed in DIR/checksums.json
RUN_FILES = (
    RESERVOIRS,
    HISTORY,
    PROGRESS,
    BEST,
    STATUS,
    OPTIMISER_STATE,
    ARCHIVE,
)  # listed in DIR/runs/run_RRR/checksums.json
_root_lock = threading.Lock()  # runs under Dask checkpoint from threads; the first one writes config.toml


def run_path(out_dir: Path, run: int) -> Path:
    return Path(out_dir) / RUNS / f"run_{run:03d}"


@dataclass(frozen=True)
class History:
    """Everything a run has evaluated: genomes (G, λ, L), fitness_reps (G, λ, reps), fitness (G, λ) = median,
    and descriptors (G, λ, D): the mean over repetitions of the measures the optimiser needs (D = 0 for most)."""

    genomes: np.ndarray
    fitness_reps: np.ndarray
    fitness: np.ndarray
    descriptors: np.ndarray | None = None

    def __post_init__(self):
        if self.descriptors is None:
            object.__setattr__(self, "descriptors", np.empty(self.fitness.shape + (0,)))

    @classmethod
    def empty(cls, config: ExperimentConfig) -> History:
        lam, reps, length = config.optimiser.popsize, config.optimiser.reps, config.genome_length
        d = len(optimisers.measures(config))
        return cls(np.empty((0, lam, length)), np.empty((0, lam, reps)), np.empty((0, lam)), np.empty((0, lam, d)))

    @property
    def generations(self) -> int:
        return self.genomes.shape[0]

    def append(
        self, genomes: np.ndarray, fitness_reps: np.ndarray, fitness: np.ndarray, descriptors: np.ndarray | None = None
    ) -> History:
        if descriptors is None:
            descriptors = np.empty((fitness.shape[0], 0))
        return History(
            np.concatenate([self.genomes, genomes[None]]),
            np.concatenate([self.fitness_reps, fitness_reps[None]]),
            np.concatenate([self.fitness, fitness[None]]),
            np.concatenate([self.descriptors, descriptors[None]]),
        )

    def best(self) -> tuple[int, int, float]:
        """(generation, candidate, fitness) of the highest median fitness; the first one on ties (§7)."""
        flat = int(np.argmax(self.fitness))
        g, c = divmod(flat, self.fitness.shape[1])
        return g, c, float(self.fitness[g, c])


def check_history(data: dict, config: ExperimentConfig, where: str) -> History:
    """A History from loaded arrays, or UserError saying what is wrong with them."""
    lam, reps, length = config.optimiser.popsize, config.optimiser.reps, config.genome_length
    d = len(optimisers.measures(config))
    genomes, reps_f, fit = (np.asarray(data[k]) for k in HISTORY_ARRAYS)
    g = genomes.shape[0] if genomes.ndim == 3 else -1
    desc = np.asarray(data["descriptors"]) if "descriptors" in data else np.empty((max(g, 0), lam, 0))
    problems = []
    if genomes.shape != (g, lam, length) or reps_f.shape != (g, lam, reps) or fit.shape != (g, lam):
        problems.append(
            f"shapes {genomes.shape}, {reps_f.shape}, {fit.shape} do not fit λ={lam}, reps={reps}, genome length {length}"
        )
    elif desc.shape != (g, lam, d):
        problems.append(f"its descriptors have shape {desc.shape}, not ({g}, {lam}, {d})")
    elif any(a.dtype != np.float64 for a in (genomes, reps_f, fit, desc)):
        problems.append("arrays are not float64")
    elif g > config.optimiser.generations:
        problems.append(f"it has {g} generations, more than the {config.optimiser.generations} configured")
    elif not (np.all(np.isfinite(genomes)) and np.all(np.isfinite(reps_f)) and np.all(np.isfinite(desc))):
        problems.append("it holds NaN or infinite values")
    elif not np.array_equal(np.median(reps_f, axis=2), fit):
        problems.append("its fitness is not the median of its repetitions")
    if problems:
        raise UserError(f"{where} is corrupted: {problems[0]}; {RESTART_HINT}")
    return History(genomes, reps_f, fit, desc)


def load_history(path: Path, config: ExperimentConfig) -> History:
    try:
        data = load_npz(path, required=HISTORY_ARRAYS)
    except UserError as exc:
        raise UserError(f"{exc}; the run cannot be resumed from it: {RESTART_HINT}") from None
    return check_history(data, config, str(path))


def history_bytes(history: History) -> bytes:
    # uncompressed: rewritten every generation, and at paper scale under 1 MB (speed, §7 note)
    arrays = {"genomes": history.genomes, "fitness_reps": history.fitness_reps, "fitness": history.fitness}
    if history.descriptors.shape[-1]:
        arrays["descriptors"] = history.descriptors
    return npz_bytes(compressed=False, **arrays)


def genotype_sd(genomes: np.ndarray, n_groups: int) -> np.ndarray:
    """(G, K + 1): mean over coordinates of the population's sd, per group's block and overall (§7)."""
    sd = genomes.std(axis=1)  # (G, L): sd over the λ candidates
    blocks = sd.reshape(sd.shape[0], n_groups, sd.shape[1] // n_groups).mean(axis=2)
    return np.column_stack([blocks, sd.mean(axis=1)])


def progress_table(history: History, n_groups: int) -> str:
    """progress.csv: one row per generation."""
    head = [
        "generation",
        "best",
        "mean",
        "sd",
        "best_so_far",
        *[f"genotype_sd_g{k}" for k in range(n_groups)],
        "genotype_sd",
    ]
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


def controller_of(config: ExperimentConfig, networks: Networks, history: History, run: int) -> SavedController:
    g, c, f = history.best()
    return SavedController(history.genomes[g, c].copy(), networks, f, run, g, c, config.to_task())


def checkpoint(
    run_dir: Path,
    config: ExperimentConfig,
    networks: Networks,
    history: History,
    run: int,
    state: dict[str, bytes] | None = None,
) -> None:
    """Write the history first (the truth), then what derives from it; each run's manifest with them.

    `state`: the optimiser's own files (Optimiser.state_files), written in the same two-phase step.
    The first checkpoint of the directory also writes DIR/config.toml, and of a run its networks' fixed arrays.
    """
    run_dir = Path(run_dir)
    out_dir = run_dir.parent.parent
    with _root_lock:
        if not (out_dir / CONFIG).exists():
            integrity.write_file(out_dir, CONFIG, config.to_toml().encode("utf-8"))
        note_machine(out_dir)
    items = {}
    if not (run_dir / RESERVOIRS).exists():
        items[RESERVOIRS] = npz_bytes(**networks.fixed)  # as controller.save_networks writes them
    items[HISTORY] = history_bytes(history)
    items.update(state or {})
    items[PROGRESS] = progress_table(history, config.controller.n_groups).encode("utf-8")
    if history.generations:
        items[BEST] = json_bytes(controller_of(config, networks, history, run).to_json())
    done, total = history.generations, config.optimiser.generations
    items[STATUS] = json_bytes({"generations_done": done, "generations": total, "finished": done == total})
    integrity.write_files(run_dir, items)


def note_machine(out_dir: Path) -> None:
    """DIR/machine.json: this session's machine, once, or again when a resume runs on another
    (hetswarm.machine); checked at every checkpoint because that is where a session first writes."""
    older = not (Path(out_dir) / machine.FILE).exists() and has_work(out_dir)  # made by an older hetswarm
    machine.note(out_dir, "evolve", older=older)


def run_networks(config: ExperimentConfig, run: int) -> Networks:
    """The run's networks, their fixed arrays drawn from the run's seed (§5, §9)."""
    ctrl = config.controller
    return draw_networks(config.controller_kind, generator(config.seed, run, RESERVOIR_KEY), ctrl.n_groups, ctrl.hidden)


def optimiser_files(out_dir: Path, run: int) -> dict[str, dict[str, np.ndarray]]:
    """The optimiser's saved files of a run (name → arrays), as the last checkpoint wrote them."""
    run_dir = run_path(out_dir, run)
    return {name: load_npz(run_dir / name) for name in (OPTIMISER_STATE, ARCHIVE) if (run_dir / name).is_file()}


def open_run(out_dir: Path, config: ExperimentConfig, run: int) -> tuple[Networks, History]:
    """The run's networks and recorded history (empty for a new run), checked against the config."""
    run_dir = run_path(out_dir, run)
    networks = run_networks(config, run)
    history = History.empty(config)
    if not run_dir.exists():
        return networks, history
    integrity.require_intact(run_dir, RUN_FILES, top=out_dir)  # what is read is what hetswarm wrote
    res_file, hist_file = run_dir / RESERVOIRS, run_dir / HISTORY
    if res_file.exists():
        try:
            saved = load_networks(res_file, networks.kind, networks.n_groups, networks.hidden)
        except UserError as exc:
            raise UserError(f"{exc}; {RESTART_HINT}") from None
        if any(saved.fixed[name].tobytes() != value.tobytes() for name, value in networks.fixed.items()):
            raise UserError(f"{str(res_file)!r} is not the networks of run {run} of this config; {RESTART_HINT}")
    status = read_status(run_dir / STATUS)
    if hist_file.exists():
        history = load_history(hist_file, config)
    done = status["generations_done"] if status else 0
    if done > history.generations:
        raise UserError(
            f"{str(hist_file)!r} holds {history.generations} generations but status.json records {done}: "
            f"the history is truncated; {RESTART_HINT}"
        )
    return networks, history


def start_run(out_dir: Path, config: ExperimentConfig, run: int) -> Path:
    run_dir = run_path(out_dir, run)
    ensure_dir(run_dir)
    integrity.sweep_temp(run_dir)  # half-written temp files of a killed process (never the real files)
    return run_dir  # the networks are written with the first checkpoint (nothing before work is done)


def _leftovers_only(out_dir: Path) -> bool:
    """True if `out_dir` holds only what a command that failed before its first generation leaves:
    the lock file, temp files, and empty run folders."""
    for entry in out_dir.iterdir():  # (a checksums.json with only pending entries was verified before)
        if entry.name in (LOCK, integrity.FILE) or (entry.name.startswith(".") and entry.name.endswith(".tmp")):
            continue
        if entry.name == RUNS and entry.is_dir():
            for run in entry.iterdir():
                if not (run.is_dir() and run.name.startswith("run_")):
                    return False
                if any(
                    not (f.name == integrity.FILE or f.name.startswith(".") and f.name.endswith(".tmp"))
                    for f in run.iterdir()
                ):
                    return False
            continue
        return False
    return True


def has_work(out_dir: Path) -> bool:
    """Whether any run of the directory has written a file of its own (its first checkpoint)."""
    runs = Path(out_dir) / RUNS
    return runs.is_dir() and any((run / name).exists() for run in runs.glob("run_*") for name in RUN_FILES)


def integrity_scopes(out_dir: Path) -> list[tuple[Path, tuple[str, ...]]]:
    """The run directory's checksum lists (hetswarm.integrity): its root, then each run folder."""
    out_dir = Path(out_dir)
    runs = sorted(p for p in (out_dir / RUNS).glob("run_*") if p.is_dir()) if (out_dir / RUNS).is_dir() else []
    return [(out_dir, ROOT_FILES)] + [(run, RUN_FILES) for run in runs]


def verify_run_dir(out_dir: Path) -> None:
    """Refuse (one line) a run directory any of whose recorded files was changed, truncated or removed."""
    integrity.require(integrity_scopes(out_dir), out_dir)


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
    if (out_dir / integrity.FILE).exists() or cfg.exists():
        verify_run_dir(out_dir)  # a resume reads only what hetswarm wrote (every run, before any runs)
    if not cfg.is_file():
        if not _leftovers_only(out_dir):
            raise UserError(
                f"output directory {str(out_dir)!r} is not empty and holds no {CONFIG}: not a hetswarm run directory"
            )
        return False
    old = saved_config(out_dir)
    machine.read(out_dir)  # a damaged record is refused here, before any work (it is appended to later)
    diff = differences(old, config)
    if diff and not has_work(out_dir):
        return False  # a start killed in its first checkpoint: no run recorded anything, the new config is taken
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
    """DIR and DIR/runs; config.toml comes with the first checkpoint (a failed start leaves no file)."""
    out_dir = Path(out_dir)
    ensure_dir(out_dir / RUNS)
    integrity.sweep_temp(out_dir)
    if (out_dir / CONFIG).is_file() and not has_work(out_dir) and differences(saved_config(out_dir), config):
        integrity.write_file(out_dir, CONFIG, config.to_toml().encode("utf-8"))  # no run used the old one


def lock(out_dir: Path):
    """An exclusive lock on DIR/.lock for this process (released by the OS even on SIGKILL), with this
    process's pid in it; a second writer, or a reader (validate, report) now, is refused naming the other."""
    return locks.hold(out_dir, "evolve", hint="wait for it to finish, or use another --out")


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
        data = json_bytes(best.to_json())
        if not (Path(out_dir) / BEST).is_file() or (Path(out_dir) / BEST).read_bytes() != data:
            integrity.write_file(out_dir, BEST, data)
    return best
