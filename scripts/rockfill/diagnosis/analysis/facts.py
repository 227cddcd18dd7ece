"""Diagnosis against the study's reported facts (data/lab/study_facts.json; docs/diagnosis.md).

The facts are statements, not curves: the collapse of DU50.2 on flooding, the stress at which its
lab curve bends (clastic yield), the ordering of compressibility, a bound on broken bonds (the
study's DEM). The question is which candidate effects can reproduce them, and at which
parameter values. Each fact maps to a feature of a model run (diagnosis.features; broken bonds
from the run); the features are emulated over calibration x strength (the same designs and held
-out checks as the curve diagnosis), and on a grid over each model's inputs every fact gets a
z-score (rockfill.inputs.labdata.fact_zscore, the model's s.d. = seed spread of the feature and the
emulator's s.d.; apart, one specimen's scatter, an effect's own included). A model reproduces
the quantitative lab facts where all |z| <= Z_OK (and, for the yield stress, where the model's
curve bends at all). Then each model is run directly at its best point on packings no design run
used (confirm): how many single specimens show the facts, which an emulated mean and a normal
scatter cannot say where an effect acts in some packings and not in others."""
import math

import numpy as np

from rockfill.inputs import labdata
from rockfill.inputs.params import load_protocol
from rockfill.diagnosis.statistics import hypothesis_tests
from rockfill.diagnosis.model.candidates import INVERSE
from rockfill.diagnosis.model.designs import BASE, Design, fit_emulators, run_points
from rockfill.diagnosis.model.emulator import EmulatorInvalid
from rockfill.diagnosis.data.features import curve_features
from rockfill.diagnosis.pipeline import fitted
from rockfill.diagnosis.model.twin import carried, reading_points

Z_OK = 2.0
BEND_MIN = 1.5  # rise of the compliance (features.compliance_bend) for a curve to count as bending
GRID = {1: 101, 2: 41, 3: 17}


def _layout(test):
    """Readings of a whole protocol (stage ends, holds read over time) and their labels."""
    protocol = load_protocol(test)
    points = reading_points(protocol)
    stage = np.array([s for s, _ in points])
    phase = ["seating" if s == 0 else protocol["stages"][s - 1]["phase"] for s in stage]
    sigma = np.array([carried(protocol, s, "stress") / 1e3 for s in stage])
    return {"points": points, "stage": stage, "phase": phase, "sigma": sigma,
            "time": np.array([t for _, t in points]), "protocol": protocol}


class _Readings:
    def __init__(self, test, points):
        self.test, self._points = test, points

    def points(self):
        return self._points


class FactTests:
    """Stands in for a Dataset in the design code: the tests and their readings."""

    def __init__(self, tests):
        self.layout = {t: _layout(t) for t in tests}
        self.names = list(tests)
        self.tests = [_Readings(t, self.layout[t]["points"]) for t in tests]


def fact_features(layout, results_by_test):
    """{test.feature: value} of one run on every test (features and broken fraction at stage 10)."""
    out = {}
    for test, r in results_by_test.items():
        lay = layout[test]
        f = curve_features(lay["stage"], lay["phase"], lay["sigma"], lay["time"], np.asarray(r["eps_v"], float))
        i10 = [i for i, s in enumerate(lay["stage"]) if s == 10]
        if i10:
            f["broken_fraction_stage10"] = float(r["broken_fraction"][i10[-1]])
        ratio = f.pop("bend_ratio", math.nan)
        if ratio > 0:
            f["log_bend_ratio"] = math.log(ratio)  # smoother to emulate than the ratio
        out.update({f"{test}.{k}": v for k, v in f.items()})
    return out


class FeatureVector:
    """A fixed list of feature names: runs -> vectors (a feature a run lacks is NaN: the run is
    then dropped from the design, as a failed run)."""

    def __init__(self, layout, names=None):
        self.layout, self.names = layout, names

    def __call__(self, results_by_test):
        f = fact_features(self.layout, results_by_test)
        if self.names is None:
            self.names = sorted(f)
        return np.array([f.get(k, math.nan) for k in self.names])


# ---------------------------------------------------------------- facts -> features
def fact_targets(fact, tests):
    """The feature names a fact is compared with, or the reason it cannot be evaluated."""
    q = fact["quantity"]
    missing = [t for t in fact["tests"] if t not in tests]
    if q == "broken_bond_fraction" and len(missing) < len(fact["tests"]):
        return [f"{t}.broken_fraction_stage10" for t in fact["tests"] if t in tests], None  # any test it names
    if missing:
        return None, f"needs model runs of {', '.join(missing)} (not in --facts-tests)"
    if q == "collapse_strain":
        wet = min(fact["stages"])
        return [f"{fact['tests'][0]}.collapse_stage{wet}"], None
    if q == "clastic_yield_stress_kPa":
        return [f"{fact['tests'][0]}.yield_stress_kPa", f"{fact['tests'][0]}.log_bend_ratio"], None
    if q == "compressibility":
        return [f"{t}.Cc_eps" for t in fact["value"]], None
    if q == "swelling_strain_on_flooding":
        return None, ("the test starts flooded: the model is flooded before seating, so it has no wetting step "
                      "whose swelling could be compared")
    return None, f"quantity {q!r}: no model feature for it"


def fact_z(fact, targets, names, mean, sd):
    """z per grid point (k,) of a quantitative fact (eq/lt/gt) compared with its target features
    (the worst of them); +inf where a yield stress is asked of a curve that does not bend."""
    j = names.index
    if fact["quantity"] == "clastic_yield_stress_kPa":
        y, b = mean[:, j(f"{fact['tests'][0]}.yield_stress_kPa")], mean[:, j(f"{fact['tests'][0]}.log_bend_ratio")]
        s = sd[:, j(f"{fact['tests'][0]}.yield_stress_kPa")]
        z = np.array([labdata.fact_zscore(fact, yi, si) for yi, si in zip(y, s)])
        return np.where(b >= math.log(BEND_MIN), z, np.inf)
    cols = [j(n) for n in targets]
    zs = [np.array([labdata.fact_zscore(fact, m, s) for m, s in zip(mean[:, c], sd[:, c])]) for c in cols]
    return zs[int(np.argmax([np.max(np.abs(z)) for z in zs]))] if len(zs) > 1 else zs[0]


def order_ok(fact, names, mean):
    cols = {t: names.index(f"{t}.Cc_eps") for t in fact["value"]}
    return np.array([labdata.order_holds(fact, {t: row[c] for t, c in cols.items()}) for row in mean])


# ---------------------------------------------------------------- the diagnosis
def _grid(d):
    n = GRID.get(d, 9)
    axes = [np.linspace(0, 1, n)] * d
    return np.array(np.meshgrid(*axes, indexing="ij")).reshape(d, -1).T


def quantitative_lab(facts, evaluated):
    """The evaluated lab facts that are numbers (eq/lt/gt), not orderings."""
    return [f for f in facts if f["id"] in evaluated and f["origin"] == "lab" and f["relation"] != "order"]


def _z_maps(facts, evaluable, names, mean, sd):
    """{fact id: z per grid point} of the quantitative lab facts."""
    return {f["id"]: fact_z(f, evaluable[f["id"]], names, mean, sd) for f in quantitative_lab(facts, evaluable)}


def _agreement(z, n):
    """(all |z| <= Z_OK, chi2) per grid point."""
    if not z:
        return np.ones(n, bool), np.zeros(n)
    ok = np.all([np.abs(v) <= Z_OK for v in z.values()], axis=0)
    return ok, np.sum([np.minimum(v, 1e6) ** 2 for v in z.values()], axis=0)


def _model_verdict(space, name, emu, names, seed_sd, facts, evaluable):
    """Where in its box a model agrees with the facts, three ways: 'matches' with the model's mean
    response and its seed-to-seed spread (the replicates' or the emulator's nugget, whichever is
    larger); 'within scatter' with the scatter of one specimen about the mean as the emulator
    has it at that point, which for a candidate includes what its effect adds at that strength
    (the lab specimen is one specimen; read as normal, which is generous where the effect is
    all-or-nothing, a collapse that some packings have and most not); 'consistent' when the
    emulator's uncertainty of the mean is added to the seed spread (not excluded by the facts,
    possibly only because too little is known of the model there). evaluable: {fact id: target
    feature names}."""
    U = _grid(emu.d)
    mean, sd_em = emu.predict(U)
    spread = np.broadcast_to(np.maximum(seed_sd, np.sqrt(emu.seed_variance()))[None], mean.shape)
    sd_run = emu.predict(U, include_noise=True)[1]
    scatter = np.maximum(spread, np.sqrt(np.maximum(sd_run ** 2 - sd_em ** 2, 0.0)))
    z_match = _z_maps(facts, evaluable, names, mean, spread)
    z_scatter = _z_maps(facts, evaluable, names, mean, scatter)
    sd = np.sqrt(sd_em ** 2 + spread ** 2)
    z = _z_maps(facts, evaluable, names, mean, sd)
    match, chi2_match = _agreement(z_match, len(U))
    within, chi2_scatter = _agreement(z_scatter, len(U))
    ok, chi2 = _agreement(z, len(U))
    k = int(np.argmin(chi2_match))
    side = {f["id"]: fact_z(f, evaluable[f["id"]], names, mean, sd) for f in facts
            if f["id"] in evaluable and f["origin"] == "numerical"}
    orders = {f["id"]: order_ok(f, names, mean) for f in facts if f["id"] in evaluable and f["relation"] == "order"}
    ks = int(np.argmin(chi2_scatter))
    return {"model": name, "reproduces": bool(match.any()), "consistent": bool(ok.any()),
            "share_reproducing": float(match.mean()), "share_consistent": float(ok.mean()),
            "within_scatter": bool(within.any()), "share_within_scatter": float(within.mean()),
            "within_scatter_region": _region(space, name, U[within]) if within.any() else None,
            "within_scatter_best": dict(_point(space, name, U[ks]),
                                        z={i: float(v[ks]) for i, v in z_scatter.items()},
                                        emulator_sd={n: float(sd_em[ks, i]) for i, n in enumerate(names)},
                                        scatter={n: float(scatter[ks, i]) for i, n in enumerate(names)},
                                        features={n: float(mean[ks, i]) for i, n in enumerate(names)}),
            "best": _point(space, name, U[k]), "best_z": {i: float(v[k]) for i, v in z_match.items()},
            "best_z_with_emulator": {i: float(v[k]) for i, v in z.items()},
            "best_side_z": {i: float(v[k]) for i, v in side.items()},
            "best_order_holds": {i: bool(v[k]) for i, v in orders.items()},
            "share_order_holds": {i: float(v.mean()) for i, v in orders.items()},
            "share_order_holds_within_scatter": {i: float(v[within].mean()) if within.any() else None
                                                 for i, v in orders.items()},
            "region": _region(space, name, U[match]) if match.any() else None,
            "consistent_region": _region(space, name, U[ok]) if ok.any() else None,
            "best_features": {n: float(mean[k, i]) for i, n in enumerate(names)},
            "best_spread": {n: float(spread[k, i]) for i, n in enumerate(names)},
            "best_emulator_sd": {n: float(sd_em[k, i]) for i, n in enumerate(names)},
            "best_scatter": {n: float(scatter[k, i]) for i, n in enumerate(names)}}


# ---------------------------------------------------------------- confirmation runs
CONFIRM_SEED0 = 1001  # packings the design never uses (its seeds are 1..replicates)


def confirmation_point(m):
    """Where a model is run directly: its best point if its mean response reproduces the facts
    (that verdict is what is checked), else its within-scatter best. (kind, point, emulated
    features, their emulator s.d., one specimen's scatter)."""
    if m["reproduces"]:
        return "best", m["best"], m["best_features"], m["best_emulator_sd"], m["best_scatter"]
    w = m["within_scatter_best"]
    return "within-scatter best", w, w["features"], w["emulator_sd"], w["scatter"]


def runs_z(fact, targets, names, R):
    """z of each run (rows of R, features ordered as names) against a quantitative fact, with the
    fact's own s.d. alone: one specimen against the one lab specimen (+inf where a yield stress is
    asked of a curve that does not bend)."""
    return fact_z(fact, targets, names, R, np.zeros_like(R))


def runs_show(fact, targets, names, R):
    """Whether each run shows a fact: |z| <= Z_OK (runs_z) at every target feature of that run
    (fact_z's worst target is the worst over all rows), or for an order fact its ranking."""
    if fact["relation"] == "order":
        return order_ok(fact, names, R)
    if fact["quantity"] == "clastic_yield_stress_kPa":
        return np.abs(runs_z(fact, targets, names, R)) <= Z_OK
    return np.all([np.abs(runs_z(fact, [t], names, R)) <= Z_OK for t in targets], axis=0)


def confirm(evaluator, space, layout_tests, outputs, models, facts, evaluable, n, log=print):
    """DEM runs at each model's best point (confirmation_point) on n packings that no design
    run used: how many single specimens show each fact, with the exact 95 % interval of
    that probability (what the emulator's normal scatter can only approximate where an effect is
    all-or-nothing), and the runs' mean features beside the emulator's prediction there."""
    seeds = [CONFIRM_SEED0 + i for i in range(n)]
    picks = [confirmation_point(m) for m in models]
    points = []
    for m, (_, point, *_) in zip(models, picks):
        u = np.asarray(point["u"])
        strengths = {} if m["model"] == BASE else {m["model"]: float(u[space.p])}
        points += [(u[:space.p], strengths, s) for s in seeds]
    log(f"confirmation: {len(points)} DEM runs ({len(models)} models x {n} packings, seeds {seeds[0]}-{seeds[-1]})")
    Y = run_points(evaluator, space, layout_tests, points, outputs)
    names = outputs.names
    lab = quantitative_lab(facts, evaluable)
    out = []
    for i, (m, (kind, point, emulated, emulated_sd, scatter)) in enumerate(zip(models, picks)):
        rows = [r for r in Y[i * n:(i + 1) * n] if not np.isnan(r).any()]
        entry = {"model": m["model"], "at": kind, "runs": len(rows), "failed": n - len(rows), "seeds": seeds,
                 "point": {k: point[k] for k in ("calibration", "strength", "described") if k in point}, "facts": {}}
        if rows:
            R = np.array(rows)
            shows = {f["id"]: runs_show(f, evaluable[f["id"]], names, R) for f in facts if f["id"] in evaluable}
            if lab:
                shows["all_lab_facts"] = np.all([shows[f["id"]] for f in lab], axis=0)
            for fid, flags in shows.items():
                k = int(sum(flags))
                entry["facts"][fid] = {"shown": k, "of": len(R), "interval_95": list(hypothesis_tests.clopper_pearson(k, len(R)))}
            for f in lab:
                if f["relation"] == "eq" and f["quantity"] != "clastic_yield_stress_kPa":
                    z = runs_z(f, evaluable[f["id"]], names, R)
                    entry["facts"][f["id"]].update(below=int(np.sum(z < -Z_OK)), above=int(np.sum(z > Z_OK)))
            entry["features"] = {nm: {"runs_mean": float(R[:, j].mean()),
                                      "runs_sd": float(R[:, j].std(ddof=1)) if len(R) > 1 else None,
                                      "runs": [float(x) for x in R[:, j]], "emulated": emulated[nm],
                                      "emulated_sd": emulated_sd[nm], "scatter": scatter[nm]}
                                 for j, nm in enumerate(names)}
        out.append(entry)
    return {"packings": seeds, "per_packing_runs": n, "models": out}


def confirmation_statements(doc, facts):
    """What the direct runs say: per model, how many single specimens show the lab facts."""
    c = doc.get("confirmation")
    if not c:
        return []
    parts = []
    for e in c["models"]:
        f = e["facts"].get("all_lab_facts")
        if f is None:
            continue
        lo, hi = f["interval_95"]
        parts.append(f"{e['model']} {f['shown']} of {f['of']} ({lo:.0%}-{hi:.0%})")
    if not parts:
        return []
    out = [f"Direct DEM runs at each model's best point (its within-scatter best if its mean reproduces nothing), "
           f"on {c['per_packing_runs']} packings that no design run used (seeds {c['packings'][0]}-"
           f"{c['packings'][-1]}): single specimens that show every quantitative lab fact (each within 2 s.d. "
           "of the fact's own uncertainty): " + "; ".join(parts) + " (exact 95 % interval of the probability "
           "that one specimen does). This, not the emulator's normal scatter, is the chance that one specimen "
           "shows the facts."]
    for f in facts:
        if f["relation"] == "order" and f["id"] in doc.get("facts_evaluated", []):
            counts = [f"{e['model']} {x['shown']}/{x['of']}" for e in c["models"] if (x := e["facts"].get(f["id"]))]
            out.append(f"{f['id']} in single specimens (the same packing run in every test): " + ", ".join(counts)
                       + ".")
    straddle = [f"{e['model']} {fid} ({x['below']} below, {x['shown']} within, {x['above']} above)"
                for e in c["models"] for fid, x in e["facts"].items() if x.get("below") and x.get("above")]
    if straddle:
        out.append("The fact lies inside the spread of single specimens (some below its ±2 s.d., some above): "
                   + "; ".join(straddle) + ".")
    unborne = not_borne_out(doc)
    if unborne:
        out.append(f"Not borne out by the direct runs: {', '.join(unborne)} (reproducing or within scatter by the "
                   "emulator, but no specimen run at that point shows the facts).")
    off = [f"{e['model']} {n} (runs {v['runs_mean']:.3g}, emulated {v['emulated']:.3g})"
           for e in c["models"] for n, v in e.get("features", {}).items()
           if emulator_off(v, e["runs"], materiality(doc, n))]
    if off:
        out.append("Where the runs' mean differs from the emulator's by more than 3 s.d. (emulator ⊕ one specimen's "
                   f"scatter / sqrt(runs)) and by more than the fact's own s.d., the emulator is wrong at that point: "
                   f"{'; '.join(off)}.")
    return out


def not_borne_out(doc):
    """Models that reproduce the facts, or have them within scatter, by the emulator, and whose
    direct runs show them in no specimen."""
    verdicts = {m["model"]: m for m in doc["models"]}
    return [e["model"] for e in doc.get("confirmation", {}).get("models", [])
            if e["facts"].get("all_lab_facts", {}).get("shown") == 0
            and (verdicts[e["model"]]["reproduces"] or verdicts[e["model"]].get("within_scatter"))]


def materiality(doc, feature):
    """The least difference in a feature that matters to the facts: the s.d. of the fact it is
    compared with; for the bend ratio (on a log scale) the gate's factor 1.5."""
    if feature.endswith("log_bend_ratio"):
        return math.log(BEND_MIN)
    sigmas = [doc["fact_values"][fid]["sigma"] for fid, targets in doc.get("fact_targets", {}).items()
              if feature in targets and doc.get("fact_values", {}).get(fid, {}).get("sigma")]
    return min(sigmas) if sigmas else 0.0


def emulator_off(v, n, floor=0.0, z=3.0):
    """Whether the mean of n direct runs lies more than z s.d. from the emulator's mean there, and
    by more than floor (a difference that matters)."""
    diff = abs(v["runs_mean"] - v["emulated"])
    sd = math.hypot(v["emulated_sd"], v["scatter"] / math.sqrt(n))
    return diff > floor and (diff > z * sd if sd > 0 else diff > 0)


def _point(space, name, u):
    out = fitted(space, u, None if name == BASE else name)
    if name != BASE:
        out["described"] = space.candidate(name).describe_strength(out["strength"])
    return out


def _region(space, name, U):
    """Ranges (min, max) of each input over the grid points that reproduce the facts."""
    lo, hi = U.min(0), U.max(0)
    out = {c.name: [c.from_unit(a), c.from_unit(b)] for c, a, b in zip(space.calibration, lo, hi)}
    if name != BASE:
        c = space.candidate(name)
        s_lo, s_hi = float(lo[-1] * c.hi), float(hi[-1] * c.hi)
        if c.name in INVERSE:
            out[c.name + " (strength 1/m)"] = [s_lo, s_hi]
        else:  # the switch value (E1: a, not its strength -log10(1 - a))
            out[c.name] = [c.engine_value(s_lo), c.engine_value(s_hi)]
    return out


def diagnose_facts(facts_doc, tests, space, evaluator, options, log=print, confirm_runs=0):
    """Which models reproduce the facts; the document of report.json (facts mode). confirm_runs:
    packings on which each model is run directly at its best point (confirm)."""
    layout_tests = FactTests(tests)
    facts = facts_doc["facts"]
    evaluable, not_evaluated = {}, {}
    for f in facts:
        targets, why = fact_targets(f, tests)
        if targets:
            evaluable[f["id"]] = targets
        else:
            not_evaluated[f["id"]] = why
    needed = sorted({n for targets in evaluable.values() for n in targets})
    outputs = FeatureVector(layout_tests.layout, needed)
    seeds = list(range(1, options.sizes.replicates + 1))
    rep = run_points(evaluator, space, layout_tests, [(space.nominal, {}, s) for s in seeds], outputs)
    rep = rep[~np.isnan(rep).any(axis=1)]
    doc = {"format": "rockfill-diagnosis-facts/1", "tests": tests, "facts_evaluated": list(evaluable),
           "facts_not_evaluated": not_evaluated, "features": outputs.names, "replicates": len(rep)}
    if len(rep) < 2:
        return dict(doc, status="refused", error="fewer than two replicate runs produced every feature")
    seed_sd = rep.std(0, ddof=1)
    doc["replicate_features"] = {n: [float(rep[:, i].mean()), float(seed_sd[i])] for i, n in enumerate(outputs.names)}
    try:
        em = fit_emulators(evaluator, space, layout_tests, Design.make(space, options.sizes), rep, outputs, log,
                           options.gp_restarts, sizes=options.sizes)
        limited = [f"{m}: {'; '.join(v['limited'])}" for m, v in em.validation.items() if v.get("limited")]
        if limited:  # the facts are read off every emulator: one that stays wrong after the waves refuses
            err = EmulatorInvalid("; ".join(limited))
            err.emulators = em
            raise err
    except EmulatorInvalid as e:
        em = getattr(e, "emulators", None)
        return dict(doc, status="refused", error=str(e), emulators=em.validation if em else None)
    doc["emulators"] = em.validation
    models = [(BASE, em.base)] + [(c.name, em.candidates[c.name]) for c in space.candidates]
    doc["models"] = [_model_verdict(space, n, e, outputs.names, seed_sd, facts, evaluable) for n, e in models]
    doc["fact_targets"] = evaluable
    doc["fact_values"] = {f["id"]: {k: f.get(k) for k in ("value", "sigma", "relation", "origin")} for f in facts
                          if f["id"] in evaluable}
    if confirm_runs:
        doc["confirmation"] = confirm(evaluator, space, layout_tests, outputs, doc["models"], facts, evaluable,
                                      confirm_runs, log)
    doc["status"] = "done"
    doc["conclusions"] = conclusions(doc, facts)
    return doc


def _per_fact(doc, fid):
    """Which models agree with one fact somewhere in their box (mean and seed spread only)."""
    return [m["model"] for m in doc["models"] if fid in m["best_z"] and abs(m["best_z"][fid]) <= Z_OK]


def _emulator_caveats(doc, facts, models):
    """Where an emulator's held-out error on a fact's feature exceeds the fact's s.d., the region
    in which that model reproduces the fact is not well located (its check is pooled over outputs)."""
    out = []
    names = doc["features"]
    for m in models:
        rmse = doc["emulators"][m]["rmse_per_output"]
        for f in facts:
            for feat in doc["fact_targets"].get(f["id"], []):
                if f["origin"] != "lab" or f.get("sigma") is None or feat not in names or "bend" in feat:
                    continue
                ratio = (rmse[names.index(feat)] or 0.0) / f["sigma"]  # None: a constant output
                if ratio > 1:
                    out.append(f"{m}: the emulator's held-out error on {feat} is {ratio:.1f} times the s.d. of "
                               f"{f['id']}: where in the box {m} reproduces it is not well located (more runs needed).")
    return out


def order_statements(doc, facts):
    """An order fact is a sign check (no uncertainty): whether each model's mean at its best point
    ranks the tests as the fact does, with the base's values beside the seed spread."""
    out = []
    base = next(m for m in doc["models"] if m["model"] == BASE)
    for f in facts:
        if f["id"] not in doc["facts_evaluated"] or f["relation"] != "order":
            continue
        holds = [m["model"] for m in doc["models"] if m["best_order_holds"].get(f["id"])]
        fails = [m["model"] for m in doc["models"] if m["model"] not in holds]
        values = ", ".join(f"{n} {base['best_features'][n]:.3g} ± {base['best_spread'][n]:.2g}"
                           for n in doc["fact_targets"][f["id"]])
        share = "; ".join(f"{m['model']} {m['share_order_holds'][f['id']]:.0%}"
                          + (f" ({w:.0%} of its within-scatter region)"
                             if (w := m.get("share_order_holds_within_scatter", {}).get(f["id"])) is not None else "")
                          for m in doc["models"] if f["id"] in m.get("share_order_holds", {}))
        out.append(f"{f['id']} ({' > '.join(f['value'])}; a sign check, no uncertainty): at its best point it holds "
                   f"for {', '.join(holds) or 'no model'}, not for {', '.join(fails) or 'any other'}; the base there: "
                   f"{values} (mean ± seed spread)." + (f" Share of each box where the mean holds it: {share}."
                                                         if share else ""))
    return out


def conclusions(doc, facts):
    """Plain statements of what the facts decide and what they cannot."""
    out = []
    models = doc["models"]
    quant = [f["id"] for f in quantitative_lab(facts, doc["facts_evaluated"])]
    out.append(f"Quantitative lab facts compared: {', '.join(quant) or 'none'}; each is one number with its stated "
               f"s.d.: together they constrain at most {len(quant)} combinations of parameters.")
    base = next(m for m in models if m["model"] == BASE)
    out.append("The base model (calibration only) " + ("reproduces them." if base["reproduces"] else
                                                       "does not reproduce them anywhere in its box."))
    repro = [m["model"] for m in models if m["reproduces"] and m["model"] != BASE]
    maybe = [m["model"] for m in models if m["consistent"] and not m["reproduces"] and m["model"] != BASE]
    out.append("Candidates whose mean response reproduces them (within 2 s.d. of fact and seed spread) somewhere "
               "in their box: " + (", ".join(repro) or "none") + ".")
    if maybe:
        out.append("Not excluded, but only through the emulator's uncertainty (too few or too scattered runs "
                   "there): " + ", ".join(maybe) + ".")
    scatter = [m for m in models if m.get("within_scatter") and not m["reproduces"]]

    def closest(m):
        w = m["within_scatter_best"]
        return ", ".join(f"{feat} {w['features'][feat]:.3g} ± {w['scatter'][feat]:.2g}"
                         for fid in quant for feat in doc["fact_targets"].get(fid, [])[:1])

    if scatter:
        out.append("Within the scatter of one specimen, though not by their mean response: " + "; ".join(
            f"{m['model']} (at its closest, {closest(m)})" for m in scatter)
            + ": single specimens of these models may show the facts, their mean response does not (the "
            "scatter includes the effect's own, e.g. a collapse that a packing has or has not; read as normal, "
            "it is generous there).")
    for fid in quant:
        agree = _per_fact(doc, fid)
        if len(agree) == len(models):
            out.append(f"{fid}: every model agrees with it somewhere: on its own it decides nothing here.")
        else:
            out.append(f"{fid}: agreed with by {', '.join(agree) or 'no model'}; it excludes "
                       f"{', '.join(m['model'] for m in models if m['model'] not in agree)} (alone).")
    out += order_statements(doc, facts)
    out += confirmation_statements(doc, facts)
    out += _emulator_caveats(doc, facts, repro)
    standing = [m for m in repro if m not in not_borne_out(doc)]
    if len(standing) > 1:
        out.append("More than one candidate reproduces the facts: the facts alone cannot tell them apart; curves "
                   "(lab tables) or other tests are needed.")
    for fid, why in doc["facts_not_evaluated"].items():
        out.append(f"{fid}: not evaluated: {why}.")
    out.append("A model that reproduces the facts has not been shown to be right: a fact is a summary of a curve, "
               "and the study gives no uncertainty (each sigma is our judgement, labdata.md).")
    return out
