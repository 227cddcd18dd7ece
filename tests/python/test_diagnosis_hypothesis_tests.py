"""The hypothesis tests of the gap diagnosis (rockfill.diagnosis.statistics.hypothesis_tests,
docs/diagnosis-statistics.md): Clopper-Pearson intervals, the boundary LRT, the sum-of-squares
reference, Holm and Benjamini-Hochberg. Every tolerance is derived from the sample size (a
standard error), so a wrong estimator or a wrong p-value fails."""
import math

import numpy as np
import pytest
from scipy import stats

from rockfill.diagnosis.statistics import hypothesis_tests as dstats


def test_clopper_pearson_interval_has_its_closed_forms_and_covers_at_least_its_level():
    # with no success (all successes) the bound solves (1 - p)^n = 0.025 (p^n = 0.025)
    assert dstats.clopper_pearson(0, 5) == (0.0, pytest.approx(1 - 0.025 ** 0.2))
    assert dstats.clopper_pearson(5, 5) == (pytest.approx(0.025 ** 0.2), 1.0)
    lo, hi = dstats.clopper_pearson(3, 8)
    assert dstats.clopper_pearson(5, 8) == (pytest.approx(1 - hi), pytest.approx(1 - lo))
    n = 8
    bounds = [dstats.clopper_pearson(k, n) for k in range(n + 1)]
    for p in np.linspace(0.01, 0.99, 99):  # exact coverage over the binomial's outcomes
        cover = sum(stats.binom.pmf(k, n, p) for k, (a, b) in enumerate(bounds) if a <= p <= b)
        assert cover >= 0.95 - 1e-12
    with pytest.raises(ValueError, match="k = 6, n = 5"):
        dstats.clopper_pearson(6, 5)


def test_boundary_lrt_pvalue_is_half_the_chi2_tail():
    lam = np.array([-1e-9, 0.0, 1.0, 2.7055, 9.0])
    p = dstats.boundary_lrt_pvalue(lam)
    np.testing.assert_allclose(p[:2], 1.0)
    np.testing.assert_allclose(p[2:], 0.5 * stats.chi2.sf(lam[2:], 1))
    assert abs(dstats.boundary_lrt_pvalue(2.7055) - 0.05) < 1e-4
    crit = dstats.boundary_lrt_critical_value(0.05)
    assert abs(crit - 1.6449 ** 2) < 1e-3 and abs(dstats.boundary_lrt_pvalue(crit) - 0.05) < 1e-12


def test_boundary_lrt_has_its_nominal_size_under_a_null_on_the_boundary(binomial_se):
    """y_i ~ N(mu, 1), mu >= 0, null mu = 0 true: the constrained MLE is max(mean, 0)."""
    reps, n, alpha = 40000, 12, 0.05
    y = np.random.default_rng(2024).standard_normal((reps, n))
    mu_hat = np.maximum(y.mean(axis=1), 0.0)
    loglik = lambda mu: -0.5 * np.sum((y - mu[:, None]) ** 2, axis=1)  # noqa: E731
    lam, p = dstats.boundary_lrt(loglik(np.zeros(reps)), loglik(mu_hat))
    tol = 4 * binomial_se(alpha, reps)
    assert abs(np.mean(lam <= 1e-12) - 0.5) < 4 * binomial_se(0.5, reps)  # the chi2_0 half of the mixture
    assert abs(np.mean(p < alpha) - alpha) < tol
    naive = np.mean(stats.chi2.sf(lam, 1) < alpha)  # Wilks' chi2_1, wrong on the boundary
    assert abs(naive - alpha / 2) < 4 * binomial_se(alpha / 2, reps)


def test_sum_of_squares_reference_gives_the_gap_test_its_size_under_t_innovations(binomial_se):
    """Sums of n = 28 squared unit-variance t_7 innovations (what the Student likelihood
    assumes): against stats.sum_of_squares_sf with dof 7 they reject at 0.05 and 0.2 as often as
    they should (4 s.e. of 4000 trials); against chi2_28, which ignores the t's kurtosis (the sum's
    variance is 4n, not 2n), they reject at 0.05 in over 8 %. With dof None it is chi2_n; its
    Monte Carlo floor is 1 / (draws + 1); it is reproducible; bad n or dof are refused."""
    rng = np.random.default_rng(99)
    n, dof, trials = 28, 7.0, 4000
    x = ((dof - 2) / dof * rng.standard_t(dof, (trials, n)) ** 2).sum(axis=1)
    p = np.array([dstats.sum_of_squares_sf(v, n, dof) for v in x])
    for level in (0.05, 0.2):
        assert abs(np.mean(p < level) - level) < 4 * binomial_se(level, trials)
    assert np.mean(stats.chi2.sf(x, n) < 0.05) > 0.08
    assert dstats.sum_of_squares_sf(30.0, n) == stats.chi2.sf(30.0, n)
    assert dstats.sum_of_squares_sf(1e9, 5, dof) == 1 / (dstats.SUM_DRAWS + 1)
    assert dstats.sum_of_squares_sf(31.0, n, dof) == dstats.sum_of_squares_sf(31.0, n, dof)
    with pytest.raises(ValueError, match="dof > 2"):
        dstats.sum_of_squares_sf(1.0, n, 2.0)
    with pytest.raises(ValueError, match="n = 0"):
        dstats.sum_of_squares_sf(1.0, 0, dof)


def holm_by_definition(p, alpha):
    """Step-down: reject the smallest p-values while p_(i) <= alpha / (m - i + 1)."""
    reject = np.zeros(len(p), bool)
    for rank, i in enumerate(np.argsort(p, kind="stable")):
        if p[i] > alpha / (len(p) - rank):
            break
        reject[i] = True
    return reject


def bh_by_definition(p, alpha):
    """Reject the k smallest, k the largest i with p_(i) <= i alpha / m."""
    order = np.argsort(p, kind="stable")
    ok = [i + 1 for i in range(len(p)) if p[order[i]] <= (i + 1) * alpha / len(p)]
    reject = np.zeros(len(p), bool)
    reject[order[:max(ok, default=0)]] = True
    return reject


def test_holm_on_a_known_set():
    adjusted, reject = dstats.holm([0.01, 0.04, 0.03, 0.005], alpha=0.05)
    np.testing.assert_allclose(adjusted, [0.03, 0.06, 0.06, 0.02])
    assert reject.tolist() == [True, False, False, True]
    adjusted, reject = dstats.holm([0.001, 0.013, 0.02, 0.9])
    np.testing.assert_allclose(adjusted, [0.004, 0.039, 0.04, 0.9])
    assert reject.tolist() == [True, True, True, False]
    assert dstats.holm([0.5, 0.6])[0].tolist() == [1.0, 1.0]  # capped at 1


def test_holm_and_bh_agree_with_their_definitions():
    rng = np.random.default_rng(5)
    for _ in range(300):
        m = rng.integers(1, 12)
        p = np.where(rng.random(m) < 0.4, rng.random(m) * 0.02, rng.random(m))
        assert np.array_equal(dstats.holm(p, 0.05)[1], holm_by_definition(p, 0.05))
        assert np.array_equal(dstats.benjamini_hochberg(p, 0.05)[1], bh_by_definition(p, 0.05))


def test_holm_refuses_a_missing_test():
    with pytest.raises(ValueError, match="NaN"):
        dstats.holm([0.01, math.nan])


def test_bh_on_a_heat_map_with_empty_cells():
    p = np.array([[0.001, 0.04, math.nan], [0.03, math.nan, 0.5]])
    q, reject = dstats.benjamini_hochberg(p, alpha=0.05)
    assert q.shape == p.shape and np.isnan(q[0, 2]) and np.isnan(q[1, 1]) and not reject[0, 2]
    # m = 4 tested cells: q = 0.004, 0.04*4/3, 0.03*4/2 (then monotone), 0.5.
    np.testing.assert_allclose(q[~np.isnan(p)], [0.004, 0.05333333, 0.05333333, 0.5])
    assert reject.tolist() == [[True, False, False], [False, False, False]]
