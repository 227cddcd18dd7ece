"""Model runs of the diagnosis (rockfill.diagnosis.model.runs, docs/diagnosis.md): protocols cut at
the reading times, and the DEM evaluator through the study runner on a tiny specimen (resumed
from its cache, and shared with the twin maker)."""
import numpy as np

from rockfill.inputs import labdata
from rockfill.diagnosis.model import runs, twin


def test_sub_protocol_cuts_stages_at_their_readings():
    protocol = {"format": "rockfill-protocol/1", "name": "x", "initial": {"relative_humidity": 0.5, "stress": 5e3},
                "stages": [{"phase": "loading", "stress": 1e5, "hours": 24}, {"phase": "hold", "hours": 10},
                           {"phase": "loading", "stress": 2e5, "hours": 24}]}
    run, rows = runs.sub_protocol(protocol, [(0, 0.0), (1, 24.0), (2, 1.0), (2, 4.0)])
    assert [(s["phase"], s.get("hours")) for s in run["stages"]] == [("loading", 24.0), ("hold", 1.0), ("hold", 3.0),
                                                                     ("hold", 6.0)]
    assert rows == [0, 1, 2, 3]  # the last stage (not read) is not run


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
