"""The statistics of SPEC §8: Student's t-test with equal variances (scipy) and Bonferroni."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

ALPHA = 0.05  # §8: significance level


@dataclass(frozen=True)
class TTest:
    """A two-sided, equal-variance two-sample t-test of a against b (§8)."""

    t: float
    df: int
    p: float
    mean_a: float
    mean_b: float

    @property
    def significant(self) -> bool:
        return bool(self.p < ALPHA)


def describe(values) -> tuple[float, float, int]:
    """Mean, sample sd (ddof = 1; NaN for one value) and n of the finite values."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan"), 0
    sd = float(v.std(ddof=1)) if v.size > 1 else float("nan")
    return float(v.mean()), sd, int(v.size)


def ttest(a, b) -> TTest:
    """Student's t-test, two-sided, equal variances: df = n_a + n_b − 2 (118 for 60 vs 60, §8)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    df = a.size + b.size - 2
    if a.size < 2 or b.size < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        # scipy answers NaN here; identical constant samples are "no difference"
        same = a.size and b.size and np.all(a == a[0]) and np.all(b == a[0])
        return TTest(
            0.0 if same else float("nan"),
            df,
            1.0 if same else float("nan"),
            float(a.mean()) if a.size else float("nan"),
            float(b.mean()) if b.size else float("nan"),
        )
    res = stats.ttest_ind(a, b, equal_var=True)
    return TTest(float(res.statistic), int(df), float(res.pvalue), float(a.mean()), float(b.mean()))


def bonferroni(p_values, m: int | None = None) -> np.ndarray:
    """Bonferroni-adjusted p-values: min(1, m·p), m = the number of comparisons (§8.7)."""
    p = np.asarray(p_values, dtype=np.float64)
    m = p.size if m is None else int(m)
    return np.minimum(1.0, p * m)


def stars(p: float) -> str:
    """The usual significance stars: *** p ≤ 0.001, ** ≤ 0.01, * < 0.05, 'ns' otherwise."""
    if p is None or not math.isfinite(p):
        return "–"
    if p <= 0.001:
        return "***"
    if p <= 0.01:
        return "**"
    if p < ALPHA:
        return "*"
    return "ns"


def fmt_p(p: float) -> str:
    """p-value for tables: three significant digits, '< 1e-10' below that."""
    if p is None or not math.isfinite(p):
        return "–"
    return "< 1e-10" if p < 1e-10 else f"{p:.3g}"
