"""The residual measures of the gap diagnosis (rockfill.diagnosis.statistics.residuals,
docs/diagnosis-statistics.md): standardised residuals, RMSE ratio, chi2/n, interval coverage and
the Student likelihood's interval."""
import math

import numpy as np
import pytest
from scipy import stats

from rockfill.diagnosis.statistics import residuals


def test_standardised_residuals_combine_the_three_uncertainties():
    z = residuals.standardised_residuals([13.0, -26.0], [0.0, 0.0], 3.0, 4.0, 12.0)
    np.testing.assert_allclose(z, [1.0, -2.0])
    with pytest.raises(ValueError, match="uncertainty"):
        residuals.standardised_residuals([1.0], [0.0], 0.0)


def test_rmse_ratio_chi2_and_coverage(binomial_se):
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


def test_coverage_interval_of_the_student_likelihood(binomial_se):
    """The 95 % half-width of a unit-variance t_dof reading covers 95 % of 20000 t_4 draws; at unit
    variance it is within 2 % of the normal's z (at 95 % the choice matters little)."""
    n, dof = 20000, 4
    y = math.sqrt((dof - 2) / dof) * np.random.default_rng(12).standard_t(dof, n)
    hw = residuals.interval_halfwidth(1.0, 0.95, dof)
    assert hw == pytest.approx(stats.t.ppf(0.975, dof) * math.sqrt(0.5))
    assert abs(hw / stats.norm.ppf(0.975) - 1) < 0.02
    assert abs(residuals.interval_coverage(y, np.zeros(n), np.ones(n), 0.95, dof) - 0.95) < 4 * binomial_se(0.95, n)
    assert residuals.interval_halfwidth(2.0, 0.5, dof) == pytest.approx(2 * stats.t.ppf(0.75, dof) * math.sqrt(0.5))
