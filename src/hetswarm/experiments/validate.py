"""Run the validation experiments of SPEC §8 on a saved controller, resumably, into a directory.

This writes results only (episodes, summaries, the re-test's trace); the figures, replay and video
drawn from them are hetswarm.studies.validation's, above the report.

Every file goes through the directory's object (hetswarm.experiments.validation_dir: its layout,
its checksums, docs/reliability.md), which a resumed validation verifies before it reads any, and
where machine.json records where the results were computed (hetswarm.machine). manifest.json holds
the settings (hetswarm.experiments.validation_settings); a directory whose settings differ is refused
only once it holds results (a command that failed before its first result does not block a corrected one).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

from hetswarm.controller import SavedController
from hetswarm.errors import UserError
from hetswarm.experiments import summaries, transfer
from hetswarm.experiments.registry import EXPERIMENTS, Condition, check_sizes, parse_only, with_needs
from hetswarm.experiments.regulator import (
    derive_regulator,
    load_regulator,
    regulator_toml,
    training_thresholds,
)
from hetswarm.experiments.tidy import csv_table_text, episode_rows, finished, read_rows, rows_text
from hetswarm.experiments.validation_dir import ValidationDirectory
from hetswarm.experiments.validation_settings import (
    OLD_DEFAULTS,
    SETTINGS,
    TIMINGS,
    check_settings,
    controller_digest,
    experiment_seeds,
    reg_dict,
)
from hetswarm.io import json_bytes, npz_bytes
from hetswarm.model.regulator import Regulator, regulator_preset
from hetswarm.model.spawn import expected_redraws, whole_set_feasible
from hetswarm.model.task import Task
from hetswarm.sim.physics import CLI_ENGINES


class Validation:
    """One validation directory: its settings, the controller, the regulators, and the runner."""

    def __init__(
        self,
        ctrl: SavedController,
        out_dir,
        *,
        reps: int = 60,
        seed: int = 0,
        duration: float | None = None,
        regulator: str | None = None,
        model: str | None = None,
        sizes=None,
        echo: Callable[[str], None] = print,
        select: str | None = None,
        elite: str | None = None,
        engine: str = "kernel",
        workers: int | None = None,
    ):
        if ctrl.networks.n_groups != 2:
            raise UserError(
                f"the validation experiments need a 2-group controller; this one has {ctrl.networks.n_groups} groups"
            )
        self.training, self.main_label, self.main_reg = check_settings(
            ctrl.task,
            out_dir,
            reps=reps,
            seed=seed,
            duration=duration,
            regulator=regulator,
            model=model,
            sizes=sizes,
            engine=engine,
            workers=workers,
        )
        self.engine, self.workers = engine, workers  # what moves the robots; the mujoco engine's processes
        self.sizes = check_sizes(sizes)  # §8.5's swarm sizes, ascending
        self.ctrl, self.reps, self.seed, self.echo = ctrl, int(reps), int(seed), echo
        self.settings = {
            "controller_sha256": controller_digest(ctrl),
            "seed": self.seed,
            "reps": self.reps,
            "duration": self.training.duration,
            "regulator": {"label": self.main_label, **(reg_dict(self.main_reg) if self.main_reg else {})},
            "model": self.training.model,
            "sizes": list(self.sizes),
            "engine": CLI_ENGINES[engine],
        }
        if select is not None:  # recorded, not compared: another pick is refused by controller_sha256
            self.settings["select"] = select
        if elite is not None:  # the archive cell `--elite` picked (recorded, not compared, like select)
            self.settings["elite"] = elite
        self._check_manifest(out_dir)

    # ---- settings and resume -------------------------------------------------------------
    def _check_manifest(self, out_dir) -> None:
        """Verify the directory's files (and machine record), then that its settings are ours, if it holds any result."""
        self.dir = ValidationDirectory.prepare(out_dir)  # every file of the results goes through it
        self.out = self.dir.path
        old = self.dir.manifest
        if old is None:
            return
        diff = [k for k in SETTINGS if not isinstance(old, dict) or old.get(k, OLD_DEFAULTS.get(k)) != self.settings[k]]
        if diff and self.dir.result_files():
            raise UserError(
                f"{str(self.out)!r} holds a validation with other settings ({', '.join(diff)} differ); "
                "give the same settings to resume it, or another --out"
            )

    def write(self, rel: str, data: bytes) -> None:
        """Write OUT/rel atomically and record it in OUT/checksums.json (ValidationDirectory.write)."""
        self.dir.write(rel, data)

    def _write_manifest(self) -> None:
        controller = {k: self.ctrl.to_json()[k] for k in ("fitness", "run", "generation", "candidate", "task")}
        self.dir.write_manifest({**self.settings, "training": self.training.to_dict(), "controller": controller})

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
        return all(finished(rows, c, self.seeds(c)) for c in self.conditions(exp, regs))

    def conditions(self, exp: str, regs: dict) -> list[Condition]:
        """`exp`'s conditions at the training task, given the validation settings it takes (§8.5: sizes)."""
        spec = EXPERIMENTS[exp]
        return spec.conditions(self.training, regs, **{k: getattr(self, k) for k in spec.options})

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
            raise UserError(
                f"{exp} needs the derived regulator: run the ratios and regulator experiments first, "
                "or pass --regulator paper (or a regulator .toml file)"
            )
        released = "regulator" in self.training.fidelity
        regs = {self.main_label: main}
        if exp != "periods":  # the sweep uses the main regulator only
            derived = self.derived()
            if derived is not None:
                regs.setdefault("derived", derived)
            preset = "released" if released else "paper"  # the fixed regulator of the model's source
            regs.setdefault(preset, regulator_preset(preset))
        if released:  # the released code re-draws at every control period, whatever the regulator
            regs = {label: reg.with_period(self.training.robot.control_dt) for label, reg in regs.items()}
        return regs

    # ---- running -------------------------------------------------------------------------
    def run(self, only: str | None = None) -> Path:
        names = with_needs(parse_only(only), self.has)
        added = [n for n in names if n not in parse_only(only)]
        self.dir.begin("validate")  # half-written files swept; where the results are computed (hetswarm.machine)
        self._write_manifest()
        t = self.training
        self.echo(
            f"validating the {t.controller} controller ({self.ctrl.networks.n_groups} groups × {self.ctrl.networks.hidden} "
            f"hidden units) on fitness {t.fitness!r}, model {t.model}, {self.reps} repetitions per condition, "
            f"seed {self.seed}" + (f", engine {CLI_ENGINES[self.engine]}" if self.engine != "kernel" else "")
        )
        if added:
            self.echo(f"also running {', '.join(added)}: needed by the experiments asked for and not done yet")
        timings = self.dir.recorded_timings
        for name in names:
            start = time.perf_counter()
            self.echo(f"== {name} ({EXPERIMENTS[name].section}: {EXPERIMENTS[name].title})")
            self._ran = False  # set where episodes run: one found complete keeps the seconds it took
            getattr(self, f"_run_{name}", self._run_conditions)(name)
            if self._ran or name not in timings:
                timings[name] = round(time.perf_counter() - start, 2)
        self.write(TIMINGS, json_bytes(timings))
        return self.out

    def _task(self, cond: Condition) -> Task:
        """The training task (robot, fitness, controller, model, duration) in the condition's setting.

        Under the released spawn, a swarm it cannot place (N = 50 of §8.5: ≈ 1e13 whole-set redraws)
        is placed the paper's way; the episode rows record the model that ran.
        """
        t = self.training
        arena = t.arena if cond.arena == t.arena_name else cond.arena
        if t.fidelity.whole_set_spawn and not whole_set_feasible(cond.n_robots):
            t = t.with_model(t.fidelity.switched("spawn", to="paper"))
        return t.replace(arena=arena, n_robots=cond.n_robots, counts=cond.counts, r_dist=cond.r_dist)

    def _note_spawn(self, task: Task, cond: Condition) -> None:
        if task.model != self.training.model:
            self.echo(
                f"  note: {cond.name} places its {cond.n_robots} robots the paper's way (model {task.model}): "
                f"the released whole-set spawn would need ≈ {expected_redraws(cond.n_robots):.0e} redraws"
            )

    def _run_transfer(self, exp: str) -> None:
        from hetswarm.sim.physics import describe

        self._run_conditions(exp, lambda rows: transfer.summary(rows, describe()))

    def _run_conditions(self, exp: str, summarise=None) -> None:
        from hetswarm.sim.batch import run_batch

        spec = EXPERIMENTS[exp]
        regs = self.regulators(exp) if spec.uses_regulator else {}
        conds = self.conditions(exp, regs)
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
            start, self._ran = time.perf_counter(), True
            reg = regs[cond.regulator].with_period(cond.period) if cond.controller == "adaptive" else None
            task = self._task(cond)
            self._note_spawn(task, cond)
            engine = cond.engine or self.engine
            result = run_batch(
                task, self.ctrl.networks, self.ctrl.genome, seeds, regulator=reg, engine=engine, workers=self.workers
            )
            done += episode_rows(cond, task.duration, seeds, result, task.fitness, task.model, CLI_ENGINES[engine])
            self._write_rows(exp, done + [r for r in rows if r["condition"] not in {c.name for c in conds[: i + 1]}])
            self.echo(
                f"  [{i + 1}/{len(conds)}] {cond.name}: fitness {result.fitness.mean():.3f} "
                f"({len(seeds)} episodes, {time.perf_counter() - start:.1f} s)"
            )
        self._write_rows(exp, done)
        self._summarise(exp, (summarise or getattr(summaries, exp))(done))

    def _write_rows(self, exp: str, rows: list[dict]) -> None:
        self.write(f"{exp}/episodes.csv", rows_text(rows).encode("utf-8"))

    def _summarise(self, exp: str, summary) -> None:
        md = f"# {EXPERIMENTS[exp].title} ({EXPERIMENTS[exp].section})\n\n{summary.markdown}"
        self.dir.write_files(
            {
                f"{exp}/summary.csv": csv_table_text(summary.header, summary.body).encode("utf-8"),
                f"{exp}/summary.md": md.encode("utf-8"),
            },
        )
        for line in summary.markdown.splitlines():
            if line.startswith("|"):
                self.echo("  " + line)

    def _run_retest(self, exp: str) -> None:
        from hetswarm.sim.batch import run_batch

        cond = self.conditions(exp, {})[0]
        seeds = self.seeds(cond)[:1]  # §8.1: one episode
        (self.out / exp).mkdir(exist_ok=True)
        trace_path = self.path(exp, "trace.npz")
        rows = finished(read_rows(self.path(exp)), cond, seeds)
        if rows is None or not trace_path.is_file():
            self._ran = True
            task = self._task(cond)
            result = run_batch(
                task, self.ctrl.networks, self.ctrl.genome, seeds, trace=True, engine=self.engine, workers=self.workers
            )
            self.write(f"{exp}/trace.npz", npz_bytes(**result.trace))  # as sim.batch.save_trace writes it
            rows = episode_rows(cond, task.duration, seeds, result, task.fitness, task.model, CLI_ENGINES[self.engine])
            self._write_rows(exp, rows)
            self.echo(f"  trace {trace_path}")
        else:
            self.echo("  done earlier, skipped")
        self._summarise(exp, summaries.retest(rows))  # its replay and video: hetswarm.studies.validation

    def _run_regulator(self, exp: str) -> None:
        rows = read_rows(self.path("ratios"))
        if not rows:
            raise UserError(
                f"the regulator is derived from the ratio results, and {str(self.path('ratios'))!r} has none"
            )
        table = summaries.ratios(rows).facts
        thresholds = training_thresholds(self.training.arena)
        reg, picks = derive_regulator(table["means"], table["counts"], thresholds)
        (self.out / exp).mkdir(exist_ok=True)
        comment = f"derived from this validation's ratios/episodes.csv by the rule of SPEC §8.3 (seed {self.seed}, {self.reps} reps)"
        self.write(f"{exp}/regulator.toml", regulator_toml(reg, comment).encode("utf-8"))
        summary = summaries.regulator_summary(reg, picks, table["labels"])
        self._summarise(exp, summary)

    def _run_aggregate(self, exp: str) -> None:
        (self.out / exp).mkdir(exist_ok=True)
        self._summarise(
            exp, summaries.aggregate(read_rows(self.path("scalability")), read_rows(self.path("robustness")))
        )


def run_validation(ctrl: SavedController, out_dir, *, only: str | None = None, echo=print, **settings) -> Path:
    """Run the experiments named in `only` (all by default) and the ones they need; returns `out_dir`.
    `settings`: `Validation`'s (reps, seed, duration, regulator, model, sizes, select, elite, engine, workers).

    Results only: `hetswarm validate` then draws the figures, replay and video
    (hetswarm.studies.validation.draw_validation).
    """
    parse_only(only)  # unknown names fail before anything is written
    return Validation(ctrl, out_dir, echo=echo, **settings).run(only)
