"""Sensitivity and detectability in the gap diagnosis (rockfill.diagnosis.statistics.sensitivity,
docs/diagnosis-statistics.md): Sobol indices against Ishigami's analytic ones, local sensitivity,
the minimum detectable effect under the normal and the Student likelihood, and the separation of
shifted innovations. Tolerances are standard errors of the sample sizes."""
import math

import numpy as np
import pytest
from scipy import stats

from rockfill.diagnosis.statistics import sensitivity
from rockfill.diagnosis.statistics import hypothesis_tests as dstats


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


def test_the_boundary_lrt_has_the_planned_power_at_the_mde(binomial_se):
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


def test_the_mde_under_the_student_likelihood_has_at_least_its_planned_power_on_t_innovations(binomial_se):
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
