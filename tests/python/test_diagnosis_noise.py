"""The noise model of the gap diagnosis (rockfill.diagnosis.statistics.noise,
docs/diagnosis-statistics.md): the seed covariance estimated on increments and the small-sample
factor. Tolerances are standard errors of the sample sizes."""
import math

import numpy as np
import pytest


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
