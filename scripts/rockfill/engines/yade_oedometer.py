"""The stock-YADE reference run of the oedometer (docs/run-outputs.md, engine "yade").

Import this only inside ``yade-double`` (it imports yade_case_runner, hence yade). The same
specimen file as our engine's run is turned into a ``rockfill-case/1`` dict (specimen_to_case),
built in stock YADE 2023.02a by yade_case_runner.build_scene (clumps of spheres with
blockedDOFs='zXY', unit-thickness disk masses, CohFrictMat bonds edited per pair, Wall bodies),
and driven through the protocol's stages by a servo that mirrors our engine's OedometerServo.
YadeOedometer is stock YADE behind the protocol driver's EngineAdapter: run_reference runs the
same stage loop as our engine's runs (rockfill.protocol.driver.run_stage) and writes the same
files in the same schema (rockfill.protocol.outputs).

    from rockfill.inputs import params
    from rockfill.specimen import builder as specimen
    from rockfill.engines import yade_oedometer
    p = params.load_study(); spec = specimen.load("spec.npz")
    rows = yade_oedometer.run_reference(spec, p, params.load_protocol("DU50.1"), "out/yade")

Mapping (all choices are recorded in the manifest under "yade"):

- Disks, clumps, density: the specimen's sub-disks and clump labels (a clump of one disk
  becomes a free disk: same mass and inertia). Contacts: the test's properties,
  ``test.normal_stiffness`` / ``test.shear_stiffness`` per body (series rule, so 1e10 N/m for
  two bodies), friction ``test.friction``; walls ``test.wall_stiffness`` and
  ``test.wall_friction``. Walls left, right, bottom, top, at ``Specimen.test_box`` (below).
- Bonds: every specimen bond with ``bond_intact == 1``, one CohFrictPhys interaction per pair
  with kn = ks = the test's bond stiffness in N/m (``bond_stiffness_by_test[test]``, the
  force stiffness of a bond), strengths (forces) = ``test.bond_strength`` x A_ref with
  A_ref = 2 x radius_multiplier x mean sub-disk radius (x 1 m), ``moment: true`` (YADE's
  moments, which never break in 2023.02a). During the seating the strengths are the
  preparation's (``preparation.bond_strength`` x A_ref), as in our runner, then the test's.
  ``unbreakable`` sets both strengths to 1e30 throughout.
  The bonds start unloaded (the specimen's stored bond forces are not carried over: YADE's
  normal force is kn (penetration - unp), unp = penetration at t = 0).
- A change of relative humidity (wetting, drying) gives every live bond interaction the bond
  stiffness of the new RH (yade_case.set_bond_stiffness), with unp shifted so that the
  normal force does not jump (our law is incremental; YADE's normal force is total).
  The stiffness of an RH is read from the study's tests (each test's initial RH ->
  ``bond_stiffness_by_test``; RH 1.0 -> DU50.3), interpolated like our engine's map in
  between.
- dt = 0.5 x our engine's critical time step of the same specimen (rockfill S.criticalDt()).
  Damping = loading.damping (YADE's local non-viscous damping), no gravity.
- Walls at ``Specimen.test_box``: each moved out so that its total contact force with the
  test's wall stiffness is what it was with the preparation's. Our engine instead switches the
  materials keeping every contact's force (Scene.setMaterial(keepContactForces=True)); YADE
  has no such switch, so its disk-disk contacts start with the test stiffness on the stored
  overlaps: their forces drop by the stiffness ratio at t = 0 (0.4 with the study's values: 1e10
  against 2.5e10 N/m in series; docs/yade-reference.md).
- Servo: a PyRunner after the InteractionLoop every ``servo_period`` steps (default 1, like
  our engine's servo; every 10 steps the servo overshoots and never settles at the 5 kPa
  seating stress: one period moves a wall by 10 v dt, which against a 1e10 N/m contact is
  more than the servo band) sets the top and bottom wall velocities with our
  OedometerServo::action's law: v = wall_speed x clamp((target - sigma_wall)/(servo_band x
  max(target, 1 Pa)), -1, 1), 0 where |target - sigma_wall| <= deadband x target with
  deadband = 0.5 x loading.stress_tolerance (the deadband our runner sets), and |v| at most
  step_gain x |target - sigma_wall| x width / (K_wall x dt), K_wall the sum of kn of the
  wall's touching interactions (real, penetrationDepth > 0), step_gain =
  rockfill.protocol.equilibrium.SERVO_STEP_GAIN (our runner's OedometerServo.stepGain). The limit is
  per step of wall motion: with servo_period K the speed set is held for K steps.
  sigma_wall = that wall's contact force (O.forces.f, y) / width. Lateral walls stay fixed.
- Stage end (loading.stage_end, as our runner, through rockfill.protocol.equilibrium.servo_then_hold,
  checked every ``check_every`` steps): 'stress', the stage ends as soon as sigma_v is within
  stress_tolerance x target; 'equilibrium', servo, then hold: once sigma_v is within the
  tolerance the walls stop (the servo sets 0) and the packing settles, and the stage ends when,
  with the walls held, sigma_v is within the tolerance and utils.unbalancedForce() <
  loading.unbalanced_force. Either way at ``max_stage_steps`` a stage ends with converged = 0.
- Broken bonds: yade_case_runner.scan_bonds at every check (interaction gone -> mode 1,
  tension; cohesionBroken -> mode 2, shear), written in our engine's breaks.csv columns
  (break_events: sigma, tau NaN, damage 0).
- Coordination: 2 x touching (penetrationDepth > 0) disk-disk interactions / bodies (clumps
  and free disks), as our engine counts touching contacts; e_envelope on the grains' exo-disks,
  as ours; packing.csv, fragments and force chains from the same interactions (measure,
  force_network).
"""
import hashlib
import os
import sys
import time
from typing import Optional

import numpy as np

import rockfill as rf

from rockfill.common.stiffness import series
from rockfill.engines import yade_case_runner
from rockfill.engines.yade_case_runner import O
from rockfill.inputs import params as rparams
from rockfill.protocol import checkpoint, driver, equilibrium, oedometer
from rockfill.protocol.driver import ForceNetwork, StageMeasurements
from rockfill.specimen.grain_contacts import GrainContacts

LEFT, RIGHT, BOTTOM, TOP = range(4)
STAGE_ENDS = ("stress", "equilibrium")
UNBREAKABLE = 1e30
DEFAULT_MAX_STAGE_STEPS = 2_000_000


# ---------------------------------------------------------------- parameters
def rh_stiffness_table(p):
    """[(RH, bond stiffness in the parameter file's unit)] from the study's tests: each test's
    protocol gives its initial RH."""
    pts = {}
    for name, k in p["bond_stiffness_by_test"].items():
        try:
            rh = rparams.load_protocol(name)["initial"]["relative_humidity"]
        except rparams.InputFileError:
            continue
        pts[float(rh)] = float(k)
    return sorted(pts.items())


def bond_stiffness_for_rh(p, rh):
    """The bond stiffness (N/m) at a relative humidity: a study test's value where one test ran
    at that RH, else interpolated in suction like our engine's SuctionStiffnessMap."""
    table = rh_stiffness_table(p)
    for r, k in table:
        if abs(r - rh) < 1e-12:
            return k
    if len(table) < 2:
        raise rparams.InputFileError(f"relative humidity {rh}: no bond stiffness for it (bond_stiffness_by_test "
                                     f"covers RH {[r for r, _ in table]})")
    pts = sorted((rf.kelvinSuction(r), k) for r, k in table)
    m = rf.SuctionStiffnessMap.table([q[0] for q in pts], [q[1] for q in pts])
    try:
        return float(m(rf.kelvinSuction(rh)))
    except Exception as e:  # outside the table: no extrapolation
        raise rparams.InputFileError(f"relative humidity {rh}: outside the RH range of the study's tests "
                                     f"({table[0][0]}..{table[-1][0]}): {e}") from None


def bond_stiffness_of_test(p, test, rh=None):
    """The test's bond stiffness (N/m): bond_stiffness_by_test[test], else from its initial RH."""
    bst = p["bond_stiffness_by_test"]
    if test in bst:
        return float(bst[test])
    if rh is None:
        raise rparams.InputFileError(f"test {test!r}: no entry in bond_stiffness_by_test "
                                     f"(known: {', '.join(sorted(bst))})")
    return bond_stiffness_for_rh(p, rh)


def bond_strength_force(spec, p, unbreakable=False):
    """Bond strength as a force (N): test.bond_strength in the law's Pa x A_ref (m^2, per 1 m)."""
    return UNBREAKABLE if unbreakable else spec.bond_strength(p, p["test"]["bond_strength"]) * spec.bond_area_ref(p)


def seating_bond_strength_force(spec, p, unbreakable=False):
    """Bond strength (N) during the seating: the preparation's (preparation.bond_strength), as our
    runner's seating, the end of the study's preparation (docs/oedometer.md)."""
    return UNBREAKABLE if unbreakable else spec.bond_strength(p, p["preparation"]["bond_strength"]) * spec.bond_area_ref(p)


def intact_bond_indices(spec):
    """Indices (in the specimen's bond arrays) of the intact bonds, in the order of the case's pairs."""
    return np.flatnonzero(np.asarray(spec.a["bond_intact"]) == 1)


def critical_dt(spec, p, bond_stiffness=None):
    """Our engine's critical time step of the specimen with the test properties."""
    S, _ = spec.scene(p, stage="test", bond_stiffness=bond_stiffness)
    return float(S.criticalDt())


def contact_series_stiffness(p):
    """(kn, ks) of a disk-disk contact with the test properties (series rule, N/m)."""
    q = p["test"]
    return series(q["normal_stiffness"], q["normal_stiffness"]), series(q["shear_stiffness"], q["shear_stiffness"])


def yade_bond_stiffness(spec, p, kb, plus_contact=False):
    """(kn, ks) of a bond interaction in YADE (N/m) for a bond stiffness kb in the parameter
    file's unit: the force stiffness of a bond of reference area, or with ``plus_contact`` that +
    the contact's series stiffness (the compression stiffness of a bonded pair in our engine,
    where the linear contact acts in parallel with the bond; in tension YADE's pair is then that
    much stiffer than ours)."""
    k = spec.bond_stiffness(p, kb) * spec.bond_area_ref(p)
    if not plus_contact:
        return k, k
    cn, cs = contact_series_stiffness(p)
    return k + cn, k + cs


def specimen_to_case(spec, p, test, unbreakable=False, bond_stiffness=None, dt=None, dt_safety=0.5,
                     servo_period=1, bond_plus_contact=False):
    """The specimen as a rockfill-case/1 dict with the test's properties (module docstring).
    ``test``: a key of bond_stiffness_by_test (the bond stiffness), unless ``bond_stiffness``
    (N/m) is given. ``dt`` defaults to dt_safety x our engine's critical step.
    ``record_every`` is the servo period (build_scene's recorder hook drives the servo).
    ``bond_plus_contact``: bond kn, ks = kb + contact series stiffness (yade_bond_stiffness)."""
    a = spec.a
    q = p["test"]
    kb = float(bond_stiffness) if bond_stiffness is not None else bond_stiffness_of_test(p, test)
    clump = np.asarray(a["disk_clump"], dtype=np.int64).copy()
    counts = np.bincount(clump[clump >= 0]) if np.any(clump >= 0) else np.zeros(0, dtype=np.int64)
    single = (clump >= 0) & (counts[np.maximum(clump, 0)] == 1) if len(counts) else np.zeros(len(clump), bool)
    clump[single] = -1
    x0, x1, y0, y1 = (float(v) for v in spec.test_box(p))
    kw = float(q["wall_stiffness"])
    ksw = kw if q["shear_stiffness"] > 0 else 0.0
    muw = float(q.get("wall_friction", 0.0))
    walls = [{"point": pt, "normal": nv, "kn": kw, "ks": ksw, "mu": muw, "velocity": [0.0, 0.0]}
             for pt, nv in (([x0, 0.0], [1.0, 0.0]), ([x1, 0.0], [-1.0, 0.0]),
                            ([0.0, y0], [0.0, 1.0]), ([0.0, y1], [0.0, -1.0]))]
    idx = intact_bond_indices(spec)
    strength = bond_strength_force(spec, p, unbreakable)
    if dt is None:
        dt = dt_safety * critical_dt(spec, p, bond_stiffness=kb)
    bkn, bks = yade_bond_stiffness(spec, p, kb, bond_plus_contact)
    return {
        "format": yade_case_runner.FORMAT,
        "disks": {"x": [float(v) for v in a["disk_x"]], "y": [float(v) for v in a["disk_y"]],
                  "r": [float(v) for v in a["disk_r"]], "clump": [int(v) for v in clump]},
        "material": {"density": float(p["density"]), "kn": float(q["normal_stiffness"]),
                     "ks": float(q["shear_stiffness"]), "mu": float(q["friction"])},
        "walls": walls,
        "dt": float(dt), "damping": float(p["loading"]["damping"]), "gravity": [0.0, 0.0],
        "steps": 0, "record_every": int(servo_period), "track": [],
        "bonds": {"pairs": [[int(a["bond_a"][b]), int(a["bond_b"][b])] for b in idx],
                  "kn": bkn, "ks": bks, "normal_strength": strength, "shear_strength": strength,
                  "moment": True},
    }


# ---------------------------------------------------------------- the engine adapter
class YadeOedometer:
    """A specimen built in YADE with the servo, measurements and bond bookkeeping: stock YADE
    behind the protocol driver's EngineAdapter (rockfill.protocol.driver)."""

    name = "yade"

    def __init__(self, spec, p, test, unbreakable=False, servo_period=1, dt=None, rh=None,
                 bond_plus_contact=False, max_stage_steps=DEFAULT_MAX_STAGE_STEPS, check_every=1000, log=print):
        for what, v in (("max_stage_steps", max_stage_steps), ("check_every", check_every),
                        ("servo_period", servo_period)):
            if int(v) != v or v < 1:
                raise ValueError(f"{what} = {v!r}: must be a whole number >= 1")
        L = p["loading"]
        if L["stage_end"] not in STAGE_ENDS:
            raise rparams.InputFileError(f"loading.stage_end = {L['stage_end']!r}: allowed "
                                         f"{', '.join(map(repr, STAGE_ENDS))}")
        self.spec, self.p, self.test, self.log = spec, p, test, log or (lambda m: None)
        self.unbreakable = bool(unbreakable)
        self.max_stage_steps, self.check_every, self.servo_period = int(max_stage_steps), int(check_every), int(servo_period)
        self.vmax, self.band = float(L["wall_speed"]), float(L["servo_band"])
        self.deadband = 0.5 * float(L["stress_tolerance"])   # as our runner's OedometerServo.deadband
        self.step_gain = float(equilibrium.SERVO_STEP_GAIN)    # as our runner's OedometerServo.stepGain
        self.kb = self.kb0 = bond_stiffness_of_test(p, test, rh)
        self.rh = None if rh is None else float(rh)
        self.plus_contact = bool(bond_plus_contact)
        self.case = specimen_to_case(spec, p, test, unbreakable=unbreakable, bond_stiffness=self.kb, dt=dt,
                                     servo_period=servo_period, bond_plus_contact=bond_plus_contact)
        self.target = 0.0
        self.servo_calls = 0
        self.held = False
        self.sc = yade_case_runner.build_scene(self.case, record=self._servo)
        self.walls = list(self.sc.wall_ids)
        self.bond_index = intact_bond_indices(spec)
        a = spec.a
        self.clump_of_disk = np.asarray(a["disk_clump"], dtype=np.int64)
        self.grain_of_disk = np.asarray(a["clump_grain"], dtype=np.int64)[self.clump_of_disk]
        self.disk_area = np.pi * np.asarray(a["disk_r"], dtype=float) ** 2
        self.solid = float(np.sum(self.disk_area))
        self.envelope = spec.envelope_area()
        self.disk_of_sphere = {sid: k for k, sid in enumerate(self.sc.sphere_ids)}
        self.n_bodies = len(set(self.sc.disk_body))
        self.width = abs(self._pos(RIGHT)[0] - self._pos(LEFT)[0])
        self.bonds0 = len(self.sc.bond_ids)
        self.stage, self.lab_time = 0, 0.0
        self.contacts_checked = False
        self.info = {}  # more entries of the manifest's 'yade' section (run_reference: argv, the file's checksum)

    # ---- servo (PyRunner between the InteractionLoop and the NewtonIntegrator)
    def wall_stiffness(self, w):
        """Sum of kn (N/m) of the wall's touching interactions (real, penetrationDepth > 0): the
        stiffness our OedometerServo's step limit divides by."""
        k = 0.0
        for i in O.interactions.withBody(self.walls[w]):
            if i.isReal and i.geom.penetrationDepth > 0.0:
                k += i.phys.kn
        return k

    def _speed(self, stress, w=None):
        """The wall's speed (m/s, towards the specimen): our OedometerServo::action. The band law,
        then, for wall ``w`` (TOP or BOTTOM; None: no limit), at most step_gain x |error| x
        width / (wall_stiffness(w) x dt), the limit per step of wall motion: with a servo
        period K the speed is held for K steps, each limited alike (as every step of ours)."""
        err = self.target - stress
        if abs(err) <= self.deadband * self.target:     # close enough: let it settle
            return 0.0
        u = err / (self.band * max(self.target, 1.0))
        v = self.vmax * max(-1.0, min(1.0, u))
        if w is None or self.step_gain <= 0.0:
            return v
        k = self.wall_stiffness(w)
        if k <= 0.0:
            return v
        limit = self.step_gain * abs(err) * self.width / (k * O.dt)
        return max(-limit, min(limit, v))

    def hold(self, flag: bool) -> None:
        """Walls held (True) or servoed (False): rockfill.protocol.equilibrium's servo-then-hold."""
        self.held = bool(flag)

    def _servo(self):
        self.servo_calls += 1
        top, bot = self.walls[TOP], self.walls[BOTTOM]
        if self.held:
            O.bodies[top].state.vel = O.bodies[bot].state.vel = (0.0, 0.0, 0.0)
            return
        O.bodies[top].state.vel = (0.0, -self._speed(self.top_stress(), TOP), 0.0)
        O.bodies[bot].state.vel = (0.0, self._speed(self.bottom_stress(), BOTTOM), 0.0)

    def stop_walls(self):
        for w in self.walls:
            O.bodies[w].state.vel = (0.0, 0.0, 0.0)

    # ---- measurements
    def _pos(self, w):
        return O.bodies[self.walls[w]].state.pos

    def _f(self, w):
        return O.forces.f(self.walls[w], True)

    def top_stress(self):
        return self._f(TOP)[1] / self.width

    def bottom_stress(self):
        return -self._f(BOTTOM)[1] / self.width

    def sigma_v(self):
        return 0.5 * (self.top_stress() + self.bottom_stress())

    def height(self):
        return self._pos(TOP)[1] - self._pos(BOTTOM)[1]

    def sigma_h(self):
        return 0.5 * (self._f(RIGHT)[0] - self._f(LEFT)[0]) / self.height()

    def void_ratio(self):
        return (self.width * self.height() - self.solid) / self.solid

    def envelope_void_ratio(self):
        """e on the grains' envelopes (their exo-disks), as our engine's."""
        return (self.width * self.height() - self.envelope) / self.envelope

    def unbalanced(self):
        from yade import utils
        return float(utils.unbalancedForce())

    def box(self):
        return (self._pos(LEFT)[0], self._pos(RIGHT)[0], self._pos(BOTTOM)[1], self._pos(TOP)[1])

    def _contacts(self):
        """One pass over YADE's real interactions: a table of the disk-disk ones that touch
        (penetrationDepth > 0) or are intact bonds (disk a, disk b: the case's indices of id1,
        id2; fn, compression +; fs along the tangent (-ny, nx); fx, fy: the force on b;
        touching; bonded), and the disks touching a wall."""
        kind, disk = self.sc.kind, self.disk_of_sphere
        rows, wall_disks = [], []
        for i in O.interactions:
            if not i.isReal:
                continue
            pen = i.geom.penetrationDepth
            if kind[i.id1][0] == "wall" or kind[i.id2][0] == "wall":
                if pen > 0.0:
                    wall_disks.append(disk[i.id2] if kind[i.id1][0] == "wall" else disk[i.id1])
                continue
            bonded = yade_case_runner.is_intact_bond(i.phys)
            if pen <= 0.0 and not bonded:
                continue
            n, fn, fs = i.geom.normal, i.phys.normalForce, i.phys.shearForce
            rows.append((disk[i.id1], disk[i.id2], fn.dot(n), fs[1] * n[0] - fs[0] * n[1], fn[0] + fs[0], fn[1] + fs[1],
                         pen > 0.0, bonded))
        cols = list(zip(*rows)) if rows else [()] * 8
        table = {k: np.asarray(v, dtype=np.int64 if k in ("a", "b") else bool if k in ("touching", "bonded") else float)
                 for k, v in zip(("a", "b", "fn", "fs", "fx", "fy", "touching", "bonded"), cols)}
        return table, np.asarray(wall_disks, dtype=np.int64)

    def _disk_positions(self):
        return np.array([(p[0], p[1]) for p in (O.bodies[s].state.pos for s in self.sc.sphere_ids)], dtype=float)

    def _grain_contacts(self, table, wall_disks):
        g, t = self.grain_of_disk, table["touching"]
        xy = self._disk_positions()
        mass = np.bincount(g, self.disk_area, minlength=self.spec.n_grains)
        centroid = np.column_stack([np.bincount(g, self.disk_area * xy[:, k], minlength=self.spec.n_grains) / mass
                                    for k in (0, 1)])
        return GrainContacts(g[table["a"][t]], g[table["b"][t]], table["fn"][t], table["fs"][t], table["fx"][t],
                             table["fy"][t], g[wall_disks], self.spec.n_grains, centroid, self.width * self.height())

    def _fragments(self):
        """(grain, equivalent diameter) of each fragment: the clumps joined by intact bonds."""
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components
        n = self.spec.n_clumps
        intact = [pair for pair, state in zip(self.sc.bond_pairs, self.sc.bond_state) if state == "intact"]
        ci = np.array([self.clump_of_disk[i] for i, _ in intact], dtype=np.int64)
        cj = np.array([self.clump_of_disk[j] for _, j in intact], dtype=np.int64)
        count, label = connected_components(coo_matrix((np.ones(len(ci)), (ci, cj)), shape=(n, n)), directed=False)
        area = np.bincount(label[self.clump_of_disk], weights=self.disk_area, minlength=count)
        grain = np.empty(count, dtype=np.int64)
        grain[label] = np.asarray(self.spec.a["clump_grain"], dtype=np.int64)
        return grain, np.sqrt(4.0 * area / np.pi)

    def measure(self) -> StageMeasurements:
        self.scan()
        table, wall_disks = self._contacts()
        grain, diameter = self._fragments()
        return StageMeasurements(
            sigma_v=self.sigma_v(), sigma_h=self.sigma_h(), height=self.height(), e=self.void_ratio(),
            e_envelope=self.envelope_void_ratio(), intact_bonds=self.sc.n_intact,
            coordination=2.0 * int(np.sum(table["touching"])) / max(self.n_bodies, 1), unbalanced=self.unbalanced(),
            sim_time=float(O.time), lab_time=self.lab_time, suction=rf.kelvinSuction(self.rh) + 0.0,
            contacts=self._grain_contacts(table, wall_disks), fragment_grain=grain, fragment_diameter=diameter)

    def force_network(self) -> ForceNetwork:
        table, _ = self._contacts()
        xy = self._disk_positions()
        a, b = table["a"], table["b"]
        snap = {"a": a, "b": b, "xa": xy[a, 0], "ya": xy[a, 1], "xb": xy[b, 0], "yb": xy[b, 1], "fn": table["fn"],
                "fs": table["fs"], "bonded": table["bonded"].astype(np.int64)}
        disks = {"x": xy[:, 0], "y": xy[:, 1], "r": np.asarray(self.spec.a["disk_r"], dtype=float),
                 "clump": self.clump_of_disk, "grain": self.grain_of_disk}
        return ForceNetwork(snap, disks, self.box())

    # ---- bonds
    def scan(self):
        """Scan the bonds and tag new breaks with the stage, the lab time, the DEM time and the
        bond's place (the midpoint of its disks' centres when the scan saw it broken)."""
        n0 = len(self.sc.breaks)
        yade_case_runner.scan_bonds(self.sc)
        for br in self.sc.breaks[n0:]:
            i, j = br["pair"]
            pa = O.bodies[self.sc.sphere_ids[i]].state.pos
            pb = O.bodies[self.sc.sphere_ids[j]].state.pos
            br.update(stage=self.stage, lab_time=self.lab_time, time=br["step"] * O.dt, x=0.5 * (pa[0] + pb[0]),
                      y=0.5 * (pa[1] + pb[1]))
        return self.bonds0 - self.sc.n_intact

    def break_events(self) -> dict:
        """The bond-break log in our engine's columns (rockfill.BREAK_COLUMNS): iter is the step of
        the first scan that saw the bond broken (at most check_every steps after the break),
        mode 1 (tension: the interaction erased) or 2 (shear: cohesionBroken); sigma and tau
        are NaN (YADE keeps no bond stress: its law erases a bond at the break and the scan comes
        after it), damage 0 (no E2)."""
        breaks, nan = self.sc.breaks, float("nan")
        values = {"iter": [br["step"] for br in breaks], "time": [br.get("time", br["step"] * O.dt) for br in breaks],
                  "labTime": [br.get("lab_time", 0.0) for br in breaks],
                  "stage": [br.get("stage", -1) for br in breaks],
                  "bond": [self.bond_index[br["bond"]] for br in breaks], "a": [br["pair"][0] for br in breaks],
                  "b": [br["pair"][1] for br in breaks], "grain": [self.grain_of_disk[br["pair"][0]] for br in breaks],
                  "mode": [BREAK_MODE_CODES[br["mode"]] for br in breaks], "x": [br.get("x", nan) for br in breaks],
                  "y": [br.get("y", nan) for br in breaks], "sigma": [nan] * len(breaks), "tau": [nan] * len(breaks),
                  "damage": [0.0] * len(breaks)}
        return {c: np.asarray(values[c], dtype=np.int64 if c in rf.INT_COLUMNS else float) for c in rf.BREAK_COLUMNS}

    def set_bond_stiffness(self, kb):
        self.scan()
        kn, ks = yade_bond_stiffness(self.spec, self.p, kb, self.plus_contact)
        yade_case_runner.set_bond_stiffness(self.sc, kn, ks, keep_force=True)
        self.kb = kb

    # ---- running (driver.EngineAdapter)
    def begin_stage(self, stage: int) -> None:
        self.stage = stage

    def set_relative_humidity(self, rh: float) -> None:
        """The bond stiffness of the new RH on every live bond (bond_stiffness_for_rh), the force
        kept; nothing to do when the stiffness does not change (the scene was built at the
        initial RH's)."""
        rh = float(rh)
        kb = bond_stiffness_for_rh(self.p, rh) if rh != self.rh else self.kb
        self.rh = rh
        if kb == self.kb:
            return
        self.set_bond_stiffness(kb)
        yade_case_runner.check_contacts(self.sc)
        self.log(f"stage {self.stage}: RH {rh:g}: bond stiffness {kb:.4g} N/m on the live bonds")

    def set_bond_strength(self, which: str) -> None:
        """The bonds' strength (forces) of the preparation (the seating) or of the test."""
        if which not in BOND_STRENGTHS:
            raise ValueError(f"bond strength {which!r}: allowed {', '.join(map(repr, BOND_STRENGTHS))}")
        force = BOND_STRENGTHS[which](self.spec, self.p, self.unbreakable)
        self.scan()
        yade_case_runner.set_bond_strength(self.sc, force, force)

    def _run(self, n):
        O.run(n, True)
        self.scan()
        if not self.contacts_checked:  # the contact values, once contacts exist
            yade_case_runner.check_contacts(self.sc)
            self.contacts_checked = True

    def equilibrate(self, target: float) -> tuple:
        L = self.p["loading"]
        self.target = target = float(target)
        return equilibrium.servo_then_hold(self._run, self.sigma_v, self.unbalanced, self.hold, target,
                                           float(L["stress_tolerance"]), float(L["unbalanced_force"]),
                                           self.max_stage_steps, chunk=self.check_every,
                                           at_rest=L["stage_end"] == "equilibrium")

    def advance_lab_time(self, hours: float) -> int:
        """Lab time only: stock YADE has no time-dependent bond law (no E2)."""
        self.lab_time += float(hours) * 3600.0
        return 0

    def attach_checkpoints(self, outdir: str, identity: dict, record, every_steps=None, every_s=None,
                           log=print):
        if every_steps is not None or every_s is not None:
            raise ValueError("the stock-YADE reference takes no checkpoints (checkpoint_every_steps, "
                             "checkpoint_every_s must be None)")
        return checkpoint.NoCheckpoints()

    def finish(self) -> None:
        yade_case_runner.check_contacts(self.sc)
        self.stop_walls()

    def manifest(self) -> dict:
        bonds = self.case["bonds"]
        yade = {"yade_version": _yade_version(), "dt": self.case["dt"],
                "dt_rule": "0.5 x rockfill criticalDt of the specimen (test properties, stiffest bond stiffness of the "
                           "protocol)",
                "servo_period": self.servo_period, "servo_deadband": self.deadband, "servo_band": self.band,
                "servo_step_gain": self.step_gain, "stage_end": self.p["loading"]["stage_end"],
                "check_every": self.check_every, "max_stage_steps": self.max_stage_steps,
                "unbreakable": self.unbreakable, "bond_stiffness_N_per_m": self.kb0,
                "bond_plus_contact": self.plus_contact, "bond_kn_N_per_m": bonds["kn"], "bond_ks_N_per_m": bonds["ks"],
                "bond_normal_strength_N": bonds["normal_strength"], "bond_shear_strength_N": bonds["shear_strength"],
                "bond_strength_seating_N": seating_bond_strength_force(self.spec, self.p, self.unbreakable),
                "bond_area_ref_m2": self.spec.bond_area_ref(self.p), "bond_moment": True,
                "bond_stiffness_by_rh": rh_stiffness_table(self.p), "bonds": len(bonds["pairs"]),
                "bodies": self.n_bodies, "clumps": self.sc.n_clumps,
                "bonded_contact_law": "Law2_ScGeom6D_CohFrictPhys_CohesionMoment (bonds: kn, ks of the bond only)",
                "broken_bonds": "interaction gone (tension, mode 1) or cohesionBroken (shear, mode 2), scanned every "
                                "check",
                "effects_note": "stock YADE runs no candidate effect: 'effects' holds our engine's defaults (all off)",
                "servo_calls": self.servo_calls, "breaks": len(self.sc.breaks)}
        yade.update(self.info)
        return {"effects": rf.Scene().effectValues(), "threads": int(O.numThreads) if hasattr(O, "numThreads") else 1,
                "steps": int(O.iter), "yade": yade}


BOND_STRENGTHS = {"preparation": seating_bond_strength_force, "test": bond_strength_force}
BREAK_MODE_CODES = {name: code for code, name in rf.BREAK_MODES.items()}


def _file_sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _yade_version():
    try:
        import yade.config
        return str(yade.config.version)
    except Exception:
        return "unknown"


# ---------------------------------------------------------------- the run
def run_reference(spec, p: dict, protocol: dict, outdir: str, unbreakable: bool = False,
                  max_stage_steps: int = DEFAULT_MAX_STAGE_STEPS, test: Optional[str] = None, servo_period: int = 1,
                  check_every: int = 1000, overwrite: bool = False, specimen_path: Optional[str] = None, log=print,
                  manifest_extra: Optional[dict] = None, bond_plus_contact: bool = False,
                  snapshot_stages=None) -> list:
    """Run the protocol on the specimen in stock YADE through the protocol driver
    (rockfill.protocol.driver.run_protocol) and write outdir's files in the one schema of
    both engines (docs/run-outputs.md): manifest.json, curve.csv, curve.png, breaks.csv,
    packing.csv, grain_sizes.csv, strong_network.csv, forcechains/; returns the curve rows.
    ``test`` (default protocol["name"]) picks the bond stiffness in bond_stiffness_by_test (a
    protocol of another name: from its initial RH). ``snapshot_stages``: force-chain
    snapshots (default: driver.default_snapshot_stages). ``log``: a callable for the progress
    lines (None: silent)."""
    log = log or (lambda m: None)
    t0 = time.perf_counter()
    test = test or protocol["name"]
    if os.path.isdir(outdir) and not overwrite and any(
            os.path.exists(os.path.join(outdir, f)) for f in ("manifest.json", "curve.csv")):
        raise FileExistsError(f"{outdir}: holds a run already (manifest.json/curve.csv); use --overwrite "
                              f"(overwrite=True) or another folder")
    rh = float(protocol["initial"]["relative_humidity"])
    # dt with the stiffest bonds the protocol will use
    kbs = [bond_stiffness_of_test(p, test, rh)] + [bond_stiffness_for_rh(p, s["relative_humidity"])
                                                   for s in protocol["stages"] if "relative_humidity" in s]
    dt = 0.5 * critical_dt(spec, p, bond_stiffness=max(kbs))
    oed = YadeOedometer(spec, p, test, unbreakable=unbreakable, servo_period=servo_period, dt=dt, rh=rh,
                        bond_plus_contact=bond_plus_contact, max_stage_steps=max_stage_steps,
                        check_every=check_every, log=log)
    oed.info.update(argv=sys.argv, specimen_file_sha256=_file_sha256(specimen_path)
                    if specimen_path and os.path.exists(specimen_path) else None)
    log(f"YADE reference {protocol['name']} (bond stiffness {oed.kb0:.4g} N/m): {spec.n_disks} disks, "
        f"{oed.n_bodies} bodies, {oed.bonds0} bonds, dt {dt:.4g} s, servo every {servo_period} steps")
    last = [time.perf_counter()]

    def report(index, r):
        now = time.perf_counter()
        log(f"stage {index:2d} {r['phase']:9s} target {r['target_kPa']:8.1f} kPa  sigma_v {r['sigma_v_kPa']:8.2f} kPa  "
            f"e {r['e']:.5f}  eps_v {r['eps_v']:.5f}  broken {r['broken_bonds']}  steps {r['steps']}  "
            f"{'converged' if r['converged'] else 'NOT converged'}  {now - last[0]:.1f} s (total {now - t0:.1f} s)")
        last[0] = now
    extra = {"density_scaling": oedometer.density_scaling_summary(p, spec.header.get("scale", 1.0), protocol,
                                                                  applied=False)}
    return driver.run_protocol(oed, spec, p, protocol, outdir, test=test, specimen_path=specimen_path,
                               snapshot_stages=snapshot_stages, max_stage_steps=oed.max_stage_steps,
                               manifest_extra=dict(extra, **(manifest_extra or {})), report=report, log=log,
                               started=t0)
