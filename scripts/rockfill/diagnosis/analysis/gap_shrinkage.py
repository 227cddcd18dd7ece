"""HOW FAR the gap shrinks (docs/diagnosis.md): before (base) and after (best candidate), per
phase and overall, on ONE covariance common to both models: the lab's and the packings' (and the
user's discrepancy and lab-specimen terms, where given), without either model's emulator
variance. Each model standardised by its own emulator variance would let the candidate's larger
one shrink its residuals by variance alone. Measures: the RMSE of the innovations under the
common covariance and its ratio, the same RMSE in strain units (the raw residual), chi2/n, and
the coverage of each reading's nominal 95 % interval (the common marginal s.d.; the quantile of
the likelihood's density, normal or unit-variance Student t). On held-out tests (each predicted
from a fit to the others, its candidate chosen without it) when there are two or more tests,
else in-sample."""
import math

import numpy as np
from scipy import linalg

from rockfill.diagnosis.statistics.residuals import chi2_per_n, interval_coverage, rmse


def _by_phase(dataset, tests):
    phases = {}
    for t in dataset.tests:
        if t.test in tests:
            for i, ph in enumerate(t.phase):
                phases.setdefault(ph, []).append((t.test, i))
    return phases


def common_terms(likelihood, states, tests):
    """{test: (innovations, residuals, marginal s.d.)} of each test's State against the common
    covariance likelihood.fixed[test] (lab + packing)."""
    out = {}
    for t in tests:
        data = likelihood.dataset.by_name(t)
        r = data.value - states[t].mean[t]
        cov = likelihood.fixed[t]
        w = linalg.solve_triangular(np.linalg.cholesky(cov), r, lower=True)
        out[t] = (w, r, np.sqrt(np.diag(cov)))
    return out


def _measures(terms, where, dof):
    w = np.array([terms[t][0][i] for t, i in where])
    r = np.array([terms[t][1][i] for t, i in where])
    sd = np.array([terms[t][2][i] for t, i in where])
    return {"n": len(where), "rmse": rmse(w), "rmse_strain": rmse(r), "chi2_per_n": chi2_per_n(w),
            "coverage_95": interval_coverage(r, np.zeros_like(r), sd, 0.95, dof)}


def _ratio(before, after):
    """before / after; None where both are 0 (e.g. seating readings, 0 by definition)."""
    if after > 0:
        return before / after
    return None if before == 0 else math.inf


def shrinkage(likelihood, before, after, tests=None):
    """before/after: {test: State} (held-out: each test's own fit; in-sample: one State for all);
    likelihood: gives the readings, the common covariance and the density (its dof)."""
    dataset = likelihood.dataset
    tests = list(tests or dataset.names)
    groups = dict(_by_phase(dataset, tests))
    groups["all"] = [(t.test, i) for t in dataset.tests if t.test in tests for i in range(t.n)]
    tb = common_terms(likelihood, before, tests)
    ta = common_terms(likelihood, after, tests) if after is not None else None
    out = {}
    for name, where in groups.items():
        b = _measures(tb, where, likelihood.dof)
        row = {"n": b["n"], "before": b}
        if ta is not None:
            a = _measures(ta, where, likelihood.dof)
            row["after"] = a
            row["rmse_ratio"] = _ratio(b["rmse"], a["rmse"])
            row["rmse_strain_ratio"] = _ratio(b["rmse_strain"], a["rmse_strain"])
        out[name] = row
    return out
