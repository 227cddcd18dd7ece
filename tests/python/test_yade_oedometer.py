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

from rockfill import oedometer, params, specimen

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def tiny_specimen(tmp_path_factory):
    """Scale 0.02 (6 grains, ~110 sub-disks): small enough for stock YADE in the suite."""
    p = params.load_study()
    spec = specimen.build(p, scale=0.02, seed=1)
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
    assert ours[-1]["broken_bonds"] == 0 and int(theirs["broken_bonds"].iloc[-1]) == 0
