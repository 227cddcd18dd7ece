"""The stock-YADE reference run of the oedometer (docs/run-outputs.md, engine "yade").

Import this only inside ``yade-double`` (it imports yade_case, hence yade). The same specimen
file as our engine's run is turned into a ``rockfill-case/1`` dict (specimen_to_case), built
in stock YADE 2023.02a by yade_case.build_scene (clumps of spheres with blockedDOFs='zXY',
unit-thickness disk masses, CohFrictMat bonds edited per pair, Wall bodies), and driven
through the protocol's stages by a servo that mirrors our engine's OedometerServo.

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
- Broken bonds: yade_case.scan_bonds at every check (interaction gone -> "tension",
  cohesionBroken -> "shear").
- Coordination: 2 x touching (penetrationDepth > 0) disk-disk interactions / bodies (clumps
  and free disks), as our engine counts touching contacts.
"""
import hashlib
import json
import os
import sys
import time

import numpy as np

import rockfill as rf

from rockfill.protocol import equilibrium
from rockfill.inputs import params as rparams
from rockfill.engines import yade_case_runner
from rockfill.common.atomic import atomic_write_bytes, atomic_write_text
from rockfill.common.stiffness import series
from rockfill.engines.yade_case_runner import O

CURVE_COLUMNS = ("stage", "phase", "target_kPa", "sigma_v_kPa", "sigma_h_kPa", "eps_v", "e", "e_over_e0", "height_m",
                 "broken_bonds", "broken_fraction", "coordination", "unbalanced", "sim_time_s", "lab_time_s",
                 "suction_MPa", "steps", "converged")
BREAK_COLUMNS = ("iter", "intact_iter", "time", "labTime", "stage", "bond", "a", "b", "grain", "mode", "x", "y")
LEFT, RIGHT, BOTTOM, TOP = range(4)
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


# ---------------------------------------------------------------- the scene
class YadeOedometer:
    """A specimen built in YADE with the servo, measurements and bond bookkeeping."""

    def __init__(self, spec, p, test, unbreakable=False, servo_period=1, dt=None, rh=None,
                 bond_plus_contact=False):
        self.spec, self.p = spec, p
        L = p["loading"]
        self.vmax, self.band = float(L["wall_speed"]), float(L["servo_band"])
        self.deadband = 0.5 * float(L["stress_tolerance"])   # as our runner's OedometerServo.deadband
        self.step_gain = float(equilibrium.SERVO_STEP_GAIN)    # as our runner's OedometerServo.stepGain
        self.kb = bond_stiffness_of_test(p, test, rh)
        self.plus_contact = bool(bond_plus_contact)
        self.case = specimen_to_case(spec, p, test, unbreakable=unbreakable, bond_stiffness=self.kb, dt=dt,
                                     servo_period=servo_period, bond_plus_contact=bond_plus_contact)
        self.target = 0.0
        self.servo_calls = 0
        self.held = False
        self.sc = yade_case_runner.build_scene(self.case, record=self._servo)
        self.walls = list(self.sc.wall_ids)
        self.bond_index = intact_bond_indices(spec)
        self.grain_of_disk = np.asarray(spec.a["clump_grain"])[np.asarray(spec.a["disk_clump"])]
        self.solid = float(np.sum(np.pi * np.asarray(spec.a["disk_r"]) ** 2))
        self.n_bodies = len(set(self.sc.disk_body))
        self.sphere_set = set(self.sc.sphere_ids)
        self.width = abs(self._pos(RIGHT)[0] - self._pos(LEFT)[0])
        self.bonds0 = len(self.sc.bond_ids)
        self.break_stage = []          # stage of each entry of sc.breaks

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

    def hold(self, flag):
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

    def unbalanced(self):
        from yade import utils
        return float(utils.unbalancedForce())

    def coordination(self):
        """2 x touching disk-disk interactions (between different bodies) / bodies."""
        n = 0
        ss = self.sphere_set
        for i in O.interactions:
            if i.isReal and i.id1 in ss and i.id2 in ss and i.geom.penetrationDepth > 0.0:
                n += 1
        return 2.0 * n / max(self.n_bodies, 1)

    def scan(self, stage):
        """Scan the bonds, tag new breaks with the stage; returns broken bonds (cumulative)."""
        n0 = len(self.sc.breaks)
        yade_case_runner.scan_bonds(self.sc)
        for br in self.sc.breaks[n0:]:
            i, j = br["pair"]
            pa = O.bodies[self.sc.sphere_ids[i]].state.pos
            pb = O.bodies[self.sc.sphere_ids[j]].state.pos
            br.update(stage=stage, time=br["step"] * O.dt, x=0.5 * (pa[0] + pb[0]), y=0.5 * (pa[1] + pb[1]))
        return self.bonds0 - self.sc.n_intact

    def set_bond_stiffness(self, kb):
        self.scan(None)
        kn, ks = yade_bond_stiffness(self.spec, self.p, kb, self.plus_contact)
        yade_case_runner.set_bond_stiffness(self.sc, kn, ks, keep_force=True)
        self.kb = kb


# ---------------------------------------------------------------- output
def _fmt(v):
    if isinstance(v, (bool, np.bool_)):
        return str(int(v))
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, str):
        return v
    if v is None:
        return ""
    return f"{float(v):.10g}"


def write_curve(rows, path):
    lines = [",".join(CURVE_COLUMNS)] + [",".join(_fmt(r[c]) for c in CURVE_COLUMNS) for r in rows]
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_breaks(oed, lab_times, path):
    lines = [",".join(BREAK_COLUMNS)]
    for br in oed.sc.breaks:
        b = int(oed.bond_index[br["bond"]])
        i, j = br["pair"]
        st = br.get("stage")
        row = {"iter": br["step"], "intact_iter": br["intact_step"] if br["intact_step"] is not None else 0,
               "time": br.get("time", br["step"] * O.dt), "labTime": lab_times.get(st, 0.0),
               "stage": st if st is not None else -1, "bond": b, "a": i, "b": j,
               "grain": int(oed.grain_of_disk[i]), "mode": br["mode"], "x": br.get("x"), "y": br.get("y")}
        lines.append(",".join(_fmt(row[c]) for c in BREAK_COLUMNS))
    atomic_write_text(path, "\n".join(lines) + "\n")


def curve_plot(rows, path, title):
    """e against sigma_v (natural and log scale) and e/e0, like the study's Figures 2 and 5."""
    import io
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    s = [max(r["sigma_v_kPa"], 1e-9) for r in rows]
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    for a, key, lab in ((ax[0], "e", "void ratio e"), (ax[1], "e", "void ratio e"), (ax[2], "e_over_e0", "e / e0")):
        a.plot(s, [r[key] for r in rows], "s-", ms=3, color="C1", label="stock YADE")
        a.set_xlabel("vertical stress σv [kPa]")
        a.set_ylabel(lab)
        a.grid(True, alpha=0.3)
        a.legend()
    ax[1].set_xscale("log")
    ax[0].set_title(f"{title} (YADE): natural scale")
    ax[1].set_title("log scale")
    ax[2].set_title("normalised")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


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
def run_reference(spec, p, protocol, outdir, unbreakable=False, max_stage_steps=DEFAULT_MAX_STAGE_STEPS,
                  test=None, servo_period=1, check_every=1000, overwrite=False, specimen_path=None,
                  log=print, manifest_extra=None, bond_plus_contact=False):
    """Run the protocol on the specimen in stock YADE and write outdir/{manifest.json,
    curve.csv, curve.png, breaks.csv} (docs/run-outputs.md); returns the curve rows (dicts
    with the keys CURVE_COLUMNS). ``test`` (default protocol["name"]) picks the bond
    stiffness in bond_stiffness_by_test (a protocol of another name: from its initial RH).
    ``log``: a callable for the progress lines (None: silent)."""
    from rockfill.common import manifest
    log = log or (lambda m: None)
    t0 = time.perf_counter()
    max_stage_steps = int(max_stage_steps)
    check_every = int(check_every)
    if max_stage_steps < 1 or check_every < 1 or int(servo_period) < 1:
        raise ValueError(f"max_stage_steps = {max_stage_steps}, check_every = {check_every}, servo_period = "
                         f"{servo_period}: must be >= 1")
    test = test or protocol["name"]
    if os.path.isdir(outdir) and not overwrite and any(
            os.path.exists(os.path.join(outdir, f)) for f in ("manifest.json", "curve.csv")):
        raise FileExistsError(f"{outdir}: holds a run already (manifest.json/curve.csv); use --overwrite "
                              f"(overwrite=True) or another folder")
    os.makedirs(outdir, exist_ok=True)
    L = p["loading"]
    tol, ubf = float(L["stress_tolerance"]), float(L["unbalanced_force"])
    stage_end = L["stage_end"]
    if stage_end not in ("stress", "equilibrium"):
        raise rparams.InputFileError(f"loading.stage_end = {stage_end!r}: allowed 'stress', 'equilibrium'")
    init = protocol["initial"]
    rh = float(init["relative_humidity"])
    stages = protocol["stages"]

    # dt with the stiffest bonds the protocol will use
    kb0 = bond_stiffness_of_test(p, test, rh)
    kbs = [kb0] + [bond_stiffness_for_rh(p, s["relative_humidity"]) for s in stages if "relative_humidity" in s]
    dt = 0.5 * critical_dt(spec, p, bond_stiffness=max(kbs))
    oed = YadeOedometer(spec, p, test, unbreakable=unbreakable, servo_period=servo_period, dt=dt, rh=rh,
                        bond_plus_contact=bond_plus_contact)
    bonds = oed.case["bonds"]
    seat_strength = seating_bond_strength_force(spec, p, unbreakable)
    yinfo = {"yade_version": _yade_version(), "dt": dt, "dt_rule": "0.5 x rockfill criticalDt of the specimen "
             "(test properties, stiffest bond stiffness of the protocol)",
             "servo_period": int(servo_period), "servo_deadband": oed.deadband, "servo_band": oed.band,
             "servo_step_gain": oed.step_gain, "stage_end": stage_end, "check_every": check_every,
             "max_stage_steps": max_stage_steps,
             "unbreakable": bool(unbreakable), "bond_stiffness_N_per_m": kb0,
             "bond_plus_contact": bool(bond_plus_contact), "bond_kn_N_per_m": bonds["kn"], "bond_ks_N_per_m": bonds["ks"],
             "bond_normal_strength_N": bonds["normal_strength"], "bond_shear_strength_N": bonds["shear_strength"],
             "bond_strength_seating_N": seat_strength,
             "bond_area_ref_m2": spec.bond_area_ref(p), "bond_moment": True,
             "bond_stiffness_by_rh": rh_stiffness_table(p), "bonds": len(bonds["pairs"]),
             "bodies": oed.n_bodies, "clumps": oed.sc.n_clumps,
             "bonded_contact_law": "Law2_ScGeom6D_CohFrictPhys_CohesionMoment (bonds: kn, ks of the bond only)",
             "broken_bonds": "interaction gone (tension) or cohesionBroken (shear), scanned every check"}
    spec_info = {"path": os.path.abspath(specimen_path) if specimen_path else None,
                 "file_sha256": _file_sha256(specimen_path) if specimen_path and os.path.exists(specimen_path)
                 else None,
                 "sha256": spec.header.get("sha256") or spec._digest(), "seed": spec.header.get("seed"),
                 "grains": spec.n_grains, "clumps": spec.n_clumps, "disks": spec.n_disks, "bonds": spec.n_bonds}
    extra = {"engine": "yade", "test": test, "protocol": protocol, "effects": {},
             "effects_note": "stock YADE runs no candidate effect (E1-E5 off)",
             "threads": int(O.numThreads) if hasattr(O, "numThreads") else 1, "scale": spec.header.get("scale"),
             "specimen": spec_info, "yade": yinfo, "argv": sys.argv}
    if manifest_extra:
        extra.update(manifest_extra)
    seed = spec.header.get("seed")
    manifest.write_manifest(outdir, p, seed, dict(extra, status="running"))

    rows = []
    lab = {"t": 0.0}
    lab_times = {}
    state = {"h0": None, "e0": None, "checked": False}

    def equilibrate(target, stage):
        oed.target = float(target)

        def run(n):
            O.run(n, True)
            oed.scan(stage)
            if not state["checked"]:
                yade_case_runner.check_contacts(oed.sc)
                state["checked"] = True
        return equilibrium.servo_then_hold(run, oed.sigma_v, oed.unbalanced, oed.hold, target, tol, ubf,
                                           max_stage_steps, chunk=check_every,
                                           at_rest=stage_end == "equilibrium")

    def row(stage, phase, target, steps, ok, t_stage):
        h, e = oed.height(), oed.void_ratio()
        if state["h0"] is None:
            state["h0"], state["e0"] = h, e
        broken = oed.scan(stage)
        r = {"stage": stage, "phase": phase, "target_kPa": target / 1e3, "sigma_v_kPa": oed.sigma_v() / 1e3,
             "sigma_h_kPa": oed.sigma_h() / 1e3, "eps_v": (state["h0"] - h) / state["h0"], "e": e,
             "e_over_e0": e / state["e0"], "height_m": h, "broken_bonds": int(broken),
             "broken_fraction": broken / max(oed.bonds0, 1), "coordination": oed.coordination(),
             "unbalanced": oed.unbalanced(), "sim_time_s": float(O.time), "lab_time_s": lab["t"],
             "suction_MPa": rf.kelvinSuction(rh) / 1e6 + 0.0, "steps": int(steps), "converged": int(ok)}
        if not ok:
            log(f"warning: stage {stage} ({phase}, {target / 1e3:.0f} kPa) hit the step cap ({max_stage_steps}) "
                f"before equilibrium: sigma_v {r['sigma_v_kPa']:.1f} kPa, unbalanced {r['unbalanced']:.3g}")
        log(f"stage {stage:2d} {phase:9s} target {target / 1e3:8.1f} kPa  sigma_v {r['sigma_v_kPa']:8.2f} kPa  "
            f"e {e:.5f}  eps_v {r['eps_v']:.5f}  broken {broken}  steps {steps}  "
            f"{'converged' if ok else 'NOT converged'}  {time.perf_counter() - t_stage:.1f} s "
            f"(total {time.perf_counter() - t0:.1f} s)")
        rows.append(r)
        lab_times[stage] = lab["t"]
        write_curve(rows, os.path.join(outdir, "curve.csv"))
        write_breaks(oed, lab_times, os.path.join(outdir, "breaks.csv"))
        curve_plot(rows, os.path.join(outdir, "curve.png"), protocol["name"])
        return r

    log(f"YADE reference {protocol['name']} (bond stiffness {kb0:.4g} N/m): {spec.n_disks} disks, "
        f"{oed.n_bodies} bodies, {oed.bonds0} bonds, dt {dt:.4g} s, servo every {servo_period} steps")
    ts = time.perf_counter()
    target = float(init["stress"])
    yade_case_runner.set_bond_strength(oed.sc, seat_strength, seat_strength)  # the preparation's, then the test's
    steps, ok = equilibrate(target, 0)
    yade_case_runner.set_bond_strength(oed.sc, bonds["normal_strength"], bonds["shear_strength"])
    row(0, "seating", target, steps, ok, ts)
    for i, st in enumerate(stages, start=1):
        ts = time.perf_counter()
        ph = st["phase"]
        if "stress" in st:
            target = float(st["stress"])
        if "relative_humidity" in st:
            rh = float(st["relative_humidity"])
            kb = bond_stiffness_for_rh(p, rh)
            oed.set_bond_stiffness(kb)
            yade_case_runner.check_contacts(oed.sc)
            log(f"stage {i}: RH {rh:g}: bond stiffness {kb:.4g} N/m on the live bonds")
        steps, ok = equilibrate(target, i)
        lab["t"] += float(st.get("hours", 0.0)) * 3600.0
        row(i, ph, target, steps, ok, ts)
    yade_case_runner.check_contacts(oed.sc)
    oed.stop_walls()
    manifest.write_manifest(outdir, p, seed, dict(extra, status="finished", run_seconds=time.perf_counter() - t0,
                                               steps=int(O.iter), servo_calls=oed.servo_calls,
                                               breaks=len(oed.sc.breaks)))
    return rows


def dumps(o):
    return json.dumps(o, indent=2, sort_keys=True)
