"""Run an engine-neutral case (docs/case-format.md) with the rockfill engine.

The stock-YADE counterpart is ``yade_case_runner.py``; both return the same columns, so the two
engines can be compared on identical input.
"""
import time as _time

import numpy as np

import rockfill as rf

from rockfill.engines import rockfill_scene


def build_scene(case, bonded_material=False):
    """A rockfill Scene set up from a case dict (bodies, walls, engines, dt), through our one
    scene builder (rockfill_scene.build_scene). With bonded_material=True the disks get a
    BondedClumpMat even if the case lists no bonds (so that S.bondGrains can bond them; bond
    properties are the material defaults). Returns (S, disk_of_input, bodies)."""
    m = case["material"]
    d = case["disks"]
    bonds = case.get("bonds")
    pairs = None
    if bonds:
        # The case gives bond stiffness and strength as forces (per displacement); ours are
        # stresses: divide by the bond area A = 2 lambda min(rA, rB) (exact when all bonded
        # pairs have the same radii, e.g. a single pair).
        lam = float(bonds.get("radius_multiplier", 0.5))
        pairs = np.asarray(bonds["pairs"], dtype=np.int64).reshape(-1, 2).T
        rr = np.asarray(d["r"], dtype=float)
        area = float(np.mean(2 * lam * np.minimum(rr[pairs[0]], rr[pairs[1]])))
        material = rf.BondedClumpMat(
            density=m["density"], kn=m["kn"], ks=m["ks"], mu=m["mu"], bondKn=bonds["kn"] / area,
            bondKs=bonds["ks"] / area, bondTensile=bonds["normal_strength"] / area,
            bondShear=bonds["shear_strength"] / area, radiusMultiplier=lam)
    else:
        cls = rf.BondedClumpMat if bonded_material else rf.FrictMat
        material = cls(density=m["density"], kn=m["kn"], ks=m["ks"], mu=m["mu"])
    walls = [rockfill_scene.Wall(w["point"], w["normal"], rf.FrictMat(density=m["density"], kn=w["kn"], ks=w["ks"], mu=w["mu"]),
                                 velocity=w.get("velocity", [0.0, 0.0])) for w in case.get("walls", [])]
    r = np.asarray(d["r"], dtype=float)
    built = rockfill_scene.build_scene(d["x"], d["y"], r, d.get("clump", [-1] * len(r)), material, walls, bonds=pairs)
    S, disk_of_input = built.S, built.disk_of_input
    disk_body = S.diskBodies()
    vx = np.asarray(d.get("vx", np.zeros(len(r))), dtype=float)
    vy = np.asarray(d.get("vy", np.zeros(len(r))), dtype=float)
    om = np.asarray(d.get("omega", np.zeros(len(r))), dtype=float)
    seen = set()
    for i in np.argsort(disk_of_input, kind="stable"):  # scene order: the first member's value sets the clump's velocity
        b = int(disk_body[disk_of_input[i]])
        if b in seen:
            continue
        seen.add(b)
        if vx[i] or vy[i] or om[i]:
            S.setBodyVelocity(b, float(vx[i]), float(vy[i]), float(om[i]))
    fixed = np.asarray(d.get("fixed", np.zeros(len(r))), dtype=bool)
    for i in np.flatnonzero(fixed):  # prescribed motion: all DOFs blocked, velocity kept
        S.setBodyBlocked(int(disk_body[disk_of_input[i]]), rf.BLOCK_X | rf.BLOCK_Y | rf.BLOCK_ROT)
    S.engines = rf.defaultEngines(damping=float(case.get("damping", 0.0)),
                                  gravity=tuple(case.get("gravity", (0.0, 0.0))),
                                  verletDist=float(case.get("verletDist", -0.5)))
    if fixed.any() and np.all(fixed[_first_of_each_body(disk_body, disk_of_input)]):
        S.setDtUnchecked(float(case["dt"]))  # every body prescribed: no critical step applies
    else:
        S.dt = float(case["dt"])
    return S, disk_of_input, built.bodies


def _first_of_each_body(disk_body, disk_of_input):
    """Input indices of one disk per body."""
    body_of_input = disk_body[disk_of_input]
    _, first = np.unique(body_of_input, return_index=True)
    return first


def scene_to_case(S, case, steps, wall_velocities=None):
    """The scene's current state as a case: same materials and walls (at their current
    positions), bodies at rest, clumps kept. ``wall_velocities`` maps wall index -> (vx, vy);
    other walls are at rest."""
    xy = S.diskPositions()
    body = S.diskBodies()
    nd = S.bodyNDisks()
    out = dict(case)
    out["disks"] = {"x": xy[:, 0].tolist(), "y": xy[:, 1].tolist(), "r": S.diskRadii().tolist(),
                    "clump": [int(c) for c in np.where(nd[body] > 1, body, -1)]}
    wv = wall_velocities or {}
    walls = []
    for i, w in enumerate(case.get("walls", [])):
        w = dict(w)
        w["point"] = [float(v) for v in S.wallPoint(i)]
        w["velocity"] = [float(v) for v in wv.get(i, (0.0, 0.0))]
        walls.append(w)
    out["walls"] = walls
    out["steps"] = int(steps)
    out["record_every"] = min(int(case.get("record_every", steps)), int(steps))
    return out


def run_case_rockfill(case, steps=None):
    """Run the case; returns a dict of numpy columns (step, time, wall forces, tracked bodies)
    as in docs/case-format.md, plus 'wall_seconds'."""
    S, disk_of_input, _ = build_scene(case)
    nsteps = int(case["steps"] if steps is None else steps)
    every = int(case.get("record_every", 1))
    track = [int(j) for j in case.get("track", [])]
    track_body = [int(S.diskBody(int(disk_of_input[j]))) for j in track]
    rows = []

    def record():
        row = [S.iter, S.time]
        for w in range(S.nWalls):
            row += list(S.wallForce(w))
        if track_body:
            p, v = S.bodyPositions(), S.bodyVelocities()
            for b in track_body:
                row += [p[b, 0], p[b, 1], v[b, 0], v[b, 1]]
        if case.get("bonds"):
            row.append(S.nIntactBonds)
        rows.append(row)

    t0 = _time.perf_counter()
    record()
    done = 0
    while done < nsteps:
        n = min(every, nsteps - done)
        S.run(n)
        done += n
        record()
    elapsed = _time.perf_counter() - t0
    cols = ["step", "time"]
    for w in range(S.nWalls):
        cols += [f"wall{w}_fx", f"wall{w}_fy"]
    for j in track:
        cols += [f"body{j}_x", f"body{j}_y", f"body{j}_vx", f"body{j}_vy"]
    if case.get("bonds"):
        cols.append("intact_bonds")
    a = np.array(rows, dtype=float)
    out = {c: a[:, i] for i, c in enumerate(cols)}
    out["wall_seconds"] = elapsed
    return out
