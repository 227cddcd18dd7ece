"""TESTABILITY and WHICH (docs/diagnosis.md).

Testability of candidate X at the base fit theta0: the shift of every reading by strength s,
in standard errors of the full residual covariance, after a refit of the calibration has taken
away what it can (delta(s) = m_X(theta0, s) - m_X(theta*, 0), theta* the calibration closest to
it: a nonlinear form of sensitivity.minimum_detectable_effect's nuisance projection). The
minimum detectable strength is the smallest s from which on every strength up to the top of the
range shifts the readings by z_(1-alpha) + z_power standard errors of the LRT (the square root of
the expected Lambda under the likelihood's density of the innovations, never more than the
normal's: sensitivity.shift_in_standard_errors; the closest calibration is the one with the least
of it too). An emulated shift need not
grow with s: a strength that is seen only in a bump of the emulator is not "detectable or
stronger"). None: "not testable with these data" (never "absent"). Also per heat-map cell
(the whitened shift at the top of the range) and, as a global measure, the Sobol total index of
the strength on the misfit of the flagged cells.

Which: each candidate refitted with the base (theta, s), against its own strength-0 slice: the
boundary LRT p = 0.5 P(chi2_1 > Lambda), Holm over the candidates, flagged only if testable too;
ranked by held-out skill
(leave one test out; with one test, by Lambda), the flagged ones first; pairs of the best with the
other flagged and top candidates, additively; the attribution: the best and what a flagged pair
adds to it."""
import functools
import itertools
import math

import numpy as np
from scipy import linalg

from rockfill.diagnosis.statistics.fitting import Likelihood, additive_pair, fit, maximise, state_at
from rockfill.diagnosis.statistics.sensitivity import detection_threshold, separation2, separation_norm, shift_in_standard_errors, sobol_indices
from rockfill.diagnosis.statistics.hypothesis_tests import boundary_lrt, boundary_lrt_pvalue, holm


def _full_covariance(likelihood, state):
    sd_em = state.concat("sd_em", likelihood.dataset.names)
    blocks = [likelihood.covariance(sd_em, t) for t in likelihood.dataset.names]
    return linalg.block_diag(*blocks)


def _mean(model, U):
    return model.predict(np.atleast_2d(U))[0]


def _cell_masks(dataset, cell_rows):
    masks, offset = [], dataset.slices()
    for c in cell_rows:
        m = np.zeros(dataset.n, bool)
        m[offset[c["test"]].start + np.array(c["readings"]) - 1] = True
        masks.append(m)
    return masks


def absorbed(model, cov_chol, theta0, p, dof=None):
    """shift(s): the readings' shift by strength s at theta0 that no refit of the calibration (at
    strength 0) can take away: m(theta0, s) - m(theta*, 0), theta* the closest in the LRT's
    s.e. (the least sum of separation2 of the whitened difference)."""
    fixed = {p: 0.0}

    def shift(s):
        target = _mean(model, np.append(theta0, s))[0]

        def closeness(U):
            r = model.predict(U)[0] - target[None]
            return -np.sum(separation2(linalg.solve_triangular(cov_chol, r.T, lower=True), dof), axis=0)
        best = maximise(closeness, p + 1, fixed)
        return target - _mean(model, best.u)[0]
    return shift


def detectable_from(shift, cov, upper, options, dof=None, level=None):
    """The smallest strength in (0, upper] from which on the shift(strength) of the readings stays
    at or above the detection threshold of a level-`level` test (default options.alpha; grid, then
    bisection to mde_tol * upper); inf if the top of the range is not seen."""
    target = detection_threshold(options.alpha if level is None else level, options.power)

    def seen(s):
        return shift_in_standard_errors(shift(s), cov, dof=dof) >= target
    grid = np.linspace(upper / options.mde_grid, upper, options.mde_grid)
    flags = np.array([seen(s) for s in grid])
    if not flags[-1]:
        return math.inf
    first = len(flags) - int(np.argmin(flags[::-1])) if not flags.all() else 0
    lo, hi = (grid[first - 1] if first else 0.0), grid[first]
    while hi - lo > options.mde_tol * upper:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if seen(mid) else (mid, hi)
    return float(hi)


def family_levels(n_candidates, n_family, alpha):
    """(screening level, tested level): a candidate enters the Holm family when it is testable at
    alpha / n_candidates (decided before any candidate is fitted to the data); a member is then
    tested at least at alpha / n_family, Holm's first step with n_family candidates, the level a
    lone true effect among them must pass, so its MDE and power are stated there."""
    return alpha / max(n_candidates, 1), alpha / max(n_family, 1)


def why_not_testable(test, threshold, interpolating=""):
    """{"kind", "text"}: why no strength is reliably detectable (an emulator that failed its check
    is "emulator-limited": pipeline). Confounded with the calibration: the effect moves the
    readings by the threshold or more, but a refit of the calibration takes it away; below the
    packing noise: even without a refit no strength moves them by the threshold. interpolating:
    readings where the emulator interpolates its runs in the strength, named as a caveat."""
    caveat = (f"; its emulator interpolates in the strength at {interpolating} (length scale under half the gap "
              "between neighbouring runs: the runs do not change smoothly with the strength, e.g. a collapse that "
              "a packing has or has not), so more runs or a larger specimen may change this") if interpolating else ""
    if test["shift_se_at_max_no_refit"] >= threshold:
        return {"kind": "confounded with the calibration",
                "text": f"at the top of its range it shifts the readings by {test['shift_se_at_max_no_refit']:.1f} "
                        f"standard errors, but a refit of the calibration leaves {test['shift_se_at_max']:.1f}, under "
                        f"the {threshold:.2f} needed" + caveat}
    return {"kind": "below the packing noise",
            "text": f"at the top of its range it shifts the readings by {test['shift_se_at_max_no_refit']:.1f} "
                    f"standard errors before any refit, under the {threshold:.2f} needed: the packing-to-packing "
                    "and lab spread hide it at this size" + caveat}


def testability(model, candidate, likelihood, theta0, cell_rows, options, rng, levels=None):
    """MDE at each level of `levels` (default [options.alpha]; "mde_at" maps each to it, "mde" is
    at the first), largest shift and per-cell sensitivity of one candidate at the base fit. The
    shift after a refit is computed once per strength whatever the number of levels."""
    p = len(theta0)
    u0 = np.append(theta0, 0.0)
    state0 = state_at(model.predict, u0, likelihood)
    cov = _full_covariance(likelihood, state0)
    L = linalg.cholesky(cov, lower=True)
    base = _mean(model, u0)[0]
    dof = likelihood.dof
    after_refit = functools.lru_cache(maxsize=None)(absorbed(model, L, theta0, p, dof))
    levels = list(levels or [options.alpha])
    mde_at = {lv: detectable_from(lambda s: after_refit(s / candidate.hi), cov, candidate.hi, options, dof, lv)
              for lv in levels}
    mde = mde_at[levels[0]]
    top = _mean(model, np.append(theta0, 1.0))[0] - base
    white = linalg.solve_triangular(L, top, lower=True)
    per_cell = [separation_norm(white[m], dof) for m in _cell_masks(likelihood.dataset, cell_rows)]
    return {"mde": mde, "testable": bool(math.isfinite(mde)), "level": levels[0], "mde_at": mde_at,
            "threshold_se": detection_threshold(levels[0], options.power),
            "mde_described": candidate.describe_strength(mde) if math.isfinite(mde) else None,
            "shift_se_at_max": shift_in_standard_errors(after_refit(1.0), cov, dof=dof),
            "shift_se_at_max_no_refit": shift_in_standard_errors(top, cov, dof=dof),
            "cell_shift_se": per_cell,
            "sobol_total": _sobol_total(model, likelihood, cell_rows, options, rng)}


def _sobol_total(model, likelihood, cell_rows, options, rng):
    """Total Sobol index (and s.e.) of the strength on the misfit of the flagged cells (all
    readings when none is flagged), over the calibration box and the strength range."""
    flagged = [c for c in cell_rows if c.get("flagged")]
    masks = _cell_masks(likelihood.dataset, flagged) if flagged else [np.ones(likelihood.dataset.n, bool)]
    mask = np.any(masks, axis=0)

    def misfit(U):
        m, s = model.predict(U)
        w = np.concatenate([likelihood.terms(m, s, t)[0] for t in likelihood.dataset.names], axis=1)
        return np.sum(w[:, mask] ** 2, axis=1)
    try:
        r = sobol_indices(misfit, [(0.0, 1.0)] * model.d, options.n_sobol, rng, n_bootstrap=100)
    except ValueError:
        return {"index": math.nan, "se": math.nan, "cells": "flagged" if flagged else "all"}
    return {"index": float(r.total[-1]), "se": float(r.total_se[-1]), "cells": "flagged" if flagged else "all"}


# ---------------------------------------------------------------- which
def lrt(model, likelihood, p):
    """(full fit, null fit, Lambda, p) of a candidate's strength (input p) against 0."""
    full = fit(model, likelihood)
    null = fit(model, likelihood, fixed={p: 0.0})
    lam, pval = boundary_lrt(null.loglik, max(full.loglik, null.loglik))
    return full, null, lam, pval


def held_out(model, dataset, noise, fixed=None):
    """Leave one test out: {test: pointwise log-likelihood of that test at the fit on the others}."""
    out, states = {}, {}
    for t in dataset.names:
        others = [n for n in dataset.names if n != t]
        f = fit(model, Likelihood(dataset, noise, others), fixed)
        st = state_at(model.predict, f.u, Likelihood(dataset, noise))
        out[t], states[t] = st.pointwise[t], st
    return out, states


def skill_difference(pointwise_x, pointwise_base):
    """(sum of held-out log-likelihood differences, its s.e. sqrt(n) sd of the pointwise ones)."""
    d = np.concatenate([pointwise_x[t] - pointwise_base[t] for t in pointwise_base])
    return float(d.sum()), float(math.sqrt(len(d)) * d.std(ddof=1)) if len(d) > 1 else math.nan


def compare_candidates(emulators, likelihood, noise, options, testable=None, lambda_scale=None):
    """Fit base + each candidate; LRT, Holm, held-out skill; the ranked rows. Holm runs over the
    testable candidates only (testable: {name: bool}, default all): an untestable candidate's
    p-value does not take a Holm step, and its row has p_holm None and lrt_significant at the
    unadjusted level (a gain reported, never a flag). lambda_scale: {name: c >= 1}, the factor by
    which simulation at the fitted calibration found Lambda inflated under the null
    (analysis.simulation); p is then that of Lambda / c (p_nominal keeps the uncalibrated one).
    A candidate is flagged when Holm rejects it. Ranked by held-out skill (by Lambda with one
    test), the flagged candidates first: the gate decides which candidates compete at all."""
    dataset, p = likelihood.dataset, emulators.space.p
    testable = testable or {}
    lambda_scale = lambda_scale or {}
    loto = len(dataset.names) >= 2
    base_ho = held_out(emulators.predictor(), dataset, noise)[0] if loto else None
    rows = []
    for c in emulators.space.candidates:
        model = emulators.predictor(c.name)
        full, null, lam, pval = lrt(model, likelihood, p)
        scale = float(lambda_scale.get(c.name, 1.0))
        row = {"candidate": c.name, "effect": c.effect, "u": full.u.tolist(), "strength": float(full.u[p] * c.hi),
               "loglik": full.loglik, "loglik_null": null.loglik, "Lambda": lam, "p_nominal": pval,
               "lambda_scale": scale, "p": boundary_lrt_pvalue(lam / scale),
               "strength_ci95": profile_interval(model, likelihood, full, p, c.hi)}
        if row["strength_ci95"][2] is not None:  # the profile found a better fit than the grid's
            row["u"][p] = row["strength_ci95"][2] / c.hi
            row["strength"], row["loglik"] = row["strength_ci95"][2], row["strength_ci95"][3]
        row["strength_ci95"] = row["strength_ci95"][:2]
        row["described"] = c.describe_strength(row["strength"])
        row["ci95_described"] = c.describe_interval(*row["strength_ci95"])
        if loto:
            row["heldout_pointwise"] = held_out(model, dataset, noise)[0]
            row["skill"], row["skill_se"] = skill_difference(row["heldout_pointwise"], base_ho)
        rows.append(row)
    family = [r for r in rows if testable.get(r["candidate"], True)]
    adjusted, reject = holm([r["p"] for r in family], options.alpha) if family else ([], [])
    for r in rows:
        r["in_family"], r["p_holm"], r["lrt_significant"], r["flagged"] = False, None, bool(r["p"] < options.alpha), False
    for r, a, f in zip(family, adjusted, reject):
        r["in_family"], r["p_holm"], r["lrt_significant"], r["flagged"] = True, float(a), bool(f), bool(f)
    score = (lambda r: r["skill"]) if loto else (lambda r: r["Lambda"])
    rows.sort(key=lambda r: (r["flagged"], score(r)), reverse=True)  # the gate first, then skill
    for i, r in enumerate(rows, start=1):
        r["rank"] = i
    return rows, ("held-out skill (leave one test out)" if loto else "Lambda (one test: no held-out test)"), base_ho


def choose_on(emulators, likelihood, family, lambda_scale, options):
    """The candidate a diagnosis on `likelihood`'s tests alone would choose: Holm over the family
    (family: {name: bool}) of the calibrated boundary LRTs, the flagged one with the largest
    Lambda; None when none is flagged. What the held-out prediction of a test uses: the test
    plays no part in the choice."""
    p = emulators.space.p
    rows = []
    for name in [n for n, member in family.items() if member]:
        lam = lrt(emulators.predictor(name), likelihood, p)[2]
        rows.append((name, lam, boundary_lrt_pvalue(lam / float(lambda_scale.get(name, 1.0)))))
    if not rows:
        return None
    reject = holm([r[2] for r in rows], options.alpha)[1]
    flagged = [r for r, f in zip(rows, reject) if f]
    return max(flagged, key=lambda r: r[1])[0] if flagged else None


def profile_interval(model, likelihood, full, p, hi, level_drop=1.92, n=21):
    """[lo, hi, better strength or None, its loglik]: the strengths whose profile log-likelihood is
    within 1.92 of the maximum (a 95 % interval), from a profile on a grid over the range and at the
    fit's own strength, crossings interpolated linearly. Where a profile point fits better than the
    fit (the zoomed grid missed it), the maximum moves there and is returned, so that the estimate
    always lies inside its interval."""
    s = np.union1d(np.linspace(0, 1, n), [float(full.u[p])])
    ll = np.array([fit(model, likelihood, fixed={p: float(x)}).loglik for x in s])
    k = int(np.argmax(ll))
    better = (float(s[k] * hi), float(ll[k])) if ll[k] > full.loglik + 1e-9 else (None, None)
    prof = ll - (max(full.loglik, ll[k]) - level_drop)
    inside = np.flatnonzero(prof >= 0)
    if len(inside) == 0:
        return [math.nan, math.nan, None, None]
    i, j = inside[0], inside[-1]
    lo = s[i] if i == 0 else s[i - 1] + (s[i] - s[i - 1]) * (-prof[i - 1]) / (prof[i] - prof[i - 1])
    up = s[j] if j == len(s) - 1 else s[j] + (s[j + 1] - s[j]) * prof[j] / (prof[j] - prof[j + 1])
    return [float(lo * hi), float(up * hi), *better]


def try_pairs(emulators, likelihood, ranked, options):
    """Is a second effect needed? The best flagged candidate with each other flagged or top-ranked
    one (or, when none is flagged alone, pairs of the top-ranked ones), additively (no
    interaction), each tested against the better of its two singles with the boundary LRT; Holm
    over the pairs."""
    best = next((r for r in ranked if r["flagged"]), None)
    top = [r for i, r in enumerate(ranked) if i < options.pair_pool or r["flagged"]]  # every flagged one is asked
    pairs = [(best, r) for r in top if r is not best] if best else list(itertools.combinations(top, 2))
    rows = [_pair(emulators, likelihood, a, b) for a, b in pairs]
    if rows:
        adjusted, reject = holm([r["p"] for r in rows], options.alpha)
        for r, a, f in zip(rows, adjusted, reject):
            r["p_holm"], r["flagged"] = float(a), bool(f)
    return rows


def _pair(emulators, likelihood, a, b):
    p = emulators.space.p
    model = additive_pair(emulators.predictor(a["candidate"]), emulators.predictor(b["candidate"]), p)
    f = fit(model, likelihood)
    single = max(a["loglik"], b["loglik"])
    lam, pval = boundary_lrt(single, max(f.loglik, single))
    c_a, c_b = emulators.space.candidate(a["candidate"]), emulators.space.candidate(b["candidate"])
    return {"pair": [a["candidate"], b["candidate"]], "u": f.u.tolist(), "loglik": f.loglik,
            "strengths": [float(f.u[p] * c_a.hi), float(f.u[p + 1] * c_b.hi)],
            "Lambda_vs_best_single": lam, "p": pval}


def _pair_lrt(p):
    return f"Lambda {p['Lambda_vs_best_single']:.2f}, Holm-adjusted p {p['p_holm']:.3g}"


def attribution(ranked, pairs, gap_after_remains, testable):
    """Which effects the data attribute the gap to, from the ranked rows and the pairs: the best
    flagged candidate, and each testable one whose pair with it is flagged (needed beside it; an
    untestable partner's gain is not attributed, as for one alone). Another candidate flagged alone
    whose pair with the best is not flagged is explained by the best (its gain is one the best
    already makes), not attributed. testable: {name: bool}. Returns the names and a statement."""
    best = next((r for r in ranked if r["flagged"]), None)
    if best is None:
        joint = [p for p in pairs if p.get("flagged")]
        hint = "".join(f" The pair {' + '.join(p['pair'])} fits better than either alone ({_pair_lrt(p)}), "
                       "which is a reason to run both, not a result." for p in joint)
        return {"effects": [], "explained_by_best": [], "partial": False, "joint_pairs": [p["pair"] for p in joint],
                "statement": "No candidate is attributed: none is flagged." + hint}
    name = best["candidate"]
    with_best = {p["pair"][1]: p for p in pairs if p["pair"][0] == name}
    others = [r["candidate"] for r in ranked if r["flagged"] and r is not best]
    needed = [n for n, p in with_best.items() if p.get("flagged") and testable.get(n, True)]
    untestable = [n for n, p in with_best.items() if p.get("flagged") and not testable.get(n, True)]
    explained = [n for n in others if n in with_best and not with_best[n].get("flagged")]  # try_pairs asks each

    def gain(n):
        return f"{name} + {n} fits better than {name} alone ({_pair_lrt(with_best[n])}"

    text = [f"Attributed to {name}" + (" together with " + ", ".join(needed) if needed else "") + "."]
    text += [gain(n) + "; additive, no DEM run with both: run both to confirm)." for n in needed]
    text += [gain(n) + f"), but {n} is not testable with these data, so the gain is not attributed to it."
             for n in untestable]
    text += [f"{n} is flagged on its own but adds nothing significant once {name} is in (pair "
             f"{_pair_lrt(with_best[n])}): the gain it makes is one {name} makes too, so it is not attributed."
             for n in explained]
    if gap_after_remains:
        text[0] = text[0][:-1] + ", partially: a gap remains after it" + ("" if needed else ", which no pair explains") + "."
    return {"effects": [name] + needed, "explained_by_best": explained, "partial": bool(gap_after_remains),
            "joint_pairs": [[name, n] for n in needed], "statement": " ".join(text)}
