"""Run a ``rockfill-case/1`` case (docs/case-format.md) in stock YADE 2023.02a.

Import this only inside ``yade-double``. Of rockfill it needs only the case format
(rockfill.engines.case_format: validation and the series rule).

How the case maps onto YADE:

- Disks are YADE spheres centred in the plane z = 0, held there with ``blockedDOFs='zXY'``
  (on the clump body for clumps). Masses and inertias are set by hand to the unit-thickness
  disk values, m = rho*pi*r^2 and I = m r^2/2; a clump gets the members' sum plus the
  parallel-axis terms about the 2D centre of mass (all three inertia components set to that
  value, which makes the tensor isotropic, so the clump's principal frame does not matter).
- Contacts: FrictMat + Ip2_FrictMat_FrictMat_FrictPhys + Law2_ScGeom_FrictPhys_CundallStrack.
  The contact stiffnesses are given to the Ip2 functor as MatchMakers keyed by material id
  (one material for all disks, one per wall), holding the case's series values
  ``kA*kB/(kA+kB)``. YADE's own Young-modulus rule ``2*E1*R1*E2*R2/(E1*R1+E2*R2)`` cannot
  reproduce a constant wall stiffness: Ig2_Wall_Sphere_ScGeom sets refR1 = refR2 = the
  sphere's radius, so a disk-wall stiffness would scale with each disk's radius. The
  stiffness of every contact is checked against the case at run time.
- Friction: ``frictionAngle = atan(mu)``; YADE takes the smaller angle of the pair, i.e.
  ``min(muA, muB)``.
- Walls are YADE ``Wall`` bodies (utils.wall; axis-aligned normals only) moving at constant
  ``state.vel`` with all DOFs blocked; Ig2_Wall_Sphere_ScGeom.
- NewtonIntegrator(damping=case damping, gravity) with YADE's defaults otherwise (local
  non-viscous damping, dampGravity=True); fixed O.dt = case dt.
- ``disks.fixed`` (optional): a fixed disk (or clump) gets ``blockedDOFs='xyzXYZ'`` and keeps
  its initial velocity for the whole run.

Cases with ``bonds`` (docs/case-format.md, "Bonds") use YADE's stock cohesion instead:

- Disks get CohFrictMat, one material per distinct radius R with ``young = kn/(2R)``,
  ``poisson = ks/kn`` (and density 3 rho/(4R), see the clumps below), so that YADE's own rule
  ``kn = 2 E1R1 E2R2/(E1R1+E2R2)``, ``ks = 2 E1R1v1 E2R2v2/(E1R1v1+E2R2v2)`` gives the case's
  series values for every unbonded disk-disk contact. Ig2_Sphere_Sphere_ScGeom6D,
  Ip2_CohFrictMat_CohFrictMat_CohFrictPhys (setCohesionNow/OnNewContacts off: nothing is
  bonded by YADE), Law2_ScGeom6D_CohFrictPhys_CohesionMoment. Walls keep FrictMat; YADE's
  dispatcher sends CohFrictMat x FrictMat to Ip2_FrictMat_FrictMat_FrictPhys (MatchMakers
  keyed by (radius material, wall material)) and ScGeom x FrictPhys to
  Law2_ScGeom_FrictPhys_CundallStrack, as without bonds.
- Each bonded pair is one interaction created at t = 0 with ``utils.createInteraction``;
  its CohFrictPhys is then edited directly: kn, ks = the bond's, normalAdhesion =
  normal_strength, shearAdhesion = shear_strength (forces; no normalCohesion or MatchMaker
  is involved), cohesionBroken = False, fragile = True, cohesionDisablesFriction = True (the
  shear limit of an intact bond is shear_strength alone, not plus mu*Fn), unp = the
  penetration depth at t = 0 (YADE's normal force is kn*(penetration - unp): the bond starts
  unloaded), momentRotationLaw = bonds.moment (with kr = bonds.kr or 2*ks*R1*R2).
  cohesionDisablesFriction = True also marks an interaction as a bond's: ordinary contacts
  are created with False.
- Tension beyond normalAdhesion: the law erases the interaction (it stays in the container,
  not real, until the collider drops it; a later contact of the pair is an ordinary one).
  Shear beyond shearAdhesion: cohesionBroken = True, adhesions 0, the interaction lives on as
  a frictional contact with the bond's kn, ks (and unp) until the disks separate.
- Bonds are scanned at every recorded row (and every ``bond_check_every`` steps if given);
  a break is reported at the first scan that sees it: mode "tension" if the interaction is
  gone, "shear" if it is there with cohesionBroken.

Recording: a PyRunner placed between the InteractionLoop and the NewtonIntegrator fires at
iterations 0, record_every, 2*record_every, ... <= steps. Row ``step = k`` therefore holds
the positions after k steps (time k*dt), the wall forces computed from those positions
(``O.forces.f(wall)``, which is the force the disks exert on the wall), and the velocities
as YADE stores them at that moment (those of the last update, i.e. leapfrog mid-step
velocities v(k-1/2); the initial velocity at k = 0).
"""

import math
import time

import numpy as np

from rockfill.engines.case_format import series, validate_case

from yade import utils
from yade.wrapper import (
    CohFrictMat,
    Ig2_Sphere_Sphere_ScGeom6D,
    Ip2_CohFrictMat_CohFrictMat_CohFrictPhys,
    Law2_ScGeom6D_CohFrictPhys_CohesionMoment,
    ForceResetter,
    FrictMat,
    Ig2_Sphere_Sphere_ScGeom,
    Ig2_Wall_Sphere_ScGeom,
    InsertionSortCollider,
    InteractionLoop,
    Ip2_FrictMat_FrictMat_FrictPhys,
    Law2_ScGeom_FrictPhys_CundallStrack,
    MatchMaker,
    NewtonIntegrator,
    Omega,
    PyRunner,
    Bo1_Sphere_Aabb,
    Bo1_Wall_Aabb,
)

O = Omega()

FORMAT = "rockfill-case/1"
REL_TOL = 1e-9

__all__ = ["build_scene", "run_case_yade", "time_steps", "check_contacts", "columns",
           "scene_stats", "series", "scan_bonds", "set_bond_stiffness", "set_bond_strength", "is_intact_bond"]


def columns(case):
    """Output column names, in order (docs/case-format.md)."""
    cols = ["step", "time"]
    for i in range(len(case.get("walls", []))):
        cols += ["wall%d_fx" % i, "wall%d_fy" % i]
    for j in case.get("track", []):
        cols += ["body%d_x" % j, "body%d_y" % j, "body%d_vx" % j, "body%d_vy" % j]
    if "bonds" in case:
        cols.append("intact_bonds")
    return cols


class Scene(object):
    """What build_scene made: body ids and the contact values expected from the case."""

    def __init__(self):
        self.disk_body = []        # case disk index -> YADE body id moving it (sphere or clump)
        self.sphere_ids = []       # case disk index -> YADE sphere id
        self.wall_ids = []         # case wall index -> YADE body id
        self.kind = {}             # YADE sphere/wall id -> ('disk', None) / ('wall', i)
        self.expect = {}           # ('disk', None) or ('wall', i) -> (kn, ks, tan_phi)
        self.verified = {}         # same keys -> number of interactions checked
        self.n_clumps = 0
        self.rmin = None
        # bonds (cases with "bonds" only)
        self.bonded = False        # the CohFrictMat set-up is in use
        self.bond_ids = []         # bond index -> (sphere id, sphere id)
        self.bond_pairs = []       # bond index -> [disk i, disk j] as in the case
        self.bond_pen0 = []        # bond index -> penetration depth at t = 0 (= unp)
        self.bond_of = {}          # (smaller sphere id, larger) -> bond index
        self.bond_expect = None    # dict of the bonded phys values
        self.bond_state = []       # bond index -> "intact" / "shear" (contact left) / "gone"
        self.bond_live = []        # indices whose state is not "gone"
        self.n_intact = 0
        self.breaks = []           # dicts: bond, pair, step, intact_step, mode
        self.last_scan = None      # iteration of the last scan_bonds


def _is_bond_phys(ph):
    """A bond's CohFrictPhys (ordinary contacts have cohesionDisablesFriction False)."""
    return bool(getattr(ph, "cohesionDisablesFriction", False))


def is_intact_bond(ph):
    """An interaction's physics is a bond still cohesive (not broken in shear)."""
    return _is_bond_phys(ph) and not ph.cohesionBroken


def _check_case(case):
    if case.get("format") != FORMAT:
        raise ValueError("case: format = %r: must be %r" % (case.get("format"), FORMAT))
    for key in ("x", "y", "r", "clump"):
        if key not in case["disks"]:
            raise ValueError("case: disks.%s: missing" % key)
    n = len(case["disks"]["x"])
    for key in ("x", "y", "r", "clump", "vx", "vy", "omega"):
        if key in case["disks"] and len(case["disks"][key]) != n:
            raise ValueError("case: disks.%s (length) = %d: differs from disks.x (%d)"
                             % (key, len(case["disks"][key]), n))
    for k, r in enumerate(case["disks"]["r"]):
        if not r > 0:
            raise ValueError("case: disks.r[%d] = %r: radius must be > 0" % (k, r))
    if "bonds" in case or "fixed" in case["disks"]:
        validate_case(case)


def _wall_axis_sense(normal, w):
    nx, ny = float(normal[0]), float(normal[1])
    if abs(abs(nx) - 1.0) < 1e-12 and abs(ny) < 1e-12:
        return 0, (1 if nx > 0 else -1)
    if abs(abs(ny) - 1.0) < 1e-12 and abs(nx) < 1e-12:
        return 1, (1 if ny > 0 else -1)
    raise ValueError("case: walls[%d].normal = %r: YADE Wall needs an axis-aligned normal"
                     % (w, list(normal)))


def build_scene(case, verlet_dist=None, record=None, bond_check_every=None):
    """Reset YADE's scene and build the case in it: materials, free disks, clumps, walls,
    engines, dt, then the bonds. ``verlet_dist`` (m) defaults to 0.2 * smallest radius.
    ``record``: optional callable run by a PyRunner every record_every steps (from iteration 0)
    between the InteractionLoop and the Newton integrator. ``bond_check_every`` (cases with
    bonds): also run scan_bonds every so many steps (from iteration 0), just before the
    recorder. Returns a Scene."""
    _check_case(case)
    O.reset()
    sc = Scene()
    disks = _Disks(case["disks"])
    sc.rmin = min(disks.r)
    sc.bonded = case.get("bonds") is not None
    mats = _Materials(sc, case["material"], disks.r)
    mats.add_walls(sc, case.get("walls", []))
    sc.disk_body = [None] * disks.n
    sc.sphere_ids = [None] * disks.n
    _add_free_disks(sc, disks, mats)
    _add_clumps(sc, disks, mats)
    _add_walls(sc, case.get("walls", []), mats)
    O.engines = _engines(sc, case, mats, verlet_dist, record, bond_check_every)
    O.dt = float(case["dt"])
    if sc.bonded:
        _make_bonds(sc, case["bonds"], disks.r)
    return sc


class _Disks(object):
    """The case's disks as Python lists (x, y, r, clump, vx, vy, omega, fixed)."""

    def __init__(self, disks):
        self.n = n = len(disks["x"])
        self.x = [float(v) for v in disks["x"]]
        self.y = [float(v) for v in disks["y"]]
        self.r = [float(v) for v in disks["r"]]
        self.clump = [int(v) for v in disks["clump"]]
        self.vx = [float(v) for v in disks.get("vx", [0.0] * n)]
        self.vy = [float(v) for v in disks.get("vy", [0.0] * n)]
        self.omega = [float(v) for v in disks.get("omega", [0.0] * n)]
        self.fixed = [bool(v) for v in disks.get("fixed", [False] * n)]


class _Materials(object):
    """The case's YADE materials, appended in a fixed order (their ids key the MatchMakers): the
    disks' first, then one FrictMat per wall (add_walls); kn and ks: the MatchMaker entries
    (material id, material id, series stiffness) of the Ip2_FrictMat_FrictMat_FrictPhys.

    Without bonds every disk ends with one FrictMat; a clump member is created with a material
    of density rho*3/(4r) (clump(r), made on first use), so that YADE's clump centre of mass
    from the members' 3D volumes is the 2D one. With bonds each radius R gets a CohFrictMat with
    young*R = kn/2 and poisson = ks/kn, for which YADE's own rule gives the series values kn/2,
    ks/2 for any two disks; its density is the clump one, so clump(r) = disk(r). young and
    poisson of a FrictMat are what YADE's rule would need for two disks of radius rmin: the
    MatchMakers override them for every pair, so they do not matter."""

    def __init__(self, sc, mat, radii):
        self.bonded = sc.bonded
        self.rho = float(mat["density"])
        self.kn_disk, self.ks_disk, self.mu = float(mat["kn"]), float(mat["ks"]), float(mat["mu"])
        self.rmin = min(radii)
        self.kn, self.ks, self.walls = [], [], []
        self._cohesive, self._clump_density = {}, {}
        if self.bonded:
            for r in sorted(set(radii)):
                self.disk(r)
            self.disk_ids = [self._cohesive[r] for r in sorted(self._cohesive)]
        else:
            self._frict_disk = O.materials.append(self._frict(self.kn_disk, self.ks_disk, self.mu, self.rho, "rf_disk"))
            self.disk_ids = [self._frict_disk]
            self.kn.append((self._frict_disk, self._frict_disk, series(self.kn_disk, self.kn_disk)))
            self.ks.append((self._frict_disk, self._frict_disk, series(self.ks_disk, self.ks_disk)))
        sc.expect[("disk", None)] = (series(self.kn_disk, self.kn_disk), series(self.ks_disk, self.ks_disk), self.mu)

    def _frict(self, k, ks, mu, density, label):
        return FrictMat(young=k / (2.0 * self.rmin), poisson=(ks / k if k > 0 else 0.0),
                        frictionAngle=math.atan(mu), density=density, label=label)

    def disk(self, r):
        """The material a disk of radius r ends with."""
        if not self.bonded:
            return self._frict_disk
        if r not in self._cohesive:
            self._cohesive[r] = O.materials.append(CohFrictMat(
                young=self.kn_disk / (2.0 * r), poisson=self.ks_disk / self.kn_disk,
                frictionAngle=math.atan(self.mu), density=self.rho * 3.0 / (4.0 * r), isCohesive=True,
                fragile=True, momentRotationLaw=False, label="rf_disk_coh"))
        return self._cohesive[r]

    def clump(self, r):
        """The material a clump member of radius r is created with (its density sets YADE's
        clump centre of mass)."""
        if self.bonded:
            return self.disk(r)
        if r not in self._clump_density:
            self._clump_density[r] = O.materials.append(
                self._frict(self.kn_disk, self.ks_disk, self.mu, self.rho * 3.0 / (4.0 * r), "rf_clumpdens"))
        return self._clump_density[r]

    def add_walls(self, sc, walls):
        """One FrictMat per wall, its MatchMaker entries against every disk material, and the
        contact values check_contacts expects."""
        for w, wall in enumerate(walls):
            kw, ksw, muw = float(wall["kn"]), float(wall["ks"]), float(wall["mu"])
            wm = O.materials.append(self._frict(kw, ksw, muw, self.rho, "rf_wall%d" % w))
            self.walls.append(wm)
            for dm in self.disk_ids:
                self.kn.append((dm, wm, series(self.kn_disk, kw)))
                self.ks.append((dm, wm, series(self.ks_disk, ksw)))
            sc.expect[("wall", w)] = (series(self.kn_disk, kw), series(self.ks_disk, ksw), min(self.mu, muw))

    def ip2(self):
        """The Ip2 functor giving every disk-disk (without bonds) and disk-wall pair its series
        stiffness (NaN for a pair the case has no entry for, caught by check_contacts)."""
        return Ip2_FrictMat_FrictMat_FrictPhys(kn=MatchMaker(matches=self.kn, algo="val", val=float("nan")),
                                               ks=MatchMaker(matches=self.ks, algo="val", val=float("nan")))


def _set_motion(state, disks, k):
    """Blocked DOFs and initial velocities of disk k's body: in the plane (zXY), or all blocked
    for a fixed disk, which keeps its velocity."""
    state.blockedDOFs = "xyzXYZ" if disks.fixed[k] else "zXY"
    state.vel = (disks.vx[k], disks.vy[k], 0.0)
    state.angVel = (0.0, 0.0, disks.omega[k])


def _add_free_disks(sc, disks, mats):
    """One sphere per free disk (clump -1), with the unit-thickness disk's mass and inertia."""
    for k in range(disks.n):
        if disks.clump[k] != -1:
            continue
        r = disks.r[k]
        b = utils.sphere((disks.x[k], disks.y[k], 0.0), r, material=mats.disk(r))
        m = mats.rho * math.pi * r ** 2
        b.state.mass = m
        inertia = 0.5 * m * r ** 2
        b.state.inertia = (inertia, inertia, inertia)
        _set_motion(b.state, disks, k)
        bid = O.bodies.append(b)
        sc.disk_body[k] = bid
        sc.sphere_ids[k] = bid
        sc.kind[bid] = ("disk", None)


def _add_clumps(sc, disks, mats):
    """The clumps, in order of first appearance of their label: YADE's clump of the member
    spheres, its centre and mass checked against the 2D ones, its mass and (isotropic) inertia
    set to the unit-thickness disks' sum with the parallel-axis terms; members then switched to
    the disk material (their mass is overridden anyway)."""
    groups = {}
    for k in range(disks.n):
        if disks.clump[k] != -1:
            groups.setdefault(disks.clump[k], []).append(k)
    xs, ys, rs, rho = disks.x, disks.y, disks.r, mats.rho
    for lab, idx in groups.items():
        spheres = [utils.sphere((xs[k], ys[k], 0.0), rs[k], material=mats.clump(rs[k])) for k in idx]
        cid, mids = O.bodies.appendClumped(spheres, discretization=0)
        c = O.bodies[cid]
        ms = [rho * math.pi * rs[k] ** 2 for k in idx]
        M = sum(ms)
        cx = sum(m * xs[k] for m, k in zip(ms, idx)) / M
        cy = sum(m * ys[k] for m, k in zip(ms, idx)) / M
        Iz = sum(m * (0.5 * rs[k] ** 2 + (xs[k] - cx) ** 2 + (ys[k] - cy) ** 2) for m, k in zip(ms, idx))
        p = c.state.pos
        if math.hypot(p[0] - cx, p[1] - cy) > 1e-9 * max(rs[k] for k in idx) or abs(p[2]) > 1e-12:
            raise RuntimeError("clump %r: YADE put its centre at %r, the 2D centre of mass is "
                               "(%r, %r)" % (lab, p, cx, cy))
        if abs(c.state.mass - M) > 1e-9 * M:
            raise RuntimeError("clump %r: YADE mass %r, expected %r" % (lab, c.state.mass, M))
        c.state.mass = M
        c.state.inertia = (Iz, Iz, Iz)
        _set_motion(c.state, disks, idx[0])
        for k, mid in zip(idx, mids):
            O.bodies[mid].material = O.materials[mats.disk(rs[k])]
            sc.disk_body[k] = cid
            sc.sphere_ids[k] = mid
            sc.kind[mid] = ("disk", None)
        sc.n_clumps += 1


def _add_walls(sc, walls, mats):
    """YADE Wall bodies (axis-aligned), all DOFs blocked, moving at the case's velocity."""
    for w, wall in enumerate(walls):
        axis, sense = _wall_axis_sense(wall["normal"], w)
        pt = wall["point"]
        b = utils.wall((float(pt[0]), float(pt[1]), 0.0), axis=axis, sense=sense, material=mats.walls[w])
        b.state.blockedDOFs = "xyzXYZ"
        vel = wall.get("velocity", [0.0, 0.0])
        b.state.vel = (float(vel[0]), float(vel[1]), 0.0)
        wid = O.bodies.append(b)
        sc.wall_ids.append(wid)
        sc.kind[wid] = ("wall", w)


def _engines(sc, case, mats, verlet_dist, record, bond_check_every):
    """The engine list: ForceResetter, collider, InteractionLoop (the cohesive functors first in
    cases with bonds), the bond scan and recorder PyRunners if asked, NewtonIntegrator."""
    ip2 = mats.ip2()
    vd = 0.2 * sc.rmin if verlet_dist is None else float(verlet_dist)
    if not sc.bonded:
        loop = InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom()], [ip2],
                               [Law2_ScGeom_FrictPhys_CundallStrack()])
    else:
        loop = InteractionLoop(
            [Ig2_Sphere_Sphere_ScGeom6D(), Ig2_Wall_Sphere_ScGeom()],
            [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=False,
                                                     setCohesionOnNewContacts=False), ip2],
            [Law2_ScGeom6D_CohFrictPhys_CohesionMoment(), Law2_ScGeom_FrictPhys_CundallStrack()])
    engines = [
        ForceResetter(),
        InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Wall_Aabb()], verletDist=vd),
        loop,
    ]
    import __main__  # PyRunner commands are evaluated in __main__
    if sc.bonded and bond_check_every:
        __main__._rockfill_yade_bondscan = lambda: scan_bonds(sc)
        engines.append(PyRunner(command="_rockfill_yade_bondscan()",
                                iterPeriod=int(bond_check_every), initRun=True))
    if record is not None:
        __main__._rockfill_yade_record = record
        engines.append(PyRunner(command="_rockfill_yade_record()",
                                iterPeriod=int(case["record_every"]), initRun=True))
    g = case.get("gravity", [0.0, 0.0])
    engines.append(NewtonIntegrator(damping=float(case.get("damping", 0.0)),
                                    gravity=(float(g[0]), float(g[1]), 0.0)))
    return engines


def _make_bonds(sc, bonds, rs):
    """Create one cohesive interaction per bonded pair and set its CohFrictPhys."""
    kb, ksb = float(bonds["kn"]), float(bonds["ks"])
    sn, ss = float(bonds["normal_strength"]), float(bonds["shear_strength"])
    moment = bool(bonds.get("moment", False))
    sc.bond_expect = {"kn": kb, "ks": ksb, "normalAdhesion": sn, "shearAdhesion": ss,
                      "moment": moment, "kr": bonds.get("kr")}
    for b, (i, j) in enumerate(bonds["pairs"]):
        i, j = int(i), int(j)
        a, c = sc.sphere_ids[i], sc.sphere_ids[j]
        I = utils.createInteraction(a, c)
        ph = I.phys
        if type(ph).__name__ != "CohFrictPhys" or type(I.geom).__name__ != "ScGeom6D":
            raise RuntimeError("bond %d (disks %d, %d): YADE made %s/%s, not "
                               "ScGeom6D/CohFrictPhys" % (b, i, j, type(I.geom).__name__,
                                                          type(ph).__name__))
        pen0 = float(I.geom.penetrationDepth)
        ph.kn = kb
        ph.ks = ksb
        ph.normalAdhesion = sn
        ph.shearAdhesion = ss
        ph.fragile = True
        ph.cohesionDisablesFriction = True
        ph.unp = pen0
        ph.momentRotationLaw = moment
        if moment:
            ph.kr = float(bonds["kr"]) if "kr" in bonds else 2.0 * ksb * rs[i] * rs[j]
        ph.cohesionBroken = False
        sc.bond_ids.append((a, c))
        sc.bond_pairs.append([i, j])
        sc.bond_pen0.append(pen0)
        sc.bond_of[(min(a, c), max(a, c))] = b
        sc.bond_state.append("intact")
    sc.bond_live = list(range(len(sc.bond_ids)))
    sc.n_intact = len(sc.bond_ids)
    if sc.bond_ids:
        sc.expect[("bond", None)] = (kb, ksb, float(sc.expect[("disk", None)][2]))


def scan_bonds(sc, it=None):
    """Update the state of every bond not yet gone and log new breaks, as seen at step
    ``it`` (default O.iter: called from a PyRunner after the InteractionLoop). Returns the
    number of intact bonds."""
    it = int(O.iter) if it is None else int(it)
    if sc.last_scan == it:
        return sc.n_intact
    still = []
    for b in sc.bond_live:
        a, c = sc.bond_ids[b]
        I = O.interactions[a, c] if O.interactions.has(a, c) else None
        ph = I.phys if (I is not None and I.isReal) else None
        old = sc.bond_state[b]
        if ph is None or not _is_bond_phys(ph):
            new = "gone"
        elif ph.cohesionBroken:
            new = "shear"
        else:
            new = "intact"
        if new != old:
            if old == "intact":
                sc.n_intact -= 1
                sc.breaks.append({"bond": b, "pair": list(sc.bond_pairs[b]), "step": it,
                                  "intact_step": sc.last_scan,
                                  "mode": "tension" if new == "gone" else "shear"})
            sc.bond_state[b] = new
        if new != "gone":
            still.append(b)
    sc.bond_live = still
    sc.last_scan = it
    return sc.n_intact


def _close(a, b):
    return abs(a - b) <= REL_TOL * max(abs(b), 1e-300)


def _bond_checks(sc, i, ph):
    """(name, got, want) for a bond's CohFrictPhys."""
    b = sc.bond_of[(min(i.id1, i.id2), max(i.id1, i.id2))]
    e = sc.bond_expect
    intact = not ph.cohesionBroken
    out = [("normalAdhesion", ph.normalAdhesion, e["normalAdhesion"] if intact else 0.0),
           ("shearAdhesion", ph.shearAdhesion, e["shearAdhesion"] if intact else 0.0),
           ("unp", ph.unp, sc.bond_pen0[b]),
           ("fragile", float(ph.fragile), 1.0),
           ("momentRotationLaw", float(ph.momentRotationLaw), float(e["moment"]))]
    if e["moment"]:
        a, c = sc.bond_pairs[b]
        rs = [O.bodies[sc.sphere_ids[k]].shape.radius for k in (a, c)]
        kr = float(e["kr"]) if e["kr"] is not None else 2.0 * e["ks"] * rs[0] * rs[1]
        out.append(("kr", ph.kr, kr))
    return out


def check_contacts(sc):
    """Compare kn, ks and tan(friction angle) of every real interaction with the case's
    values; raise RuntimeError on a mismatch (> 1e-9 relative). Returns how many were
    checked. In cases with bonds, a bond's interaction is checked against the bond's kn, ks
    and also normalAdhesion / shearAdhesion (the strengths while cohesive, 0 after a shear
    break), unp, fragile, momentRotationLaw (and kr); an ordinary disk-disk contact must
    carry no cohesion (cohesionBroken, adhesions 0, no moment law)."""
    count = 0
    for i in O.interactions:
        if not i.isReal:
            continue
        ka = sc.kind.get(i.id1)
        kb = sc.kind.get(i.id2)
        if ka is None or kb is None:
            raise RuntimeError("interaction %d-%d between unknown bodies" % (i.id1, i.id2))
        if ka[0] == "wall" and kb[0] == "wall":
            raise RuntimeError("wall-wall interaction %d-%d" % (i.id1, i.id2))
        key = ka if ka[0] == "wall" else kb
        ph = i.phys
        extra = ()
        if sc.bonded and key[0] == "disk":
            if (min(i.id1, i.id2), max(i.id1, i.id2)) in sc.bond_of and _is_bond_phys(ph):
                key = ("bond", None)
                extra = _bond_checks(sc, i, ph)
            else:
                extra = (("cohesionBroken", float(ph.cohesionBroken), 1.0),
                         ("normalAdhesion", ph.normalAdhesion, 0.0),
                         ("shearAdhesion", ph.shearAdhesion, 0.0),
                         ("momentRotationLaw", float(ph.momentRotationLaw), 0.0))
        kn, ks, tphi = sc.expect[key]
        for name, got, want in (("kn", ph.kn, kn), ("ks", ph.ks, ks),
                                ("tan(frictionAngle)", ph.tangensOfFrictionAngle,
                                 tphi)) + tuple(extra):
            if not _close(got, want):
                raise RuntimeError("interaction %d-%d (%s): %s = %r, case wants %r"
                                   % (i.id1, i.id2, key[0], name, got, want))
        sc.verified[key] = sc.verified.get(key, 0) + 1
        count += 1
    return count


def scene_stats():
    return {"n_bodies": len(O.bodies),
            "n_interactions": int(O.interactions.countReal()),
            "n_interactions_all": len(O.interactions)}


def run_case_yade(case, steps=None, verlet_dist=None, info=None, bond_check_every=None):
    """Run the case in YADE; return {column: numpy array} (docs/case-format.md).

    ``steps`` overrides case["steps"]. ``info`` (a dict, optional) receives: wall_s,
    n_checked (contacts whose stiffness was verified), verified (per kind), n_interactions
    (real ones at the end), n_clumps, steps; in cases with bonds also n_bonds,
    intact_bonds (at the end), bond_states ({"intact", "shear", "gone"} -> count; "shear":
    broken in shear, contact still there), bond_check_every, and breaks: one dict per broken
    bond, in order, {"bond": index in bonds.pairs, "pair": [i, j], "step": first scan that
    saw it broken, "intact_step": the scan before (it broke in (intact_step, step]),
    "mode": "tension" (interaction erased) or "shear" (cohesionBroken, contact kept)}.
    Bonds are scanned at every recorded row; ``bond_check_every`` (steps) adds scans in
    between, for a finer break step."""
    nsteps = int(case["steps"] if steps is None else steps)
    re = int(case["record_every"])
    cols = columns(case)
    rows = []
    state = {"checked": 0, "kinds_seen": set()}
    holder = {}

    def record():
        sc = holder["sc"]
        it = O.iter
        if it % re != 0 or it > nsteps:
            return
        row = [float(it), it * O.dt]
        for wid in sc.wall_ids:
            f = O.forces.f(wid, True)
            row += [f[0], f[1]]
        for j in case.get("track", []):
            b = O.bodies[sc.disk_body[j]]
            p, v = b.state.pos, b.state.vel
            row += [p[0], p[1], v[0], v[1]]
        if sc.bonded:
            row.append(float(scan_bonds(sc)))
        rows.append(row)
        # verify the contact law values until each contact kind present has been seen,
        # and once more at the end
        if len(state["kinds_seen"]) < len(sc.expect) or it + re > nsteps:
            state["checked"] += check_contacts(sc)
            state["kinds_seen"] = set(sc.verified)

    t0 = time.perf_counter()
    sc = build_scene(case, verlet_dist=verlet_dist, record=record,
                     bond_check_every=bond_check_every)
    holder["sc"] = sc
    if nsteps > 0:
        O.run(nsteps, True)
    if nsteps % re == 0:
        O.step()             # fires the recorder at iteration == nsteps
    elif sc.bonded:
        scan_bonds(sc, it=nsteps - 1)   # the last contact-law pass ran at iteration nsteps-1
    wall_s = time.perf_counter() - t0
    arr = np.array(rows, dtype=float).reshape(-1, len(cols))
    out = {}
    for c, name in enumerate(cols):
        out[name] = (arr[:, c].astype(np.int64) if name in ("step", "intact_bonds")
                     else arr[:, c].copy())
    if info is not None:
        info.update({"wall_s": wall_s, "n_checked": state["checked"],
                     "verified": {("%s%s" % (k[0], "" if k[1] is None else k[1])): v
                                  for k, v in sc.verified.items()},
                     "n_interactions": int(O.interactions.countReal()),
                     "n_clumps": sc.n_clumps, "steps": nsteps})
        if sc.bonded:
            states = {"intact": 0, "shear": 0, "gone": 0}
            for st in sc.bond_state:
                states[st] += 1
            info.update({"n_bonds": len(sc.bond_ids), "intact_bonds": sc.n_intact,
                         "bond_states": states, "breaks": [dict(b) for b in sc.breaks],
                         "bond_check_every": int(bond_check_every) if bond_check_every
                         else re})
    return out


def time_steps(case, nsteps, warmup=200, verlet_dist=None):
    """Build the case (no recorder), run ``warmup`` steps, then time ``nsteps`` steps;
    returns seconds. The scene stays loaded (see scene_stats())."""
    sc = build_scene(case, verlet_dist=verlet_dist)
    if warmup > 0:
        O.run(int(warmup), True)
        check_contacts(sc)
    t0 = time.perf_counter()
    O.run(int(nsteps), True)
    return time.perf_counter() - t0


def set_bond_stiffness(sc, kn, ks, keep_force=True):
    """Give every live bond interaction (intact, or broken in shear with its contact left)
    the stiffnesses ``kn``, ``ks`` (N/m), e.g. when the suction changes. With ``moment``
    bonds and no explicit ``kr`` in the case, kr follows the default rule 2 ks R1 R2.
    ``keep_force``: shift ``unp`` so that the normal force kn (penetration - unp) does not
    jump (new unp = pen - kn_old/kn_new (pen - unp_old)); later increments use the new kn, as
    in an incremental law. The shear force and the moment are incremental in YADE already.
    The expected values of check_contacts follow. Returns the number of interactions edited."""
    kn, ks = float(kn), float(ks)
    if not kn > 0 or ks < 0:
        raise ValueError("set_bond_stiffness: kn = %r, ks = %r: need kn > 0, ks >= 0" % (kn, ks))
    scan_bonds(sc)
    e = sc.bond_expect
    edited = 0
    for b in sc.bond_live:
        a, c = sc.bond_ids[b]
        if not O.interactions.has(a, c):
            continue
        I = O.interactions[a, c]
        if not I.isReal or not _is_bond_phys(I.phys):
            continue
        ph = I.phys
        if keep_force:
            pen = float(I.geom.penetrationDepth)
            ph.unp = pen - (ph.kn / kn) * (pen - ph.unp)
        ph.kn = kn
        ph.ks = ks
        if e["moment"] and e["kr"] is None:
            i, j = sc.bond_pairs[b]
            ph.kr = 2.0 * ks * O.bodies[sc.sphere_ids[i]].shape.radius * O.bodies[sc.sphere_ids[j]].shape.radius
        sc.bond_pen0[b] = float(ph.unp)
        edited += 1
    e["kn"], e["ks"] = kn, ks
    if ("bond", None) in sc.expect:
        sc.expect[("bond", None)] = (kn, ks, sc.expect[("bond", None)][2])
    return edited


def set_bond_strength(sc, normal_strength, shear_strength):
    """Give every intact bond interaction the strengths (forces, N) ``normal_strength`` and
    ``shear_strength`` (normalAdhesion, shearAdhesion), e.g. the preparation's during the
    seating, then the test's. Bonds broken in shear keep their adhesions of 0. The expected
    values of check_contacts follow. Returns the number of interactions edited."""
    sn, ss = float(normal_strength), float(shear_strength)
    if not sn > 0 or not ss > 0:
        raise ValueError("set_bond_strength: normal_strength = %r, shear_strength = %r: must be > 0" % (sn, ss))
    scan_bonds(sc)
    edited = 0
    for b in sc.bond_live:
        if sc.bond_state[b] != "intact":
            continue
        a, c = sc.bond_ids[b]
        I = O.interactions[a, c]
        ph = I.phys
        ph.normalAdhesion = sn
        ph.shearAdhesion = ss
        edited += 1
    sc.bond_expect["normalAdhesion"], sc.bond_expect["shearAdhesion"] = sn, ss
    return edited
