"""The study end to end on a small specimen: generation, the servo, protocols, outputs and bad
input (the full-scale runs are scripts, not tests)."""
import copy
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from rockfill.engines import rockfill_engine
from rockfill.protocol import forcechains, oedometer, packing_state
from rockfill.inputs import params
from rockfill.specimen import builder

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def short_protocol(name="short", stages=None, rh=0.5):
    return params.validate_protocol({
        "format": "rockfill-protocol/1", "name": name, "initial": {"relative_humidity": rh, "stress": 5e3},
        "stages": stages or [{"phase": "loading", "stress": 100e3}, {"phase": "loading", "stress": 200e3},
                             {"phase": "unloading", "stress": 100e3}]})


# ---------------------------------------------------------------- specimen
def test_specimen_structure(small_specimen):
    p, spec, _ = small_specimen
    a = spec.a
    # Every disk in exactly one clump, every clump in one grain; grains are whole exo-disks.
    assert a["disk_clump"].min() == 0 and a["disk_clump"].max() == spec.n_clumps - 1
    assert np.all(np.bincount(a["disk_clump"]) >= 1)
    assert len(a["clump_grain"]) == spec.n_clumps
    assert set(np.unique(a["clump_grain"])) == set(range(spec.n_grains))
    # 19 sub-disks of radius 0.2 R per grain (hexagonal close packing inside the exo-disk).
    per_grain = np.bincount(a["clump_grain"][a["disk_clump"]])
    assert np.all(per_grain == 19)
    # Clumps respect the clump size (centre-to-centre extent <= 10.2 mm).
    for c in range(spec.n_clumps):
        xy = np.column_stack([a["disk_x"], a["disk_y"]])[a["disk_clump"] == c]
        if len(xy) > 1:
            assert np.max(np.linalg.norm(xy[:, None] - xy[None], axis=2)) <= 0.0102 + 1e-9
    # Bonds only within grains, between different clumps; none broken in preparation.
    ga = a["clump_grain"][a["disk_clump"][a["bond_a"]]]
    gb = a["clump_grain"][a["disk_clump"][a["bond_b"]]]
    assert spec.n_bonds > 0 and np.all(ga == gb)
    assert np.all(a["disk_clump"][a["bond_a"]] != a["disk_clump"][a["bond_b"]])
    assert np.all(a["bond_intact"] == 1)


def test_specimen_overlaps_small(small_specimen):
    """After generation and 5 kPa equilibrium, overlaps between disks of different clumps stay
    below 1 % of the radius (contacts at 5 kPa with kn = 5e10 N/m overlap by micrometres)."""
    _, spec, _ = small_specimen
    a = spec.a
    xy = np.column_stack([a["disk_x"], a["disk_y"]])
    r = a["disk_r"]
    d = np.linalg.norm(xy[:, None] - xy[None], axis=2)
    ov = (r[:, None] + r[None, :] - d)
    other = a["disk_clump"][:, None] != a["disk_clump"][None, :]
    assert ov[other].max() < 0.01 * r.min()


def test_void_ratio_matches_an_independent_computation(small_specimen):
    """e from disk areas against a raster count of the area the disks cover."""
    _, spec, _ = small_specimen
    x0, x1, y0, y1 = spec.box()
    a = spec.a
    n = 1500
    gx, gy = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n))
    covered = np.zeros(gx.shape, dtype=bool)
    for x, y, r in zip(a["disk_x"], a["disk_y"], a["disk_r"]):
        covered |= (gx - x) ** 2 + (gy - y) ** 2 <= r * r
    phi = covered.mean()
    assert (1 - phi) / phi == pytest.approx(spec.void_ratio(), rel=0.01)


def test_specimen_deterministic_per_seed_and_roundtrip(small_specimen, tmp_path):
    p, spec, path = small_specimen
    again = builder.load(path)
    for k in builder.ARRAYS:
        np.testing.assert_array_equal(again.a[k], spec.a[k])
    assert again.header["seed"] == 1 and again.header["scale"] == 0.05


def test_specimen_file_errors(small_specimen, tmp_path):
    _, spec, path = small_specimen
    blob = open(path, "rb").read()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(params.InputFileError, match="truncated"):
        builder.load(str(cut))
    other = builder.Specimen(dict(spec.a), dict(spec.header))
    other.save(str(tmp_path / "v.npz"))
    # Another format version in the header.
    import zipfile
    with zipfile.ZipFile(tmp_path / "v.npz") as z:
        members = {n: z.read(n) for n in z.namelist()}
    h = json.loads(np.load(tmp_path / "v.npz")["header"].tobytes().decode())
    h["format"] = "rockfill-specimen/0"
    buf = __import__("io").BytesIO()
    np.save(buf, np.frombuffer(json.dumps(h).encode(), dtype=np.uint8))
    members["header.npy"] = buf.getvalue()
    with zipfile.ZipFile(tmp_path / "old.npz", "w") as z:
        for n, b in members.items():
            z.writestr(n, b)
    with pytest.raises(params.InputFileError, match="rockfill-specimen/0"):
        builder.load(str(tmp_path / "old.npz"))
    with pytest.raises(params.InputFileError, match="no such"):
        builder.load(str(tmp_path / "missing.npz"))


# ---------------------------------------------------------------- servo and protocols
def test_servo_reaches_targets_and_lateral_walls_stay(small_specimen, tmp_path):
    p, spec, _ = small_specimen
    rows = oedometer.run(spec, p, short_protocol(), str(tmp_path / "run"), progress=False, snapshot_stages=[2],
                         log=lambda m: None)
    tol = p["loading"]["stress_tolerance"]
    for r in rows:
        assert r["converged"] == 1
        assert abs(r["sigma_v_kPa"] - r["target_kPa"]) <= tol * r["target_kPa"] + 1e-9
    # Compression on loading, partial recovery on unloading.
    assert rows[2]["eps_v"] > rows[1]["eps_v"] > 0
    assert rows[3]["eps_v"] < rows[2]["eps_v"]
    # The lateral walls stay where the preparation left them (the study's width) and do not move.
    oed = rockfill_engine.RockfillOedometer(spec, p)
    x0, x1, _, _ = spec.box()
    assert oed.S.wallPoint(oed.walls[0])[0] == x0 and oed.S.wallPoint(oed.walls[1])[0] == x1
    oed.S.setRelativeHumidity(0.5)
    assert oed.equilibrate(100e3)[1]
    assert oed.S.wallPoint(oed.walls[0])[0] == x0 and oed.S.wallPoint(oed.walls[1])[0] == x1


def test_du50_2_stage_sequence_with_flooding():
    pr = params.load_protocol("DU50.2")
    phases = [s["phase"] for s in pr["stages"]]
    stress = [s.get("stress") for s in pr["stages"]]
    assert phases[:10] == ["loading"] * 10 and stress[9] == 1e6
    assert phases[10:14] == ["unloading"] * 4
    assert phases[14:18] == ["reloading"] * 4 and stress[17] == 1e6
    assert phases[18] == "wetting" and pr["stages"][18]["relative_humidity"] == 1.0
    assert phases[19] == "hold" and pr["stages"][19]["hours"] == 120
    assert phases[20:] == ["unloading"] * 5
    assert pr["initial"]["relative_humidity"] == 0.75
    for name, rh in (("DU50.1", 0.5), ("DU50.3", 1.0)):
        assert params.load_protocol(name)["initial"]["relative_humidity"] == rh


def test_flooding_stage_changes_suction_and_bond_stiffness(small_specimen, tmp_path):
    p, spec, _ = small_specimen
    pr = short_protocol(stages=[{"phase": "loading", "stress": 100e3}, {"phase": "wetting", "relative_humidity": 1.0},
                                {"phase": "hold", "hours": 1}], rh=0.75)
    rows = oedometer.run(spec, p, pr, str(tmp_path / "flood"), progress=False, snapshot_stages=[], log=lambda m: None)
    assert rows[1]["suction_MPa"] == pytest.approx(38.85, abs=0.2)
    assert rows[2]["suction_MPa"] == 0.0
    assert rows[3]["lab_time_s"] - rows[2]["lab_time_s"] == pytest.approx(3600.0)
    assert rows[2]["target_kPa"] == 100.0 and rows[2]["converged"] == 1


# ---------------------------------------------------------------- outputs
def test_outputs_exist_and_reread(small_specimen, tmp_path):
    p, spec, _ = small_specimen
    out = tmp_path / "out"
    rows = oedometer.run(spec, p, short_protocol(), str(out), progress=False, snapshot_stages=[2], log=lambda m: None)
    for f in ("manifest.json", "curve.csv", "curve.png", "breaks.csv", "grain_sizes.csv", "packing.csv",
              "strong_network.csv", "forcechains/stage_02.csv", "forcechains/stage_02.vtp", "forcechains/stage_02.png",
              "forcechains/stage_02_disks.csv", "forcechains/stage_02_top.png"):
        assert (out / f).exists(), f
    df = oedometer.read_curve(str(out / "curve.csv"))
    assert list(df.columns) == list(oedometer.CURVE_COLUMNS)
    for i, r in enumerate(rows):
        for c in oedometer.CURVE_COLUMNS:
            if c == "phase":
                assert df[c][i] == r[c]
            else:
                assert float(df[c][i]) == pytest.approx(float(r[c]), rel=1e-9, abs=1e-12)
    pk = oedometer.read_curve(str(out / "packing.csv"))  # any CSV of the run
    assert list(pk.columns) == list(packing_state.COLUMNS) and list(pk["stage"]) == [r["stage"] for r in rows]
    assert np.all((pk["sliding_fraction"] >= 0) & (pk["sliding_fraction"] <= 1))
    assert np.all(pk["inter_grain_contacts"] > 0) and np.all(pk["grain_coordination"] > 0)
    m = json.load(open(out / "manifest.json"))
    assert m["seed"] == 1 and m["status"] == "finished" and m["code_version"].startswith("0.")
    assert m["specimen"]["sha256"] == spec.digest()
    dk = forcechains.read_table(str(out / "forcechains/stage_02_disks.csv"))
    assert len(dk["r"]) == spec.n_disks and set(dk["grain"]) == set(range(spec.n_grains))
    # The VTK file parses with the vtk module: one line per contact, forces as in the CSV.
    vtk = pytest.importorskip("vtk")
    rd = vtk.vtkXMLPolyDataReader()
    rd.SetFileName(str(out / "forcechains/stage_02.vtp"))
    rd.Update()
    poly = rd.GetOutput()
    fc = np.genfromtxt(out / "forcechains/stage_02.csv", delimiter=",", names=True)
    assert poly.GetNumberOfPoints() == spec.n_disks
    assert poly.GetNumberOfLines() == len(fc)
    fn = np.array([poly.GetCellData().GetArray("fn").GetValue(i) for i in range(poly.GetNumberOfLines())])
    np.testing.assert_allclose(fn, fc["fn"], rtol=1e-8)
    assert fc["fn"].max() > 0


def _strain_at(p, spec, protocol, folder, **loading):
    q = copy.deepcopy(p)
    q["loading"].update(loading)
    rows = oedometer.run(spec, q, protocol, folder, progress=False, snapshot_stages=[], log=lambda m: None)
    return np.array([r["eps_v"] for r in rows[1:]])


def test_rate_independence(tmp_path):
    """Halving the wall speed, or the density scaling, moves the curve by less than half the
    spread of the packing itself (four specimens of one size and four seeds): the study checked
    its loading rate the same way (docs/oedometer.md)."""
    p = params.load_study()
    pr = short_protocol(stages=[{"phase": "loading", "stress": 100e3}, {"phase": "loading", "stress": 200e3},
                                {"phase": "unloading", "stress": 100e3}])
    specs = [builder.build(p, scale=0.05, seed=s) for s in (11, 12, 13, 14)]
    seeds = np.array([_strain_at(p, sp, pr, str(tmp_path / f"s{k}")) for k, sp in enumerate(specs)])
    spread = seeds.max(axis=0) - seeds.min(axis=0)
    assert np.all(spread > 0)
    base = seeds[0]
    v = p["loading"]["wall_speed"]
    slow = _strain_at(p, specs[0], pr, str(tmp_path / "slow"), wall_speed=0.5 * v)
    scaled = _strain_at(p, specs[0], pr, str(tmp_path / "scaled"), density_scaling=2.0 * p["loading"]["density_scaling"])
    for name, other in (("half the wall speed", slow), ("the density scaling doubled", scaled)):
        assert np.all(np.abs(other - base) < 0.5 * spread), (name, base, other, spread)


# ---------------------------------------------------------------- bad input
def run_cli(*args):
    return subprocess.run([sys.executable, os.path.join(REPO, "scripts", "oedometer.py"), *args], capture_output=True,
                          text=True, timeout=600)


def test_cli_unknown_test_and_existing_output(small_specimen, tmp_path):
    _, _, path = small_specimen
    r = run_cli("--test", "DU99", "--specimen", path, "--out", str(tmp_path / "x"), "--quiet")
    assert r.returncode == 2 and "unknown test 'DU99'" in r.stderr and "DU50.1" in r.stderr
    (tmp_path / "y").mkdir()
    (tmp_path / "y" / "manifest.json").write_text("{}")
    r = run_cli("--specimen", path, "--out", str(tmp_path / "y"), "--quiet")
    assert r.returncode == 2 and "--overwrite" in r.stderr
    assert sorted(os.listdir(tmp_path / "y")) == ["manifest.json"]  # nothing half-written


@pytest.mark.parametrize("change,match", [
    (lambda d: d["stages"][0].pop("phase"), "stage 1.phase"),
    (lambda d: d["stages"][0].update(stress=-5.0), "stage 1.stress"),
    (lambda d: d["stages"][0].pop("stress"), "stage 1.stress: missing"),
    (lambda d: d["initial"].update(relative_humidity=1.5), "initial.relative_humidity"),
    (lambda d: d["stages"].append({"phase": "wetting", "relative_humidity": 75}), "relative_humidity"),
    (lambda d: d["stages"].append({"phase": "hold"}), "hours"),
    (lambda d: d["stages"][0].update(phase="squash"), "allowed loading"),
    (lambda d: d.pop("format"), "format"),
])
def test_malformed_protocols_named(tmp_path, change, match):
    d = json.load(open(os.path.join(params.PROTOCOLS, "DU50.1.json")))
    change(d)
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(d))
    with pytest.raises(params.InputFileError, match=match) as e:
        params.load_protocol(str(f))
    assert str(f) in str(e.value)


def test_bad_parameter_overrides():
    p = params.load_study()
    with pytest.raises(params.InputFileError, match="no such parameter"):
        params.override(p, ["test.fricton=0.4"])
    with pytest.raises(params.InputFileError, match="test.friction"):
        params.override(p, ["test.friction=-1"])
    assert params.override(p, ["test.friction=0.4"])["test"]["friction"] == 0.4


def test_a_stage_at_its_step_cap_warns_with_the_packing_state(small_specimen, tmp_path):
    p, spec, _ = small_specimen
    said = []
    rows = oedometer.run(spec, p, short_protocol(), str(tmp_path / "cap"), progress=False, snapshot_stages=[],
                         max_stage_steps=1000, log=said.append)
    capped = [r for r in rows if not r["converged"]]
    warnings = [m for m in said if "hit the step cap (1000)" in m]
    assert capped and len(warnings) == len(capped)
    assert all("contacts per grain" in m and "sliding" in m for m in warnings)
