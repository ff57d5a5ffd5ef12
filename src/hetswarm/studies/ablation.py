"""A fidelity ablation (`hetswarm ablate`, docs/fidelity.md): one study per model variant, then the table.

Each variant is a Reproduction in OUT/<model> (or, with several evolution seeds, a Replication
there: OUT/<model>/seed-<s>), all from the same seeds and all checked before anything is written;
the table's rows are hetswarm.experiments.ablation's, its pages hetswarm.report.ablation's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hetswarm.studies.replication import Replication, replication_settings
from hetswarm.studies.reproduction import Reproduction


@dataclass(frozen=True)
class Ablation:
    """A checked plan: the ablation directory `target`, and per model variant (in order) its study,
    a Reproduction, or a Replication when `seeds` (the evolution seeds of every variant) is given."""

    target: Path
    variants: dict[str, Reproduction | Replication]
    settings: dict  # scale, seed, select (and seeds): what the table says it was made with

    @classmethod
    def plan(
        cls,
        target,
        names,
        scale: str,
        *,
        seed: int = 0,
        select: str = "training",
        reeval_reps: int | None = None,
        seeds: tuple[int, ...] | None = None,
    ) -> Ablation:
        from hetswarm.config import load_config
        from hetswarm.experiments.study_dirs import AblationDirectory

        target = Path(target)
        settings = {"scale": scale, "seed": seed, "select": select}
        if seeds is not None:
            variants = {
                m: Replication.plan(
                    AblationDirectory.variant_path(target, m),
                    replication_settings(scale, m, seeds, seed, select),
                    reeval_reps,
                )
                for m in names
            }
            return cls(target, variants, settings | {"seeds": list(seeds)})
        configs = {m: load_config(scale, {"model.name": m}) for m in names}  # every config before any check
        variants = {
            m: Reproduction.plan(
                configs[m],
                AblationDirectory.variant_path(target, m),
                scale,
                seed=seed,
                select=select,
                reeval_reps=reeval_reps,
            )
            for m in names
        }
        return cls(target, variants, settings)

    @property
    def replicated(self) -> bool:
        return "seeds" in self.settings

    def run(self, *, echo=print, **stages) -> Path:
        """Run (or resume) every variant's study, then write the table (`write`); returns its HTML page.
        `stages`: Reproduction.run's quiet, dask, dask_timeout."""
        for i, (m, study) in enumerate(self.variants.items()):
            seeds = f", evolution seeds {', '.join(map(str, self.settings['seeds']))}" if self.replicated else ""
            echo(f"== variant {i + 1}/{len(self.variants)}: model {m}{seeds}")
            study.run(echo=echo, prefix="  ", **stages)
        return self.write()

    def write(self) -> Path:
        """OUT/ablation.json, .md and .html from the variants' validations (or replications); without
        seeds, each variant's report again, now with a "holds under" line per finding."""
        from hetswarm.experiments.ablation import replication_row, variant_row
        from hetswarm.experiments.study_dirs import AblationDirectory
        from hetswarm.report.ablation import write_ablation_report
        from hetswarm.report.report import report_directory

        out = AblationDirectory(self.target, self.settings)
        if self.replicated:
            rows = [replication_row(out.replication(m), m) for m in self.variants]
        else:
            rows = [variant_row(out.variant(m), m) for m in self.variants]
        page = write_ablation_report(out, rows, self.settings)
        if not self.replicated:
            for study in self.variants.values():
                report_directory(study.target)
        return page
