"""The verdict at the paper's scale, for docs/findings.md: every number read from docs/results/.

    python examples/verdict.py export --source DIR     # copy the studies' small files into docs/results/
    python examples/verdict.py render                  # docs/findings.md and its figures from docs/results/

`export` copies each study under DIR (the folder the commands ran in; the commands that compute them are in
docs/results/README.md) with hetswarm.experiments.results: byte for byte, with the checksum lists that
prove it. `render` fills docs/results/findings.template.md: each `{{name}}` is a value this module
reads from the copies (the template itself holds no result; tests/test_results.py checks both
that and that docs/findings.md is the template filled from the files as they are).
"""

from __future__ import annotations

import argparse
import csv
import functools
import math
import re
import sys
import tomllib
from pathlib import Path

import numpy as np

from hetswarm.experiments import paper, replication, results
from hetswarm.experiments.tidy import column, markdown_table, read_rows
from hetswarm.io import read_json
from hetswarm.model.regulator import PRESETS as REGULATOR_PRESETS
from hetswarm.report.replication import MARK, interval_text

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "docs" / "results"
TEMPLATE = RESULTS / "findings.template.md"
PAGE = ROOT / "docs" / "findings.md"
README_TEMPLATE = RESULTS / "readme.template.md"  # the README's "What we found", between BLOCK's markers
README = ROOT / "README.md"
BLOCK = re.compile(r"(<!-- findings: [^>]*-->\n)(.*?)(<!-- /findings -->)", re.S)
FIGURES = RESULTS / "figures"
MODELS = ("paper", "released")
SCALES = {"paper": "", "quick": "quick-"}  # scale → the prefix of its studies' folders
PERIODS = (1.0, 5.0, 10.0, 30.0, 60.0, 100.0)  # the sweep of §8.4
REGULATORS = ("derived", "paper", "released")
PLATEAU_TOLERANCE = 0.01  # a run has plateaued once its best so far is within this of its last value
RISING_WINDOW = 5  # a run still rises when its best so far grew over its last this-many generations
PLACEHOLDER = re.compile(r"\{\{([a-z0-9_.:=-]+)\}\}")


# ---- reading the copies ---------------------------------------------------------------------------


def study(name: str) -> dict | None:
    """A copied replication: its settings, the records of its finished seeds (recomputed from their
    files), their summary, and the replication's own table if it is complete; None if not copied."""
    folder = RESULTS / name
    if not (folder / results.RECORD).is_file():
        return None
    settings, records = results.replication_records(folder)
    return {
        "name": name,
        "folder": folder,
        "settings": settings,
        "records": records,
        "summary": replication.summarise(records) if records else None,
        "complete": (folder / "replication.json").is_file(),
    }


def progress(folder: Path, seed: int) -> list[np.ndarray]:
    """Each run's best-so-far curve (generations 0 … G−1) and first-generation best, from progress.csv."""
    curves = []
    for path in sorted((folder / f"seed-{seed}" / "runs").glob("run_*/progress.csv")):
        with path.open(encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
        curves.append(np.array([[float(r["best"]), float(r["best_so_far"])] for r in rows]))
    return curves


def selection(folder: Path, seed: int) -> list[dict]:
    path = folder / f"seed-{seed}" / "validation" / "selection" / "summary.csv"
    if not path.is_file():
        return []
    with path.open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


@functools.cache
def episodes(path: Path) -> list[dict]:
    """An episodes.csv's rows, read once per page (the period tables, readings and levels share them)."""
    return read_rows(path)


def period_means(folder: Path, exp: str, regulator: str) -> dict[float, float]:
    """Mean fitness per period of REGULATOR's rows in a validation's EXP/episodes.csv ({} if absent)."""
    path = folder / exp / "episodes.csv"
    if not path.is_file():
        return {}
    rows = [r for r in episodes(path) if r["regulator"] == regulator]
    return {p: float(column(rows, "fitness", period=p).mean()) for p in sorted({r["period"] for r in rows})}


# ---- formatting -----------------------------------------------------------------------------------


def f3(x: float) -> str:
    return f"{x:.3f}" if math.isfinite(x) else "–"


def p_text(p: float) -> str:
    return "–" if not math.isfinite(p) else ("< 1e-10" if p < 1e-10 else f"{p:.2g}")


def tau(p: dict | None) -> str:
    return "–" if not p or not math.isfinite(p["tau2"]) else f"{p['tau2']:.2g}"


def i2(p: dict | None) -> str:
    return "–" if not p or not math.isfinite(p["i2"]) else f"{100 * p['i2']:.0f} %"


def holds_in(s: dict | None, key: str) -> str:
    f = s["summary"]["findings"].get(key) if s and s["summary"] else None
    return "–" if f is None else f["text"] + (" (fragile)" if f["fragile"] else "")


def marks(s: dict | None, key: str) -> str:
    if not s or not s["records"]:
        return "–"
    return " ".join(MARK.get(r["verdicts"].get(key), "–") for r in s["records"])


# ---- the page's values ----------------------------------------------------------------------------


def all_studies() -> dict[tuple[str, str], dict | None]:
    """(scale, model) → `study`, each copy read and its seeds re-derived once."""
    return {(scale, m): study(f"{prefix}{m}") for scale, prefix in SCALES.items() for m in MODELS}


def context(studies: dict | None = None) -> dict[str, str]:
    """Every `{{name}}` of the template, as the text that replaces it."""
    studies = all_studies() if studies is None else studies
    ctx = {
        "published.retest": f"{paper.RETEST_FITNESS:.2f}",
        "published.first_generation_best": f"{paper.FIRST_GENERATION_BEST:.1f}",
        "published.rise_generation": str(paper.RISE_GENERATION),
        "published.plateau_generation": str(paper.PLATEAU_GENERATION),
        "published.headline": f"{replication.EFFECTS['adaptive_training'][1]:+.2f}",
        "published.scalability_20": "{1[0]:.2f} vs {0[0]:.2f}".format(*paper.SCALABILITY[20]),
        "published.fixed_20": f"{paper.SCALABILITY[20][0][0]:.2f}",
        "published.adaptive_20": f"{paper.SCALABILITY[20][1][0]:.2f}",
        "plateau_tolerance": f"{PLATEAU_TOLERANCE:g}",
        "rising_window": str(RISING_WINDOW),
        "periods": ", ".join(f"{p:g}" for p in PERIODS),
    }
    for name in ("paper", "released"):
        ctx[f"{name}.regulator_period"] = f"{REGULATOR_PRESETS[name].period:g}"
    s = studies[("paper", "paper")]
    if s:
        config = tomllib.loads((s["folder"] / f"seed-{s['settings']['seeds'][0]}" / "config.toml").read_text("utf-8"))
        seen = config["runs"] * config["optimiser"]["generations"] * config["optimiser"]["popsize"]
        ctx["paper.candidates_seen"] = f"{seen:,}".replace(",", " ")
    ctx |= transfer_reading()
    ctx |= level_reading(studies)
    ctx["validation_seed"] = validation_seed([studies[("paper", m)] for m in MODELS])
    ctx["status"] = status(studies)
    ctx["status_short"] = "; ".join(f"{m} model: {ctx_done(studies[('paper', m)])}" for m in MODELS)
    ctx["findings_table"] = findings_table(studies)
    ctx["effects_table"] = effects_table(studies)
    ctx["headline_table"] = headline_table(studies)
    ctx["budget_table"] = budget_table(studies)
    ctx["evolution_table"] = evolution_table(studies)
    ctx["selection_table"] = selection_table(studies)
    ctx["published.fixed_rises"] = f"{replication.EFFECTS['fixed_rises'][1]:+.2f}"
    costs = {}  # model → the re-draw rate's cost per seed (redraw_costs)
    for m in MODELS:
        s = studies[("paper", m)]
        pooled = s["summary"]["pooled"] if s and s["summary"] else {}
        head = pooled.get("adaptive_training")
        ctx[f"{m}.seeds_done"] = f"{len(s['records']) if s else 0} of {len(s['settings']['seeds']) if s else 5}"
        ctx[f"{m}.seeds_state"] = ctx_done(s)
        ctx[f"{m}.headline"] = interval_text(head)
        ctx[f"{m}.headline_i2"] = i2(head)
        ctx[f"{m}.headline_holds"] = holds_in(s, "adaptive_training")
        ctx[f"{m}.aggregate"] = interval_text(pooled.get("aggregate"))
        ctx[f"{m}.aggregate_holds"] = holds_in(s, "aggregate")
        ctx[f"{m}.distance_holds"] = holds_in(s, "falls_with_distance")
        ctx[f"{m}.mixed_far_holds"] = holds_in(s, "mixed_far")
        ctx[f"{m}.mixed_far"] = interval_text(pooled.get("mixed_far"))
        ctx[f"{m}.specialisation_holds"] = holds_in(s, "specialisation")
        ctx[f"{m}.retest_holds"] = holds_in(s, "retest")
        ctx[f"{m}.fixed_rises"] = interval_text(pooled.get("fixed_rises"))
        ctx[f"{m}.fixed_rises_holds"] = holds_in(s, "fixed_rises")
        ctx[f"{m}.regulator_rule_holds"] = holds_in(s, "regulator_rule")
        ctx[f"{m}.order"] = interval_text(pooled.get("order_g0_g1"))
        ctx[f"{m}.order_i2"] = i2(pooled.get("order_g0_g1"))
        ctx |= reading(s, m)
        ctx |= tau_reading(studies, m)
        sweeps = period_sweeps(s, m) if s and s["records"] else {}
        ctx[f"{m}.periods_table"] = periods_table(s, m, sweeps)
        ctx |= periods_reading(s, m, sweeps)
        costs[m] = redraw_costs(s, sweeps)
        ctx[f"{m}.forest"] = (
            f"![Forest plot, {m} model](results/{m}/figures/forest.png)"
            if s and (s["folder"] / "figures" / "forest.png").is_file()
            else f"(the forest plot of the {m} model comes with its last seed)"
        )
    ctx["redraw_reading"] = redraw_reading(costs)
    return ctx


def validation_seed(studies: list) -> str:
    """The validation seed(s) the seeds of these replications were validated with (SPEC §9)."""
    seeds = {
        read_json(s["folder"] / f"seed-{r['seed']}" / "validation" / "manifest.json")["seed"]
        for s in studies
        if s
        for r in s["records"]
    }
    return ", ".join(str(v) for v in sorted(seeds)) or "–"


def ctx_done(s: dict | None) -> str:
    done, total = (len(s["records"]), len(s["settings"]["seeds"])) if s else (0, 5)
    return f"all {total} seeds" if s and s["complete"] else f"{done} of {total} seeds so far"


def status(studies) -> str:
    parts = []
    for (scale, m), s in studies.items():
        done = len(s["records"]) if s else 0
        total = len(s["settings"]["seeds"]) if s else 5
        state = "complete" if s and s["complete"] else "in progress"
        parts.append(f"{scale} scale, {m} model: {done} of {total} seeds validated ({state})")
    return "; ".join(parts)


def findings_table(studies) -> str:
    body = []
    for key, claim in replication.CLAIMS.items():
        row = [f"{claim} (`{key}`)"]
        for m in MODELS:
            s = studies[("paper", m)]
            row += [marks(s, key), holds_in(s, key)]
        row += [holds_in(studies[("quick", m)], key) for m in MODELS]
        body.append(row)
    head = ["finding"]
    for m in MODELS:
        s = studies[("paper", m)]
        seeds = " ".join(str(r["seed"]) for r in s["records"]) if s else ""
        head += [f"{m} model, seeds {seeds}".strip(), f"{m} model: holds in"]
    head += [f"quick scale, {m} model" for m in MODELS]
    return markdown_table(head, body)


def effects_table(studies) -> str:
    body = []
    for key, (what, paper_value) in replication.EFFECTS.items():
        row = [what, f"{paper_value:+.2f}" if paper_value is not None else "–"]
        for m in MODELS:
            s = studies[("paper", m)]
            p = s["summary"]["pooled"].get(key) if s and s["summary"] else None
            row += [f"**{interval_text(p)}**" if p else "–", i2(p)]
        body.append(row)
    head = ["effect", "paper"]
    for m in MODELS:
        head += [f"{m} model: pooled [95 % CI]", "I²"]
    return markdown_table(head, body)


def headline_table(studies) -> str:
    seeds = []
    for m in MODELS:
        s = studies[("paper", m)]
        seeds += [r["seed"] for r in s["records"]] if s else []
    body = []
    for seed in dict.fromkeys(seeds):
        row = [str(seed)]
        for m in MODELS:
            s = studies[("paper", m)]
            r = next((r for r in s["records"] if r["seed"] == seed), None) if s else None
            row += (
                [
                    "{} → {}".format(*map(f3, levels(s["folder"] / f"seed-{seed}" / "validation", r["regulator"]))),
                    interval_text(r["effects"].get("adaptive_training")),
                    p_text(r.get("adaptive_p", math.nan)),
                ]
                if r
                else ["–"] * 3
            )
        body.append(row)
    head = ["evolution seed"]
    for m in MODELS:
        head += [f"{m} model: fixed → adaptive", "adaptive − fixed [95 % CI]", "p (§8)"]
    return markdown_table(head, body)


def levels(val: Path, regulator: str) -> tuple[float, float]:
    """The fixed 1:1 split's and the adaptive controller's (the validation's own regulator) mean
    fitness at the training configuration: the levels the paper's "0.39 vs 0.43" compares."""
    rows = episodes(val / "adaptive" / "episodes.csv")
    fixed = column(rows, "fitness", controller="fixed").mean()
    adaptive = column(rows, "fitness", controller="adaptive", regulator=regulator).mean()
    return float(fixed), float(adaptive)


def budget_table(studies) -> str:
    body = []
    for key, (what, _) in replication.EFFECTS.items():
        row = [what]
        for m in MODELS:
            for scale in SCALES:
                s = studies[(scale, m)]
                row.append(tau(s["summary"]["pooled"].get(key) if s and s["summary"] else None))
        body.append(row)
    head = ["effect"] + [f"τ², {m} model, {scale} scale" for m in MODELS for scale in SCALES]
    return markdown_table(head, body)


def period_sweeps(s, model: str) -> dict:
    """(regulator or "fixed", seed) → {period: mean fitness} for each finished seed of MODEL: the sweep
    of §8.4 from the seed's own validation (its regulator's) and from periods/MODEL-seed-S-R/ (the
    others'), with a regulator's own period from the adaptive experiment where it is outside the sweep;
    the fixed 1:1 split under the key None."""
    sweeps = {}
    for r in s["records"]:
        seed = r["seed"]
        val = s["folder"] / f"seed-{seed}" / "validation"
        for reg in REGULATORS:
            sweeps[(reg, seed)] = {}
            for folder in (val, RESULTS / "periods" / f"{model}-seed-{seed}-{reg}"):
                own = period_means(folder, "adaptive", reg)
                sweeps[(reg, seed)] |= period_means(folder, "periods", reg)
                sweeps[(reg, seed)] |= {p: v for p, v in own.items() if p not in PERIODS}
        sweeps[("fixed", seed)] = {None: levels(val, r["regulator"])[0]}
    return sweeps


def periods_table(s, model: str, sweeps: dict) -> str:
    """Per regulator and period: each seed's mean fitness over the sweep's episodes, and their mean."""
    if not sweeps:
        return f"(no seed of the {model} model validated yet)"
    seeds = [r["seed"] for r in s["records"]]
    body = []
    for reg in (*REGULATORS, "fixed"):
        periods = sorted({p for seed in seeds for p in sweeps[(reg, seed)]}, key=lambda p: p or 0.0)
        for p in periods:
            values = [sweeps[(reg, seed)].get(p, math.nan) for seed in seeds]
            label = "fixed 1:1 (no switching)" if reg == "fixed" else f"{reg}, every {p:g} s"
            mean = f3(float(np.mean(values)))  # "–" until every seed has the row: seeds' levels differ
            body.append([label, *(f3(v) for v in values), mean])
    return markdown_table(["regulator", *(f"seed {seed}" for seed in seeds), "mean over seeds"], body)


def evolution(folder: Path, seed: int) -> dict:
    """A seed's runs against Figure 5: each run's first-generation best and last best so far, the
    generation by which its best so far came within PLATEAU_TOLERANCE of that, and how many runs
    still rose over the last RISING_WINDOW generations."""
    curves = progress(folder, seed)
    return {
        "runs": len(curves),
        "generations": max(len(c) for c in curves),
        "first": np.array([c[0, 0] for c in curves]),
        "last": np.array([c[-1, 1] for c in curves]),
        "plateau": float(np.median([int(np.argmax(c[:, 1] >= c[-1, 1] - PLATEAU_TOLERANCE)) for c in curves])),
        "rising": int(sum(c[-1, 1] > c[max(0, len(c) - 1 - RISING_WINDOW), 1] for c in curves)),
    }


def evolution_table(studies) -> str:
    body = []
    for m in MODELS:
        s = studies[("paper", m)]
        for seed in (r["seed"] for r in s["records"]) if s else ():  # the seeds whose runs are all done
            e = evolution(s["folder"], seed)
            first, last = e["first"], e["last"]
            body.append(
                [
                    f"{m} model, seed {seed}",
                    f"{e['runs']} × {e['generations']}",
                    f"{first.mean():.3f} ({first.min():.3f}–{first.max():.3f})",
                    f"{last.mean():.3f} ({last.min():.3f}–{last.max():.3f})",
                    f"{e['plateau']:g}",
                    f"{e['rising']} of {e['runs']}",
                ]
            )
    head = [
        "study",
        "runs × generations",
        "first generation's best: mean (range)",
        "best so far at the end: mean (range)",
        "plateau generation (median)",
        "runs still rising",
    ]
    return markdown_table(head, body) if body else "(no run recorded yet)"


def bias(folder: Path, seed: int) -> dict | None:
    """The validated controller against the other candidates re-tested beside it (None without
    `--select`): training fitness, re-test, their gap, the mean gap of all, the re-test's rank."""
    rows = selection(folder, seed)
    if not rows:
        return None
    train = np.array([float(x["training_fitness"]) for x in rows])
    retest = np.array([float(x["retest_mean"]) for x in rows])
    pick = next(i for i, x in enumerate(rows) if "training" in x["pick"].split("+"))
    return {
        "trains": train,
        "retests": retest,
        "train": float(train[pick]),
        "retest": float(retest[pick]),
        "gap": float(train[pick] - retest[pick]),
        "mean_gap": float(np.mean(train - retest)),
        "rank": int(np.sum(retest > retest[pick])) + 1,
        "candidates": len(rows),
        "best_retest": float(retest.max()),
    }


def selection_table(studies) -> str:
    from scipy.stats import spearmanr

    body = []
    for m in MODELS:
        s = studies[("paper", m)]
        for r in s["records"] if s else ():
            b = bias(s["folder"], r["seed"])
            if b is None:
                continue
            body.append(
                [
                    f"{m} model, seed {r['seed']}",
                    f"{b['train']:.3f}",
                    f"{b['retest']:.3f}",
                    f"{b['gap']:+.3f}",
                    f"{b['mean_gap']:+.3f}",
                    f"{b['rank']} of {b['candidates']}",
                    f"{b['best_retest']:.3f}",
                    f"{spearmanr(b['trains'], b['retests']).statistic:+.2f}",
                ]
            )
    head = [
        "study",
        "validated controller: training fitness",
        "its re-test",
        "gap",
        "mean gap, all candidates",
        "its re-test's rank",
        "best re-test of any candidate",
        "Spearman ρ, training vs re-test",
    ]
    return markdown_table(head, body) if body else "(no selection re-test yet)"


# ---- the reading: what the prose of the page cites -----------------------------------------------

READING = (
    "headline_range",
    "headline_reading",
    "headline_signs",
    "order_signs",
    "regulators",
    "one_network",
    "selection_gap",
    "selection_mean_gap",
    "selection_rank",
    "first_best",
    "plateau",
    "rising",
    "fixed_level",
    "adaptive_level",
)


def span(values, fmt: str = "{:.3f}", sep: str = " to ") -> str:
    """The smallest and largest of some values as text ("–" for none; one value once)."""
    values = sorted(values)
    if not values:
        return "–"
    lo, hi = fmt.format(values[0]), fmt.format(values[-1])
    return lo if lo == hi else f"{lo}{sep}{hi}"


def interval_reading(pooled: dict, published: float) -> str:
    """What a pooled interval says of an effect the paper reports as `published`."""
    low, high = pooled["low"], pooled["high"]
    if low > 0:
        where = "above zero"
    elif high < 0:
        where = "below zero"
    else:
        where = "across zero"
    paper_in = low <= published <= high
    return f"an interval {where}, {'holding' if paper_in else 'not holding'} the paper's {published:+.2f}"


def reading(s: dict | None, m: str) -> dict[str, str]:
    """The values the page's reading of model m cites, from its finished seeds ("–" before any)."""
    out = {f"{m}.{k}": "–" for k in READING}
    if not s or not s["records"]:
        return out
    from hetswarm.experiments.regulator import load_regulator

    recs, n = s["records"], len(s["records"])
    head = {r["seed"]: r["effects"]["adaptive_training"] for r in recs if r["effects"].get("adaptive_training")}
    if head:
        lo, hi = min(head, key=lambda k: head[k]["estimate"]), max(head, key=lambda k: head[k]["estimate"])
        out[f"{m}.headline_range"] = f"{head[lo]['estimate']:+.3f} (seed {lo})" + (
            f" to {head[hi]['estimate']:+.3f} (seed {hi})" if hi != lo else ", the only seed so far"
        )
        above = sum(e["low"] > 0 for e in head.values())
        below = sum(e["high"] < 0 for e in head.values())
        out[f"{m}.headline_signs"] = (
            f"{above} of {len(head)} seeds have an interval above zero, {below} below it, "
            f"{len(head) - above - below} across it"
        )
    pooled = s["summary"]["pooled"].get("adaptive_training")
    if pooled and len(head) > 1:
        out[f"{m}.headline_reading"] = interval_reading(pooled, replication.EFFECTS["adaptive_training"][1])
    order = [r["effects"]["order_g0_g1"]["estimate"] for r in recs if r["effects"].get("order_g0_g1")]
    if order:
        out[f"{m}.order_signs"] = (
            f"green's order is the higher in {sum(o > 0 for o in order)} of {len(order)} seeds, red's in "
            f"{sum(o < 0 for o in order)}"
        )
    regs = [
        load_regulator(s["folder"] / f"seed-{r['seed']}" / "validation" / "regulator" / "regulator.toml") for r in recs
    ]
    kinds = len({r.p_green for r in regs})
    out[f"{m}.regulators"] = f"{kinds} different regulator{'s' * (kinds > 1)} from {n} seed{'s' * (n > 1)}"
    out[f"{m}.one_network"] = f"{sum(len(set(r.p_green)) == 1 and r.p_green[0] in (0.0, 1.0) for r in regs)} of {n}"
    biases = [b for b in (bias(s["folder"], r["seed"]) for r in recs) if b]
    if biases:
        out[f"{m}.selection_gap"] = span((b["gap"] for b in biases), "{:+.3f}")
        out[f"{m}.selection_mean_gap"] = span((b["mean_gap"] for b in biases), "{:+.3f}")
        out[f"{m}.selection_rank"] = (
            f"{span((b['rank'] for b in biases), '{:d}')} of {biases[0]['candidates']}, the best of them in "
            f"{sum(b['rank'] == 1 for b in biases)} of {len(biases)} seeds"
        )
    level = seed_levels(s)
    out[f"{m}.fixed_level"] = span(f for f, _ in level)
    out[f"{m}.adaptive_level"] = span(a for _, a in level)
    evo = [evolution(s["folder"], r["seed"]) for r in recs]
    out[f"{m}.first_best"] = span((float(e["first"].mean()) for e in evo), sep="–")
    out[f"{m}.plateau"] = span((e["plateau"] for e in evo), "{:g}", sep="–")
    out[f"{m}.rising"] = f"{sum(e['rising'] for e in evo)} of {sum(e['runs'] for e in evo)}"
    return out


def seed_levels(s: dict | None) -> list[tuple[float, float]]:
    """Each finished seed's (fixed, adaptive) mean fitness at the training configuration."""
    recs = s["records"] if s else []
    return [levels(s["folder"] / f"seed-{r['seed']}" / "validation", r["regulator"]) for r in recs]


def level_reading(studies: dict) -> dict[str, str]:
    """Where the released model's fixed split lies against the paper model's, seed by seed."""
    rel, pap = ([f for f, _ in seed_levels(studies[("paper", m)])] for m in ("released", "paper"))
    if not rel or not pap:
        return {"released.level_vs_paper": "–"}
    if min(rel) > max(pap):
        text = "above the paper model's in every seed"
    elif max(rel) < min(pap):
        text = "below the paper model's in every seed"
    else:
        above = sum(f > max(pap) for f in rel)
        text = f"overlapping the paper model's ({above} of {len(rel)} seeds above all of its seeds)"
    return {"released.level_vs_paper": text}


def tau_reading(studies: dict, m: str) -> dict[str, str]:
    """For model m: of the effects with τ² at both budgets, how many spread more between seeds at
    the paper's than at the quick one, and the headline's τ² at each ("–" until both are complete)."""
    pooled = {}
    for scale in SCALES:
        s = studies[(scale, m)]
        pooled[scale] = s["summary"]["pooled"] if s and s["complete"] else None
    out = {f"{m}.tau_larger": "–", f"{m}.tau_headline": "–"}
    if not all(pooled.values()):
        return out
    both = [
        k
        for k in replication.EFFECTS
        if all(pooled[scale].get(k) and math.isfinite(pooled[scale][k]["tau2"]) for scale in SCALES)
    ]
    larger = sum(pooled["paper"][k]["tau2"] > pooled["quick"][k]["tau2"] for k in both)
    out[f"{m}.tau_larger"] = f"{larger} of {len(both)}"
    out[f"{m}.tau_headline"] = (
        f"{tau(pooled['paper'].get('adaptive_training'))} at the paper's budget against "
        f"{tau(pooled['quick'].get('adaptive_training'))} at the quick one"
    )
    return out


def periods_reading(s: dict | None, model: str, sweeps: dict) -> dict[str, str]:
    """Per regulator, the mean over MODEL's seeds at its own period where that lies outside the sweep,
    at the paper's and at the sweep's longest; each regulator's shortest and longest (periods_span);
    the fixed split's mean; the re-draw rate's cost: what the prose cites. A regulator's means are
    over the seeds whose sweep is complete (the seeds' levels differ more than the periods do), with
    the fixed split on those seeds beside them while some are missing; before any, the validation's
    own period alone."""
    regs = (*REGULATORS, "fixed")
    out = {f"{model}.periods.{reg}": "–" for reg in regs}
    out |= {f"{model}.periods_span": "–", f"{model}.redraw_cost": "–"}
    if not sweeps:
        return out
    seeds = [r["seed"] for r in s["records"]]

    def mean(reg, period, over):
        return f3(float(np.mean([sweeps[(reg, seed)][period] for seed in over])))

    out[f"{model}.periods.fixed"] = mean("fixed", None, seeds)
    spans = []
    for reg in REGULATORS:
        have = [seed for seed in seeds if all(p in sweeps[(reg, seed)] for p in PERIODS)]
        some = [seed for seed in seeds if sweeps[(reg, seed)]]
        own = sorted({p for seed in some for p in sweeps[(reg, seed)] if p not in PERIODS})
        if have:
            points, over = own + sorted({REGULATOR_PRESETS["paper"].period, max(PERIODS)}), have
            note = "" if len(have) == len(seeds) else f"; the fixed split {mean('fixed', None, have)} on them"
        elif own:
            points, over, note = own, some, ", its sweep still computing"
        else:
            continue
        texts = [f"{mean(reg, p, over)} every {p:g} s" for p in points]
        out[f"{model}.periods.{reg}"] = ", ".join(texts) + f" ({len(over)} of {len(seeds)} seeds{note})"
        if have:
            shortest = min(sweeps[(reg, have[0])])
            part = f" ({len(have)} of {len(seeds)} seeds, {note[2:]})" if note else ""
            spans.append(f"{reg} {mean(reg, shortest, have)} → {mean(reg, max(PERIODS), have)}{part}")
    out[f"{model}.periods_span"] = "; ".join(spans) or "–"
    costs = redraw_costs(s, sweeps)
    if costs:
        out[f"{model}.redraw_cost"] = (
            f"{float(np.mean(costs)):+.3f} on average, a loss in {sum(c > 0 for c in costs)} of {len(costs)} seeds"
        )
    return out


def redraw_costs(s: dict | None, sweeps: dict) -> list[float]:
    """The re-draw rate alone, per seed: the released regulator at the paper's period minus at its own."""
    own, at_paper = REGULATOR_PRESETS["released"].period, REGULATOR_PRESETS["paper"].period
    runs = [sweeps[("released", r["seed"])] for r in s["records"]] if sweeps else []
    return [sweep[at_paper] - sweep[own] for sweep in runs if own in sweep and at_paper in sweep]


def redraw_reading(costs: dict[str, list[float]]) -> str:
    """The period sweep's answer to whether the re-draw rate explains the released regulator's loss."""
    if not all(costs.get(m) for m in MODELS):
        return "the sweeps are not all in yet"
    names = {"paper": "the paper model's", "released": "the released model's"}
    where = [names[m] for m in MODELS if np.mean(costs[m]) > 0]
    if len(where) == 2:
        return "re-drawing often costs fitness on the controllers of both models"
    if not where:
        return "re-drawing often costs no fitness, on average, on the controllers of either model"
    if where[0] == names["paper"]:
        return (
            "re-drawing often costs fitness, on average, only on the paper model's controllers, so the "
            "released regulator's loss there is its period's mismatch with controllers evolved under "
            "the paper's model, not a cost of re-drawing as such"
        )
    return f"re-drawing often costs fitness, on average, only on {where[0]} controllers"


def transfer_reading() -> dict[str, str]:
    """docs/physics.md's MuJoCo re-tests as the page cites them: how many, the largest fitness gap
    between the engines, and in how many adaptive − fixed has the same sign under both."""
    rows = []
    for path in sorted((RESULTS / "transfer").glob("*/transfer/summary.csv")):
        with path.open(encoding="utf-8") as f:
            fit = {r["variant"]: r for r in csv.DictReader(f) if r["metric"] == "fitness"}
        rows.append(fit)
    if not rows:
        return {"transfer.count": "none yet", "transfer.largest_gap": "–", "transfer.same_sign": "–"}
    gaps = [abs(float(r["gap"])) for fit in rows for r in fit.values()]
    same = 0
    for fit in rows:
        fixed = fit["10:10"]
        adaptive = next(r for v, r in fit.items() if v.startswith("adaptive"))
        signs = [np.sign(float(adaptive[f"{e}_mean"]) - float(fixed[f"{e}_mean"])) for e in ("kinematic", "mujoco")]
        same += signs[0] == signs[1]
    return {
        "transfer.count": str(len(rows)),
        "transfer.largest_gap": f"{max(gaps):.3f}",
        "transfer.same_sign": f"{same} of {len(rows)}",
    }


# ---- the page -------------------------------------------------------------------------------------


def fill(template: str, values: dict[str, str]) -> str:
    """The template with each {{name}} replaced; a name without a value is an error, not a blank."""

    def one(match):
        name = match.group(1)
        if name not in values:
            raise KeyError(f"the template names {{{{{name}}}}}, which this module does not compute")
        return values[name]

    return PLACEHOLDER.sub(one, template)


def page_text(values: dict[str, str] | None = None) -> str:
    return fill(TEMPLATE.read_text(encoding="utf-8"), values or context())


def readme_text(values: dict[str, str] | None = None) -> str:
    """README.md with its "What we found" block filled afresh."""
    block = fill(README_TEMPLATE.read_text(encoding="utf-8"), values or context())
    text = README.read_text(encoding="utf-8")
    if not BLOCK.search(text):
        raise ValueError("README.md has lost its findings markers")
    return BLOCK.sub(lambda m: m.group(1) + block + m.group(3), text, count=1)


def figures(studies: dict) -> None:
    """docs/results/figures/evolution.png: every run's best so far, per model, beside the paper's marks."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    FIGURES.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, len(MODELS), figsize=(11, 4), sharey=True)
    for ax, m in zip(axes, MODELS, strict=True):
        s = studies[("paper", m)]
        for i, seed in enumerate(r["seed"] for r in s["records"]) if s else ():
            for j, c in enumerate(progress(s["folder"], seed)):
                label = f"seed {seed}" if j == 0 else None
                ax.plot(np.arange(1, len(c) + 1), c[:, 1], color=f"C{i}", lw=0.8, alpha=0.7, label=label)
        ax.axhline(paper.FIRST_GENERATION_BEST, color="k", ls=":", lw=1, label="paper: first generation's best")
        ax.axhline(paper.RETEST_FITNESS, color="k", ls="--", lw=1, label="paper: re-test")
        ax.axvline(paper.PLATEAU_GENERATION, color="0.5", ls=":", lw=1, label="paper: plateau")
        ax.set(title=f"{m} model", xlabel="generation")
    axes[0].set_ylabel("best fitness so far")
    # one legend below both panels, off the curves: the seeds keep their colour in both (settings' order)
    handles, labels = max((ax.get_legend_handles_labels() for ax in axes), key=lambda hl: len(hl[1]))
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(FIGURES / "evolution.png", dpi=110)
    plt.close(fig)


def finished(source: Path) -> bool:
    """Whether a study under the source has something to report: a replication with a validated
    seed, a period sweep whose validation has ended (its timings.json is written last)."""
    if source.parent.name == "periods" or source.name == "validation":
        return (source / "timings.json").is_file()
    return source.is_dir() and bool(results.replication_records(source)[1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    ex = sub.add_parser("export", help="copy the studies' small files into docs/results/")
    ex.add_argument(
        "--source", type=Path, required=True, help="the folder holding paper/, released/, quick-*/, periods/"
    )
    sub.add_parser("render", help="docs/findings.md and its figures from docs/results/")
    args = parser.parse_args(argv)
    if args.what == "export":
        names = [f"{prefix}{m}" for prefix in SCALES.values() for m in MODELS]
        names += [f"periods/{p.name}" for p in sorted((args.source / "periods").glob("*-seed-*"))]
        copies = {name: args.source / name for name in names}
        # the transfer re-tests of docs/physics.md: each a validation folder in a copy of a seed's run directory
        copies |= {
            f"transfer/{p.parent.name}": p for p in sorted((args.source / "transfer").glob("*-seed-*/validation"))
        }
        for name, source in copies.items():
            if finished(source):
                copied = results.export(source, RESULTS / name, figures=not name.startswith("transfer/"))
                print(f"{name}: {len(copied)} files")
        return 0
    studies = all_studies()
    figures(studies)
    values = context(studies)
    PAGE.write_text(page_text(values), encoding="utf-8")
    README.write_text(readme_text(values), encoding="utf-8")
    print(f"wrote {PAGE.relative_to(ROOT)}, README.md's findings and {FIGURES.relative_to(ROOT)}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())
