"""Preparation and the equilibrium policy: servo-then-hold on a model system, the bond stiffness
a test's specimen is prepared with, and the internal pressure and grain coordination that
judge the packing (docs/oedometer.md)."""
import numpy as np
import pytest

from rockfill.protocol import equilibrium
from rockfill.inputs import params
from rockfill.specimen import cache


class Creeping:
    """A model packing: while servoed the wall stress climbs to the target; while held it relaxes
    by `relax` of the way to `floor` per step and the unbalanced force decays by `decay`."""

    def __init__(self, target, floor, relax=0.0, decay=0.99):
        self.sigma, self.target, self.floor, self.relax, self.decay = 0.0, target, floor, relax, decay
        self.unb, self.held, self.log = 1.0, False, []

    def run(self, n):
        for _ in range(n):
            if self.held:
                self.sigma += self.relax * (self.floor - self.sigma)
                self.unb *= self.decay
            else:
                self.sigma += 0.01 * (self.target - self.sigma)
                self.unb = 1.0  # the moving walls agitate the packing
        self.log.append(self.held)

    def hold(self, flag):
        self.held = flag


def policy(m, max_steps=200_000):
    return equilibrium.servo_then_hold(m.run, lambda: m.sigma, lambda: m.unb, m.hold, m.target, 0.01, 0.01,
                                       max_steps, chunk=100)


def test_servo_then_hold_converges_only_with_the_walls_held():
    m = Creeping(5e3, floor=5e3)  # a jammed packing: holding keeps the stress
    steps, ok = policy(m)
    assert ok and m.log[-1] is True  # the converging chunk ran with the walls held
    assert not m.held  # the servo has the walls again on return
    # While servoed the unbalanced force stays at 1, so convergence needed held chunks.
    assert sum(m.log) >= 5 and steps < 200_000


def test_servo_then_hold_resumes_the_servo_when_the_packing_creeps_away():
    m = Creeping(5e3, floor=0.0, relax=0.02)  # never jammed: holding lets the stress fall to 0
    steps, ok = policy(m, max_steps=50_000)
    assert not ok and steps == 50_000
    switches = sum(a != b for a, b in zip(m.log, m.log[1:]))
    assert switches > 10  # hold, creep out of tolerance, servo, hold, ...
    assert not m.held


def test_servo_then_hold_at_rest_false_ends_when_the_target_is_reached():
    """loading.stage_end = 'stress' (at_rest=False): the stage ends at the first check with the
    stress within tolerance, the walls never held and the unbalanced force not looked at, even
    for a packing that would creep away if held."""
    m = Creeping(5e3, floor=0.0, relax=0.02)
    steps, ok = equilibrium.servo_then_hold(m.run, lambda: m.sigma, lambda: 1.0, m.hold, m.target, 0.01, 0.01,
                                            200_000, chunk=100, at_rest=False)
    assert ok and not any(m.log) and not m.held
    assert abs(m.sigma - 5e3) <= 0.01 * 5e3
    # the first chunk within the tolerance: the one before was not
    assert steps == 100 * len(m.log) and len(m.log) > 1
    # at_rest=True on the same model never converges (held, it creeps out of tolerance)
    m2 = Creeping(5e3, floor=0.0, relax=0.02)
    assert policy(m2, max_steps=20_000) == (20_000, False)


def test_servo_then_hold_bad_arguments():
    m = Creeping(5e3, 5e3)
    with pytest.raises(ValueError, match="tolerance"):
        equilibrium.servo_then_hold(m.run, lambda: 0.0, lambda: 0.0, m.hold, 5e3, 0.0, 0.01, 100)


def test_specimen_cache_key_covers_the_preparation_bond_stiffness(tmp_path):
    p = params.load_study()
    a = cache.specimen_path(p, 0.05, 1, str(tmp_path))
    b = cache.specimen_path(p, 0.05, 1, str(tmp_path), bond_stiffness=0.95e8)
    c = cache.specimen_path(p, 0.05, 1, str(tmp_path), bond_stiffness=1.1e8)
    assert len({a, b, c}) == 3 and "_kb9.5e+07_" in b


def test_preparation_bond_stiffness_of_a_test():
    """A test's specimen is prepared with its own bond stiffness (bond_stiffness_by_test, as the
    study prepared each test); a protocol file whose name is not in the table, or a shared
    specimen (--shared-specimen), is prepared with preparation.bond_stiffness (None: the
    parameter file's value, the specimen cache's key without a stiffness)."""
    p = params.load_study()
    assert cache.preparation_bond_stiffness(p, "MINE.1") is None
    assert cache.preparation_bond_stiffness(p, "DU50.3") == p["bond_stiffness_by_test"]["DU50.3"] == 1.1e8
    assert cache.preparation_bond_stiffness(p, "DU50.3", shared=True) is None
    assert cache.preparation_bond_stiffness(p) is None


def _two_grain_scene(overlap, inner=0.0):
    """Two grains of two bonded disk-clumps each, the grains pressed together along x by
    `overlap` and the clumps of grain 0 by `inner`; walls far away. Returns (S, walls, centres
    of the two grains)."""
    import rockfill as rf
    S = rf.Scene()
    m = S.addMaterial(rf.BondedClumpMat(density=2000.0, kn=1e8, ks=0.0, mu=0.0, bondKn=1e9, bondKs=1e9,
                                        bondTensile=1e9, bondShear=1e9, radiusMultiplier=0.5))
    r = 0.01
    # grain 0: clumps at x = 0 and x = 2r (touching); grain 1 starts at 4r - overlap
    xs = np.array([0.0, 2 * r - inner, 4 * r - overlap, 6 * r - overlap])
    S.addClumps(xs, np.zeros(4), np.full(4, r), np.arange(4, dtype=float), m)
    S.setGrains(np.array([0.0, 0.0, 1.0, 1.0]))
    walls = rf.box(S, -1.0, -1.0, 1.0, 1.0, m)
    S.bondGrains(0.01)
    S.engines = rf.defaultEngines(damping=0.7)
    S.dt = 0.1 * S.criticalDt()
    S.run(1)
    return S, walls, np.array([[r - inner / 2, 0.0], [5 * r - overlap, 0.0]])


def test_internal_pressure_is_the_love_weber_sum_between_grains():
    from rockfill.specimen import builder
    S, walls, centre = _two_grain_scene(overlap=1e-5)
    c = S.contacts()
    g = S.bodyGrains()[S.diskBodies()]
    between = g[c["a"]] != g[c["b"]]
    assert between.sum() == 1
    f = float(np.hypot(c["fx"][between], c["fy"][between])[0])
    assert f > 0
    # p = f |l| / (2 A): one contact, branch vector between the grain centroids (4r - overlap),
    # box 2 m x 2 m. Forces inside grain 0 and 1 (their contact and bond) are left out.
    pos = S.bodyPositions()  # equal clumps: a grain's centroid is the mean of its two clumps'
    assert np.allclose([pos[:2].mean(0), pos[2:].mean(0)], centre, atol=1e-6)
    l = pos[2:].mean(0) - pos[:2].mean(0)
    expected = (c["fx"][between][0] * l[0] + c["fy"][between][0] * l[1]) / (2.0 * 4.0)
    assert expected == pytest.approx(f * (centre[1, 0] - centre[0, 0]) / 8.0, rel=1e-4)
    assert builder.internal_pressure(S, walls) == pytest.approx(expected, rel=1e-9)
    assert builder.grain_coordination(S) == pytest.approx(1.0)  # one contact each


def test_internal_pressure_ignores_forces_inside_a_grain():
    from rockfill.specimen import builder
    S, walls, _ = _two_grain_scene(overlap=-1e-3, inner=1e-5)  # grains apart, grain 0 squeezed
    c = S.contacts()
    assert c["fn"].max() == pytest.approx(1e8 * 1e-5 / 2, rel=1e-3)  # grain 0 squeezed (kn in series)
    assert builder.internal_pressure(S, walls) == 0.0
    assert builder.grain_coordination(S) == 0.0


def test_a_body_outside_any_grain_counts_as_a_grain_of_its_own():
    from rockfill.specimen import builder
    S, walls, _ = _two_grain_scene(overlap=1e-5)
    S.setGrains(np.array([0.0, 0.0, -1.0, -1.0]))  # clumps 2 and 3: free bodies, no grain
    S.run(1)
    c = S.contacts()
    body = S.diskBodies()
    pos = S.bodyPositions()
    centre = {0: pos[:2].mean(0), 2: pos[2], 3: pos[3]}  # grain 0; the free clumps on their own
    key = {0: 0, 1: 0, 2: 2, 3: 3}
    expected = 0.0
    for a, b, fx, fy in zip(body[c["a"]], body[c["b"]], c["fx"], c["fy"]):
        if key[a] != key[b]:  # between grain 0 and clump 2, and between clumps 2 and 3
            l = centre[key[b]] - centre[key[a]]
            expected += (fx * l[0] + fy * l[1]) / 8.0
    assert expected > 0 and ((body[c["a"]] == 1) & (body[c["b"]] == 2)).sum() == 1
    assert builder.internal_pressure(S, walls) == pytest.approx(expected, rel=1e-6)


# ---------------------------------------------------------------- the study's preparation
def test_preparation_keeps_the_lateral_walls_and_compacts_vertically(small_specimen):
    """The lateral walls stay at the box's width; only the top and bottom walls closed; the
    grains reached the coordination the compaction aims at; no bond broke."""
    p, spec, _ = small_specimen
    x0, x1, y0, y1 = spec.box()
    assert (x0, x1) == (0.0, pytest.approx(p["box"]["width"] * 0.05 ** 0.5, rel=1e-12))
    assert y1 - y0 < p["box"]["height"] * 0.05 ** 0.5  # compacted vertically
    assert spec.header["grain_coordination"] >= p["preparation"]["coordination"]
    assert np.all(spec.a["bond_intact"] == 1)
    assert spec.header["density_scaling"] == p["preparation"]["density_scaling"]


def test_void_ratios_on_sub_disks_and_envelopes_are_one_box(small_specimen):
    """The 19 sub-disks of radius 0.2 R fill 0.76 of their envelope, so (e + 1) * 0.76 =
    e_envelope + 1 in the same box."""
    _, spec, _ = small_specimen
    assert (spec.void_ratio() + 1.0) * 0.76 == pytest.approx(spec.envelope_void_ratio() + 1.0, rel=1e-12)
    assert spec.header["envelope_void_ratio"] == pytest.approx(spec.envelope_void_ratio())


def test_test_scene_keeps_the_preparations_contact_forces(small_specimen):
    """Built from the preparation's scene with its materials switched keeping the forces: the
    contact and wall forces after one step are the preparation's, although the contact
    stiffness falls 2.5-fold and the walls' rises 40-fold."""
    import rockfill as rf
    p, spec, _ = small_specimen
    forces = {}
    for stage in ("preparation", "test"):
        S, walls = spec.scene(p, stage=stage)
        S.engines = rf.defaultEngines(damping=0.7)
        S.dt = 1e-3 * S.criticalDt()  # one tiny step: forces from the stored geometry
        S.step()
        c = S.contacts()
        forces[stage] = (c["fn"][c["fn"] > 0], S.wallForces())
    fn_p, w_p = forces["preparation"]
    fn_t, w_t = forces["test"]
    assert len(fn_p) == len(fn_t) > 10
    np.testing.assert_allclose(fn_t, fn_p, rtol=1e-6)
    np.testing.assert_allclose(w_t, w_p, rtol=1e-6, atol=1e-9 * np.abs(w_p).max())
