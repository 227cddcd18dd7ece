"""The sim-to-real gap diagnosis (docs/diagnosis.md), on lab tables:

1. noise: replicate runs (several specimen seeds) at the nominal calibration, and the lab's s.d.;
2. emulators of the model over the calibration and each candidate's strength, checked on
   held-out runs (EmulatorInvalid stops the diagnosis: the report says why);
3. base calibration and a chi2 test of whether a gap remains;
4. WHERE: heat-map cells (BH) and feature residuals;
5. TESTABILITY per candidate;
6. WHICH: refit with each candidate, boundary LRT + Holm, ranking by held-out skill, pairs, and
   the attribution (the best, and what a flagged pair adds to it);
7. HOW FAR: RMSE ratio, chi2/n and coverage per phase, on held-out tests.

The model is an injectable evaluator (diagnosis.runs): the DEM in scripts, a stand-in in tests."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable, Iterable, Mapping, Sequence

import math

import numpy as np

from rockfill.common.progress import Progress
from rockfill.diagnosis.analysis import simulation
from rockfill.diagnosis.analysis.attribution import (attribution, choose_on, compare_candidates, family_levels, testability,
                                                     try_pairs, why_not_testable)
from rockfill.diagnosis.report.conclusion import conclusion
from rockfill.diagnosis.model.designs import Design, DesignSizes, deciding_outputs, fit_emulators, run_points, strain_outputs
from rockfill.diagnosis.model.emulator import EmulatorInvalid
from rockfill.diagnosis.model.runs import Evaluator, RunFailed
from rockfill.diagnosis.statistics.fitting import Likelihood, fit, state_at
from rockfill.diagnosis.analysis.localise import feature_residuals, where
from rockfill.diagnosis.statistics.noise import MIN_REPLICATES, noise_model_of_runs, with_user_terms
from rockfill.diagnosis.analysis.gap_shrinkage import shrinkage
from rockfill.diagnosis.statistics.hypothesis_tests import sum_of_squares_sf
from rockfill.diagnosis.statistics.sensitivity import detection_threshold

if TYPE_CHECKING:
    from rockfill.diagnosis.data.observations import Dataset
    from rockfill.diagnosis.model.candidates import Candidate
    from rockfill.diagnosis.model.designs import Space
    from rockfill.diagnosis.statistics.fitting import State
    from rockfill.diagnosis.statistics.noise import NoiseModel

FORMAT = "rockfill-diagnosis/1"


@dataclass
class Options:
    alpha: float = 0.05
    power: float = 0.8
    likelihood: str = "student"   # of the innovations (noise.LIKELIHOODS)
    sizes: DesignSizes = field(default_factory=DesignSizes)
    n_sobol: int = 128
    mde_grid: int = 24
    mde_tol: float = 0.01
    pair_pool: int = 3
    gp_restarts: int = 1
    feature_draws: int = 200
    seed: int = 0
    null_runs: int = 12          # fresh packings at the fitted calibration (analysis.simulation; 0: none)
    power_runs: int = 5          # fresh packings per tested candidate at its MDE
    discrepancy_cv: float = 0.0  # model discrepancy, relative to each increment (noise.with_user_terms)
    discrepancy_floor: float = 0.0   # ... and its floor, strain units

    def summary(self) -> dict:
        d = dict(self.__dict__)
        d["sizes"] = dict(self.sizes.__dict__)
        return d


@dataclass
class Result:
    doc: dict                                   # report.json
    figures: dict = field(default_factory=dict)  # arrays for the figures (not in the JSON)


# ---------------------------------------------------------------- steps
def replicate_noise(evaluator: Evaluator, space: Space, dataset: Dataset, sizes: DesignSizes,
                    log: Callable[[str], object] = print, likelihood: str = "student") -> tuple[NoiseModel, np.ndarray]:
    """Replicate runs at the nominal calibration, specimen seeds 1..R; a seed whose run fails is
    dropped. Returns (NoiseModel, the replicates' readings)."""
    seeds = list(range(1, sizes.replicates + 1))
    Y = run_points(evaluator, space, dataset, [(space.nominal, {}, s) for s in seeds], strain_outputs)
    ok = [i for i in range(len(seeds)) if not np.isnan(Y[i]).any()]
    if len(ok) < MIN_REPLICATES:
        failed = list(getattr(evaluator, "failures", {}).values())
        more = f" (and {len(failed) - 1} more failed runs)" if len(failed) > 1 else ""
        raise RunFailed(f"replicate runs: only {len(ok)} of seeds {seeds} ran: the noise model needs {MIN_REPLICATES}"
                        + (f"; {failed[0]}{more}" if failed else ""))
    if len(ok) < len(seeds):
        log(f"diagnosis: replicate seeds {[seeds[i] for i in range(len(seeds)) if i not in ok]} failed and are dropped")
    noise = noise_model_of_runs(dataset, Y[ok], [seeds[i] for i in ok], likelihood)
    return noise, Y[ok]


def gap_test(state: State, dataset: Dataset, n_parameters: int, dof: float | None = None, scale: float = 1.0) -> dict:
    """chi2 = sum of squared innovations against its distribution under the noise model with
    n - (fitted parameters) terms: chi2 with that d.o.f., or that many squared unit-variance t
    (dof; stats.sum_of_squares_sf), of chi2 / scale (scale: the null's inflation found by
    simulation at the fitted calibration; p_nominal: without it)."""
    chi2 = state.chi2(dataset.names)
    df = max(dataset.n - n_parameters, 1)
    return {"chi2": chi2, "n": dataset.n, "df": df, "chi2_per_n": chi2 / dataset.n, "scale": scale,
            "p": sum_of_squares_sf(chi2 / scale, df, dof), "p_nominal": sum_of_squares_sf(chi2, df, dof)}


def fitted(space: Space, u: Sequence[float], candidate: str | None = None) -> dict:
    out = {"u": [float(x) for x in u], "calibration": space.calibration_values(u[:space.p])}
    if candidate is not None:
        c = space.candidate(candidate)
        out["strength"] = float(u[space.p] * c.hi)
        out["effect_value"] = c.engine_value(out["strength"])
    return out


def verdict(row: Mapping, test: Mapping, candidate: Candidate) -> str:
    if row["flagged"]:
        return (f"detected: rank {row['rank']}, {candidate.describe_strength(row['strength'])}, Lambda "
                f"{row['Lambda']:.2f}, Holm-adjusted p {row['p_holm']:.3g}")
    if not test["testable"]:
        gain = (f"; its fit gain is significant at the unadjusted level (Lambda {row['Lambda']:.2f}, p {row['p']:.3g}) "
                "but is not attributed to it: with no reliably detectable strength it comes from the emulator or from "
                "a packing outside the noise model") if row["lrt_significant"] else ""
        return (f"not testable with these data ({test['why_not']['kind']}): {test['why_not']['text']} (this is not "
                "evidence of absence)" + gain)
    power = test.get("simulated_power")
    sim = (f"; simulated power there {power['flagged']}/{power['runs']} packings" if power and power["runs"] else "")
    return (f"not detected; testable: an effect of {candidate.describe_strength(test['mde'])} (strength "
            f"{test['mde']:.3g}) or stronger would be found with power {test['power']:.0%} at the level it is tested "
            f"({test['level']:.3g}){sim} (Lambda {row['Lambda']:.2f}, Holm-adjusted p {row['p_holm']:.3g})")


def describe_readings(dataset: Dataset, outputs: Iterable[int]) -> str:
    """'DU50.2 readings 20 (wetting), 21 (hold)' for output indices (all tests concatenated); '' for none."""
    parts = []
    for name, sl in dataset.slices().items():
        t = dataset.by_name(name)
        mine = [k - sl.start + 1 for k in outputs if sl.start <= k < sl.stop]
        if mine:
            parts.append(f"{name} readings " + ", ".join(f"{r} ({t.phase[r - 1]})" for r in mine))
    return "; ".join(parts)


def _strip(row):
    return {k: v for k, v in row.items() if k != "heldout_pointwise"}


def _inputs(dataset, space, options):
    return {"tests": [{"test": t.test, "path": t.path, "readings": t.n,
                       "height_mm": (t.meta.get("specimen") or {}).get("height_mm")} for t in dataset.tests],
            "calibration": [c.describe() for c in space.calibration],
            "candidates": [{"name": c.name, "effect": c.effect, "range": c.describe_range()} for c in space.candidates],
            "nominal_calibration": space.calibration_values(space.nominal), "bands_kPa": list(dataset.bands_kPa),
            "options": options.summary()}


def _refused(doc, error, emulators):
    doc.update(status="refused", error=str(error))
    if emulators is not None:
        doc["emulators"] = emulators.validation
    return Result(doc)


# ---------------------------------------------------------------- the diagnosis
@dataclass
class Prepared:
    """The noise model and the checked emulators: what depends on the model runs only, so that
    several datasets with the same readings (twins) share them."""
    noise: object
    emulators: object = None
    error: Exception = None


def prepare(dataset: Dataset, space: Space, evaluator: Evaluator, options: Options | None = None,
            log: Callable[[str], object] = print) -> Prepared:
    """Replicate runs, design runs, emulators and their check (Prepared.error: the refusal)."""
    options = options or Options()
    noise, rep_Y = replicate_noise(evaluator, space, dataset, options.sizes, log, options.likelihood)
    design = Design.make(space, options.sizes)
    try:
        em = fit_emulators(evaluator, space, dataset, design, rep_Y, log=log, restarts=options.gp_restarts,
                           deciding=deciding_outputs(dataset), sizes=options.sizes)
    except EmulatorInvalid as e:
        log(f"diagnosis: refused: {e}")
        return Prepared(noise, getattr(e, "emulators", None), e)
    return Prepared(noise, em)


def diagnose(dataset: Dataset, space: Space, evaluator: Evaluator, options: Options | None = None,
             log: Callable[[str], object] = print, progress: bool = True, prepared: Prepared | None = None) -> Result:
    """Run the diagnosis (prepared: reuse the runs and emulators of an earlier prepare() on the
    same readings); returns a Result (doc: what report.json holds)."""
    options = options or Options()
    bar = Progress(7, "diagnosis", force=progress)
    doc = {"format": FORMAT, "inputs": _inputs(dataset, space, options)}
    prepared = prepared or prepare(dataset, space, evaluator, options, log)
    doc["noise"] = _noise_doc(prepared.noise, dataset, "replicates at the nominal calibration")
    bar.update(2, "noise model, emulators")
    if prepared.error is not None:
        bar.close()
        return _refused(doc, prepared.error, prepared.emulators)
    em = prepared.emulators
    doc["emulators"], doc["failed_runs"] = em.validation, em.failed_runs
    result = _analyse(dataset, space, em, prepared.noise, options, doc, bar, evaluator, log)
    bar.close()
    result.figures["emulators"] = em
    return result


def _noise_doc(noise, dataset, where):
    return dict(noise.summary(dataset), seeds=noise.seeds, likelihood=noise.describe_likelihood(), dof=noise.dof,
                taken=where)


def _user_terms(noise, dataset, options):
    return with_user_terms(noise, dataset, options.discrepancy_cv, options.discrepancy_floor)


def _base(em, dataset, noise, space):
    lik = Likelihood(dataset, noise)
    base_fit = fit(em.predictor(), lik)
    return lik, base_fit, state_at(em.predictor().predict, base_fit.u, lik)


def _simulate_null(evaluator, em, dataset, space, noise, u0, options, doc, log, rng):
    """Runs at the fitted calibration: the noise model there and the null's inflation factors
    (analysis.simulation); None where there is no evaluator or too few runs came back."""
    if evaluator is None or options.null_runs <= 0:
        return None
    us, Y, seeds = simulation.null_runs(evaluator, space, dataset, u0, options.null_runs)
    if not simulation.enough(seeds):
        log(f"diagnosis: only {len(seeds)} null runs at the fitted calibration ran: the noise model stays the "
            "replicates' and the p-values are not calibrated by simulation")
        return None
    def terms(n):
        return _user_terms(n, dataset, options)
    sim_noise = terms(noise_model_of_runs(dataset, Y, seeds, options.likelihood))
    chi2, lams = simulation.null_statistics(em, dataset, Y, seeds, [c.name for c in space.candidates],
                                            options.likelihood, rng, terms)
    df = max(dataset.n - space.p, 1)
    scales = {n: simulation.inflation(v, simulation.MEAN_NULL_LAMBDA) for n, v in lams.items()}
    out = {"calibration": space.calibration_values(us), "u": us.tolist(), "seeds": seeds, "chi2": chi2.tolist(),
           "gap_scale": simulation.inflation(chi2, df),  # E of df squared unit-variance terms
           "lambda": {n: v.tolist() for n, v in lams.items()}, "lambda_scale": scales}
    doc["simulation"] = out
    return sim_noise, out


def _analyse(dataset, space, em, noise, options, doc, bar, evaluator=None, log=print):
    rng = np.random.default_rng(options.seed)
    noise = _user_terms(noise, dataset, options)
    lik, base_fit, base = _base(em, dataset, noise, space)
    sim = _simulate_null(evaluator, em, dataset, space, noise, base_fit.u, options, doc, log, rng)
    if sim is not None:  # the noise model where the data are, and the fit again with it
        noise = sim[0]
        doc["noise_at_fit"] = _noise_doc(noise, dataset, "fresh packings at the fitted calibration")
        lik, base_fit, base = _base(em, dataset, noise, space)
    gap_scale = sim[1]["gap_scale"] if sim else 1.0
    lambda_scale = sim[1]["lambda_scale"] if sim else {}
    doc["base"] = dict(fitted(space, base_fit.u), loglik=base_fit.loglik,
                       gap=gap_test(base, dataset, space.p, noise.dof, gap_scale))
    doc["base"]["gap"]["remains"] = doc["base"]["gap"]["p"] < options.alpha
    doc["base"]["discrepancy"] = _discrepancy_share(em, dataset, noise, space, options, base_fit, doc["base"]["gap"])
    bar.update(3, "base calibration")
    cells_before = where(dataset, base, options.alpha, noise.dof)
    doc["where"] = {"cells": cells_before,
                    "features": feature_residuals(dataset, noise, base, options.feature_draws, options.seed)}
    bar.update(4, "where")
    tests = _testability(em, space, lik, base_fit.u, cells_before, options, rng, dataset)
    if sim is not None:
        _simulated_power(evaluator, em, dataset, space, noise, base_fit.u, tests, options, lambda_scale, rng)
    doc["testability"] = tests
    bar.update(5, "testability")
    family = {k: v["testable"] for k, v in tests.items()}
    ranked, ranking_by, _ = compare_candidates(em, lik, noise, options, family, lambda_scale)
    best = next((r for r in ranked if r["flagged"]), None)
    doc["which"] = {"ranking_by": ranking_by, "candidates": [_strip(r) for r in ranked],
                    "family": [k for k, v in family.items() if v],
                    "best": best["candidate"] if best else None,
                    "verdicts": {r["candidate"]: verdict(r, tests[r["candidate"]], space.candidate(r["candidate"]))
                                 for r in ranked},
                    "pairs": try_pairs(em, lik, ranked, options) if len(ranked) >= 2 else []}
    bar.update(6, "which")
    figures = {"base": base, "cells_before": cells_before, "noise": noise}
    if best is not None:
        after = state_at(em.predictor(best["candidate"]).predict, np.array(best["u"]), lik)
        doc["which"]["best_fit"] = dict(fitted(space, after.u, best["candidate"]),
                                        gap=gap_test(after, dataset, space.p + 1, noise.dof, gap_scale))
        doc["which"]["best_fit"]["gap"]["remains"] = doc["which"]["best_fit"]["gap"]["p"] < options.alpha
        doc["where_after"] = {"cells": where(dataset, after, options.alpha, noise.dof),
                              "features": feature_residuals(dataset, noise, after, options.feature_draws, options.seed)}
        figures.update(best=after, cells_after=doc["where_after"]["cells"])
    doc["which"]["attribution"] = attribution(ranked, doc["which"]["pairs"],
                                              best is not None and doc["which"]["best_fit"]["gap"]["remains"], family)
    doc["how_far"] = _how_far(dataset, em, noise, lik, base, best, figures, family, lambda_scale, options)
    doc["conclusion"] = conclusion(doc)
    bar.update(7, "how far")
    doc["status"] = "done"
    return Result(doc, figures)


def _testability(em, space, lik, u0, cells, options, rng, dataset):
    """Per candidate: the family is decided at alpha / (candidates named); its members' MDE and
    power are then stated at alpha / (family size), the level Holm's first step tests at
    (attribution.family_levels). A candidate whose emulator is limited is not testable."""
    n = len(space.candidates)
    screen = family_levels(n, n, options.alpha)[0]
    levels = [family_levels(n, m, options.alpha)[1] for m in range(n, 0, -1)]  # alpha/n first: the screen
    out = {}
    for c in space.candidates:
        v = em.validation[c.name]
        interp = describe_readings(dataset, (v.get("interpolating") or [[]] * (space.p + 1))[space.p])
        t = testability(em.predictor(c.name), c, lik, u0, cells, options, rng, levels=levels)
        t["interpolated_in_strength"] = interp
        if v.get("limited"):
            t["testable"], t["mde"], t["mde_described"] = False, math.inf, None
            t["why_not"] = {"kind": "emulator-limited", "text": "its emulator failed its check on the readings that "
                            "decide after the sequential design's waves: " + "; ".join(v["limited"])}
        elif not t["testable"]:
            t["why_not"] = why_not_testable(t, t["threshold_se"], interp)
        out[c.name] = t
    members = [name for name, t in out.items() if t["testable"]]
    level = family_levels(n, len(members), options.alpha)[1]
    for name in members:
        t = out[name]
        t.update(mde=t["mde_at"][level], level=level, threshold_se=detection_threshold(level, options.power),
                 screened_at=screen)
        t["mde_described"] = space.candidate(name).describe_strength(t["mde"])
    for t in out.values():
        t.pop("mde_at")
        t["power"] = options.power
    return out


def _simulated_power(evaluator, em, dataset, space, noise, u0, tests, options, scales, rng):
    for i, c in enumerate(space.candidates):
        t = tests[c.name]
        if t["testable"] and options.power_runs > 0:
            t["simulated_power"] = simulation.power_at_mde(evaluator, em, dataset, noise, u0, c, i, t["mde"],
                                                           options.power_runs, t["level"], scales.get(c.name, 1.0), rng)


def _discrepancy_share(em, dataset, noise, space, options, base_fit, gap):
    """How much of the base's gap the user's model-discrepancy term takes: chi2 at the base fit
    without it, and the share of its excess over the d.o.f. that the term removes."""
    if not (options.discrepancy_cv or options.discrepancy_floor):
        return None
    plain = with_user_terms(noise, dataset)  # the lab specimen's term only
    st = state_at(em.predictor().predict, base_fit.u, Likelihood(dataset, plain))
    chi2_without = st.chi2(dataset.names)
    excess = chi2_without - gap["df"]
    share = (chi2_without - gap["chi2"]) / excess if excess > 0 else None
    return {"cv": options.discrepancy_cv, "floor": options.discrepancy_floor, "chi2_without": chi2_without,
            "chi2_with": gap["chi2"], "share_of_gap": share}


def _how_far(dataset, em, noise, lik, base, best, figures, family, scales, options):
    """Before/after on one common covariance (analysis.gap_shrinkage): on held-out tests (two or
    more tests: each predicted from a fit to the others, its candidate chosen on the others
    alone), else in-sample."""
    if len(dataset.names) >= 2:
        before, after, chosen = {}, {}, {}
        for t in dataset.names:
            others = [n for n in dataset.names if n != t]
            lik_o = Likelihood(dataset, noise, others)
            pick = choose_on(em, lik_o, family, scales, options)
            chosen[t] = pick
            b = fit(em.predictor(), lik_o)
            before[t] = state_at(em.predictor().predict, b.u, lik)
            if pick is not None:
                a = fit(em.predictor(pick), lik_o)
                after[t] = state_at(em.predictor(pick).predict, a.u, lik)
            else:
                after[t] = before[t]
        figures.update(heldout_before=before, heldout_after=after)
        return {"held_out": True, "chosen_without": chosen, "by_phase": shrinkage(lik, before, after)}
    after = {t: figures["best"] for t in dataset.names} if best else None
    return {"held_out": False, "by_phase": shrinkage(lik, {t: base for t in dataset.names}, after)}


def nominal_from(space: Space, values: Mapping[str, float]) -> np.ndarray:
    """Unit nominal calibration from {name: value} (default: the centre of the box)."""
    u = np.full(space.p, 0.5)
    for i, c in enumerate(space.calibration):
        if c.name in values:
            u[i] = c.to_unit(values[c.name])
    if np.any((u < 0) | (u > 1)):
        raise ValueError("the nominal calibration lies outside the calibration ranges")
    return u
