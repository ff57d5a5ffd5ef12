"""Replication over evolution seeds (docs/replication.md): per seed the findings' verdicts and effects.

`hetswarm replicate` runs one `reproduce` run directory per evolution seed (OUT/seed-<s>, each
resumable, one validation seed for all); this module reads them back: per seed the verdict of each
finding of SPEC §10 (hetswarm.experiments.findings) and the effect it rests on with a 95 %
interval, then per finding "holds in k of n" (fragile when the verdicts differ) and per effect the
random-effects mean over the seeds (hetswarm.experiments.meta).
"""

from __future__ import annotations

import numpy as np

from hetswarm import limits
from hetswarm.errors import UserError
from hetswarm.experiments import meta, paper, summaries
from hetswarm.experiments.findings import FAILS, HOLDS, findings
from hetswarm.experiments.stats import ALPHA
from hetswarm.experiments.tidy import column
from hetswarm.experiments.validation_dir import ValidatedRun, ValidationDirectory

DEFAULT_SEEDS = 5
# the findings followed, by key (regulator-specific ones take each seed's main regulator)
CLAIMS = {
    "retest": "Re-test at the training configuration is within 0.1 of the paper's 0.38",
    "falls_with_distance": "Fitness falls with the spawn distance",
    "mixed_far": "Mixed ratios are best far from the source (r_dist ≥ 0.5)",
    "specialisation": "The two sub-groups behave differently (group order and light, paired)",
    "regulator_rule": "The rule of §8.3 gives the paper's regulator",
    "adaptive_training": "Adaptive beats fixed 1:1 at the training configuration",
    "scalability": "Adaptive beats fixed 1:1 at every swarm size",
    "fixed_rises": "The fixed controller's fitness rises with the swarm size",
    "robustness": "Adaptive tends to beat fixed 1:1 in every new arena",
    "aggregate": "Adaptive beats fixed 1:1 over the 6 scalability and robustness conditions (Bonferroni)",
}
# the effect each finding rests on (the forest plot's panels are FOREST)
EFFECT_OF = {
    "adaptive_training": ["adaptive_training"],
    "scalability": ["scalability:N=10", "scalability:N=20", "scalability:N=50"],
    "robustness": ["robustness:bimodal", "robustness:linear", "robustness:banana"],
    "aggregate": ["aggregate"],
    "specialisation": ["order_g0_g1", "light_g0_g1"],
    "mixed_far": ["mixed_far"],
    "fixed_rises": ["fixed_rises"],
}


def _paper_diff(pair) -> float:
    (fixed, _), (adaptive, _) = pair[0], pair[1]
    return round(adaptive - fixed, 3)


# effect key → (what it is, the paper's value from SPEC §10 or None)
EFFECTS = {
    "adaptive_training": ("adaptive − fixed, training configuration", _paper_diff(paper.SCALABILITY[20])),
    **{f"scalability:N={n}": (f"adaptive − fixed, N = {n}", _paper_diff(v)) for n, v in paper.SCALABILITY.items()},
    **{f"robustness:{a}": (f"adaptive − fixed, {a}", _paper_diff(v)) for a, v in paper.ROBUSTNESS.items()},
    "aggregate": ("adaptive − fixed, 6 conditions pooled", _paper_diff(paper.AGGREGATE)),
    "order_g0_g1": ("group order, green − red (10:10, r_dist 1)", None),
    "light_g0_g1": ("group light, green − red (10:10, r_dist 1)", None),
    "mixed_far": ("best mixed − better extreme ratio, r_dist 1", round(0.43 - 0.38, 3)),
    "fixed_rises": ("fixed 1:1, N = 50 − N = 10", round(paper.SCALABILITY[50][0][0] - paper.SCALABILITY[10][0][0], 3)),
}
FOREST = [k for k in EFFECTS if k not in ("mixed_far", "fixed_rises")]


def default_seeds(n: int, first: int) -> tuple[int, ...]:
    """n evolution seeds: the scale's own seed first (so seed 1 of n is the documented `reproduce` run),
    then 1, 2, … skipping it: small integers, fixed in advance, so no seed is picked after the fact."""
    rest = (s for s in range(1, n + 1 + 1) if s != first)
    return (first, *list(rest)[: n - 1])


def parse_seeds(text, first: int) -> tuple[int, ...]:
    """`--seeds 5` (a count: default_seeds) or `--seeds 1,2,7` (those seeds), or one line naming the bad value."""
    words = [w.strip() for w in str(text).split(",")]
    if len(words) == 1:
        word = words[0]
        if not (word.isascii() and word.isdigit()):
            raise UserError(
                f"--seeds must be a count (e.g. 5) or comma-separated evolution seeds (e.g. 1,2,7), got {text!r}"
            )
        n = limits.check_count("--seeds", int(word), 1, limits.MAX_REPLICATES, "evolution seeds per replication")
        return default_seeds(n, first)
    seeds = limits.int_list("--seeds", text)
    if len(seeds) > limits.MAX_REPLICATES:
        raise UserError(f"--seeds names {len(seeds)} seeds; at most {limits.MAX_REPLICATES} per replication")
    for s in seeds:
        limits.check_count("--seeds", s, 0, limits.MAX_SEED, "an evolution seed")
    twice = sorted({s for s in seeds if seeds.count(s) > 1})
    if twice:
        raise UserError(f"--seeds names {', '.join(map(str, twice))} more than once; give each evolution seed once")
    return tuple(seeds)


def _adaptive_effects(val: ValidationDirectory, label: str) -> tuple[dict, dict]:
    """§8.4–§8.7: adaptive (main regulator) − fixed 1:1, Welch; and the Student p of the training one."""
    eff, extra = {}, {}
    rows = val.rows("adaptive")
    if rows:
        f = column(rows, "fitness", controller="fixed")
        a = column(rows, "fitness", controller="adaptive", regulator=label)
        eff["adaptive_training"] = meta.welch(a, f)
        facts = summaries.adaptive(rows).facts
        key = next((k for k in facts if k.startswith(f"adaptive ({label},")), None)
        extra["adaptive_p"] = facts[key]["p"] if key else float("nan")
    scal, rob = val.rows("scalability"), val.rows("robustness")
    pooled_f, pooled_a = [], []
    for rows, key, name in ((scal, "n_robots", "scalability:N={}"), (rob, "arena", "robustness:{}")):
        for k in sorted({r[key] for r in rows}) if key == "n_robots" else dict.fromkeys(r[key] for r in rows):
            f = column(rows, "fitness", **{key: k, "controller": "fixed"})
            a = column(rows, "fitness", **{key: k, "controller": "adaptive", "regulator": label})
            eff[name.format(k)] = meta.welch(a, f)
            pooled_f.append(f)
            pooled_a.append(a)
    if scal and rob:  # §8.7: the conditions pooled, as the aggregate's own test pools them
        eff["aggregate"] = meta.welch(np.concatenate(pooled_a), np.concatenate(pooled_f))
    if scal:
        ns = sorted({r["n_robots"] for r in scal})
        eff["fixed_rises"] = meta.welch(
            column(scal, "fitness", n_robots=ns[-1], controller="fixed"),
            column(scal, "fitness", n_robots=ns[0], controller="fixed"),
        )
    return eff, extra


def _ratio_effects(val: ValidationDirectory) -> tuple[dict, dict]:
    """§10: the groups at 10:10, r_dist 1 (paired: the same episodes); best mixed − better extreme ratio."""
    rows = val.rows("ratios")
    if not rows:
        return {}, {}
    where = {"r_dist": 1.0, "counts": "10:10"}
    eff = {
        "order_g0_g1": meta.paired(column(rows, "order_g0", **where), column(rows, "order_g1", **where)),
        "light_g0_g1": meta.paired(column(rows, "fitness_g0", **where), column(rows, "fitness_g1", **where)),
    }
    facts = summaries.ratios(rows).facts
    extra = {
        "best_ratio_far": {
            f"{r:g}": facts["labels"][facts["flags"][r].index("best")] for r in facts["r_dists"] if r >= 0.5
        }
    }
    if 1.0 in facts["r_dists"]:
        labels, means = facts["labels"], facts["means"][1.0]
        ends = [i for i, c in enumerate(labels) if c.endswith(":0") or c.startswith("0:")]
        mixed = [i for i in range(len(labels)) if i not in ends]
        if ends and mixed:  # selection of the best cell on each side: an optimistic effect, noted in the doc
            bm, be = max(mixed, key=lambda i: means[i]), max(ends, key=lambda i: means[i])
            eff["mixed_far"] = meta.welch(
                column(rows, "fitness", r_dist=1.0, counts=labels[bm]),
                column(rows, "fitness", r_dist=1.0, counts=labels[be]),
            )
    return eff, extra


def seed_record(study: ValidatedRun, seed: int) -> dict:
    """One seed's verdicts (CLAIMS) and effects (EFFECTS) from its run directory and validation (opened,
    so verified, once)."""
    return validation_record(study.validation, seed, study.root.name, study.runs.best.fitness)


def validation_record(val: ValidationDirectory, seed: int, name: str, best_fitness: float) -> dict:
    """`seed_record` from the seed's validation `val`, its directory's `name` (OUT/`name`) and the best
    training fitness of its runs: what a copy of the small files (hetswarm.experiments.results) holds."""
    label = val.regulator_label
    effects, extra = _adaptive_effects(val, label)
    more, ratio_extra = _ratio_effects(val)
    effects |= more
    verdicts = {}
    for f in findings(val):
        generic, _, reg = f.get("key", "").partition(":")
        if generic in CLAIMS and (not reg or reg == label):
            verdicts[generic] = f["verdict"]
    if "adaptive_training" in effects:  # the main regulator's test only, as `ablate` judges it
        ok = effects["adaptive_training"].estimate > 0 and extra["adaptive_p"] < ALPHA
        verdicts["adaptive_training"] = HOLDS if ok else FAILS
    return {
        "seed": seed,
        "dir": name,
        "report": f"{name}/report.html",
        "regulator": label,
        "best_training_fitness": best_fitness,
        "verdicts": verdicts,
        "effects": {k: e.to_dict() for k, e in effects.items()},
        **extra,
        **ratio_extra,
    }


def summarise(records: list[dict]) -> dict:
    """Per finding the seeds' consistency; per effect the random-effects pool over the seeds."""
    out_findings = {}
    for key in CLAIMS:
        verdicts = [r["verdicts"].get(key) for r in records]
        if any(v is not None for v in verdicts):
            out_findings[key] = {"claim": CLAIMS[key], "verdicts": verdicts, **meta.consistency(verdicts)}
    pooled = {}
    for key, (what, paper_value) in EFFECTS.items():
        per_seed = [r["effects"].get(key) for r in records]
        if not any(per_seed):
            continue
        ys = [e["estimate"] if e else float("nan") for e in per_seed]
        ses = [e["se"] if e else float("nan") for e in per_seed]
        pooled[key] = {"what": what, "paper": paper_value, **meta.random_effects(ys, ses).to_dict()}
    return {"findings": out_findings, "pooled": pooled}
