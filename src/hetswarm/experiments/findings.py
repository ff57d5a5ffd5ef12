"""The paper's findings (SPEC §10), each checked against a validation's data by a stated rule."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy import stats as _scipy

from hetswarm.experiments import paper, summaries
from hetswarm.experiments.stats import ALPHA, fmt_p
from hetswarm.experiments.tidy import column

if TYPE_CHECKING:
    from hetswarm.experiments.validation_dir import ValidationDirectory

HOLDS, FAILS, PARTLY = "holds", "does not hold", "partly"


def _verdict(ok: int, total: int) -> str:
    return HOLDS if ok == total else FAILS if ok == 0 else PARTLY


def ratio_findings(rows: list[dict]) -> list[dict]:
    """§8.2: fitness falls with the spawn distance; mixed ratios are best far away (r_dist ≥ 0.5)."""
    s = summaries.ratios(rows).facts
    row_means = [float(np.nanmean(s["means"][r])) for r in s["r_dists"]]
    falls = sum(a > b for a, b in zip(row_means, row_means[1:]))
    out = [
        {
            "key": "falls_with_distance",
            "claim": "Starting closer to the source gives higher fitness (ratio table, row means fall with r_dist)",
            "paper": "0.75 → 0.10 over r_dist 0 … 1.25",
            "ours": " → ".join(f"{m:.2f}" for m in row_means),
            "verdict": _verdict(falls, len(row_means) - 1),
        }
    ]
    far = [r for r in s["r_dists"] if r >= 0.5]
    mixed = [r for r in far if s["labels"][s["flags"][r].index("best")] not in ("20:0", "0:20")]
    out.append(
        {
            "key": "mixed_far",
            "claim": "Mixed ratios beat the extremes far from the source (best ratio of each row with r_dist ≥ 0.5 is mixed)",
            "paper": ", ".join(f"{r:g}: {paper.RATIO_BEST[r]}" for r in far if r in paper.RATIO_BEST),
            "ours": ", ".join(f"{r:g}: {s['labels'][s['flags'][r].index('best')]}" for r in far),
            "verdict": _verdict(len(mixed), len(far)) if far else FAILS,
        }
    )
    return out


def specialisation(rows: list[dict], r_dist: float = 1.0) -> dict | None:
    """§10: the two groups behave differently: paired t-test over the 10:10 episodes of group 0 vs 1 order and light."""
    o0, o1 = (
        column(rows, "order_g0", r_dist=r_dist, counts="10:10"),
        column(rows, "order_g1", r_dist=r_dist, counts="10:10"),
    )
    f0, f1 = (
        column(rows, "fitness_g0", r_dist=r_dist, counts="10:10"),
        column(rows, "fitness_g1", r_dist=r_dist, counts="10:10"),
    )
    if o0.size < 2:
        return None
    po = float(_scipy.ttest_rel(o0, o1).pvalue) if np.ptp(o0 - o1) > 0 else 1.0
    pf = float(_scipy.ttest_rel(f0, f1).pvalue) if np.ptp(f0 - f1) > 0 else 1.0
    aligner = 0 if o0.mean() > o1.mean() else 1
    ok = (po < ALPHA) + (pf < ALPHA)
    colour = ("green", "red")
    return {
        "key": "specialisation",
        "claim": "The two sub-groups evolve distinct behaviours (10:10 at r_dist 1: paired t-tests of group order and group light)",
        "paper": "red aligns more and leads from far away, green exploits near the source",
        "ours": (
            f"order g0 {o0.mean():.3f} vs g1 {o1.mean():.3f} (p {fmt_p(po)}); light g0 {f0.mean():.3f} vs g1 "
            f"{f1.mean():.3f} (p {fmt_p(pf)}); the more aligned group is {colour[aligner]}"
        ),
        "verdict": _verdict(ok, 2),
    }


def fixed_vs_adaptive_findings(scal: list[dict], rob: list[dict]) -> list[dict]:
    """§8.5–§8.7: the adaptive controller beats the fixed 1:1 split (checked for each regulator that ran)."""
    out = []
    if scal:
        s = summaries.scalability(scal).facts
        for label, by_n in s.items():
            better = [k for k, v in by_n.items() if v["adaptive"][0] > v["fixed"][0] and v["p"] < ALPHA]
            out.append(
                {
                    "key": f"scalability:{label}",
                    "claim": f"Scalability: adaptive (regulator `{label}`) is significantly better than fixed 1:1 at every swarm size",
                    "paper": "N = 10, 20, 50: p ≤ 0.05, 0.01, 0.001",
                    "ours": "; ".join(
                        f"N = {k}: {v['adaptive'][0]:.3f} vs {v['fixed'][0]:.3f}, p {fmt_p(v['p'])}"
                        for k, v in by_n.items()
                    ),
                    "verdict": _verdict(len(better), len(by_n)),
                }
            )
        by_n = next(iter(s.values()), {})
        means = [v["fixed"][0] for v in by_n.values()]
        rising = sum(a < b for a, b in zip(means, means[1:]))
        if means:
            out.append(
                {
                    "key": "fixed_rises",
                    "claim": "The fixed controller's fitness rises with the swarm size",
                    "paper": "0.35, 0.39, 0.47",
                    "ours": ", ".join(f"{m:.3f}" for m in means),
                    "verdict": _verdict(rising, len(means) - 1),
                }
            )
    if rob:
        for label, r in summaries.robustness(rob).facts.items():
            higher = [k for k, v in r.items() if v["adaptive"][0] > v["fixed"][0]]
            signif = [k for k, v in r.items() if v["p"] < ALPHA]
            out.append(
                {
                    "key": f"robustness:{label}",
                    "claim": f"Robustness: adaptive (regulator `{label}`) tends to be better in every new arena, not significantly one by one",
                    "paper": "higher in 3/3, significant in 0/3",
                    "ours": f"higher in {len(higher)}/{len(r)}, significant in {len(signif)}/{len(r)} ("
                    + ", ".join(f"{k} p {fmt_p(v['p'])}" for k, v in r.items())
                    + ")",
                    "verdict": HOLDS if len(higher) == len(r) and not signif else PARTLY if higher else FAILS,
                }
            )
    if scal and rob:
        for label, a in summaries.aggregate(scal, rob).facts.items():
            ok = a["adaptive"][0] > a["fixed"][0] and a["p_bonferroni"] < ALPHA
            out.append(
                {
                    "key": f"aggregate:{label}",
                    "claim": f"Aggregate: adaptive (regulator `{label}`) beats fixed 1:1 over the {a['comparisons']} conditions, significant with Bonferroni (× {a['comparisons']})",
                    "paper": f"{paper.AGGREGATE[1][0]:.2f} vs {paper.AGGREGATE[0][0]:.2f}, {paper.AGGREGATE[2]}",
                    "ours": (
                        f"{a['adaptive'][0]:.3f} vs {a['fixed'][0]:.3f} (n = {a['adaptive'][2]} each), t = {a['t']:.2f}, "
                        f"df = {a['df']}, p × {a['comparisons']} = {fmt_p(a['p_bonferroni'])}"
                    ),
                    "verdict": HOLDS if ok else FAILS,
                }
            )
    return out


def task_of(val: ValidationDirectory) -> str:
    """The fitness the validation's episodes were scored by (its task: `light` is the paper's, docs/tasks.md)."""
    for exp in ("retest", "ratios", "adaptive", "scalability", "robustness"):
        rows = val.rows(exp)
        if rows:
            return rows[0]["fitness_name"]
    return "light"


def findings(val: ValidationDirectory) -> list[dict]:
    """Every finding the opened validation directory has data for: claim, paper, ours, verdict. Under
    a task other than the light, the re-test's comparison with the paper's fitness has no meaning and
    is left out (the report says so); every other finding is a comparison within the run."""
    out = []
    retest = val.rows("retest") if task_of(val) == "light" else []
    ratios = val.rows("ratios")
    if retest:
        # one episode is noisy: judge by the mean of the same configuration in the ratio grid when there is one
        f = retest[0]["fitness"]
        same = (
            column(ratios, "fitness", r_dist=retest[0]["r_dist"], counts=retest[0]["counts"])
            if ratios
            else np.array([])
        )
        judged = float(same.mean()) if same.size else f
        ours = f"{f:.3f} (one episode)" + (
            f"; {judged:.3f} ± {same.std(ddof=1):.3f} over the {same.size} episodes of "
            f"the same configuration in the ratio grid"
            if same.size > 1
            else ""
        )
        out.append(
            {
                "key": "retest",
                "claim": "Re-test of the best controller at the training configuration: fitness (within 0.1 of the paper's)",
                "paper": f"≈ {paper.RETEST_FITNESS} (one episode)",
                "ours": ours,
                "verdict": "similar" if abs(judged - paper.RETEST_FITNESS) <= 0.1 else "differs",
            }
        )
    if ratios:
        out += ratio_findings(ratios)
        spec = specialisation(ratios)
        if spec:
            out.append(spec)
    if val.regulator is not None:
        p = val.regulator.p_green
        same = sum(math.isclose(a, b) for a, b in zip(p, paper.REGULATOR_P_GREEN))
        out.append(
            {
                "key": "regulator_rule",
                "claim": "The rule of §8.3 applied to our table gives the paper's regulator",
                "paper": ", ".join(f"{x:g}" for x in paper.REGULATOR_P_GREEN),
                "ours": ", ".join(f"{x:g}" for x in p),
                "verdict": _verdict(same, len(p)),
            }
        )
    adaptive = val.rows("adaptive")
    if adaptive:
        facts = summaries.adaptive(adaptive).facts
        fixed = next((v for k, v in facts.items() if not k.startswith("adaptive")), None)
        tests = {k: v for k, v in facts.items() if k.startswith("adaptive")}
        if fixed and tests:
            ok = sum(v["mean"] > fixed["mean"] and v["p"] < ALPHA for v in tests.values())
            out.append(
                {
                    "key": "adaptive_training",
                    "claim": "At the training configuration the adaptive controller beats the fixed 1:1 split",
                    "paper": "0.43 vs 0.39 (N = 20, p ≤ 0.01)",
                    "ours": f"fixed {fixed['mean']:.3f}; "
                    + "; ".join(f"{k} {v['mean']:.3f} (p {fmt_p(v['p'])})" for k, v in tests.items()),
                    "verdict": _verdict(ok, len(tests)),
                }
            )
    out += fixed_vs_adaptive_findings(val.rows("scalability"), val.rows("robustness"))
    return out
