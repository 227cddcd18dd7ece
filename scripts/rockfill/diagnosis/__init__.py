"""Statistics of the sim-to-real gap diagnosis (docs/diagnosis-statistics.md):
pure numpy/scipy/sklearn, no DEM. Modules:

- stats: boundary-corrected likelihood-ratio test, Holm and Benjamini-Hochberg corrections;
- residuals: standardised residuals, RMSE ratio, chi2/n, interval coverage, segment p-values;
- sensitivity: Sobol indices, local finite-difference sensitivity, minimum detectable effect;
- emulator: GP emulator with held-out validation (EmulatorInvalid when it fails).
"""
from rockfill.diagnosis.model.emulator import EmulatorInvalid, EmulatorValidation, GPEmulator, latin_hypercube
from rockfill.diagnosis.statistics.residuals import chi2_per_n, combined_sd, interval_coverage, rmse, rmse_ratio, segment_pvalue, standardised_residuals
from rockfill.diagnosis.statistics.sensitivity import SobolResult, detection_threshold, linear_minimum_detectable_effect, local_gradient, local_sensitivity, minimum_detectable_effect, shift_in_standard_errors, sobol_indices
from rockfill.diagnosis.statistics.hypothesis_tests import benjamini_hochberg, boundary_lrt, boundary_lrt_critical_value, boundary_lrt_pvalue, holm, lrt_statistic

__all__ = ["EmulatorInvalid", "EmulatorValidation", "GPEmulator", "latin_hypercube",
           "chi2_per_n", "combined_sd", "interval_coverage", "rmse", "rmse_ratio", "segment_pvalue",
           "standardised_residuals",
           "SobolResult", "detection_threshold", "linear_minimum_detectable_effect", "local_gradient",
           "local_sensitivity", "minimum_detectable_effect", "shift_in_standard_errors", "sobol_indices",
           "benjamini_hochberg", "boundary_lrt", "boundary_lrt_critical_value", "boundary_lrt_pvalue", "holm",
           "lrt_statistic"]
