"""The ablation's page: OUT/ablation.md and a self-contained OUT/ablation.html (docs/fidelity.md)."""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

from hetswarm.experiments.ablation import FINDINGS, table_markdown
from hetswarm.experiments.study_dirs import AblationDirectory
from hetswarm.model.fidelity import ASPECTS

TITLE = "Fidelity ablation: the paper's model against the authors' released code, aspect by aspect"


def ablation_markdown(rows: list[dict], settings: dict) -> str:
    text = (
        f"# {TITLE}\n\n"
        f"Generated {_dt.datetime.now(_dt.UTC):%Y-%m-%d %H:%M} UTC by `hetswarm ablate` at scale "
        f"`{settings.get('scale')}`, validation seed {settings.get('seed')}, validating the "
        f"`{settings.get('select')}` pick. Every variant evolves from the same seeds; each row links to its own "
        "report. The aspects (docs/fidelity.md): " + ", ".join(f"`{a}`" for a in ASPECTS) + ".\n\n"
        "Differences are adaptive − fixed 1:1 with the variant's main regulator (Welch's t-test; the aggregate's "
        "p is Bonferroni-corrected × 6); specialisation compares group 0 and group 1 over the 10:10 episodes at "
        "r_dist 1 (paired t-tests); the re-tests are fresh episodes of the training task, the same for every "
        "candidate (`--select`; their count in brackets). "
        "A verdict uses the rule of docs/validation.md for that finding.\n\n"
    )
    if settings.get("seeds"):
        return text + _seeds_part(rows, settings)
    text += table_markdown(rows)
    text += (
        "\nA finding that holds under the paper's model but not under one aspect's variant moves with that "
        "difference. `paper` and `paper+regulator` evolve the very same controller (the regulator acts in "
        "validation only), so what differs between their rows is the regulator's doing alone. Each row is one "
        "evolution seed: a verdict near its threshold can change with the seed (`seed` in the TOML, "
        "`evolve --seed`), so read a single flip as a lead, not a result; `ablate --seeds N` runs every variant over "
        "N evolution seeds (docs/replication.md).\n\n"
        "Findings followed: " + "; ".join(f"`{k}`: {v}" for k, v in FINDINGS.items()) + ".\n"
    )
    return text


def _seeds_part(rows: list[dict], settings: dict) -> str:
    from hetswarm.experiments.ablation import seeds_table_markdown

    return (
        f"Every variant ran over the evolution seeds {', '.join(map(str, settings['seeds']))} (`--seeds`): "
        "each row links to the variant's replication page, whose seed directories are whole `reproduce` runs. "
        "Effects are random-effects means over the seeds (DerSimonian–Laird, Hartung–Knapp 95 % interval; "
        "docs/replication.md), I² the share of their spread that lies between seeds; a finding reads "
        "'holds in k of n' seeds, fragile when the seeds disagree.\n\n"
        + seeds_table_markdown(rows)
        + "\nA difference between two variants means something only where it is larger than the spread between "
        "seeds of one variant: overlapping pooled intervals, or a finding fragile under both, is no evidence "
        "that the aspect moves it.\n"
    )


def write_ablation_report(out: AblationDirectory | Path, rows: list[dict], settings: dict) -> Path:
    """Write the table's numbers (ablation.json), its Markdown and its HTML page, each checksummed,
    through the ablation directory `out` (a path is taken as one)."""
    from hetswarm.report.page import wide_page

    out = out if isinstance(out, AblationDirectory) else AblationDirectory(out, settings)
    md = ablation_markdown(rows, settings)
    page = wide_page(md, out.path, TITLE)  # the report's page shell, its own title first and wider: wide tables
    pages = dict(zip(AblationDirectory.PAGES, (md.encode("utf-8"), page.encode("utf-8"))))
    out.write_table({"settings": settings, "variants": rows}, pages)
    return out.path / "ablation.html"
