"""Calibration of the test's bond strength (rockfill.study.calibration, scripts/calibrate.py): the
bisection in log(strength) on a stub of the broken share (a known decreasing function, no DEM
run), the refusal of a bracket that does not hold the target, the result file and its storing
in a parameter file, and the CLI's argument checks."""
import json
import math
import os
import shutil
import subprocess
import sys

import pytest

from rockfill.study import calibration
from rockfill.inputs import params

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def broken(strength):
    """A broken share that falls with the strength: 5 % at 800 sqrt(5) = 1788.85."""
    return 0.3 / (1.0 + (strength / 800.0) ** 2)


class Stub:
    """evaluate_at: records the strengths asked for."""

    def __init__(self, fn=broken):
        self.fn, self.calls = fn, []

    def __call__(self, strength):
        self.calls.append(strength)
        return {"strength": strength, "mean_broken": self.fn(strength),
                "runs": [{"seed": 1, "broken_top": self.fn(strength), "broken_unloading": 0.0, "eps_top": 0.02,
                          "irrecoverable_share": 0.5, "yield_kPa": 300.0}]}


def test_bisect_finds_a_strength_within_tolerance():
    ev = Stub()
    best, done = calibration.bisect(300.0, 3000.0, 0.05, ev, iterations=30, tolerance=0.001)
    assert abs(best["mean_broken"] - 0.05) <= 0.001
    assert best["strength"] == pytest.approx(800 * math.sqrt(5), rel=0.03)
    assert [d["strength"] for d in done] == ev.calls and ev.calls[:2] == [300.0, 3000.0]
    # Each trial is the geometric mean of a bracket that still holds the target, and the search
    # stops at the first trial within tolerance.
    lo, hi = 300.0, 3000.0
    for f in ev.calls[2:]:
        assert f == pytest.approx(math.sqrt(lo * hi), rel=1e-12)
        if broken(f) > 0.05:
            lo = f
        else:
            hi = f
        assert broken(lo) >= 0.05 >= broken(hi)
    assert abs(broken(ev.calls[-1]) - 0.05) <= 0.001
    assert all(abs(broken(f) - 0.05) > 0.001 for f in ev.calls[:-1])
    assert len(ev.calls) < 30


def test_bisect_stops_after_its_iterations_with_the_closest_trial():
    ev = Stub()
    best, done = calibration.bisect(300.0, 3000.0, 0.05, ev, iterations=4, tolerance=1e-12)
    assert len(ev.calls) == 2 + 4
    assert best == min(done, key=lambda d: abs(d["mean_broken"] - 0.05))
    # Four halvings of the log bracket: within a factor (3000/300)^(1/16) of the answer.
    assert abs(math.log(best["strength"] / (800 * math.sqrt(5)))) <= math.log(10.0) / 16


def test_bisect_end_of_the_bracket_already_within_tolerance():
    ev = Stub()
    best, _ = calibration.bisect(1788.0, 3000.0, 0.05, ev, iterations=10, tolerance=0.001)
    assert best["strength"] == 1788.0 and len(ev.calls) == 2


@pytest.mark.parametrize("target", [0.5, 0.001])
def test_bisect_target_outside_the_bracket_refused(target):
    ev = Stub()
    with pytest.raises(ValueError) as e:
        calibration.bisect(300.0, 3000.0, target, ev, iterations=10, tolerance=0.001)
    msg = str(e.value)
    assert "300" in msg and "3000" in msg and "--lo/--hi" in msg and f"{100 * target:g} %" in msg
    assert f"{100 * broken(300.0):.2f} %" in msg and f"{100 * broken(3000.0):.2f} %" in msg
    assert len(ev.calls) == 2  # no trial inside a bracket that cannot hold the target


def test_calibrate_writes_its_result_and_stores_it(tmp_path, monkeypatch):
    """calibrate() with evaluate() stubbed (it would run DEM), then write_into a copy of the
    study file: test.bond_strength and its `calibrated` entry, the file still valid."""
    seen = []

    def evaluate(strength, runs, seeds, scale, test, jobs, extra, log):
        seen.append((runs, tuple(seeds), scale, test, jobs, tuple(extra)))
        return Stub()(strength)

    monkeypatch.setattr(calibration, "evaluate", evaluate)
    runs = tmp_path / "cal"
    runs.mkdir()
    res = calibration.calibrate(str(runs), [1, 2], 0.05, target=0.05, lo=300.0, hi=3000.0, iterations=20,
                                tolerance=0.002, extra=["--params", "x.json"], log=lambda m: None, command="cmd")
    assert seen[0] == (str(runs), (1, 2), 0.05, "DU50.1", 1, ("--params", "x.json"))
    on_disk = json.loads((runs / "calibration.json").read_text())
    assert on_disk["value"] == res["value"] == res["best"]["strength"]
    assert abs(broken(res["value"]) - 0.05) <= 0.002 and on_disk["parameter"] == "test.bond_strength"
    assert len(on_disk["evaluations"]) == len(seen)
    study = tmp_path / "study.json"
    shutil.copy(os.path.join(params.DATA, "study.json"), study)
    calibration.write_into(str(study), res, "N")
    p = params.load_study(str(study))
    assert p["test"]["bond_strength"] == res["value"]
    entry = p["calibrated"]["test.bond_strength"]
    assert entry["value"] == res["value"] and entry["unit"] == "N" and entry["command"] == "cmd"
    assert entry["measured"]["broken_top"] == [broken(res["value"])] and "1, 2" in entry["targets"]


@pytest.mark.parametrize("args,expect", [
    (["--lo", "3000", "--hi", "300"], "--lo = 3000"),
    (["--lo", "500", "--hi", "500"], "--lo = 500"),
    (["--target", "2"], "--target = 2"),
    (["--target", "0"], "--target = 0"),
    (["--seeds", "x"], "--seeds 'x'"),
    (["--seeds", "1,a"], "--seeds '1,a'"),
    (["--seeds", ","], "no seed"),
    (["--tolerance", "0"], "--tolerance"),
    (["--jobs", "0"], "--jobs"),
])
def test_cli_bad_arguments_exit_2(tmp_path, args, expect):
    r = subprocess.run([sys.executable, os.path.join(REPO, "scripts", "calibrate.py"), *args], capture_output=True,
                       text=True, timeout=60, cwd=str(tmp_path))
    assert r.returncode == 2, r.stderr
    assert expect in r.stderr and "error" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert list(tmp_path.iterdir()) == []  # no run started, no output folder
