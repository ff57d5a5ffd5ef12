"""A reproduction (`hetswarm reproduce`, SPEC §7–§10): one run directory evolved, validated and reported.

`Reproduction.plan` checks every setting of every stage before the evolution writes anything
(docs/reliability.md); `run` then does the stages, each of which resumes: evolve (RUNS_DIR/runs),
select and validate (RUNS_DIR/validation), report (RUNS_DIR/report.md, report.html). A replication
seed and an ablation variant are each one reproduction (hetswarm.studies.replication, .ablation).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from hetswarm.config import ExperimentConfig
from hetswarm.errors import UserError
from hetswarm.evolve.dask_watch import DEFAULT_TIMEOUT

SCALES = ("smoke", "quick", "paper")


def check_scale(scale: str) -> None:
    if scale not in SCALES:
        raise UserError(f"unknown scale {scale!r}; valid: {', '.join(SCALES)}")


def _quiet(_: str) -> None:
    return None


@dataclass(frozen=True)
class Reproduction:
    """A checked plan of one run directory's stages: `config` evolved into `target`, validated at the
    scale's validation settings (hetswarm.experiments.scales) with seed `seed`, the `select` pick
    re-tested on `reeval_reps` episodes per candidate, the scalability experiment at `sizes`."""

    config: ExperimentConfig
    target: Path
    scale: str
    seed: int
    select: str
    reeval_reps: int
    sizes: tuple[int, ...] | None = None

    @classmethod
    def plan(
        cls,
        config: ExperimentConfig,
        target,
        scale: str,
        *,
        seed: int = 0,
        select: str = "training",
        reeval_reps: int | None = None,
        sizes=None,
    ) -> Reproduction:
        """Every setting of every stage checked, nothing written; `reeval_reps` None is the scale's."""
        from hetswarm.evolve.directory import RunDirectory
        from hetswarm.experiments import selection
        from hetswarm.experiments.scales import validation_scale
        from hetswarm.experiments.validation_settings import check_resumable, check_settings

        check_scale(scale)
        target = Path(target)
        selection.check_select(select)
        vscale = validation_scale(scale)
        training, label, reg = check_settings(
            config.to_task(), target / "validation", reps=vscale.reps, seed=seed, duration=vscale.duration, sizes=sizes
        )
        RunDirectory.prepare(target, config)
        check_resumable(target / "validation", training, vscale.reps, seed, label, reg, sizes)
        reeval_reps = vscale.reeval_reps if reeval_reps is None else reeval_reps
        selection.check_settings(
            config.to_task(), target / "validation", reps=reeval_reps, seed=seed, duration=vscale.duration
        )
        return cls(config, target, scale, seed, select, reeval_reps, sizes)

    def run(
        self,
        *,
        echo=print,
        quiet: bool = False,
        dask: str | None = None,
        dask_timeout: float = DEFAULT_TIMEOUT,
        prefix: str = "",
    ) -> None:
        """The stages: evolve, select and validate, report. `echo` gets one line per stage, and the
        stages' own progress lines unless `quiet`; `prefix` goes before the stage lines; `dask` and
        `dask_timeout` are the evolution's (docs/reliability.md, "Dask faults")."""
        from hetswarm.evolve import run_experiment
        from hetswarm.evolve.directory import RunDirectory
        from hetswarm.experiments.scales import validation_scale
        from hetswarm.report.report import report_directory
        from hetswarm.studies.validation import reading_run, select_controller, validate_and_draw, writing_validation

        config, target = self.config, self.target
        vscale = validation_scale(self.scale)
        start = time.perf_counter()
        detail = _quiet if quiet else echo
        echo(
            f"{prefix}[1/3] evolution ({self.scale}: {config.runs} run(s) × {config.optimiser.generations} "
            f"generations, model {config.to_task().model}) → {target}"
        )
        run_experiment(config, target, dask=dask, quiet=quiet, dask_timeout=dask_timeout)
        t_evolve = time.perf_counter() - start
        echo(f"{prefix}[2/3] validation ({vscale.reps} repetitions per condition) after {t_evolve:.0f} s")
        settings = {"reps": vscale.reps, "seed": self.seed, "duration": vscale.duration, "sizes": self.sizes}
        with reading_run(target, "validate"):
            runs = RunDirectory.open(target)
            with writing_validation(runs.best, target / "validation", "validate", settings):
                picked = select_controller(
                    runs,
                    target / "validation",
                    select=self.select,
                    reeval_reps=self.reeval_reps,
                    echo=detail,
                    **settings,
                )
                validate_and_draw(picked, target / "validation", echo=detail, select=self.select, **settings)
        t_validate = time.perf_counter() - start - t_evolve
        echo(
            f"{prefix}[3/3] report after {time.perf_counter() - start:.0f} s "
            f"(evolution {t_evolve:.0f} s, validation {t_validate:.0f} s)"
        )
        report_directory(target)
