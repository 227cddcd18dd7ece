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
from rockfill.diagnosis.model.twin import make_twin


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


def validate_heldout(evaluator, space, options, paths, target="DU50.2", log=print):
    """Calibrate and choose on the other tests, predict `target`: before/after on its readings."""
    full = load_dataset(paths)
    others = [t for t in full.names if t != target]
    chosen = diagnose(full.subset(others), space, evaluator, options, log=lambda m: None, progress=False)
    prepared = prepare(full, space, evaluator, options, log)
    if chosen.doc["status"] != "done" or prepared.error is not None:
        return {"status": "refused", "error": chosen.doc.get("error") or str(prepared.error)}
    lik = Likelihood(full, prepared.noise)
    em = prepared.emulators
    base = state_at(em.predictor().predict, np.array(chosen.doc["base"]["u"]), lik)
    best = chosen.doc["which"]["best"]
    after = state_at(em.predictor(best).predict, np.array(chosen.doc["which"]["best_fit"]["u"]), lik) if best else None
    return {"status": "done", "calibrated_on": others, "predicted": target, "best": best,
            "attribution": chosen.doc["which"]["attribution"],
            "ranking": [(r["candidate"], r["flagged"]) for r in chosen.doc["which"]["candidates"]],
            "by_phase": shrinkage(lik, {target: base}, {target: after} if after else None, tests=[target])}


def markdown(summary):
    """A confusion matrix and run times, for docs/diagnosis.md."""
    conf = summary["confusion"]
    cols = list(next(iter(conf.values())))
    lines = ["| hidden \\ said | " + " | ".join(cols) + " | right |", "|" + "---|" * (len(cols) + 2)]
    for h, row in conf.items():
        right = sum(1 for r in summary["twins"] if (r["hidden"] or "none") == h and r["correct"])
        total = sum(row.values())
        lines.append(f"| {h} | " + " | ".join(str(row[c]) for c in cols) + f" | {right}/{total} |")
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
