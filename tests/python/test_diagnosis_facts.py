"""The diagnosis against the study's reported facts (rockfill.diagnosis.analysis.facts,
docs/diagnosis.md), on the analytic stand-in of the DEM: which candidates reproduce the facts,
what cannot be evaluated, order facts, and confirmation runs that contradict the emulator."""
import math
import os
import re

import pytest

from rockfill.inputs import labdata
from rockfill.diagnosis.model import candidates, designs, stand_in
from rockfill.diagnosis.analysis import facts
from rockfill.diagnosis import pipeline
from rockfill.diagnosis.report import writer


def test_facts_mode_says_which_candidates_reproduce_the_facts_and_what_it_cannot_evaluate(tmp_path):
    """The stand-in's base collapses too little on flooding; E1 (weakening) can reproduce the
    collapse and the bend together, E5 (moves nothing) cannot."""
    opts = pipeline.Options(sizes=designs.DesignSizes(base_train=10, candidate_train=14, holdout=10, replicates=3, paired=False))
    sp = designs.Space(candidates.parse_calibrations([stand_in.CALIBRATION]),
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
    (line,) = facts.order_statements(doc, [order])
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
    first, straddle, unborne, off = facts.confirmation_statements(doc, [])
    assert straddle.endswith("weakeningLoss DU50.2.collapse_on_flooding (5 below, 0 within, 3 above).")
    assert "base 0 of 8 (0%-37%); weakeningLoss 0 of 8" in first
    assert unborne.startswith("Not borne out by the direct runs: weakeningLoss (")
    assert off.endswith("wrong at that point: weakeningLoss DU50.2.collapse_stage19 (runs 0.0035, emulated 0.0003).")


def test_the_order_fact_over_the_box_and_in_single_specimens_on_the_stand_in():
    """The stand-in's compression index grows as the suction falls (DU50.3 > DU50.2 > DU50.1 by
    construction): the order holds over the whole box, and in every confirmation specimen."""
    opts = pipeline.Options(sizes=designs.DesignSizes(base_train=10, candidate_train=14, holdout=10, replicates=3, paired=False))
    sp = designs.Space(candidates.parse_calibrations([stand_in.CALIBRATION]), candidates.parse_candidates(["weakeningLoss=0.8"]))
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
