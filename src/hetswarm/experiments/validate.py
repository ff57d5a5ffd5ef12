"""Run the validation experiments of SPEC §8 on a saved controller, resumably, into a directory."""

from __future__ import annotations

import hashlib
import json
import math
import time
from pathlib import Path
from typing import Callable

from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.experiments import paper, summaries
from hetswarm.experiments.registry import EXPERIMENTS, Condition, Training, parse_only, with_needs
from hetswarm.experiments.regulator import BAND_R_DIST, derive_regulator, load_regulator, resolve_regulator, save_regulator, training_thresholds
from hetswarm.experiments.tidy import episode_rows, finished, markdown_table, read_rows, write_csv_table, write_rows
from hetswarm.io import ensure_dir, read_json, write_json, write_text, writable_dir
from hetswarm.model.regulator import Regulator, regulator_preset
from hetswarm.model.task import Task
from hetswarm.seeds import seed_sequence

MANIFEST = "manifest.json"
VIDEO_FPS, VIDEO_SPEED, VIDEO_SIZE = 15, 20.0, 480  # the re-test video: 30 s of video for a 600 s episode
SETTINGS = ("controller_sha256", "seed", "reps", "duration", "regulator")


def load_controller(runs_dir, controller: str | Path | None = None) -> SavedController:
    """The controller to validate: `controller` if given, else the best of the finished runs in `runs_dir`."""
    if controller is not None:
        return SavedController.load(controller)
    runs_dir = Path(runs_dir)
    if not runs_dir.is_dir():
        raise UserError(f"runs directory {str(runs_dir)!r} does not exist")
    try:
        from hetswarm.evolve import finished_best
    except ImportError:
        finished_best = None
    if finished_best is not None:
        return finished_best(runs_dir)
    if (runs_dir / "best.json").is_file():
        return SavedController.load(runs_dir / "best.json")
    raise UserError(f"no finished run in {str(runs_dir)!r} (no best.json); run `hetswarm evolve` first or pass --controller")


def controller_digest(ctrl: SavedController) -> str:
    return hashlib.sha256(json.dumps(ctrl.to_json(), sort_keys=True).encode()).hexdigest()


def experiment_seeds(seed: int, exp_id: int, config: int, reps: int) -> list:
    """§9: episode seed = seed_sequence(S, experiment id, configuration index, repetition)."""
    return [seed_sequence(seed, exp_id, config, rep) for rep in range(reps)]


class Validation:
    """One validation directory: its settings, the controller, the regulators, and the runner."""

    def __init__(self, ctrl: SavedController, out_dir, *, reps: int = 60, seed: int = 0, duration: float | None = None,
                 regulator: str = "derived", echo: Callable[[str], None] = print):
        if int(reps) != reps or reps < 1:
            raise UserError(f"--reps must be a positive integer, got {reps!r}")
        if isinstance(seed, bool) or int(seed) != seed or seed < 0:
            raise UserError(f"--seed must be a non-negative integer, got {seed!r}")
        if ctrl.reservoirs.n_groups != 2:
            raise UserError(f"the validation experiments need a 2-group controller; this one has {ctrl.reservoirs.n_groups} groups")
        self.ctrl, self.out, self.reps, self.seed, self.echo = ctrl, Path(out_dir), int(reps), int(seed), echo
        self.training = Training.from_task(ctrl.task, duration)
        Task(arena=self.training.arena, n_robots=self.training.n_robots, counts=self.training.counts,
             duration=self.training.duration)  # a bad duration fails here, before anything is written
        self.main_label, self.main_reg = resolve_regulator(regulator)
        writable_dir(self.out)  # a file in the way or a read-only place fails here, before any work
        self.settings = {
            "controller_sha256": controller_digest(ctrl), "seed": self.seed, "reps": self.reps,
            "duration": self.training.duration,
            "regulator": {"label": self.main_label, **(_reg_dict(self.main_reg) if self.main_reg else {})},
        }
        self._check_manifest()

    # ---- settings and resume -------------------------------------------------------------
    def _check_manifest(self) -> None:
        path = self.out / MANIFEST
        if not path.exists():
            return
        old = read_json(path)
        diff = [k for k in SETTINGS if not isinstance(old, dict) or old.get(k) != self.settings[k]]
        if diff:
            raise UserError(f"{str(self.out)!r} holds a validation with other settings ({', '.join(diff)} differ); "
                            "give the same settings to resume it, or another --out")

    def _write_manifest(self) -> None:
        ensure_dir(self.out)
        write_json(self.out / MANIFEST, {**self.settings, "training": vars(self.training) | {"counts": list(self.training.counts)},
                                         "controller": {k: self.ctrl.to_json()[k] for k in ("fitness", "run", "generation", "candidate", "task")}})

    def path(self, exp: str, name: str = "episodes.csv") -> Path:
        return self.out / exp / name

    def has(self, exp: str) -> bool:
        """Whether `exp`'s results are complete in the directory (a dependency need not rerun)."""
        if exp == "regulator":
            return self.main_label != "derived" or self.path("regulator", "regulator.toml").is_file()
        spec = EXPERIMENTS[exp]
        if spec.conditions is None:
            return self.path(exp, "summary.csv").is_file()
        if spec.uses_regulator and self.main_label == "derived" and self.derived() is None:
            return False
        rows = read_rows(self.path(exp))
        regs = self.regulators(exp) if spec.uses_regulator else {}
        return all(finished(rows, c, self.seeds(c)) for c in spec.conditions(self.training, regs))

    def seeds(self, cond: Condition) -> list:
        return experiment_seeds(self.seed, EXPERIMENTS[cond.experiment].id, cond.config, self.reps)

    # ---- regulators ----------------------------------------------------------------------
    def derived(self) -> Regulator | None:
        path = self.path("regulator", "regulator.toml")
        return load_regulator(path) if path.is_file() else None

    def regulators(self, exp: str) -> dict:
        """The regulators an experiment runs, the main one (`--regulator`) first (§8.4)."""
        main = self.main_reg if self.main_label != "derived" else self.derived()
        if main is None:
            raise UserError(f"{exp} needs the derived regulator: run the ratios and regulator experiments first, "
                            "or pass --regulator paper (or a regulator .toml file)")
        regs = {self.main_label: main}
        if exp != "periods":  # the sweep uses the main regulator only
            derived = self.derived()
            if derived is not None:
                regs.setdefault("derived", derived)
            regs.setdefault("paper", regulator_preset("paper"))
        return regs

    # ---- running -------------------------------------------------------------------------
    def run(self, only: str | None = None) -> Path:
        names = with_needs(parse_only(only), self.has)
        added = [n for n in names if n not in parse_only(only)]
        self._write_manifest()
        if added:
            self.echo(f"also running {', '.join(added)}: needed by the experiments asked for and not done yet")
        timings = {}
        for name in names:
            start = time.perf_counter()
            self.echo(f"== {name} ({EXPERIMENTS[name].section}: {EXPERIMENTS[name].title})")
            getattr(self, f"_run_{name}", self._run_conditions)(name)
            timings[name] = round(time.perf_counter() - start, 2)
        old = read_json(self.out / "timings.json") if (self.out / "timings.json").is_file() else {}
        write_json(self.out / "timings.json", {**(old if isinstance(old, dict) else {}), **timings})
        from hetswarm.report.validation_figures import make_figures

        for path in make_figures(self.out):
            self.echo(f"figure {path}")
        self.echo(f"validation results in {self.out}")
        return self.out

    def _task(self, cond: Condition) -> Task:
        return Task(arena=cond.arena, n_robots=cond.n_robots, counts=cond.counts, r_dist=cond.r_dist,
                    duration=self.training.duration)

    def _run_conditions(self, exp: str) -> None:
        from hetswarm.sim.batch import run_batch

        spec = EXPERIMENTS[exp]
        regs = self.regulators(exp) if spec.uses_regulator else {}
        conds = spec.conditions(self.training, regs)
        (self.out / exp).mkdir(exist_ok=True)
        rows = read_rows(self.path(exp))
        done: list[dict] = []
        for i, cond in enumerate(conds):
            seeds = self.seeds(cond)
            old = finished(rows, cond, seeds)
            if old is not None:
                done += old
                self.echo(f"  [{i + 1}/{len(conds)}] {cond.name}: done earlier, skipped")
                continue
            start = time.perf_counter()
            reg = regs[cond.regulator].with_period(cond.period) if cond.controller == "adaptive" else None
            result = run_batch(self._task(cond), self.ctrl.reservoirs, self.ctrl.genome, seeds, regulator=reg)
            done += episode_rows(cond, self.training.duration, seeds, result)
            write_rows(self.path(exp), done + [r for r in rows if r["condition"] not in {c.name for c in conds[: i + 1]}])
            self.echo(f"  [{i + 1}/{len(conds)}] {cond.name}: fitness {result.fitness.mean():.3f} "
                      f"({len(seeds)} episodes, {time.perf_counter() - start:.1f} s)")
        write_rows(self.path(exp), done)
        self._summarise(exp, getattr(summaries, exp)(done))

    def _summarise(self, exp: str, summary) -> None:
        write_csv_table(self.path(exp, "summary.csv"), summary.header, summary.body)
        write_text(self.path(exp, "summary.md"), f"# {EXPERIMENTS[exp].title} ({EXPERIMENTS[exp].section})\n\n{summary.markdown}")
        for line in summary.markdown.splitlines():
            if line.startswith("|"):
                self.echo("  " + line)

    def _run_retest(self, exp: str) -> None:
        from hetswarm.sim.batch import run_batch, save_trace

        cond = EXPERIMENTS[exp].conditions(self.training, {})[0]
        seeds = self.seeds(cond)[:1]  # §8.1: one episode
        (self.out / exp).mkdir(exist_ok=True)
        trace_path = self.path(exp, "trace.npz")
        rows = finished(read_rows(self.path(exp)), cond, seeds)
        if rows is None or not trace_path.is_file():
            result = run_batch(self._task(cond), self.ctrl.reservoirs, self.ctrl.genome, seeds, trace=True)
            save_trace(trace_path, result.trace)
            rows = episode_rows(cond, self.training.duration, seeds, result)
            write_rows(self.path(exp), rows)
            self.echo(f"  trace {trace_path}")
        else:
            self.echo("  done earlier, skipped")
        replay = self.path(exp, "replay.html")
        if not replay.is_file():
            try:
                from hetswarm.report.viewer import write_replay
            except ImportError:
                write_replay = None
            if write_replay is not None:
                from hetswarm.sim.batch import load_trace

                write_replay(load_trace(trace_path), replay)
                self.echo(f"  replay {replay}")
        video = self.path(exp, "retest.mp4")
        if not video.is_file():
            try:
                from hetswarm.report.video import write_video
            except ImportError:
                write_video = None
            if write_video is not None:  # §8.1: a video; 20× real time, 15 frames per second
                from hetswarm.sim.batch import load_trace

                write_video(load_trace(trace_path), video, fps=VIDEO_FPS, speed=VIDEO_SPEED, size=VIDEO_SIZE, progress=False)
                self.echo(f"  video {video}")
        self._summarise(exp, summaries.retest(rows))

    def _run_regulator(self, exp: str) -> None:
        rows = read_rows(self.path("ratios"))
        if not rows:
            raise UserError(f"the regulator is derived from the ratio results, and {str(self.path('ratios'))!r} has none")
        table = summaries.ratios(rows).facts
        thresholds = training_thresholds(self.training.arena)
        reg, picks = derive_regulator(table["means"], table["counts"], thresholds)
        (self.out / exp).mkdir(exist_ok=True)
        save_regulator(self.path(exp, "regulator.toml"), reg,
                       f"derived from {self.path('ratios')} by the rule of SPEC §8.3 (seed {self.seed}, {self.reps} reps)")
        summary = regulator_summary(reg, picks, table["labels"])
        self._summarise(exp, summary)

    def _run_aggregate(self, exp: str) -> None:
        (self.out / exp).mkdir(exist_ok=True)
        self._summarise(exp, summaries.aggregate(read_rows(self.path("scalability")), read_rows(self.path("robustness"))))


def _reg_dict(reg: Regulator) -> dict:
    return {"thresholds": list(reg.thresholds), "p_green": list(reg.p_green), "period": reg.period}


def regulator_summary(reg: Regulator, picks: list[int], labels: list[str]) -> summaries.Summary:
    """§8.3: one row per light band: its range, the r_dist it stands for, the best ratio and P_green."""
    edges = (math.inf,) + reg.thresholds + (-math.inf,)
    header = ["band", "light_above", "light_at_most", "r_dist", "best_ratio", "p_green", "paper_p_green"]
    body = [[b, edges[b + 1], edges[b], BAND_R_DIST[b], labels[picks[b]], reg.p_green[b], paper.REGULATOR_P_GREEN[b]]
            for b in range(len(picks))]
    md_body = [[b, _band_text(edges[b + 1], edges[b]), f"{BAND_R_DIST[b]:g}{'+' if b == len(picks) - 1 else ''}",
                labels[picks[b]], f"{reg.p_green[b]:.2f}", f"{paper.REGULATOR_P_GREEN[b]:.2f}"] for b in range(len(picks))]
    md = markdown_table(["band", "light ℓ", "r_dist", "best ratio (ours)", "P_green (ours)", "P_green (paper)"], md_body)
    return summaries.Summary(header, body, md, {"regulator": reg, "picks": picks})


def _band_text(low: float, high: float) -> str:
    if math.isinf(high):
        return f"ℓ > {low:g}"
    if math.isinf(low):
        return f"ℓ ≤ {high:g}"
    return f"{low:g} < ℓ ≤ {high:g}"


def run_validation(ctrl: SavedController, out_dir, *, reps: int = 60, seed: int = 0, only: str | None = None,
                   duration: float | None = None, regulator: str = "derived", echo=print) -> Path:
    """Run the experiments named in `only` (all by default) and the ones they need; returns `out_dir`."""
    parse_only(only)  # unknown names fail before anything is written
    return Validation(ctrl, out_dir, reps=reps, seed=seed, duration=duration, regulator=regulator, echo=echo).run(only)
