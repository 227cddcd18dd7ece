"""The gap diagnosis pipeline (docs/diagnosis.md). Its logic runs on the analytic stand-in of
the DEM (rockfill.diagnosis.model.stand_in: same evaluator interface, seconds per diagnosis): a
hidden effect in a twin is ranked first and flagged, a null twin flags nothing, an untestable
candidate is reported as such and not mistaken for another, a failed emulator check stops the
diagnosis. Bad inputs give errors naming the file, the row and the field (the model runs, the
twins, the facts mode, attribution and candidates have their own test_diagnosis_*.py)."""
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest

from rockfill.inputs import labdata
from rockfill.diagnosis.model import candidates, designs, stand_in, twin
from rockfill.diagnosis.data import observations
from rockfill.diagnosis import pipeline
from rockfill.diagnosis.report import writer
from rockfill.inputs.params import InputFileError

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPTS = os.path.join(REPO, "scripts")
CANDIDATES = ["weakeningLoss=0.8", "corrosionRate=0.01", "sideWallFriction=0.5", "rollingCoefficient=0.5"]
TRUE_BOND = {"test.bond_strength": 5e6}
SIZES = designs.DesignSizes(base_train=10, candidate_train=18, holdout=10, replicates=5, paired=False)


def space():
    return designs.Space(candidates.parse_calibrations([stand_in.CALIBRATION]), candidates.parse_candidates(CANDIDATES))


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


def test_holm_runs_over_the_testable_candidates_at_the_level_their_power_is_stated(hidden):
    d = hidden[1].doc
    rows = {r["candidate"]: r for r in d["which"]["candidates"]}
    family = d["which"]["family"]
    assert family and set(family) == {n for n, t in d["testability"].items() if t["testable"]}
    for n, r in rows.items():
        assert (r["p_holm"] is None) == (n not in family) and r["in_family"] == (n in family)
        lo, hi = r["strength_ci95"]
        assert lo - 1e-12 <= r["strength"] <= hi + 1e-12  # the estimate inside its own interval
    first = min(family, key=lambda n: rows[n]["p"])
    assert rows[first]["p_holm"] == pytest.approx(min(1.0, len(family) * rows[first]["p"]))
    for n in family:
        t = d["testability"][n]
        assert t["level"] == pytest.approx(0.05 / len(family)) and t["screened_at"] == pytest.approx(0.05 / 4)
        assert t["simulated_power"]["runs"] == 5 and t["simulated_power"]["seeds"][0] > simulation_seed0()
    for n, t in d["testability"].items():
        assert t["testable"] or t["why_not"]["kind"] in ("emulator-limited", "confounded with the calibration",
                                                         "below the packing noise")


def simulation_seed0():
    from rockfill.diagnosis.analysis.simulation import POWER_SEED0
    return POWER_SEED0


def test_null_is_simulated_at_the_fitted_calibration_and_the_noise_model_taken_there(hidden):
    d = hidden[1].doc
    sim = d["simulation"]
    assert sim["seeds"] == list(range(5001, 5013)) and len(sim["chi2"]) == 12
    assert d["noise_at_fit"]["seeds"] == sim["seeds"] and d["noise_at_fit"]["taken"].startswith("fresh packings")
    fitted_u = d["base"]["u"][0]
    assert abs(sim["u"][0] - fitted_u) <= 0.1  # snapped near the (refitted) base
    assert all(c >= 1.0 for c in sim["lambda_scale"].values()) and d["base"]["gap"]["scale"] >= 1.0
    e1 = next(r for r in d["which"]["candidates"] if r["candidate"] == "weakeningLoss")
    assert e1["p"] >= e1["p_nominal"]  # calibrated p-values never smaller


def test_discrepancy_term_takes_part_of_the_gap_and_says_how_much(folder):
    ds = observations.load_dataset([make(folder, "e1", "weakeningLoss", 0.4)])
    opts = pipeline.Options(sizes=SIZES, null_runs=0, discrepancy_cv=0.3, discrepancy_floor=2e-4)
    prepared = pipeline.prepare(ds, space(), stand_in.synthetic_evaluator, opts, log=lambda m: None)
    d = pipeline.diagnose(ds, space(), stand_in.synthetic_evaluator, opts, log=lambda m: None, progress=False,
                          prepared=prepared).doc
    disc = d["base"]["discrepancy"]
    assert disc["chi2_with"] < disc["chi2_without"] and 0 < disc["share_of_gap"] <= 1
    assert any("model-discrepancy term takes" in line for line in d["conclusion"]) and "simulation" not in d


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
    h = res.doc["how_far"]
    # each test predicted with the candidate chosen on the other alone: DU50.3 starts flooded, so E1
    # (weaker bonds when wet) is the bond strength there and nothing is chosen on it; DU50.2's wetting
    # chooses E1, which then predicts DU50.3's loading better than the base fitted to DU50.2
    assert h["held_out"] and h["chosen_without"] == {"DU50.2": None, "DU50.3": "weakeningLoss"}
    assert h["by_phase"]["loading"]["rmse_ratio"] > 1.4 and h["by_phase"]["wetting"]["rmse_ratio"] == 1.0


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
    assert doc["noise"]["dof"] == 7.0 and "Student t with 7 d.o.f." in md  # 8 replicates (the default)
    assert doc["noise_at_fit"]["dof"] == 11.0 and "Student t with 11 d.o.f." in md  # 12 null runs at the fit
    assert "## Null calibrated by simulation" in md and "| simulated power at the MDE |" in md
    for name, v in doc["emulators"].items():  # per input of each emulator, the increments it interpolates in
        assert len(v["interpolating"]) == (1 if name == "base" else 2)
    assert "<table>" in open(out / "index.html").read() and "<h2>In plain words</h2>" in open(out / "index.html").read()
    for f in ("curves", "heatmap", "ranking", "emulator_check", "coverage"):
        assert os.path.getsize(out / "figures" / f"{f}.png") > 1000
    assert not [f for f in os.listdir(out) if f.startswith(".tmp-")]


# ---------------------------------------------------------------- readings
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


def test_not_testable_says_why_confounded_below_noise_or_where_the_emulator_interpolates(folder):
    from rockfill.diagnosis.analysis.attribution import why_not_testable
    ds = observations.load_dataset([make(folder, "null_readings", seed=103)])
    t = ds.tests[0]
    wet = t.phase.index("wetting")  # 0-based: the increment of the wetting reading
    assert pipeline.describe_readings(ds, [wet, wet + 1]) == f"DU50.2 readings {wet + 1} (wetting), {wet + 2} (hold)"
    assert pipeline.describe_readings(ds, []) == ""
    c = space().candidate("weakeningLoss")
    row = {"flagged": False, "lrt_significant": False}
    confounded = why_not_testable({"shift_se_at_max_no_refit": 6.0, "shift_se_at_max": 0.4}, 2.9)
    hidden = why_not_testable({"shift_se_at_max_no_refit": 1.2, "shift_se_at_max": 0.4}, 2.9)
    interp = why_not_testable({"shift_se_at_max_no_refit": 1.2, "shift_se_at_max": 0.4}, 2.9,
                              "DU50.2 readings 20 (wetting)")
    assert confounded["kind"] == "confounded with the calibration" and "leaves 0.4" in confounded["text"]
    assert hidden["kind"] == "below the packing noise" and "1.2 standard errors" in hidden["text"]
    assert "interpolates" not in hidden["text"] and "interpolates in the strength at DU50.2 readings 20" in interp["text"]
    said = pipeline.verdict(row, {"testable": False, "why_not": confounded}, c)
    assert said.startswith("not testable with these data (confounded with the calibration)")
