"""The pre-registered validation's plan and its scoring (docs/diagnosis.md, validation): a plan
file is checked twin by twin, its twins are scored by their kind's rule, and the rates carry
exact 95 % intervals. The plan generator reads a pilot's MDEs only."""
import json
import os
import subprocess
import sys

import pytest

from rockfill.diagnosis.analysis import validation
from rockfill.inputs.params import InputFileError

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _doc(flagged=(), partial=False, rank1=None):
    rows = [{"candidate": n, "flagged": True} for n in flagged] + [{"candidate": "rollingCoefficient", "flagged": False}]
    return {"status": "done", "which": {"candidates": rows, "best": flagged[0] if flagged else None,
                                        "attribution": {"effects": list(flagged), "partial": partial}},
            "base": {"gap": {"remains": True}}, "testability": {}}


def _twin(kind, hidden=None, multiple=None):
    return {"name": "t", "kind": kind, "hidden": hidden, "effects": {}, "test": "DU50.2", "seed": 8101, "scale": 0.1,
            "mde_multiple": multiple}


def test_each_kind_is_scored_by_its_rule():
    assert validation.plan_outcome(_doc(["weakeningLoss"]), _twin("candidate", "weakeningLoss", 1.5))["correct"]
    assert not validation.plan_outcome(_doc(["corrosionRate"]), _twin("candidate", "weakeningLoss", 1.5))["correct"]
    assert validation.plan_outcome(_doc(), _twin("null"))["correct"]
    assert not validation.plan_outcome(_doc(["weakeningLoss"]), _twin("null"))["correct"]
    mis = _twin("misspecified")
    assert validation.plan_outcome(_doc(), mis)["correct"]
    assert validation.plan_outcome(_doc(["weakeningLoss"], partial=True), mis)["correct"]
    assert not validation.plan_outcome(_doc(["weakeningLoss"], partial=False), mis)["correct"]


def test_scores_count_twins_above_the_mde_with_exact_intervals():
    rows = [dict(validation.plan_outcome(_doc(["weakeningLoss"] if ok else []), _twin("candidate", "weakeningLoss", m)),
                 rmse_ratio=2.0) for m, ok in ((0.5, False), (1.25, True), (1.5, True), (2.0, False))]
    rows += [validation.plan_outcome(_doc(), _twin("null")) for _ in range(9)]
    rows += [validation.plan_outcome(_doc(["corrosionRate"]), _twin("null"))]
    s = validation.plan_scores(rows, ["weakeningLoss", "corrosionRate"])
    e1 = s["candidates"]["weakeningLoss"]
    assert (e1["above_mde"]["k"], e1["above_mde"]["n"], e1["all"]["k"], e1["all"]["n"]) == (2, 3, 2, 4)
    assert e1["above_mde"]["ci95"][0] < 2 / 3 < e1["above_mde"]["ci95"][1]
    nulls = s["null_false_flags"]
    assert (nulls["k"], nulls["n"]) == (1, 10) and nulls["ci95"][1] == pytest.approx(0.445, abs=0.002)
    assert s["candidates"]["corrosionRate"]["all"]["n"] == 0


def test_a_bad_plan_names_the_twin_and_the_field(tmp_path):
    good = {"format": validation.PLAN_FORMAT, "twins": [{"name": "a", "kind": "null", "test": "DU50.2", "scale": 0.1,
                                                         "seed": 8101, "effects": {}, "calibration": {}}]}
    path = tmp_path / "plan.json"
    path.write_text(json.dumps(good))
    assert validation.load_plan(str(path))["twins"][0]["name"] == "a"
    for change, match in ((lambda p: p["twins"][0].pop("seed"), "twin 1: seed: missing"),
                          (lambda p: p["twins"][0].update(kind="maybe"), "twin 1: kind: 'maybe'"),
                          (lambda p: p["twins"][0].update(hidden="weakeningLoss"), "twin 1: hidden"),
                          (lambda p: p["twins"].append(dict(p["twins"][0])), "twin 2: name: 'a' is given twice"),
                          (lambda p: p["twins"][0].update(tests=["DU50.1", "DU50.2"], seeds=[1]),
                           "twin 1: tests and seeds: 2 tests, 1 seeds"),
                          (lambda p: p.update(format="x"), "format")):
        bad = json.loads(json.dumps(good))
        change(bad)
        path.write_text(json.dumps(bad))
        with pytest.raises(InputFileError, match=match):
            validation.load_plan(str(path))


def test_plan_generator_reads_the_pilot_mdes(tmp_path):
    pilot = {"inputs": {"candidates": [{"name": "weakeningLoss"}, {"name": "corrosionRate"}]},
             "testability": {"weakeningLoss": {"testable": True, "mde": 0.1}, "corrosionRate": {"testable": False}}}
    (tmp_path / "pilot.json").write_text(json.dumps(pilot))
    out = tmp_path / "plan.json"
    r = subprocess.run([sys.executable, os.path.join(REPO, "scripts", "bench", "validation_plan.py"), "--pilot",
                        str(tmp_path / "pilot.json"), "--out", str(out)], capture_output=True, text=True, timeout=60,
                       env=dict(os.environ, PYTHONPATH=os.path.join(REPO, "scripts")))
    assert r.returncode == 0, r.stderr
    plan = validation.load_plan(str(out))
    kinds = [t["kind"] for t in plan["twins"]]
    assert kinds.count("candidate") == 5 + 2 and kinds.count("null") == 10 and kinds.count("misspecified") == 3
    seeds = [t["seed"] for t in plan["twins"]] + [h["seed"] for h in plan["heldout"]]
    assert len(set(seeds)) == len(seeds) and min(seeds) > 8100
    e1 = [t for t in plan["twins"] if t["hidden"] == "weakeningLoss"]
    assert [t["mde_multiple"] for t in e1] == [0.5, 1.25, 1.5, 1.75, 2.0]
    assert e1[0]["effects"]["weakeningLoss"] == pytest.approx(1 - 10 ** -0.05)  # s = -log10(1 - a)


def test_a_twin_of_several_tests_has_a_specimen_per_table(tmp_path):
    pilot = {"inputs": {"candidates": [{"name": "weakeningLoss"}, {"name": "corrosionRate"}]},
             "testability": {"weakeningLoss": {"testable": False}, "corrosionRate": {"testable": False}}}
    (tmp_path / "pilot.json").write_text(json.dumps(pilot))
    out = tmp_path / "plan.json"
    r = subprocess.run([sys.executable, os.path.join(REPO, "scripts", "bench", "validation_plan.py"), "--pilot",
                        str(tmp_path / "pilot.json"), "--out", str(out), "--seed0", "8300",
                        "--tests", "DU50.1,DU50.2,DU50.3", "--heldout", "0"], capture_output=True, text=True,
                       timeout=60, env=dict(os.environ, PYTHONPATH=os.path.join(REPO, "scripts")))
    assert r.returncode == 0, r.stderr
    plan = validation.load_plan(str(out))
    tables = [validation.twin_tables(t) for t in plan["twins"]]
    assert all([test for test, _ in t] == ["DU50.1", "DU50.2", "DU50.3"] for t in tables)
    seeds = [s for t in tables for _, s in t]
    assert len(set(seeds)) == len(seeds) == 3 * len(plan["twins"]) and min(seeds) == 8301
    assert plan["heldout"] == [] and plan["twins"][0]["name"] == "E1_top_8301"
    assert validation.twin_tables({"test": "DU50.2", "seed": 8101}) == [("DU50.2", 8101)]


def test_a_plan_with_a_predicted_test_chooses_without_it_and_predicts_it(tmp_path):
    """On the analytic stand-in: each twin is diagnosed on DU50.1 + DU50.3 only, and DU50.2, whose
    flooding the hidden E1 collapses, is predicted from that choice: the E1 twin's DU50.2 misfit
    falls, the null twin chooses nothing."""
    def twin_entry(name, kind, seeds, effects, hidden):
        return {"name": name, "kind": kind, "scale": 0.1, "tests": ["DU50.1", "DU50.2", "DU50.3"], "seeds": seeds,
                "effects": effects, "calibration": {"test.bond_strength": 5e6}, "hidden": hidden,
                "mde_multiple": None}
    plan = {"format": validation.PLAN_FORMAT, "name": "tiny", "sigma_e": 1e-4, "predict": "DU50.2",
            "twins": [twin_entry("E1_a", "candidate", [8901, 8902, 8903], {"weakeningLoss": 0.6}, "weakeningLoss"),
                      twin_entry("null_a", "null", [8904, 8905, 8906], {}, None)]}
    (tmp_path / "plan.json").write_text(json.dumps(plan))
    r = subprocess.run([sys.executable, os.path.join(REPO, "scripts", "validate_diagnosis.py"), "plan", "--plan",
                        str(tmp_path / "plan.json"), "--stand-in", "--candidate", "weakeningLoss", "--candidate",
                        "corrosionRate", "--quiet", "--out", str(tmp_path / "out")], capture_output=True, text=True,
                       timeout=600, env=dict(os.environ, PYTHONPATH=os.path.join(REPO, "scripts")))
    assert r.returncode == 0, r.stderr
    summary = json.loads((tmp_path / "out" / "validation.json").read_text())
    rows = {t["twin"]: t for t in summary["twins"]}
    e1, null = rows["E1_a"], rows["null_a"]
    assert e1["correct"] and e1["heldout"]["test"] == "DU50.2" and e1["heldout"]["rmse_ratio"] >= 2
    assert null["correct"] and null["best"] is None and null["heldout"]["rmse_ratio"] is None
    assert [t for t, _ in e1["tables"]] == ["DU50.1", "DU50.2", "DU50.3"]
    assert summary["scores"]["heldout_halved"]["k"] == 1
    assert "Held-out test's RMSE" in (tmp_path / "out" / "validation.md").read_text()
