"""Validation of the diagnosis on synthetic twins (docs/diagnosis.md): hidden-effect twins (is
the hidden effect ranked first and flagged?), null twins (is nothing flagged?), and a held-out
test (DU50.2 predicted from a calibration on DU50.1 and DU50.3). Not a CI test: it runs the model
many times (scripts/validate_diagnosis.py)."""
import os
import time

import numpy as np

from rockfill.diagnosis.statistics.fitting import Likelihood, state_at
from rockfill.diagnosis.data.observations import load_dataset
from rockfill.diagnosis.pipeline import diagnose, prepare
from rockfill.diagnosis.analysis.gap_shrinkage import shrinkage
from rockfill.diagnosis.model.runs import RunFailed
from rockfill.diagnosis.model.twin import make_twin, twin_request
from rockfill.diagnosis.statistics.hypothesis_tests import clopper_pearson
from rockfill.inputs.params import InputFileError, read_json


def make_twins(evaluator, folder, test, hidden, seeds, null_seeds, calibration, sigma_e=1e-4, log=print):
    """(twins, failures): twins [(path, hidden name or None, strength, seed, seconds)], each hidden
    effect on every seed and null twins on null_seeds; failures, one line per twin whose run failed
    (naming the run and its log)."""
    out, failures = [], []
    jobs = [(name, value, s) for name, value in hidden for s in seeds] + [(None, 0.0, s) for s in null_seeds]
    for name, value, s in jobs:
        path = os.path.join(folder, f"{test}_{name or 'null'}_{s}.csv")
        t = time.perf_counter()
        try:
            make_twin(evaluator, test, path, effect=name, strength=value, seed=s, sigma_e=sigma_e, noise_seed=s,
                      calibration=calibration)
        except RunFailed as e:  # the twin's run failed (e.g. a specimen seed that does not prepare)
            failures.append(str(e))
            continue
        out.append((path, name, value, s, time.perf_counter() - t))
        log(f"validation: twin {os.path.basename(path)} made in {out[-1][-1]:.0f} s")
    return out, failures


def outcome(doc, hidden):
    """What the diagnosis said about one twin, and whether that is right."""
    rows = doc["which"]["candidates"] if doc["status"] == "done" else []
    flagged = [r["candidate"] for r in rows if r["flagged"]]
    first = rows[0]["candidate"] if rows else None
    right = (first == hidden and hidden in flagged) if hidden else not flagged
    overall = doc.get("how_far", {}).get("by_phase", {}).get("all", {})
    return {"status": doc["status"], "rank1": first, "flagged": flagged, "best": doc.get("which", {}).get("best"),
            "gap_at_base": doc.get("base", {}).get("gap", {}).get("remains"), "correct": bool(right),
            "gap_after_best": doc.get("which", {}).get("best_fit", {}).get("gap", {}).get("remains"),
            "rmse_ratio": overall.get("rmse_ratio"), "rmse_held_out": doc.get("how_far", {}).get("held_out"),
            "testable": {k: v["testable"] for k, v in doc.get("testability", {}).items()},
            "attributed": doc["which"]["attribution"]["effects"] if rows else []}


def validate_twins(evaluator, space, options, twins, log=print):
    """Diagnose every twin with one set of model runs and emulators (the twins share readings)."""
    t = time.perf_counter()
    prepared = prepare(load_dataset([twins[0][0]]), space, evaluator, options, log)
    prep_seconds = time.perf_counter() - t
    rows = []
    for path, hidden, value, seed, make_seconds in twins:
        t = time.perf_counter()
        res = diagnose(load_dataset([path]), space, evaluator, options, log=lambda m: None, progress=False,
                       prepared=prepared)
        row = dict(outcome(res.doc, hidden), twin=os.path.basename(path), hidden=hidden, strength=value, seed=seed,
                   make_seconds=make_seconds, diagnose_seconds=time.perf_counter() - t)
        rows.append(row)
        log(f"validation: {row['twin']}: rank 1 {row['rank1']}, flagged {row['flagged'] or 'none'}: "
            f"{'right' if row['correct'] else 'WRONG'}")
    return {"prepare_seconds": prep_seconds, "emulators": prepared.emulators.validation if prepared.emulators else None,
            "refused": str(prepared.error) if prepared.error else None, "twins": rows,
            "confusion": confusion(rows, [c.name for c in space.candidates])}


def confusion(rows, names):
    """Rows: the hidden effect (or none); columns: the candidate ranked first and flagged (or none)."""
    cols = list(names) + ["none"]
    m = {h: {c: 0 for c in cols} for h in cols}
    for r in rows:
        said = r["rank1"] if r["rank1"] in r["flagged"] else "none"
        m[r["hidden"] or "none"][said] += 1
    return {h: row for h, row in m.items() if sum(row.values())}


def heldout_prediction(chosen, prepared_full, full, target):
    """`target`'s readings predicted from a diagnosis made without them (chosen: its doc): the
    base and the chosen candidate at their fits to the other tests, through the emulators of all
    tests (prepared_full), before/after on one common covariance (gap_shrinkage)."""
    lik = Likelihood(full, prepared_full.noise)
    em = prepared_full.emulators
    base = state_at(em.predictor().predict, np.array(chosen["base"]["u"]), lik)
    best = chosen["which"]["best"]
    after = state_at(em.predictor(best).predict, np.array(chosen["which"]["best_fit"]["u"]), lik) if best else None
    return {"best": best, "by_phase": shrinkage(lik, {target: base}, {target: after} if after else None,
                                                tests=[target])}


def validate_heldout(evaluator, space, options, paths, target="DU50.2", log=print):
    """Calibrate and choose on the other tests, predict `target`: before/after on its readings."""
    full = load_dataset(paths)
    others = [t for t in full.names if t != target]
    chosen = diagnose(full.subset(others), space, evaluator, options, log=lambda m: None, progress=False)
    prepared = prepare(full, space, evaluator, options, log)
    if chosen.doc["status"] != "done" or prepared.error is not None:
        return {"status": "refused", "error": chosen.doc.get("error") or str(prepared.error)}
    predicted = heldout_prediction(chosen.doc, prepared, full, target)
    return {"status": "done", "calibrated_on": others, "predicted": target, "best": predicted["best"],
            "attribution": chosen.doc["which"]["attribution"],
            "ranking": [(r["candidate"], r["flagged"]) for r in chosen.doc["which"]["candidates"]],
            "by_phase": predicted["by_phase"]}


# ---------------------------------------------------------------- a pre-registered plan
PLAN_FORMAT = "rockfill-validation-plan/1"
KINDS = ("candidate", "null", "misspecified")


def load_plan(path):
    """A validation plan (docs/results/diagnosis-validation-plan.md): its twins, each with a kind,
    a test and its specimen seed (or tests and a seed for each), a scale, and the effects and
    calibration it is made with; errors name the twin."""
    plan = read_json(path)
    if not isinstance(plan, dict) or plan.get("format") != PLAN_FORMAT:
        raise InputFileError(f"{path}: format: expected '{PLAN_FORMAT}'")
    names = set()
    for i, t in enumerate(plan.get("twins") or []):
        where = f"{path}: twin {i + 1}"
        # one table (test, seed) or several (tests, seeds)
        for key in ("name", "kind", "scale", "effects", "calibration") + (("tests", "seeds") if "tests" in t
                                                                           else ("test", "seed")):
            if key not in t:
                raise InputFileError(f"{where}: {key}: missing")
        if "tests" in t and (not t["tests"] or len(t["tests"]) != len(t["seeds"])):
            raise InputFileError(f"{where}: tests and seeds: {len(t['tests'])} tests, {len(t['seeds'])} seeds: "
                                 "one seed per test (each table its own specimen)")
        if t["kind"] not in KINDS:
            raise InputFileError(f"{where}: kind: {t['kind']!r}: one of {', '.join(KINDS)}")
        tests = [test for test, _ in twin_tables(t)]
        if plan.get("predict") and (plan["predict"] not in tests or len(tests) < 2):
            raise InputFileError(f"{where}: predict: {plan['predict']!r} must be one of the twin's tests, "
                                 "beside at least one other")
        if t["name"] in names:
            raise InputFileError(f"{where}: name: {t['name']!r} is given twice")
        names.add(t["name"])
        if (t["kind"] == "candidate") != bool(t.get("hidden")):
            raise InputFileError(f"{where}: hidden: a candidate twin names its hidden effect, the others do not")
    if not names:
        raise InputFileError(f"{path}: twins: none")
    return plan


def twin_tables(t):
    """[(test, specimen seed)] of a plan's twin: one table (test, seed) or several (tests, seeds)."""
    if "tests" in t:
        return [(str(test), int(seed)) for test, seed in zip(t["tests"], t["seeds"])]
    return [(str(t["test"]), int(t["seed"]))]


def make_plan_twins(evaluators, folder, plan, log=print):
    """Each twin of the plan (evaluators: {scale: evaluator}): [(paths, twin entry, seconds)], one
    table per test, and the failures, one line each."""
    def split(t):  # (hidden effect, its strength, the other effects)
        effects = dict(t["effects"])
        hidden = t.get("hidden") or (next(iter(effects)) if effects else None)
        return hidden, (float(effects.pop(hidden, 0.0)) if hidden else 0.0), effects
    def request(t, test, seed):
        hidden, strength, effects = split(t)
        return twin_request(test, hidden, strength, seed, dict(t["calibration"]), effects)
    for scale in {float(t["scale"]) for t in plan["twins"]}:  # every twin's runs at once, on all workers
        evaluators[scale]([request(t, test, seed) for t in plan["twins"] if float(t["scale"]) == scale
                           for test, seed in twin_tables(t)])
    out, failures = [], []
    for t in plan["twins"]:
        tables = twin_tables(t)
        hidden, strength, effects = split(t)
        start, paths = time.perf_counter(), []
        try:
            for test, seed in tables:
                paths.append(os.path.join(folder, t["name"] + (f"_{test}" if "tests" in t else "") + ".csv"))
                make_twin(evaluators[float(t["scale"])], test, paths[-1], effect=hidden, strength=strength, seed=seed,
                          sigma_e=float(plan.get("sigma_e", 1e-4)), noise_seed=seed,
                          calibration=dict(t["calibration"]), settings=effects)
        except RunFailed as e:
            failures.append(f"{t['name']}: {e}")
            continue
        out.append((paths, t, time.perf_counter() - start))
        log(f"validation: twin {t['name']} made in {out[-1][-1]:.0f} s")
    return out, failures


def plan_outcome(doc, twin):
    """The scored outcome of one twin under the plan's rules: a candidate twin is right when its
    hidden effect is ranked first and flagged; a null twin when nothing is flagged; a
    misspecified twin when no candidate is reported as explaining the gap (nothing flagged, or the
    attribution says "partially": a gap remains after it)."""
    row = outcome(doc, twin.get("hidden"))
    partial = bool(doc.get("which", {}).get("attribution", {}).get("partial")) if doc["status"] == "done" else False
    if twin["kind"] == "misspecified":
        row["correct"] = bool(doc["status"] == "done" and (not row["flagged"] or partial))
    row.update(kind=twin["kind"], partial=partial, mde_multiple=twin.get("mde_multiple"), twin=twin["name"],
               hidden=twin.get("hidden"), effects=twin["effects"], tables=twin_tables(twin), scale=twin["scale"],
               why_not=({k: v.get("why_not", {}).get("kind") for k, v in doc.get("testability", {}).items()}
                        if doc["status"] == "done" else {}))
    return row


def _heldout_row(chosen, prepared_full, full, target):
    """The plan's record of one twin's held-out test: its RMSE before/after (common covariance)."""
    if chosen["status"] != "done" or prepared_full.error is not None:
        return None
    overall = heldout_prediction(chosen, prepared_full, full, target)["by_phase"]["all"]
    return {"test": target, "rmse_before": overall["before"]["rmse"],
            "rmse_after": overall.get("after", {}).get("rmse"), "rmse_ratio": overall.get("rmse_ratio"),
            "rmse_strain_ratio": overall.get("rmse_strain_ratio")}


def run_plan(evaluators, space, options, plan, folder, scale, log=print):
    """Make every twin, prepare once at the diagnosis's scale, diagnose each: the summary. With
    the plan's `predict` (a test of every twin), each twin is diagnosed without that test, and
    the test is predicted from the choice (heldout_prediction)."""
    start = time.perf_counter()
    twins, failures = make_plan_twins(evaluators, folder, plan, log)
    made = time.perf_counter() - start
    t = time.perf_counter()
    target = plan.get("predict")

    def diagnosed(full):  # the dataset the diagnosis sees
        return full.subset([n for n in full.names if n != target]) if target else full
    first = load_dataset(twins[0][0])
    prepared = prepare(diagnosed(first), space, evaluators[scale], options, log)
    prepared_full = prepare(first, space, evaluators[scale], options, log) if target else None
    prep_seconds = time.perf_counter() - t
    rows = []
    for paths, twin, make_seconds in twins:
        t = time.perf_counter()
        full = load_dataset(paths)
        res = diagnose(diagnosed(full), space, evaluators[scale], options, log=lambda m: None, progress=False,
                       prepared=prepared)
        row = plan_outcome(res.doc, twin)
        if target:
            row["heldout"] = _heldout_row(res.doc, prepared_full, full, target)
        rows.append(dict(row, make_seconds=make_seconds, diagnose_seconds=time.perf_counter() - t))
        log(f"validation: {twin['name']}: rank 1 {rows[-1]['rank1']}, flagged {rows[-1]['flagged'] or 'none'}: "
            f"{'right' if rows[-1]['correct'] else 'WRONG'}")
    return {"plan": plan.get("name"), "twins": rows, "failures": failures, "make_seconds": made,
            "prepare_seconds": prep_seconds, "wall_seconds": time.perf_counter() - start,
            "emulators": prepared.emulators.validation if prepared.emulators else None,
            "refused": str(prepared.error) if prepared.error else None,
            "confusion": confusion([r for r in rows if r["kind"] != "misspecified"], [c.name for c in space.candidates]),
            "scores": plan_scores(rows, [c.name for c in space.candidates])}


def _rate(k, n):
    return {"k": k, "n": n, "rate": k / n if n else None, "ci95": list(clopper_pearson(k, n)) if n else None}


def plan_scores(rows, names):
    """The plan's measures: per candidate, found (ranked first and flagged) among its twins above
    the MDE and among all; false flags on the nulls; misspecified twins right; the in-sample RMSE
    ratios (common covariance) where a candidate twin was right."""
    out = {"candidates": {}}
    for n in names:
        mine = [r for r in rows if r["kind"] == "candidate" and r["hidden"] == n]
        above = [r for r in mine if (r.get("mde_multiple") or 0) > 1]
        out["candidates"][n] = {"above_mde": _rate(sum(r["correct"] for r in above), len(above)),
                                "all": _rate(sum(r["correct"] for r in mine), len(mine)),
                                "rmse_ratio": [r["rmse_ratio"] for r in mine if r["correct"]]}
    nulls = [r for r in rows if r["kind"] == "null"]
    out["null_false_flags"] = _rate(sum(bool(r["flagged"]) for r in nulls), len(nulls))
    mis = [r for r in rows if r["kind"] == "misspecified"]
    out["misspecified_right"] = _rate(sum(r["correct"] for r in mis), len(mis))
    gapped = [r for r in rows if r.get("heldout") and r["kind"] == "candidate" and r["gap_at_base"]]
    if any(r.get("heldout") for r in rows):  # the held-out test's RMSE falling >= 2x, twins with a gap
        out["heldout_halved"] = _rate(sum((r["heldout"]["rmse_ratio"] or 0) >= 2 for r in gapped), len(gapped))
    return out


def plan_markdown(summary):
    """The results of a plan's run: the confusion matrix, the rates with exact 95 % intervals, the
    misspecified twins one by one, and the wall times."""
    def rate(r):
        if not r["n"]:
            return "– (none)"
        return f"{r['k']}/{r['n']} ({r['rate']:.0%}; 95 % interval {r['ci95'][0]:.0%}-{r['ci95'][1]:.0%})"
    lines = [markdown_matrix(summary), "", "| candidate | found, twins above the MDE | found, all its twins | "
             "RMSE ratio where found (in-sample, common covariance) |", "|---|---|---|---|"]
    for n, s in summary["scores"]["candidates"].items():
        ratios = ", ".join(f"{x:.2f}" for x in s["rmse_ratio"] if x is not None) or "–"
        lines.append(f"| {n} | {rate(s['above_mde'])} | {rate(s['all'])} | {ratios} |")
    lines += ["", f"Null twins flagging anything: {rate(summary['scores']['null_false_flags'])}.",
              f"Misspecified twins right (nothing flagged, or reported partial): "
              f"{rate(summary['scores']['misspecified_right'])}.", ""]
    if "heldout_halved" in summary["scores"]:
        lines += [f"Held-out test's RMSE (common covariance) falling at least 2 times, candidate twins with a gap: "
                  f"{rate(summary['scores']['heldout_halved'])}.", ""]
        for r in summary["twins"]:
            h = r.get("heldout")
            if h:
                ratio = f"{h['rmse_ratio']:.2f}" if h["rmse_ratio"] is not None else "– (nothing chosen)"
                lines.append(f"- {r['twin']}: {h['test']} RMSE {h['rmse_before']:.2f} before, ratio {ratio} "
                             f"(chosen {r['best'] or 'none'}; gap at the base {r['gap_at_base']})")
        lines.append("")
    for r in summary["twins"]:
        if r["kind"] == "misspecified":
            lines.append(f"- {r['twin']} ({r['effects']}): flagged {r['flagged'] or 'none'}, attributed "
                         f"{r['attributed'] or 'none'}{' (partial)' if r['partial'] else ''}, gap at base "
                         f"{r['gap_at_base']}, after the best {r['gap_after_best']}: {'right' if r['correct'] else 'WRONG'}")
    lines += ["", f"Wall time: twins made in {summary['make_seconds']:.0f} s, model runs and emulators "
              f"{summary['prepare_seconds']:.0f} s, {len(summary['twins'])} diagnoses in "
              f"{sum(r['diagnose_seconds'] for r in summary['twins']):.0f} s (their null and power runs included); "
              f"{summary['wall_seconds']:.0f} s in all."]
    return "\n".join(lines)


def markdown_matrix(summary):
    """The confusion matrix (hidden x the candidate ranked first and flagged), each row's right count."""
    conf = summary["confusion"]
    cols = list(next(iter(conf.values())))
    lines = ["| hidden \\ said | " + " | ".join(cols) + " | right |", "|" + "---|" * (len(cols) + 2)]
    for h, row in conf.items():
        right = sum(1 for r in summary["twins"] if (r["hidden"] or "none") == h and r["correct"]
                    and r.get("kind") != "misspecified")
        lines.append(f"| {h} | " + " | ".join(str(row[c]) for c in cols) + f" | {right}/{sum(row.values())} |")
    return "\n".join(lines)


def markdown(summary):
    """A confusion matrix and run times, for docs/diagnosis.md."""
    conf = summary["confusion"]
    lines = [markdown_matrix(summary)]
    t = summary["twins"]
    lines.append("")
    for h in conf:
        rows = [r for r in t if (r["hidden"] or "none") == h]
        ratios = [r["rmse_ratio"] for r in rows if r["correct"] and r.get("rmse_ratio") is not None]
        testable = (f"testable in {sum(bool(r['testable'].get(h)) for r in rows)}/{len(rows)} twins" if h != "none"
                    else "candidates testable per twin: median "
                    f"{np.median([sum(map(bool, r['testable'].values())) for r in rows]):.0f}")
        lines.append(f"- {h}: {testable}; "
                     + (f"RMSE of innovations base / best where right: median {np.median(ratios):.2f} "
                        f"(range {min(ratios):.2f}-{max(ratios):.2f}, "
                        f"{'held-out' if rows[0].get('rmse_held_out') else 'in-sample'})" if ratios else "no RMSE ratio")
                     + f"; gap at the base in {sum(bool(r['gap_at_base']) for r in rows)}/{len(rows)}"
                     + f"; attributed to {h if h != 'none' else 'nothing'} alone in "
                       f"{sum(r.get('attributed', []) == ([] if h == 'none' else [h]) for r in rows)}/{len(rows)}")
    lines.append("")
    lines.append(f"Model runs and emulators: {summary['prepare_seconds']:.0f} s; twins made in "
                 f"{sum(r['make_seconds'] for r in t):.0f} s; {len(t)} diagnoses in "
                 f"{sum(r['diagnose_seconds'] for r in t):.0f} s.")
    return "\n".join(lines)
