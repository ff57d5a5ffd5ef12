"""The transfer to rigid-body physics (docs/physics.md): each finding at the training configuration under
the kinematic engine and MuJoCo's, on the same spawns, and the gap between them.

The rows are the `transfer` experiment's (hetswarm.experiments.registry): per controller variant (the
validated controller's counts, the fixed 1:1 split, the adaptive controller) the same episode seeds
under both engines, so each episode has its twin and a gap is a paired difference (paired t-test).
The findings: the fitness, the order, the groups' roles (which group finds more light and which
aligns more, SPEC §10) and the adaptive − fixed effect with §8's Student's t-test in each engine.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as scipy_stats

from hetswarm.experiments import meta
from hetswarm.experiments.stats import ALPHA, describe, fmt_p, stars, ttest
from hetswarm.experiments.summaries import Summary, ms
from hetswarm.experiments.tidy import markdown_table

ENGINES = ("kinematic", "mujoco")


def _variant(r: dict) -> str:
    return r["counts"] if r["controller"] == "fixed" else f"adaptive ({r['regulator']}, {r['period']:g} s)"


def _values(rows: list[dict], variant: str, engine: str, column: str) -> np.ndarray:
    """`column` of one variant under one engine, in repetition order (the pairing of §9's seeds)."""
    mine = sorted((r for r in rows if _variant(r) == variant and r["engine"] == engine), key=lambda r: r["repetition"])
    return np.array([r[column] for r in mine], dtype=np.float64)


def paired_gap(kinematic: np.ndarray, mujoco: np.ndarray) -> dict:
    """Mean of mujoco − kinematic over paired episodes, its 95 % confidence interval (`meta.paired`)
    and the paired t-test's p."""
    d = mujoco - kinematic
    n = d.size
    mean = float(d.mean()) if n else math.nan
    if n < 2:
        return {"gap": mean, "low": mean, "high": mean, "p": math.nan, "n": n}
    if np.ptp(d) == 0:  # every twin differs by the same amount: no difference, or a certain one
        return {"gap": mean, "low": mean, "high": mean, "p": 1.0 if mean == 0 else 0.0, "n": n}
    e = meta.paired(mujoco, kinematic)
    p = float(scipy_stats.ttest_rel(mujoco, kinematic).pvalue)
    return {"gap": e.estimate, "low": e.low, "high": e.high, "p": p, "n": n}


def _gap_text(g: dict) -> str:
    if not math.isfinite(g["gap"]):
        return "–"
    return f"{g['gap']:+.3f} [{g['low']:+.3f}, {g['high']:+.3f}]"


def _roles(rows: list[dict], variant: str, engine: str) -> dict:
    """Each group's mean fitness and order, and which group leads in each (SPEC §10's two roles): the
    lead of group 0 over group 1 within each episode, tested over the episodes (paired t-test)."""
    out = {}
    for metric in ("fitness", "order"):
        g0, g1 = (_values(rows, variant, engine, f"{metric}_g{g}") for g in (0, 1))
        out[f"{metric}_g0"], out[f"{metric}_g1"] = describe(g0)[0], describe(g1)[0]
        lead = paired_gap(g1, g0)  # group 0 − group 1, episode by episode
        out[f"{metric}_lead"] = {"gap": lead["gap"], "p": lead["p"], "group": _lead(lead)}
    return out


def _lead(gap: dict) -> str:
    """Which group leads: 'group 0' or 'group 1' where the paired test says so (p < 0.05), else '–'."""
    if not (math.isfinite(gap["gap"]) and math.isfinite(gap["p"])) or gap["p"] >= ALPHA or gap["gap"] == 0:
        return "–"
    return "group 0" if gap["gap"] > 0 else "group 1"


def _role_verdict(kinematic: dict, mujoco: dict) -> str:
    """'holds' (the same group leads under both engines), 'changes' (each engine names another), or
    'not clear' (no significant lead under one of them)."""
    if "–" in (kinematic["group"], mujoco["group"]):
        return "not clear"
    return "holds" if kinematic["group"] == mujoco["group"] else "changes"


def summary(rows: list[dict], engine: str = "") -> Summary:
    """The transfer tables: per variant the fitness and order under each engine and their paired gap;
    the groups' roles; the adaptive − fixed effect per engine (docs/physics.md). `engine`: a line
    naming the rigid-body engine (`hetswarm.sim.physics.describe`)."""
    variants = list(dict.fromkeys(_variant(r) for r in rows))
    header = ["variant", "metric", "kinematic_mean", "kinematic_sd", "mujoco_mean", "mujoco_sd", "gap", "gap_low"]
    header += ["gap_high", "p_paired", "n"]
    body, md_body, facts = [], [], {"variants": {}, "roles": {}, "effect": {}}
    for v in variants:
        facts["variants"][v] = {}
        for metric in ("fitness", "order"):
            k, m = _values(rows, v, "kinematic", metric), _values(rows, v, "mujoco", metric)
            (km, ksd, _), (mm, msd, _) = describe(k), describe(m)
            g = paired_gap(k, m) if k.size == m.size else {"gap": math.nan, "low": math.nan, "high": math.nan}
            g.setdefault("p", math.nan), g.setdefault("n", min(k.size, m.size))
            body.append([v, metric, km, ksd, mm, msd, g["gap"], g["low"], g["high"], g["p"], g["n"]])
            md_body.append(
                [v, metric, ms(km, ksd), ms(mm, msd), _gap_text(g), f"{fmt_p(g['p'])} {stars(g['p'])}", g["n"]]
            )
            facts["variants"][v][metric] = {"kinematic": km, "mujoco": mm, **g}
    md = f"Rigid bodies: {engine}.\n\n" if engine else ""
    md += markdown_table(
        ["controller", "metric", "kinematic", "mujoco", "gap, mujoco − kinematic [95 % CI]", "p (paired)", "n"], md_body
    )
    md += "\n\n" + _roles_markdown(rows, variants, facts)
    md += "\n\n" + _effect_markdown(rows, variants, facts)
    return Summary(header, body, md, facts)


def _roles_markdown(rows, variants, facts) -> str:
    fixed = [v for v in variants if not v.startswith("adaptive")]
    md_body, verdicts = [], []
    for v in fixed:
        roles = {e: _roles(rows, v, e) for e in ENGINES}
        kept = {
            m: _role_verdict(roles["kinematic"][f"{m}_lead"], roles["mujoco"][f"{m}_lead"])
            for m in ("fitness", "order")
        }
        facts["roles"][v] = {**roles, "verdict": kept}
        for e in ENGINES:
            r = roles[e]
            md_body.append(
                [
                    v,
                    e,
                    f"{r['fitness_g0']:.3f} / {r['fitness_g1']:.3f}",
                    f"{r['fitness_lead']['group']} (p {fmt_p(r['fitness_lead']['p'])})",
                    f"{r['order_g0']:.3f} / {r['order_g1']:.3f}",
                    f"{r['order_lead']['group']} (p {fmt_p(r['order_lead']['p'])})",
                ]
            )
        verdicts.append(
            f"- {v}: the group finding more light {kept['fitness']}; the more aligned group {kept['order']}"
        )
    table = markdown_table(
        ["controller", "engine", "fitness g0 / g1", "more light", "order g0 / g1", "more aligned"], md_body
    )
    return (
        "Group roles (SPEC §10: one group aligns more, the other exploits near the source; a lead is a "
        "paired t-test of group 0 − group 1 over the episodes, p < 0.05):\n\n" + table + "\n\n" + "\n".join(verdicts)
    )


def _effect_markdown(rows, variants, facts) -> str:
    adaptive = [v for v in variants if v.startswith("adaptive")]
    fixed = [v for v in variants if not v.startswith("adaptive")]
    if not adaptive or not fixed:
        return ""
    base = fixed[-1]  # the fixed 1:1 split (listed after the validated controller's own counts)
    md_body, lines = [], []
    for v in adaptive:
        effect = {}
        for e in ENGINES:
            a, f = _values(rows, v, e, "fitness"), _values(rows, base, e, "fitness")
            test = ttest(a, f)
            effect[e] = {"effect": test.mean_a - test.mean_b, "t": test.t, "df": test.df, "p": test.p}
            md_body.append(
                [
                    v,
                    base,
                    e,
                    f"{test.mean_a - test.mean_b:+.3f}",
                    f"{test.t:.2f}",
                    test.df,
                    f"{fmt_p(test.p)} {stars(test.p)}",
                ]
            )
        same = np.sign(effect["kinematic"]["effect"]) == np.sign(effect["mujoco"]["effect"])
        both = all(effect[e]["p"] < ALPHA for e in ENGINES)
        effect["survives"] = bool(same and (both or all(effect[e]["p"] >= ALPHA for e in ENGINES)))
        facts["effect"][v] = effect
        lines.append(
            f"- {v} − {base}: {'the same' if effect['survives'] else 'not the same'} finding under both engines "
            f"(kinematic p = {fmt_p(effect['kinematic']['p'])}, mujoco p = {fmt_p(effect['mujoco']['p'])})"
        )
    table = markdown_table(["controller", "vs", "engine", "effect (mean)", "t", "df", "p (§8)"], md_body)
    return (
        "Adaptive − fixed (SPEC §8.4, Student's t-test with equal variances):\n\n" + table + "\n\n" + "\n".join(lines)
    )
