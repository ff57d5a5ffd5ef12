"""Effect sizes across evolution seeds (docs/replication.md): per-seed intervals and a random-effects pool.

One evolution seed is one draw of the evolution's randomness (SPEC §7, §9), so a finding is judged
by its effect over several seeds: each seed's estimate with a 95 % interval from its validation
repetitions (§8), pooled with a DerSimonian–Laird random-effects mean whose interval is the
Hartung–Knapp one (t with k − 1 df, ad-hoc corrected). Random, not fixed, effects: the seeds are a sample of the
evolutions one could have run, and the spread between them is part of what a reader must see.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

LEVEL = 0.95  # every interval of a replication is a 95 % one


@dataclass(frozen=True)
class Estimate:
    """One seed's effect: the estimate, its standard error, df and 95 % interval; `n` episodes per arm."""

    estimate: float
    se: float
    df: float
    low: float
    high: float
    n: int
    method: str

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Pooled:
    """A random-effects mean over k seeds: mean, se, interval, τ², I², Cochran's Q."""

    mean: float
    se: float
    low: float
    high: float
    tau2: float
    i2: float
    q: float
    k: int
    method: str = "DerSimonian–Laird, Hartung–Knapp interval (ad-hoc corrected)"

    def to_dict(self) -> dict:
        return asdict(self)


NAN_ESTIMATE = Estimate(math.nan, math.nan, math.nan, math.nan, math.nan, 0, "none")


def _finite(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return x[np.isfinite(x)]


def welch(a, b, level: float = LEVEL) -> Estimate:
    """mean(a) − mean(b) with Welch's interval: se = √(s²a/na + s²b/nb), Welch–Satterthwaite df."""
    a, b = _finite(a), _finite(b)
    if a.size < 2 or b.size < 2:
        return NAN_ESTIMATE
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    diff, se = float(a.mean() - b.mean()), math.sqrt(va + vb)
    if se == 0:  # both arms constant: the difference is exact
        return Estimate(diff, 0.0, math.inf, diff, diff, min(a.size, b.size), "Welch")
    df = (va + vb) ** 2 / (va**2 / (a.size - 1) + vb**2 / (b.size - 1))
    half = float(stats.t.ppf(0.5 + level / 2, df)) * se
    return Estimate(diff, se, float(df), diff - half, diff + half, min(a.size, b.size), "Welch")


def paired(a, b, level: float = LEVEL) -> Estimate:
    """mean(a − b) over pairs (the same episodes, e.g. group 0 vs group 1) with the paired t interval."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    d = _finite(a - b)
    if d.size < 2:
        return NAN_ESTIMATE
    diff, se = float(d.mean()), float(d.std(ddof=1) / math.sqrt(d.size))
    half = float(stats.t.ppf(0.5 + level / 2, d.size - 1)) * se
    return Estimate(diff, se, float(d.size - 1), diff - half, diff + half, int(d.size), "paired t")


def random_effects(estimates, ses, level: float = LEVEL) -> Pooled:
    """DerSimonian–Laird random-effects mean of per-seed estimates y_i with standard errors s_i.

    w_i = 1/s_i², Q = Σ w_i (y_i − ȳ_w)², τ² = max(0, (Q − (k−1)) / (Σw − Σw²/Σw)), w*_i = 1/(s_i² + τ²),
    μ = Σ w*_i y_i / Σ w*_i; Hartung–Knapp: Var(μ) = Σ w*_i (y_i − μ)² / ((k − 1) Σ w*_i), interval
    μ ± t_{k−1} √max(Var, 1/Σw*) (the ad-hoc corrected HK); I² = max(0, (Q − (k − 1)) / Q). One seed: its own estimate, interval and no τ².
    """
    y, s = np.asarray(estimates, dtype=np.float64), np.asarray(ses, dtype=np.float64)
    keep = np.isfinite(y) & np.isfinite(s)
    y, s = y[keep], s[keep]
    k = int(y.size)
    if k == 0:
        return Pooled(math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, 0)
    # a seed whose arms were constant (se 0) would take all the weight: give it the smallest positive se
    floor = s[s > 0].min() if np.any(s > 0) else 1e-12
    v = np.maximum(s, floor) ** 2
    if k == 1:
        z = float(stats.norm.ppf(0.5 + level / 2))
        m, se = float(y[0]), float(s[0])
        return Pooled(m, se, m - z * se, m + z * se, math.nan, math.nan, 0.0, 1, "one seed: its own estimate, z")
    w = 1.0 / v
    ybar = float(np.sum(w * y) / np.sum(w))
    q = float(np.sum(w * (y - ybar) ** 2))
    c = float(np.sum(w) - np.sum(w**2) / np.sum(w))
    tau2 = max(0.0, (q - (k - 1)) / c) if c > 0 else 0.0
    ws = 1.0 / (v + tau2)
    mu = float(np.sum(ws * y) / np.sum(ws))
    var_hk = float(np.sum(ws * (y - mu) ** 2) / ((k - 1) * np.sum(ws)))
    # the ad-hoc correction (Knapp & Hartung 2003; Röver et al. 2015): never narrower than the DL
    # variance 1/Σw*, which plain HK can be when a few seeds happen to agree more than their errors say
    se = math.sqrt(max(var_hk, 1.0 / float(np.sum(ws))))
    half = float(stats.t.ppf(0.5 + level / 2, k - 1)) * se
    i2 = max(0.0, (q - (k - 1)) / q) if q > 0 else 0.0
    return Pooled(mu, se, mu - half, mu + half, float(tau2), float(i2), q, k)


def consistency(verdicts: list[str | None]) -> dict:
    """'holds in k of n' and fragile (§10's findings): fragile when the seeds' verdicts differ."""
    given = [v for v in verdicts if v is not None]
    holds = sum(v in ("holds", "similar") for v in given)
    fragile = len(set(given)) > 1
    return {"holds": holds, "n": len(given), "fragile": fragile, "text": f"holds in {holds} of {len(given)}"}
