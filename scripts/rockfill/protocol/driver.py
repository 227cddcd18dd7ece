"""The protocol driver: one stage loop for both engines (docs/stage-driver.md).

run_protocol runs a protocol's stages in order, each through run_stage, on an engine behind the
EngineAdapter interface: our engine (rockfill.engines.rockfill_engine.RockfillOedometer) or
stock YADE (rockfill.engines.yade_oedometer.YadeOedometer). The driver owns what is the same in
both: the order of a stage's actions, its row of each table, the warnings, the snapshots, the
checkpoint positions and the output files (rockfill.protocol.outputs, one schema)."""
import os
import time
from dataclasses import dataclass, field
from typing import Callable, NamedTuple, Optional, Protocol

import numpy as np

from rockfill.protocol import checkpoint, packing_state
from rockfill.protocol.outputs import RunOutputs
from rockfill.specimen.grain_contacts import GrainContacts


class StageMeasurements(NamedTuple):
    """What an engine measures at a stage end, in SI units: the wall stresses sigma_v (vertical,
    mean of top and bottom) and sigma_h (lateral), the wall separation, the void ratios on the
    sub-disks (e) and on the grains' envelopes (e_envelope), the intact bonds, the coordination
    (2 x touching disk pairs between bodies / bodies), the unbalanced-force ratio, the DEM and
    lab times (s), the suction (Pa), the grain contacts (packing.csv) and the fragments (one
    entry per fragment: its grain and equivalent diameter, for grain_sizes.csv)."""
    sigma_v: float
    sigma_h: float
    height: float
    e: float
    e_envelope: float
    intact_bonds: int
    coordination: float
    unbalanced: float
    sim_time: float
    lab_time: float
    suction: float
    contacts: GrainContacts
    fragment_grain: np.ndarray
    fragment_diameter: np.ndarray


class ForceNetwork(NamedTuple):
    """A force-chain snapshot: the contacts (forcechains.CSV_COLUMNS), the disks
    (forcechains.DISK_COLUMNS) and the box (x0, x1, y0, y1)."""
    contacts: dict
    disks: dict
    box: tuple


class EngineAdapter(Protocol):
    """What the driver needs of an engine. `name` is the manifest's engine; `bonds0` the intact
    bonds before the seating (broken_bonds counts from it).

    set_relative_humidity(rh): the suction of that RH and the bond stiffness it switches to.
    set_bond_strength(which): the bonds' strength of the 'preparation' (during the seating) or
    of the 'test' (from its end on).
    begin_stage(stage): the stage now running (0: seating), which tags the breaks.
    equilibrate(target): servo to `target` Pa, then hold, by loading.stage_end
    (equilibrium.servo_then_hold); returns (steps, converged).
    advance_lab_time(hours): the stage's lab-time hold; returns the steps it took.
    measure(): StageMeasurements now.
    force_network(): ForceNetwork now (a snapshot).
    break_events(): the bond-break log as a dict of arrays, rockfill.BREAK_COLUMNS.
    attach_checkpoints(outdir, identity, record, every_steps, every_s, log): the run's
    checkpoint positions (checkpoint.RunCheckpoints, or checkpoint.NoCheckpoints for an engine
    that takes none), through which the engine's equilibrium calls then go.
    manifest(): the engine's own manifest entries (effects, threads, density_scaling, steps, and
    for YADE its 'yade' section).
    finish(): the end of the run (the engine's last checks)."""
    name: str
    bonds0: int

    def set_relative_humidity(self, rh: float) -> None: ...
    def set_bond_strength(self, which: str) -> None: ...
    def begin_stage(self, stage: int) -> None: ...
    def equilibrate(self, target: float) -> tuple: ...
    def advance_lab_time(self, hours: float) -> int: ...
    def measure(self) -> StageMeasurements: ...
    def force_network(self) -> ForceNetwork: ...
    def break_events(self) -> dict: ...
    def attach_checkpoints(self, outdir, identity, record, every_steps, every_s, log): ...
    def manifest(self) -> dict: ...
    def finish(self) -> None: ...


@dataclass
class RunRecord:
    """What a run has produced (the rows of curve.csv, grain_sizes.csv, packing.csv and
    strong_network.csv) and the seating's reference values; a checkpoint stores it."""
    bonds0: int
    rows: list = field(default_factory=list)
    grains: list = field(default_factory=list)
    packing: list = field(default_factory=list)
    strong: list = field(default_factory=list)
    h0: Optional[float] = None
    e0: Optional[float] = None
    e0_envelope: Optional[float] = None


class StageSpec(NamedTuple):
    """Stage `index` of a protocol (0: the seating): its phase, its target stress (Pa: the last
    one given up to it), the relative humidity it sets (None: unchanged) and its lab hours."""
    index: int
    phase: str
    target: float
    relative_humidity: Optional[float]
    hours: float


def stage_spec(protocol: dict, index: int) -> StageSpec:
    """Stage `index` of a validated protocol (0: the seating at its initial stress and RH)."""
    stages = protocol["stages"]
    if not 0 <= index <= len(stages):
        raise ValueError(f"stage index = {index}: the protocol {protocol['name']!r} has stages 0 (seating) to "
                         f"{len(stages)}")
    init = protocol["initial"]
    if index == 0:
        return StageSpec(0, "seating", init["stress"], init["relative_humidity"], 0.0)
    target = init["stress"]
    for st in stages[:index]:
        target = st.get("stress", target)
    st = stages[index - 1]
    return StageSpec(index, st["phase"], target, st.get("relative_humidity"), st.get("hours", 0.0))


def default_snapshot_stages(protocol: dict) -> list:
    """Like the study's Figure 4: three loading stages (about 1/5, 3/5 and all of the way to the
    peak) and the first unloading stage."""
    st = protocol["stages"]
    load = [i + 1 for i, s in enumerate(st) if s["phase"] == "loading"]
    unload = [i + 1 for i, s in enumerate(st) if s["phase"] == "unloading"]
    pick = sorted({load[max(0, len(load) // 5 - 1)], load[(3 * len(load)) // 5 - 1], load[-1]}) if load else []
    return pick + unload[:1]


def curve_row(stage: StageSpec, steps: int, converged: bool, m: StageMeasurements, record: RunRecord) -> dict:
    """The stage's row of curve.csv; the first row (the seating) sets H0 and both e0."""
    if record.h0 is None:
        record.h0, record.e0, record.e0_envelope = m.height, m.e, m.e_envelope
    broken = record.bonds0 - m.intact_bonds
    return {"stage": stage.index, "phase": stage.phase, "target_kPa": stage.target / 1e3,
            "sigma_v_kPa": m.sigma_v / 1e3, "sigma_h_kPa": m.sigma_h / 1e3, "eps_v": (record.h0 - m.height) / record.h0,
            "e": m.e, "e_over_e0": m.e / record.e0, "e_envelope": m.e_envelope,
            "e_envelope_over_e0": m.e_envelope / record.e0_envelope, "height_m": m.height, "broken_bonds": broken,
            "broken_fraction": broken / max(record.bonds0, 1), "coordination": m.coordination,
            "unbalanced": m.unbalanced, "sim_time_s": m.sim_time, "lab_time_s": m.lab_time,
            "suction_MPa": m.suction / 1e6, "steps": steps, "converged": int(converged)}


def grain_size_row(stage: int, fragment_grain, fragment_diameter) -> dict:
    """The stage's row of grain_sizes.csv: fragments (of a grain: a fragment outside any grain,
    grain < 0, is not counted), their mean and median equivalent diameter, and the share of
    grains still in one piece."""
    grains = fragment_grain[fragment_grain >= 0]
    ng = len(np.unique(grains)) if len(grains) else 0
    per_grain = np.bincount(grains) if len(grains) else np.zeros(0)
    d = fragment_diameter
    return {"stage": stage, "fragments": int(len(grains)), "mean_diameter_m": float(np.mean(d)) if len(d) else 0.0,
            "median_diameter_m": float(np.median(d)) if len(d) else 0.0,
            "intact_grain_fraction": float(np.mean(per_grain[per_grain > 0] == 1)) if ng else 1.0}


@dataclass
class ProtocolRun:
    """One run of a protocol in progress: what run_stage needs besides the engine."""
    protocol: dict
    record: RunRecord
    positions: object  # checkpoint.RunCheckpoints or checkpoint.NoCheckpoints
    outputs: RunOutputs
    snapshot_stages: set
    friction: float  # test.friction: the Coulomb limit of packing.csv's sliding share
    max_stage_steps: int
    log: Callable


def run_stage(engine: EngineAdapter, run: ProtocolRun, index: int) -> Optional[dict]:
    """Run stage `index` of the protocol (0: the seating) and return its curve row (None when
    the stage ended before the checkpoint the run resumed from).

    In order: the stage's opening actions (its relative humidity and the stiffness it switches
    to; at the seating also the preparation's bond strength), unless the run resumes inside the
    stage; servo to its target and hold (equilibrate, through the checkpoints); at the seating's
    end the test's bond strength; its lab-time hold; then its rows of curve.csv,
    grain_sizes.csv and packing.csv, a warning at the step cap, the force-chain snapshot if
    asked, and every table rewritten."""
    positions, record = run.positions, run.record
    if positions.done(index):
        return None
    opening = positions.enter(index)
    stage = stage_spec(run.protocol, index)
    engine.begin_stage(index)
    if opening and stage.relative_humidity is not None:
        engine.set_relative_humidity(stage.relative_humidity)
    if opening and index == 0:
        engine.set_bond_strength("preparation")
    steps, converged = engine.equilibrate(stage.target)
    if index == 0:
        engine.set_bond_strength("test")
    steps += engine.advance_lab_time(stage.hours)
    m = engine.measure()
    row = curve_row(stage, steps, converged, m, record)
    record.rows.append(row)
    record.grains.append(grain_size_row(index, m.fragment_grain, m.fragment_diameter))
    record.packing.append(packing_state.packing_row_of(m.contacts, run.friction, index))
    if not converged:
        what = "seating" if index == 0 else f"stage {index} ({stage.phase}, {stage.target / 1e3:.0f} kPa)"
        _warn_cap(run.log, what, run.max_stage_steps, row, record.packing[-1])
    if index in run.snapshot_stages:
        title = f"{run.protocol['name']} stage {index} ({stage.phase}, {stage.target / 1e3:.0f} kPa)"
        stats = run.outputs.write_snapshot(engine.force_network(), index, title)
        record.strong.append(dict(stage=index, phase=stage.phase, target_kPa=stage.target / 1e3, **stats))
    run.outputs.write_tables(record, engine.break_events())
    return row


def run_protocol(engine: EngineAdapter, spec, p: dict, protocol: dict, outdir: str, *, test: Optional[str] = None,
                 seed=None, specimen_path: Optional[str] = None, snapshot_stages=None, max_stage_steps: int,
                 checkpoint_every_steps=None, checkpoint_every_s=None, resume: bool = False,
                 manifest_extra: Optional[dict] = None, report: Optional[Callable] = None, log: Callable = print,
                 started: Optional[float] = None) -> list:
    """Run the protocol's stages in order on the engine (the seating, then each stage, each by
    run_stage) and write the outputs into `outdir` as they come (docs/run-outputs.md); returns
    the curve rows. test: the manifest's test (default the protocol's name); seed: the
    manifest's (default the specimen's); snapshot_stages: force-chain snapshots (default
    default_snapshot_stages); report(index, row): called after each stage that ran;
    checkpoint_every_*, resume: docs/checkpoint.md (engines that take checkpoints); started:
    the perf_counter time the run began (default now), for run_seconds."""
    t0 = time.perf_counter() if started is None else started
    outputs = RunOutputs(outdir)
    snaps = set(default_snapshot_stages(protocol) if snapshot_stages is None else snapshot_stages)
    fields = dict(manifest_fields(engine, spec, p, protocol, test or protocol["name"], specimen_path),
                  **(manifest_extra or {}))
    record = RunRecord(bonds0=engine.bonds0)
    positions = engine.attach_checkpoints(outdir, checkpoint.run_identity(fields, p, max_stage_steps, snaps), record,
                                          checkpoint_every_steps, checkpoint_every_s, log)
    if resume:
        positions.resume()
    run_seed = spec.header.get("seed") if seed is None else seed
    outputs.write_manifest(p, run_seed, dict(fields, status="running"))
    run = ProtocolRun(protocol, record, positions, outputs, snaps, p["test"]["friction"], max_stage_steps, log)
    for index in range(len(protocol["stages"]) + 1):
        row = run_stage(engine, run, index)
        if row is not None and report:
            report(index, row)
    positions.finish()
    engine.finish()
    outputs.write_tables(record, engine.break_events())
    outputs.write_plot(record.rows, plot_title(engine, protocol))
    rows = record.rows
    outputs.write_manifest(p, run_seed, dict(fields, **engine.manifest(), status="finished",
                                             e0={"subdisks": rows[0]["e"], "envelopes": rows[0]["e_envelope"]},
                                             run_seconds=time.perf_counter() - t0,
                                             checkpoints=positions.summary(time.perf_counter() - t0)))
    outputs.write_page()
    return rows


def plot_title(engine: EngineAdapter, protocol: dict) -> str:
    """curve.png's title: the protocol's name, with the engine's when it is not ours."""
    return protocol["name"] if engine.name == "rockfill" else f"{protocol['name']} ({engine.name})"


def manifest_fields(engine: EngineAdapter, spec, p: dict, protocol: dict, test: str, specimen_path=None) -> dict:
    """The manifest's entries of a run (docs/run-outputs.md), the same keys for both engines:
    the engine, test, protocol, scale, specimen, bond values and calibrated parameters, and the
    engine's own entries (EngineAdapter.manifest)."""
    return dict({"engine": engine.name, "test": test, "protocol": protocol, "scale": spec.header.get("scale"),
                 "specimen": specimen_fields(spec, specimen_path), "bonds": bond_summary(spec, p, test),
                 "calibrated": p.get("calibrated", {})}, **engine.manifest())


def specimen_fields(spec, specimen_path=None) -> dict:
    """The manifest's 'specimen': the file, its checksum and seed, its counts and void ratios."""
    return {"path": os.path.abspath(specimen_path) if specimen_path else None, "sha256": spec.digest(),
            "seed": spec.header.get("seed"), "grains": spec.n_grains, "clumps": spec.n_clumps, "disks": spec.n_disks,
            "bonds": spec.n_bonds, "void_ratio": spec.void_ratio(), "envelope_void_ratio": spec.envelope_void_ratio(),
            "preparation_density_scaling": spec.header.get("density_scaling"),
            "preparation_converged": spec.header.get("preparation_converged")}


def bond_summary(spec, p: dict, test: str) -> dict:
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
