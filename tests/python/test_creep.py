"""E2 (stress corrosion) on loaded grains: a hold stage made of log-spaced lab-time increments,
each followed by mechanical re-equilibration, gives settlement that grows roughly linearly in
log t (the rockfill creep law, Oldecop & Alonso 2007), on average over grains."""
import math

import numpy as np

import rockfill as rf
from rockfill.protocol import holds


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


# The claim is about the expected behaviour of a grain, so it is tested on a fixed set of grains
# (seeds of the radius scatter), each held under the same protocol (test docstring).
SEEDS = (1, 2, 3, 4, 5)
EQUILIBRATION_STEPS = 1500  # per lab-time increment (2000 and 5000 gave about the same breaks and
                            # settlements; a collapse still moving at its end goes on in the next)
FIRST_INCREMENT = 1e-2      # s; the first delayed break comes at 0.1-0.18 s
E2 = dict(corrosionRate=1.0, corrosionExponent=4.0, corrosionThreshold=0.1)


def creep_curve(seed, effect=E2, steps=EQUILIBRATION_STEPS, first=FIRST_INCREMENT):
    """One grain held under its load for 1e7 s of lab time (log-spaced increments from `first`,
    4 per decade), its bonds' strengths such that the most stressed bond sits at 90 % of its
    strength. Rows: lab time [s], platen settlement [m], delayed breaks since the hold began."""
    S, platen = loaded_grain(seed=seed)
    S.run(30000)  # settle under the load
    b = S.bonds()
    intact = b["intact"] == 1
    S.setBondProperties(tensile=b["sigma"][intact].max() / 0.9)
    if effect:
        S.setEffect(**effect)
    y0 = S.bodyPositions()[platen, 1]
    broken0 = S.nBrokenBonds
    rows = []
    holds.hold(S, 1e7, first=first, per_decade=4, equilibrate=lambda s: s.run(steps),
               on_step=lambda s: rows.append((s.labTime, y0 - s.bodyPositions()[platen, 1], s.nBrokenBonds - broken0)))
    return np.array(rows)


def creep_fit(curves):
    """Checks each grain crept (delayed breaks, settlement), then fits the grains' mean
    normalised settlement (each grain's settlement over its final one) against log10 t, from
    the last increment before the first delayed break to the one by which 90 % of the breaks
    (each grain's count over its final one, averaged) had happened. Returns the window (lab
    times, number of increments), the slope per log10 cycle and R2."""
    t = curves[0][:, 0]
    for c in curves:
        assert c[-1, 2] >= 20, "delayed breaks did happen"
        assert c[-1, 1] > 20 * abs(c[0, 1]), "and the platen settled"
    settle = np.mean([c[:, 1] / c[-1, 1] for c in curves], axis=0)
    broken = np.mean([c[:, 2] / c[-1, 2] for c in curves], axis=0)
    i0 = np.flatnonzero(broken > 0)[0]
    assert i0 >= 1, "no break in the first increment: the breaks are delayed"
    i1 = np.flatnonzero(broken >= 0.9)[0]
    x, y = np.log10(t[i0 - 1:i1 + 1]), settle[i0 - 1:i1 + 1]
    slope, icpt = np.polyfit(x, y, 1)
    r2 = 1 - np.var(y - (slope * x + icpt)) / np.var(y)
    return dict(t0=t[i0 - 1], t1=t[i1], increments=i1 - i0 + 1, slope=slope, r2=r2)


def test_hold_under_load_creeps_linearly_in_log_time():
    """Settlement under a held load grows roughly linearly in log t over the window where the
    delayed breaks happen: tested on the mean normalised settlement of five grains.

    Why not one grain (numbers with the former 5000 steps per increment): a single grain's
    settlement is a staircase, a few collapses carrying
    most of it (seed 3: 104 of its 167 um in one increment at 1e3 s), while its delayed breaks
    grow steadily in log t (seed 1: 4, 18, 31, 42, 51 breaks by 1, 10, 100, 1e3, 1e4 s). So
    the R2 of one grain's curve is decided by where its largest collapse falls: with the
    accelerating E2 law, seeds 1-6 gave 0.84, 0.84, 0.44, 0.86, 0.55, 0.88 over the window from
    the first break to 90 % of the final settlement (itself moved by a late collapse: seed 1
    settled another 12 um at 1.8e6 s). The claim is about the expected behaviour, so five
    grains are pooled; each one's settlement and break count are divided by their final values,
    so that every grain weighs the same (unnormalised, one grain that collapsed through, seed 13
    with 1.2 mm against 15-330 um for the other seeds of 1-16, would set the mean). The window
    ends where 90 % of the breaks had happened: the last 10 % are spread over 5.6e4-1e7 s, so
    the fit would otherwise be made on plateaus.

    Measured (1500 steps per increment, as here): seeds 1-5, R2 0.939 over 0.1 s - 5.6e4 s
    (5.75 decades, 23 increments); over all 4368 sets of 5 of seeds 1-16: median 0.961, 5th
    percentile 0.90, minimum 0.815, 0.5 % of the sets below the limit 0.85 (2000 steps and
    increments from 1e-3 s: median 0.964, 0.2 % below; 5000 steps, sets of 5 of seeds 1-12:
    median 0.951, 1.4 % below). The test fails without creep: with E2 off no bond breaks in the
    hold (the platen moves by less than 1 um); with an instantaneous law (corrosionRate 1e12:
    every bond above the threshold breaks as soon as it is loaded) half of the breaks happen in
    the first increment and 90 % by 0.06 s, so the grains settle at once (no delay, no window
    of two decades). Five grains take about 1.7 times as long as the single grain did."""
    curves = [creep_curve(seed) for seed in SEEDS]
    f = creep_fit(curves)
    print(f"creep window {f['t0']:.3g}-{f['t1']:.3g} s ({f['increments']} increments), "
          f"{f['slope']:.3g} of the final settlement per log10 cycle, R2 {f['r2']:.3f}")
    assert f["increments"] >= 8, "the creep window spans at least two decades"
    assert f["slope"] > 0
    assert f["r2"] > 0.85
