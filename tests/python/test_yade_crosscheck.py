"""Cross-checks with stock YADE (yade-double): the same case, run by both engines.

YADE runs the case as spheres held in the plane (blockedDOFs='zXY') with disk masses and
inertias, FrictMat with the same series stiffnesses (MatchMaker), Law2_ScGeom_FrictPhys_CundallStrack,
and Wall bodies (scripts/rockfill/engines/yade_case_runner.py). Skipped only where yade is not installed.
"""
import os
import subprocess

import numpy as np
import pytest

from rockfill.engines import rockfill_case_runner, case_format

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run_yade(yade, case, tmp_path):
    path = tmp_path / "case.json"
    out = tmp_path / "yade.csv"
    case_format.save_case(case, str(path))
    r = subprocess.run([yade, "-n", "-j1", "-x", os.path.join(REPO, "scripts", "yade_run_case.py"), str(path), str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"yade failed:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    a = np.genfromtxt(out, delimiter=",", names=True)
    return {k: a[k] for k in a.dtype.names}


def collision_summary(res, case):
    """Restitution and contact duration from the tracked x positions of the two disks."""
    r = case["disks"]["r"][0]
    gap = res["body1_x"] - res["body0_x"] - 2 * r
    t = res["time"]
    touching = gap < 0
    i_in = np.flatnonzero(touching)[0]
    i_out = np.flatnonzero(touching[i_in:] == 0)[0] + i_in
    # Interpolate the crossings of gap = 0.
    t_in = np.interp(0.0, [gap[i_in], gap[i_in - 1]], [t[i_in], t[i_in - 1]])
    t_out = np.interp(0.0, [gap[i_out - 1], gap[i_out]], [t[i_out - 1], t[i_out]])
    v_rel_after = res["body1_vx"][-1] - res["body0_vx"][-1]
    v_rel_before = res["body1_vx"][0] - res["body0_vx"][0]
    return -v_rel_after / v_rel_before, t_out - t_in


def test_two_disk_collision_matches_yade(yade, tmp_path):
    case = case_format.two_disk_collision(r=0.01, kn=5e8, v=0.5)
    case["disks"]["vx"] = [0.5, -0.5]
    ours = rockfill_case_runner.run_case_rockfill(case)
    theirs = run_yade(yade, case, tmp_path)
    e_ours, t_ours = collision_summary(ours, case)
    e_yade, t_yade = collision_summary(theirs, case)
    m = case["material"]["density"] * np.pi * 0.01 ** 2
    t_analytic = np.pi * np.sqrt((m / 2) / (5e8 / 2))
    assert e_ours == pytest.approx(1.0, abs=1e-3)
    assert e_yade == pytest.approx(1.0, abs=1e-3)
    assert t_ours == pytest.approx(t_analytic, rel=0.01)
    assert t_yade == pytest.approx(t_analytic, rel=0.01)
    # Same trajectories, step for step.
    np.testing.assert_allclose(ours["body0_x"], theirs["body0_x"], atol=1e-3 * 0.01)
    np.testing.assert_allclose(ours["body1_vx"][-1], theirs["body1_vx"][-1], rtol=1e-3)


def jammed_compression_case(n=200, seed=1, strain=0.005, steps=30000):
    """A random packing of ~n disks jammed by our engine (4 % strain), exported at rest, then
    compressed further by `strain` at constant top-wall speed. Starting both engines from the
    same jammed state keeps the comparison free of the chaotic rearrangements of a loose
    packing, whose force history no two codes (or two round-off paths) can share."""
    case = case_format.confined_compression(n=n, seed=seed, strain=0.04, steps=60000)
    S, _, _ = rockfill_case_runner.build_scene(case)
    S.run(case["steps"])
    side = S.wallPoint(1)[0] - S.wallPoint(0)[0]
    out = rockfill_case_runner.scene_to_case(S, case, steps, {3: (0.0, -strain * side / (steps * S.dt))})
    out["record_every"] = 500
    return out


def test_confined_compression_wall_force_matches_yade(yade, tmp_path):
    case = jammed_compression_case()
    ours = rockfill_case_runner.run_case_rockfill(case)
    theirs = run_yade(yade, case, tmp_path)
    assert len(ours["step"]) == len(theirs["step"])
    # Row 0: YADE records the forces of its first contact pass, ours the state before any step.
    for w in ("wall3_fy", "wall2_fy", "wall0_fx", "wall1_fx"):
        f_ours, f_yade = ours[w][1:], theirs[w][1:]
        assert np.all(np.abs(f_yade) > 1e3), w  # every wall carries load throughout
        rel = np.abs(f_ours - f_yade) / np.abs(f_yade)
        print(f"{w}: ours {f_ours[-1]:.1f} N, YADE {f_yade[-1]:.1f} N, max rel. diff {rel.max():.2e}")
        assert rel.max() < 0.02, w
    # The loading did something: the top-wall force grew by more than 10 %.
    assert theirs["wall3_fy"][-1] > 1.1 * theirs["wall3_fy"][1]


def test_bonded_pair_breaks_in_tension_at_the_same_force_as_yade(yade, tmp_path):
    """A bonded pair pulled apart: our parallel bond (sigma_c A) and YADE's CohFrictMat bond
    (normalAdhesion = normalCohesion min(R)^2, here set to the same force) break at the same
    step, at the force the strength gives."""
    case = case_format.bonded_pair_tension(r=0.01, bond_kn=1e8, normal_strength=1000.0, pull_speed=0.01)
    ours = rockfill_case_runner.run_case_rockfill(case)
    theirs = run_yade(yade, case, tmp_path)
    step_ours = int(ours["step"][np.flatnonzero(ours["intact_bonds"] == 0)[0]])
    step_yade = int(theirs["step"][np.flatnonzero(theirs["intact_bonds"] == 0)[0]])
    assert step_ours == step_yade
    # Force reached at the last intact step: kn * v * t; within 0.5 % of the strength.
    peak = 1e8 * 0.01 * (step_ours - 1) * case["dt"]
    assert peak == pytest.approx(1000.0, rel=0.005)
    # Our bond's own force record agrees.
    S, _, _ = rockfill_case_runner.build_scene(case)
    S.run(step_ours - 1)
    b = S.bonds()
    assert b["intact"][0] == 1
    assert -b["fn"][0] == pytest.approx(peak, rel=1e-9)
    S.step()
    assert S.breakEvents()["mode"][0] == 1  # tension
