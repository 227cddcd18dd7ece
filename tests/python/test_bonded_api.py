"""The bonded-clump law from Python: bonding, tables, fragments, suction and effects, and
clear errors on bad input."""
import math

import numpy as np
import pytest

import rockfill as rf


def two_grain_scene():
    """Two grains of three single-disk clumps in a row each; grains touch each other."""
    S = rf.Scene()
    m = S.addMaterial(rf.BondedClumpMat(density=2000, kn=1e7, ks=1e7, mu=0.5, bondKn=1e9, bondKs=1e9,
                                        bondTensile=1e6, bondShear=1e6, radiusMultiplier=0.5))
    r = 0.01
    ids = S.addDisks(np.arange(6) * 2 * r, np.zeros(6), np.full(6, r), m)
    S.setGrains(np.array([0, 0, 0, 1, 1, 1], dtype=float))
    S.engines = rf.defaultEngines(damping=0.7)
    return S, ids


def test_bond_table_and_counts():
    S, _ = two_grain_scene()
    assert S.bondGrains(tolerance=0.01) == 4  # 2 per grain, none across
    b = S.bonds()
    assert set(b["grain"]) == {0, 1}
    assert np.all(b["intact"] == 1)
    np.testing.assert_allclose(b["radius"], 0.005)
    assert S.nBonds == 4 and S.nIntactBonds == 4 and S.nBrokenBonds == 0
    fr = S.fragments()
    assert len(fr["label"]) == 2 and sorted(fr["nClumps"]) == [3, 3]
    np.testing.assert_allclose(fr["area"], 3 * math.pi * 1e-4)


def test_breaking_a_bond_logs_an_event_and_splits_the_grain():
    S, ids = two_grain_scene()
    S.bondGrains()
    S.setBodyBlocked(int(ids[0]), 7)
    S.setBodyBlocked(int(ids[1]), 7)
    S.setBodyVelocity(int(ids[1]), 0.5, 0.0, 0.0)  # pull disk 1 away from the fixed disk 0
    S.dt = 0.2 * S.criticalDt()
    S.run(400)
    ev = S.breakEvents()
    assert len(ev["iter"]) >= 1
    assert ev["mode"][0] in (1, 2) and ev["grain"][0] == 0
    assert S.nBrokenBonds >= 1
    assert len(S.fragments()["label"]) >= 3


def test_suction_and_rh_api_and_log():
    S, _ = two_grain_scene()
    S.bondGrains()
    S.setRelativeHumidity(0.5)
    assert S.suction == pytest.approx(rf.kelvinSuction(0.5))
    S.setSuctionMap(rf.SuctionStiffnessMap.study())
    np.testing.assert_allclose(S.bonds()["kn"], 0.95e8)
    S.setSuction(0.0)
    np.testing.assert_allclose(S.bonds()["kn"], 1.1e8)
    log = S.suctionLog()
    assert [round(e["after"]) for e in log] == [round(rf.kelvinSuction(0.5)), 0]
    with pytest.raises(ValueError, match="stiffness is set by the suction map"):
        S.setBondProperties(kn=1e8)
    S.setBondProperties(tensile=2e6)
    np.testing.assert_allclose(S.bonds()["tensile"], 2e6)


@pytest.mark.parametrize("field,value", [("radiusMultiplier", 0.0), ("radiusMultiplier", -0.5), ("bondTensile", -1.0),
                                         ("bondShear", 0.0), ("bondKn", -1e8), ("bondKs", -1.0),
                                         ("bondKn", float("nan"))])
def test_bad_bond_material_named(field, value):
    with pytest.raises(ValueError, match=f"BondedClumpMat.{field} = "):
        rf.BondedClumpMat(**{field: value})


@pytest.mark.parametrize("rh", [0.0, -0.2, 1.01, 50.0, float("nan")])
def test_bad_relative_humidity(rh):
    with pytest.raises(ValueError, match=r"relative humidity = .*\(0, 1\]"):
        rf.kelvinSuction(rh)


def test_bad_suction_maps_and_undefined_suction():
    with pytest.raises(ValueError, match="strictly monotone"):
        rf.SuctionStiffnessMap.table([0.0, 1e6, 2e6], [1e8, 2e8, 1.5e8])
    with pytest.raises(ValueError, match="increase strictly"):
        rf.SuctionStiffnessMap.table([0.0, 2e6, 1e6], [1e8, 2e8, 3e8])
    S, _ = two_grain_scene()
    S.setSuction(rf.kelvinSuction(0.3))  # drier than the study's driest point
    with pytest.raises(ValueError, match="defined on"):
        S.setSuctionMap(rf.SuctionStiffnessMap.study())
    assert not S.hasSuctionMap
    S.setSuction(0.0)
    S.setSuctionMap(rf.SuctionStiffnessMap.study())
    with pytest.raises(ValueError, match="defined on"):
        S.setSuction(rf.kelvinSuction(0.3))
    assert S.suction == 0.0  # unchanged
    with pytest.raises(ValueError, match="suction"):
        S.setSuction(-1.0)


@pytest.mark.parametrize("kw,match", [({"weakeningLoss": 1.0}, "E1 weakeningLoss"), ({"weakeningSuction": 0.0}, "E1"),
                                      ({"corrosionRate": -1.0}, "E2 corrosionRate"),
                                      ({"corrosionThreshold": 1.0}, "E2 corrosionThreshold"),
                                      ({"corrosionExponent": 0.5}, "E2 corrosionExponent"),
                                      ({"weibullModulus": -3.0}, "E3 weibullModulus"),
                                      ({"sideWallFriction": -0.1}, "E4"), ({"rollingCoefficient": -1.0}, "E5"),
                                      ({"rollingStiffness": 0.0}, "E5 rollingStiffness"),
                                      ({"noSuchEffect": 1.0}, "unknown effect parameter")])
def test_bad_effect_parameters_named(kw, match):
    S, _ = two_grain_scene()
    with pytest.raises(ValueError, match=match):
        S.setEffect(**kw)
    assert S.effectValues()["weakeningLoss"] == 0.0  # nothing half-applied


def test_weibull_factors_reproducible_per_seed():
    S, _ = two_grain_scene()
    S.bondGrains()
    S.setEffect(weibullModulus=3.0, weibullSize=0.02, weibullSeed=7)
    f1 = S.bonds()["strengthFactor"]
    assert np.all(f1 != 1.0)
    S.setEffect(weibullSeed=8)
    assert not np.allclose(S.bonds()["strengthFactor"], f1)
    S.setEffect(weibullSeed=7)
    np.testing.assert_array_equal(S.bonds()["strengthFactor"], f1)
    # Bonds of one grain share the grain's factor.
    b = S.bonds()
    for g in (0, 1):
        assert len(set(b["strengthFactor"][b["grain"] == g])) == 1


def test_lab_time_requires_positive_increment():
    S, _ = two_grain_scene()
    with pytest.raises(ValueError, match="lab time increment"):
        S.advanceLabTime(0.0)


def test_add_bonds_explicitly_all_or_nothing():
    S, ids = two_grain_scene()
    S.addBonds([0, 2], [1, 3])  # 2-3 crosses grains: explicit bonds are the caller's choice
    assert S.nBonds == 2
    with pytest.raises(ValueError, match="already exists"):
        S.addBonds([4, 0], [5, 1])
    assert S.nBonds == 2  # the valid pair 4-5 was not added either
    with pytest.raises(IndexError, match="disk id = 99"):
        S.addBonds([0], [99])
    fm = S.addMaterial(rf.FrictMat())
    S.addDisk(1.0, 1.0, 0.01, fm)
    with pytest.raises(ValueError, match="BondedClumpMat"):
        S.addBonds([5], [6])
    S.appendClumped([(2.0, 2.0), (2.02, 2.0)], [0.01, 0.01], S.nMaterials - 2)
    with pytest.raises(ValueError, match="members of one clump"):
        S.addBonds([7], [8])
