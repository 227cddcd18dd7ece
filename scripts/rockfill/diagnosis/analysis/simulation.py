"""Null and power of the diagnosis's tests, calibrated by simulation at the fitted calibration
(docs/diagnosis.md, step 3b).

After the base fit, the model is run on fresh packings (seeds no design run uses) at the fitted
calibration theta0, snapped to a grid of SNAP in the unit box so that diagnoses whose fits land
close together share the runs:
- the noise model is taken from these runs: the packing spread where the data are, not at the
  box centre, where bonds are stronger or weaker and packings scatter less or more;
- each run, with lab noise drawn at the lab's s.d., is a pseudo-dataset of a model that is
  right. Through the frozen emulators its gap chi2 and each candidate's Lambda are draws from
  their null distributions (each with the noise model of the other runs: leave one out). Their
  means give the inflation factors c = max(1, mean Lambda_null / 0.5) per candidate (0.5 is the
  mean of the boundary mixture 1/2 chi2_0 + 1/2 chi2_1) and c_gap = max(1, mean chi2_null / E
  chi2) for the gap; the diagnosis then uses the p-values of Lambda / c and chi2 / c_gap;
- runs at theta0 with each candidate of the Holm family at its MDE (the strength snapped up to
  the grid) are pseudo-datasets with the effect: the share of them whose calibrated p passes the
  level the candidate is tested at is its simulated power at the MDE (Clopper-Pearson interval).
The factors only ever inflate (c >= 1): with a dozen null runs a deflation would be noise."""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from rockfill.diagnosis.analysis.attribution import lrt
from rockfill.diagnosis.model.designs import run_points, strain_outputs
from rockfill.diagnosis.statistics.fitting import Likelihood, fit, state_at
from rockfill.diagnosis.statistics.hypothesis_tests import boundary_lrt_pvalue, clopper_pearson
from rockfill.diagnosis.statistics.noise import MIN_REPLICATES, noise_model_of_runs

SNAP = 0.05                  # grid of the unit box the simulation's inputs are snapped to
NULL_SEED0 = 5000            # null runs: seeds 5001, 5002, ...
POWER_SEED0 = 6000           # power runs of the i-th candidate: seeds 6001 + 100 i, ...
MEAN_NULL_LAMBDA = 0.5       # E Lambda under 1/2 chi2_0 + 1/2 chi2_1


def snap(u, step=SNAP, up=False):
    """u rounded to the grid (up: to the grid point at or above), inside [0, 1]."""
    u = np.asarray(u, float) / step
    return np.clip((np.ceil(u - 1e-9) if up else np.round(u)) * step, 0.0, 1.0)


def pseudo_dataset(dataset, y, rng):
    """The dataset with its readings replaced by model readings y (all tests concatenated) plus
    lab noise at each reading's lab s.d."""
    sl = dataset.slices()
    tests = [dataclasses.replace(t, value=y[sl[t.test]] + rng.normal(0.0, 1.0, t.n) * t.sigma) for t in dataset.tests]
    return dataclasses.replace(dataset, tests=tests)


def _ok(Y, seeds):
    keep = ~np.isnan(Y).any(axis=1)
    return Y[keep], [s for s, k in zip(seeds, keep) if k]


def null_runs(evaluator, space, dataset, u0, n, seed0=NULL_SEED0):
    """(snapped calibration, runs x readings, seeds that ran) of n fresh packings at u0."""
    us = snap(u0)
    seeds = list(range(seed0 + 1, seed0 + n + 1))
    Y = run_points(evaluator, space, dataset, [(us, {}, s) for s in seeds], strain_outputs)
    return (us,) + _ok(Y, seeds)


def null_statistics(emulators, dataset, Y, seeds, names, likelihood_kind, rng, terms=None):
    """Leave-one-out null draws: for each run, (gap chi2 at its base fit, {candidate: Lambda}),
    the noise model from the other runs (terms: adds the user's terms to a noise model); names:
    the candidates asked."""
    p = emulators.space.p
    terms = terms or (lambda n: n)
    chi2, lam = [], {n: [] for n in names}
    for j in range(len(Y)):
        others = [i for i in range(len(Y)) if i != j]
        noise = terms(noise_model_of_runs(dataset, Y[others], [seeds[i] for i in others], likelihood_kind))
        lik = Likelihood(pseudo_dataset(dataset, Y[j], rng), noise)
        b = fit(emulators.predictor(), lik)
        chi2.append(state_at(emulators.predictor().predict, b.u, lik).chi2(dataset.names))
        for n in names:
            lam[n].append(lrt(emulators.predictor(n), lik, p)[2])
    return np.array(chi2), {n: np.array(v) for n, v in lam.items()}


def inflation(values, expected):
    """max(1, mean / expected): the factor a statistic's null draws exceed its reference by."""
    values = np.asarray(values, float)
    return max(1.0, float(np.mean(values)) / expected) if len(values) else 1.0


def power_at_mde(evaluator, emulators, dataset, noise, u0, candidate, index, mde, n, level, scale, rng,
                 seed0=POWER_SEED0):
    """Simulated power of one candidate at (u0, its MDE snapped up): the share of n fresh packings
    run with the effect whose calibrated p (of Lambda / scale) is at or below `level`."""
    space = emulators.space
    su = float(snap(mde / candidate.hi, up=True))
    seeds = list(range(seed0 + 100 * index + 1, seed0 + 100 * index + n + 1))
    Y = run_points(evaluator, space, dataset, [(snap(u0), {candidate.name: su}, s) for s in seeds], strain_outputs)
    Y, seeds = _ok(Y, seeds)
    lams = [lrt(emulators.predictor(candidate.name), Likelihood(pseudo_dataset(dataset, y, rng), noise), space.p)[2]
            for y in Y]
    passed = sum(boundary_lrt_pvalue(lam / scale) <= level for lam in lams)
    lo, hi = clopper_pearson(passed, len(lams)) if lams else (math.nan, math.nan)
    return {"strength": su * candidate.hi, "described": candidate.describe_strength(su * candidate.hi),
            "runs": len(lams), "flagged": int(passed), "power": passed / len(lams) if lams else math.nan,
            "ci95": [lo, hi], "level": level, "Lambda": [float(x) for x in lams], "seeds": seeds}


def enough(seeds):
    return len(seeds) >= MIN_REPLICATES + 1  # leave-one-out noise models need MIN_REPLICATES each
