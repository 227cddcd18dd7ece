"""The gap diagnosis pipeline (docs/diagnosis.md). Its logic runs on the analytic stand-in of
the DEM (rockfill.diagnosis.model.stand_in: same evaluator interface, seconds per diagnosis): a
hidden effect in a twin is ranked first and flagged, a null twin flags nothing, an untestable
candidate is reported as such and not mistaken for another, a failed emulator check stops the
diagnosis. The DEM evaluator (through the study runner) and the twin generator run once on a
tiny specimen. Bad inputs give errors naming the file, the row and the field."""
import json
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from rockfill.inputs import labdata
from rockfill.diagnosis.model import candidates, designs, runs, stand_in, twin
from rockfill.diagnosis.analysis import facts
from rockfill.diagnosis.data import observations
from rockfill.diagnosis import pipeline
from rockfill.diagnosis.report import writer
from rockfill.inputs.params import InputFileError

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(REPO, "scripts")
CANDIDATES = ["weakeningLoss=0.8", "corrosionRate=0.01", "sideWallFriction=0.5", "rollingCoefficient=0.5"]
TRUE_BOND = {"test.bond_strength": 5e6}
SIZES = designs.DesignSizes(base_train=10, candidate_train=18, holdout=10, replicates=5)


def space():
    return designs.Space(candidates.parse_calibrations(None), candidates.parse_candidates(CANDIDATES))


def make(folder, name, effect=None, strength=0.0, seed=101, test="DU50.2"):
    path = str(folder / f"{name}.csv")
    twin.make_twin(stand_in.synthetic_evaluator, test, path, effect=effect, strength=strength, seed=seed,
                   calibration=TRUE_BOND, noise_seed=seed)
    return path


def diagnose(paths, evaluator=stand_in.synthetic_evaluator, sizes=SIZES):
    ds = observations.load_dataset(paths)
    return ds, pipeline.diagnose(ds, space(), evaluator, pipeline.Options(sizes=sizes), log=lambda m: None,
                                 progress=False)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("diagnosis")


@pytest.fixture(scope="module")
def hidden(folder):
    return diagnose([make(folder, "e1", "weakeningLoss", 0.4)])


# ---------------------------------------------------------------- the logic, on the stand-in
def test_hidden_effect_is_ranked_first_flagged_and_located(hidden):
    ds, res = hidden
    d = res.doc
    assert d["status"] == "done" and d["base"]["gap"]["remains"]
    top = d["which"]["candidates"][0]
    assert top["candidate"] == "weakeningLoss" and top["flagged"] and d["which"]["best"] == "weakeningLoss"
    e1 = candidates.parse_candidate(CANDIDATES[0])
    lo, hi = (e1.engine_value(s) for s in top["strength_ci95"])
    assert lo - 0.05 <= 0.4 <= hi + 0.05  # the hidden value, within the interval and the grid's resolution
    assert top["ci95_described"] == f"weakeningLoss in [{lo:.3g}, {hi:.3g}]"
    flagged = {(c["phase"], c["band"]) for c in d["where"]["cells"] if c["flagged"]}
    assert ("wetting", ">= 750 kPa") in flagged and ("hold", ">= 750 kPa") in flagged
    assert not any(c["flagged"] for c in d["where"]["cells"] if c["phase"] == "loading")
    collapse = next(f for f in d["where"]["features"] if f["feature"] == "collapse_stage19")
    assert collapse["z"] > 3
    assert not d["which"]["best_fit"]["gap"]["remains"]
    assert d["how_far"]["by_phase"]["all"]["rmse_ratio"] > 3
    assert d["how_far"]["by_phase"]["wetting"]["after"]["coverage_95"] == 1.0


def test_a_second_flagged_candidate_that_adds_nothing_beside_the_best_is_not_attributed(hidden):
    """In the E1 twin the stand-in's E2 is flagged too (its creep also fits part of the collapse),
    but E1 + E2 is no better than E1 alone: the gap is attributed to E1 only, and the conclusion
    at the top of the report says so, with where and how far."""
    _, res = hidden
    w = res.doc["which"]
    others = [r["candidate"] for r in w["candidates"] if r["flagged"] and r["candidate"] != "weakeningLoss"]
    assert others  # the case this test is about
    pairs = {tuple(p["pair"]): p for p in w["pairs"]}
    for n in others:  # each flagged one is asked beside the best, and adds nothing significant
        assert ("weakeningLoss", n) in pairs and not pairs[("weakeningLoss", n)]["flagged"]
    a = w["attribution"]
    assert a["effects"] == ["weakeningLoss"] and a["explained_by_best"] == others
    assert a["statement"].startswith("Attributed to weakeningLoss.") and "adds nothing significant" in a["statement"]
    c = res.doc["conclusion"]
    assert c[0].startswith("A gap remains at the base") and c[1].startswith("Where: ")
    largest = c[1].split("per reading: ")[1].split(", ")[0]  # the flooding, where E1 acts
    assert largest.startswith("DU50.2 wetting") or largest.startswith("DU50.2 hold"), c[1]
    assert c[2] == a["statement"]
    assert any(s.startswith("Not testable with these data") and "rollingCoefficient" in s for s in c)
    ratio = res.doc["how_far"]["by_phase"]["all"]["rmse_ratio"]
    assert c[-1].startswith("How far, in-sample") and f"(ratio {ratio:.3g})" in c[-1]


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
    assert a["statement"].startswith("Attributed to E1 together with E3.") and "run both to confirm" in a["statement"]
    assert "E4 is not testable with these data" in a["statement"] and "A gap remains after E1." in a["statement"]
    # the same gain, explained: E3's pair with E1 adds nothing
    b = attribution(ranked, [_pair("E1", "E3", False, 0.5, 0.4)], False, {})
    assert b["effects"] == ["E1"] and b["explained_by_best"] == ["E3"] and "remains" not in b["statement"]
    # nothing flagged alone: nothing attributed, a flagged pair is a hint to run both
    c = attribution([_row("E1", False), _row("E3", False)], [_pair("E1", "E3", True)], False, {})
    assert c["effects"] == [] and c["joint_pairs"] == [["E1", "E3"]]
    assert c["statement"].startswith("No candidate is attributed") and "reason to run both" in c["statement"]


def test_null_twin_flags_nothing(folder):
    _, res = diagnose([make(folder, "null", seed=103)])
    d = res.doc
    assert not d["base"]["gap"]["remains"]
    assert not any(r["flagged"] for r in d["which"]["candidates"]) and d["which"]["best"] is None
    assert not any(c["flagged"] for c in d["where"]["cells"])


def test_untestable_candidate_is_reported_as_such_and_not_mistaken(folder, hidden):
    """E5 moves nothing the readings see; E4 is the same as a change of bond strength. A twin
    with E5 hidden flags nothing, and both are 'not testable', not 'absent'."""
    _, res = diagnose([make(folder, "e5", "rollingCoefficient", 0.5, seed=104)])
    for d in (res.doc, hidden[1].doc):
        for name in ("rollingCoefficient", "sideWallFriction"):
            assert not d["testability"][name]["testable"]
            assert d["which"]["verdicts"][name].startswith("not testable with these data")
        assert d["testability"]["weakeningLoss"]["testable"]
    assert not any(r["flagged"] for r in res.doc["which"]["candidates"])
    assert "not detected; testable" in res.doc["which"]["verdicts"]["weakeningLoss"]


def test_paired_design_finds_the_hidden_effect_and_records_its_pairs(folder, tmp_path):
    """With each candidate run paired with a run without the effect on the same packing, the
    hidden E1 is still ranked first and flagged; E5's emulated shift, which the stand-in's E5
    never makes, is exactly 0; the report's options say the design was paired."""
    sizes = designs.DesignSizes(base_train=10, candidate_train=18, holdout=10, replicates=5, paired=True)
    ds, res = diagnose([make(folder, "e1", "weakeningLoss", 0.4)], sizes=sizes)
    d = res.doc
    top = d["which"]["candidates"][0]
    assert top["candidate"] == "weakeningLoss" and top["flagged"] and d["inputs"]["options"]["sizes"]["paired"]
    em = res.figures["emulators"]
    assert isinstance(em.candidates["weakeningLoss"], designs.PairedCurveEmulator)
    e5 = em.candidates["rollingCoefficient"]
    assert not e5.delta.varying.any()
    U = np.array([[0.3, 0.0], [0.3, 1.0]])
    assert np.array_equal(e5.predict_mean(U)[0], e5.predict_mean(U)[1])
    assert len(em.runs["weakeningLoss"]["pair"][1]) == 18
    writer.write_report(res, ds, str(tmp_path / "rep"))
    assert "Paired design" in open(tmp_path / "rep" / "report.md").read()


def test_held_out_test_prediction(folder):
    """Two tests: the ranking is by leave-one-test-out skill and HOW FAR is on held-out tests."""
    paths = [make(folder, "h2", "weakeningLoss", 0.4, seed=105), make(folder, "h3", "weakeningLoss", 0.4, seed=106,
                                                                      test="DU50.3")]
    _, res = diagnose(paths)
    w = res.doc["which"]
    assert w["ranking_by"].startswith("held-out skill") and w["candidates"][0]["candidate"] == "weakeningLoss"
    assert w["candidates"][0]["skill"] > 2 * w["candidates"][0]["skill_se"]
    assert res.doc["how_far"]["held_out"] and res.doc["how_far"]["by_phase"]["all"]["rmse_ratio"] > 1.5


def test_failed_emulator_check_stops_the_diagnosis(folder, tmp_path):
    """Runs at the top of the bond-strength range fail (as a DEM run may): too few held-out runs
    remain to validate the emulator, and the diagnosis refuses to go on."""
    def flaky(requests):
        out = stand_in.synthetic_evaluator(requests)
        return [None if dict(r.calibration)["test.bond_strength"] > 1.5e7 else o for r, o in zip(requests, out)]
    ds, res = diagnose([make(folder, "e1", "weakeningLoss", 0.4)], flaky)
    assert res.doc["status"] == "refused" and "held-out runs: at least 10" in res.doc["error"]
    doc = writer.write_report(res, ds, str(tmp_path / "rep"))
    assert doc["status"] == "refused" and "stopped" in open(tmp_path / "rep" / "report.md").read()


def test_report_files_and_cli(folder, hidden, tmp_path):  # hidden: makes e1.csv
    out = tmp_path / "cli"
    r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "diagnose.py"), "--stand-in",
                        str(folder / "e1.csv"), "--out", str(out), "--train-candidate", "18", "--quiet",
                        *sum((["--candidate", c] for c in CANDIDATES[:2]), [])],
                       capture_output=True, text=True, timeout=240)
    assert r.returncode == 0, r.stderr
    doc = json.load(open(out / "report.json"))
    assert doc["format"] == "rockfill-diagnosis/1" and doc["which"]["best"] == "weakeningLoss"
    md = open(out / "report.md").read()
    assert "# Sim-to-real gap diagnosis" in md and "| interpolates |" in md
    assert "## Conclusion\n\n- A gap remains at the base" in md and "Attribution: Attributed to weakeningLoss" in md
    assert doc["noise"]["dof"] == 4.0 and "Student t with 4 d.o.f." in md  # 5 replicates (the default)
    for name, v in doc["emulators"].items():  # per input of each emulator, the increments it interpolates in
        assert len(v["interpolating"]) == (1 if name == "base" else 2)
    assert "<table" in open(out / "report.html").read()
    for f in ("curves", "heatmap", "ranking", "emulator_check", "coverage"):
        assert os.path.getsize(out / "figures" / f"{f}.png") > 1000
    assert not [f for f in os.listdir(out) if f.startswith(".tmp-")]


def test_facts_mode_says_which_candidates_reproduce_the_facts_and_what_it_cannot_evaluate(tmp_path):
    """The stand-in's base collapses too little on flooding; E1 (weakening) can reproduce the
    collapse and the bend together, E5 (moves nothing) cannot."""
    opts = pipeline.Options(sizes=designs.DesignSizes(base_train=10, candidate_train=14, holdout=10, replicates=3))
    sp = designs.Space(candidates.parse_calibrations(None),
                         candidates.parse_candidates(["weakeningLoss=0.8", "rollingCoefficient=0.5"]))
    doc = facts.diagnose_facts(labdata.load_facts(), ["DU50.2"], sp, stand_in.synthetic_evaluator, opts, lambda m: None,
                               confirm_runs=4)
    assert doc["status"] == "done"
    assert {m["model"]: m["reproduces"] for m in doc["models"]} == {"base": False, "weakeningLoss": True,
                                                                    "rollingCoefficient": False}
    e1 = next(m for m in doc["models"] if m["model"] == "weakeningLoss")
    assert all(abs(z) <= facts.Z_OK for z in e1["best_z"].values()) and 0 < e1["region"]["weakeningLoss"][0] < 1
    for m in doc["models"]:  # one specimen scatters at least as much as the seed spread says
        assert m["share_within_scatter"] >= m["share_reproducing"] and (m["within_scatter"] or not m["reproduces"])
        assert all(m["within_scatter_best"]["scatter"][n] >= m["best_spread"][n] for n in doc["features"])
    assert set(doc["facts_evaluated"]) == {"DU50.2.collapse_on_flooding", "DU50.2.clastic_yield", "broken_bonds_at_1MPa"}
    assert "DU50.3" in doc["facts_not_evaluated"]["compressibility_order"]
    assert "flooded" in doc["facts_not_evaluated"]["DU50.3.no_swelling_on_flooding"] or \
        "DU50.3" in doc["facts_not_evaluated"]["DU50.3.no_swelling_on_flooding"]
    assert any("not evaluated" in c for c in doc["conclusions"])
    # run directly at its best point on packings the design never used, E1 shows the collapse in
    # single specimens and the base in none; what the runs give is what the emulator predicted there
    conf = {e["model"]: e for e in doc["confirmation"]["models"]}
    assert doc["confirmation"]["packings"] == [1001, 1002, 1003, 1004]
    collapse = "DU50.2.collapse_on_flooding"
    assert conf["base"]["facts"][collapse]["shown"] == 0 and conf["weakeningLoss"]["facts"][collapse]["shown"] >= 3
    assert conf["base"]["facts"][collapse]["below"] == 4 and conf["base"]["facts"][collapse]["above"] == 0
    assert conf["weakeningLoss"]["facts"]["all_lab_facts"]["of"] == 4
    for e in conf.values():
        f = e["features"]["DU50.2.collapse_stage19"]
        assert abs(f["runs_mean"] - f["emulated"]) <= 3 * math.hypot(f["emulated_sd"], f["scatter"] / 2)
    assert any(c.startswith("Direct DEM runs at each model's best point") and "on 4 packings" in c for c in doc["conclusions"])
    writer.write_facts_report(doc, str(tmp_path))
    md = open(tmp_path / "report.md").read()
    assert "reproduce" in md and "## Confirmation runs" in md
    assert re.search(r"\| weakeningLoss \| \*\*yes\*\* \|.* \| 4/4 \|\n", md)  # beside the emulated verdict
    for f in ("facts", "confirmation"):
        assert os.path.getsize(tmp_path / "figures" / f"{f}.png") > 1000


def test_an_order_fact_is_stated_for_every_model_at_its_best_point():
    """The compressibility order (DU50.3 > DU50.2 > DU50.1) is a sign check: the conclusions say
    for which models it holds at the best point, with the base's values and their seed spread."""
    order = labdata.facts_by_id(labdata.load_facts())["compressibility_order"]
    names = [f"{t}.Cc_eps" for t in order["value"]]

    def model(name, values, holds, share, within):
        return {"model": name, "best_order_holds": {order["id"]: holds}, "share_order_holds": {order["id"]: share},
                "share_order_holds_within_scatter": {order["id"]: within},
                "best_features": dict(zip(names, values)), "best_spread": dict.fromkeys(names, 2e-4)}
    doc = {"facts_evaluated": [order["id"]], "fact_targets": {order["id"]: names},
           "models": [model("base", [4.8e-4, 4.9e-4, 5.0e-4], False, 0.0, None),
                      model("corrosionRate", [6e-4, 5e-4, 4e-4], True, 0.25, 0.5)]}
    (line,) = facts._order_statements(doc, [order])
    assert line.startswith("compressibility_order (DU50.3 > DU50.2 > DU50.1")
    assert "holds for corrosionRate, not for base" in line and "DU50.3.Cc_eps 0.00048 ± 0.0002" in line
    assert line.endswith("where the mean holds it: base 0%; corrosionRate 25% (50% of its within-scatter region).")


def test_confirmation_runs_that_contradict_the_emulator_are_said_to():
    """A model the emulator has reproducing the facts, whose direct runs show them in no specimen,
    is named as not borne out, and a feature whose runs' mean is many s.d. from the emulated one
    is named; agreement within the emulator's s.d. is not."""
    def entry(model, shown, runs_mean):
        feat = {"runs_mean": runs_mean, "emulated": 3e-4, "emulated_sd": 5e-5, "scatter": 2e-4}
        return {"model": model, "runs": 8, "facts": {"all_lab_facts": {"shown": shown, "of": 8,
                                                                       "interval_95": [0.0, 0.37]},
                                                     "DU50.2.collapse_on_flooding": {
                                                         "shown": shown, "of": 8, "interval_95": [0.0, 0.37],
                                                         "below": 8 - shown if model != "weakeningLoss" else 5,
                                                         "above": 3 if model == "weakeningLoss" else 0}},
                "features": {"DU50.2.collapse_stage19": feat}}
    doc = {"models": [{"model": "base", "reproduces": False}, {"model": "weakeningLoss", "reproduces": True},
                      {"model": "weibullModulus", "reproduces": True}],
           "fact_targets": {"DU50.2.collapse_on_flooding": ["DU50.2.collapse_stage19"]},
           "fact_values": {"DU50.2.collapse_on_flooding": {"value": 5.4e-4, "sigma": 1e-4, "relation": "eq"}},
           "confirmation": {"per_packing_runs": 8, "packings": list(range(1001, 1009)),
                            "models": [entry("base", 0, 3.5e-4), entry("weakeningLoss", 0, 35e-4),
                                       entry("weibullModulus", 3, 3.2e-4)]}}
    # many s.d. off but by less than the fact's s.d.: not a difference that matters
    doc["confirmation"]["models"][2]["features"]["DU50.2.collapse_stage19"].update(
        emulated=3.9e-4, emulated_sd=1e-6, scatter=1e-6)
    assert facts.not_borne_out(doc) == ["weakeningLoss"]
    first, straddle, unborne, off = facts._confirmation_statements(doc, [])
    assert straddle.endswith("weakeningLoss DU50.2.collapse_on_flooding (5 below, 0 within, 3 above).")
    assert "base 0 of 8 (0%-37%); weakeningLoss 0 of 8" in first
    assert unborne.startswith("Not borne out by the direct runs: weakeningLoss (")
    assert off.endswith("wrong at that point: weakeningLoss DU50.2.collapse_stage19 (runs 0.0035, emulated 0.0003).")


def test_the_order_fact_over_the_box_and_in_single_specimens_on_the_stand_in():
    """The stand-in's compression index grows as the suction falls (DU50.3 > DU50.2 > DU50.1 by
    construction): the order holds over the whole box, and in every confirmation specimen."""
    opts = pipeline.Options(sizes=designs.DesignSizes(base_train=10, candidate_train=14, holdout=10, replicates=3))
    sp = designs.Space(candidates.parse_calibrations(None), candidates.parse_candidates(["weakeningLoss=0.8"]))
    doc = facts.diagnose_facts(labdata.load_facts(), ["DU50.1", "DU50.2", "DU50.3"], sp, stand_in.synthetic_evaluator,
                               opts, lambda m: None, confirm_runs=3)
    assert "compressibility_order" in doc["facts_evaluated"]
    for m in doc["models"]:
        assert m["share_order_holds"]["compressibility_order"] == 1.0
    for e in doc["confirmation"]["models"]:
        assert e["facts"]["compressibility_order"] == {"shown": 3, "of": 3,
                                                       "interval_95": [pytest.approx(0.025 ** (1 / 3)), 1.0]}
    assert "compressibility_order in single specimens (the same packing run in every test): base 3/3, " \
        "weakeningLoss 3/3." in doc["conclusions"]


# ---------------------------------------------------------------- twins, readings, protocols
def test_twin_is_a_lab_table_and_its_truth_is_apart(folder):
    path = make(folder, "t", "corrosionRate", 5e-3, seed=107)
    frame, meta = labdata.load_lab(path)
    assert meta["uncertainty_of"] == "eps_v" and meta["rows"] == len(frame) == 29
    sidecar = open(path[:-4] + ".json").read()
    assert "corrosion" not in sidecar and "E2" not in sidecar
    truth = json.load(open(path[:-4] + ".truth.json"))
    assert truth["hidden_effect"] == "corrosionRate" and truth["hidden_strength"] == 5e-3 and truth["twin_seed"] == 107
    noise = frame["eps_v"].to_numpy() - np.array(truth["clean_eps_v"])
    assert np.std(noise[1:]) == pytest.approx(1e-4, rel=0.5) and noise[0] == 0.0
    assert list(frame["time_in_stage_h"][frame["stage"] == 20]) == [1.0, 6.0, 24.0, 120.0]


def test_sub_protocol_cuts_stages_at_their_readings():
    protocol = {"format": "rockfill-protocol/1", "name": "x", "initial": {"relative_humidity": 0.5, "stress": 5e3},
                "stages": [{"phase": "loading", "stress": 1e5, "hours": 24}, {"phase": "hold", "hours": 10},
                           {"phase": "loading", "stress": 2e5, "hours": 24}]}
    run, rows = runs.sub_protocol(protocol, [(0, 0.0), (1, 24.0), (2, 1.0), (2, 4.0)])
    assert [(s["phase"], s.get("hours")) for s in run["stages"]] == [("loading", 24.0), ("hold", 1.0), ("hold", 3.0),
                                                                     ("hold", 6.0)]
    assert rows == [0, 1, 2, 3]  # the last stage (not read) is not run


def test_void_ratio_table_is_converted_to_strain(folder, tmp_path):
    src = folder / "e1.csv"
    text = open(src).read()
    (tmp_path / "v.csv").write_text(text)
    meta = json.load(open(str(src)[:-4] + ".json"))
    meta["uncertainty_of"] = "e"
    (tmp_path / "v.json").write_text(json.dumps(meta))
    t = observations.load_test(str(tmp_path / "v.csv"))
    ref = observations.load_test(str(src))
    np.testing.assert_allclose(t.value, ref.value, atol=1e-12)
    e0 = labdata.load_lab(str(src))[0]["e"].iloc[0]
    np.testing.assert_allclose(t.sigma, 1e-4 / (1 + e0))
    (tmp_path / "v.csv").write_text("\n".join(l for l in text.splitlines() if ",seating," not in l) + "\n")
    with pytest.raises(InputFileError, match=r"v.csv: row 1: stage: .*seating reading"):
        observations.load_test(str(tmp_path / "v.csv"))


# ---------------------------------------------------------------- bad inputs
def _mutated(folder, tmp_path, change):
    text = open(folder / "e1.csv").read().splitlines()
    header, rows = text[0].split(","), [r.split(",") for r in text[1:]]
    header, rows = change(header, rows)
    (tmp_path / "bad.csv").write_text("\n".join(",".join(r) for r in [header] + rows) + "\n")
    (tmp_path / "bad.json").write_text(open(folder / "e1.json").read())
    return str(tmp_path / "bad.csv")


def _set(row_index, column, value):
    def change(header, rows):
        rows[row_index][header.index(column)] = value
        return header, rows
    return change


def _drop(column):
    def change(header, rows):
        i = header.index(column)
        return header[:i] + header[i + 1:], [r[:i] + r[i + 1:] for r in rows]
    return change


@pytest.mark.parametrize("change, match", [
    (_drop("sigma_e"), r"header: sigma_e: missing column"),
    (_drop("time_in_stage_h"), r"header: time_in_stage_h: missing column"),
    (_set(3, "phase", "squeezing"), r"row 4: phase: 'squeezing': unknown phase label"),
    (_set(4, "sigma_v_kPa", "150.0"), r"row 5: sigma_v_kPa: 150.0 after 300.0: sigma_v decreases within a loading"),
    (_set(2, "sigma_e", "0"), r"row 3: sigma_e: 0.0: an uncertainty \(1 s.d.\) must be > 0"),
    (_set(2, "sigma_e", "-1e-4"), r"row 3: sigma_e: -0.0001: an uncertainty"),
    (_set(5, "test", "DU99.9"), r"row 6: test: 'DU99.9': no protocol for this test"),
])
def test_bad_tables_name_file_row_and_field(folder, tmp_path, change, match):
    path = _mutated(folder, tmp_path, change)
    with pytest.raises(InputFileError, match=f"^{re.escape(path)}: {match}"):
        observations.load_dataset([path])


def test_dataset_for_an_undefined_test_and_a_test_given_twice(folder, tmp_path):
    path = _mutated(folder, tmp_path, lambda h, r: (h, r))
    meta = json.load(open(tmp_path / "bad.json"))
    (tmp_path / "bad.json").write_text(json.dumps(dict(meta, test="DU77")))
    with pytest.raises(InputFileError, match=r"bad.json: sidecar: test: 'DU77': no protocol for this test"):
        observations.load_dataset([path])
    with pytest.raises(InputFileError, match=r"e1.csv: sidecar: test: DU50.2 is also given by .*e1.csv"):
        observations.load_dataset([str(folder / "e1.csv")] * 2)


@pytest.mark.parametrize("spec, match", [
    ("weakening=0.5", r"unknown candidate 'weakening'"),
    ("weakeningSuction=1e6", r"weakeningSuction shapes an effect but does not switch it on"),
    ("weakeningLoss=0.2:0.5", r"the range must start at 0"),
    ("weakeningLoss=abc", r"'abc' is not a number"),
    ("sideWallFriction=-1", r"the upper end must be > 0"),
    ("weibullModulus=0", r"give the smallest modulus"),
    ("weakeningLoss=1", r"outside the engine's range: E1 weakeningLoss = 1: allowed range is \[0, 1\)"),
])
def test_bad_candidates_are_named(spec, match):
    with pytest.raises(InputFileError, match=match):
        candidates.parse_candidate(spec)


def test_e1_strength_is_the_decades_of_flooded_bond_strength_lost():
    """s = -log10(1 - a): the flooded strength log10(sigma_c (1 - a)) = log10 sigma_c - s is linear in
    the unit inputs (bond strength on a log scale), and the engine gets back the value a."""
    c = candidates.parse_candidate("weakeningLoss=0.95")
    assert c.hi == pytest.approx(-math.log10(0.05))
    for a in (0.0, 0.3, 0.8, 0.95):
        assert c.engine_value(c.strength_of(a)) == pytest.approx(a, abs=1e-12)
    calib = candidates.parse_calibration("test.bond_strength=2e6:3e7:log")
    space = designs.Space([calib], [c])
    for ub, us in ((0.2, 0.1), (0.7, 0.5), (0.9, 0.95)):
        _, effects = space.request_inputs(np.array([ub]), {"weakeningLoss": us})
        wet = calib.from_unit(ub) * (1 - dict(effects)["weakeningLoss"])
        assert math.log10(wet) == pytest.approx(math.log10(calib.from_unit(ub)) - us * c.hi, abs=1e-12)
    # a uniform design puts 69 % of its runs above a = 0.6 (37 % if it were uniform in a)
    assert 1 - c.strength_of(0.6) / c.hi == pytest.approx(0.694, abs=1e-3)
    assert c.describe_strength(c.strength_of(0.8)) == "weakeningLoss = 0.8"
    assert "strength -log10(1 - a) in [0, 1.3]" in c.describe_range()
    e2 = candidates.parse_candidate("corrosionRate=0.01")  # the others: strength = value
    assert e2.hi == 0.01 and e2.engine_value(0.004) == 0.004


def test_bad_calibration_and_cli_exit_status(folder):
    with pytest.raises(InputFileError, match=r"'grains.count' is not a test parameter"):
        candidates.parse_calibration("grains.count=10:20")
    with pytest.raises(InputFileError, match=r"need LO < HI"):
        candidates.parse_calibration("test.friction=0.7:0.3")
    r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "diagnose.py"), "--stand-in", str(folder / "e1.csv"),
                        "--candidate", "frobnication=1"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "unknown candidate 'frobnication'" in r.stderr
    for args, message in ((["--facts", "data/lab/study_facts.json", "--confirm", "-1"], "--confirm = -1: must be >= 0"),
                          ([str(folder / "e1.csv"), "--confirm", "3"], "--confirm applies to --facts only")):
        r = subprocess.run([sys.executable, os.path.join(SCRIPTS, "diagnose.py"), "--stand-in"] + args,
                           capture_output=True, text=True, timeout=60, cwd=REPO)
        assert r.returncode == 2 and message in r.stderr, r.stderr


def test_empty_lab_table_is_refused():
    with pytest.raises(InputFileError, match=r"DU50.2.csv: no readings"):
        observations.load_dataset([os.path.join(REPO, "data", "lab", "DU50.2.csv")])


# ---------------------------------------------------------------- the DEM, tiny
TINY_POINTS = ((0, 0.0), (1, 24.0), (2, 24.0))


def test_dem_evaluator_runs_through_the_study_runner_and_resumes(tmp_path):
    ev = runs.DEMEvaluator(str(tmp_path / "cache"), scale=0.02, max_stage_steps=3000, workers=1, progress=False,
                           log=lambda m: None)
    reqs = [runs.RunRequest("DU50.1", TINY_POINTS, (("test.bond_strength", 1e7),), (), 1),
            runs.RunRequest("DU50.1", TINY_POINTS, (("test.bond_strength", 1e7),), (("weakeningLoss", 0.5),), 1)]
    first = ev(reqs)
    assert ev.runs_done == 2 and all(r is not None for r in first)
    assert first[0]["eps_v"][0] == 0.0 and np.all(np.isfinite(first[0]["eps_v"]))
    again = ev(reqs)
    assert ev.runs_done == 2  # nothing ran again: both read back from the cache
    np.testing.assert_array_equal(again[1]["eps_v"], first[1]["eps_v"])
    path = str(tmp_path / "twin.csv")
    truth = twin.make_twin(ev, "DU50.1", path, seed=1, calibration={"test.bond_strength": 1e7}, last_stage=2)
    assert ev.runs_done == 2  # the twin's run is the first request's run
    assert labdata.load_lab(path)[1]["rows"] == 3 and truth["hidden_effect"] is None


def test_an_untestable_candidate_whose_emulator_interpolates_says_where(folder):
    ds = observations.load_dataset([make(folder, "null_readings", seed=103)])
    t = ds.tests[0]
    wet = t.phase.index("wetting")  # 0-based: the increment of the wetting reading
    assert pipeline._readings(ds, [wet, wet + 1]) == f"DU50.2 readings {wet + 1} (wetting), {wet + 2} (hold)"
    assert pipeline._readings(ds, []) == ""
    c = space().candidate("weakeningLoss")
    row = {"flagged": False, "lrt_significant": False}
    said = pipeline.verdict(row, {"testable": False, "interpolated_in_strength": "DU50.2 readings 20 (wetting)"}, c)
    assert said.startswith("not testable with these data") and "interpolates in the strength at DU50.2 readings 20" in said
    assert "interpolates" not in pipeline.verdict(row, {"testable": False, "interpolated_in_strength": ""}, c)
