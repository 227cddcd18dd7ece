"""Residual measures of the gap (docs/diagnosis-statistics.md): standardised residuals with the
lab, seed-to-seed and emulator uncertainties combined, RMSE ratio, chi2/n, interval coverage and
a segment's chi-squared p-value (the input of the heat map's FDR control)."""
import numpy as np
from scipy import stats

from rockfill.diagnosis.statistics.hypothesis_tests import sum_of_squares_sf, unit_t_scale2


def combined_sd(sigma_lab, sigma_seed=0.0, sigma_emulator=0.0):
    """sqrt(sigma_lab^2 + sigma_seed^2 + sigma_emulator^2): independent sources, added in variance."""
    sd = np.sqrt(np.square(sigma_lab) + np.square(sigma_seed) + np.square(sigma_emulator))
    if np.any(~(sd > 0)):
        raise ValueError("a combined standard deviation is zero or NaN: every reading needs an uncertainty")
    return sd


def standardised_residuals(observed, predicted, sigma_lab, sigma_seed=0.0, sigma_emulator=0.0):
    """z = (observed - predicted) / sqrt(sigma_lab^2 + sigma_seed^2 + sigma_emulator^2)."""
    r = np.asarray(observed, float) - np.asarray(predicted, float)
    return r / combined_sd(sigma_lab, sigma_seed, sigma_emulator)


def rmse(residuals):
    r = np.asarray(residuals, float)
    if r.size == 0:
        raise ValueError("RMSE of no residuals")
    return float(np.sqrt(np.mean(r ** 2)))


def rmse_ratio(residuals_before, residuals_after):
    """RMSE_before / RMSE_after: > 1 when the change (an added effect) shrinks the gap."""
    return rmse(residuals_before) / rmse(residuals_after)


def chi2_per_n(z):
    """sum(z^2) / n of standardised residuals: about 1 when the uncertainties account for the misfit."""
    z = np.asarray(z, float)
    if z.size == 0:
        raise ValueError("chi2/n of no residuals")
    return float(np.mean(z ** 2))


def segment_pvalue(z):
    """P(chi2_n > sum z^2): the misfit of a segment of n standardised residuals, tested against
    independent N(0, 1) readings (correlated readings need the Mahalanobis form instead)."""
    z = np.asarray(z, float)
    if z.size == 0:
        return float("nan")  # an empty cell of the heat map: no test
    return sum_of_squares_sf(float(np.sum(z ** 2)), z.size)


def interval_halfwidth(sd, level, dof=None):
    """Half-width of the central interval of probability `level` of a reading with s.d. sd:
    z_((1+level)/2) sd (normal), or that quantile of a unit-variance Student t (dof > 2)."""
    if not 0 < level < 1:
        raise ValueError(f"level = {level}: must be in (0, 1)")
    q = 0.5 + level / 2
    z = stats.norm.ppf(q) if dof is None else stats.t.ppf(q, dof) * np.sqrt(unit_t_scale2(dof))
    return z * np.asarray(sd, float)


def interval_coverage(observed, mean, sd, level=0.95, dof=None):
    """Share of observations inside the central predictive interval mean +- z sd (normal, or
    unit-variance Student t with dof)."""
    inside = np.abs(np.asarray(observed, float) - np.asarray(mean, float)) <= interval_halfwidth(sd, level, dof)
    if inside.size == 0:
        raise ValueError("coverage of no observations")
    return float(np.mean(inside))
