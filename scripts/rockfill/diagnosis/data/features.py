"""Features of an oedometer curve (docs/diagnosis.md), from readings (stage, phase, sigma_v,
time in stage, eps_v), the same function for lab tables and model curves:

- yield_stress_kPa, bend_ratio: over the first loading branch, the local compliance
  d eps / d sigma between readings; the bend ratio is its largest rise, the largest ratio of a
  compliance to the least one before it (a clastic yield is a loss of stiffness: ratio well
  above 1; a linear or a stiffening curve has 1), and the yield stress is where the compliance
  first climbs half-way from that least value to that largest, or the branch's largest stress
  where it never rises (not reached within it; in d eps / d log10 sigma, which
  is sigma ln 10 times the compliance, a linear elastic curve already rises tenfold from 100 kPa
  to 1 MPa and would show a "yield" at about 550 kPa with nothing yielding);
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


def compliance_bend(sigma, eps):
    """(yield stress, bend ratio) of a loading branch (stress, strain at its readings): the
    compliances c_i = d eps / d sigma between readings, at the midpoints; the bend is the largest
    rise c_j / min(c_0..c_j) (1 for a curve whose stiffness never falls: no yield), and the yield
    stress is where c first reaches half-way from that minimum to c_j, interpolated linearly in
    sigma. Without a rise the yield stress is the branch's largest stress: not reached within it
    (a censored value rather than none, so that a model run keeps its features and a curve that
    never yields reads as a high yield, not as an early one)."""
    c = np.diff(eps) / np.diff(sigma)
    mid = 0.5 * (sigma[1:] + sigma[:-1])
    if c[0] <= 0:
        return math.nan, math.nan
    # a step that swells under a load increase (noise in a lab table) is neither a least nor a rise
    least = np.minimum.accumulate(np.where(c > 0, c, np.inf))
    rise = np.where(c > 0, c / least, 0.0)
    j = int(np.argmax(rise))
    if rise[j] <= 1.0 + 1e-9:  # rounding of a straight line's equal compliances
        return float(sigma[-1]), 1.0
    i = int(np.flatnonzero(c[:j + 1] == least[j])[-1])  # the least compliance before the rise
    half = 0.5 * (c[i] + c[j])
    k = i + 1 + int(np.argmax(c[i + 1:j + 1] >= half))
    f = (half - c[k - 1]) / (c[k] - c[k - 1])
    return float(mid[k - 1] + f * (mid[k] - mid[k - 1])), float(rise[j])


def curve_features(stage, phase, sigma_kPa, time_h, eps):
    stage, sigma, time_h, eps = (np.asarray(a) for a in (stage, sigma_kPa, time_h, eps))
    out = {}
    load = _first_branch(phase, stage, "loading")
    load = load[sigma[load] > 0]
    if len(load) >= 2:
        out["Cc_eps"] = _slope(np.log10(sigma[load]), eps[load])
    if len(load) >= 4:
        out["yield_stress_kPa"], out["bend_ratio"] = compliance_bend(sigma[load].astype(float), eps[load].astype(float))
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
