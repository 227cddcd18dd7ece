"""The diagnosis report (docs/diagnosis.md): report.json (everything), report.md, the page
index.html (the markdown as HTML, with its figures) and figures, all written atomically."""
import json
import math
import os

import numpy as np

from rockfill.common import html_page
from rockfill.common.atomic import atomic_write_text
from rockfill.diagnosis.report import plain_words
from rockfill.diagnosis.statistics.hypothesis_tests import at_monte_carlo_floor


def jsonable(o):
    """numpy and non-finite floats made JSON-safe (NaN and inf become null)."""
    if isinstance(o, dict):
        return {str(k): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return jsonable(o.tolist())
    if isinstance(o, (np.floating, float)):
        return float(o) if math.isfinite(o) else None
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, np.bool_):
        return bool(o)
    return o


def _g(x, fmt=".3g"):
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def _pv(p):
    """A p-value; at the Monte Carlo floor of the t reference an upper bound."""
    return f"≤ {_g(p)}" if at_monte_carlo_floor(p) else _g(p)


def _table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------- markdown sections
def _inputs_md(doc):
    i = doc["inputs"]
    rows = [(t["test"], t["path"], t["readings"], _g(t.get("height_mm"), "g")) for t in i["tests"]]
    cands = [(c["effect"], c["name"], c["range"]) for c in i["candidates"]]
    return "\n\n".join(["## Inputs", _table(["test", "file", "readings", "specimen height [mm]"], rows),
                        "Calibration: " + "; ".join(i["calibration"]) + ". Nominal (replicates): "
                        + ", ".join(f"{k} = {v:.4g}" for k, v in i["nominal_calibration"].items()) + ".",
                        _table(["effect", "candidate", "range"], cands)])


def _noise_md(doc):
    parts = ["## Noise model", "The seed covariance is estimated on the increments of the curves (Ledoit-Wolf "
             "shrinkage of their correlation) and multiplied by (R - 1)/(R - 3) for R packings; s.d. below are of "
             "the readings."]
    for key in ("noise", "noise_at_fit"):
        n = doc.get(key)
        if not n:
            continue
        rows = [(t, v["replicates"], _g(v["median_sd_seed"]), _g(v["max_sd_seed"]), _g(v["median_sd_lab"]),
                 _g(v["shrinkage"], ".2f")) for t, v in n.items() if isinstance(v, dict)]
        parts += [f"**{n.get('taken', 'replicates')}** (seeds {n['seeds']}); likelihood of the innovations: "
                  f"{n.get('likelihood', 'normal')}" + (" (used from the base fit on)" if key == "noise_at_fit" else "")
                  + ".", _table(["test", "packings", "median s.d. seed", "max s.d. seed", "median s.d. lab",
                                 "Ledoit-Wolf shrinkage (increments)"], rows)]
    return "\n\n".join(parts)


def _interpolating_md(v, inputs):
    counts = [f"{name} {len(k)}" for name, k in zip(inputs, v.get("interpolating") or []) if k]
    return ", ".join(counts) or "none"


def _emulators_md(doc):
    rows = []
    calibration = [c.split(" ")[0] for c in doc.get("inputs", {}).get("calibration", [])]
    for m, v in doc.get("emulators", {}).items():
        state = ("emulator-limited: " + "; ".join(v["limited"])) if v.get("limited") else "passes"
        if "refused" in v:
            rows.append((m, "REFUSED", "–", "–", v["refused"], "–", v.get("waves", 0), state))
        else:
            inputs = calibration + ([] if m == "base" else ["strength"])
            rows.append((m, v["n_points"], _g(v["coverage_90"], ".0%"), _g(v["coverage_95"], ".0%"),
                         f"mean z {v['mean_z']:.2f}, s.d. z {v['sd_z']:.2f}", _interpolating_md(v, inputs),
                         v.get("waves", 0), state))
    paired = doc.get("inputs", {}).get("options", {}).get("sizes", {}).get("paired")
    design = (" Paired design: each candidate's training runs were run again without the effect on the same "
              "packing, and its emulator is the base's plus a GP of the differences (zero where the effect moved "
              "no run)." if paired else "")
    return "\n\n".join(["## Emulators (held-out check)", "One GP per increment of the curve (a wetting "
                        "reading and the holds after it: the strain since the reading before the wetting); coverage "
                        "of held-out runs." + design + " *Interpolates*: per input, how many increments have their "
                        "length scale in it under half the gap between neighbouring runs, where the GP gives each "
                        "run its own bump instead of a trend (the coverage can still pass: between runs its intervals are as wide as their "
                        "spread). Waves: runs added by the sequential design where the check on the wetting and "
                        "hold increments failed.", _table(["emulator", "held-out runs", "90 % coverage", "95 % coverage",
                                                           "standardised errors", "interpolates", "waves", "check"], rows),
                        "![emulator check](figures/emulator_check.png)"])


def _simulation_md(doc):
    sim = doc.get("simulation")
    if not sim:
        return ("## Null calibrated by simulation\n\nNot made (no model runs at the fitted calibration): the "
                "p-values are the nominal ones and the noise model is the replicates' at the box centre.")
    cal = ", ".join(f"{k} = {v:.4g}" for k, v in sim["calibration"].items())
    rows = [(n, _g(c, ".2f"), _g(sum(sim["lambda"][n]) / max(len(sim["lambda"][n]), 1), ".2f"))
            for n, c in sim["lambda_scale"].items()]
    return "\n\n".join(["## Null calibrated by simulation", f"{len(sim['seeds'])} fresh packings (seeds "
                        f"{sim['seeds'][0]}-{sim['seeds'][-1]}) run at the fitted calibration, snapped to the grid "
                        f"({cal}). The noise model below is theirs; each, with lab noise drawn, is a null dataset "
                        f"(noise model of the others). Gap: chi2 inflation {sim['gap_scale']:.2f}. Lambda inflation "
                        "c per candidate (p-values are of Lambda / c; 1 = none):",
                        _table(["candidate", "c", "mean null Lambda (0.5 expected)"], rows)])


def _base_md(doc):
    b, g = doc["base"], doc["base"]["gap"]
    cal = ", ".join(f"{k} = {v:.4g}" for k, v in b["calibration"].items())
    verdict = "**a gap remains**" if g["remains"] else "no significant gap"
    noise = doc.get("noise_at_fit", doc["noise"])
    parts = ["## Base calibration and gap test",
             f"Fitted: {cal}. chi2 = {g['chi2']:.1f}, the sum of the squared innovations (chi2/n = "
             f"{g['chi2_per_n']:.2f}), against its distribution under the noise model with {g['df']} "
             f"terms [{noise.get('likelihood', 'normal')} innovations], of chi2 / {g.get('scale', 1.0):.2f} "
             f"(the null's inflation): p = {_pv(g['p'])}, {verdict}."]
    d = b.get("discrepancy")
    if d:
        share = f"{d['share_of_gap']:.0%} of its excess over the d.o.f." if d["share_of_gap"] is not None else \
            "nothing (chi2 without it is not above its d.o.f.)"
        parts.append(f"Model discrepancy (s.d. {d['cv']:g} x each increment, floor {d['floor']:g}): chi2 "
                     f"{d['chi2_without']:.1f} without it, {d['chi2_with']:.1f} with it; it takes {share}.")
    return "\n\n".join(parts)


def _cells_md(cells, title):
    rows = [(c["test"], c["phase"], c["band"], c["n"], f"{c['z']:+.2f}", _pv(c["p"]), _g(c["q"]))
            for c in cells if c["flagged"]]
    body = _table(["test", "phase", "stress band", "readings", "signed z", "p", "BH q"], rows) if rows else \
        "No cell is flagged (Benjamini-Hochberg, all cells)."
    return f"### {title}\n\n{body}"


def _features_md(features, title):
    rows = [(f["test"], f["feature"], _g(f["lab"], ".4g"), _g(f["model"], ".4g"), _g(f["sd_seed"]), _g(f["sd_lab"]),
             _g(f["z"], "+.2f")) for f in features]
    return f"### {title}\n\n" + (_table(["test", "feature", "lab", "model", "s.d. seed", "s.d. lab", "z"], rows)
                                 if rows else "No feature can be computed from these readings.")


def _where_md(doc):
    parts = ["## Where the gap lies", _cells_md(doc["where"]["cells"], "Flagged cells, base model"),
             _features_md(doc["where"]["features"], "Feature residuals, base model")]
    if "where_after" in doc:
        parts += [_cells_md(doc["where_after"]["cells"], "Flagged cells, best model"),
                  _features_md(doc["where_after"]["features"], "Feature residuals, best model")]
    parts.append("![heat map](figures/heatmap.png)")
    return "\n\n".join(parts)


def _testability_md(doc, cands):
    rows = []
    for name, t in doc["testability"].items():
        c = cands[name]
        st = t["sobol_total"]
        sp = t.get("simulated_power")
        rows.append((c["effect"], name, "yes" if t["testable"] else f"**no: {t['why_not']['kind']}**",
                     f"{_g(t['mde'])} ({t['mde_described']})" if t["testable"] else "–", _g(t.get("level")),
                     f"{sp['flagged']}/{sp['runs']} [{_g(sp['ci95'][0], '.0%')}, {_g(sp['ci95'][1], '.0%')}]" if sp else "–",
                     f"{t['shift_se_at_max']:.2f}", f"{t['shift_se_at_max_no_refit']:.2f}",
                     f"{_g(st['index'], '.2f')} ± {_g(st['se'], '.2f')} ({st['cells']})"))
    why = [f"- **{n}**: {t['why_not']['text']}." for n, t in doc["testability"].items() if not t["testable"]]
    return "\n\n".join(["## Testability", "A candidate enters the Holm family when it is testable at alpha / (candidates "
                        "named); a member's minimum detectable strength is then at alpha / (family size), the level "
                        "Holm's first step tests it at, with the stated power. Simulated power: packings run at the "
                        "fitted calibration with the effect at its MDE that the calibrated test flags.",
                        _table(["effect", "candidate", "testable", "min. detectable strength", "level",
                                "simulated power at the MDE", "shift at range top (s.e., after refit)",
                                "(s.e., no refit)", "Sobol total index of the strength"], rows)] + ["\n".join(why)] * bool(why))


def _which_md(doc):
    w = doc["which"]
    rows = [(r["rank"], r["effect"], r["candidate"], f"{_g(r['strength'])} ({r['described']})",
             f"[{_g(r['strength_ci95'][0])}, {_g(r['strength_ci95'][1])}] ({r['ci95_described']})", f"{r['Lambda']:.2f}", _g(r["p"]),
             _g(r["p_holm"]), "yes" if r["flagged"] else ("no (not testable)" if r["lrt_significant"] else "no"),
             f"{r['skill']:+.1f} ± {_g(r['skill_se'], '.1f')}" if "skill" in r else "–") for r in w["candidates"]]
    parts = ["## Which effect", f"Ranked by {w['ranking_by']}; flagged = boundary LRT (of Lambda / c) significant after "
             f"Holm over the testable candidates ({', '.join(w.get('family', [])) or 'none'}); p Holm – for the others.",
             _table(["rank", "effect", "candidate", "strength", "95 % interval", "Lambda", "p", "p Holm", "flagged",
                     "held-out skill vs base"], rows),
             "\n".join(f"- **{k}**: {v}" for k, v in w["verdicts"].items())]
    if w["best"]:
        g = w["best_fit"]["gap"]
        parts.append(f"Best: **{w['best']}**. After it: chi2/n = {g['chi2_per_n']:.2f}, p = {_pv(g['p'])}: "
                     + ("**a gap remains**." if g["remains"] else "no significant gap remains."))
    else:
        parts.append("No candidate is flagged: none of them explains a gap these data can show.")
    parts.append(f"Attribution: {w['attribution']['statement']}")
    if w["pairs"]:
        prow = [(" + ".join(p["pair"]), ", ".join(_g(s) for s in p["strengths"]), f"{p['Lambda_vs_best_single']:.2f}",
                 _g(p["p_holm"]), "yes" if p["flagged"] else "no") for p in w["pairs"]]
        parts += ["### Pairs (additive: m_a + m_b - m_0, no interaction, no DEM run of both)",
                  _table(["pair", "strengths", "Lambda vs better single", "p Holm", "flagged"], prow)]
    parts.append("![ranking](figures/ranking.png)")
    return "\n\n".join(parts)


def _how_far_md(doc):
    h = doc["how_far"]
    rows = []
    for ph, r in h["by_phase"].items():
        a = r.get("after", {})
        rows.append((ph, r["n"], _g(r["before"]["rmse"]), _g(a.get("rmse")), _g(r.get("rmse_ratio")),
                     _g(r["before"]["rmse_strain"]), _g(a.get("rmse_strain")), _g(r["before"]["chi2_per_n"]),
                     _g(a.get("chi2_per_n")), _g(r["before"]["coverage_95"], ".0%"), _g(a.get("coverage_95"), ".0%")))
    chosen = h.get("chosen_without")
    where = ("held-out tests: each predicted from a fit to the others, with the candidate chosen on the others alone ("
             + ", ".join(f"without {t}: {c or 'none'}" for t, c in chosen.items()) + ")") if h["held_out"] else \
        "in-sample (one test: no held-out test)"
    return "\n\n".join(["## How far the gap shrinks", f"On {where}; before = base, after = the chosen candidate. "
                        "Both on one covariance, the lab's and the packings' (no emulator variance), so that a "
                        "candidate cannot shrink its residuals by a larger variance.",
                        _table(["phase", "readings", "RMSE before (s.d.)", "after", "ratio", "RMSE before (strain)",
                                "after (strain)", "chi2/n before", "after", "95 % coverage before", "after"], rows),
                        "![coverage](figures/coverage.png)\n\n![curves](figures/curves.png)"])


def markdown(doc):
    head = ["# Sim-to-real gap diagnosis", f"Status: **{doc['status']}**.", plain_words.markdown(doc)]
    if doc["status"] == "refused":
        return "\n\n".join(head + [_inputs_md(doc), _noise_md(doc),
                                   _emulators_md(doc) if "emulators" in doc else ""]) + "\n"
    cands = {c["name"]: c for c in doc["inputs"]["candidates"]}
    summary = ["## Conclusion", "\n".join(f"- {s}" for s in doc["conclusion"])]
    return "\n\n".join(head + summary + [_inputs_md(doc), _noise_md(doc), _emulators_md(doc), _simulation_md(doc),
                                         _base_md(doc), _where_md(doc),
                               _testability_md(doc, cands), _which_md(doc), _how_far_md(doc)]) + "\n"


# ---------------------------------------------------------------- writing
PAGE = "index.html"


def write_page(out, title="gap diagnosis", md=None):
    """OUT/index.html, the report `md` as a page (default: OUT/report.md; its figures beside
    it); returns its path."""
    if md is None:
        with open(os.path.join(out, "report.md"), encoding="utf-8") as f:
            md = f.read()
    path = os.path.join(out, PAGE)
    atomic_write_text(path, html_page.markdown_page(md, title))
    return path


def _write_documents(doc, md, out, title):
    """report.json, report.md and the page index.html (atomically); figures/ made for the figures."""
    os.makedirs(os.path.join(out, "figures"), exist_ok=True)
    atomic_write_text(os.path.join(out, "report.json"), json.dumps(doc, indent=1, sort_keys=True) + "\n")
    atomic_write_text(os.path.join(out, "report.md"), md)
    write_page(out, title, md)


def write_report(result, dataset, out):
    """report.json, report.md, index.html and figures/ under `out`."""
    doc = jsonable(result.doc)
    _write_documents(doc, markdown(doc), out, "gap diagnosis")
    from rockfill.diagnosis.report import figures
    figures.write_all(result, dataset, os.path.join(out, "figures"))
    return doc


# ---------------------------------------------------------------- facts mode
def facts_markdown(doc):
    parts = ["# Diagnosis against the study's reported facts", f"Status: **{doc['status']}**."]
    i = doc.get("inputs", {})
    parts.append(f"Tests run: {', '.join(doc['tests'])}; scale {i.get('scale')}; calibration: "
                 f"{'; '.join(i.get('calibration', []))}; candidates: {'; '.join(i.get('candidates', []))}.")
    if doc["status"] != "done":
        return "\n\n".join(parts + [f"The diagnosis stopped: {doc.get('error')}"]) + "\n"
    parts.append("## Emulators (held-out check)")
    parts.append(_table(["emulator", "held-out runs", "95 % coverage"],
                        [(m, v["n_points"], _g(v["coverage_95"], ".0%")) for m, v in doc["emulators"].items()]))
    parts.append("## Which models reproduce the facts")
    direct = {e["model"]: e["facts"].get("all_lab_facts") for e in doc.get("confirmation", {}).get("models", [])}
    rows = []
    for m in doc["models"]:
        zs = ", ".join(f"{k}: {_g(v, '+.2f')}" for k, v in m["best_z"].items())
        region = "; ".join(f"{k} {_g(a, '.3g')}–{_g(b, '.3g')}" for k, (a, b) in (m["region"] or {}).items())
        rows.append((m["model"], "**yes**" if m["reproduces"] else "no", _g(m["share_reproducing"], ".0%"),
                     "yes" if m["consistent"] else "no", _g(m["share_consistent"], ".0%"),
                     "yes" if m.get("within_scatter") else "no", _g(m.get("share_within_scatter"), ".0%"),
                     m["best"].get("described", "–"), ", ".join(f"{k} = {v:.3g}" for k, v in m["best"]["calibration"].items()),
                     zs, region or "–",
                     f"{x['shown']}/{x['of']}" if (x := direct.get(m["model"])) else "–"))
    parts.append("*reproduces*: the model's mean response within 2 s.d. (fact ⊕ seed-to-seed spread) of every "
                 "quantitative lab fact; *consistent*: the same with the emulator's s.d. added (not excluded); "
                 "*within scatter*: within 2 s.d. of fact ⊕ the scatter of one specimen there, the effect's own "
                 "included (some specimens show the facts; read as normal, generous for an all-or-nothing effect); "
                 "*direct runs*: specimens run by the DEM at the model's best point that show every quantitative lab "
                 "fact (Confirmation runs, below): these verdicts are the emulator's, that count is not.")
    parts.append(_table(["model", "reproduces", "share of box", "consistent", "share", "within scatter", "share",
                         "best strength",
                         "best calibration", "z at best", "region that reproduces", "direct runs"], rows))
    feats = sorted({k for m in doc["models"] for k in m["best_features"]})
    parts.append(_table(["model"] + feats, [(m["model"],) + tuple(
        f"{_g(m['best_features'][k], '.3g')} ± {_g(m['best_spread'][k], '.2g')}" for k in feats) for m in doc["models"]]))
    parts.append("Features at each model's best point: mean ± seed-to-seed spread.")
    if doc.get("confirmation"):
        parts += _confirmation_section(doc["confirmation"])
    parts.append("## What the facts decide, and what they cannot")
    parts.append("\n".join(f"- {c}" for c in doc["conclusions"]))
    parts.append("![facts](figures/facts.png)")
    return "\n\n".join(parts) + "\n"


def _confirmation_section(c):
    """Direct runs at each model's best point: specimens showing each fact, and the runs'
    features beside the emulator's."""
    fids = sorted({f for e in c["models"] for f in e["facts"]}, key=lambda f: (f == "all_lab_facts", f))
    rows = [(e["model"], e.get("at", "–"), e["point"].get("described", "–"),
             ", ".join(f"{k} = {v:.3g}" for k, v in e["point"].get("calibration", {}).items()),
             f"{e['runs']}" + (f" ({e['failed']} failed)" if e["failed"] else ""))
            + tuple(f"{x['shown']}/{x['of']} ({x['interval_95'][0]:.0%}–{x['interval_95'][1]:.0%})"
                    + (f", {x['below']} below, {x['above']} above" if "below" in x else "")
                    if (x := e["facts"].get(f)) else "–" for f in fids) for e in c["models"]]
    feats = sorted({k for e in c["models"] for k in e.get("features", {})})
    frows = [(e["model"],) + tuple(
        f"{_g(v['runs_mean'], '.3g')} ± {_g(v['runs_sd'], '.2g')} / {_g(v['emulated'], '.3g')} ± {_g(v['scatter'], '.2g')}"
        if (v := e.get("features", {}).get(k)) else "–" for k in feats) for e in c["models"]]
    return ["## Confirmation runs",
            f"Each model run by the DEM at its best point (where its mean response reproduces the facts; its "
            f"within-scatter best if it reproduces nothing) on {c['per_packing_runs']} packings "
            f"that no design run used (seeds {c['packings'][0]}–{c['packings'][-1]}). A specimen *shows* a fact when "
            "its value is within 2 s.d. of the fact's own uncertainty (a yield also needs the curve to bend); the "
            "interval is the exact 95 % interval of the probability that one specimen does.",
            _table(["model", "at", "strength", "calibration", "runs"] + fids, rows),
            "Features of the runs (mean ± s.d. over the packings) / the emulator's mean ± one specimen's scatter:",
            _table(["model"] + feats, frows), "![confirmation](figures/confirmation.png)"]


def write_facts_report(doc, out):
    doc = jsonable(doc)
    _write_documents(doc, facts_markdown(doc), out, "facts diagnosis")
    if doc["status"] == "done":
        from rockfill.diagnosis.report import figures
        figures.facts_figure(doc, os.path.join(out, "figures", "facts.png"))
        if doc.get("confirmation"):
            figures.confirmation_figure(doc, os.path.join(out, "figures", "confirmation.png"))
    return doc
