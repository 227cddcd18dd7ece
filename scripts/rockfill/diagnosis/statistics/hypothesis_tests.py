"""Tests and multiple-testing control for the gap diagnosis (docs/diagnosis-statistics.md):
the boundary-corrected likelihood-ratio test, the sum of squared innovations against its
distribution (normal or Student t), Holm's step-down correction (candidate effects),
Benjamini-Hochberg's false discovery rate (cells of the residual heat map), and the exact
binomial interval of the facts mode's confirmation runs."""
import functools

import numpy as np
from scipy import stats


def lrt_statistic(loglik_null, loglik_alt):
    """Lambda = 2 (ln L_alt - ln L_null), the maximised log-likelihoods of the nested models."""
    return 2.0 * (np.asarray(loglik_alt, float) - np.asarray(loglik_null, float))


def boundary_lrt_pvalue(lam):
    """p-value of Lambda when the tested parameter's null value (effect = 0) is on the boundary of
    its range (effect >= 0). Lambda then follows the 50:50 mixture 0.5 chi2_0 + 0.5 chi2_1
    (Chernoff 1954; Self & Liang 1987): half the time the unconstrained estimate is negative, the
    constrained one is 0 and Lambda = 0. So p = 0.5 P(chi2_1 > Lambda) for Lambda > 0, and p = 1 for
    Lambda <= 0 (a fit no better than the null; a slightly negative Lambda is optimiser noise)."""
    lam = np.asarray(lam, float)
    if np.any(np.isnan(lam)):
        raise ValueError("a likelihood-ratio statistic is NaN (a failed fit?)")
    p = np.where(lam > 0, 0.5 * stats.chi2.sf(np.maximum(lam, 0.0), df=1), 1.0)
    return float(p) if p.ndim == 0 else p


def boundary_lrt(loglik_null, loglik_alt):
    """(Lambda, p) of the boundary-corrected likelihood-ratio test for one added effect."""
    lam = lrt_statistic(loglik_null, loglik_alt)
    return (float(lam) if lam.ndim == 0 else lam), boundary_lrt_pvalue(lam)


def boundary_lrt_critical_value(alpha):
    """The Lambda above which the boundary test rejects at level alpha: chi2_1's (1 - 2 alpha)
    quantile, i.e. z_(1-alpha)^2 (alpha < 0.5)."""
    if not 0 < alpha < 0.5:
        raise ValueError(f"alpha = {alpha}: must be in (0, 0.5)")
    return float(stats.norm.ppf(1 - alpha) ** 2)


def unit_t_scale2(dof):
    """s^2 = (dof - 2) / dof: a Student t of unit variance is s T, T ~ t_dof; dof > 2 (else it
    has no variance)."""
    if not dof > 2:
        raise ValueError(f"dof = {dof}: a unit-variance Student t needs dof > 2")
    return (dof - 2) / dof


def clopper_pearson(k, n, level=0.95):
    """Exact (Clopper-Pearson) interval of a binomial probability from k successes in n trials:
    it covers at least `level` for every true probability, which matters at the few runs a
    confirmation has (0 of 5 still allows up to 52 %)."""
    if not (0 <= k <= n and n >= 1):
        raise ValueError(f"k = {k}, n = {n}: need 0 <= k <= n and n >= 1")
    tail = (1 - level) / 2
    lo = 0.0 if k == 0 else float(stats.beta.ppf(tail, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - tail, k + 1, n - k))
    return lo, hi


SUM_DRAWS = 100_000


def at_monte_carlo_floor(p):
    """Whether p is the smallest p-value sum_of_squares_sf reports (1 / (SUM_DRAWS + 1)): then
    only an upper bound."""
    floor = 1.0 / (SUM_DRAWS + 1)
    return p is not None and abs(p - floor) <= 1e-9 * floor


@functools.lru_cache(maxsize=64)
def _sums_of_t_squares(n, dof):
    """Sorted sums of n squared unit-variance Student t draws (dof), SUM_DRAWS of them; a fixed
    seed per (n, dof), so a p-value is reproducible."""
    rng = np.random.default_rng([n, int(round(dof * 1000))])
    scale = unit_t_scale2(dof)
    sums = np.zeros(SUM_DRAWS)
    for _ in range(n):
        sums += scale * rng.standard_t(dof, SUM_DRAWS) ** 2
    sums.sort()
    return sums


def sum_of_squares_sf(x, n, dof=None):
    """P(sum of n squared innovations > x): chi2_n for normal innovations (dof None), else of n
    unit-variance Student t (dof > 2) by Monte Carlo (SUM_DRAWS draws; p >= 1 / (SUM_DRAWS + 1))."""
    if n < 1:
        raise ValueError(f"n = {n}: a sum of squares needs at least one term")
    if dof is None:
        return float(stats.chi2.sf(x, n))
    sums = _sums_of_t_squares(int(n), float(dof))
    above = len(sums) - np.searchsorted(sums, x, side="left")
    return float((above + 1) / (len(sums) + 1))


def _pvalues(p):
    p = np.asarray(p, float)
    finite = p[~np.isnan(p)]
    if np.any((finite < 0) | (finite > 1)):
        raise ValueError("p-values must lie in [0, 1]")
    return p


def holm(pvalues, alpha=0.05):
    """Holm-Bonferroni step-down correction of a family of p-values (family-wise error <= alpha).
    Sorted p_(1) <= ... <= p_(m): adjusted p_(i) = max_{j <= i} min(1, (m - j + 1) p_(j)).
    Returns (adjusted p-values, reject flags), both in the input order; NaN is refused (a test that
    could not be made is a decision for the caller)."""
    p = _pvalues(pvalues).ravel()
    if np.any(np.isnan(p)):
        raise ValueError("a p-value is NaN: Holm needs every test of the family")
    m = p.size
    order = np.argsort(p, kind="stable")
    stepped = np.minimum(1.0, (m - np.arange(m)) * p[order])
    adjusted = np.empty(m)
    adjusted[order] = np.maximum.accumulate(stepped)
    return adjusted, adjusted <= alpha


def benjamini_hochberg(pvalues, alpha=0.05):
    """Benjamini-Hochberg step-up control of the false discovery rate over the cells of a table of
    any shape (e.g. test x phase x stress band). NaN cells (no readings) are not tests: they stay
    NaN and do not count in m. Sorted p_(1) <= ... <= p_(m): q_(i) = min_{j >= i} min(1, m p_(j) / j).
    Returns (q-values, reject flags) in the input's shape; a cell is a discovery when q <= alpha."""
    p = _pvalues(pvalues)
    q = np.full(p.shape, np.nan)
    cells = ~np.isnan(p)
    tested = p[cells]
    m = tested.size
    if m:
        order = np.argsort(tested, kind="stable")
        stepped = m * tested[order] / np.arange(1, m + 1)
        qs = np.empty(m)
        qs[order] = np.minimum(1.0, np.minimum.accumulate(stepped[::-1])[::-1])
        q[cells] = qs
    reject = np.zeros(p.shape, bool)
    reject[cells] = q[cells] <= alpha
    return q, reject
