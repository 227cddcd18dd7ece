"""WHERE the gap lies (docs/diagnosis.md): innovations summed by test x phase x stress band,
each cell's sum of squares tested against its distribution under the noise model (chi2_n, or
n squared unit-variance t; the innovations are independent under the model, so the cells are
too), Benjamini-Hochberg over the cells; and feature residuals (yield stress, Cc, Cs,
collapse on wetting, creep per log cycle) against the seed and lab spread of each feature."""
import math

import numpy as np

from rockfill.diagnosis.data.features import curve_features, features_of
from rockfill.diagnosis.statistics.hypothesis_tests import benjamini_hochberg, sum_of_squares_sf


def cells(dataset, state, dof=None):
    """One row per non-empty cell: test, phase, band, n, chi2, p and the signed mean z."""
    out = []
    labels = dataset.band_labels()
    for t in dataset.tests:
        w = state.w[t.test]
        band = dataset.band_of(t.sigma_v_kPa)
        phases = list(dict.fromkeys(t.phase))
        for ph in phases:
            for b in range(len(labels)):
                idx = np.flatnonzero((np.array(t.phase) == ph) & (band == b))
                if len(idx) == 0:
                    continue
                chi2 = float(np.sum(w[idx] ** 2))
                out.append({"test": t.test, "phase": ph, "band": labels[b], "n": int(len(idx)), "chi2": chi2,
                            "p": sum_of_squares_sf(chi2, len(idx), dof), "z": float(np.sum(w[idx]) / math.sqrt(len(idx))),
                            "readings": (t.row[idx]).tolist()})
    return out


def flag_cells(rows, alpha):
    q, reject = benjamini_hochberg(np.array([r["p"] for r in rows]), alpha)
    for r, qi, ri in zip(rows, q, reject):
        r["q"], r["flagged"] = float(qi), bool(ri)
    return rows


def where(dataset, state, alpha, dof=None):
    """The heat map's cells, flagged by BH; dof: the noise model's (None: normal innovations)."""
    return flag_cells(cells(dataset, state, dof), alpha)


# ---------------------------------------------------------------- features
def _lab_spread(test, draws, rng):
    """Features of the lab readings with their uncertainty drawn again: s.d. per feature."""
    sims = [features_of(test, test.value + test.sigma * rng.standard_normal(test.n)) for _ in range(draws)]
    return _sd(sims)


def _sd(feature_dicts):
    keys = set().union(*feature_dicts) if feature_dicts else set()
    return {k: float(np.std([f[k] for f in feature_dicts if k in f], ddof=1)) for k in keys
            if sum(k in f for f in feature_dicts) >= 2}


def feature_residuals(dataset, noise, state, draws=200, seed=0):
    """Lab feature - model feature (the model's mean curve at `state`), in s.d. of seed spread
    (features of the replicate runs) and lab spread (the readings redrawn) combined."""
    rng = np.random.default_rng(seed)
    rows = []
    for t in dataset.tests:
        lab = features_of(t)
        model = curve_features(t.stage, t.phase, t.sigma_v_kPa, t.time_h, state.mean[t.test])
        seed_sd = _sd([features_of(t, y) for y in noise.replicates[t.test]])
        lab_sd = _lab_spread(t, draws, rng)
        for k, v in lab.items():
            if k not in model:
                continue
            sd = math.hypot(seed_sd.get(k, 0.0), lab_sd.get(k, 0.0))
            rows.append({"test": t.test, "feature": k, "lab": v, "model": model[k], "sd_seed": seed_sd.get(k, 0.0),
                         "sd_lab": lab_sd.get(k, 0.0), "z": (v - model[k]) / sd if sd > 0 else math.nan})
    return rows
