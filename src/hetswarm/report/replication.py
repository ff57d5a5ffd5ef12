"""The replication's page: OUT/replication.md, a self-contained OUT/replication.html, OUT/replication.json,
and the forest plot OUT/figures/forest.png/.pdf (docs/replication.md)."""

from __future__ import annotations

import datetime as _dt
import math
from pathlib import Path

from hetswarm.experiments.replication import CLAIMS, EFFECT_OF, EFFECTS
from hetswarm.experiments.stats import fmt_p
from hetswarm.experiments.study_dirs import ReplicationDirectory
from hetswarm.experiments.tidy import markdown_table

FIGURE = ReplicationDirectory.FIGURE
TITLE = "Replication: the paper's findings across evolution seeds"
MARK = {"holds": "✔", "similar": "✔", "partly": "◐", "does not hold": "✘", "differs": "✘"}


def interval_text(e: dict | None, digits: int = 3) -> str:
    """An estimate or a pooled mean (`estimate` or `mean`) with its interval: +0.012 [-0.020, +0.045]."""
    if not e or not math.isfinite(e.get("estimate", e.get("mean", math.nan))):
        return "–"
    m = e.get("estimate", e.get("mean"))
    return f"{m:+.{digits}f} [{e['low']:+.{digits}f}, {e['high']:+.{digits}f}]"


def findings_table(records: list[dict], summary: dict) -> str:
    """Findings × seeds: each seed's verdict, 'holds in k of n', fragile."""
    body = []
    for key, f in summary["findings"].items():
        marks = [MARK.get(v, "–") if v else "–" for v in f["verdicts"]]
        label = "**fragile**" if f["fragile"] else "stable"
        body.append([f"{CLAIMS[key]} (`{key}`)", *marks, f["text"], label])
    return markdown_table(["finding", *(f"seed {r['seed']}" for r in records), "holds in", "across seeds"], body)


def effects_table(records: list[dict], summary: dict) -> str:
    """Effects × seeds: each seed's estimate [95 % CI], the pooled mean [CI], τ², I², the paper's value."""
    body = []
    for key, p in summary["pooled"].items():
        what, paper_value = EFFECTS[key]
        pooled = interval_text(p)
        body.append(
            [
                what,
                *(interval_text(r["effects"].get(key)) for r in records),
                f"**{pooled}**",
                f"{p['tau2']:.2g}" if math.isfinite(p["tau2"]) else "–",
                f"{100 * p['i2']:.0f} %" if math.isfinite(p["i2"]) else "–",
                f"{paper_value:+.2f}" if paper_value is not None else "–",
            ]
        )
    head = ["effect", *(f"seed {r['seed']}" for r in records), "pooled (random effects)", "τ²", "I²", "paper"]
    return markdown_table(head, body)


def replication_markdown(records: list[dict], summary: dict, settings: dict, figure: str | None) -> str:
    seeds = ", ".join(str(r["seed"]) for r in records)
    links = ", ".join(f"[seed {r['seed']}]({r['report']})" for r in records)
    text = (
        f"# {TITLE}\n\n"
        f"Generated {_dt.datetime.now(_dt.UTC):%Y-%m-%d %H:%M} UTC by `hetswarm replicate` at scale "
        f"`{settings['scale']}`, model `{settings['model']}`, evolution seeds {seeds}, validation seed "
        f"{settings['seed']} (the same validation episodes for every seed). Each seed is one whole `reproduce` "
        f"run directory with its own report: {links}.\n\n"
        "## Findings, seed by seed\n\n"
        "Each verdict uses the rule of docs/validation.md for that finding on that seed's validation (✔ holds, "
        "◐ partly, ✘ does not hold). A finding whose verdicts differ between seeds is **fragile**: one seed's "
        "report would have told another story.\n\n"
    )
    text += findings_table(records, summary)
    text += (
        "\n## Effects, with their uncertainty\n\n"
        "Per seed: the estimate and its 95 % interval over that seed's validation repetitions — adaptive − "
        "fixed 1:1 fitness with Welch's interval (the paper's conditions, each arm its own episodes; the "
        "aggregate pools the scalability and robustness episodes as §8.7 does), the group differences green − "
        "red with the paired t interval over the 10:10 episodes at r_dist 1. Pooled: the DerSimonian–Laird "
        "random-effects mean over the seeds with the Hartung–Knapp interval (t with k − 1 df); τ² is the "
        "between-seed variance, I² the share of the spread that is between seeds rather than within. Random "
        "effects because the seeds are a sample of the evolution's randomness: the pooled interval covers "
        "where the effect of another seed's controller may fall, not one controller's noise.\n\n"
    )
    text += effects_table(records, summary)
    text += "\nEffects each finding rests on: " + "; ".join(
        f"`{k}`: " + ", ".join(f"`{e}`" for e in v) for k, v in EFFECT_OF.items()
    )
    text += (
        ". `mixed_far` is the best mixed cell minus the better extreme at r_dist 1, each chosen on the same "
        "data, so it leans optimistic. The group labels are symmetric in training (10:10, one genome block "
        "each): which group aligns more can flip from seed to seed, so a pooled green − red near 0 with a large "
        "I² means the roles swap, not that they vanish.\n\n"
    )
    far = [
        [f"seed {r['seed']}", ", ".join(f"{k}: {x}" for k, x in r.get("best_ratio_far", {}).items()) or "–"]
        for r in records
    ]
    text += "Best ratio per r_dist ≥ 0.5 (the paper: 0.5: 15:5, 0.75: 10:10, 1: 10:10, 1.25: 10:10):\n\n"
    text += markdown_table(["seed", "best ratio by r_dist"], far)
    training = [
        [
            f"seed {r['seed']}",
            f"{r['best_training_fitness']:.3f}",
            f"{fmt_p(r.get('adaptive_p', math.nan))}",
            r["regulator"],
        ]
        for r in records
    ]
    text += "\n" + markdown_table(
        ["seed", "best training fitness", "p, adaptive vs fixed at training (Student, §8)", "regulator"], training
    )
    if figure:
        text += (
            f"\n## Forest plot\n\n![Forest plot]({figure})\n\n"
            "Squares: each seed's estimate and 95 % interval; diamond: the random-effects mean and its interval; "
            "dashed line: the paper's difference (SPEC §10), where it reports one.\n"
        )
    return text


def write_replication_report(
    out: ReplicationDirectory | Path, records: list[dict], summary: dict, settings: dict
) -> Path:
    """Write the forest plot, replication.json, .md and .html (each checksummed) through the replication
    directory `out` (a path is taken as one); return the HTML page."""
    from hetswarm.report.forest import forest_figure
    from hetswarm.report.page import wide_page

    out = out if isinstance(out, ReplicationDirectory) else ReplicationDirectory(out, settings)
    figure = None
    if summary["pooled"]:
        with out.writing_figure():
            forest_figure(records, summary["pooled"], out.path / FIGURE)
        figure = f"{FIGURE}.png"
    md = replication_markdown(records, summary, settings, figure)
    page = wide_page(md, out.path, TITLE)  # the report's page shell, its own title first and wider: wide tables
    pages = dict(zip(ReplicationDirectory.PAGES, (md.encode("utf-8"), page.encode("utf-8"))))
    out.write_table({"settings": settings, "seeds": records, "summary": summary}, pages)
    return out.path / "replication.html"
