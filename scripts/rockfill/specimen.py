"""The study's specimen (SPEC 4): random exo-disks, radius expansion, hexagonal sub-disk packing,
clumps of about 10 mm, bonds within grains, equilibrium at 5 kPa with the preparation
properties. Saved to and loaded from a versioned, checksummed file (docs/specimen-format.md).

    spec = specimen.build(params.load_study(), scale=0.05, seed=1)
    spec.save("out/specimen.npz");  spec = specimen.load("out/specimen.npz")
    S, walls = spec.scene(params, stage="test")
"""
import hashlib
import io
import json
import math
import time
import zipfile

import numpy as np

import rockfill as rf

from . import equilibrium
from .atomic import atomic_write_bytes
from .params import InputFileError

FORMAT = "rockfill-specimen/1"
ARRAYS = ("disk_x", "disk_y", "disk_r", "disk_clump", "clump_grain", "bond_a", "bond_b", "bond_fn", "bond_fs",
          "bond_moment", "bond_intact", "bond_damage", "wall_point")
LEFT, RIGHT, BOTTOM, TOP = range(4)


class PreparationError(RuntimeError):
    """Specimen preparation did not reach its goal (the message says which and why)."""


# ---------------------------------------------------------------- geometry helpers
def exo_radii(p, n, rng):
    g = p["grains"]
    lo, hi = g["radius_min"], g["radius_max"]
    if g["radius_distribution"] == "log-uniform":
        r = np.exp(rng.uniform(math.log(lo), math.log(hi), n))
    else:
        r = rng.uniform(lo, hi, n)
    return np.sort(r)[::-1]


def place_without_overlap(radii, width, height, rng, attempts=20000):
    """Random sequential placement (largest first) inside [0, W] x [0, H], no overlap."""
    n = len(radii)
    cell = 2 * radii.max()
    nx, ny = int(width / cell) + 1, int(height / cell) + 1
    grid = {}
    xy = np.zeros((n, 2))
    for i, r in enumerate(radii):
        for _ in range(attempts):
            x, y = rng.uniform(r, width - r), rng.uniform(r, height - r)
            cx, cy = int(x / cell), int(y / cell)
            ok = True
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                    for j in grid.get((gx, gy), ()):
                        if (xy[j, 0] - x) ** 2 + (xy[j, 1] - y) ** 2 < (radii[j] + r) ** 2:
                            ok = False
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                xy[i] = (x, y)
                grid.setdefault((cx, cy), []).append(i)
                break
        else:
            raise PreparationError(f"could not place exo-disk {i + 1} of {n} without overlap in {attempts} tries: "
                                   f"too many grains for the box (lower grains.count or grains.undersize)")
    return xy


def hex_subdisks(R, ratio, angle):
    """Centres (k, 2) of a hexagonal close packing of disks of radius ratio*R whose disks stay
    inside the exo-disk of radius R (centre distance <= R - r), rotated by `angle`."""
    r = ratio * R
    reach = R - r + 1e-9 * R
    n = int(reach / (2 * r)) + 2
    pts = []
    for j in range(-n, n + 1):
        for i in range(-n, n + 1):
            x, y = 2 * r * (i + 0.5 * j), 2 * r * (math.sqrt(3) / 2) * j
            if x * x + y * y <= reach * reach:
                pts.append((x, y))
    pts = np.array(pts)
    c, s = math.cos(angle), math.sin(angle)
    return pts @ np.array([[c, s], [-s, c]]), r


def group_clumps(centres, r, size, rng):
    """Greedy clump logic: from the least-connected free sub-disk, grow a clump by the touching
    free neighbour nearest to the clump's centroid while the largest centre-to-centre distance
    stays <= size. Returns a clump label per sub-disk (0..)."""
    k = len(centres)
    d = np.linalg.norm(centres[:, None, :] - centres[None, :, :], axis=2)
    touching = (d < 2 * r * 1.001) & ~np.eye(k, dtype=bool)
    label = np.full(k, -1)
    nxt = 0
    while (label < 0).any():
        free = np.flatnonzero(label < 0)
        nfree = touching[np.ix_(free, free)].sum(axis=1)
        cand = free[nfree == nfree.min()]
        seed = int(rng.choice(cand))
        members = [seed]
        label[seed] = nxt
        while True:
            near = np.flatnonzero((label < 0) & touching[members].any(axis=0))
            near = [j for j in near if d[j, members].max() <= size]
            if not near:
                break
            cen = centres[members].mean(axis=0)
            dist = np.array([np.linalg.norm(centres[j] - cen) for j in near])
            best = np.flatnonzero(dist <= dist.min() * (1 + 1e-9))
            j = int(near[int(rng.choice(best))])
            members.append(j)
            label[j] = nxt
        nxt += 1
    return label


def _force_preserving_shift(overlaps, k_old, k_new, iterations=100):
    """The outward wall shift s with k_new * sum((d - s)+) = k_old * sum(d) over the overlaps d."""
    if len(overlaps) == 0 or k_new <= k_old:
        return 0.0
    want = k_old * float(np.sum(overlaps))
    lo, hi = 0.0, float(np.max(overlaps))
    for _ in range(iterations):  # the force falls monotonically with s
        mid = 0.5 * (lo + hi)
        if k_new * float(np.sum(np.maximum(overlaps - mid, 0.0))) > want:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# ---------------------------------------------------------------- the specimen
class Specimen:
    """Arrays (see ARRAYS) plus a header: parameters, seed, scale, code version, statistics."""

    def __init__(self, arrays, header):
        self.a = arrays
        self.header = header

    # ---- numbers
    @property
    def n_disks(self):
        return len(self.a["disk_r"])

    @property
    def n_clumps(self):
        return len(self.a["clump_grain"])

    @property
    def n_grains(self):
        return int(self.a["clump_grain"].max()) + 1

    @property
    def n_bonds(self):
        return len(self.a["bond_a"])

    def box(self):
        w = self.a["wall_point"]
        return w[LEFT, 0], w[RIGHT, 0], w[BOTTOM, 1], w[TOP, 1]

    def test_box(self, p):
        """The box with the test properties: each wall moved out so that its total contact force
        stays what it was with the preparation's wall stiffness. The test walls are 400 times
        stiffer; left where they are, the preparation's wall overlaps would push the grains
        away from the walls at once and unload the specimen."""
        def series(a, b):
            return a * b / (a + b) if a + b > 0 else 0.0
        k_prep = series(p["preparation"]["wall_stiffness"], p["preparation"]["normal_stiffness"])
        k_test = series(p["test"]["wall_stiffness"], p["test"]["normal_stiffness"])
        a = self.a
        x, y, r = a["disk_x"], a["disk_y"], a["disk_r"]
        x0, x1, y0, y1 = self.box()
        out = []
        for gap, sign in ((x - x0, -1.0), (x1 - x, 1.0), (y - y0, -1.0), (y1 - y, 1.0)):
            delta = r - gap
            out.append(sign * _force_preserving_shift(delta[delta > 0], k_prep, k_test))
        return x0 + out[0], x1 + out[1], y0 + out[2], y1 + out[3]

    def void_ratio(self):
        """e = (box area - solid area) / solid area, solids = total (sub-)disk area."""
        x0, x1, y0, y1 = self.box()
        solid = float(np.sum(np.pi * self.a["disk_r"] ** 2))
        return ((x1 - x0) * (y1 - y0) - solid) / solid

    def bond_area_ref(self, p):
        """Reference bond area A = 2 lambda r_mean t, converting the study's bond stiffness,
        printed in N/m, to the law's stress per displacement (docs/study-parameters.md)."""
        return 2.0 * p["test"]["radius_multiplier"] * float(np.mean(self.a["disk_r"]))

    def bond_stiffness(self, p, value):
        """A bond stiffness of the parameter file in the law's Pa/m."""
        return value / self.bond_area_ref(p) if p["bond_stiffness_units"] == "N/m" else value

    # ---- a scene
    def scene(self, p, stage="test", bond_stiffness=None, threads=None):
        """A Scene of this specimen with the preparation or the test properties (materials and
        bond strengths; bond_stiffness in the parameter file's unit); bond forces restored; walls left, right, bottom, top (lateral ones
        marked for E4). Returns (S, wall ids)."""
        if stage not in ("preparation", "test"):
            raise ValueError(f"stage = {stage!r}: allowed 'preparation', 'test'")
        if threads:
            rf.setNumThreads(threads)
        q = p[stage]
        prep = p["preparation"]
        S = rf.Scene()
        ks = q["shear_stiffness"]
        kb = self.bond_stiffness(p, bond_stiffness or prep["bond_stiffness"])
        mat = S.addMaterial(rf.BondedClumpMat(
            density=p["density"], kn=q["normal_stiffness"], ks=ks, mu=q["friction"], bondKn=kb, bondKs=kb,
            bondTensile=q["bond_strength"], bondShear=q["bond_strength"], radiusMultiplier=q["radius_multiplier"]))
        wall_mu = q.get("wall_friction", 0.0)
        wmat = S.addMaterial(rf.FrictMat(density=p["density"], kn=q["wall_stiffness"], ks=q["wall_stiffness"] if ks > 0 else 0.0,
                                         mu=wall_mu))
        a = self.a
        S.addClumps(a["disk_x"], a["disk_y"], a["disk_r"], a["disk_clump"].astype(float), mat)
        S.setGrains(a["clump_grain"].astype(float))
        x0, x1, y0, y1 = self.box() if stage == "preparation" else self.test_box(p)
        walls = rf.box(S, x0, y0, x1, y1, wmat)
        S.setWallLateral(walls[LEFT], True)
        S.setWallLateral(walls[RIGHT], True)
        if self.n_bonds:
            S.addBonds(a["bond_a"], a["bond_b"])
            S.setBondState(a["bond_fn"], a["bond_fs"], a["bond_moment"], a["bond_intact"], a["bond_damage"])
        return S, walls

    # ---- file
    def _digest(self):
        h = hashlib.sha256()
        for k in ARRAYS:
            h.update(k.encode())
            h.update(np.ascontiguousarray(self.a[k]).tobytes())
        return h.hexdigest()

    def save(self, path):
        header = dict(self.header, format=FORMAT, sha256=self._digest())
        buf = io.BytesIO()
        np.savez_compressed(buf, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
                            **{k: self.a[k] for k in ARRAYS})
        atomic_write_bytes(path, buf.getvalue())


def load(path):
    """Read a specimen file; a file of another format version, truncated, altered, or whose arrays
    do not have the specimen layout (specimen_layout.py), is refused."""
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(bytes(z["header"]).decode())
            arrays = {k: z[k] for k in ARRAYS}
    except FileNotFoundError:
        raise InputFileError(f"{path}: no such specimen file") from None
    except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError, TypeError, AttributeError) as e:
        # TypeError, AttributeError: a single .npy array rather than an archive
        raise InputFileError(f"{path}: not a readable rockfill specimen (truncated or another kind of file): {e}") from None
    if not isinstance(header, dict):
        raise InputFileError(f"{path}: header: not a JSON object")
    if header.get("format") != FORMAT:
        raise InputFileError(f"{path}: specimen format {header.get('format')!r}; this version reads {FORMAT!r} "
                             f"(rebuild the specimen with this code)")
    spec = Specimen(arrays, header)
    if spec._digest() != header.get("sha256"):
        raise InputFileError(f"{path}: checksum mismatch: the specimen's arrays do not match its header (altered file)")
    from .specimen_layout import check_arrays
    check_arrays(path, arrays)
    return spec


# ---------------------------------------------------------------- building
def _equilibrate(S, threshold, min_steps, max_steps, chunk=500):
    done = 0
    while done < max_steps:
        S.run(chunk)
        done += chunk
        if done >= min_steps and S.unbalancedForce() < threshold:
            return done
    return done


def build(p, scale=1.0, seed=0, progress=None, bond_stiffness=None, monitor=None):
    """Build the specimen (deterministic per parameters, scale and seed). monitor(S, servo, steps),
    if given, is called after every 500-step chunk of the final equilibrium (diagnostics)."""
    if not (scale > 0 and math.isfinite(scale)):
        raise ValueError(f"scale = {scale!r}: must be > 0 (1 = the study's 0.5 m x 0.474 m box)")
    say = progress or (lambda msg: None)
    rng = np.random.default_rng(seed)
    g = p["grains"]
    width, height = p["box"]["width"] * math.sqrt(scale), p["box"]["height"] * math.sqrt(scale)
    n = max(1, int(round(g["count"] * scale)))
    R = exo_radii(p, n, rng)
    say(f"placing {n} exo-disks at {g['undersize']:.2f} of their size")
    xy = place_without_overlap(R * g["undersize"], width, height, rng)

    # 1. Exo-disks: expand to full size and cycle to equilibrium (generation properties).
    q = p["generation"]
    S = rf.Scene()
    m = S.addMaterial(rf.FrictMat(density=p["density"], kn=q["normal_stiffness"], ks=q["shear_stiffness"], mu=q["friction"]))
    wm = S.addMaterial(rf.FrictMat(density=p["density"], kn=q["wall_stiffness"], ks=q["shear_stiffness"], mu=q["friction"]))
    S.addDisks(xy[:, 0], xy[:, 1], R * g["undersize"], m)
    rf.box(S, 0.0, 0.0, width, height, wm)
    S.engines = rf.defaultEngines(damping=p["loading"]["damping"], timeStepper=0.5)
    S.dt = 0.5 * S.criticalDt()
    thr = p["loading"]["unbalanced_force"]
    for k, f in enumerate(np.linspace(g["undersize"], 1.0, 11)[1:]):
        for d in range(n):
            S.setFreeDiskRadius(d, float(R[d] * f))
        _equilibrate(S, thr, 500, 20000)
        say(f"expanding exo-disks: {f:.2f}")
    _equilibrate(S, thr, 2000, 200000)
    exo = S.diskPositions()

    # 2. Sub-disks in hexagonal close packing, grouped into clumps of about clump_size.
    size = g["clump_size"] + g["clump_size_tolerance"]
    xs, ys, rs, clump, clump_grain = [], [], [], [], []
    for i in range(n):
        c, r = hex_subdisks(R[i], g["subdisk_ratio"], rng.uniform(0, 2 * math.pi))
        lab = group_clumps(c, r, size, rng)
        order = np.argsort(lab, kind="stable")
        base = len(clump_grain)
        for j in order:
            xs.append(exo[i, 0] + c[j, 0])
            ys.append(exo[i, 1] + c[j, 1])
            rs.append(r)
            clump.append(base + lab[j])
        clump_grain += [i] * (lab.max() + 1)
    arrays = {"disk_x": np.array(xs), "disk_y": np.array(ys), "disk_r": np.array(rs),
              "disk_clump": np.array(clump, dtype=np.int64), "clump_grain": np.array(clump_grain, dtype=np.int64),
              "wall_point": np.array([[0.0, 0.0], [width, 0.0], [0.0, 0.0], [0.0, height]])}
    for k in ("bond_a", "bond_b"):
        arrays[k] = np.zeros(0, dtype=np.int64)
    for k in ("bond_fn", "bond_fs", "bond_moment", "bond_intact", "bond_damage"):
        arrays[k] = np.zeros(0)
    header = {"seed": int(seed), "scale": float(scale), "parameters": p, "code_version": _version(),
              "preparation_bond_stiffness": float(bond_stiffness or p["preparation"]["bond_stiffness"])}
    spec = Specimen(arrays, header)
    say(f"{n} grains, {spec.n_clumps} clumps, {spec.n_disks} sub-disks; bonding")

    # 3. Bonds within grains, then equilibrium at the preparation stress (no bond may break).
    S, walls = spec.scene(p, stage="preparation", bond_stiffness=bond_stiffness)
    nb = S.bondGrains(0.01)
    # Walls onto the packing: the servo then starts in contact (approaching over an empty gap
    # would only cost steps).
    x, y, r = spec.a["disk_x"], spec.a["disk_y"], spec.a["disk_r"]
    S.setWallPoint(walls[TOP], 0.0, float(np.max(y + r)))
    S.setWallPoint(walls[BOTTOM], 0.0, float(np.min(y - r)))
    S.setWallPoint(walls[LEFT], float(np.min(x - r)), 0.0)
    S.setWallPoint(walls[RIGHT], float(np.max(x + r)), 0.0)
    prep = p["preparation"]
    servo = rf.OedometerServo(topWall=walls[TOP], bottomWall=walls[BOTTOM], leftWall=walls[LEFT],
                              rightWall=walls[RIGHT], targetStress=prep["stress"],
                              maxVelocity=prep["wall_speed"], band=p["loading"]["servo_band"],
                              deadband=0.5 * p["loading"]["stress_tolerance"])
    # Isotropic: the lateral walls servo too. The hexagonal grains are smaller than the exo-disks
    # they replace, so the packing is loose sideways as well; with the lateral walls fixed, the
    # vertical load runs down a few columns that buckle for millions of steps (lateral stress near 0).
    servo.lateral = True
    S.engines = rf.defaultEngines(damping=p["loading"]["damping"], timeStepper=0.5)  # walls driven by hand
    S.dt = 0.5 * S.criticalDt()
    pre = _homogeneous_compaction(S, servo, walls, (1.0 - p["loading"]["servo_band"]) * prep["stress"],
                                  prep["wall_speed"], int(prep["max_steps"]), say, jammed=prep["jammed_unbalanced"])
    steps, converged = equilibrate_after_jamming(S, servo, prep, p["loading"], thr, max(int(prep["max_steps"]) - pre, 1000),
                                                 say, monitor)
    steps += pre
    # At the step cap the walls may be held while the packing creeps (docs/oedometer.md): the
    # stress is then a little off target, which the test's seating stage corrects (a warning);
    # off by half the target, something is wrong (an error).
    if abs(_worst_stress(S, servo, prep["stress"]) - prep["stress"]) > 0.5 * prep["stress"]:
        raise PreparationError(f"the preparation stress was not reached in {steps} steps: vertical "
                               f"{servo.verticalStress(S):.0f} Pa, lateral {servo.lateralStress(S):.0f} Pa against "
                               f"{prep['stress']:.0f} Pa")
    if not converged:
        say(f"warning: preparation stopped at the step cap ({steps} steps) with stresses "
            f"{servo.verticalStress(S) / 1e3:.2f} (vertical), {servo.lateralStress(S) / 1e3:.2f} (lateral) kPa and "
            f"unbalanced force {S.unbalancedForce():.3g} "
            f"(threshold {thr}); recorded in the specimen header")
    if S.nBrokenBonds:
        raise PreparationError(f"{S.nBrokenBonds} bonds broke during preparation (the study had none): "
                               f"raise preparation.bond_strength")
    spec = from_scene(S, walls, header)
    spec.header.update({"n_grains": n, "n_clumps": spec.n_clumps, "n_disks": spec.n_disks, "n_bonds": nb,
                        "preparation_steps": steps, "preparation_converged": converged,
                        "preparation_unbalanced": S.unbalancedForce(), "void_ratio": spec.void_ratio(),
                        "preparation_stress": [servo.verticalStress(S), servo.lateralStress(S)]})
    say(f"prepared: e = {spec.void_ratio():.3f}, {nb} bonds, {steps} steps at {prep['stress'] / 1e3:.0f} kPa")
    return spec


def equilibrate_after_jamming(S, servo, prep, loading, threshold, max_steps, say, monitor=None):
    """Bring the jammed packing down to the preparation stress and to rest there (servo, then
    hold: equilibrium.servo_then_hold). Returns (steps, converged).

    The walls come down at a speed proportional to the stress they still carry
    (unloading_speed): the wall overlaps that hold the load are in proportion to it, so a
    constant speed slow enough for the last kPa (preparation.unloading_speed; faster, the
    packing springs open) spends most of the unloading far above the target. Study scale, seed
    1, from 2.0 MPa: at a constant 0.01 m/s the stress fell linearly, 65 kPa per 2e4 steps
    (about 6e5 steps to 5 kPa); proportional, 5 kPa within 1e5 steps."""
    servo.maxVelocity = unloading_speed(servo, S, prep)
    S.engines = _with_servo(rf.defaultEngines(damping=loading["damping"], timeStepper=0.5), servo)
    t0 = time.perf_counter()

    def report(steps, held):
        servo.maxVelocity = unloading_speed(servo, S, prep)
        if monitor:
            monitor(S, servo, steps)
        if steps % 20000 == 0:
            say(f"equilibrating at {prep['stress'] / 1e3:.0f} kPa: vertical {servo.verticalStress(S) / 1e3:.2f} kPa, "
                f"lateral {servo.lateralStress(S) / 1e3:.2f} kPa, width {servo.width(S):.4f} m, "
                f"unbalanced {S.unbalancedForce():.3g}, walls {'held' if held else 'servo'} "
                f"(speed {servo.maxVelocity:.3g} m/s), {steps} steps, {time.perf_counter() - t0:.0f} s")
    return equilibrium.servo_then_hold(
        S.run, lambda: _worst_stress(S, servo, prep["stress"]), S.unbalancedForce,
        lambda h: setattr(servo, "active", not h), prep["stress"], loading["stress_tolerance"], threshold,
        max_steps, chunk=500, on_chunk=report)


def unloading_speed(servo, S, prep):
    """The walls' speed limit while they come down to the preparation stress: unloading_speed at
    the target, in proportion to the stress above it, at most the compaction's wall_speed. The
    pair of walls nearer the target sets it (both pairs share one limit)."""
    nearer = min(servo.verticalStress(S), servo.lateralStress(S))
    return min(prep["wall_speed"], prep["unloading_speed"] * max(1.0, nearer / prep["stress"]))


def _worst_stress(S, servo, target):
    """The wall stress (vertical or lateral) furthest from the target."""
    return max((servo.verticalStress(S), servo.lateralStress(S)), key=lambda x: abs(x - target))


def _homogeneous_compaction(S, servo, walls, pressure, speed, max_steps, say, jammed, increment=0.005, relax=30000,
                            min_increment=0.0005, coordination=4.0):
    """Compact the grain gas left by the hexagonal replacement until the packing is jammed: at
    rest, with the walls fixed, it still carries `pressure` (Love-Weber between grains,
    internal_pressure) and its unbalanced-force ratio is below `jammed`. Returns the steps taken.

    A wall servo alone jams only the grains next to the walls (at full scale each soft wall then
    rested on a single grain and read the target stress). So the box closes in increments of
    `increment` (linear strain) at a constant isotropic strain rate (top and bottom walls at
    `speed`), every grain starting each increment with the walls' affine velocity field (no
    spin, so the field strains no bond), and the gaps close everywhere at once. A pressure
    reached while compacting is partly viscous: frictionless grains flow at any density below
    jamming (at scale 0.3 the packing carried 2-4 kPa while compacting at 3-6 mm/s and kept
    under 0.3 kPa at rest, with about one contact per grain). So the jamming test is made only
    once the pressure reaches the target and the grains have `coordination` disk contacts each
    with other grains on average (6 would make frictionless non-circular grains isostatic;
    rattlers lower it: at scale 0.3, counting contacts between grains only, the packing had 2
    at a false 5 kPa at rest and jammed at 4.3-5.4): the walls stop, the grains are brought to
    rest and the packing relaxes for `relax` steps. If it then carries less than `pressure`,
    compaction goes on with the increment halved (down to `min_increment`); if it carries it but
    is still moving (unbalanced force >= `jammed`), at the same increment (at full scale, halving
    there too left 0.05 % steps that each spent 3e4 steps at rest). Pressure alone is not
    enough: at scale 0.3 the packing read 82 kPa at rest with unbalanced 0.41 at e = 0.41 and
    flowed on for 10^6 steps at 5 kPa; it was jammed (unbalanced 0.015, walls and interior
    agreeing) only at e = 0.356, 403 kPa. What is left of the relaxation, the servo-then-hold
    at the target finishes."""
    steps = 0  # the servo only measures here: it would stop each wall at the first grain it touches
    try:
        while steps < max_steps:
            h = S.wallPoint(walls[TOP])[1] - S.wallPoint(walls[BOTTOM])[1]
            w = S.wallPoint(walls[RIGHT])[0] - S.wallPoint(walls[LEFT])[0]
            n = min(max(1, int(round(0.5 * increment * h / speed / S.dt))), max_steps - steps)
            _set_wall_velocities(S, walls, speed, speed * w / h)  # the same strain rate sideways
            _affine_grain_velocities(S, walls)
            S.run(n)
            steps += n
            p_moving, z = internal_pressure(S, walls), _grain_coordination(S)
            if p_moving < pressure or z < coordination or steps >= max_steps:
                say(f"homogeneous compaction: packing pressure {p_moving:.0f} Pa while compacting, {z:.2f} contacts "
                    f"per grain, box {w:.4f} x {h:.4f} m, {steps} steps")
                continue
            _set_wall_velocities(S, walls, 0.0, 0.0)
            _affine_grain_velocities(S, walls)  # all at rest
            n = min(relax, max_steps - steps)
            S.run(n)
            steps += n
            p_rest, unbalanced = internal_pressure(S, walls), S.unbalancedForce()
            say(f"homogeneous compaction: packing pressure {p_moving:.0f} Pa while compacting, {p_rest:.0f} Pa after "
                f"{n} steps at rest (walls {servo.verticalStress(S):.0f}, {servo.lateralStress(S):.0f} Pa), unbalanced "
                f"{unbalanced:.3g}, box {w:.4f} x {h:.4f} m, {steps} steps")
            if p_rest >= pressure and unbalanced < jammed:
                break
            if p_rest < pressure:  # overshot into a packing that cannot yet carry it: finer steps
                increment = max(0.5 * increment, min_increment)
    finally:
        _set_wall_velocities(S, walls, 0.0, 0.0)
    return steps


def _grain_coordination(S):
    """Mean number of disk contacts a grain has with other grains and walls (the constraints
    that jam it)."""
    key = _grain_keys(S)
    g = key[S.diskBodies()]
    c = S.contacts()
    walls = len(S.wallContacts()["disk"])
    return (2.0 * float(np.sum(g[c["a"]] != g[c["b"]])) + walls) / max(int(key.max()) + 1 if key.size else 0, 1)


def _set_wall_velocities(S, walls, vertical, lateral):
    """Close the box: top and bottom at `vertical`, left and right at `lateral` (m/s)."""
    S.setWallVelocity(walls[TOP], 0.0, -vertical)
    S.setWallVelocity(walls[BOTTOM], 0.0, vertical)
    S.setWallVelocity(walls[LEFT], lateral, 0.0)
    S.setWallVelocity(walls[RIGHT], -lateral, 0.0)


def internal_pressure(S, walls):
    """Mean stress carried between grains (Love-Weber), compression positive:
    p = sum(f . l) / (2 A) over touching contacts between disks of different grains, f the force
    on the second disk, l the branch vector between the two grains' centroids (a bonded grain
    is nearly rigid), A the box area; walls excluded. Forces inside a grain (its contacts and
    bonds) are left out: in equilibrium their sum is zero (a self-stressed body carries no
    mean stress), and while the clumps of a grain vibrate they only add noise (measured at scale
    0.3: a 'pressure' of 5 kPa from grains with one contact each)."""
    key = _grain_keys(S)
    g = key[S.diskBodies()]
    c = S.contacts()
    k = g[c["a"]] != g[c["b"]]
    if not np.any(k):
        return 0.0
    centre = _grain_centroids(S, key)
    l = centre[g[c["b"][k]]] - centre[g[c["a"][k]]]
    total = float(np.sum(c["fx"][k] * l[:, 0] + c["fy"][k] * l[:, 1]))
    x0, x1 = S.wallPoint(walls[LEFT])[0], S.wallPoint(walls[RIGHT])[0]
    y0, y1 = S.wallPoint(walls[BOTTOM])[1], S.wallPoint(walls[TOP])[1]
    return total / (2.0 * abs((x1 - x0) * (y1 - y0)))


def _grain_keys(S):
    """A grain id per body; a body outside any grain (id -1) is a grain of its own."""
    grain = S.bodyGrains()
    alone = grain < 0
    key = grain.copy()
    key[alone] = (grain.max() + 1 if grain.size else 0) + np.arange(int(alone.sum()))
    return key


def _grain_centroids(S, key):
    """Mass centroid of each grain (rows indexed by the bodies' `key`, from _grain_keys)."""
    pos, mass = S.bodyPositions(), S.bodyMasses()
    total = np.maximum(np.bincount(key, mass), 1e-300)
    return np.column_stack([np.bincount(key, mass * pos[:, 0]) / total, np.bincount(key, mass * pos[:, 1]) / total])


def _affine_grain_velocities(S, walls):
    """Each grain translates rigidly with the affine velocity field between the moving walls,
    taken at its centroid: every clump of a grain gets that velocity and no spin, so the field
    strains no bond."""
    xl, xr = S.wallPoint(walls[LEFT])[0], S.wallPoint(walls[RIGHT])[0]
    yb, yt = S.wallPoint(walls[BOTTOM])[1], S.wallPoint(walls[TOP])[1]
    vl, vr = S.wallVelocity(walls[LEFT])[0], S.wallVelocity(walls[RIGHT])[0]
    vb, vt = S.wallVelocity(walls[BOTTOM])[1], S.wallVelocity(walls[TOP])[1]
    key = _grain_keys(S)
    centre = _grain_centroids(S, key)[key]
    x, y = centre[:, 0], centre[:, 1]
    vx = vl + (vr - vl) * (x - xl) / (xr - xl)
    vy = vb + (vt - vb) * (y - yb) / (yt - yb)
    for b in range(len(vx)):
        S.setBodyVelocity(b, float(vx[b]), float(vy[b]), 0.0)


def _with_servo(engines, servo):
    """Insert the servo after the interaction loop (wall forces fresh) and before the integrator."""
    return engines[:-1] + [servo, engines[-1]]


def from_scene(S, walls, header):
    """A specimen from a scene's current state (positions, clumps, grains, bonds and their forces)."""
    xy = S.diskPositions()
    body = S.diskBodies()
    b = S.bonds()
    wp = np.array([S.wallPoint(w) for w in walls])
    arrays = {"disk_x": xy[:, 0], "disk_y": xy[:, 1], "disk_r": S.diskRadii(), "disk_clump": body,
              "clump_grain": S.bodyGrains(), "bond_a": b["a"], "bond_b": b["b"], "bond_fn": b["fn"],
              "bond_fs": b["fs"], "bond_moment": b["moment"], "bond_intact": b["intact"].astype(float),
              "bond_damage": b["damage"], "wall_point": wp}
    return Specimen(arrays, dict(header))


def _version():
    from .runio import code_version
    return code_version()
