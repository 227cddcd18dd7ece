"""HOW FAR the gap shrinks (docs/diagnosis.md): before (base) and after (best candidate), per
phase and overall: RMSE of the innovations and their ratio, chi2/n, and the coverage of the
nominal 95 % interval of each reading (marginal s.d.: lab + seed + emulator; the quantile of the
likelihood's density, normal or unit-variance Student t). On held-out tests
(each predicted from a fit to the others) when there are two or more tests, else in-sample."""
import math

import numpy as np

from rockfill.diagnosis.statistics.residuals import chi2_per_n, interval_coverage, rmse


def _by_phase(dataset, tests):
    phases = {}
    for t in dataset.tests:
        if t.test in tests:
            for i, ph in enumerate(t.phase):
                phases.setdefault(ph, []).append((t.test, i))
    return phases


def _gather(states, field, where):
    """Values of `field` for readings `where` [(test, i)], each test from its own State."""
    return np.array([getattr(states[t], field)[t][i] for t, i in where])


def _observed(dataset, where):
    return np.array([dataset.by_name(t).value[i] for t, i in where])


def _measures(states, dataset, where, dof):
    w = _gather(states, "w", where)
    y = _observed(dataset, where)
    m = _gather(states, "mean", where)
    s = _gather(states, "marginal_sd", where)
    return {"n": len(where), "rmse": rmse(w), "chi2_per_n": chi2_per_n(w), "coverage_95": interval_coverage(y, m, s, 0.95, dof)}


def shrinkage(dataset, before, after, tests=None, dof=None):
    """before/after: {test: State} (held-out: each test's own fit; in-sample: one State for all);
    dof: of the innovations' Student t (None: normal)."""
    tests = list(tests or dataset.names)
    groups = dict(_by_phase(dataset, tests))
    groups["all"] = [(t.test, i) for t in dataset.tests if t.test in tests for i in range(t.n)]
    out = {}
    for name, where in groups.items():
        b = _measures(before, dataset, where, dof)
        row = {"n": b["n"], "before": b}
        if after is not None:
            a = _measures(after, dataset, where, dof)
            row["after"] = a
            row["rmse_ratio"] = b["rmse"] / a["rmse"] if a["rmse"] > 0 else math.inf
        out[name] = row
    return out
