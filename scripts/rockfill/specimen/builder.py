"""The study's specimen (docs/oedometer.md): exo-disks grown in the box (radius expansion),
hexagonal sub-disk packing, clumps of about 10 mm, bonds within grains, and a homogeneous
vertical compaction with the preparation properties, the lateral walls fixed at the box's
width throughout (the 5 kPa seating is the test's first stage). Saved to and loaded from a
versioned, checksummed file (docs/specimen-format.md).

    spec = specimen.build(params.load_study(), scale=0.05, seed=1)
    spec.save("out/specimen.npz");  spec = specimen.load("out/specimen.npz")
    S, walls = spec.scene(params, stage="test")
"""
from __future__ import annotations

import hashlib
import io
import json
import math
import zipfile

import numpy as np

import rockfill as rf

from rockfill.common.atomic import atomic_write_bytes
from rockfill.common.stiffness import series
from rockfill.engines import rockfill_scene
from rockfill.specimen import grain_contacts
from rockfill.inputs.params import InputFileError

FORMAT = "rockfill-specimen/2"
ARRAYS = ("disk_x", "disk_y", "disk_r", "disk_clump", "clump_grain", "bond_a", "bond_b", "bond_fn", "bond_fs",
          "bond_moment", "bond_intact", "bond_damage", "wall_point", "grain_radius")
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


def place_exo_disks(radii, width, height, rng, undersize):
    """Random exo-disk centres for the radius expansion, in a way that cannot fail: the box is cut
    into at least as many equal cells as there are disks, each disk gets a cell of its own (a
    random permutation) and a random centre in it, at the radius factor alpha = min(undersize,
    0.45 cell / R_max), so that no two disks can overlap whatever the seed. Returns (xy, alpha).
    (Random sequential placement at a fixed size fails for some seeds once the packing is dense.)"""
    n = len(radii)
    ny = max(1, math.ceil(math.sqrt(n * height / width)))
    nx = math.ceil(n / ny)
    cw, ch = width / nx, height / ny
    alpha = min(undersize, 0.45 * min(cw, ch) / float(np.max(radii)))
    cell = rng.permutation(nx * ny)[:n]
    r0 = alpha * radii
    x = (cell % nx) * cw + r0 + rng.uniform(0.0, 1.0, n) * (cw - 2 * r0)
    y = (cell // nx) * ch + r0 + rng.uniform(0.0, 1.0, n) * (ch - 2 * r0)
    return np.column_stack([x, y]), alpha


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


def _void_ratio(box, solid):
    x0, x1, y0, y1 = box
    return ((x1 - x0) * (y1 - y0) - solid) / solid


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
        """The box for an engine that cannot keep contact forces through a stiffness switch (the
        stock-YADE reference): each wall moved out so that its total contact force stays what it
        was with the preparation's wall stiffness (the test walls are 40 times stiffer). Our
        engine keeps the walls where they are and the forces (scene())."""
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

    def void_ratio(self, box=None):
        """e on the sub-disks: (box area - total sub-disk area) / total sub-disk area."""
        return _void_ratio(box or self.box(), self.solid_area())

    def envelope_void_ratio(self, box=None):
        """e on the grains' envelopes: solids = the exo-disks the grains were made from
        (sum of pi R^2; the 19 sub-disks fill 0.76 of their exo-disk)."""
        return _void_ratio(box or self.box(), self.envelope_area())

    def solid_area(self):
        return float(np.sum(np.pi * self.a["disk_r"] ** 2))

    def envelope_area(self):
        return float(np.sum(np.pi * self.a["grain_radius"] ** 2))

    def bond_area_ref(self, p):
        """Reference bond area A = 2 lambda r_mean t (r_mean the mean sub-disk radius): converts
        the parameter file's per-bond force units (N/m, N) to the law's per-area ones (Pa/m,
        Pa); docs/study-parameters.md."""
        return 2.0 * p["test"]["radius_multiplier"] * float(np.mean(self.a["disk_r"]))

    def bond_stiffness(self, p, value):
        """A bond stiffness of the parameter file in the law's Pa/m."""
        return value / self.bond_area_ref(p) if p["bond_stiffness_units"] == "N/m" else float(value)

    def bond_strength(self, p, value):
        """A bond strength of the parameter file in the law's Pa."""
        return value / self.bond_area_ref(p) if p["bond_strength_units"] == "N" else float(value)

    # ---- a scene
    def materials(self, p, stage, bond_stiffness=None):
        """(grain material, wall material) with the preparation's or the test's properties;
        bond_stiffness in the parameter file's unit (default preparation.bond_stiffness)."""
        q = p[stage]
        ks = q["shear_stiffness"]
        kb = self.bond_stiffness(p, bond_stiffness or p["preparation"]["bond_stiffness"])
        strength = self.bond_strength(p, q["bond_strength"])
        grain = rf.BondedClumpMat(density=p["density"], kn=q["normal_stiffness"], ks=ks, mu=q["friction"], bondKn=kb,
                                  bondKs=kb, bondTensile=strength, bondShear=strength,
                                  radiusMultiplier=q["radius_multiplier"])
        wall = rf.FrictMat(density=p["density"], kn=q["wall_stiffness"], ks=q["wall_stiffness"] if ks > 0 else 0.0,
                           mu=q.get("wall_friction", 0.0))
        return grain, wall

    def scene(self, p, stage="test", bond_stiffness=None, threads=None):
        """A Scene of this specimen with the preparation or the test properties (materials and
        bond strengths; bond_stiffness in the parameter file's unit); bond forces restored; walls
        left, right, bottom, top (lateral ones marked for E4). Returns (S, wall ids).

        The test scene is the preparation's with its materials then switched to the test's,
        keeping every contact's force (Scene.setMaterial(keepContactForces=True)): the contact
        stiffness drops from 5e10 to 2e10 N/m and the walls' rises 40-fold, and overlaps carried
        over as they are would change every contact force at once (the lateral walls, fixed,
        would lose their load)."""
        if stage not in ("preparation", "test"):
            raise ValueError(f"stage = {stage!r}: allowed 'preparation', 'test'")
        if threads:
            rf.setNumThreads(threads)
        grain, wall = self.materials(p, "preparation", bond_stiffness)
        a = self.a
        x0, x1, y0, y1 = self.box()
        built = rockfill_scene.build_scene(a["disk_x"], a["disk_y"], a["disk_r"], a["disk_clump"], grain,
                                           rockfill_scene.box_walls(x0, y0, x1, y1, wall, lateral=True),
                                           grains=a["clump_grain"], bonds=(a["bond_a"], a["bond_b"]))
        S = built.S
        if self.n_bonds:
            S.setBondState(a["bond_fn"], a["bond_fs"], a["bond_moment"], a["bond_intact"], a["bond_damage"])
        if stage == "test":
            grain, wall = self.materials(p, "test", bond_stiffness)
            S.setMaterial(built.disk_material, grain, keepContactForces=True)
            S.setMaterial(built.wall_materials[0], wall, keepContactForces=True)
            S.setBondProperties(-1, -1, grain.bondTensile, grain.bondShear)
        return S, tuple(built.walls)

    # ---- file
    def digest(self):
        h = hashlib.sha256()
        for k in ARRAYS:
            h.update(k.encode())
            h.update(np.ascontiguousarray(self.a[k]).tobytes())
        return h.hexdigest()

    def save(self, path):
        header = dict(self.header, format=FORMAT, sha256=self.digest())
        buf = io.BytesIO()
        np.savez_compressed(buf, header=np.frombuffer(json.dumps(header).encode(), dtype=np.uint8),
                            **{k: self.a[k] for k in ARRAYS})
        atomic_write_bytes(path, buf.getvalue())


def load(path: str) -> Specimen:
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
    if spec.digest() != header.get("sha256"):
        raise InputFileError(f"{path}: checksum mismatch: the specimen's arrays do not match its header (altered file)")
    from rockfill.specimen.file_layout import check_arrays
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


def _quiet(*args, **kw):
    return None


def build(p: dict, scale: float = 1.0, seed: int = 0, progress=None, bond_stiffness: float | None = None, monitor=None,
          status=None) -> Specimen:
    """Build the specimen (deterministic per parameters, scale and seed; docs/oedometer.md).
    progress(msg): a line at each milestone; status(stage, fraction or None, note): called every
    few thousand steps (a progress line, runio.StatusLine); monitor(S, servo, steps): called after
    every chunk of the final relaxation (diagnostics). bond_stiffness: the preparation's bond
    stiffness in the parameter file's unit (default preparation.bond_stiffness)."""
    if not (scale > 0 and math.isfinite(scale)):
        raise ValueError(f"scale = {scale!r}: must be > 0 (1 = the study's 0.5 m x 0.474 m box)")
    say, status = progress or _quiet, status or _quiet
    rng = np.random.default_rng(seed)
    g, prep = p["grains"], p["preparation"]
    width, height = p["box"]["width"] * math.sqrt(scale), p["box"]["height"] * math.sqrt(scale)
    n = max(1, int(round(g["count"] * scale)))
    R = exo_radii(p, n, rng)
    xy, alpha = place_exo_disks(R, width, height, rng, g["undersize"])
    say(f"{n} exo-disks placed at {alpha:.2f} of their size in the {width:.3f} x {height:.3f} m box")
    exo = _expand_exo_disks(p, xy, R, alpha, width, height, status)
    spec = hex_grains(p, exo, R, rng, width, height)
    spec.header.update({"seed": int(seed), "scale": float(scale), "parameters": p, "code_version": _version(),
                        "preparation_bond_stiffness": float(bond_stiffness or prep["bond_stiffness"])})
    say(f"{n} grains, {spec.n_clumps} clumps, {spec.n_disks} sub-disks; e on the envelopes "
        f"{spec.envelope_void_ratio():.3f} after the replacement")

    # Bonds within grains, then the packing compacted until it is near jamming (no bond may break).
    S, walls = spec.scene(p, stage="preparation", bond_stiffness=bond_stiffness)
    nb = S.bondGrains(0.01)
    servo = rf.OedometerServo(topWall=walls[TOP], bottomWall=walls[BOTTOM], leftWall=walls[LEFT],
                              rightWall=walls[RIGHT], targetStress=0.0, maxVelocity=prep["wall_speed"],
                              band=p["loading"]["servo_band"], deadband=0.5 * p["loading"]["stress_tolerance"])
    S.engines = rf.defaultEngines(damping=p["loading"]["damping"], timeStepper=0.5)  # walls driven by hand
    S.densityScaling = prep["density_scaling"]
    S.dt = 0.5 * S.criticalDt()
    steps = _vertical_compaction(S, servo, walls, spec, prep, int(prep["max_steps"]), status)
    z = grain_coordination(S)
    say(f"compacted: {steps} steps, {z:.2f} contacts per grain, e on the envelopes "
        f"{_void_ratio(_box_of(S, walls), spec.envelope_area()):.3f}")
    relaxed = _relax(S, int(prep["relax_steps"]), status, monitor, servo)
    steps += relaxed
    if S.nBrokenBonds:
        raise PreparationError(f"{S.nBrokenBonds} bonds broke during preparation (the study had none): "
                               f"raise preparation.bond_strength")
    spec = from_scene(S, walls, spec.header, spec.a["grain_radius"])
    spec.header.update({"n_grains": n, "n_clumps": spec.n_clumps, "n_disks": spec.n_disks, "n_bonds": nb,
                        "preparation_steps": steps, "relax_steps": relaxed,
                        "preparation_unbalanced": S.unbalancedForce(), "void_ratio": spec.void_ratio(),
                        "envelope_void_ratio": spec.envelope_void_ratio(), "grain_coordination": z,
                        "density_scaling": S.densityScaling,
                        "preparation_stress": [servo.verticalStress(S), servo.lateralStress(S)]})
    say(f"prepared: e = {spec.void_ratio():.3f} on the sub-disks, {spec.envelope_void_ratio():.3f} on the envelopes, "
        f"{nb} bonds, {steps} steps; at rest the walls carry {servo.verticalStress(S) / 1e3:.1f} kPa (vertical), "
        f"{servo.lateralStress(S) / 1e3:.1f} kPa (lateral); the test's seating brings it to its seating stress "
        f"with the test's contacts")
    return spec


def _expand_exo_disks(p, xy, R, alpha, width, height, status):
    """Radius expansion of the exo-disks in the box (generation properties, walls fixed): from
    alpha to full size in 10 increments, each cycled towards equilibrium, then cycled again."""
    q = p["generation"]
    disk = rf.FrictMat(density=p["density"], kn=q["normal_stiffness"], ks=q["shear_stiffness"], mu=q["friction"])
    wall = rf.FrictMat(density=p["density"], kn=q["wall_stiffness"], ks=q["shear_stiffness"], mu=q["friction"])
    S = rockfill_scene.build_scene(xy[:, 0], xy[:, 1], R * alpha, np.full(len(R), -1), disk,
                                   rockfill_scene.box_walls(0.0, 0.0, width, height, wall)).S
    S.engines = rf.defaultEngines(damping=p["loading"]["damping"], timeStepper=0.5)
    S.dt = 0.5 * S.criticalDt()
    thr = p["loading"]["unbalanced_force"]
    factors = np.linspace(alpha, 1.0, 11)[1:]
    for k, f in enumerate(factors):
        for d in range(len(R)):
            S.setFreeDiskRadius(d, float(R[d] * f))
        _equilibrate(S, thr, 500, 20000)
        status("growing exo-disks", (k + 1) / (len(factors) + 1), f"radius {f:.2f} R, unbalanced {S.unbalancedForce():.3g}")
    _equilibrate(S, thr, 2000, 200000)
    return S.diskPositions()


def hex_grains(p, exo, R, rng, width, height):
    """The specimen's arrays: each exo-disk replaced by the hexagonal sub-disks inside it (random
    orientation per grain), grouped into clumps; walls at the box; no bond yet."""
    g = p["grains"]
    size = g["clump_size"] + g["clump_size_tolerance"]
    xs, ys, rs, clump, clump_grain = [], [], [], [], []
    for i in range(len(R)):
        c, r = hex_subdisks(R[i], g["subdisk_ratio"], rng.uniform(0, 2 * math.pi))
        lab = group_clumps(c, r, size, rng)
        base = len(clump_grain)
        for j in np.argsort(lab, kind="stable"):
            xs.append(exo[i, 0] + c[j, 0])
            ys.append(exo[i, 1] + c[j, 1])
            rs.append(r)
            clump.append(base + lab[j])
        clump_grain += [i] * (lab.max() + 1)
    arrays = {"disk_x": np.array(xs), "disk_y": np.array(ys), "disk_r": np.array(rs),
              "disk_clump": np.array(clump, dtype=np.int64), "clump_grain": np.array(clump_grain, dtype=np.int64),
              "wall_point": np.array([[0.0, 0.0], [width, 0.0], [0.0, 0.0], [0.0, height]]),
              "grain_radius": np.asarray(R, dtype=float)}
    for k in ("bond_a", "bond_b"):
        arrays[k] = np.zeros(0, dtype=np.int64)
    for k in ("bond_fn", "bond_fs", "bond_moment", "bond_intact", "bond_damage"):
        arrays[k] = np.zeros(0)
    return Specimen(arrays, {})


def _vertical_compaction(S, servo, walls, spec, prep, max_steps, status, increment=0.0005, every=100):
    """Close the gaps the replacement left (each hexagonal grain fills 0.76 of its exo-disk) by
    compacting the box vertically, the lateral walls fixed, until the grains are near jamming.
    Returns the steps taken.

    A wall servo alone moves only the grains next to the walls: the replaced packing is a gas,
    and the walls read the target through the first column of grains that reaches across. So the
    top and bottom walls close at `wall_speed`, every grain given the walls' affine velocity
    field every `every` steps (a rigid translation per grain: no spin, no bond strained), and
    the gaps close everywhere at once. The compaction stops once the grains have `coordination`
    disk contacts each, on average, with other grains and walls (checked every `increment` of
    vertical strain). Frictionless grains do not come to rest short of jamming, which for these
    non-circular grains needs about 6 contacts each (measured: the packing creeps at 5 kPa with
    3-4, the unbalanced force ratio 0.3-0.5 after 10^5 steps); with about 4.5 and the test's
    friction they are held (the test's seating)."""
    steps = 0
    want = prep["coordination"]
    h0 = servo.height(S)
    h_end = spec.solid_area() / (0.72 * servo.width(S))  # about where such grains reach it: for the ETA only
    try:
        while steps < max_steps:
            h = servo.height(S)
            v = prep["wall_speed"]
            n = min(max(1, int(round(0.5 * increment * h / v / S.dt))), max_steps - steps)
            _set_wall_velocities(S, walls, v, 0.0)
            for k in range(0, n, every):
                _affine_grain_velocities(S, walls)
                S.run(min(every, n - k))
            steps += n
            z = grain_coordination(S)
            status("compacting", min(max((h0 - h) / max(h0 - h_end, 1e-12), 0.0), 0.99),
                   f"{z:.2f} contacts per grain (want {want:g}), walls {servo.verticalStress(S) / 1e3:.1f} kPa at {v:.3g} m/s, "
                   f"{steps} steps")
            if z >= want:
                break
    finally:
        _set_wall_velocities(S, walls, 0.0, 0.0)
        _affine_grain_velocities(S, walls)  # all at rest
    return steps


def _relax(S, steps, status, monitor, servo, chunk=1000):
    """The walls held and the grains left to come to rest for `steps` steps."""
    done = 0
    while done < steps:
        S.run(min(chunk, steps - done))
        done += min(chunk, steps - done)
        if monitor:
            monitor(S, servo, done)
        status("at rest", done / max(steps, 1), f"walls {servo.verticalStress(S) / 1e3:.1f} kPa, unbalanced "
               f"{S.unbalancedForce():.3g}")
    return done


def _box_of(S, walls):
    return (S.wallPoint(walls[LEFT])[0], S.wallPoint(walls[RIGHT])[0], S.wallPoint(walls[BOTTOM])[1],
            S.wallPoint(walls[TOP])[1])


def grain_coordination(S):
    """Mean number of disk contacts a grain has with other grains and walls (the constraints
    that jam it)."""
    return grain_contacts.coordination(grain_contacts.of_scene(S))


def _set_wall_velocities(S, walls, vertical, lateral):
    """Close the box: top and bottom at `vertical`, left and right at `lateral` (m/s)."""
    S.setWallVelocity(walls[TOP], 0.0, -vertical)
    S.setWallVelocity(walls[BOTTOM], 0.0, vertical)
    S.setWallVelocity(walls[LEFT], lateral, 0.0)
    S.setWallVelocity(walls[RIGHT], -lateral, 0.0)


def internal_pressure(S, walls):
    """Mean stress carried between grains (Love-Weber, compression positive; walls excluded):
    grain_contacts.pressure."""
    return grain_contacts.pressure(grain_contacts.of_scene(S, walls))


def _affine_grain_velocities(S, walls):
    """Each grain translates rigidly with the affine velocity field between the moving walls,
    taken at its centroid: every clump of a grain gets that velocity and no spin, so the field
    strains no bond."""
    xl, xr = S.wallPoint(walls[LEFT])[0], S.wallPoint(walls[RIGHT])[0]
    yb, yt = S.wallPoint(walls[BOTTOM])[1], S.wallPoint(walls[TOP])[1]
    vl, vr = S.wallVelocity(walls[LEFT])[0], S.wallVelocity(walls[RIGHT])[0]
    vb, vt = S.wallVelocity(walls[BOTTOM])[1], S.wallVelocity(walls[TOP])[1]
    key = grain_contacts.grain_keys(S)
    centre = grain_contacts.grain_centroids(S, key)[key]
    x, y = centre[:, 0], centre[:, 1]
    vx = vl + (vr - vl) * (x - xl) / (xr - xl)
    vy = vb + (vt - vb) * (y - yb) / (yt - yb)
    for b in range(len(vx)):
        S.setBodyVelocity(b, float(vx[b]), float(vy[b]), 0.0)


def _with_servo(engines, servo):
    """Insert the servo after the interaction loop (wall forces fresh) and before the integrator."""
    return engines[:-1] + [servo, engines[-1]]


def from_scene(S, walls, header, grain_radius):
    """A specimen from a scene's current state (positions, clumps, grains, bonds and their forces);
    grain_radius: the exo-disk radius of each grain."""
    xy = S.diskPositions()
    body = S.diskBodies()
    b = S.bonds()
    wp = np.array([S.wallPoint(w) for w in walls])
    arrays = {"disk_x": xy[:, 0], "disk_y": xy[:, 1], "disk_r": S.diskRadii(), "disk_clump": body,
              "clump_grain": S.bodyGrains(), "bond_a": b["a"], "bond_b": b["b"], "bond_fn": b["fn"],
              "bond_fs": b["fs"], "bond_moment": b["moment"], "bond_intact": b["intact"].astype(float),
              "bond_damage": b["damage"], "wall_point": wp, "grain_radius": np.asarray(grain_radius, dtype=float)}
    return Specimen(arrays, dict(header))


def _version():
    from rockfill.common.manifest import code_version
    return code_version()
