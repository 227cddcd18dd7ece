"""Attribution of a gap to candidate effects (rockfill.diagnosis.analysis.attribution, docs/diagnosis.md)."""


def _row(name, flagged, lam=10.0):
    return {"candidate": name, "flagged": flagged, "Lambda": lam}


def _pair(a, b, flagged, lam=8.0, p=0.01):
    return {"pair": [a, b], "flagged": flagged, "Lambda_vs_best_single": lam, "p_holm": p}


def test_attribution_names_the_best_and_only_the_testable_partners_a_flagged_pair_needs():
    from rockfill.diagnosis.analysis.attribution import attribution
    ranked = [_row("E1", True), _row("E3", True), _row("E2", False), _row("E4", False)]
    pairs = [_pair("E1", "E3", True), _pair("E1", "E2", False, 0.3, 0.6), _pair("E1", "E4", True)]
    a = attribution(ranked, pairs, True, {"E1": True, "E2": True, "E3": True, "E4": False})
    assert a["effects"] == ["E1", "E3"] and a["explained_by_best"] == [] and a["joint_pairs"] == [["E1", "E3"]]
    assert a["statement"].startswith("Attributed to E1 together with E3, partially: a gap remains after it.") and a["partial"]
    assert "run both to confirm" in a["statement"] and "E4 is not testable with these data" in a["statement"]
    # the same gain, explained: E3's pair with E1 adds nothing
    b = attribution(ranked, [_pair("E1", "E3", False, 0.5, 0.4)], False, {})
    assert b["effects"] == ["E1"] and b["explained_by_best"] == ["E3"] and "remains" not in b["statement"]
    # nothing flagged alone: nothing attributed, a flagged pair is a hint to run both
    c = attribution([_row("E1", False), _row("E3", False)], [_pair("E1", "E3", True)], False, {})
    assert c["effects"] == [] and c["joint_pairs"] == [["E1", "E3"]]
    assert c["statement"].startswith("No candidate is attributed") and "reason to run both" in c["statement"]
