"""The fidelity ablation (docs/fidelity.md): which difference from the released code moves which finding.

`hetswarm ablate` evolves and validates one `reproduce` run directory per model variant (the
paper's model, each aspect alone switched to the released code's, and all of them together), all
from the same seeds, then tabulates per variant the numbers the paper's findings rest on, each
finding marked holds / partly / does not hold (hetswarm.experiments.findings).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as _scipy

from hetswarm.errors import UserError
from hetswarm.experiments import summaries
from hetswarm.experiments.findings import FAILS, HOLDS, PARTLY, findings
from hetswarm.experiments.stats import ALPHA, fmt_p
from hetswarm.experiments.study_dirs import ReplicationDirectory
from hetswarm.experiments.tidy import column
from hetswarm.experiments.validation_dir import ValidatedRun
from hetswarm.model.fidelity import ASPECTS, Model

# the findings the ablation follows, by key (regulator-specific ones take the variant's main regulator)
FINDINGS = {
    "adaptive_training": "Adaptive beats fixed 1:1 at the training configuration",
    "aggregate": "Adaptive beats fixed 1:1 over the 6 scalability and robustness conditions (Bonferroni)",
    "specialisation": "The two sub-groups behave differently (group order and light, paired)",
    "mixed_far": "Mixed ratios are best far from the source (r_dist ≥ 0.5)",
    "falls_with_distance": "Fitness falls with the spawn distance",
    "scalability": "Adaptive beats fixed 1:1 at every swarm size",
    "robustness": "Adaptive tends to beat fixed 1:1 in every new arena",
    "fixed_rises": "The fixed controller's fitness rises with the swarm size",
}


def parse_aspects(text: str | None) -> tuple[str, ...]:
    """`--aspects a,b` → the aspects in ASPECTS order (all six when None); one line if one is unknown."""
    if text is None:
        return ASPECTS
    names = [n.strip() for n in str(text).split(",") if n.strip()]
    bad = [n for n in names if n not in ASPECTS]
    if bad or not names or len(set(names)) != len(names):
        what = f"unknown aspect {bad[0]!r}" if bad else "an aspect named twice" if names else "no aspect"
        raise UserError(f"--aspects has {what}; valid: {', '.join(ASPECTS)}")
    return tuple(a for a in ASPECTS if a in names)


def variants(aspects=ASPECTS) -> list[str]:
    """The models an ablation runs: the paper's, each aspect alone, and all of `aspects` together."""
    out = ["paper", *(Model(frozenset({a})).name for a in aspects)]
    together = Model(frozenset(aspects)).name
    return out if together in out else out + [together]


def _adaptive_key(facts: dict, label: str) -> str | None:
    return next((k for k in facts if k.startswith(f"adaptive ({label},")), None)


def _paired(a: np.ndarray, b: np.ndarray) -> float:
    return float(_scipy.ttest_rel(a, b).pvalue) if a.size > 1 and np.ptp(a - b) > 0 else 1.0


def variant_row(study: ValidatedRun, model: str) -> dict:
    """One variant's numbers and verdicts from its run directory and validation (opened, so verified, once)."""
    val = study.validation
    label = val.regulator_label
    row: dict = {"model": model, "regulator": label, "report": f"{model}/report.html"}
    row["best_training_fitness"] = study.runs.best.fitness
    adaptive = summaries.adaptive(val.rows("adaptive")).facts
    fixed, key = adaptive.get("10:10"), _adaptive_key(adaptive, label)
    if fixed and key:
        row.update(
            fixed_mean=fixed["mean"],
            fixed_sd=fixed["sd"],
            adaptive_mean=adaptive[key]["mean"],
            adaptive_diff=adaptive[key]["mean"] - fixed["mean"],
            adaptive_p=adaptive[key]["p"],
        )
    scal, rob = val.rows("scalability"), val.rows("robustness")
    if scal and rob:
        agg = summaries.aggregate(scal, rob).facts.get(label)
        if agg:
            row.update(aggregate_diff=agg["adaptive"][0] - agg["fixed"][0], aggregate_p=agg["p_bonferroni"])
    ratios = val.rows("ratios")
    if ratios:
        cells = {c: column(ratios, c, r_dist=1.0, counts="10:10") for c in ("order_g0", "order_g1")}
        cells |= {c: column(ratios, c, r_dist=1.0, counts="10:10") for c in ("fitness_g0", "fitness_g1")}
        row.update(
            order_g0=float(cells["order_g0"].mean()),
            order_g1=float(cells["order_g1"].mean()),
            order_p=_paired(cells["order_g0"], cells["order_g1"]),
            light_g0=float(cells["fitness_g0"].mean()),
            light_g1=float(cells["fitness_g1"].mean()),
            light_p=_paired(cells["fitness_g0"], cells["fitness_g1"]),
        )
        facts = summaries.ratios(ratios).facts
        row["best_ratio_far"] = {
            f"{r:g}": facts["labels"][facts["flags"][r].index("best")] for r in facts["r_dists"] if r >= 0.5
        }
    sel = val.selection
    if sel is not None:
        for name, pick in (("training", sel.training_pick), ("reeval", sel.reeval_pick)):
            r = sel.row(pick)
            row[f"retest_{name}"] = [r["retest_mean"], r["retest_sd"], r["n"]]
        row["validated"] = val.manifest.get("select", "training")
    verdicts = {}
    for f in findings(val):
        key = f.get("key", "")
        generic, _, reg = key.partition(":")
        if generic in FINDINGS and (not reg or reg == label):
            verdicts[generic] = f["verdict"]
    if "adaptive_p" in row:  # the main regulator only (findings' own verdict counts every regulator)
        ok = row["adaptive_diff"] > 0 and row["adaptive_p"] < ALPHA
        verdicts["adaptive_training"] = HOLDS if ok else FAILS
    row["verdicts"] = verdicts
    return row


def _num(value, digits=3) -> str:
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.{digits}f}"


def _mark(verdict: str | None) -> str:
    return {HOLDS: "✔ holds", PARTLY: "◐ partly", FAILS: "✘ does not hold"}.get(verdict, "–")


def table_markdown(rows: list[dict]) -> str:
    """The ablation table (one row per variant) and the findings × variants verdicts, as Markdown."""
    from hetswarm.experiments.tidy import markdown_table

    body = []
    for r in rows:
        v = r["verdicts"]
        retest = " / ".join(
            f"{r[k][0]:.3f} ± {r[k][1]:.3f} ({r[k][2]})" if k in r else "–"
            for k in ("retest_training", "retest_reeval")
        )
        far = ", ".join(f"{k}: {x}" for k, x in r.get("best_ratio_far", {}).items()) or "–"
        body.append(
            [
                f"[{r['model']}]({r['report']})",
                _num(r.get("best_training_fitness")),
                f"{_num(r.get('fixed_mean'))} ± {_num(r.get('fixed_sd'))}",
                f"{r.get('adaptive_diff', math.nan):+.3f} (p {fmt_p(r.get('adaptive_p', math.nan))}) "
                f"{_mark(v.get('adaptive_training'))}",
                f"{r.get('aggregate_diff', math.nan):+.3f} (p×6 {fmt_p(r.get('aggregate_p', math.nan))}) "
                f"{_mark(v.get('aggregate'))}",
                f"order {_num(r.get('order_g0'))} / {_num(r.get('order_g1'))} (p {fmt_p(r.get('order_p', math.nan))}); "
                f"light {_num(r.get('light_g0'))} / {_num(r.get('light_g1'))} (p {fmt_p(r.get('light_p', math.nan))}) "
                f"{_mark(v.get('specialisation'))}",
                f"{far} {_mark(v.get('mixed_far'))}",
                retest,
            ]
        )
    header = [
        "variant (its report)",
        "best training fitness",
        "fixed 10:10 at training",
        "adaptive − fixed there",
        "aggregate of 6: adaptive − fixed",
        "specialisation g0 / g1 at 10:10",
        "best ratio, r_dist ≥ 0.5",
        "re-test (episodes): training pick / reeval pick",
    ]
    text = markdown_table(header, body)
    names = [r["model"] for r in rows]
    verdict_rows = [[claim, *(_mark(r["verdicts"].get(key)) for r in rows)] for key, claim in FINDINGS.items()]
    text += "\n" + markdown_table(["finding", *names], verdict_rows)
    return text


def holds_under(rows: list[dict]) -> dict[str, str]:
    """Per finding key, 'holds under: …; partly under: …' over the variants (for each variant's report)."""
    out = {}
    for key in FINDINGS:
        held = [r["model"] for r in rows if r["verdicts"].get(key) == HOLDS]
        partly = [r["model"] for r in rows if r["verdicts"].get(key) == PARTLY]
        text = f"holds under: {', '.join(held) or 'none'}"
        out[key] = text + (f"; partly under: {', '.join(partly)}" if partly else "")
    return out


# `ablate --seeds`: each variant is a replication directory (OUT/<model>/seed-<s>), and the
# table shows per variant "holds in k of n" and the pooled effects, so that a difference between
# variants is read against the spread between seeds (docs/replication.md)
SEED_EFFECTS = {
    "adaptive_training": "adaptive − fixed at training",
    "aggregate": "aggregate of 6: adaptive − fixed",
    "order_g0_g1": "group order, green − red",
    "light_g0_g1": "group light, green − red",
    "mixed_far": "best mixed − better extreme, r_dist 1",
}


def replication_row(replication: ReplicationDirectory, model: str) -> dict:
    """One variant's replication (its replication.json, opened): per finding k of n and a verdict over the
    seeds (holds when it holds for every seed, does not hold for none, partly otherwise); pooled effects."""
    data = replication.table
    found = data["summary"]["findings"]
    verdicts = {
        k: HOLDS if f["holds"] == f["n"] else FAILS if f["holds"] == 0 else PARTLY
        for k, f in found.items()
        if k in FINDINGS and f["n"]
    }
    return {
        "model": model,
        "report": f"{model}/replication.html",
        "seeds": [r["seed"] for r in data["seeds"]],
        "verdicts": verdicts,
        "holds": {k: [f["holds"], f["n"], f["fragile"]] for k, f in found.items()},
        "pooled": {k: data["summary"]["pooled"][k] for k in SEED_EFFECTS if k in data["summary"]["pooled"]},
    }


def _pooled_cell(p: dict | None) -> str:
    if not p or not math.isfinite(p.get("mean", math.nan)):
        return "–"
    i2 = f", I² {100 * p['i2']:.0f} %" if math.isfinite(p.get("i2", math.nan)) else ""
    return f"{p['mean']:+.3f} [{p['low']:+.3f}, {p['high']:+.3f}]{i2}"


def seeds_table_markdown(rows: list[dict]) -> str:
    """`ablate --seeds`: pooled effects per variant, then findings × variants as 'k of n' (fragile marked)."""
    from hetswarm.experiments.tidy import markdown_table

    body = [[f"[{r['model']}]({r['report']})", *(_pooled_cell(r["pooled"].get(k)) for k in SEED_EFFECTS)] for r in rows]
    text = markdown_table(["variant (its replication)", *SEED_EFFECTS.values()], body)

    def cell(r, key):
        h = r["holds"].get(key)
        return "–" if not h else f"{h[0]} of {h[1]}" + (" (fragile)" if h[2] else "")

    verdict_rows = [[claim, *(cell(r, key) for r in rows)] for key, claim in FINDINGS.items()]
    return text + "\n" + markdown_table(["finding: holds in", *(r["model"] for r in rows)], verdict_rows)
