"""The Python API: numpy accessors, YADE-style building, and clear errors on bad input."""
import math

import numpy as np
import pytest

import rockfill as rf


def scene_with_pair(gap=1e-4, mu=0.5):
    S = rf.Scene()
    m = S.addMaterial(rf.FrictMat(density=2000.0, kn=1e6, ks=1e6, mu=mu))
    S.addDisk(0.0, 0.0, 0.01, m)
    S.addDisk(0.02 + gap, 0.0, 0.01, m)
    S.engines = rf.defaultEngines(damping=0.0)
    return S, m


def test_bulk_accessors_shapes_and_values():
    S = rf.Scene()
    m = S.addMaterial(rf.FrictMat(density=1000.0, kn=1e6, ks=1e6, mu=0.3))
    ids = S.addDisks([0.0, 0.1, 0.2], [0.0, 0.0, 0.0], [0.01, 0.02, 0.03], m)
    assert list(ids) == [0, 1, 2]
    b, members = S.appendClumped([(1.0, 1.0), (1.02, 1.0)], [0.01, 0.01], m)
    assert b == 3 and members == [3, 4]
    assert S.diskPositions().shape == (5, 2)
    np.testing.assert_allclose(S.diskRadii(), [0.01, 0.02, 0.03, 0.01, 0.01])
    np.testing.assert_array_equal(S.diskBodies(), [0, 1, 2, 3, 3])
    np.testing.assert_allclose(S.bodyMasses()[:3], 1000.0 * math.pi * np.array([0.01, 0.02, 0.03]) ** 2)
    np.testing.assert_allclose(S.bodyPositions()[3], [1.01, 1.0])
    np.testing.assert_array_equal(S.bodyNDisks(), [1, 1, 1, 2])


def test_contact_table_reports_force_on_b():
    S, _ = scene_with_pair(gap=-2e-4)  # overlapping by 0.2 mm
    S.dt = 0.5 * S.criticalDt()
    S.step()
    c = S.contacts()
    assert len(c["a"]) == 1
    assert c["fn"][0] == pytest.approx(0.5e6 * 2e-4, rel=1e-9)
    assert c["fx"][0] == pytest.approx(c["fn"][0])  # b is pushed in +x
    assert c["nx"][0] == pytest.approx(1.0)
    np.testing.assert_allclose(S.bodyForces()[0], [-c["fn"][0], 0.0], atol=1e-12)


def test_engines_list_roundtrip_and_kwargs():
    S, _ = scene_with_pair()
    names = [e.className for e in S.engines]
    assert names == ["ForceResetter", "GridCollider", "InteractionLoop", "NewtonIntegrator"]
    n = rf.NewtonIntegrator(damping=0.2, gravity=(0.0, -9.81))
    assert n.damping == 0.2 and n.gravity == (0.0, -9.81)
    with pytest.raises(AttributeError, match="dampign"):
        rf.NewtonIntegrator(dampign=0.2)


def test_pyrunner_called_every_period():
    S, _ = scene_with_pair()
    calls = []
    S.engines = S.engines + [rf.PyRunner(command=lambda: calls.append(S.iter), iterPeriod=10)]
    S.dt = 0.5 * S.criticalDt()
    S.run(35)
    assert calls == [0, 10, 20, 30]


def test_pyrunner_error_surfaces():
    S, _ = scene_with_pair()

    def boom():
        raise KeyError("inside the runner")

    S.engines = S.engines + [rf.PyRunner(command=boom, iterPeriod=1)]
    S.dt = 0.5 * S.criticalDt()
    with pytest.raises(RuntimeError, match="inside the runner"):
        S.run(3)


@pytest.mark.parametrize("field,value", [("density", 0.0), ("density", -1.0), ("kn", 0.0), ("kn", -5.0),
                                         ("ks", -1.0), ("mu", -0.1), ("kn", float("nan")), ("density", float("inf"))])
def test_bad_material_named(field, value):
    with pytest.raises(ValueError, match=f"FrictMat.{field} = "):
        rf.FrictMat(**{field: value})


@pytest.mark.parametrize("r", [0.0, -0.01, float("nan")])
def test_bad_radius_named(r):
    S = rf.Scene()
    m = S.addMaterial(rf.FrictMat())
    with pytest.raises(ValueError, match="radius"):
        S.addDisk(0.0, 0.0, r, m)
    with pytest.raises(ValueError, match=r"disk 1: disk radius|r\[1\] = nan"):
        S.addDisks([0.0, 1.0], [0.0, 0.0], [0.01, r], m)
    assert S.nDisks == 0


def test_nan_position_and_velocity_refused():
    S = rf.Scene()
    m = S.addMaterial(rf.FrictMat())
    with pytest.raises(ValueError, match=r"x\[0\] = nan"):
        S.addDisks([float("nan")], [0.0], [0.01], m)
    with pytest.raises(ValueError, match="centre x"):
        S.addDisk(float("nan"), 0.0, 0.01, m)
    b = S.addDisk(0.0, 0.0, 0.01, m)
    with pytest.raises(ValueError, match="velocity x"):
        S.setBodyVelocity(b, float("nan"), 0.0, 0.0)


def test_overlapping_clump_members_refused():
    S = rf.Scene()
    m = S.addMaterial(rf.FrictMat())
    with pytest.raises(ValueError, match="overlap"):
        S.appendClumped([(0.0, 0.0), (0.015, 0.0)], [0.01, 0.01], m)
    assert S.nBodies == 0 and S.nDisks == 0  # nothing half-added


def test_unknown_ids_refused():
    S = rf.Scene()
    m = S.addMaterial(rf.FrictMat())
    S.addDisk(0.0, 0.0, 0.01, m)
    with pytest.raises(IndexError, match="body id = 5"):
        S.setBodyVelocity(5, 0.0, 0.0, 0.0)
    with pytest.raises(IndexError, match="wall id = 0"):
        S.wallForce(0)
    with pytest.raises(IndexError, match="material id = 3"):
        S.addDisk(0.0, 0.0, 0.01, 3)
    with pytest.raises(IndexError, match="disk id = -1"):
        S.diskBody(-1)


def test_unhandled_pair_named():
    S, m = scene_with_pair()
    S.addWall(0.0, -1.0, 0.0, 1.0, m)
    S.engines = [rf.ForceResetter(), rf.GridCollider(),
                 rf.InteractionLoop([rf.Ig2_Disk_Disk_ScGeom2D()], [rf.Ip2_FrictMat_FrictMat_FrictPhys()],
                                    [rf.Law2_ScGeom2D_FrictPhys_CundallStrack()]),
                 rf.NewtonIntegrator()]
    S.dt = 1e-6
    with pytest.raises(ValueError, match=r"\(Wall, Disk\)"):
        S.step()
    with pytest.raises(ValueError, match="expected an Ip2_"):
        rf.InteractionLoop([], [rf.Ig2_Disk_Disk_ScGeom2D()], [])
    with pytest.raises(ValueError, match=r"engines\[0\]: not an engine"):
        S.engines = ["ForceResetter"]


def test_dt_above_critical_refused_with_values():
    S, _ = scene_with_pair()
    dtc = S.criticalDt()
    with pytest.raises(ValueError, match="exceeds the critical time step"):
        S.dt = 2 * dtc
    S.dt = dtc
    assert S.dt == dtc


def test_timestepper_follows_stiffening():
    S, m = scene_with_pair(gap=-1e-4)
    S.engines = rf.defaultEngines(damping=0.5, timeStepper=0.5)
    S.dt = 1e-9
    S.run(2)
    assert S.dt == pytest.approx(0.5 * S.criticalDt())


@pytest.mark.parametrize("make,field,value", [
    (rf.NewtonIntegrator, "damping", 1.5), (rf.NewtonIntegrator, "damping", -0.1),
    (rf.NewtonIntegrator, "damping", float("nan")), (rf.GridCollider, "verletDist", 0.0),
    (rf.GridCollider, "verletDist", float("nan")), (rf.GlobalStiffnessTimeStepper, "safety", 0.0),
    (rf.GlobalStiffnessTimeStepper, "safety", 1.2), (rf.GlobalStiffnessTimeStepper, "interval", 0),
    (rf.PyRunner, "iterPeriod", 0)])
def test_bad_engine_attribute_named(make, field, value):
    with pytest.raises(ValueError, match=f"{field} = "):
        make(**{field: value})


def test_bad_wall_normal_and_gravity():
    S = rf.Scene()
    m = S.addMaterial(rf.FrictMat())
    with pytest.raises(ValueError, match="wall normal"):
        S.addWall(0.0, 0.0, 0.0, 0.0, m)
    with pytest.raises(ValueError, match="gravity"):
        rf.NewtonIntegrator(gravity=(float("nan"), 0.0))
    with pytest.raises(ValueError, match="number of steps"):
        S.run(-1)


def test_density_scaling_property_checkpoint_and_range(tmp_path):
    S, _ = scene_with_pair()
    assert S.densityScaling == 1.0
    dtc = S.criticalDt()
    S.densityScaling = 100.0
    assert S.densityScaling == 100.0
    assert S.criticalDt() == pytest.approx(10.0 * dtc, rel=1e-12)  # inertia 100x: the step 10x
    S.saveCheckpoint(str(tmp_path / "s.rfck"))
    assert rf.Scene.loadCheckpoint(str(tmp_path / "s.rfck")).densityScaling == 100.0
    for bad in (0.5, 0.0, 2e8, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"densityScaling = .*: allowed range is \[1, 100000000\]"):
            S.densityScaling = bad
    assert S.densityScaling == 100.0  # a refused value changes nothing


def _pressed_row(kn):
    """Three disks in a row squeezed between two walls (overlaps set at build time), at rest."""
    S = rf.Scene()
    m = S.addMaterial(rf.FrictMat(density=2000.0, kn=kn, ks=kn, mu=0.5))
    w = S.addMaterial(rf.FrictMat(density=2000.0, kn=4e6, ks=4e6, mu=0.3))
    S.addDisks([0.0099, 0.0297, 0.0494], [0.0, 0.0, 0.0], [0.01, 0.01, 0.01], m)
    S.addWall(0.0, 0.0, 1.0, 0.0, w)
    S.addWall(0.0592, 0.0, -1.0, 0.0, w)
    S.engines = rf.defaultEngines(damping=0.0)
    S.dt = 0.2 * S.criticalDt()
    return S, m, w


def test_set_material_keeps_contact_forces():
    ref, m, w = _pressed_row(1e6)
    ref.step()
    f_ref, fw_ref = ref.contacts()["fn"], ref.wallContacts()["fn"]
    assert len(f_ref) == 2 and len(fw_ref) == 2 and min(f_ref.min(), fw_ref.min()) > 0.0
    for kn in (4e5, 2.5e6):  # softer, stiffer
        new = rf.FrictMat(density=2000.0, kn=kn, ks=kn, mu=0.5)
        kept, _, _ = _pressed_row(1e6)
        kept.setMaterial(m, new, keepContactForces=True)
        kept.step()
        np.testing.assert_allclose(kept.contacts()["fn"], f_ref, rtol=1e-12)
        np.testing.assert_allclose(kept.wallContacts()["fn"], fw_ref, rtol=1e-12)
        assert kept.contacts()["kn"][0] == pytest.approx(kn / 2, rel=1e-15)  # the new pair stiffness
        total, _, _ = _pressed_row(1e6)
        total.setMaterial(m, new)  # the default: the total law Fn = kn un
        total.step()
        np.testing.assert_allclose(total.contacts()["fn"], f_ref * kn / 1e6, rtol=1e-12)
        series = lambda a, b: a * b / (a + b)  # noqa: E731
        np.testing.assert_allclose(total.wallContacts()["fn"], fw_ref * series(4e6, kn) / series(4e6, 1e6), rtol=1e-12)


def test_set_material_keep_forces_survives_checkpoint_and_validates(tmp_path):
    S, m, w = _pressed_row(1e6)
    S.setMaterial(w, rf.FrictMat(density=2000.0, kn=1e7, ks=1e7, mu=0.3), True)  # positional too
    S.step()
    S.saveCheckpoint(str(tmp_path / "k.rfck"))
    S.run(50)
    again = rf.Scene.loadCheckpoint(str(tmp_path / "k.rfck"))
    again.run(50)
    np.testing.assert_array_equal(again.wallContacts()["fn"], S.wallContacts()["fn"])
    np.testing.assert_array_equal(again.bodyPositions(), S.bodyPositions())
    with pytest.raises(IndexError, match="material id = 7"):
        S.setMaterial(7, rf.FrictMat(), keepContactForces=True)
    with pytest.raises(ValueError, match="density of material"):
        S.setMaterial(m, rf.FrictMat(density=1000.0), keepContactForces=True)
    with pytest.raises(ValueError, match="FrictMat.kn = "):
        bad = rf.FrictMat(density=2000.0)
        bad.kn = -1.0
        S.setMaterial(m, bad, keepContactForces=True)
    with pytest.raises(TypeError, match="keepContactForces"):  # the keyword is checked by name
        S.setMaterial(m, rf.FrictMat(density=2000.0), keepForces=True)


def test_servo_step_gain_property_and_range():
    s = rf.OedometerServo()
    assert s.stepGain == 0.5  # the default: the step limit is on
    s.stepGain = 0.0  # 0: no limit
    assert rf.OedometerServo(stepGain=1.0).stepGain == 1.0
    for bad in (-0.1, 1.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"OedometerServo.stepGain = .*: allowed range is \[0, 1\]"):
            s.stepGain = bad
        with pytest.raises(ValueError, match="stepGain"):
            rf.OedometerServo(stepGain=bad)
    assert s.stepGain == 0.0  # a refused value changes nothing

