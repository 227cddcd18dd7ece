"""The statistics of the gap diagnosis (rockfill.diagnosis, docs/diagnosis-statistics.md) and the
lab-data loaders (rockfill.inputs.labdata, docs/lab-data.md). Every tolerance is derived from the sample
size (a standard error), so a wrong estimator or a wrong p-value fails."""
import json
import math
import os
import re

import numpy as np
import pytest
from scipy import stats

from rockfill.inputs import labdata
from rockfill.diagnosis.model import designs, emulator
from rockfill.diagnosis.data import features
from rockfill.diagnosis.statistics import residuals, sensitivity
from rockfill.diagnosis.statistics import hypothesis_tests as dstats
from rockfill.inputs.params import InputFileError

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SEED_TEXT = os.path.join(os.path.dirname(REPO), "shared", "seed", "000_8b155c4497d1526d.txt")


def binomial_se(p, n):
    return math.sqrt(p * (1 - p) / n)


# ---------------------------------------------------------------- readings and increments
def test_increments_round_trip_within_each_test():
    from rockfill.diagnosis.data.increments import to_cumulative, to_increments
    blocks = [slice(0, 3), slice(3, 5)]
    Y = np.array([[1.0, 3.0, 6.0, 10.0, 15.0]])
    Z = to_increments(Y, blocks)
    np.testing.assert_array_equal(Z, [[1.0, 2.0, 3.0, 10.0, 5.0]])
    np.testing.assert_array_equal(to_cumulative(Z, blocks), Y)


def test_innovations_in_increments_equal_those_of_the_readings():
    """chol(T C T') = T chol(C): the likelihood computed in increments is that of the readings."""
    from rockfill.diagnosis.statistics.fitting import innovations
    from rockfill.diagnosis.data.increments import cumulative_covariance, increment_covariance
    rng = np.random.default_rng(3)
    n = 6
    A = rng.standard_normal((n, n))
    C = A @ A.T + n * np.eye(n)
    var_em = rng.uniform(0.1, 1.0, n)
    y, m = rng.standard_normal(n), rng.standard_normal((1, n))
    w, logdiag = innovations(y, m, increment_covariance(C), var_em[None])
    L = np.linalg.cholesky(C + cumulative_covariance(var_em))
    np.testing.assert_allclose(w[0], np.linalg.solve(L, y - m[0]), atol=1e-10)
    np.testing.assert_allclose(logdiag[0], np.log(np.diag(L)), atol=1e-12)


def test_innovations_of_a_batch_with_one_or_several_emulator_variances():
    """The shared factorisation (every prediction with the same var_em) and the per-prediction one
    give each prediction's own innovations."""
    from rockfill.diagnosis.statistics.fitting import innovations
    from rockfill.diagnosis.data.increments import cumulative_covariance, increment_covariance
    rng = np.random.default_rng(4)
    n = 7
    A = rng.standard_normal((n, n))
    C = A @ A.T + n * np.eye(n)
    y, m = rng.standard_normal(n), rng.standard_normal((3, n))
    v = rng.uniform(0.1, 1.0, n)
    for var_em in (np.tile(v, (3, 1)), np.vstack([v, 2 * v, v])):
        w, logdiag = innovations(y, m, increment_covariance(C), var_em)
        for k in range(3):
            L = np.linalg.cholesky(C + cumulative_covariance(var_em[k]))
            np.testing.assert_allclose(w[k], np.linalg.solve(L, y - m[k]), atol=1e-10)
            np.testing.assert_allclose(logdiag[k], np.log(np.diag(L)), atol=1e-12)


def test_a_step_under_packing_noise_stands_out_at_its_reading():
    """Replicate curves (R = 8) whose increments scatter independently (a softer packing shifts all
    later readings) and a new curve with a step of 6 s.d. of one increment. With the noise model
    on increments the step's innovation exceeds 4 in >= 85 % of 50 trials and the chi2 of the
    other readings is ordinary (median / n < 2: the small-sample t inflation, about 1.4, aside);
    with the readings' correlation shrunk instead (the old model) the step is seen in <= 60 %."""
    from rockfill.diagnosis.statistics.fitting import innovations
    from rockfill.diagnosis.data.increments import increment_covariance
    from rockfill.diagnosis.statistics.noise import increment_shrunk_covariance, shrunk_covariance
    rng = np.random.default_rng(7)
    n, R, step_at, trials = 12, 8, 8, 50
    seen = {increment_shrunk_covariance: [], shrunk_covariance: []}
    others = []
    for _ in range(trials):
        Y = np.cumsum(rng.normal(1.0, 1.0, (R, n)), axis=1)
        curve = np.cumsum(rng.normal(1.0, 1.0, n))
        curve[step_at:] += 6.0
        for model in seen:
            C = model(Y)[0] + 1e-6 * np.eye(n)
            w = innovations(curve, Y.mean(0)[None], increment_covariance(C), np.zeros((1, n)))[0][0]
            seen[model].append(abs(w[step_at]) > 4)
            if model is increment_shrunk_covariance:
                assert C[-1, -1] > 5 * C[0, 0]  # the readings' spread grows along the curve
                others.append(np.sum(np.delete(w, step_at) ** 2) / (n - 1))
    assert np.mean(seen[increment_shrunk_covariance]) >= 0.85
    assert np.mean(seen[shrunk_covariance]) <= 0.60
    assert np.median(others) < 2.0


def test_small_sample_factor_gives_a_new_packing_unit_variance():
    """A new draw standardised by the variance of R = 6 others, times (R-1)/(R-3), has variance 1
    (Student's t_5 has 5/3); without the factor, 5/3. Tolerances: 4 s.e. of a sample variance."""
    from rockfill.diagnosis.statistics.noise import small_sample_factor
    rng = np.random.default_rng(11)
    R, trials = 6, 40000
    reps = rng.standard_normal((trials, R))
    new = rng.standard_normal(trials)
    z2 = (new - 0.0) ** 2 / reps.var(axis=1, ddof=1)
    factor = small_sample_factor(R)
    assert factor == pytest.approx(5 / 3)
    t_var, t_kurt = 5 / 3, 6.0  # t_5: variance 5/3, excess kurtosis 6
    se = t_var * math.sqrt((2 + t_kurt) / trials)
    assert abs(np.mean(z2) - t_var) < 4 * se
    assert abs(np.mean(z2) / factor - 1.0) < 4 * se / factor
    with pytest.raises(ValueError, match="at least 4"):
        small_sample_factor(3)


def test_student_innovation_density_has_unit_variance_and_tends_to_the_normal():
    """The t density of the innovations integrates to 1 with variance 1 for any dof > 2, is the
    normal's within 1e-5 at dof 1e7, is scipy's t scaled by sqrt((dof - 2) / dof), and has the
    t's heavy tail (at 10 s.d., dof 7, over 1e16 times the normal's); dof <= 2 is refused."""
    from scipy import integrate
    from rockfill.diagnosis.statistics.fitting import pointwise_loglik
    for dof in (3.0, 7.0, 30.0):
        f = lambda w: math.exp(pointwise_loglik(np.array(w), 0.0, dof))  # noqa: E731
        assert integrate.quad(f, -np.inf, np.inf)[0] == pytest.approx(1.0, abs=1e-8)
        assert integrate.quad(lambda w: w * w * f(w), -np.inf, np.inf)[0] == pytest.approx(1.0, abs=1e-7)
    w = np.linspace(-4, 4, 9)
    np.testing.assert_allclose(pointwise_loglik(w, 0.3, 1e7), pointwise_loglik(w, 0.3), atol=1e-5)
    np.testing.assert_allclose(pointwise_loglik(w, 0.3), stats.norm.logpdf(w) - 0.3, atol=1e-12)
    c = math.sqrt(5 / 7)
    np.testing.assert_allclose(pointwise_loglik(w, 0.3, 7.0), stats.t.logpdf(w / c, 7) - math.log(c) - 0.3,
                               atol=1e-12)
    assert pointwise_loglik(np.array(10.0), 0.0, 7.0) - pointwise_loglik(np.array(10.0), 0.0) > math.log(1e16)
    with pytest.raises(ValueError, match="dof > 2"):
        pointwise_loglik(w, 0.0, 2.0)


def _one_test_dataset(value):
    from rockfill.diagnosis.data.observations import Dataset, TestData
    n = len(value)
    t = TestData("DU50.2", "twin.csv", {}, np.arange(n), ["loading"] * n, np.linspace(100, 1000, n), np.zeros(n),
                 np.asarray(value, float), np.full(n, 1e-3), np.arange(1, n + 1))
    return Dataset([t])


def test_a_reading_far_outside_the_replicates_passes_for_an_effect_only_under_the_normal_likelihood():
    """R = 8 replicate curves (independent unit increments); an effect that adds up to 3 to
    increment 9. A new packing 50 s.d. out at that increment (a packing event no replicate has,
    as packings 101 and 210 of the DEM twins) and no effect: the fit takes the 3 it may, and the
    normal likelihood's Lambda is in the hundreds, the Student likelihood's (t_7) a few (its gain
    from a reading w s.d. out is about 8 * 2 * 3 / w, plus what the other readings give). At
    Holm's first level for five candidates (p < 0.01) the normal rejects strength 0 in all 30
    trials, the Student in <= 3. An ordinary packing with the effect at full strength: the
    Student rejects in >= 60 % and in no more than 3 trials fewer than the normal (this is what
    it costs in power). The noise model, Likelihood, fit and LRT are the diagnosis's own."""
    from rockfill.diagnosis.statistics.fitting import Likelihood, Predictor, fit
    from rockfill.diagnosis.statistics.noise import noise_model
    rng = np.random.default_rng(21)
    n, R, at, top, trials, level = 16, 8, 9, 3.0, 30, 0.01
    step = np.zeros(n)
    step[at:] = 1.0
    lam = {(kind, case): [] for kind in ("student", "normal") for case in ("outlier", "effect")}
    for _ in range(trials):
        reps = np.cumsum(rng.normal(1.0, 1.0, (R, n)), axis=1)
        mean = reps.mean(0)
        model = Predictor("E", 1, lambda U: (mean[None] + top * U[:, :1] * step[None], np.zeros((len(U), n))))
        fresh = np.cumsum(rng.normal(1.0, 1.0, n))
        for case, y in (("outlier", fresh + 50.0 * step), ("effect", fresh + top * step)):
            ds = _one_test_dataset(y)
            for kind in ("student", "normal"):
                lik = Likelihood(ds, noise_model({"DU50.2": reps}, list(range(1, R + 1)), kind))
                full, null = fit(model, lik), fit(model, lik, fixed={0: 0.0})
                lam[kind, case].append(dstats.boundary_lrt(null.loglik, full.loglik)[0])
    rejected = {k: int(np.sum(dstats.boundary_lrt_pvalue(np.array(v)) < level)) for k, v in lam.items()}
    assert np.median(lam["normal", "outlier"]) > 100 and np.median(lam["student", "outlier"]) < 4
    assert rejected["normal", "outlier"] == trials and rejected["student", "outlier"] <= 3
    assert rejected["student", "effect"] >= 0.6 * trials
    assert rejected["student", "effect"] >= rejected["normal", "effect"] - 3
    assert noise_model({"DU50.2": reps}, [1], "student").dof == R - 1
    assert noise_model({"DU50.2": reps}, [1], "normal").dof is None
    with pytest.raises(ValueError, match="likelihood = 'cauchy'"):
        noise_model({"DU50.2": reps}, [1], "cauchy")


# ---------------------------------------------------------------- Sobol indices
def test_ishigami_analytic_indices_are_the_published_values():
    first, total = sensitivity.ishigami_indices(a=7, b=0.1)
    np.testing.assert_allclose(first, [0.3139, 0.4424, 0.0], atol=1e-4)
    np.testing.assert_allclose(total, [0.5576, 0.4424, 0.2437], atol=1e-4)


def test_sobol_indices_of_ishigami_match_the_analytic_ones():
    n = 2 ** 15
    r = sensitivity.sobol_indices(sensitivity.ishigami, [(-np.pi, np.pi)] * 3, n, np.random.default_rng(11))
    first, total = sensitivity.ishigami_indices()
    assert r.evaluations == n * 5
    # Bootstrap standard errors at this n are about 0.008 (first) and 0.003-0.008 (total); 4 s.e.
    # bounds each of the six comparisons with a false-failure chance below 1e-4.
    assert np.all(r.first_se < 0.015) and np.all(r.total_se < 0.015)
    assert np.all(np.abs(r.first - first) < 4 * r.first_se), (r.first, first, r.first_se)
    assert np.all(np.abs(r.total - total) < 4 * r.total_se), (r.total, total, r.total_se)


def test_sobol_bootstrap_error_matches_the_spread_over_seeds():
    n, reps = 2 ** 10, 40
    runs = [sensitivity.sobol_indices(sensitivity.ishigami, [(-np.pi, np.pi)] * 3, n, np.random.default_rng(s),
                                      n_bootstrap=50) for s in range(reps)]
    spread = np.std([r.total for r in runs], axis=0, ddof=1)
    claimed = np.mean([r.total_se for r in runs], axis=0)
    # The s.d. of `reps` estimates is itself uncertain by about 1/sqrt(2 reps) = 11 %.
    np.testing.assert_allclose(claimed, spread, rtol=0.4)


def test_sobol_several_outputs_and_inactive_inputs():
    def model(x):
        return np.column_stack([sensitivity.ishigami(x), 3 * x[:, 0]])
    r = sensitivity.sobol_indices(model, [(-np.pi, np.pi)] * 3, 2 ** 12, np.random.default_rng(3))
    assert r.first.shape == (2, 3) and r.variance.shape == (2,)
    # Output 2 depends on x1 only: A_B^(2) and A_B^(3) leave it unchanged, so ST2 = ST3 = 0 exactly.
    assert r.total[1, 1] == 0 and r.total[1, 2] == 0
    assert abs(r.total[1, 0] - 1) < 4 * r.total_se[1, 0] and abs(r.first[1, 0] - 1) < 4 * r.first_se[1, 0]


def test_sobol_refuses_a_constant_model():
    with pytest.raises(ValueError, match="does not vary"):
        sensitivity.sobol_indices(lambda x: np.ones(len(x)), [(0, 1)] * 2, 256, np.random.default_rng(0))


# ---------------------------------------------------------------- binomial interval (confirmation runs)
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


# ---------------------------------------------------------------- boundary LRT
def test_boundary_lrt_pvalue_is_half_the_chi2_tail():
    lam = np.array([-1e-9, 0.0, 1.0, 2.7055, 9.0])
    p = dstats.boundary_lrt_pvalue(lam)
    np.testing.assert_allclose(p[:2], 1.0)
    np.testing.assert_allclose(p[2:], 0.5 * stats.chi2.sf(lam[2:], 1))
    assert abs(dstats.boundary_lrt_pvalue(2.7055) - 0.05) < 1e-4
    crit = dstats.boundary_lrt_critical_value(0.05)
    assert abs(crit - 1.6449 ** 2) < 1e-3 and abs(dstats.boundary_lrt_pvalue(crit) - 0.05) < 1e-12


def test_boundary_lrt_has_its_nominal_size_under_a_null_on_the_boundary():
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


def test_sum_of_squares_reference_gives_the_gap_test_its_size_under_t_innovations():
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


# ---------------------------------------------------------------- Holm and BH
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


# ---------------------------------------------------------------- residual measures
def test_standardised_residuals_combine_the_three_uncertainties():
    z = residuals.standardised_residuals([13.0, -26.0], [0.0, 0.0], 3.0, 4.0, 12.0)
    np.testing.assert_allclose(z, [1.0, -2.0])
    with pytest.raises(ValueError, match="uncertainty"):
        residuals.standardised_residuals([1.0], [0.0], 0.0)


def test_rmse_ratio_chi2_and_coverage():
    assert residuals.rmse_ratio([2.0, -2.0], [1.0, 1.0]) == pytest.approx(2.0)
    assert residuals.chi2_per_n([1.0, -1.0, 2.0]) == pytest.approx(2.0)
    assert residuals.segment_pvalue(np.zeros(4)) == pytest.approx(1.0)
    assert math.isnan(residuals.segment_pvalue([]))
    n = 20000
    y = np.random.default_rng(8).standard_normal(n)
    for level in (0.90, 0.95):
        cov = residuals.interval_coverage(y, np.zeros(n), np.ones(n), level)
        assert abs(cov - level) < 4 * binomial_se(level, n)
    assert residuals.interval_coverage(y, np.zeros(n), 0.5 * np.ones(n), 0.95) < 0.7  # too narrow


# ---------------------------------------------------------------- local sensitivity and MDE
def test_local_sensitivity_of_a_quadratic_misfit():
    misfit = lambda th: (th[0] - 1.0) ** 2 + 3 * th[0] * th[1]  # noqa: E731
    theta = np.array([2.0, 0.0])
    assert sensitivity.local_sensitivity(misfit, theta, 0) == pytest.approx(2.0, rel=1e-8)  # central: exact
    assert sensitivity.local_sensitivity(misfit, theta, 1, step=1e-3, scheme="forward") == pytest.approx(6.0)
    with pytest.raises(ValueError, match="give the finite-difference step"):
        sensitivity.local_sensitivity(misfit, theta, 1)
    np.testing.assert_allclose(sensitivity.local_gradient(misfit, theta, steps=[1e-4, 1e-4]), [2.0, 6.0])


def test_minimum_detectable_effect_formula_and_grid_search_agree():
    j = np.linspace(0.5, 2.0, 8)
    cov = np.full(8, 0.3 ** 2)
    z = stats.norm.ppf(0.95) + stats.norm.ppf(0.8)
    expected = z * 0.3 / np.linalg.norm(j)
    assert sensitivity.linear_minimum_detectable_effect(j, cov) == pytest.approx(expected)
    found = sensitivity.minimum_detectable_effect(lambda psi: psi * j, np.diag(cov), upper=1.0)
    assert abs(found - expected) <= 1e-3
    assert sensitivity.minimum_detectable_effect(lambda psi: psi * j, cov, upper=0.1 * expected) == math.inf


def test_an_effect_the_calibration_can_mimic_is_not_testable():
    j = np.linspace(0.5, 2.0, 8)
    cov = np.full(8, 0.09)
    assert sensitivity.linear_minimum_detectable_effect(j, cov, nuisance_jacobian=2 * j) == math.inf
    other = np.ones(8)
    kept = j - other * (other @ j) / (other @ other)  # the part of j a refit along `other` cannot absorb
    z = stats.norm.ppf(0.95) + stats.norm.ppf(0.8)
    assert sensitivity.linear_minimum_detectable_effect(j, cov, nuisance_jacobian=other) == \
        pytest.approx(z * 0.3 / np.linalg.norm(kept))


def test_the_boundary_lrt_has_the_planned_power_at_the_mde():
    reps, alpha = 20000, 0.05
    j = np.linspace(0.5, 2.0, 8)
    sd = 0.3
    psi = sensitivity.linear_minimum_detectable_effect(j, np.full(8, sd ** 2), alpha=alpha, power=0.8)
    y = psi * j + sd * np.random.default_rng(9).standard_normal((reps, 8))
    info = j @ j / sd ** 2
    psi_hat = np.maximum(y @ j / sd ** 2 / info, 0.0)  # constrained MLE
    p = dstats.boundary_lrt_pvalue(psi_hat ** 2 * info)  # Lambda of the Gaussian linear model
    assert abs(np.mean(p < alpha) - 0.8) < 4 * binomial_se(0.8, reps)


def test_separation_under_the_student_likelihood_is_twice_the_kl_divergence_of_shifted_innovations():
    """kl_separation2(u, dof), the expected Lambda of a reading whose mean is u innovation s.d. off,
    against 2 KL by adaptive quadrature of the unit-variance t (dof 4 and 7, u from 0.01 to 300):
    the t's Fisher information times u^2 for small u, far below u^2 for large u (a reading 10 s.d.
    out adds 23, not 100, at dof 7); u^2 under the normal and as dof grows. separation2, testability's,
    is the smaller of it and u^2."""
    from scipy import integrate
    for dof in (4, 7):
        f = stats.t(dof, scale=math.sqrt((dof - 2) / dof))
        for u in (0.01, 0.3, 1.0, 2.5, 10.0, 300.0):
            kl = integrate.quad(lambda x: f.pdf(x) * (f.logpdf(x) - f.logpdf(x + u)), -np.inf, np.inf, limit=400)[0]
            assert sensitivity.kl_separation2(u, dof) == pytest.approx(2 * kl, rel=1e-3)
        info = (dof + 1) * dof / ((dof + 3) * (dof - 2))
        assert sensitivity.kl_separation2(1e-4, dof) == pytest.approx(info * 1e-8, rel=1e-9)
        assert sensitivity.kl_separation2(2e-3, dof) == pytest.approx(info * 4e-6, rel=1e-3)
        far = sensitivity.kl_separation2(np.array([1e3, 1e4, 1e5]), dof)  # table, its end, beyond
        assert np.diff(far) == pytest.approx(2 * (dof + 1) * math.log(10) * np.ones(2), rel=1e-3)
    assert 20 < sensitivity.kl_separation2(-10.0, 7) < 25
    np.testing.assert_allclose(sensitivity.kl_separation2([-3.0, 0.5], None), [9.0, 0.25])
    np.testing.assert_allclose(sensitivity.kl_separation2([0.5, 3.0], 1e4), [0.25, 9.0], rtol=2e-3)
    with pytest.raises(ValueError, match="dof = 2"):
        sensitivity.kl_separation2(1.0, 2)
    u = np.array([0.01, 0.5, 1.0, 2.0, 10.0])
    np.testing.assert_allclose(sensitivity.separation2(u, 7), np.minimum(u ** 2, sensitivity.kl_separation2(u, 7)))
    assert sensitivity.separation2(0.5, 7) == pytest.approx(0.25) and sensitivity.separation2(10.0, 7) < 25


def test_the_mde_under_the_student_likelihood_has_at_least_its_planned_power_on_t_innovations():
    """Twelve readings with unit-variance t_7 innovations; an effect psi * j. At the MDE of
    minimum_detectable_effect with dof 7, the boundary LRT of the t likelihood (psi >= 0, on a grid)
    rejects at 0.05 in at least 80 % of 3000 trials (less 4 s.e.), whether the effect moves every
    reading (the MDE is then the normal's: the t's Fisher information is not counted) or one; the
    mean Lambda is the t's expected one (sum of kl_separation2) plus 1."""
    from rockfill.diagnosis.statistics.fitting import pointwise_loglik
    dof, n, reps = 7, 12, 3000
    rng = np.random.default_rng(11)
    for j, spread in ((np.ones(n), True), (np.r_[1.0, np.zeros(n - 1)], False)):
        psi = sensitivity.minimum_detectable_effect(lambda s: s * j, np.ones(n), upper=50.0, tol=1e-5, dof=dof)
        y = psi * j + math.sqrt((dof - 2) / dof) * rng.standard_t(dof, (reps, n))
        grid = np.linspace(0, 3 * psi, 601)
        L = np.array([pointwise_loglik(y - g * j, 0.0, dof).sum(1) for g in grid])
        lam = 2 * (L.max(0) - L[0])
        power = np.mean(dstats.boundary_lrt_pvalue(lam) < 0.05)
        se = binomial_se(0.8, reps)
        assert power > 0.8 - 4 * se
        if spread:
            assert psi == pytest.approx(sensitivity.minimum_detectable_effect(lambda s: s * j, np.ones(n), 50.0,
                                                                              tol=1e-5), rel=1e-4)
        expected = np.sum(sensitivity.kl_separation2(psi * j, dof))
        assert abs(lam.mean() - (expected + 1)) < 0.5
    # the one-reading effect needs a larger shift under the t than under the normal
    one = np.r_[1.0, np.zeros(n - 1)]
    assert sensitivity.minimum_detectable_effect(lambda s: s * one, np.ones(n), 50.0, dof=dof) > \
        1.05 * sensitivity.minimum_detectable_effect(lambda s: s * one, np.ones(n), 50.0)


def test_coverage_interval_of_the_student_likelihood():
    """The 95 % half-width of a unit-variance t_dof reading covers 95 % of 20000 t_4 draws; at unit
    variance it is within 2 % of the normal's z (at 95 % the choice matters little)."""
    n, dof = 20000, 4
    y = math.sqrt((dof - 2) / dof) * np.random.default_rng(12).standard_t(dof, n)
    hw = residuals.interval_halfwidth(1.0, 0.95, dof)
    assert hw == pytest.approx(stats.t.ppf(0.975, dof) * math.sqrt(0.5))
    assert abs(hw / stats.norm.ppf(0.975) - 1) < 0.02
    assert abs(residuals.interval_coverage(y, np.zeros(n), np.ones(n), 0.95, dof) - 0.95) < 4 * binomial_se(0.95, n)
    assert residuals.interval_halfwidth(2.0, 0.5, dof) == pytest.approx(2 * stats.t.ppf(0.75, dof) * math.sqrt(0.5))


# ---------------------------------------------------------------- GP emulator
def smooth(x):
    return np.sin(3 * x[:, 0]) + x[:, 1] ** 2


def test_emulator_of_a_smooth_noisy_function_passes_its_check():
    rng = np.random.default_rng(4)
    box = [(0.0, 1.0), (0.0, 2.0)]
    X, X_test = emulator.latin_hypercube(box, 60, seed=1), emulator.latin_hypercube(box, 200, seed=2)
    noise = 0.05  # like seed-to-seed scatter of the DEM
    em = emulator.GPEmulator(bounds=box).fit(X, smooth(X) + noise * rng.standard_normal(60))
    v = em.check(X_test, smooth(X_test) + noise * rng.standard_normal(200))
    # 200 held-out points: binomial s.e. of a 95 % coverage is 1.5 %.
    assert v.coverage_95 >= 0.95 - 4 * binomial_se(0.95, 200) and v.coverage_90 >= 0.90 - 4 * binomial_se(0.9, 200)
    assert abs(v.mean_z) < 0.3 and 0.7 < v.sd_z < 1.3
    assert em.noise_variance()[0] == pytest.approx(noise ** 2, rel=0.6)
    mean, std = em.predict(X_test[:5])
    _, latent = em.predict(X_test[:5], include_noise=False)
    assert mean.shape == std.shape == (5,) and np.all(latent < std)


def test_emulator_with_a_too_long_fixed_length_scale_is_refused():
    wiggly = lambda x: np.sin(25 * x[:, 0])  # noqa: E731
    X, X_test = emulator.latin_hypercube([(0, 1)], 30, seed=2), emulator.latin_hypercube([(0, 1)], 200, seed=3)
    em = emulator.GPEmulator(bounds=[(0, 1)], length_scale=2.0, noise_sd=1e-3).fit(X, wiggly(X))
    with pytest.raises(emulator.EmulatorInvalid, match=r"95 % interval covers"):
        em.check(X_test, wiggly(X_test))
    fitted = emulator.GPEmulator(bounds=[(0, 1)]).fit(X, wiggly(X))  # the same data, length scale fitted
    assert fitted.check(X_test, wiggly(X_test)).coverage_95 >= 0.9


def test_emulator_several_outputs_and_too_few_held_out_runs():
    box = [(0.0, 1.0), (0.0, 2.0)]
    X, X_test = emulator.latin_hypercube(box, 40, seed=5), emulator.latin_hypercube(box, 50, seed=6)
    Y = np.column_stack([smooth(X), 2 * X[:, 1] - X[:, 0]])
    em = emulator.GPEmulator(bounds=box, kernel="rbf", noise_sd=[1e-3, 1e-3]).fit(X, Y)
    mean, std = em.predict(X_test)
    assert mean.shape == std.shape == (50, 2)
    v = em.check(X_test, np.column_stack([smooth(X_test), 2 * X_test[:, 1] - X_test[:, 0]]))
    assert v.coverage_95_per_output.shape == (2,)
    json.dumps(v.summary())
    with pytest.raises(emulator.EmulatorInvalid, match="at least 10"):
        em.check(X_test[:5], mean[:5])


# ---------------------------------------------------------------- lab data: shipped files
def test_shipped_lab_tables_load_and_name_their_test():
    tables = labdata.load_all_lab()
    assert sorted(tables) == ["DU50.1", "DU50.2", "DU50.3"]
    for test, (frame, meta) in tables.items():
        assert os.path.basename(meta["path"]) == test + ".csv"
        assert list(frame.columns) == list(labdata.COLUMNS) and (frame["test"] == test).all()


def test_shipped_facts_load_and_are_statements_of_the_study():
    doc = labdata.load_facts()
    facts = labdata.facts_by_id(doc)
    for key in ("DU50.2.collapse_on_flooding", "DU50.2.clastic_yield", "compressibility_order", "broken_bonds_at_1MPa"):
        assert key in facts
    assert all(f["kind"] == "reported" for f in doc["facts"])
    assert facts["broken_bonds_at_1MPa"]["origin"] == "numerical"
    collapse = facts["DU50.2.collapse_on_flooding"]
    assert collapse["value"] == pytest.approx(collapse["inputs"]["displacement_mm"] / collapse["inputs"]["height_mm"],
                                              rel=1e-3)
    assert facts["compressibility_order"]["value"] == ["DU50.3", "DU50.2", "DU50.1"]
    if os.path.exists(SEED_TEXT):  # every quote is verbatim (line breaks folded)
        with open(SEED_TEXT, encoding="utf-8") as f:
            seed = re.sub(r"\s+", " ", f.read())
        for fact in doc["facts"]:
            assert re.sub(r"\s+", " ", fact["quote"]) in seed, fact["id"]


def test_fact_checks():
    facts = labdata.facts_by_id(labdata.load_facts())
    bonds, collapse = facts["broken_bonds_at_1MPa"], facts["DU50.2.collapse_on_flooding"]
    assert labdata.fact_zscore(bonds, 0.05) == 0.0 and labdata.fact_zscore(bonds, 0.16) == pytest.approx(3.0)
    assert labdata.fact_zscore(collapse, collapse["value"] + 2 * collapse["sigma"]) == pytest.approx(2.0)
    order = facts["compressibility_order"]
    assert labdata.order_holds(order, {"DU50.1": 1.0, "DU50.2": 2.0, "DU50.3": 3.0})
    assert not labdata.order_holds(order, {"DU50.1": 2.5, "DU50.2": 2.0, "DU50.3": 3.0})


# ---------------------------------------------------------------- curve features
STEPS_KPA = np.arange(100.0, 1001.0, 100.0)  # the loading branch of DU50.1/DU50.2


def test_a_curve_that_does_not_lose_stiffness_has_no_yield():
    """A linear elastic curve (eps = sigma / M) and a stiffening one (Hertz-like, eps ~ sigma^(2/3))
    never lose stiffness: bend ratio 1, yield not reached (the branch's top stress). In d eps / d
    log10 sigma the linear curve's slope grows tenfold from 100 kPa to 1 MPa, and the former
    definition put its 'yield' near 550 kPa with a bend ratio of 6.6."""
    for eps in (STEPS_KPA / 50e3, 1e-3 * (STEPS_KPA / 1e3) ** (2 / 3)):
        assert features.compliance_bend(STEPS_KPA, eps) == (1000.0, 1.0)
    f = features.curve_features(np.arange(1, 11), ["loading"] * 10, STEPS_KPA, np.full(10, 24.0), STEPS_KPA / 50e3)
    assert f["yield_stress_kPa"] == 1000.0 and f["bend_ratio"] == 1.0


@pytest.mark.parametrize("sigma_y", [300.0, 500.0, 700.0])
def test_the_yield_of_an_elastic_then_clastic_curve_is_found_where_the_stiffness_falls(sigma_y):
    """Hertz-like stiffening below sigma_y, then a normal compression line of Cc = 10 times the
    elastic compressibility per log cycle at the yield (the shape of a clastic yield): the yield is
    within one load step of sigma_y and the bend ratio is the compliance's jump there."""
    s = STEPS_KPA
    elastic = 1e-3 * (s / 1e3) ** (2 / 3)
    slope_at_yield = (2 / 3) * 1e-3 * (sigma_y / 1e3) ** (2 / 3) * math.log(10)  # d eps / d log10 sigma
    eps = np.where(s <= sigma_y, elastic, 1e-3 * (sigma_y / 1e3) ** (2 / 3)
                   + 10 * slope_at_yield * np.log10(np.maximum(s, sigma_y) / sigma_y))
    y, ratio = features.compliance_bend(s, eps)
    assert abs(y - sigma_y) <= 100.0 and ratio > 3
    # a softer start (bedding: the first step twice as compliant) does not hide the yield
    bedded = eps + np.where(s > 100, 0.5 * (eps[1] - eps[0]), 0.0)
    assert abs(features.compliance_bend(s, bedded)[0] - sigma_y) <= 100.0


# ---------------------------------------------------------------- lab data: bad input
HEADER = "test,stage,phase,sigma_v_kPa,e,eps_v,rh,suction_MPa,time_in_stage_h,sigma_e,kind,note"
GOOD_ROWS = [  # a made-up table for the loader's tests only (tmp_path), not lab data
    "DU50.2,0,seating,5,0.300,0,0.75,,24,0.002,measured,",
    "DU50.2,1,loading,100,0.295,,0.75,,24,0.002,measured,",
    "DU50.2,2,loading,200,0.290,,0.75,,24,0.002,measured,",
    "DU50.2,11,unloading,800,0.270,,0.75,,24,0.002,measured,",
    "DU50.2,12,unloading,600,0.271,,,38.9,24,0.002,measured,",
    "DU50.2,19,wetting,1000,0.268,,1.0,,0,0.002,measured,",
    "DU50.2,20,hold,1000,0.266,,1.0,,120,0.002,reported,from a sentence",
]


def write_table(folder, rows, header=HEADER, **sidecar):
    meta = {"format": "rockfill-lab/1", "test": "DU50.2", "source": "test fixture", "notes": "made up",
            "uncertainty_of": "e", "units": {"sigma_v_kPa": "kPa", "e": "-"}}
    meta.update(sidecar)
    path = folder / "DU50.2.csv"
    path.write_text("\n".join([header] + rows) + "\n", encoding="utf-8")
    (folder / "DU50.2.json").write_text(json.dumps(meta), encoding="utf-8")
    return str(path)


def with_cell(row, column, value):
    cells = row.split(",")
    cells[HEADER.split(",").index(column)] = value
    return ",".join(cells)


def test_a_valid_table_loads_with_suction_and_humidity_filled(tmp_path):
    frame, meta = labdata.load_lab(write_table(tmp_path, GOOD_ROWS))
    assert len(frame) == 7 and meta["measured_rows"] == 6 and frame["stage"].dtype.kind == "i"
    assert frame["suction_MPa"].iloc[0] == pytest.approx(38.9, abs=0.05)  # Kelvin at 20 C, RH 0.75
    assert frame["rh"].iloc[4] == pytest.approx(0.75, abs=1e-3)
    assert frame["suction_MPa"].iloc[5] == 0.0


@pytest.mark.parametrize("row, column, value, field, message", [
    (2, "phase", "compression", "phase", "unknown phase label"),
    (2, "sigma_e", "0", "sigma_e", "must be > 0"),
    (2, "sigma_e", "-0.001", "sigma_e", "must be > 0"),
    (3, "sigma_e", "inf", "sigma_e", "not finite"),
    (2, "rh", "1.2", "rh", "(0, 1]"),
    (2, "rh", "75", "rh", "(0, 1]"),
    (3, "test", "DU50.9", "test", "no protocol"),
    (3, "test", "DU50.1", "test", "the sidecar says"),
    (3, "stage", "26", "stage", "outside the protocol"),
    (3, "stage", "2.5", "stage", "not an integer"),
    (3, "phase", "unloading", "phase", "is a loading stage"),
    (3, "sigma_v_kPa", "50", "sigma_v_kPa", "decreases within a loading phase"),
    (5, "sigma_v_kPa", "900", "sigma_v_kPa", "increases within an unloading phase"),
    (2, "e", "0.29x", "e", "is not a number"),
    (2, "e", "", "e", "missing value"),
    (2, "time_in_stage_h", "abc", "time_in_stage_h", "is not a number"),
    (4, "kind", "digitised", "kind", "allowed measured, reported"),
])
def test_bad_cells_name_file_row_and_field(tmp_path, row, column, value, field, message):
    rows = list(GOOD_ROWS)
    rows[row - 1] = with_cell(rows[row - 1], column, value)
    path = write_table(tmp_path, rows)
    with pytest.raises(InputFileError) as err:
        labdata.load_lab(path)
    text = str(err.value)
    assert text.startswith(path) and f"row {row}: {field}:" in text and message in text, text


@pytest.mark.parametrize("drop, message", [("sigma_e", "missing column"), ("phase", "missing column"),
                                           ("e", "sidecar says sigma_e")])
def test_missing_columns_are_named(tmp_path, drop, message):
    keep = [i for i, c in enumerate(HEADER.split(",")) if c != drop]
    cut = lambda line: ",".join(line.split(",")[i] for i in keep)  # noqa: E731
    path = write_table(tmp_path, [cut(r) for r in GOOD_ROWS], header=cut(HEADER))
    with pytest.raises(InputFileError, match=re.escape(f"{path}: header: {drop}: ") + ".*" + message):
        labdata.load_lab(path)


@pytest.mark.parametrize("sidecar, field, message", [
    ({"test": "DU50.7"}, "test", "no protocol for this test"),
    ({"format": "rockfill-lab/0"}, "format", "expected 'rockfill-lab/1'"),
    ({"uncertainty_of": "sigma_v_kPa"}, "uncertainty_of", "allowed e, eps_v"),
    ({"units": {"sigma_v_kPa": "MPa"}}, "units.sigma_v_kPa", "no conversion"),
    ({"source": ""}, "source", "missing or empty"),
    ({"uncertainty": 0.1}, "uncertainty", "unknown field"),
])
def test_bad_sidecars_name_file_and_field(tmp_path, sidecar, field, message):
    path = write_table(tmp_path, GOOD_ROWS, **sidecar)
    with pytest.raises(InputFileError, match=re.escape(f"{labdata.sidecar_path(path)}: sidecar: {field}: ") + ".*"
                       + re.escape(message)):
        labdata.load_lab(path)


def test_ragged_rows_and_stage_order(tmp_path):
    with pytest.raises(InputFileError, match=r"row 2: cells: 11 cells"):
        labdata.load_lab(write_table(tmp_path, [GOOD_ROWS[0], GOOD_ROWS[1].rsplit(",", 1)[0]]))
    with pytest.raises(InputFileError, match=r"row 2: stage: 0 after stage 1"):
        labdata.load_lab(write_table(tmp_path, [GOOD_ROWS[1], GOOD_ROWS[0]]))


@pytest.mark.parametrize("change, field, message", [
    ({"kind": "measured"}, "kind", "'reported'"),
    ({"sigma": 0}, "sigma", "must be a finite number > 0"),
    ({"tests": ["DU50.2", "XX"]}, "test", "no protocol"),
    ({"stages": [19, 40]}, "stages", "outside the protocol"),
    ({"relation": "order"}, "value", "an ordering is a list"),
    ({"origin": "model"}, "origin", "allowed lab, numerical"),
    ({"quote": ""}, "quote", "missing or empty"),
])
def test_bad_facts_name_file_fact_and_field(tmp_path, change, field, message):
    doc = labdata.load_facts()
    doc["facts"][0].update(change)
    path = tmp_path / "facts.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(InputFileError, match=re.escape(f"{path}: fact 1 (DU50.2.collapse_on_flooding): {field}: ")
                       + ".*" + re.escape(message)):
        labdata.load_facts(str(path))


def _all_or_nothing(seed):
    """18 runs at strength 0 (the base's: exactly 0) and 12 above it that collapse by 15 where the
    strength exceeds the calibration input, in 4 of 5 packings: the DEM's flooding collapse."""
    rng = np.random.default_rng(seed)
    X0 = np.column_stack([rng.uniform(size=18), np.zeros(18)])
    X1 = rng.uniform(size=(12, 2))
    hit = (X1[:, 0] < X1[:, 1]) & (rng.uniform(size=12) < 0.8)
    return np.vstack([X0, X1]), np.concatenate([np.zeros(18), np.where(hit, 15.0, 0.0)])


@pytest.mark.parametrize("seed", [1, 3, 5])
def test_strength_scaled_noise_averages_an_all_or_nothing_effect_instead_of_interpolating_it(seed):
    X, y = _all_or_nothing(seed)
    box = [(0.0, 1.0)] * 2
    plain = emulator.GPEmulator(bounds=box, n_restarts=1, seed=0).fit(X, y)
    scaled = emulator.GPEmulator(bounds=box, n_restarts=1, seed=0, strength_noise=True).fit(X, y)
    # a homoscedastic nugget must fit the exact zeros at strength 0: each effect run its own bump
    assert plain.interpolating()[1] == [0]
    assert scaled.interpolating() == [[], []]
    assert scaled.gps[0].log_marginal_likelihood_value_ > plain.gps[0].log_marginal_likelihood_value_
    # the scatter goes to the noise that grows with the strength; the mean rises from 0
    assert scaled.strength_noise_variance()[0] > 5.0 ** 2 and plain.strength_noise_variance()[0] == 0.0
    mean, _ = scaled.predict(np.array([[0.5, 0.0], [0.5, 0.5], [0.5, 1.0]]), include_noise=False)
    assert abs(mean[0]) < 0.1 and mean[1] > 1.5 and mean[2] > 1.5


def test_strength_scaled_noise_kernel_is_diagonal_in_the_strength_with_its_log_gradient():
    k = emulator.StrengthScaledNoise(noise_level=0.3)
    U = np.array([[0.2, 0.0], [0.7, 0.5], [0.1, 1.0]])
    K, dK = k(U, eval_gradient=True)
    assert np.allclose(K, np.diag([0.0, 0.15, 0.3])) and np.allclose(k.diag(U), np.diag(K))
    h = 1e-6  # d K / d log(noise_level), as sklearn's optimiser expects
    numeric = (k.clone_with_theta(k.theta + h)(U) - k.clone_with_theta(k.theta - h)(U)) / (2 * h)
    assert np.allclose(dK[:, :, 0], numeric, atol=1e-8)
    assert np.all(k(U, U[:2]) == 0.0)  # between distinct runs: no correlation


def test_curve_emulator_names_the_increments_it_interpolates_in():
    X, y = _all_or_nothing(1)
    Y = np.cumsum(np.column_stack([np.zeros(30), y, np.sin(3 * X[:, 0]) + X[:, 1]]), axis=1)
    # increment 0 is constant (not emulated): the flag is in the numbering of all increments
    plain = designs.CurveEmulator(X, Y, blocks=[slice(0, 3)])
    assert plain.check(X[:10], Y[:10]).interpolating == [[], [1]]
    scaled = designs.CurveEmulator(X, Y, blocks=[slice(0, 3)], strength_noise=True)
    assert scaled.check(X[:10], Y[:10]).interpolating == [[], []]


# ---------------------------------------------------------------- paired design (common random numbers)
def _packed_runs(theta, s, seeds, effect_slope=2.0):
    """Readings of a 3-reading curve whose increments are 1 + theta + packing, 0.5 theta + packing
    and effect_slope s + 0.2 s packing (the effect only in the last, its scatter growing with s);
    the packing offsets are drawn from the seed, so that a run and its partner share them."""
    rows = []
    for t, a, seed in zip(theta, s, seeds):
        e = np.random.default_rng(int(seed)).normal(0.0, 0.5, 3)
        rows.append(np.cumsum([1 + t + e[0], 0.5 * t + e[1], effect_slope * a + 0.2 * a * e[2]]))
    return np.array(rows)


def _paired_setup():
    blocks = [slice(0, 3)]
    tb = np.tile(np.linspace(0.0, 1.0, 8), 3)  # replicated: the base's GP must see its packing scatter
    base = designs.CurveEmulator(tb[:, None], _packed_runs(tb, np.zeros(24), range(24)), blocks=blocks)
    X = emulator.latin_hypercube([(0.0, 1.0)] * 2, 14, 5)
    seeds = np.arange(100, 114)
    effect = _packed_runs(X[:, 0], X[:, 1], seeds)
    partner = _packed_runs(X[:, 0], np.zeros(14), seeds)
    paired = designs.PairedCurveEmulator(base, X, effect, partner, tb[:, None])
    return base, paired, X, effect, blocks


def test_paired_emulator_leaves_what_the_effect_cannot_move_to_the_base_and_finds_the_effect():
    base, paired, X, effect, blocks = _paired_setup()
    U = np.array([[0.2, 0.0], [0.2, 0.9], [0.7, 0.5], [0.9, 1.0]])
    inc, _ = paired.predict_increments(U)
    # the first two increments: the differences of the pairs are exactly 0, not emulated
    assert not paired.delta.varying[:2].any() and paired.delta.varying[2]
    assert np.array_equal(inc[:, :2], base.predict_increments(U[:, :1])[0][:, :2])
    # the effect's shift from the pairs, packing-free: 2 s (its scatter is 0.1 s here)
    shift = inc[:, 2] - paired.predict_increments(np.column_stack([U[:, 0], np.zeros(4)]))[0][:, 2]
    assert np.allclose(shift, 2.0 * U[:, 1], atol=0.15)
    # readings: the base's readings plus the summed shift
    assert np.allclose(paired.predict_mean(U), base.predict_mean(U[:, :1]) + np.cumsum(inc - np.column_stack(
        [inc[:, :2], base.predict_increments(U[:, :1])[0][:, 2]]), axis=1))
    # unpaired, the same runs with the base's leave packing scatter in the shift of the first increment
    tb = np.tile(np.linspace(0.0, 1.0, 8), 3)
    Xu = np.vstack([X, np.column_stack([tb, np.zeros(24)])])
    Yu = np.vstack([effect, _packed_runs(tb, np.zeros(24), range(24))])
    unpaired = designs.CurveEmulator(Xu, Yu, blocks=blocks, strength_noise=True)
    moved = unpaired.predict_increments(U[[1]])[0][0, 0] - unpaired.predict_increments(U[[0]])[0][0, 0]
    assert abs(moved) > 0.1  # 0.45 with these seeds, where the paired emulator moves it by exactly 0


def test_paired_emulator_check_covers_new_unpaired_runs_and_refuses_a_wrong_effect():
    base, paired, X, effect, blocks = _paired_setup()
    Xh = emulator.latin_hypercube([(0.0, 1.0)] * 2, 40, 9)
    good = paired.check(Xh, _packed_runs(Xh[:, 0], Xh[:, 1], range(500, 540)))
    assert good.coverage_95 >= 0.85 and len(good.interpolating) == 2
    with pytest.raises(emulator.EmulatorInvalid, match="interval covers"):
        paired.check(Xh, _packed_runs(Xh[:, 0], Xh[:, 1], range(500, 540), effect_slope=6.0))


def test_paired_design_gives_each_candidate_training_run_a_partner_on_the_same_packing():
    from rockfill.diagnosis.model.candidates import CalibrationParameter, Candidate
    space = designs.Space([CalibrationParameter("test.bond_strength", 1e6, 1e7, True)],
                            [Candidate("weakeningLoss", 0.9), Candidate("corrosionRate", 1.0)])
    sizes = designs.DesignSizes(base_train=4, candidate_train=5, holdout=3)
    plain = designs._design_points(space, designs.Design.make(space, sizes), [1, 2, 3])
    sizes.paired = True
    entries, points = designs._design_points(space, designs.Design.make(space, sizes), [1, 2, 3])
    n = len(plain[0])
    assert points[:n] == plain[1][:n] or all(  # the unpaired runs are unchanged (cached runs reused)
        np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2] for a, b in zip(points[:n], plain[1]))
    runs = [i for i, e in enumerate(entries[:n]) if e[0] != designs.BASE and e[1] == "train"]
    assert len(entries) == n + len(runs) == n + 10
    for i, j in zip(runs, range(n, len(entries))):
        assert entries[j][0] == entries[i][0] and entries[j][1] == "pair"
        assert np.array_equal(points[j][0], points[i][0]) and points[j][1] == {} and points[j][2] == points[i][2]
        assert points[i][1] and points[i][1][entries[i][0]] > 0
