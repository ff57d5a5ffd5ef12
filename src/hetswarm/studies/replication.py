"""A replication (`hetswarm replicate`, docs/replication.md): one reproduction per evolution seed,
then every finding's verdict per seed and its effect with intervals, pooled across the seeds.

OUT/seed-<s> is exactly the run directory `reproduce --evolution-seed s` writes (same stages, same
resume, its own report); the validation seed is one for all, so the seeds differ only in evolution.
OUT/replicate.json records the settings (a resume must match them); the tables are
hetswarm.experiments.replication's, the pages hetswarm.report.replication's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hetswarm.studies.reproduction import Reproduction


def replication_settings(scale: str, model: str, seeds, seed: int, select: str) -> dict:
    """What a replication directory is made with (OUT/replicate.json): a resume must match it."""
    return {"scale": scale, "model": model, "seeds": list(seeds), "seed": seed, "select": select}


@dataclass(frozen=True)
class Replication:
    """A checked plan: the replication directory `target`, its `settings` (replication_settings) and
    one Reproduction per evolution seed, in the settings' order."""

    target: Path
    settings: dict
    seeds: dict[int, Reproduction]

    @classmethod
    def plan(cls, target, settings: dict, reeval_reps: int | None = None) -> Replication:
        """Every setting of every seed's stages checked before anything is written."""
        from hetswarm.config import load_config
        from hetswarm.experiments.study_dirs import ReplicationDirectory
        from hetswarm.io import writable_dir

        target = Path(target)
        writable_dir(target)
        configs = {
            s: load_config(settings["scale"], {"model.name": settings["model"], "seed": s}) for s in settings["seeds"]
        }
        ReplicationDirectory.prepare(target, settings)
        seeds = {
            s: Reproduction.plan(
                configs[s],
                ReplicationDirectory.seed_path(target, s),
                settings["scale"],
                seed=settings["seed"],
                select=settings["select"],
                reeval_reps=reeval_reps,
            )
            for s in settings["seeds"]
        }
        return cls(target, settings, seeds)

    def run(self, *, echo=print, prefix: str = "", **stages) -> Path:
        """Record the settings, run (or resume) each seed's reproduction, then write the replication's
        tables and pages (`write`); returns the HTML page. `stages`: Reproduction.run's quiet, dask, dask_timeout."""
        from hetswarm.experiments.study_dirs import ReplicationDirectory

        ReplicationDirectory(self.target, self.settings).write_settings()
        for i, (s, study) in enumerate(self.seeds.items()):
            echo(f"{prefix}== evolution seed {s} ({i + 1}/{len(self.seeds)})")
            study.run(echo=echo, prefix=prefix + "  ", **stages)
        return self.write()

    def write(self) -> Path:
        """OUT/replication.json, .md, .html and the forest plot from the seeds' validations, then each
        seed's report again, now with "holds in k of n" per finding. Returns the HTML page."""
        from hetswarm.experiments.replication import seed_record, summarise
        from hetswarm.experiments.study_dirs import ReplicationDirectory
        from hetswarm.report.replication import write_replication_report
        from hetswarm.report.report import report_directory

        out = ReplicationDirectory(self.target, self.settings)
        records = [seed_record(out.seed(s), s) for s in self.seeds]
        page = write_replication_report(out, records, summarise(records), self.settings)
        for study in self.seeds.values():
            report_directory(study.target)
        return page
