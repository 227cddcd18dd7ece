"""The report's first section, "In plain words" (docs/diagnosis.md, report): how large the gap
is (in strain, and in mm of the lab specimen where its sidecar gives the height), where it lies,
which effect closes how much of it, and why each other candidate could not be judged or did not
help. Read off report.json's document, in words: no test statistic, p-value or new number other
than a strain times the specimen's height and the share 1 - after/before of an RMSE."""
import re

# The effects' names (docs/effects/README.md).
EFFECT_WORDS = {"E1": "water weakening of bonds", "E2": "delayed breakage by stress corrosion",
                "E3": "size-dependent Weibull grain strength", "E4": "side-wall friction",
                "E5": "rolling resistance"}


def _n(x):
    """A strain or a length to two significant digits (0.00090, 0.42, 12)."""
    return f"{x:#.2g}".rstrip(".")


def effect_name(doc, name):
    """'E1 (water weakening of bonds, weakeningLoss)'."""
    effect = next((c["effect"] for c in doc["inputs"]["candidates"] if c["name"] == name), "")
    words = EFFECT_WORDS.get(effect)
    return f"{effect} ({words}, {name})" if words else f"{effect} ({name})".strip()


def in_mm(doc, strain, first=False, test=None):
    """A strain as mm of each lab specimen whose height is given (of `test`'s only, if named; ''
    where none is); the height is named the first time."""
    tests = [t for t in doc["inputs"]["tests"] if test in (None, t["test"])]
    heights = [(t["test"], t["height_mm"]) for t in tests if t.get("height_mm")]
    if not heights:
        return ""
    if len({h for _, h in heights}) == 1 and len(heights) == len(doc["inputs"]["tests"]):
        return f"{_n(strain * heights[0][1])} mm" + (f" of the {heights[0][1]:g} mm high specimen" if first else "")
    return ", ".join(f"{_n(strain * h)} mm " + (f"of {name}'s {h:g} mm high specimen" if first else f"on {name}")
                     for name, h in heights)


def _strain_mm(doc, strain, first=False, test=None):
    mm = in_mm(doc, strain, first, test)
    return f"{_n(strain)} in strain" + (f" ({mm})" if mm else "")


def _no_height(doc):
    missing = [t["test"] for t in doc["inputs"]["tests"] if not t.get("height_mm")]
    if not missing:
        return ""
    return (" No specimen height is given in the sidecar of " + ", ".join(missing)
            + ": its misfit is in strain only.")


def share_closed(doc):
    """1 - after/before of the RMSE in strain over all readings (how_far); None without a best."""
    a = doc["how_far"]["by_phase"]["all"]
    if "after" not in a or not a["before"]["rmse_strain"]:
        return None
    return 1.0 - a["after"]["rmse_strain"] / a["before"]["rmse_strain"]


def _size(doc):
    """(a) the gap at the base, and whether the noise explains it."""
    a = doc["how_far"]["by_phase"]["all"]
    noise = ("That is more than the lab's and the packings' noise explain." if doc["base"]["gap"]["remains"]
             else "That is within what the lab's and the packings' noise explain: these data show no gap.")
    return (f"Calibrated to these readings, the base model (no candidate effect) misses them by "
            f"{_strain_mm(doc, a['before']['rmse_strain'], first=True)}, root mean square over all {a['n']} readings. "
            f"{noise}" + _no_height(doc))


def _headline(doc):
    """(c) in one sentence: which effect closes how much."""
    best, share = doc["which"]["best"], share_closed(doc)
    if best is None:
        return "None of the candidate effects explains a gap with these data." if doc["base"]["gap"]["remains"] else ""
    a = doc["how_far"]["by_phase"]["all"]
    change = f"{_n(a['before']['rmse_strain'])} before, {_n(a['after']['rmse_strain'])} after"
    if share is None or share <= 0:
        return (f"{effect_name(doc, best)} fits best but does not close it (root-mean-square misfit in strain: "
                f"{change}).")
    return (f"{effect_name(doc, best)} closes {100 * share:.0f} % of it (the share is 1 − after/before of the "
            f"root-mean-square misfit in strain: {change}).")


def _band_words(band):
    m = re.fullmatch(r"0-([\d.e+]+) kPa", band)
    if m:
        return f"below {m.group(1)} kPa"
    m = re.fullmatch(r"([\d.e+]+)-([\d.e+]+) kPa", band)
    if m:
        return f"between {m.group(1)} and {m.group(2)} kPa"
    m = re.fullmatch(r">= ([\d.e+]+) kPa", band)
    return f"at {m.group(1)} kPa and above" if m else band


def _grouped(cells):
    """Flagged cells, largest misfit per reading first, joined where test, band and side agree."""
    groups = {}
    for c in sorted(cells, key=lambda c: c["chi2"] / c["n"], reverse=True)[:3]:
        groups.setdefault((c["test"], c["band"], c["z"] > 0), []).append(c["phase"])
    return groups


def _side(more):
    return "the lab specimen is " + ("more" if more else "less") + " compressed than the model"


def _cells_in_words(flagged):
    """'in the wetting and hold readings of DU50.2 at 750 kPa and above, then in its unloading
    readings between 450 and 750 kPa; in each, the lab specimen is more compressed than the model'."""
    groups = _grouped(flagged)
    one_side = len({more for _, _, more in groups}) == 1
    tests = [test for test, _, _ in groups]
    parts = [(f"in the {' and '.join(phases)} readings of {test} " if i == 0 or tests[i - 1] != test
              else f"in its {' and '.join(phases)} readings ") + _band_words(band) + ("" if one_side else f" ({_side(more)})")
             for i, ((test, band, more), phases) in enumerate(groups.items())]
    both = f"; in {'each' if len(parts) > 1 else 'it'}, {_side(next(iter(groups))[2])}" if one_side else ""
    return ", then ".join(parts) + both


def _where(doc):
    """(b) the test, phase and stress band of the largest misfits, and the phase worst in strain."""
    flagged = [c for c in doc["where"]["cells"] if c["flagged"]]
    if not flagged:
        return "No part of the curves stands out: no test, phase and stress band misfits beyond the noise."
    phases = {k: v for k, v in doc["how_far"]["by_phase"].items() if k != "all"}
    worst = max(phases, key=lambda k: phases[k]["before"]["rmse_strain"])
    return (f"The misfit per reading is largest {_cells_in_words(flagged)}. By phase, the model misses most in the "
            f"{worst} readings: {_strain_mm(doc, phases[worst]['before']['rmse_strain'])}." + _collapse(doc))


def _collapse(doc):
    rows = [f for f in doc["where"]["features"] if f["feature"].startswith("collapse_")
            and f["lab"] is not None and f["model"] is not None]
    return "".join(f" On flooding and in the hold after it, {f['test']}'s lab specimen collapses by "
                   f"{_strain_mm(doc, f['lab'], test=f['test'])}, the base model by "
                   f"{_strain_mm(doc, f['model'], test=f['test'])}." for f in rows)


def _row(doc, name):
    return next(r for r in doc["which"]["candidates"] if r["candidate"] == name)


def _strength(doc):
    """(c) in detail: the best's strength and interval, what is left after it, and with what."""
    best = doc["which"]["best"]
    if best is None:
        return ""
    r, h, att = _row(doc, best), doc["how_far"], doc["which"]["attribution"]
    a = h["by_phase"]["all"]
    where = ("On tests it was not fitted to (each predicted from the others)" if h["held_out"]
             else "On the same readings (one test: none is held out)")
    left = ("Fitted to all readings with it, the model leaves no gap" if not doc["which"]["best_fit"]["gap"]["remains"]
            else "Fitted to all readings with it, a gap remains: it explains the gap only in part")
    together = [effect_name(doc, n) for n in att["effects"] if n != best]
    also = (" The gap is attributed to it together with " + " and ".join(together) + ".") if together else ""
    return (f"Its strength is {r['described']} (95 % interval: {r['ci95_described']}). {left}. {where}, the model "
            f"with it misses them by {_strain_mm(doc, a['after']['rmse_strain'])}.{_ratio(a.get('rmse_ratio'))}{also}")


def _ratio(ratio):
    """The RMSE ratio before/after, in s.d. of the noise."""
    if not ratio:
        return ""
    if ratio >= 1.1:
        return f" In s.d. of the noise the misfit is {ratio:.2g} times smaller (RMSE ratio before/after)."
    return f" In s.d. of the noise the misfit hardly shrinks (RMSE ratio before/after {ratio:.2f})."


def _other(doc, name):
    """(d) why one other candidate could not be judged, or that it was tested and did not help."""
    t, r, att = doc["testability"][name], _row(doc, name), doc["which"]["attribution"]
    who = f"**{effect_name(doc, name)}**"
    if not t["testable"]:
        return f"{who} could not be judged with these data ({t['why_not']['kind']}): {t['why_not']['text']}."
    if name in att.get("explained_by_best", []):
        return (f"{who} also fits better than the base on its own, but adds nothing once {doc['which']['best']} is "
                f"in: what it explains, {doc['which']['best']} explains too.")
    if r["flagged"]:
        return f"{who} fits better than the base on its own but is not attributed (see Which effect)."
    seen = f": from {t['mde_described']} on it would have been found" if t.get("mde_described") else ""
    return f"{who} was tested and does not help{seen}, and it was not."


def plain_words(doc):
    """The paragraphs of "In plain words" (a list of markdown blocks)."""
    if doc["status"] == "refused":
        return [f"The diagnosis stopped before it compared the model with the lab readings, because the emulators "
                f"(the fast stand-ins of the model it fits with) failed their check: {doc['error'].rstrip('.')}. So this "
                "report says nothing about a gap; the sections below give the inputs and the check."]
    attributed = set(doc["which"]["attribution"]["effects"])
    others = [_other(doc, c["name"]) for c in doc["inputs"]["candidates"] if c["name"] not in attributed]
    blocks = [" ".join(s for s in (_size(doc), _headline(doc)) if s), _where(doc), _strength(doc),
              "\n".join([("The other candidates:" if attributed else "The candidates:")] + [f"- {s}" for s in others])
              if others else ""]
    return [b for b in blocks if b]


def markdown(doc):
    return "\n\n".join(["## In plain words"] + plain_words(doc))
