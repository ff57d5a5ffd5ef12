"""Statistics of §8: Student's t-test (equal variances, two-sided) and Bonferroni, against scipy on fixed data."""

import numpy as np
import pytest
from scipy import stats

from hetswarm.experiments.stats import bonferroni, describe, stars, ttest

A = np.array([0.41, 0.38, 0.45, 0.52, 0.36, 0.40, 0.47, 0.43, 0.39, 0.44])
B = np.array([0.35, 0.33, 0.41, 0.30, 0.37, 0.36, 0.42, 0.31, 0.38])


def test_ttest_is_scipys_equal_variance_two_sided_test():
    """§8: two-sided Student's t-test with equal variances, df = n_a + n_b − 2."""
    ref = stats.ttest_ind(A, B, equal_var=True)
    res = ttest(A, B)
    assert res.t == pytest.approx(ref.statistic, rel=1e-12)
    assert res.p == pytest.approx(ref.pvalue, rel=1e-12)
    assert res.df == 17
    assert res.significant == (ref.pvalue < 0.05)


def test_ttest_matches_the_pooled_variance_formula():
    """§8: t = (mean_a − mean_b) / (s_p·√(1/n_a + 1/n_b)), s_p² pooled; p = 2·P(T_df > |t|)."""
    na, nb = A.size, B.size
    sp2 = ((na - 1) * A.var(ddof=1) + (nb - 1) * B.var(ddof=1)) / (na + nb - 2)
    t = (A.mean() - B.mean()) / np.sqrt(sp2 * (1 / na + 1 / nb))
    res = ttest(A, B)
    assert res.t == pytest.approx(t, rel=1e-10)
    assert res.p == pytest.approx(2 * stats.t.sf(abs(t), na + nb - 2), rel=1e-8)
    assert ttest(B, A).t == pytest.approx(-t, rel=1e-10)


def test_df_is_118_for_60_vs_60():
    """§8: df = 118 for 60 repetitions against 60."""
    rng = np.random.default_rng(0)
    assert ttest(rng.random(60), rng.random(60)).df == 118


def test_identical_constant_samples_are_no_difference():
    """Two identical constant samples: t = 0, p = 1 (scipy answers NaN)."""
    res = ttest([0.5] * 5, [0.5] * 5)
    assert (res.t, res.p) == (0.0, 1.0)


def test_bonferroni_multiplies_by_the_number_of_comparisons_capped_at_1():
    """§8.7: Bonferroni for 6 comparisons: p·6, at most 1."""
    p = np.array([0.001, 0.01, 0.02, 0.2, 0.5, 0.0083])
    assert np.allclose(bonferroni(p, 6), [0.006, 0.06, 0.12, 1.0, 1.0, 0.0498])
    assert np.allclose(bonferroni(p), bonferroni(p, 6))


def test_describe_uses_the_sample_sd():
    mean, sd, n = describe([1.0, 2.0, 3.0, float("nan")])
    assert (mean, sd, n) == (2.0, 1.0, 3)


def test_stars():
    assert [stars(p) for p in (0.0005, 0.005, 0.03, 0.2, float("nan"))] == ["***", "**", "*", "ns", "–"]
