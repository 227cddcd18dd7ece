"""packing.csv: the state of the packing between grains (rockfill.protocol.packing_state)."""
import numpy as np
import pytest


def test_sliding_fraction_counts_loaded_contacts_at_the_coulomb_limit():
    from rockfill.protocol.packing_state import sliding_fraction
    # loaded: the first three; at the limit |fs| = 0.5 fn: the first and the third
    assert sliding_fraction([2.0, 2.0, 4.0, 0.0], [1.0, 0.4, -2.0, 5.0], 0.5) == pytest.approx(2.0 / 3.0)
    assert sliding_fraction([], [], 0.5) == 0.0
    assert sliding_fraction([0.0], [1.0], 0.5) == 0.0  # an unloaded pair is not a contact


def _pair(tangential_speed):
    """Disks of two grains pressed together along x (grain 0 fixed, grain 1's velocity
    prescribed), plus a third grain far from both; frictional contacts (mu 0.5)."""
    import rockfill as rf
    S = rf.Scene()
    m = S.addMaterial(rf.FrictMat(density=2000.0, kn=1e8, ks=1e8, mu=0.5))
    r = 0.01
    S.addClumps(np.array([0.0, 2 * r - 1e-5, 0.5]), np.zeros(3), np.full(3, r), np.arange(3, dtype=float), m)
    S.setGrains(np.array([0.0, 1.0, 2.0]))
    walls = rf.box(S, -1.0, -1.0, 1.0, 1.0, m)
    S.engines = rf.defaultEngines(damping=0.0)
    S.dt = 0.1 * S.criticalDt()
    for b in (0, 1):
        S.setBodyBlocked(b, 7)
    S.setBodyVelocity(1, 0.0, tangential_speed, 0.0)
    S.run(200)
    return S, walls


@pytest.mark.parametrize("speed, sliding", [(0.0, 0.0), (1e-2, 1.0)])
def test_packing_row_of_a_sliding_and_a_resting_pair(speed, sliding):
    from rockfill.protocol import packing_state
    S, walls = _pair(speed)
    c = S.contacts()
    assert len(c["a"]) == 1 and c["fn"][0] == pytest.approx(1e8 * 1e-5 / 2, rel=0.05)  # series of two 1e8
    if sliding:  # 200 steps at 1 cm/s: 1.6e-5 m, three times the elastic limit mu fn / ks = 5e-6 m
        assert abs(c["fs"][0]) == pytest.approx(0.5 * c["fn"][0], rel=1e-6)
    row = packing_state.packing_row(S, walls, 0.5, stage=3)
    assert row["stage"] == 3 and row["inter_grain_contacts"] == 1
    assert row["sliding_fraction"] == sliding
    assert row["grains_without_contact"] == 1  # the far grain
    assert row["grain_coordination"] == pytest.approx(2.0 / 3.0)  # one contact, counted for both, over 3 grains
    assert row["pressure_between_grains_kPa"] > 0
