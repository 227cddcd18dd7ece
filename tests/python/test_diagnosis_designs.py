"""The emulators of the curves and the designs of the gap diagnosis (rockfill.diagnosis.model.designs,
docs/diagnosis.md): the increments a curve emulator interpolates in, the paired design (common
random numbers) and its emulator."""
import numpy as np
import pytest

from rockfill.diagnosis.model import designs, emulator
from rockfill.diagnosis.data.increments import Coordinates


def test_curve_emulator_names_the_increments_it_interpolates_in(all_or_nothing):
    X, y = all_or_nothing(1)
    Y = np.cumsum(np.column_stack([np.zeros(30), y, np.sin(3 * X[:, 0]) + X[:, 1]]), axis=1)
    # increment 0 is constant (not emulated): the flag is in the numbering of all increments
    plain = designs.CurveEmulator(X, Y, coordinates=Coordinates.increments([slice(0, 3)]))
    assert plain.check(X[:10], Y[:10]).interpolating == [[], [1]]
    scaled = designs.CurveEmulator(X, Y, coordinates=Coordinates.increments([slice(0, 3)]), strength_noise=True)
    assert scaled.check(X[:10], Y[:10]).interpolating == [[], []]


def _packed_runs(theta, s, seeds, effect_slope=2.0):
    """Readings of a 3-reading curve whose increments are 1 + theta + packing, 0.5 theta + packing
    and effect_slope s + 0.2 s packing (the effect only in the last, its scatter growing with s);
    the packing offsets are drawn from the seed, so that a run and its partner share them."""
    rows = []
    for t, a, seed in zip(theta, s, seeds):
        e = np.random.default_rng(int(seed)).normal(0.0, 0.5, 3)
        rows.append(np.cumsum([1 + t + e[0], 0.5 * t + e[1], effect_slope * a + 0.2 * a * e[2]]))
    return np.array(rows)


def _paired_setup():
    blocks = [slice(0, 3)]
    tb = np.tile(np.linspace(0.0, 1.0, 8), 3)  # replicated: the base's GP must see its packing scatter
    base = designs.CurveEmulator(tb[:, None], _packed_runs(tb, np.zeros(24), range(24)),
                                 coordinates=Coordinates.increments(blocks))
    X = emulator.latin_hypercube([(0.0, 1.0)] * 2, 14, 5)
    seeds = np.arange(100, 114)
    effect = _packed_runs(X[:, 0], X[:, 1], seeds)
    partner = _packed_runs(X[:, 0], np.zeros(14), seeds)
    paired = designs.PairedCurveEmulator(base, X, effect, partner, tb[:, None])
    return base, paired, X, effect, blocks


def test_paired_emulator_leaves_what_the_effect_cannot_move_to_the_base_and_finds_the_effect():
    base, paired, X, effect, blocks = _paired_setup()
    U = np.array([[0.2, 0.0], [0.2, 0.9], [0.7, 0.5], [0.9, 1.0]])
    inc, _ = paired.predict_increments(U)
    # the first two increments: the differences of the pairs are exactly 0, not emulated
    assert not paired.delta.varying[:2].any() and paired.delta.varying[2]
    assert np.array_equal(inc[:, :2], base.predict_increments(U[:, :1])[0][:, :2])
    # the effect's shift from the pairs, packing-free: 2 s (its scatter is 0.1 s here)
    shift = inc[:, 2] - paired.predict_increments(np.column_stack([U[:, 0], np.zeros(4)]))[0][:, 2]
    assert np.allclose(shift, 2.0 * U[:, 1], atol=0.15)
    # readings: the base's readings plus the summed shift
    assert np.allclose(paired.predict_mean(U), base.predict_mean(U[:, :1]) + np.cumsum(inc - np.column_stack(
        [inc[:, :2], base.predict_increments(U[:, :1])[0][:, 2]]), axis=1))
    # unpaired, the same runs with the base's leave packing scatter in the shift of the first increment
    tb = np.tile(np.linspace(0.0, 1.0, 8), 3)
    Xu = np.vstack([X, np.column_stack([tb, np.zeros(24)])])
    Yu = np.vstack([effect, _packed_runs(tb, np.zeros(24), range(24))])
    unpaired = designs.CurveEmulator(Xu, Yu, coordinates=Coordinates.increments(blocks), strength_noise=True)
    moved = unpaired.predict_increments(U[[1]])[0][0, 0] - unpaired.predict_increments(U[[0]])[0][0, 0]
    assert abs(moved) > 0.1  # 0.45 with these seeds, where the paired emulator moves it by exactly 0


def test_paired_emulator_check_covers_new_unpaired_runs_and_refuses_a_wrong_effect():
    base, paired, X, effect, blocks = _paired_setup()
    Xh = emulator.latin_hypercube([(0.0, 1.0)] * 2, 40, 9)
    good = paired.check(Xh, _packed_runs(Xh[:, 0], Xh[:, 1], range(500, 540)))
    assert good.coverage_95 >= 0.85 and len(good.interpolating) == 2
    with pytest.raises(emulator.EmulatorInvalid, match="interval covers"):
        paired.check(Xh, _packed_runs(Xh[:, 0], Xh[:, 1], range(500, 540), effect_slope=6.0))


def test_paired_design_gives_each_candidate_training_run_a_partner_on_the_same_packing():
    from rockfill.diagnosis.model.candidates import CalibrationParameter, Candidate
    space = designs.Space([CalibrationParameter("test.bond_strength", 1e6, 1e7, True)],
                            [Candidate("weakeningLoss", 0.9), Candidate("corrosionRate", 1.0)])
    sizes = designs.DesignSizes(base_train=4, candidate_train=5, holdout=3, paired=False)
    plain = designs.design_points(space, designs.Design.make(space, sizes))
    sizes.paired = True
    entries, points = designs.design_points(space, designs.Design.make(space, sizes))
    n = len(plain[0])
    assert points[:n] == plain[1][:n] or all(  # the unpaired runs are unchanged (cached runs reused)
        np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2] for a, b in zip(points[:n], plain[1]))
    runs = [i for i, e in enumerate(entries[:n]) if e[0] != designs.BASE and e[1] == "train"]
    assert len(entries) == n + len(runs) == n + 10
    for i, j in zip(runs, range(n, len(entries))):
        assert entries[j][0] == entries[i][0] and entries[j][1] == "pair"
        assert np.array_equal(points[j][0], points[i][0]) and points[j][1] == {} and points[j][2] == points[i][2]
        assert points[i][1] and points[i][1][entries[i][0]] > 0
