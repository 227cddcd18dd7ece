"""The diagnosis in a few plain statements (docs/diagnosis.md, report): whether a gap remains at
the base, where it is largest, which effects it is attributed to (attribution.attribution),
which candidates these data cannot test, and how far the gap shrinks. Read off report.json's
document; nothing is computed here that the sections below it do not show."""
from rockfill.diagnosis.statistics.hypothesis_tests import at_monte_carlo_floor


def _p(p):
    """A p-value; at the Monte Carlo floor of the t reference an upper bound."""
    return f"<= {p:.3g}" if at_monte_carlo_floor(p) else f"{p:.3g}"


def _gap(doc):
    g = doc["base"]["gap"]
    return (("A gap remains at the base calibration" if g["remains"] else "No significant gap at the base calibration")
            + f" (chi2/n {g['chi2_per_n']:.2f}, p {_p(g['p'])}).")


def _where(doc):
    cells = doc["where"]["cells"]
    flagged = sorted((c for c in cells if c["flagged"]), key=lambda c: c["chi2"] / c["n"], reverse=True)
    if not flagged:
        return "Where: no test x phase x stress cell is flagged."
    # by misfit per reading, not by test order: a phase's cell pools its readings before and after a wetting
    top = ", ".join(f"{c['test']} {c['phase']} {c['band']} (signed z {c['z']:+.1f})" for c in flagged[:3])
    return f"Where: {len(flagged)} of {len(cells)} cells flagged; the largest misfit per reading: {top}."


def _untestable(doc):
    names = [f"{n} ({t['why_not']['kind']})" for n, t in doc["testability"].items() if not t["testable"]]
    return ("Not testable with these data (not evidence of absence): " + ", ".join(names) + ".") if names else ""


def _discrepancy(doc):
    d = doc["base"].get("discrepancy")
    if not d or d["share_of_gap"] is None:
        return ""
    return f"The model-discrepancy term takes {d['share_of_gap']:.0%} of the base's gap (chi2 above its d.o.f.)."


def _how_far(doc):
    if doc["which"]["best"] is None:
        return ""
    h = doc["how_far"]
    a = h["by_phase"]["all"]
    where = ("on held-out tests (the candidate chosen without each)" if h["held_out"]
             else "in-sample (one test: no held-out test)")
    return (f"How far, {where}, on the lab + packing covariance: RMSE {a['before']['rmse']:.3g} -> "
            f"{a['after']['rmse']:.3g} s.d. (ratio {_g(a['rmse_ratio'])}), {a['before']['rmse_strain']:.3g} -> "
            f"{a['after']['rmse_strain']:.3g} in strain, 95 % coverage {a['before']['coverage_95']:.0%} -> "
            f"{a['after']['coverage_95']:.0%}.")


def _g(x):
    return "–" if x is None else f"{x:.3g}"


def conclusion(doc):
    """The statements, in the order a reader asks: is there a gap, where, which, what cannot be
    said, how far."""
    lines = [_gap(doc), _discrepancy(doc), _where(doc), doc["which"]["attribution"]["statement"], _untestable(doc),
             _how_far(doc)]
    return [s for s in lines if s]
