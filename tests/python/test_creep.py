"""E2 (stress corrosion) on a loaded grain: a hold stage made of log-spaced lab-time increments,
each followed by mechanical re-equilibration, gives settlement that grows roughly linearly in
log t (the rockfill creep law, Oldecop & Alonso 2007)."""
import math

import numpy as np

import rockfill as rf
from rockfill import holds


def loaded_grain(rows=10, cols=14, r=0.005, seed=1):
    """A hex-packed grain of single-disk clumps (slightly scattered radii, so bond stresses
    spread) on a floor, under a heavy platen held by gravity: a constant load."""
    rng = np.random.default_rng(seed)
    S = rf.Scene()
    bm = S.addMaterial(rf.BondedClumpMat(density=2000, kn=1e7, ks=1e7, mu=0.5, bondKn=2e9, bondKs=2e9,
                                         bondTensile=2e5, bondShear=1e9, radiusMultiplier=0.5))
    wm = S.addMaterial(rf.FrictMat(density=2000, kn=1e7, ks=1e7, mu=0.5))
    pm = S.addMaterial(rf.FrictMat(density=2e6, kn=1e7, ks=1e7, mu=0.5))
    xs, ys = [], []
    for j in range(rows):
        for i in range(cols - (j % 2)):
            xs.append(0.05 + (2 * i + (j % 2)) * r)
            ys.append(r + j * math.sqrt(3) * r)
    xs, ys = np.array(xs), np.array(ys)
    S.addDisks(xs, ys, r * (1 - 0.03 * rng.random(len(xs))), bm)
    S.setGrains(np.zeros(len(xs)))
    S.addWall(0, 0, 0, 1, wm)
    top = ys.max() + r
    S.appendClumped([(x, top + 0.5 * r + 1e-4) for x in 0.05 - r + 2 * r * np.arange(cols + 1)], [r] * (cols + 1), pm)
    platen = S.nBodies - 1
    S.setBodyBlocked(platen, rf.BLOCK_X | rf.BLOCK_ROT)
    S.engines = rf.defaultEngines(damping=0.7, gravity=(0, -9.81))
    assert S.bondGrains(0.05) > 100
    S.dt = 0.5 * S.criticalDt()
    return S, platen


def test_hold_under_load_creeps_linearly_in_log_time():
    S, platen = loaded_grain()
    S.run(30000)  # settle under the load
    b = S.bonds()
    intact = b["intact"] == 1
    # Strengths such that the most stressed intact bond sits at 90 % of its strength.
    S.setBondProperties(tensile=b["sigma"][intact].max() / 0.9)
    S.setEffect(corrosionRate=1.0, corrosionExponent=4.0, corrosionThreshold=0.1)
    y0 = S.bodyPositions()[platen, 1]
    broken0 = S.nBrokenBonds
    rows = []
    holds.hold(S, 1e7, first=1e-3, per_decade=4, equilibrate=lambda s: s.run(5000),
               on_step=lambda s: rows.append((s.labTime, y0 - s.bodyPositions()[platen, 1], s.nBrokenBonds - broken0)))
    a = np.array(rows)
    settle, broken = a[:, 1], a[:, 2]
    assert broken[-1] >= 20  # delayed breaks did happen
    assert settle[-1] > 20 * abs(settle[0])  # and the platen settled
    # From the first delayed break until 90 % of the final settlement: linear in log t.
    i0 = np.flatnonzero(broken > 0)[0]
    i1 = np.flatnonzero(settle >= 0.9 * settle[-1])[0]
    assert i1 - i0 >= 8, "the creep window spans at least two decades"
    x, y = np.log10(a[i0 - 1:i1 + 1, 0]), settle[i0 - 1:i1 + 1]
    slope, icpt = np.polyfit(x, y, 1)
    r2 = 1 - np.var(y - (slope * x + icpt)) / np.var(y)
    print(f"creep window {a[i0 - 1, 0]:.3g}-{a[i1, 0]:.3g} s, {slope:.3g} m per log10 cycle, R2 {r2:.3f}")
    assert slope > 0
    assert r2 > 0.85
