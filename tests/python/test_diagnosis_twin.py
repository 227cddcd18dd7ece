"""Synthetic twins (rockfill.diagnosis.model.twin, scripts/make_twin.py, docs/diagnosis.md): a twin
is a lab table whose truth is kept apart; a twin whose model run fails is one line naming the run
and its log, in make_twin.py and in validate_diagnosis.py (run here in this process, with one
worker, so that the run can be made to fail)."""
import json

import numpy as np
import pytest

import make_twin as make_twin_cli
import validate_diagnosis as validate_cli
from rockfill.inputs import labdata
from rockfill.diagnosis.model import stand_in, twin
from rockfill.study import runner

TRUE_BOND = {"test.bond_strength": 5e6}


def test_twin_is_a_lab_table_and_its_truth_is_apart(tmp_path):
    path = str(tmp_path / "t.csv")
    twin.make_twin(stand_in.synthetic_evaluator, "DU50.2", path, effect="corrosionRate", strength=5e-3, seed=107,
                   calibration=TRUE_BOND, noise_seed=107)
    frame, meta = labdata.load_lab(path)
    assert meta["uncertainty_of"] == "eps_v" and meta["rows"] == len(frame) == 29
    sidecar = open(path[:-4] + ".json").read()
    assert "corrosion" not in sidecar and "E2" not in sidecar
    truth = json.load(open(path[:-4] + ".truth.json"))
    assert truth["hidden_effect"] == "corrosionRate" and truth["hidden_strength"] == 5e-3 and truth["twin_seed"] == 107
    noise = frame["eps_v"].to_numpy() - np.array(truth["clean_eps_v"])
    assert np.std(noise[1:]) == pytest.approx(1e-4, rel=0.5) and noise[0] == 0.0
    assert list(frame["time_in_stage_h"][frame["stage"] == 20]) == [1.0, 6.0, 24.0, 120.0]


def _fail(*args, **kw):
    raise RuntimeError("injected failure")


DEM = ["--scale", "0.02", "--max-stage-steps", "3000", "--workers", "1", "--quiet"]


def test_a_failed_twin_run_is_one_line_naming_its_log(tmp_path, monkeypatch, capsys, failed_run_log):
    """The twin's DEM run fails in its worker (its specimen cannot be prepared): exit status 1, one
    line on stderr naming the twin, the run and its log, which holds the traceback."""
    monkeypatch.setattr(runner, "specimen_for", _fail)
    out = str(tmp_path / "t.csv")
    code = make_twin_cli.main(["--test", "DU50.1", "--last-stage", "2", "--out", out, "--cache", str(tmp_path / "c")]
                              + DEM)
    assert code == 1
    err = capsys.readouterr().err
    log = failed_run_log(err, f"make_twin: error: twin {out}: DEM run ", 'raise RuntimeError("injected failure")')
    assert " (DU50.1, seed 101) failed: specimen (scale 0.02, seed 101): RuntimeError: injected failure; " in err
    assert log.startswith(str(tmp_path / "c"))


def test_validation_twins_whose_runs_fail_are_named_with_their_logs(tmp_path, monkeypatch, capsys, failed_run_log):
    monkeypatch.setattr(runner, "specimen_for", _fail)
    code = validate_cli.main(["twins", "--hidden", "weakeningLoss=0.5", "--seeds", "101", "--out", str(tmp_path / "v"),
                              "--cache", str(tmp_path / "c")] + DEM)
    assert code == 1
    err = capsys.readouterr().err
    failed_run_log(err, "validate_diagnosis: not made: twin ", 'raise RuntimeError("injected failure")')
    assert "DU50.2_weakeningLoss_101.csv: DEM run " in err and " (DU50.2, seed 101) failed: specimen " in err
