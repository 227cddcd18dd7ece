"""The likelihood and the fit of the gap diagnosis (rockfill.diagnosis.statistics.fitting,
docs/diagnosis-statistics.md): innovations in increments, the Student density of the innovations,
and what the Student likelihood does with a reading far outside the replicates."""
import math

import numpy as np
import pytest
from scipy import stats

from rockfill.diagnosis.statistics import hypothesis_tests as dstats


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


def test_innovations_with_anchored_emulator_coordinates_are_those_of_the_readings_covariance():
    """Emulator variances of anchored coordinates (diagnosis.increments.Coordinates) mapped to the
    increments give the innovations of the readings' covariance C + M diag(v) M' computed directly."""
    from rockfill.diagnosis.data.increments import Coordinates, increment_covariance
    from rockfill.diagnosis.statistics.fitting import innovations
    rng = np.random.default_rng(11)
    c = Coordinates.anchored([slice(0, 6)], ["seating", "loading", "wetting", "hold", "hold", "unloading"])
    A = rng.normal(size=(6, 6))
    C = A @ A.T + 6 * np.eye(6)
    v = rng.uniform(0.5, 2.0, size=6)
    y, m = rng.normal(size=6), rng.normal(size=(2, 6))
    M = c.inverse()
    G = Coordinates.increments([slice(0, 6)]).matrix() @ M
    L = np.linalg.cholesky(C + (M * v) @ M.T)
    direct = np.linalg.solve(L, (y[None] - m).T).T
    w, logdiag = innovations(y, m, increment_covariance(C), np.tile(v, (2, 1)), G)
    np.testing.assert_allclose(w, direct, atol=1e-10)
    np.testing.assert_allclose(logdiag[0], np.log(np.diag(L)), atol=1e-10)
    w2, _ = innovations(y, m, increment_covariance(C), np.vstack([v, 2 * v]), G)
    L2 = np.linalg.cholesky(C + (M * (2 * v)) @ M.T)
    np.testing.assert_allclose(w2[1], np.linalg.solve(L2, y - m[1]), atol=1e-10)
