"""Which controller is validated (docs/validation.md, `--select`): the training pick or the re-tested one.

The paper validates the candidate with the highest training fitness (the median of a few episodes,
§7), and that maximum over thousands of noisy scores is biased upward. Here each finished run's best
`top` candidates are re-tested on the same fresh episodes (paired: one seed list for all of them,
§9 seeds (S, EXPERIMENT_ID, 0, rep)), so that the training pick and the best re-tested candidate
(the reeval pick) can be compared, and either validated.

The results lie in VAL/selection/ of the validation directory VAL they choose for: its seed and
episode length are the validation's, and its checksums.json lists them like every other result
(hetswarm.integrity), so `hetswarm check` and the report verify them with the rest. settings.json holds this
folder's own settings; other settings on a folder with results are refused, a resume skips the
runs whose episodes are all recorded.
"""

from __future__ import annotations

import csv
import io
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hetswarm import integrity, limits
from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.evolve.directory import RunDirectory
from hetswarm.evolve.run_folder import BEST
from hetswarm.experiments.tidy import csv_table_text, markdown_table
from hetswarm.experiments.validation_settings import MANIFEST, controller_digest, experiment_seeds, result_files
from hetswarm.io import json_bytes, read_json, read_text, writable_dir
from hetswarm.model.controllers import Networks
from hetswarm.model.task import Task
from hetswarm.seeds import seed_label

EXPERIMENT_ID = 9  # §9 seed id; 1–8 are hetswarm.experiments.registry's experiments
SELECT = ("training", "reeval")
TOP, REPS = 5, 60
FOLDER = "selection"
SETTINGS_FILE, EPISODES, SUMMARY_CSV, SUMMARY_MD = (
    f"{FOLDER}/settings.json",
    f"{FOLDER}/episodes.csv",
    f"{FOLDER}/summary.csv",
    f"{FOLDER}/summary.md",
)
EPISODE_COLUMNS = ("run", "generation", "candidate", "repetition", "episode_seed", "fitness_name", "fitness")
SUMMARY_COLUMNS = (
    "run",
    "generation",
    "candidate",
    "rank",
    "training_fitness",
    "retest_mean",
    "retest_sd",
    "n",
    "pick",
)
Key = tuple[int, int, int]  # (run, generation, candidate)


def check_select(select: str) -> str:
    if select not in SELECT:
        raise UserError(f"unknown --select {select!r}; valid: {', '.join(SELECT)}")
    return select


def top_candidates(fitness: np.ndarray, k: int) -> list[tuple[int, int, float]]:
    """(generation, candidate, fitness) of the `k` highest training fitnesses of a history's (G, λ)
    array, best first; ties in index order, as History.best breaks them (§7). Fewer if there are fewer."""
    fitness = np.asarray(fitness, dtype=float)
    flat = fitness.reshape(-1)
    order = np.argsort(-flat, kind="stable")[: max(0, int(k))]
    lam = fitness.shape[1] if fitness.ndim == 2 else 1
    return [(*divmod(int(i), lam), float(flat[i])) for i in order]


def selection_seeds(seed: int, reps: int) -> list:
    """§9: the re-test episodes, (seed, EXPERIMENT_ID, 0, rep): the same for every candidate (paired)."""
    return experiment_seeds(seed, EXPERIMENT_ID, 0, reps)


def retest(task: Task, networks: Networks, genomes: np.ndarray, seeds) -> np.ndarray:
    """Fitness (C, reps): each of the C genomes on every seed, all in one batch (a genome per row)."""
    from hetswarm.sim.batch import run_batch

    genomes = np.atleast_2d(np.asarray(genomes, dtype=float))
    rows = np.repeat(genomes, len(seeds), axis=0)
    result = run_batch(task, networks, rows, list(seeds) * len(genomes))
    return result.fitness.reshape(len(genomes), len(seeds))


@dataclass(frozen=True)
class Selection:
    """One row per re-tested candidate (SUMMARY_COLUMNS as numbers), the two picks' keys, the settings,
    and (after `reevaluate`) the two picks as controllers."""

    rows: tuple[dict, ...]
    training_pick: Key
    reeval_pick: Key
    settings: dict = field(default_factory=dict)
    training: SavedController | None = None
    reeval: SavedController | None = None

    def row(self, key: Key) -> dict:
        return next(r for r in self.rows if (r["run"], r["generation"], r["candidate"]) == tuple(key))

    def picked(self, select: str) -> SavedController:
        ctrl = self.training if check_select(select) == "training" else self.reeval
        if ctrl is None:
            raise UserError("this selection was read back from its files: it holds no controllers")
        return ctrl


def check_settings(task: Task, out_dir, *, reps=REPS, top=TOP, seed=0, duration=None) -> Task:
    """Every selection setting checked, nothing written: the re-test task (the training task with the
    validation's `duration`). A folder with results of other settings is refused (the candidates aside)."""
    limits.check_count("--reeval-reps", reps, 1, limits.MAX_REPS, "re-test episodes per candidate")
    limits.check_count("--seed", seed, 0, limits.MAX_SEED)
    limits.check_count("top", top, 1, limits.MAX_POPSIZE)
    training = task if duration is None else task.replace(duration=duration)
    out = Path(out_dir)
    writable_dir(out)
    _check_old(out, _settings(training, reps, top, seed), skip=("candidates",))
    return training


def _settings(training: Task, reps: int, top: int, seed: int, candidates=None) -> dict:
    mine = {"experiment": EXPERIMENT_ID, "seed": int(seed), "reps": int(reps), "top": int(top)}
    mine["task"] = training.to_dict()
    if candidates is not None:
        mine["candidates"] = candidates
    return json.loads(json.dumps(mine))  # as read back: lists, not tuples


def _has_results(out: Path) -> bool:
    return any((out / rel).is_file() for rel in (EPISODES, SUMMARY_CSV, SUMMARY_MD))


def _check_old(out: Path, mine: dict, skip=()) -> None:
    integrity.require_intact(out, (MANIFEST, SETTINGS_FILE))  # verify before reading
    if not (out / SETTINGS_FILE).is_file():
        return
    old = read_json(out / SETTINGS_FILE)
    diff = [k for k in mine if k not in skip and (not isinstance(old, dict) or old.get(k) != mine[k])]
    if diff and _has_results(out):
        what = "the runs' best candidates" if diff == ["candidates"] else ", ".join(diff)
        raise UserError(
            f"{str(out / FOLDER)!r} holds a re-evaluation with other settings ({what} differ); "
            "give the same settings to resume it, or another --out"
        )


def reevaluate(
    runs_dir: RunDirectory,
    out_dir,
    *,
    reps: int = REPS,
    top: int = TOP,
    seed: int = 0,
    duration: float | None = None,
    echo: Callable[[str], None] = print,
) -> Selection:
    """Re-test the best `top` candidates of every finished run of the opened run directory on `reps`
    shared episodes, into OUT_DIR/selection/ (resumable); the Selection with both picks."""
    out = Path(out_dir)
    training_ctrl = runs_dir.best
    config = runs_dir.config
    task = check_settings(config.to_task(), out, reps=reps, top=top, seed=seed, duration=duration)
    runs = {}
    for run in runs_dir.finished_runs:
        runs[run.index] = (run.networks, run.history, top_candidates(run.history.fitness, top))
    candidates = [[run, g, c, f] for run, (_, _, tops) in runs.items() for g, c, f in tops]
    training_key = (training_ctrl.run, training_ctrl.generation, training_ctrl.candidate)
    if not any(tuple(x[:3]) == training_key for x in candidates):
        raise UserError(f"{str(runs_dir.path / BEST)!r} is not the best of its runs' histories")
    mine = _settings(task, reps, top, seed, candidates)
    _check_old(out, mine)
    integrity.sweep_temp(out / FOLDER)  # what a killed re-evaluation left half-written
    integrity.write_file(out, SETTINGS_FILE, json_bytes(mine))
    seeds = selection_seeds(seed, reps)
    echo(
        f"selection: the best {top} candidates of {len(runs)} run(s) re-tested on the same {reps} episodes "
        f"of {task.duration:g} s (seeds ({seed}, {EXPERIMENT_ID}, 0, rep))"
    )
    start = time.perf_counter()
    rows = read_episodes(out / EPISODES) if (out / EPISODES).is_file() else []
    done = []
    for run, (networks, history, tops) in runs.items():
        old = _finished(rows, run, tops, seeds)
        if old is not None:
            done += old
            echo(f"  run {run}: done earlier, skipped")
            continue
        t0 = time.perf_counter()
        fit = retest(task, networks, np.stack([history.genomes[g, c] for g, c, _ in tops]), seeds)
        done += [
            {
                "run": run,
                "generation": g,
                "candidate": c,
                "repetition": rep,
                "episode_seed": seed_label(s),
                "fitness_name": task.fitness,
                "fitness": float(fit[i, rep]),
            }
            for i, (g, c, _) in enumerate(tops)
            for rep, s in enumerate(seeds)
        ]
        integrity.write_file(out, EPISODES, _episodes_text(done).encode("utf-8"))
        echo(f"  run {run}: {len(tops)} candidates × {reps} episodes in {time.perf_counter() - t0:.1f} s")
    table = _summary_rows(candidates, done, training_key)
    sel = Selection(tuple(table), training_key, _best_mean(table), mine)
    _write_summary(out, sel)
    reeval = training_ctrl if sel.reeval_pick == training_key else _controller(config, runs, sel.reeval_pick)
    tr, re = sel.row(training_key), sel.row(sel.reeval_pick)
    echo(
        f"  training pick {_name(training_key)}: trained {tr['training_fitness']:.3f}, re-test "
        f"{tr['retest_mean']:.3f} ± {tr['retest_sd']:.3f}; reeval pick {_name(sel.reeval_pick)}: "
        f"re-test {re['retest_mean']:.3f} ± {re['retest_sd']:.3f} ({time.perf_counter() - start:.1f} s)"
    )
    return Selection(sel.rows, sel.training_pick, sel.reeval_pick, mine, training_ctrl, reeval)


def _name(key: Key) -> str:
    return f"run {key[0]} gen {key[1]} cand {key[2]}"


def _controller(config, runs: dict, key: Key) -> SavedController:
    run, g, c = key
    networks, history, _ = runs[run]
    return SavedController(
        history.genomes[g, c].copy(), networks, float(history.fitness[g, c]), run, g, c, config.to_task()
    )


def _finished(rows: list[dict], run: int, tops, seeds) -> list[dict] | None:
    """The run's rows if every candidate has all its episodes with the expected seeds (resume)."""
    labels = [seed_label(s) for s in seeds]
    out = []
    for g, c, _ in tops:
        mine = sorted(
            (r for r in rows if (r["run"], r["generation"], r["candidate"]) == (run, g, c)),
            key=lambda r: r["repetition"],
        )
        if [r["episode_seed"] for r in mine] != labels:
            return None
        out += mine
    return out


def _summary_rows(candidates, episodes: list[dict], training_key: Key) -> list[dict]:
    table, rank, last_run = [], 0, None
    for run, g, c, f in candidates:
        rank = rank + 1 if run == last_run else 1
        last_run = run
        fit = np.array([r["fitness"] for r in episodes if (r["run"], r["generation"], r["candidate"]) == (run, g, c)])
        sd = float(fit.std(ddof=1)) if len(fit) > 1 else 0.0
        table.append(
            {
                "run": run,
                "generation": g,
                "candidate": c,
                "rank": rank,
                "training_fitness": f,
                "retest_mean": float(fit.mean()),
                "retest_sd": sd,
                "n": len(fit),
                "pick": "",
            }
        )
    best = _best_mean(table)
    for r in table:
        key = (r["run"], r["generation"], r["candidate"])
        r["pick"] = "+".join(p for p, k in (("training", training_key), ("reeval", best)) if k == key)
    return table


def _best_mean(table: list[dict]) -> Key:
    """The highest re-test mean; the first row (run, then training rank) on ties."""
    r = table[int(np.argmax([r["retest_mean"] for r in table]))]
    return (r["run"], r["generation"], r["candidate"])


def _write_summary(out: Path, sel: Selection) -> None:
    s = sel.settings
    body = [[r[k] for k in SUMMARY_COLUMNS] for r in sel.rows]
    md_body = [
        [
            r["run"],
            r["generation"],
            r["candidate"],
            r["rank"],
            f"{r['training_fitness']:.3f}",
            f"{r['retest_mean']:.3f} ± {r['retest_sd']:.3f}",
            r["n"],
            r["pick"],
        ]
        for r in sel.rows
    ]
    md = (
        "# Which controller is validated (re-evaluation of the best candidates)\n\n"
        f"The best {s['top']} candidates of each finished run by training fitness, each re-tested on the same "
        f"{s['reps']} episodes of {s['task']['duration']:g} s (seeds ({s['seed']}, {EXPERIMENT_ID}, 0, rep)).\n\n"
        + markdown_table(
            ["run", "generation", "candidate", "rank in run", "training fitness", "re-test mean ± sd", "n", "pick"],
            md_body,
        )
    )
    integrity.write_files(
        out,
        {
            SUMMARY_CSV: csv_table_text(list(SUMMARY_COLUMNS), body).encode("utf-8"),
            SUMMARY_MD: md.encode("utf-8"),
        },
    )


def _episodes_text(rows: list[dict]) -> str:
    return csv_table_text(list(EPISODE_COLUMNS), [[r[k] for k in EPISODE_COLUMNS] for r in rows])


def _read_table(path: Path, columns: tuple[str, ...], ints: tuple[str, ...], floats: tuple[str, ...]) -> list[dict]:
    """A CSV of `columns`; a damaged one (truncated, wrong cells, NaN) is one UserError naming the line."""
    text = read_text(path)
    if text and not text.endswith("\n"):
        raise UserError(f"{str(path)!r} is truncated: its last line is incomplete")
    try:
        lines = list(csv.reader(io.StringIO(text, newline=""), strict=True))
    except csv.Error as exc:
        raise UserError(f"{str(path)!r} is damaged: {exc}") from None
    if not lines or tuple(lines[0]) != columns:
        raise UserError(f"{str(path)!r} is not a hetswarm selection table (columns {lines[0] if lines else None})")
    rows = []
    for number, cells in enumerate(lines[1:], start=2):
        if len(cells) != len(columns):
            raise UserError(f"{str(path)!r} line {number} has {len(cells)} cells, not {len(columns)}")
        row = dict(zip(columns, cells))
        try:
            row.update({k: int(row[k]) for k in ints})
            row.update({k: float(row[k]) for k in floats})
        except ValueError:
            raise UserError(f"{str(path)!r} line {number} holds a value that is not a number") from None
        if not all(math.isfinite(row[k]) for k in floats):
            raise UserError(f"{str(path)!r} line {number} holds a NaN or infinite value")
        rows.append(row)
    return rows


def read_episodes(path) -> list[dict]:
    return _read_table(Path(path), EPISODE_COLUMNS, ("run", "generation", "candidate", "repetition"), ("fitness",))


def read_selection(out_dir) -> Selection | None:
    """The selection recorded in the validation directory `out_dir` (verified first), or None if it has none."""
    integrity.require_intact(out_dir, (MANIFEST, SETTINGS_FILE))
    return selection_of(out_dir)


def selection_of(out_dir) -> Selection | None:
    """The selection recorded in a verified validation directory (ValidationDirectory.selection), or None."""
    out = Path(out_dir)
    if not (out / SUMMARY_CSV).is_file():
        return None
    rows = _read_table(
        out / SUMMARY_CSV,
        SUMMARY_COLUMNS,
        ("run", "generation", "candidate", "rank", "n"),
        ("training_fitness", "retest_mean", "retest_sd"),
    )
    picks = {}
    for r in rows:
        for p in r["pick"].split("+") if r["pick"] else ():
            picks[p] = (r["run"], r["generation"], r["candidate"])
    settings = read_json(out / SETTINGS_FILE) if (out / SETTINGS_FILE).is_file() else {}
    if set(picks) != set(SELECT) or not isinstance(settings, dict):
        raise UserError(f"{str(out / SUMMARY_CSV)!r} is damaged: it does not name both picks")
    return Selection(tuple(rows), picks["training"], picks["reeval"], settings)


def check_pick(out_dir, ctrl: SavedController, select: str) -> None:
    """Refuse to resume a validation of another controller than the one `--select` picks, naming both."""
    out = Path(out_dir)
    if not (out / MANIFEST).is_file() or not result_files(out):
        return
    old = read_json(out / MANIFEST)
    if not isinstance(old, dict) or old.get("controller_sha256") == controller_digest(ctrl):
        return  # a damaged manifest: Validation names it
    was = old.get("controller", {}) if isinstance(old.get("controller"), dict) else {}
    before = old.get("select", "training")
    raise UserError(
        f"{str(out)!r} holds a validation of run {was.get('run')} generation {was.get('generation')} candidate "
        f"{was.get('candidate')} (--select {before}); --select {select} picks {_name((ctrl.run, ctrl.generation, ctrl.candidate))}: "
        f"give --select {before} to resume it, or another --out"
    )
