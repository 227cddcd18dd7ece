#!/usr/bin/python3
"""Sim-to-real gap diagnosis of the DEM against lab tables or the study's facts (docs/diagnosis.md).

    /usr/bin/python3 scripts/diagnose.py data/lab/DU50.2.csv --out out/diagnosis/DU50.2
    /usr/bin/python3 scripts/diagnose.py twin.csv --candidate weakeningLoss=0.8 --candidate corrosionRate=0.01
    /usr/bin/python3 scripts/diagnose.py --facts data/lab/study_facts.json --facts-tests DU50.2 --out out/diagnosis/facts
    yade-double -n -x scripts/diagnose.py twin.csv --scale 0.03 --workers 1

Builds a noise model from replicate DEM packings, trains and checks GP emulators of the DEM
over the calibration (--calibrate) and each candidate effect (--candidate), calibrates, tests
for a gap, locates it (test x phase x stress band), says which candidates are testable, which
one explains the gap and how far it shrinks. Writes OUT/index.html (the page), report.md, report.json
and OUT/figures/. DEM runs go through the study runner (local pool, or --scheduler for dask)
into --cache, and a rerun reuses every finished run.
Exit status: 0 done, 1 the replicate runs failed (one line on stderr names a failed run and the log
that holds its traceback), 2 bad input, 3 the emulator check failed (the report says why).
"""
import argparse
import os
import sys


from rockfill.inputs import labdata, params
from rockfill.diagnosis.model import candidates, designs, runs, stand_in
from rockfill.diagnosis.model.runs import RunFailed
from rockfill.diagnosis.analysis import facts
from rockfill.diagnosis.data import observations
from rockfill.diagnosis import pipeline
from rockfill.diagnosis.report import writer
from rockfill.diagnosis.statistics.noise import LIKELIHOODS, MIN_REPLICATES
from rockfill.inputs.params import InputFileError


DEFAULT_SCALE = 0.1


def add_model_options(ap):
    """The options of the model runs, the design and the tests (shared with validate_diagnosis.py)."""
    ap.add_argument("--candidate", action="append", metavar="NAME[=HI]",
                    help=f"candidate effect switch and strength range (default: all of {', '.join(candidates.SWITCHES)})")
    ap.add_argument("--calibrate", action="append", metavar="NAME=LO:HI[:log]",
                    help=f"base calibration parameter (default {candidates.DEFAULT_CALIBRATION})")
    ap.add_argument("--nominal", action="append", metavar="NAME=VALUE", help="calibration of the replicate runs "
                    "(default: the centre of the box)")
    ap.add_argument("--effect-setting", action="append", metavar="NAME=VALUE", help="fixed effect shape parameter")
    ap.add_argument("--cache", default=os.path.join("out", "diagnosis", "dem-cache"),
                    help="DEM runs (shared by diagnoses: a rerun reuses them)")
    ap.add_argument("--scale", type=float, default=DEFAULT_SCALE,
                    help=f"specimen scale (default {DEFAULT_SCALE}: 32 grains, docs/results/diagnosis-size.md)")
    ap.add_argument("--max-stage-steps", type=int, default=runs.MAX_STAGE_STEPS,
                    help=f"step cap per stage (default {runs.MAX_STAGE_STEPS})")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default one per CPU)")
    ap.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="dask.distributed scheduler")
    ap.add_argument("--specimens", default=None, help="specimen cache (default CACHE/specimens)")
    sizes = designs.DesignSizes()
    ap.add_argument("--replicates", type=int, default=sizes.replicates, help="replicate specimen seeds (noise model)")
    ap.add_argument("--train-base", type=int, default=sizes.base_train)
    ap.add_argument("--train-candidate", type=int, default=sizes.candidate_train)
    ap.add_argument("--holdout", type=int, default=sizes.holdout, help="held-out runs per emulator (>= 10)")
    ap.add_argument("--design-seed", type=int, default=2024)
    ap.add_argument("--unpaired", dest="paired", action="store_false",
                    help="do not run each candidate training run again without the effect on the same packing (by "
                         "default it is, and the effect is emulated as the difference: common random numbers)")
    ap.add_argument("--likelihood", choices=LIKELIHOODS, default="student",
                    help="density of the innovations: student (t with R - 1 d.o.f., the default: a packing outside "
                         "the replicates' spread) or normal")
    ap.add_argument("--null-runs", type=int, default=12, help="fresh packings run at the fitted calibration: the "
                    "noise model there and the null of every test calibrated by simulation (0: none; else >= 5)")
    ap.add_argument("--power-runs", type=int, default=5, help="fresh packings per tested candidate at its MDE "
                    "(simulated power; 0: none)")
    ap.add_argument("--wave", type=int, default=sizes.wave, help="runs a wave of the sequential design adds to an emulator "
                    "that fails its check on the wetting and hold increments")
    ap.add_argument("--max-waves", type=int, default=sizes.max_waves, help="waves before such a candidate is emulator-limited")
    ap.add_argument("--discrepancy", type=float, default=0.0, metavar="CV", help="model discrepancy: an independent "
                    "s.d. of CV times each strain increment, for what a 2D model cannot represent (0 to 1)")
    ap.add_argument("--discrepancy-floor", type=float, default=0.0, metavar="SD",
                    help="... and an s.d. of SD (strain) on every increment, even those the model hardly moves")
    ap.add_argument("--alpha", type=float, default=0.05)
    ap.add_argument("--power", type=float, default=0.8)
    ap.add_argument("--stand-in", action="store_true", help="use the analytic stand-in instead of the DEM (seconds)")
    ap.add_argument("--quiet", action="store_true")


def check_model_options(ap, a):
    for name in ("replicates", "train_base", "train_candidate", "holdout", "max_stage_steps"):
        if getattr(a, name) < (2 if name != "holdout" else 10):
            ap.error(f"--{name.replace('_', '-')} = {getattr(a, name)}: too small")
    if not getattr(a, "facts", None) and a.replicates < MIN_REPLICATES:
        ap.error(f"--replicates = {a.replicates}: the noise model of a diagnosis of lab tables needs at least "
                 f"{MIN_REPLICATES} (its seed variance is corrected by (R - 1) / (R - 3))")
    if a.workers is not None and a.workers < 1:
        ap.error(f"--workers = {a.workers}: must be >= 1")
    if a.null_runs != 0 and a.null_runs < MIN_REPLICATES + 1:
        ap.error(f"--null-runs = {a.null_runs}: 0 (none) or at least {MIN_REPLICATES + 1} (each null draw's noise "
                 f"model is made of the other runs)")
    for name, lo in (("power_runs", 0), ("wave", 1), ("max_waves", 0)):
        if getattr(a, name) < lo:
            ap.error(f"--{name.replace('_', '-')} = {getattr(a, name)}: must be >= {lo}")
    if not 0 <= a.discrepancy < 1:
        ap.error(f"--discrepancy = {a.discrepancy}: a relative s.d. in [0, 1)")
    if not 0 <= a.discrepancy_floor < 0.1:
        ap.error(f"--discrepancy-floor = {a.discrepancy_floor}: a strain s.d. in [0, 0.1)")
    if not 0 < a.alpha < 0.5 or not 0 < a.power < 1:
        ap.error(f"--alpha = {a.alpha}, --power = {a.power}: need 0 < alpha < 0.5 and 0 < power < 1")


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n".join(__doc__.split("\n")[2:]))
    ap.add_argument("tables", nargs="*", help="lab tables (rockfill-lab/1 CSV, sidecar beside)")
    ap.add_argument("--facts", default=None, help="diagnose against reported facts (rockfill-facts/1) instead")
    ap.add_argument("--facts-tests", default="DU50.2", help="tests run for --facts (comma-separated; default DU50.2)")
    ap.add_argument("--confirm", type=int, default=None, metavar="N",
                    help="--facts: run each model at its best point on N packings no design run used and count "
                         "the specimens that show the facts (default 5; 0: none)")
    ap.add_argument("--out", default=None, help="report folder (default out/diagnosis/NAME)")
    ap.add_argument("--bands", default=",".join(f"{b:g}" for b in observations.DEFAULT_BANDS_KPA),
                    help="stress band edges of the heat map, kPa")
    add_model_options(ap)
    a = ap.parse_args(argv)
    if bool(a.tables) == bool(a.facts):
        ap.error("give lab tables or --facts (one of them)")
    check_model_options(ap, a)
    if a.confirm is not None and not a.facts:
        ap.error("--confirm applies to --facts only")
    if a.confirm is None:
        a.confirm = 5
    if a.confirm < 0:
        ap.error(f"--confirm = {a.confirm}: must be >= 0 (0: no confirmation runs)")
    return a


def evaluator_for(a, log):
    if a.stand_in:
        return stand_in.synthetic_evaluator
    return runs.DEMEvaluator(a.cache, scale=a.scale, max_stage_steps=a.max_stage_steps, specimens=a.specimens,
                             workers=a.workers, scheduler=a.scheduler,
                             settings=candidates.parse_settings(a.effect_setting), progress=not a.quiet, log=log)


def space_for(a):
    p = params.load_study()
    calibrate = a.calibrate or ([stand_in.CALIBRATION] if a.stand_in else None)
    space = designs.Space(candidates.parse_calibrations(calibrate, p), candidates.parse_candidates(a.candidate))
    nominal = {}
    for item in a.nominal or []:
        name, _, v = item.partition("=")
        if name not in [c.name for c in space.calibration]:
            raise InputFileError(f"--nominal {item!r}: {name} is not a --calibrate parameter")
        nominal[name] = float(v)
    space.nominal = pipeline.nominal_from(space, nominal)
    return space


def options_for(a):
    sizes = designs.DesignSizes(base_train=a.train_base, candidate_train=a.train_candidate, holdout=a.holdout,
                                  replicates=a.replicates, seed=a.design_seed, paired=a.paired, wave=a.wave,
                                  max_waves=a.max_waves)
    return pipeline.Options(alpha=a.alpha, power=a.power, sizes=sizes, likelihood=a.likelihood,
                            null_runs=a.null_runs, power_runs=a.power_runs, discrepancy_cv=a.discrepancy,
                            discrepancy_floor=a.discrepancy_floor)


def run_tables(a, space, evaluator, log):
    bands = [float(x) for x in a.bands.split(",") if x.strip()]
    dataset = observations.load_dataset(a.tables, bands)
    out = a.out or os.path.join("out", "diagnosis", "_".join(dataset.names))
    result = pipeline.diagnose(dataset, space, evaluator, options_for(a), log=log, progress=not a.quiet)
    doc = writer.write_report(result, dataset, out)
    log(f"diagnosis: {doc['status']}; report: {out}/report.md (also report.json, figures/)")
    log(f"page: {os.path.join(out, writer.PAGE)} (open it in a browser)")
    if doc["status"] == "done":
        w = doc["which"]
        log(f"diagnosis: gap at base: {'yes' if doc['base']['gap']['remains'] else 'no'}; best: {w['best']}")
        for k, v in w["verdicts"].items():
            log(f"  {k}: {v}")
    return 0 if doc["status"] == "done" else 3


def run_facts(a, space, evaluator, log):
    doc_facts = labdata.load_facts(a.facts)
    tests = [t.strip() for t in a.facts_tests.split(",") if t.strip()]
    for t in tests:
        params.load_protocol(t)
    out = a.out or os.path.join("out", "diagnosis", "facts")
    doc = facts.diagnose_facts(doc_facts, tests, space, evaluator, options_for(a), log, confirm_runs=a.confirm)
    doc["inputs"] = {"facts": a.facts, "calibration": [c.describe() for c in space.calibration],
                     "candidates": [c.describe_range() for c in space.candidates], "scale": a.scale,
                     "stand_in": a.stand_in, "max_stage_steps": a.max_stage_steps}
    writer.write_facts_report(doc, out)
    log(f"diagnosis (facts): {doc['status']}; report: {out}/report.md")
    log(f"page: {os.path.join(out, writer.PAGE)} (open it in a browser)")
    for line in doc.get("conclusions", []):
        log(f"  {line}")
    return 0 if doc["status"] == "done" else 3


def main(argv):
    a = parse_args(argv)
    log = (lambda m: None) if a.quiet else (lambda m: print(m, flush=True))
    try:
        space = space_for(a)
        evaluator = evaluator_for(a, log)
        return run_facts(a, space, evaluator, log) if a.facts else run_tables(a, space, evaluator, log)
    except (InputFileError, RunFailed) as e:
        print(f"diagnose: error: {e}", file=sys.stderr)
        return 2 if isinstance(e, InputFileError) else 1


if __name__ == "__main__":
    from rockfill.engines.yade_entry import run_main
    run_main(main)
