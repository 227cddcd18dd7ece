"""Our engine against the stock-YADE reference run on the same small specimen, bonds
unbreakable, the same linear contacts, servo and protocol.

The two bond laws differ by design: our parallel bond acts beside the linear contact of the
pair, YADE's CohFrictPhys is a single spring. The reference is run with --bond-plus-contact
(bond kn = bond + contact stiffness), which matches the pair's stiffness in compression
(docs/yade-reference.md). YADE's bonds start unloaded (its CohFrictPhys has no preload), so the
seating stage differs; from the first loading stage on, the stated tolerance is: void ratio
within 0.002 at every stage, and both curves compress monotonically."""
import json
import os
import subprocess

import numpy as np
import pytest

from rockfill.engines import rockfill_engine
from rockfill.protocol import oedometer
from rockfill.inputs import params
from rockfill.specimen import builder

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def tiny_specimen(tmp_path_factory):
    """Scale 0.02 (6 grains, ~110 sub-disks): small enough for stock YADE in the suite. Prepared
    with the test's contact and wall stiffness, so that the switch to the test's materials
    changes no contact force in either engine (ours keeps the forces, YADE's walls move out by
    Specimen.test_box and its disk contacts take the new stiffness: with Table 2's stiffnesses
    the two would start from different states, docs/yade-reference.md)."""
    p = params.load_study()
    p = params.override(p, [f"preparation.normal_stiffness={p['test']['normal_stiffness']}",
                            f"preparation.wall_stiffness={p['test']['wall_stiffness']}"])
    built = builder.build(p, scale=0.02, seed=1)
    # The preparation ends compacted, its bonds loaded; YADE's bonds start unloaded. Both engines
    # start from our seating at 5 kPa, where the bond forces are small.
    oed = rockfill_engine.RockfillOedometer(built, p, log=lambda m: None)
    oed.S.setRelativeHumidity(0.5)
    oed.set_bond_strength("preparation")
    assert oed.equilibrate(5e3)[1]
    spec = builder.from_scene(oed.S, oed.walls, built.header, built.a["grain_radius"])
    path = str(tmp_path_factory.mktemp("tiny") / "tiny.npz")
    spec.save(path)
    return p, spec, path


def test_loading_curve_matches_stock_yade(yade, tiny_specimen, tmp_path):
    p, spec, path = tiny_specimen
    pr = {"format": "rockfill-protocol/1", "name": "short", "initial": {"relative_humidity": 0.5, "stress": 5e3},
          "stages": [{"phase": "loading", "stress": 100e3}, {"phase": "loading", "stress": 200e3},
                     {"phase": "loading", "stress": 300e3}]}
    pfile = tmp_path / "short.json"
    pfile.write_text(json.dumps(pr))
    q = json.loads(json.dumps(p))
    q["test"]["bond_strength"] = 1e30
    ours = oedometer.run(spec, q, params.validate_protocol(pr), str(tmp_path / "ours"), progress=False,
                         snapshot_stages=[], log=lambda m: None)
    r = subprocess.run([yade, "-n", "-j1", "-x", os.path.join(REPO, "scripts", "yade_reference.py"), "--specimen", path,
                        "--test", str(pfile), "--out", str(tmp_path / "yade"), "--unbreakable", "--bond-plus-contact",
                        "--max-stage-steps", "400000", "--quiet"], capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    theirs = oedometer.read_curve(str(tmp_path / "yade" / "curve.csv"))
    assert len(theirs) == len(ours)
    e_ours = np.array([row["e"] for row in ours])
    e_yade = np.asarray(theirs["e"], dtype=float)
    print("e ours", np.round(e_ours, 5), "e yade", np.round(e_yade, 5))
    assert np.all(np.asarray(theirs["converged"])[1:] == 1)
    assert np.max(np.abs(e_ours[1:] - e_yade[1:])) < 0.002
    assert np.all(np.diff(e_ours[1:]) < 0) and np.all(np.diff(e_yade[1:]) < 0)
    assert ours[-1]["broken_bonds"] == 0 and int(theirs["broken_bonds"][-1]) == 0


def test_servo_step_gain_has_one_definition(tiny_specimen):
    """Our runner sets OedometerServo.stepGain from rockfill.protocol.equilibrium.SERVO_STEP_GAIN, the
    constant the YADE reference's servo uses (checked inside YADE below)."""
    p, spec, _ = tiny_specimen
    from rockfill.protocol import equilibrium
    assert equilibrium.SERVO_STEP_GAIN == 0.5
    assert rockfill_engine.RockfillOedometer(spec, p).servo.stepGain == equilibrium.SERVO_STEP_GAIN


YADE_SERVO_CHECK = r'''
import json, sys
from rockfill.protocol import equilibrium
from rockfill.inputs import params
from rockfill.specimen import builder as specimen
from rockfill.engines import yade_oedometer as yo
from rockfill.engines.yade_case_runner import O
p = params.load_study()
spec = specimen.load(sys.argv[1])
out = {}
# the step limit: the band law, then at most gain x |err| x width / (sum kn of the wall's contacts x dt)
oed = yo.YadeOedometer(spec, p, "DU50.1")
O.run(1, True)
k = {}
for w in (yo.TOP, yo.BOTTOM):
    wid = oed.walls[w]
    k[w] = sum(i.phys.kn for i in O.interactions
               if i.isReal and wid in (i.id1, i.id2) and i.geom.penetrationDepth > 0.0)
oed.target = 5e3
out["gain"] = oed.step_gain
out["wall_stiffness"] = [oed.wall_stiffness(yo.TOP), oed.wall_stiffness(yo.BOTTOM)]
out["independent_stiffness"] = [k[yo.TOP], k[yo.BOTTOM]]
out["limit"] = [0.5 * 200.0 * oed.width / (k[w] * O.dt) for w in (yo.TOP, yo.BOTTOM)]
out["speed_below"] = [oed._speed(5e3 - 200.0, w) for w in (yo.TOP, yo.BOTTOM)]
out["speed_above"] = [oed._speed(5e3 + 200.0, w) for w in (yo.TOP, yo.BOTTOM)]
out["speed_unlimited"] = oed._speed(5e3 - 200.0)
out["speed_deadband"] = oed._speed(5e3 - 10.0, yo.TOP)
oed.step_gain = 0.0
out["speed_gain0"] = oed._speed(5e3 - 200.0, yo.TOP)
out["vmax"] = oed.vmax
# loading.stage_end reaches servo_then_hold as its at_rest flag (the stepping itself is stubbed)
calls, adhesion = [], []
def stub(run, stress, unbalanced, hold, target, tol, ubf, max_steps, chunk=1000, at_rest=True, **kw):
    calls.append(bool(at_rest))
    adhesion.append(sorted({i.phys.normalAdhesion for i in O.interactions
                            if i.isReal and getattr(i.phys, "cohesionDisablesFriction", False)}))
    run(1)
    return 1, True
equilibrium.servo_then_hold = stub
pr = params.validate_protocol({"format": "rockfill-protocol/1", "name": "short",
                               "initial": {"relative_humidity": 0.5, "stress": 5e3},
                               "stages": [{"phase": "loading", "stress": 100e3}]})
for mode in ("stress", "equilibrium"):
    del calls[:]
    q = json.loads(json.dumps(p))
    q["loading"]["stage_end"] = mode
    yo.run_reference(spec, q, pr, sys.argv[2] + "/" + mode, test="DU50.1", log=None)
    with open(sys.argv[2] + "/" + mode + "/manifest.json") as f:
        m = json.load(f)
    out[mode] = {"at_rest": list(calls), "manifest": m["yade"]["stage_end"], "gain": m["yade"]["servo_step_gain"]}
out["adhesion"] = adhesion
out["strength"] = {"seating": yo.seating_bond_strength_force(spec, p), "test": yo.bond_strength_force(spec, p),
                   "manifest_seating": m["yade"]["bond_strength_seating_N"]}
with open(sys.argv[2] + "/out.json", "w") as f:
    json.dump(out, f)
'''


def test_yade_servo_step_limit_and_stage_end(yade, tiny_specimen, tmp_path):
    """The YADE reference's servo limits a wall's step like our OedometerServo (stepGain x |error|
    x width / (sum of kn of the wall's touching interactions)), with the same gain; and
    loading.stage_end reaches servo_then_hold (at_rest) at every stage; the bonds have the
    preparation's strength in the seating, the test's after."""
    _, _, path = tiny_specimen
    script = tmp_path / "check.py"
    script.write_text(YADE_SERVO_CHECK)
    r = subprocess.run([yade, "-n", "-j1", "-x", str(script), path, str(tmp_path)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    out = json.loads((tmp_path / "out.json").read_text())
    assert out["gain"] == 0.5
    assert out["wall_stiffness"] == out["independent_stiffness"] and min(out["wall_stiffness"]) > 0
    vmax = out["vmax"]
    for lim, below, above in zip(out["limit"], out["speed_below"], out["speed_above"]):
        assert lim < vmax  # the limit binds: the band law alone would give vmax
        assert below == pytest.approx(lim, rel=1e-12) and above == pytest.approx(-lim, rel=1e-12)
    assert out["speed_unlimited"] == vmax and out["speed_gain0"] == vmax
    assert out["speed_deadband"] == 0.0
    assert out["stress"] == {"at_rest": [False, False], "manifest": "stress", "gain": 0.5}
    assert out["equilibrium"] == {"at_rest": [True, True], "manifest": "equilibrium", "gain": 0.5}
    # the seating with the preparation's bond strength (as our runner), the stages with the test's
    st = out["strength"]
    assert st["seating"] == st["manifest_seating"] and st["seating"] > 100 * st["test"]
    assert out["adhesion"] == [[st["seating"]], [st["test"]]] * 2  # for each stage_end
