"""The oedometer test (docs/oedometer.md): a protocol of stages on a saved specimen, with the
curve, bond breaks, grain sizes and force chains written as they come (docs/run-outputs.md)."""
import json
import math
import os
import time

import numpy as np

import rockfill as rf

from rockfill.protocol import checkpoint, equilibrium, forcechains, holds, packing_state
from rockfill.inputs import params
from rockfill.common import csv_table, manifest
from rockfill.common.progress import Progress
from rockfill.specimen.builder import BOTTOM, LEFT, RIGHT, TOP

CURVE_COLUMNS = ("stage", "phase", "target_kPa", "sigma_v_kPa", "sigma_h_kPa", "eps_v", "e", "e_over_e0", "e_envelope",
                 "e_envelope_over_e0", "height_m",
                 "broken_bonds", "broken_fraction", "coordination", "unbalanced", "sim_time_s", "lab_time_s",
                 "suction_MPa", "steps", "converged")


def suction_map(spec, p):
    """The study's bond stiffness per test, placed at each test's suction (Kelvin, 20 C), as the
    law's stress per displacement."""
    pts = []
    for name, k in p["bond_stiffness_by_test"].items():
        rh = params.load_protocol(name)["initial"]["relative_humidity"]
        pts.append((rf.kelvinSuction(rh), spec.bond_stiffness(p, k)))
    pts.sort()
    return rf.SuctionStiffnessMap.table([q[0] for q in pts], [q[1] for q in pts])


class RateError(ValueError):
    """A density scaling or wall speed outside the quasi-static range (the run is refused)."""


def inertial_number(p, scale, stress):
    """The inertial number of the loading, I = strain rate x d x sqrt(f rho / sigma): both walls at
    loading.wall_speed over the nominal height (box.height x sqrt(scale)), d the mean grain
    diameter of the radius distribution, f the density scaling, rho the density and sigma the
    stress (docs/oedometer.md, rate independence). From the parameters alone, so that a run can
    be refused before anything is built or written."""
    L, g = p["loading"], p["grains"]
    lo, hi = g["radius_min"], g["radius_max"]
    mean_r = (hi - lo) / math.log(hi / lo) if g["radius_distribution"] == "log-uniform" and hi > lo else 0.5 * (lo + hi)
    rate = 2.0 * L["wall_speed"] / (p["box"]["height"] * math.sqrt(scale))
    return rate * 2.0 * mean_r * math.sqrt(L["density_scaling"] * p["density"] / stress)


def check_quasi_static(p, scale, protocol):
    """Refuse a density scaling or wall speed whose inertial number at the lowest stress the walls
    are driven to exceeds loading.max_inertial_number (RateError naming both parameters)."""
    L = p["loading"]
    low = min([protocol["initial"]["stress"]] + [s["stress"] for s in protocol["stages"] if "stress" in s])
    i = inertial_number(p, scale, low)
    if i > L["max_inertial_number"]:
        raise RateError(
            f"loading.density_scaling = {L['density_scaling']:g} with loading.wall_speed = {L['wall_speed']:g} m/s gives an "
            f"inertial number I = {i:.3g} at {low / 1e3:g} kPa, above loading.max_inertial_number = "
            f"{L['max_inertial_number']:g} (the range where the curve was checked rate independent, docs/oedometer.md); "
            f"lower the density scaling (I grows as its square root) or the wall speed")
    return i


class Oedometer:
    """A specimen in the oedometer, ready to run stages."""

    def __init__(self, spec, p, effects=None, threads=None, max_stage_steps=2_000_000, log=print):
        self.spec, self.p = spec, p
        self.log = log
        self.max_stage_steps = int(max_stage_steps)
        S, walls = spec.scene(p, stage="test", threads=threads)
        self.S, self.walls = S, walls
        S.setSuctionMap(suction_map(spec, p))
        if effects:
            S.setEffect(**effects)
        L = p["loading"]
        self.servo = rf.OedometerServo(topWall=walls[TOP], bottomWall=walls[BOTTOM], leftWall=walls[LEFT],
                                       rightWall=walls[RIGHT], targetStress=0.0, maxVelocity=L["wall_speed"],
                                       band=L["servo_band"], deadband=0.5 * L["stress_tolerance"],
                                       stepGain=equilibrium.SERVO_STEP_GAIN)
        eng = rf.defaultEngines(damping=L["damping"], timeStepper=0.5)
        S.engines = eng[:-1] + [self.servo, eng[-1], rf.StabilityGuard()]  # guard: docs/checkpoint.md
        S.densityScaling = L["density_scaling"]
        S.dt = 0.5 * S.criticalDt()
        self.solid, self.envelope = spec.solid_area(), spec.envelope_area()
        self.bonds0 = S.nIntactBonds
        self.h0 = None
        self.e0 = self.e0_envelope = None
        self.checkpoints = None  # a checkpoint.RunCheckpoints, when run() attaches one

    # ---- measurements
    def height(self):
        return self.S.wallPoint(self.walls[TOP])[1] - self.S.wallPoint(self.walls[BOTTOM])[1]

    def width(self):
        return self.S.wallPoint(self.walls[RIGHT])[0] - self.S.wallPoint(self.walls[LEFT])[0]

    def void_ratio(self):
        """e on the sub-disks."""
        return (self.width() * self.height() - self.solid) / self.solid

    def envelope_void_ratio(self):
        """e on the grains' envelopes (their exo-disks)."""
        return (self.width() * self.height() - self.envelope) / self.envelope

    def sigma_v(self):
        return self.servo.verticalStress(self.S)

    # ---- running
    def equilibrate(self, target):
        """Servo, then hold, at `target` Pa until in equilibrium (or the step cap): docs/oedometer.md."""
        S, L = self.S, self.p["loading"]
        self.servo.targetStress = target

        def call(**hooks):  # on_chunk, resume: the checkpoints' (checkpoint.py)
            return equilibrium.servo_then_hold(S.run, self.sigma_v, S.unbalancedForce, self.hold, target,
                                               L["stress_tolerance"], L["unbalanced_force"], self.max_stage_steps,
                                               at_rest=L["stage_end"] == "equilibrium", **hooks)
        return self.checkpoints.call(call) if self.checkpoints else call()

    def hold(self, flag):
        self.servo.active = not flag

    def set_bond_strength(self, stage):
        """The bonds' strength of the preparation (during the seating, which ends the study's
        preparation at 5 kPa: no bond broke there) or of the test (from the first stage on)."""
        s = self.spec.bond_strength(self.p, self.p[stage]["bond_strength"])
        self.S.setBondProperties(-1, -1, s, s)

    def row(self, stage, phase, target, steps, converged):
        S = self.S
        e, ee = self.void_ratio(), self.envelope_void_ratio()
        h = self.height()
        if self.h0 is None:
            self.h0, self.e0, self.e0_envelope = h, e, ee
        broken = self.bonds0 - S.nIntactBonds
        return {"stage": stage, "phase": phase, "target_kPa": target / 1e3, "sigma_v_kPa": self.sigma_v() / 1e3,
                "sigma_h_kPa": self.servo.lateralStress(S) / 1e3, "eps_v": (self.h0 - h) / self.h0, "e": e,
                "e_over_e0": e / self.e0, "e_envelope": ee, "e_envelope_over_e0": ee / self.e0_envelope,
                "height_m": h, "broken_bonds": broken,
                "broken_fraction": broken / max(self.bonds0, 1), "coordination": S.coordinationNumber(),
                "unbalanced": S.unbalancedForce(), "sim_time_s": S.time, "lab_time_s": S.labTime,
                "suction_MPa": S.suction / 1e6, "steps": steps, "converged": int(converged)}

    def lab_hours(self, hours):
        """Advance lab time by the stage's duration: with E2 on, as a hold (log-spaced lab-time
        increments with re-equilibration at the current target), else in one go."""
        if hours <= 0:
            return 0
        if self.S.effects.corrosionRate > 0:
            target = self.servo.targetStress
            steps = [0]

            def settle(S):
                steps[0] += self.equilibrate(target)[0]
            holds.hold(self.S, hours * 3600.0, first=min(60.0, hours * 3600.0), per_decade=4, equilibrate=settle,
                       **(self.checkpoints.hold_hooks() if self.checkpoints else {}))
            return steps[0]
        self.S.advanceLabTime(hours * 3600.0)
        return 0


def _write_curve(rows, path):
    csv_table.write_table(path, CURVE_COLUMNS, rows)


def read_curve(path):
    """curve.csv (or any CSV of a run) as a csv_table.Table: column -> numpy array."""
    return csv_table.read_table(path)


def _write_breaks(S, path):
    csv_table.write_columns(path, S.breakEvents(), rf.BREAK_COLUMNS, digits=9, int_columns=rf._INT_COLUMNS)


def _grain_row(S, stage):
    fr = S.fragments()
    grains = fr["grain"][fr["grain"] >= 0]
    ng = len(np.unique(grains)) if len(grains) else 0
    per_grain = np.bincount(grains) if len(grains) else np.zeros(0)
    return {"stage": stage, "fragments": int(len(grains)), "mean_diameter_m": float(np.mean(fr["diameter"])) if len(fr["diameter"]) else 0.0,
            "median_diameter_m": float(np.median(fr["diameter"])) if len(fr["diameter"]) else 0.0,
            "intact_grain_fraction": float(np.mean(per_grain[per_grain > 0] == 1)) if ng else 1.0}


def _write_rows(rows, cols, path):
    csv_table.write_table(path, cols, rows)


def default_snapshot_stages(protocol):
    """Like the study's Figure 4: three loading stages (about 1/5, 3/5 and all of the way to the
    peak) and the first unloading stage."""
    st = protocol["stages"]
    load = [i + 1 for i, s in enumerate(st) if s["phase"] == "loading"]
    unload = [i + 1 for i, s in enumerate(st) if s["phase"] == "unloading"]
    pick = sorted({load[max(0, len(load) // 5 - 1)], load[(3 * len(load)) // 5 - 1], load[-1]}) if load else []
    return pick + unload[:1]


def run(spec, p, protocol, outdir, effects=None, threads=None, snapshot_stages=None, max_stage_steps=2_000_000,
        progress=True, specimen_path=None, seed=None, log=print, checkpoint_every_steps=None, checkpoint_every_s=None,
        resume=False):
    """Run a protocol; returns the curve rows. Output files appear in `outdir` as stages end.
    checkpoint_every_steps / checkpoint_every_s: save a checkpoint (outdir/checkpoint.rfck) that
    often; resume: continue from it, bit-identically (docs/checkpoint.md)."""
    t0 = time.perf_counter()
    check_quasi_static(p, spec.header.get("scale", 1.0), protocol)  # before anything is written
    os.makedirs(outdir, exist_ok=True)
    oed = Oedometer(spec, p, effects=effects, threads=threads, max_stage_steps=max_stage_steps, log=log)
    S = oed.S
    stages = protocol["stages"]
    snaps = set(default_snapshot_stages(protocol) if snapshot_stages is None else snapshot_stages)
    manifest_extra = {"engine": "rockfill", "test": protocol["name"], "protocol": protocol,
                      "effects": S.effectValues(), "threads": rf.numThreads(), "scale": spec.header.get("scale"),
                      "specimen": {"path": os.path.abspath(specimen_path) if specimen_path else None,
                                   "sha256": spec._digest(), "seed": spec.header.get("seed"),
                                   "grains": spec.n_grains, "clumps": spec.n_clumps, "disks": spec.n_disks,
                                   "bonds": spec.n_bonds, "void_ratio": spec.void_ratio(),
                                   "envelope_void_ratio": spec.envelope_void_ratio(),
                                   "preparation_density_scaling": spec.header.get("density_scaling"),
                                   "preparation_converged": spec.header.get("preparation_converged")},
                      "bonds": bond_summary(spec, p, protocol["name"]),
                      "density_scaling": {"test": p["loading"]["density_scaling"],
                                          "inertial_number_at_seating": inertial_number(p, spec.header.get("scale", 1.0),
                                                                                        protocol["initial"]["stress"]),
                                          "note": "inertial masses x f in every stage (PFC's density scaling); weight "
                                                  "unscaled, and there is no gravity"},
                      "calibrated": p.get("calibrated", {})}
    run_seed = spec.header.get("seed") if seed is None else seed
    ck = checkpoint.RunCheckpoints(oed, outdir, checkpoint.run_identity(manifest_extra, p, max_stage_steps, snaps),
                                   checkpoint_every_steps, checkpoint_every_s, log)
    if resume:
        ck.resume()
    rows, grains, strong, packed = ck.rows, ck.grains, ck.strong, ck.packing
    friction = p["test"]["friction"]
    manifest.write_manifest(outdir, p, run_seed, dict(manifest_extra, status="running"))
    bar = Progress(len(stages) + 1, protocol["name"], force=progress)

    init = protocol["initial"]
    if ck.enter(0):
        S.setRelativeHumidity(init["relative_humidity"])
        oed.set_bond_strength("preparation")
    if not ck.done(0):
        steps, ok = oed.equilibrate(init["stress"])
        oed.set_bond_strength("test")
        rows.append(oed.row(0, "seating", init["stress"], steps, ok))
        grains.append(_grain_row(S, 0))
        packed.append(packing_state.packing_row(S, oed.walls, friction, 0))
        if not ok:
            _warn_cap(log, "seating", max_stage_steps, rows[-1], packed[-1])
        _write_curve(rows, os.path.join(outdir, "curve.csv"))
        _write_rows(packed, packing_state.COLUMNS, os.path.join(outdir, "packing.csv"))
    bar.update(1, f"seating {init['stress'] / 1e3:.0f} kPa, e0 = {rows[0]['e']:.4f}")
    for i, st in enumerate(stages, start=1):
        if ck.done(i):  # ended before the checkpoint the run resumed from
            continue
        fresh = ck.enter(i)
        S.stage = i
        ph = st["phase"]
        target = oed.servo.targetStress
        if "stress" in st:
            target = st["stress"]
        if "relative_humidity" in st and fresh:
            S.setRelativeHumidity(st["relative_humidity"])
        steps, ok = oed.equilibrate(target)
        steps += oed.lab_hours(st.get("hours", 0.0))
        rows.append(oed.row(i, ph, target, steps, ok))
        grains.append(_grain_row(S, i))
        packed.append(packing_state.packing_row(S, oed.walls, friction, i))
        if not ok:
            _warn_cap(log, f"stage {i} ({ph}, {target / 1e3:.0f} kPa)", max_stage_steps, rows[-1], packed[-1])
        _write_curve(rows, os.path.join(outdir, "curve.csv"))
        _write_rows(packed, packing_state.COLUMNS, os.path.join(outdir, "packing.csv"))
        _write_breaks(S, os.path.join(outdir, "breaks.csv"))
        _write_rows(grains, list(grains[0]), os.path.join(outdir, "grain_sizes.csv"))
        if i in snaps:
            st_stats = forcechains.write_all(S, os.path.join(outdir, "forcechains"), f"stage_{i:02d}", _box(oed),
                                             f"{protocol['name']} stage {i} ({ph}, {target / 1e3:.0f} kPa)")
            strong.append(dict(stage=i, phase=ph, target_kPa=target / 1e3, **st_stats))
            _write_rows(strong, list(strong[0]), os.path.join(outdir, "strong_network.csv"))
        r = rows[-1]
        bar.update(i + 1, f"stage {i}/{len(stages)} {ph} {r['sigma_v_kPa']:7.1f} kPa e {r['e']:.4f} "
                          f"broken {r['broken_bonds']}")
    bar.close()
    ck.finish()
    _write_breaks(S, os.path.join(outdir, "breaks.csv"))
    from rockfill.common import plots
    plots.curve_plot(rows, os.path.join(outdir, "curve.png"), protocol["name"])
    manifest.write_manifest(outdir, p, run_seed, dict(manifest_extra, status="finished",
                                                   e0={"subdisks": rows[0]["e"], "envelopes": rows[0]["e_envelope"]},
                                                   run_seconds=time.perf_counter() - t0, steps=S.iter,
                                                   checkpoints=ck.summary(time.perf_counter() - t0)))
    return rows


def bond_summary(spec, p, test):
    """The bond law's values of this run in the law's units, from the parameter file's (one
    convention: docs/study-parameters.md), with the stretch that breaks a bond of the test's
    stiffness in pure tension."""
    kn = spec.bond_stiffness(p, p["bond_stiffness_by_test"].get(test, p["preparation"]["bond_stiffness"]))
    sc = spec.bond_strength(p, p["test"]["bond_strength"])
    return {"stiffness_units": p["bond_stiffness_units"], "strength_units": p["bond_strength_units"],
            "area_ref_m2": spec.bond_area_ref(p), "test_strength_Pa": sc,
            "preparation_strength_Pa": spec.bond_strength(p, p["preparation"]["bond_strength"]),
            "breaking_stretch_m": sc / kn}


def _warn_cap(log, what, cap, row, pk):
    log(f"warning: {what} hit the step cap ({cap}) before equilibrium: sigma_v {row['sigma_v_kPa']:.1f} kPa, "
        f"unbalanced {row['unbalanced']:.3g}; between grains {pk['grain_coordination']:.2f} contacts per grain, "
        f"{100 * pk['sliding_fraction']:.0f} % of them sliding (near 3 and sliding: the packing creeps at its "
        f"frictional limit, docs/run-outputs.md)")


def _box(oed):
    S, w = oed.S, oed.walls
    return (S.wallPoint(w[LEFT])[0], S.wallPoint(w[RIGHT])[0], S.wallPoint(w[BOTTOM])[1], S.wallPoint(w[TOP])[1])


def summary(rows, n_bonds):
    """The numbers the study reports, from a curve."""
    load = [r for r in rows if r["phase"] == "loading"]
    peak = max(rows, key=lambda r: r["target_kPa"])
    after = rows[rows.index(peak):]
    unload = [r for r in after if r["phase"] == "unloading"]
    return {"e0": rows[0]["e"], "e0_envelope": rows[0]["e_envelope"], "e_peak": peak["e"], "eps_peak": peak["eps_v"],
            "broken_fraction_at_peak": peak["broken_fraction"],
            "broken_during_unloading": (unload[-1]["broken_bonds"] - peak["broken_bonds"]) if unload else 0,
            "e_after_unloading": unload[-1]["e"] if unload else math.nan,
            "irrecoverable_eps": unload[-1]["eps_v"] if unload else math.nan,
            "loading_stages": len(load), "bonds": n_bonds}


def dumps(o):
    return json.dumps(o, indent=2, sort_keys=True)
