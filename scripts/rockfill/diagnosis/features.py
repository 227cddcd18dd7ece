"""Features of an oedometer curve (docs/diagnosis.md), from readings (stage, phase, sigma_v,
time in stage, eps_v), the same function for lab tables and model curves:

- yield_stress_kPa, bend_ratio: over the first loading branch, the stress at which the local
  compressibility d eps / d log10 sigma first reaches half-way from its first value to its
  largest, and the ratio largest / first (a clastic yield is a bend: ratio well above 1);
- Cc_eps, Cs_eps: compression and swelling indices in strain, d eps / d log10 sigma over the
  first loading branch and over the first unloading branch with the peak before it (the void
  ratio indices are (1 + e0) times these);
- collapse_stageN: strain on wetting at stage N, to the last reading of the wetting and of the
  holds that follow it, from the last reading before it;
- creep_stageN: d eps / d log10 t over the readings of a stage taken at two or more times > 0.
A feature the readings cannot give is left out (not NaN)."""
import math

import numpy as np


def _stage_ends(stage, keep):
    """Index of the last reading of each stage among the readings where keep is true."""
    last = {}
    for i in np.flatnonzero(keep):
        last[stage[i]] = i
    return np.array(sorted(last.values()), int)


def _first_branch(phase, stage, name, with_start=False):
    """Stage-end readings of the first run of consecutive `name` stages (and the reading before)."""
    idx = [i for i, p in enumerate(phase) if p == name]
    if not idx:
        return np.array([], int)
    run = [idx[0]]
    for i in idx[1:]:
        if i != run[-1] + 1:
            break
        run.append(i)
    keep = np.zeros(len(phase), bool)
    keep[run] = True
    ends = _stage_ends(stage, keep)
    if with_start and run[0] > 0:
        ends = np.concatenate([[run[0] - 1], ends])
    return ends


def _slope(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(set(x.round(12))) < 2:
        return math.nan
    return float(np.polyfit(x, y, 1)[0])


def compressibility_bend(x, y):
    """(yield stress, bend ratio) of a loading branch (x = log10 sigma, y = eps_v): the local
    slopes between readings, k_i at the midpoints; the bend ratio is max k / first k; the yield
    stress is where k first reaches half-way from the first k to the largest, interpolated in
    log10 sigma (continuous in the readings, unlike the breakpoint of a two-segment fit)."""
    k = np.diff(y) / np.diff(x)
    mid = 0.5 * (x[1:] + x[:-1])
    if k[0] <= 0:
        return math.nan, math.nan
    half = 0.5 * (k[0] + k.max())
    i = int(np.argmax(k >= half))
    if i == 0:
        return float(10 ** mid[0]), float(k.max() / k[0])
    f = (half - k[i - 1]) / (k[i] - k[i - 1])
    return float(10 ** (mid[i - 1] + f * (mid[i] - mid[i - 1]))), float(k.max() / k[0])


def curve_features(stage, phase, sigma_kPa, time_h, eps):
    stage, sigma, time_h, eps = (np.asarray(a) for a in (stage, sigma_kPa, time_h, eps))
    out = {}
    load = _first_branch(phase, stage, "loading")
    load = load[sigma[load] > 0]
    if len(load) >= 2:
        out["Cc_eps"] = _slope(np.log10(sigma[load]), eps[load])
    if len(load) >= 4:
        out["yield_stress_kPa"], out["bend_ratio"] = compressibility_bend(np.log10(sigma[load]), eps[load].astype(float))
    unload = _first_branch(phase, stage, "unloading", with_start=True)
    unload = unload[sigma[unload] > 0]
    if len(unload) >= 2:
        out["Cs_eps"] = _slope(np.log10(sigma[unload]), eps[unload])
    out.update(_collapse(stage, phase, eps))
    out.update(_creep(stage, time_h, eps))
    return {k: v for k, v in out.items() if math.isfinite(v)}


def _collapse(stage, phase, eps):
    out = {}
    for i, p in enumerate(phase):
        if p != "wetting" or (i > 0 and phase[i - 1] == "wetting") or i == 0:
            continue
        j = i
        while j + 1 < len(phase) and phase[j + 1] in ("wetting", "hold"):
            j += 1
        out[f"collapse_stage{stage[i]}"] = float(eps[j] - eps[i - 1])
    return out


def _creep(stage, time_h, eps):
    out = {}
    for s in np.unique(stage):
        idx = np.flatnonzero((stage == s) & (time_h > 0))
        if len(np.unique(time_h[idx])) >= 2:
            out[f"creep_stage{s}"] = _slope(np.log10(time_h[idx]), eps[idx])
    return out


def features_of(test, eps=None):
    """Features of a TestData's readings (eps: another curve at the same readings)."""
    return curve_features(test.stage, test.phase, test.sigma_v_kPa, test.time_h, test.value if eps is None else eps)
