"""The reproduction report on hand-made run folders: each summary number against a value worked
out by hand from the made-up curves, the figures, the job runner (with a stand-in command) and
the script's errors. No simulation runs here."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from rockfill.protocol import forcechains, oedometer
from rockfill.study import reproduction

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(REPO, "scripts", "study_reproduction.py")

# Made-up curves: (phase, target_kPa, sigma_v_kPa, eps_v, broken_fraction) per stage end.
SHORT = [("seating", 5), ("loading", 100), ("loading", 200), ("loading", 300), ("loading", 400), ("loading", 1000),
         ("unloading", 600), ("unloading", 5)]
FLOODED = [("seating", 5), ("loading", 100), ("loading", 200), ("loading", 1000), ("unloading", 600),
           ("unloading", 200), ("reloading", 600), ("reloading", 1000), ("wetting", 1000), ("hold", 1000),
           ("hold", 1000), ("unloading", 200), ("unloading", 5)]
CURVES = {
    ("DU50.1", 1): dict(stages=SHORT, e0=0.50, eps=[0, .002, .004, .0065, .009, .030, .029, .027],
                        broken=[0, 0, .01, .02, .05, .10, .11, .12]),
    # Measured stress 190 kPa at the 200 kPa stage: the compliance uses it (with the target the
    # 200 -> 300 step would be the yield, 1.75 x; with it, 1.43 x, and 300 -> 400 is, 1.575 x).
    ("DU50.1", 2): dict(stages=SHORT, e0=0.52, eps=[0, .003, .005, .0085, .012, .040, .038, .036],
                        broken=[0, 0, .01, .03, .06, .14, .15, .15], sigma={2: 190.0}),
    ("DU50.2", 1): dict(stages=FLOODED, e0=0.60, env=0.80,
                        eps=[0, .002, .004, .020, .019, .017, .018, .0205, .0215, .0235, .0245, .0230, .0220],
                        broken=[0, 0, 0, .05, .05, .06, .06, .07, .08, .09, .10, .10, .10]),
    ("DU50.2", 3): dict(stages=FLOODED, e0=0.62, env=0.84,
                        eps=[0, .001, .002, .025, .024, .022, .023, .026, .027, .030, .031, .029, .028],
                        broken=[0, 0, .01, .07, .08, .08, .08, .09, .10, .11, .11, .11, .11]),
    ("DU50.3", 1): dict(stages=SHORT, e0=0.45, eps=[0, .004, .008, .013, .018, .060, .058, .055],
                        broken=[0, .01, .02, .04, .07, .20, .21, .22]),
    ("DU50.3", 2): dict(stages=SHORT, e0=0.47, eps=[0, .005, .009, .014, .019, .050, .048, .046],
                        broken=[0, .01, .02, .03, .06, .18, .18, .19]),
}


def write_run(folder, test, seed, stages, e0, eps, broken, sigma=None, env=None, status="finished"):
    os.makedirs(folder, exist_ok=True)
    envelope = ("e_envelope", "e_envelope_over_e0")  # a run without them: a curve written before they were added
    cols = [c for c in oedometer.CURVE_COLUMNS if env is not None or c not in envelope]
    lines = [",".join(cols)]
    for i, ((phase, target), ev, bf) in enumerate(zip(stages, eps, broken)):
        e = (1 + e0) * (1 - ev) - 1  # e from the height: (W H - A_s) / A_s
        row = {"stage": i, "phase": phase, "target_kPa": target, "sigma_v_kPa": (sigma or {}).get(i, float(target)),
               "sigma_h_kPa": 0.4 * target, "eps_v": ev, "e": e, "e_over_e0": e / e0, "height_m": 0.1 * (1 - ev),
               "broken_bonds": round(1000 * bf), "broken_fraction": bf, "coordination": 4.0, "unbalanced": 0.001,
               "sim_time_s": i, "lab_time_s": 86400 * i, "suction_MPa": 0.0, "steps": 1000, "converged": 1}
        if env is not None:
            ee = (1 + env) * (1 - ev) - 1
            row.update(e_envelope=ee, e_envelope_over_e0=ee / env)
        lines.append(",".join(str(row[c]) for c in cols))
    with open(os.path.join(folder, "curve.csv"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(folder, "manifest.json"), "w") as f:
        json.dump({"test": test, "seed": seed, "scale": 0.02, "status": status}, f)


def write_snapshot(folder, stage):
    """A force-chain snapshot by hand: two grains of three disks, touching, one bond in tension."""
    fc = os.path.join(folder, "forcechains")
    os.makedirs(fc, exist_ok=True)
    r = 0.01
    x = np.array([1, 3, 5, 1, 3, 5]) * r
    y = np.array([1, 1, 1, 3, 3, 3]) * r
    dk = {"x": x, "y": y, "r": np.full(6, r), "clump": np.arange(6), "grain": np.array([0, 0, 0, 1, 1, 1])}
    a, b = np.array([0, 1, 0, 1, 2, 3]), np.array([1, 2, 3, 4, 5, 4])
    snap = {"a": a, "b": b, "xa": x[a], "ya": y[a], "xb": x[b], "yb": y[b], "fn": np.array([50., -20., 100., 80., 60., 30.]),
            "fs": np.zeros(6), "bonded": np.array([1, 1, 0, 0, 0, 1])}
    stem = os.path.join(fc, f"stage_{stage:02d}")
    forcechains.write_csv(snap, stem + ".csv")
    forcechains.write_table(dk, forcechains.DISK_COLUMNS, stem + "_disks.csv")


@pytest.fixture
def runs(tmp_path):
    d = tmp_path / "runs"
    for (test, seed), c in CURVES.items():
        write_run(str(d / f"{test}_seed{seed}"), test, seed, **c)
    # Left out of the report: a run still going, and a folder that is not a run.
    write_run(str(d / "DU50.1_seed9"), "DU50.1", 9, **dict(CURVES[("DU50.1", 1)], status="running"))
    (d / "notes").mkdir()
    for stage in (2, 5):
        write_snapshot(str(d / "DU50.1_seed1"), stage)
    with open(d / "DU50.1_seed1" / "strong_network.csv", "w") as f:
        f.write("stage,phase,target_kPa\n2,loading,200\n5,loading,1000\n")
    return str(d)


def stat(s, test, key):
    q = s["tests"][test]["quantities"][key]
    return q["mean"], q["min"], q["max"], q["n"]


def test_summary_numbers_by_hand(runs):
    by = reproduction.load_runs(runs)
    assert list(by) == ["DU50.1", "DU50.2", "DU50.3"]
    assert [r.seed for r in by["DU50.2"]] == [1, 3] and [r.seed for r in by["DU50.1"]] == [1, 2]  # seed 9 unfinished
    s = reproduction.summarise(by, lab_height_mm=474.0)
    ap = pytest.approx
    # DU50.1: top stress at stage 5; the unloading ends at the last row.
    assert stat(s, "DU50.1", "e0") == ap((0.51, 0.50, 0.52, 2))
    assert stat(s, "DU50.1", "eps_top") == ap((0.035, 0.030, 0.040, 2))
    assert stat(s, "DU50.1", "eps_irrecoverable") == ap((0.0315, 0.027, 0.036, 2))
    assert stat(s, "DU50.1", "irrecoverable_share") == ap((0.9, 0.9, 0.9, 2))
    assert stat(s, "DU50.1", "broken_top") == ap((0.12, 0.10, 0.14, 2))
    assert stat(s, "DU50.1", "broken_unloading") == ap((0.015, 0.01, 0.02, 2))
    # Yield: seed 1 at 1000 kPa (400 -> 1000 step: 0.021/600 = 1.75 x 0.002/100); seed 2 at 400.
    assert stat(s, "DU50.1", "yield_kPa") == ap((700.0, 400.0, 1000.0, 2))
    assert "collapse" not in s["tests"]["DU50.1"]["quantities"]
    assert "e0_envelope" not in s["tests"]["DU50.1"]["quantities"]
    # DU50.2: irrecoverable strain at the end of the first unloading (stage 5, before reloading);
    # collapse = eps at the end of the hold (stage 10) - eps before wetting (stage 7).
    assert stat(s, "DU50.2", "e0_envelope") == ap((0.82, 0.80, 0.84, 2))
    assert stat(s, "DU50.2", "eps_top") == ap((0.0225, 0.020, 0.025, 2))
    assert stat(s, "DU50.2", "eps_irrecoverable") == ap((0.0195, 0.017, 0.022, 2))
    assert stat(s, "DU50.2", "irrecoverable_share") == ap(((0.017 / 0.020 + 0.022 / 0.025) / 2, 0.85, 0.88, 2))
    assert stat(s, "DU50.2", "broken_top") == ap((0.06, 0.05, 0.07, 2))
    assert stat(s, "DU50.2", "broken_unloading") == ap((0.01, 0.01, 0.01, 2))
    assert stat(s, "DU50.2", "collapse") == ap((0.0045, 0.004, 0.005, 2))
    assert stat(s, "DU50.2", "collapse_mm") == ap((0.0045 * 474, 0.004 * 474, 0.005 * 474, 2))
    # Seed 1: 200 -> 1000 as compliant as 100 -> 200 (no yield); seed 3: 2.875 x.
    assert stat(s, "DU50.2", "yield_kPa") == ap((1000.0, 1000.0, 1000.0, 1))
    assert s["tests"]["DU50.2"]["per_seed"]["1"]["yield_kPa"] is None
    # DU50.3
    assert stat(s, "DU50.3", "eps_top") == ap((0.055, 0.050, 0.060, 2))
    assert stat(s, "DU50.3", "eps_irrecoverable") == ap((0.0505, 0.046, 0.055, 2))
    assert stat(s, "DU50.3", "irrecoverable_share") == ap(((0.055 / 0.06 + 0.046 / 0.05) / 2, 0.055 / 0.06, 0.92, 2))
    assert stat(s, "DU50.3", "broken_unloading") == ap((0.015, 0.01, 0.02, 2))
    assert stat(s, "DU50.3", "yield_kPa") == ap((1000.0, 1000.0, 1000.0, 1))
    assert s["order_eps_top"] == ["DU50.3", "DU50.1", "DU50.2"] and s["order"] == "DU50.3 > DU50.1 > DU50.2"
    assert {t: v["seeds"] for t, v in s["tests"].items()} == {"DU50.1": 2, "DU50.2": 2, "DU50.3": 2}


def test_protocol_curve_keeps_the_protocol_order(runs):
    by = reproduction.load_runs(runs, tests=["DU50.1"])
    c = reproduction.protocol_curve(by["DU50.1"], ("e_over_e0",))
    np.testing.assert_allclose(c["sigma_v_kPa"]["mean"], [5, 100, 195, 300, 400, 1000, 600, 5])
    assert c["phase"] == [p for p, _ in SHORT]
    e1 = [((1.5) * (1 - v) - 1) / 0.5 for v in CURVES[("DU50.1", 1)]["eps"]]
    e2 = [((1.52) * (1 - v) - 1) / 0.52 for v in CURVES[("DU50.1", 2)]["eps"]]
    np.testing.assert_allclose(c["e_over_e0"]["min"], np.minimum(e1, e2), rtol=1e-9)
    np.testing.assert_allclose(c["e_over_e0"]["max"], np.maximum(e1, e2), rtol=1e-9)
    np.testing.assert_allclose(c["e_over_e0"]["mean"], (np.array(e1) + np.array(e2)) / 2, rtol=1e-9)


def not_blank(path, min_colours=8, min_ink=0.02):
    import matplotlib.image as mpimg
    img = mpimg.imread(path)[..., :3]
    colours = np.unique((img * 255).round().astype(int).reshape(-1, 3), axis=0)
    ink = np.mean(img.mean(axis=2) < 0.95)
    return len(colours) >= min_colours and ink >= min_ink


def test_report_writes_figures_and_summaries(runs, tmp_path):
    out = str(tmp_path / "report")
    s = reproduction.report(runs, out, log=lambda m: None)
    for f in ("compression.png", "breakage.png", "forcechains_DU50.1_seed1.png"):
        assert not_blank(os.path.join(out, f)), f
    # Only the run with snapshots gets a force-chain panel.
    assert sorted(f for f in os.listdir(out) if f.startswith("forcechains_")) == ["forcechains_DU50.1_seed1.png"]
    with open(os.path.join(out, "summary.json")) as f:
        assert json.load(f)["order"] == s["order"]
    md = open(os.path.join(out, "summary.md")).read()
    assert md.startswith("| quantity | DU50.1 (2 seeds) | DU50.2 (2 seeds) | DU50.3 (2 seeds) |")
    assert "| eps_v at the top stress [%] | 3.50 (3.00–4.00) | 2.25 (2.00–2.50) | 5.50 (5.00–6.00) |" in md
    assert "1000 (1000–1000, 1 of 2 seeds)" in md  # the yield of DU50.2, one seed only
    assert "DU50.3 > DU50.1 > DU50.2" in md


def test_make_runs_runs_the_missing_ones_and_goes_on_after_a_failure(runs, tmp_path):
    calls = []
    ok = ("import json, os, sys; f = sys.argv[1]; os.makedirs(f, exist_ok=True); "
          "json.dump({'status': 'finished'}, open(os.path.join(f, 'manifest.json'), 'w'))")
    bad = "import sys; print('first line', file=sys.stderr); print('boom: no specimen', file=sys.stderr); sys.exit(3)"

    def command(test, seed, folder):
        calls.append((test, seed))
        return [sys.executable, "-c", bad if seed == 5 else ok, folder]

    lines = []
    made, failed = reproduction.make_runs(runs, ["DU50.1", "DU50.3"], [1, 4, 5], 0.02, jobs=2, log=lines.append,
                                          command=command)
    assert sorted(calls) == [("DU50.1", 4), ("DU50.1", 5), ("DU50.3", 4), ("DU50.3", 5)]  # seed 1 is there
    assert made == [("DU50.1", 4), ("DU50.3", 4)] and failed == [("DU50.1", 5), ("DU50.3", 5)]
    assert reproduction.finished(os.path.join(runs, "DU50.3_seed4"))
    progress = [ln for ln in lines if ln.startswith("[")]
    assert len(progress) == 4 and sum("finished in" in ln for ln in progress) == 2
    assert all("exit status 3" in ln and "boom: no specimen" in ln for ln in progress if "FAILED" in ln)
    # The oedometer command the script runs by default.
    cmd = reproduction.oedometer_command("DU50.2", 3, 0.05, "R/DU50.2_seed3", ["--set", "test.friction=0.4"])
    assert cmd[1].endswith(os.path.join("scripts", "oedometer.py"))
    assert cmd[2:] == ["--test", "DU50.2", "--seed", "3", "--scale", "0.05", "--out", "R/DU50.2_seed3", "--threads", "1",
                       "--overwrite", "--quiet", "--set", "test.friction=0.4"]


def script(*args):
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True, timeout=120)


def test_script_makes_the_report(runs, tmp_path):
    p = script("--runs", runs, "--tests", "DU50.1,DU50.2", "--quiet")
    assert p.returncode == 0, p.stderr
    out = os.path.join(runs, "report")
    md = open(os.path.join(out, "summary.md")).read()
    assert "DU50.1 (2 seeds)" in md and "DU50.3" not in md
    # --run with every run there: nothing to run, straight to the report.
    p = script("--runs", runs, "--run", "--scale", "0.02", "--tests", "DU50.1,DU50.3", "--seeds", "1,2", "--out",
               str(tmp_path / "r2"))
    assert p.returncode == 0, p.stderr
    assert "to make" not in p.stdout and "DU50.3: 2 seed(s) [1, 2]" in p.stdout


@pytest.mark.parametrize("case", ["missing", "empty", "unfinished", "no such test"])
def test_script_errors_name_the_folder(tmp_path, case, runs):
    d = tmp_path / "r"
    args = []
    if case == "empty":
        d.mkdir()
    elif case == "unfinished":
        write_run(str(d / "DU50.1_seed1"), "DU50.1", 1, **dict(CURVES[("DU50.1", 1)], status="running"))
    elif case == "no such test":
        d = runs
        args = ["--tests", "DU50.9"]
    p = script("--runs", str(d), *args)
    assert p.returncode == 2
    assert str(d) in p.stderr and "Traceback" not in p.stderr + p.stdout
    assert p.stderr.startswith("study_reproduction: error: ")


@pytest.mark.parametrize("args,match", [(["--run"], "--run needs --scale"), (["--run", "--scale", "0"], "--scale = 0"),
                                        (["--run", "--scale", "0.05", "--jobs", "0"], "--jobs = 0"),
                                        (["--seeds", "a,b"], "--seeds"), (["--", "--set", "x=1"], "go with --run")])
def test_script_bad_options(tmp_path, args, match):
    p = script("--runs", str(tmp_path), *args)
    assert p.returncode == 2 and match in p.stderr and "Traceback" not in p.stderr
