"""Per-experiment summary tables from the tidy rows: mean ± sd, n, t-tests, best cells (SPEC §8)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hetswarm.experiments import paper
from hetswarm.experiments.regulator import BAND_R_DIST, best_ratio
from hetswarm.experiments.stats import ALPHA, bonferroni, describe, fmt_p, stars, ttest
from hetswarm.experiments.tidy import column, markdown_table
from hetswarm.model.regulator import Regulator


@dataclass
class Summary:
    """A summary table (header + body, for CSV), its Markdown, and the facts the report reads."""

    header: list[str]
    body: list[list]
    markdown: str
    facts: dict = field(default_factory=dict)


def ms(mean: float, sd: float, digits: int = 3) -> str:
    """'mean ± sd' (just the mean when sd is undefined)."""
    if not math.isfinite(mean):
        return "–"
    return f"{mean:.{digits}f}" if not math.isfinite(sd) else f"{mean:.{digits}f} ± {sd:.{digits}f}"


def _ratio_labels(rows) -> list[str]:
    seen = []
    for r in rows:
        if r["counts"] not in seen:
            seen.append(r["counts"])
    return seen


def ratios(rows: list[dict]) -> Summary:
    """§8.2: mean fitness per r_dist × ratio; per row the best and those not significantly different."""
    labels = _ratio_labels(rows)
    counts = [tuple(int(x) for x in c.split(":")) for c in labels]
    r_dists = sorted({r["r_dist"] for r in rows})
    header = [
        "r_dist",
        "counts",
        "mean",
        "sd",
        "n",
        "t_vs_best",
        "df",
        "p_vs_best",
        "best",
        "not_sig_from_best",
        "regulator_pick",
        "paper_mean",
    ]
    body, grid, flags = [], {}, {}
    for rd in r_dists:
        samples = [column(rows, "fitness", r_dist=rd, counts=c) for c in labels]
        stats = [describe(s) for s in samples]
        means = [s[0] for s in stats]
        best = int(np.nanargmax(means))
        pick = best_ratio(means, counts)
        grid[rd] = means
        row_flags = []
        for i, c in enumerate(labels):
            test = ttest(samples[best], samples[i]) if i != best else None
            ns = test is not None and not (test.p < ALPHA)
            row_flags.append("best" if i == best else "ns" if ns else "")
            pm = (
                paper.RATIOS.get(rd, (math.nan,) * 5)[paper.RATIO_COUNTS.index(c)]
                if c in paper.RATIO_COUNTS
                else math.nan
            )
            body.append(
                [
                    rd,
                    c,
                    stats[i][0],
                    stats[i][1],
                    stats[i][2],
                    test.t if test else math.nan,
                    test.df if test else "",
                    test.p if test else math.nan,
                    i == best,
                    ns,
                    i == pick,
                    pm,
                ]
            )
        flags[rd] = row_flags
    md_body = []
    for rd in r_dists:
        cells = []
        for i, c in enumerate(labels):
            m = grid[rd][i]
            pm = (
                paper.RATIOS.get(rd, (math.nan,) * 5)[paper.RATIO_COUNTS.index(c)]
                if c in paper.RATIO_COUNTS
                else math.nan
            )
            text = f"{m:.3f}"
            text = f"**{text}**" if flags[rd][i] == "best" else f"{text}†" if flags[rd][i] == "ns" else text
            cells.append(text + (f" ({pm:.2f})" if math.isfinite(pm) else ""))
        md_body.append([f"{rd:g}"] + cells)
    md = markdown_table(["r_dist"] + labels, md_body)
    md += (
        "\nMean fitness over the episodes of each cell (paper's value in brackets, SPEC §10). "
        "**Bold**: best of the row; †: not significantly different from the best "
        "(two-sided Student's t-test, equal variances, α = 0.05).\n"
    )
    return Summary(
        header, body, md, {"labels": labels, "counts": counts, "r_dists": r_dists, "means": grid, "flags": flags}
    )


def _variant(r: dict) -> str:
    return r["counts"] if r["controller"] == "fixed" else f"adaptive ({r['regulator']}, {r['period']:g} s)"


def adaptive(rows: list[dict]) -> Summary:
    """§8.4: the fixed 1:1 split vs each regulator at the training configuration."""
    variants = list(dict.fromkeys(_variant(r) for r in rows))
    fixed = [v for v in variants if not v.startswith("adaptive")]
    base = np.array([r["fitness"] for r in rows if _variant(r) == fixed[0]]) if fixed else np.array([])
    header = ["controller", "mean", "sd", "n", "t_vs_fixed", "df", "p_vs_fixed"]
    body, md_body, facts = [], [], {}
    for v in variants:
        x = np.array([r["fitness"] for r in rows if _variant(r) == v])
        m, sd, n = describe(x)
        test = ttest(x, base) if v.startswith("adaptive") and base.size else None
        body.append([v, m, sd, n, test.t if test else math.nan, test.df if test else "", test.p if test else math.nan])
        md_body.append(
            [
                v,
                ms(m, sd),
                n,
                f"{test.t:.2f}" if test else "",
                test.df if test else "",
                f"{fmt_p(test.p)} {stars(test.p)}" if test else "",
            ]
        )
        facts[v] = {"mean": m, "sd": sd, "n": n, "p": test.p if test else math.nan}
    md = markdown_table(["controller", "fitness (mean ± sd)", "n", "t vs fixed", "df", "p"], md_body)
    return Summary(header, body, md, facts)


def periods(rows: list[dict]) -> Summary:
    """§8.4: mean fitness ± sd against the regulator period; t-test of each period against 5 s."""
    ps = sorted({r["period"] for r in rows})
    ref = column(rows, "fitness", period=5.0) if 5.0 in ps else np.array([])
    header = ["period", "mean", "sd", "n", "t_vs_5s", "df", "p_vs_5s"]
    body, md_body = [], []
    for p in ps:
        x = column(rows, "fitness", period=p)
        m, sd, n = describe(x)
        test = ttest(x, ref) if p != 5.0 and ref.size else None
        body.append([p, m, sd, n, test.t if test else math.nan, test.df if test else "", test.p if test else math.nan])
        md_body.append([f"{p:g}", ms(m, sd), n, f"{fmt_p(test.p)} {stars(test.p)}" if test else "(reference)"])
    md = markdown_table(["period (s)", "fitness (mean ± sd)", "n", "p vs 5 s"], md_body)
    return Summary(header, body, md, {"periods": ps, "means": [b[1] for b in body], "sds": [b[2] for b in body]})


def regulator_labels(rows: list[dict]) -> list[str]:
    """The regulators of the adaptive rows, in the order they ran (the main one first)."""
    return list(dict.fromkeys(r["regulator"] for r in rows if r["controller"] == "adaptive"))


def _fixed_vs_adaptive(rows: list[dict], key: str, paper_values: dict) -> Summary:
    """§8.5, §8.6: per condition (N or arena) the fixed 1:1 split vs the adaptive controller, per regulator.

    facts[regulator][condition] = {fixed: (mean, sd, n), adaptive: (mean, sd, n), t, df, p}.
    """
    keys = list(dict.fromkeys(r[key] for r in rows))
    if key == "n_robots":
        keys.sort()  # §8.5: ascending N, whatever order the rows were written in
    header = [
        key,
        "regulator",
        "fixed_mean",
        "fixed_sd",
        "fixed_n",
        "adaptive_mean",
        "adaptive_sd",
        "adaptive_n",
        "t",
        "df",
        "p",
        "paper_fixed",
        "paper_adaptive",
        "paper_significance",
    ]
    body, md_body, facts = [], [], {}
    for label in regulator_labels(rows):
        facts[label] = {}
        for k in keys:
            f = column(rows, "fitness", **{key: k, "controller": "fixed"})
            a = column(rows, "fitness", **{key: k, "controller": "adaptive", "regulator": label})
            (fm, fsd, fn), (am, asd, an) = describe(f), describe(a)
            test = ttest(a, f)
            pf, pa, psig = paper_values.get(k, ((math.nan, math.nan), (math.nan, math.nan), ""))
            body.append([k, label, fm, fsd, fn, am, asd, an, test.t, test.df, test.p, pf[0], pa[0], psig])
            paper_cells = (
                [f"{pf[0]:.2f} ± {pf[1]:.2g}", f"{pa[0]:.2f} ± {pa[1]:.2g}", psig]
                if math.isfinite(pf[0])
                else ["–"] * 3
            )
            md_body.append(
                [
                    f"N = {k}" if key == "n_robots" else k,
                    label,
                    ms(fm, fsd),
                    ms(am, asd),
                    f"{test.t:.2f}",
                    test.df,
                    f"{fmt_p(test.p)} {stars(test.p)}",
                    *paper_cells,
                ]
            )
            facts[label][k] = {
                "fixed": (fm, fsd, fn),
                "adaptive": (am, asd, an),
                "t": test.t,
                "df": test.df,
                "p": test.p,
            }
    md = markdown_table(
        [
            ("N" if key == "n_robots" else "arena"),
            "regulator",
            "fixed 1:1",
            "adaptive",
            "t",
            "df",
            "p",
            "paper: fixed",
            "paper: adaptive",
            "paper: p",
        ],
        md_body,
    )
    md += (
        "\nFitness mean ± sd; t-test of adaptive against fixed on the same spawns (two-sided, equal variances). "
        "The paper's adaptive controller used its own regulator (`paper`).\n"
    )
    return Summary(header, body, md, facts)


def scalability(rows: list[dict]) -> Summary:
    return _fixed_vs_adaptive(rows, "n_robots", paper.SCALABILITY)


def robustness(rows: list[dict]) -> Summary:
    return _fixed_vs_adaptive(rows, "arena", paper.ROBUSTNESS)


def aggregate(scal_rows: list[dict], rob_rows: list[dict]) -> Summary:
    """§8.7: the scalability and robustness conditions pooled (6 at the paper's sizes), fixed vs adaptive,
    Bonferroni over as many comparisons as conditions; per regulator.

    facts[regulator] = {fixed, adaptive: (mean, sd, n), t, df, p, p_bonferroni, comparisons, per_condition}.
    """
    header = [
        "regulator",
        "condition",
        "fixed_mean",
        "fixed_sd",
        "fixed_n",
        "adaptive_mean",
        "adaptive_sd",
        "adaptive_n",
        "t",
        "df",
        "p",
        "p_bonferroni",
    ]
    body, md_body, facts = [], [], {}
    labels = [x for x in regulator_labels(scal_rows) if x in regulator_labels(rob_rows)]
    # §8.7's 6 comparisons at the paper's sizes; `validate --sizes` runs other sizes
    m = len({r["n_robots"] for r in scal_rows}) + len({r["arena"] for r in rob_rows})
    for label in labels:
        conditions = [
            (
                f"N = {k}",
                column(scal_rows, "fitness", n_robots=k, controller="fixed"),
                column(scal_rows, "fitness", n_robots=k, controller="adaptive", regulator=label),
            )
            for k in sorted(dict.fromkeys(r["n_robots"] for r in scal_rows))
        ]
        conditions += [
            (
                k,
                column(rob_rows, "fitness", arena=k, controller="fixed"),
                column(rob_rows, "fitness", arena=k, controller="adaptive", regulator=label),
            )
            for k in dict.fromkeys(r["arena"] for r in rob_rows)
        ]
        tests = [ttest(a, f) for _, f, a in conditions]
        adjusted = bonferroni([t.p for t in tests], m)
        fixed = np.concatenate([f for _, f, _ in conditions])
        adapt = np.concatenate([a for _, _, a in conditions])
        pooled = ttest(adapt, fixed)
        pooled_adj = float(bonferroni([pooled.p], m)[0])
        for (name, f, a), test, adj in zip(conditions, tests, adjusted):
            (fm, fsd, fn), (am, asd, an) = describe(f), describe(a)
            body.append([label, name, fm, fsd, fn, am, asd, an, test.t, test.df, test.p, adj])
            md_body.append(
                [
                    label,
                    name,
                    ms(fm, fsd),
                    ms(am, asd),
                    f"{test.t:.2f}",
                    test.df,
                    fmt_p(test.p),
                    f"{fmt_p(adj)} {stars(adj)}",
                ]
            )
        (fm, fsd, fn), (am, asd, an) = describe(fixed), describe(adapt)
        body.append([label, "pooled", fm, fsd, fn, am, asd, an, pooled.t, pooled.df, pooled.p, pooled_adj])
        md_body.append(
            [
                label,
                f"**pooled** (n = {fn} vs {an})",
                ms(fm, fsd),
                ms(am, asd),
                f"{pooled.t:.2f}",
                pooled.df,
                fmt_p(pooled.p),
                f"{fmt_p(pooled_adj)} {stars(pooled_adj)}",
            ]
        )
        facts[label] = {
            "fixed": (fm, fsd, fn),
            "adaptive": (am, asd, an),
            "t": pooled.t,
            "df": pooled.df,
            "p": pooled.p,
            "p_bonferroni": pooled_adj,
            "comparisons": m,
            "per_condition": {n: (t.p, float(adj)) for (n, _, _), t, adj in zip(conditions, tests, adjusted)},
        }
    (pf, pa, psig) = paper.AGGREGATE
    md_body.append(
        [
            "*the paper's result*",
            "pooled (n = 360 vs 360)",
            f"{pf[0]:.2f} ± {pf[1]:.2f}",
            f"{pa[0]:.2f} ± {pa[1]:.2f}",
            "",
            "718",
            psig,
            "",
        ]
    )
    md = markdown_table(
        ["regulator", "condition", "fixed 1:1", "adaptive", "t", "df", "p", f"p × {m} (Bonferroni)"], md_body
    )
    return Summary(header, body, md, facts)


def retest(rows: list[dict]) -> Summary:
    """§8.1: the re-test episode's fitness, per-group fitness and mean order."""
    r = rows[0]
    header = ["fitness", "fitness_g0", "fitness_g1", "order", "order_g0", "order_g1", "paper_fitness"]
    body = [
        [r["fitness"], r["fitness_g0"], r["fitness_g1"], r["order"], r["order_g0"], r["order_g1"], paper.RETEST_FITNESS]
    ]
    md = markdown_table(
        ["", "swarm", "group 0 (green)", "group 1 (red)", "paper (swarm)"],
        [
            [
                "fitness",
                f"{r['fitness']:.3f}",
                f"{r['fitness_g0']:.3f}",
                f"{r['fitness_g1']:.3f}",
                f"{paper.RETEST_FITNESS:.2f}",
            ],
            ["mean order Φ", f"{r['order']:.3f}", f"{r['order_g0']:.3f}", f"{r['order_g1']:.3f}", "–"],
        ],
    )
    return Summary(header, body, md, dict(r))


def regulator_summary(reg: Regulator, picks: list[int], labels: list[str]) -> Summary:
    """§8.3: one row per light band: its range, the r_dist it stands for, the best ratio and P_green."""
    edges = (math.inf,) + reg.thresholds + (-math.inf,)
    header = ["band", "light_above", "light_at_most", "r_dist", "best_ratio", "p_green", "paper_p_green"]
    body = [
        [b, edges[b + 1], edges[b], BAND_R_DIST[b], labels[picks[b]], reg.p_green[b], paper.REGULATOR_P_GREEN[b]]
        for b in range(len(picks))
    ]
    md_body = [
        [
            b,
            _band_text(edges[b + 1], edges[b]),
            f"{BAND_R_DIST[b]:g}{'+' if b == len(picks) - 1 else ''}",
            labels[picks[b]],
            f"{reg.p_green[b]:.2f}",
            f"{paper.REGULATOR_P_GREEN[b]:.2f}",
        ]
        for b in range(len(picks))
    ]
    md = markdown_table(
        ["band", "light ℓ", "r_dist", "best ratio (ours)", "P_green (ours)", "P_green (paper)"], md_body
    )
    return Summary(header, body, md, {"regulator": reg, "picks": picks})


def _band_text(low: float, high: float) -> str:
    if math.isinf(high):
        return f"ℓ > {low:g}"
    if math.isinf(low):
        return f"ℓ ≤ {high:g}"
    return f"{low:g} < ℓ ≤ {high:g}"
