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

import numpy as np

from rockfill.common.progress import Progress
from rockfill.diagnosis.analysis.attribution import attribution, compare_candidates, held_out, testability, try_pairs
from rockfill.diagnosis.report.conclusion import conclusion
from rockfill.diagnosis.model.designs import Design, DesignSizes, fit_emulators, run_points, strain_outputs
from rockfill.diagnosis.model.emulator import EmulatorInvalid
from rockfill.diagnosis.model.runs import Evaluator, RunFailed
from rockfill.diagnosis.statistics.fitting import Likelihood, fit, state_at
from rockfill.diagnosis.analysis.localise import feature_residuals, where
from rockfill.diagnosis.statistics.noise import MIN_REPLICATES, noise_model
from rockfill.diagnosis.analysis.gap_shrinkage import shrinkage
from rockfill.diagnosis.statistics.hypothesis_tests import sum_of_squares_sf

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
    sl = dataset.slices()
    noise = noise_model({t: Y[ok][:, sl[t]] for t in dataset.names}, [seeds[i] for i in ok], likelihood)
    return noise, Y[ok]


def gap_test(state: State, dataset: Dataset, n_parameters: int, dof: float | None = None) -> dict:
    """chi2 = sum of squared innovations against its distribution under the noise model with
    n - (fitted parameters) terms: chi2 with that d.o.f., or that many squared unit-variance t
    (dof; stats.sum_of_squares_sf)."""
    chi2 = state.chi2(dataset.names)
    df = max(dataset.n - n_parameters, 1)
    p = sum_of_squares_sf(chi2, df, dof)
    return {"chi2": chi2, "n": dataset.n, "df": df, "chi2_per_n": chi2 / dataset.n, "p": p}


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
        gain = (f"; its fit gain is significant (Lambda {row['Lambda']:.2f}, Holm-adjusted p {row['p_holm']:.3g}) but "
                "is not attributed to it: with no reliably detectable strength it comes from the emulator or from "
                "a packing outside the noise model") if row["lrt_significant"] else ""
        why = (f"; its emulator interpolates in the strength at {test['interpolated_in_strength']} (its length "
               "scale there is under half the gap between neighbouring runs: the runs do not change smoothly with "
               "the strength, e.g. a collapse that a packing has or has not, so the emulated mean is flat between "
               "them; more runs or a larger specimen may help)") if test.get("interpolated_in_strength") else ""
        return ("not testable with these data: no strength in the range moves the readings by the detection "
                "threshold beyond what the calibration absorbs (this is not evidence of absence)" + why + gain)
    return (f"not detected; testable: an effect of {candidate.describe_strength(test['mde'])} (strength "
            f"{test['mde']:.3g}) or stronger would be found with the stated power (Lambda {row['Lambda']:.2f}, "
            f"Holm-adjusted p {row['p_holm']:.3g})")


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
    return {"tests": [{"test": t.test, "path": t.path, "readings": t.n} for t in dataset.tests],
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
        em = fit_emulators(evaluator, space, dataset, design, noise.seeds, rep_Y, log=log, restarts=options.gp_restarts)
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
    doc["noise"] = dict(prepared.noise.summary(dataset), seeds=prepared.noise.seeds,
                        likelihood=prepared.noise.describe_likelihood(), dof=prepared.noise.dof)
    bar.update(2, "noise model, emulators")
    if prepared.error is not None:
        bar.close()
        return _refused(doc, prepared.error, prepared.emulators)
    em = prepared.emulators
    doc["emulators"], doc["failed_runs"] = em.validation, em.failed_runs
    result = _analyse(dataset, space, em, prepared.noise, options, doc, bar)
    bar.close()
    result.figures["emulators"] = em
    return result


def _analyse(dataset, space, em, noise, options, doc, bar):
    rng = np.random.default_rng(options.seed)
    lik = Likelihood(dataset, noise)
    base_fit = fit(em.predictor(), lik)
    base = state_at(em.predictor().predict, base_fit.u, lik)
    doc["base"] = dict(fitted(space, base_fit.u), loglik=base_fit.loglik, gap=gap_test(base, dataset, space.p, noise.dof))
    doc["base"]["gap"]["remains"] = doc["base"]["gap"]["p"] < options.alpha
    bar.update(3, "base calibration")
    cells_before = where(dataset, base, options.alpha, noise.dof)
    doc["where"] = {"cells": cells_before,
                    "features": feature_residuals(dataset, noise, base, options.feature_draws, options.seed)}
    bar.update(4, "where")
    tests = {c.name: dict(testability(em.predictor(c.name), c, lik, base_fit.u, cells_before, options, rng),
                          interpolated_in_strength=describe_readings(dataset,
                                                                     em.validation[c.name]["interpolating"][space.p]))
             for c in space.candidates}
    doc["testability"] = tests
    bar.update(5, "testability")
    ranked, ranking_by, _ = compare_candidates(em, lik, noise, options, {k: v["testable"] for k, v in tests.items()})
    best = next((r for r in ranked if r["flagged"]), None)
    doc["which"] = {"ranking_by": ranking_by, "candidates": [_strip(r) for r in ranked],
                    "best": best["candidate"] if best else None,
                    "verdicts": {r["candidate"]: verdict(r, tests[r["candidate"]], space.candidate(r["candidate"]))
                                 for r in ranked},
                    "pairs": try_pairs(em, lik, ranked, options) if len(ranked) >= 2 else []}
    bar.update(6, "which")
    figures = {"base": base, "cells_before": cells_before, "noise": noise}
    if best is not None:
        after = state_at(em.predictor(best["candidate"]).predict, np.array(best["u"]), lik)
        doc["which"]["best_fit"] = dict(fitted(space, after.u, best["candidate"]),
                                        gap=gap_test(after, dataset, space.p + 1, noise.dof))
        doc["which"]["best_fit"]["gap"]["remains"] = doc["which"]["best_fit"]["gap"]["p"] < options.alpha
        doc["where_after"] = {"cells": where(dataset, after, options.alpha, noise.dof),
                              "features": feature_residuals(dataset, noise, after, options.feature_draws, options.seed)}
        figures.update(best=after, cells_after=doc["where_after"]["cells"])
    doc["which"]["attribution"] = attribution(ranked, doc["which"]["pairs"],
                                              best is not None and doc["which"]["best_fit"]["gap"]["remains"],
                                              {k: v["testable"] for k, v in tests.items()})
    doc["how_far"] = _how_far(dataset, em, noise, base, best, figures)
    doc["conclusion"] = conclusion(doc)
    bar.update(7, "how far")
    doc["status"] = "done"
    return Result(doc, figures)


def _how_far(dataset, em, noise, base, best, figures):
    """Before/after on held-out tests (two or more tests), else in-sample."""
    if len(dataset.names) >= 2:
        before = held_out(em.predictor(), dataset, noise)[1]
        after = held_out(em.predictor(best["candidate"]), dataset, noise)[1] if best else None
        figures.update(heldout_before=before, heldout_after=after)
        return {"held_out": True, "by_phase": shrinkage(dataset, before, after, dof=noise.dof)}
    after = {t: figures["best"] for t in dataset.names} if best else None
    return {"held_out": False, "by_phase": shrinkage(dataset, {t: base for t in dataset.names}, after, dof=noise.dof)}


def nominal_from(space: Space, values: Mapping[str, float]) -> np.ndarray:
    """Unit nominal calibration from {name: value} (default: the centre of the box)."""
    u = np.full(space.p, 0.5)
    for i, c in enumerate(space.calibration):
        if c.name in values:
            u[i] = c.to_unit(values[c.name])
    if np.any((u < 0) | (u > 1)):
        raise ValueError("the nominal calibration lies outside the calibration ranges")
    return u
