#!/usr/bin/python3
"""Oedometer test of the study (DU50.1, DU50.2 with flooding, DU50.3, or a protocol file).

    /usr/bin/python3 scripts/oedometer.py --test DU50.1 [--scale 0.1] [--seed 1] [--out DIR]
    yade-double -n -x scripts/oedometer.py --test DU50.2 --scale 1 --out out/DU50.2

Builds (or reuses) the hex-packed bonded specimen for the given scale and seed, runs the test's
stages with a servo on the top and bottom walls, and writes curve.csv, curve.png, breaks.csv,
grain_sizes.csv, force chains (CSV, VTP, PNG) and manifest.json into the output folder
(docs/run-outputs.md). --scale 1 is the study's specimen (0.5 m x 0.474 m, 317 grains).
"""
import argparse
import os
import sys
import time


import rockfill as rf
from rockfill.protocol import checkpoint, oedometer
from rockfill.inputs import params
from rockfill.common import progress
from rockfill.specimen import builder
from rockfill.inputs.params import InputFileError, parse_effects
from rockfill.specimen.cache import preparation_bond_stiffness, specimen_for


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n".join(__doc__.split("\n")[2:]))
    ap.add_argument("--test", default="DU50.1", help=f"test name ({', '.join(params.protocol_names())}) or a protocol file")
    ap.add_argument("--scale", type=float, default=0.1, help="specimen area relative to the study's (default 0.1; 1 = study)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default=None, help="output folder (default out/oedometer/TEST_scaleS_seedN)")
    ap.add_argument("--overwrite", action="store_true", help="reuse an output folder that already holds a run")
    ap.add_argument("--specimen", default=None, help="a saved specimen file (default: build or reuse one for scale/seed)")
    ap.add_argument("--shared-specimen", action="store_true",
                    help="prepare the specimen with preparation.bond_stiffness, one specimen for all tests (default: "
                         "with the test's own bond stiffness, bond_stiffness_by_test, as the study prepared each test)")
    ap.add_argument("--params", default=None, help="study parameter file (default data/study.json, the calibrated "
                    "reading; data/study-literal.json is the tables as printed)")
    ap.add_argument("--set", action="append", metavar="NAME=VALUE", help="override a parameter, e.g. --set test.friction=0.4")
    ap.add_argument("--effect", action="append", metavar="NAME=VALUE", help="switch an effect on, e.g. --effect weakeningLoss=0.3")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--max-stage-steps", type=int, default=2_000_000)
    ap.add_argument("--snapshots", default=None, help="stages for force-chain snapshots, e.g. 2,6,10,11 (default: like Figure 4)")
    ap.add_argument("--checkpoint-every", type=int, default=None, metavar="N",
                    help="save a checkpoint of the run every N steps (OUT/checkpoint.rfck; docs/checkpoint.md)")
    ap.add_argument("--checkpoint-minutes", type=float, default=None, metavar="M", help="... or every M minutes")
    ap.add_argument("--resume", action="store_true", help="continue from the checkpoint in the output folder "
                    "(same options as the interrupted run)")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    log = (lambda m: None) if a.quiet else (lambda m: print(m, flush=True))
    try:
        if not (a.scale > 0):
            ap.error(f"--scale = {a.scale}: must be > 0")
        if a.threads is not None and a.threads < 1:
            ap.error(f"--threads = {a.threads}: must be >= 1")
        p = params.override(params.load_study(a.params), a.set)
        protocol = params.load_protocol(a.test)
        effects = parse_effects(a.effect)
        snaps = [int(x) for x in a.snapshots.split(",")] if a.snapshots else None
        out = a.out or os.path.join("out", "oedometer", f"{protocol['name']}_scale{a.scale:g}_seed{a.seed}")
        if os.path.exists(os.path.join(out, "manifest.json")) and not (a.overwrite or a.resume):
            ap.error(f"output folder {out} already holds a run; pass --overwrite or choose another --out")
        if a.threads:
            rf.setNumThreads(a.threads)
        # The rate guard before a specimen is built or a file written, at the scale of the
        # specimen run (a given specimen file's own, which --scale does not change).
        spec = builder.load(a.specimen) if a.specimen else None
        oedometer.check_quasi_static(p, spec.header.get("scale", a.scale) if spec else a.scale, protocol)
        if spec:
            spath = a.specimen
        else:
            kb = preparation_bond_stiffness(p, protocol["name"], a.shared_specimen)
            status = progress.StatusLine("specimen") if not a.quiet else None
            try:
                spec, spath = specimen_for(p, a.scale, a.seed, os.path.join("out", "specimens"), log, bond_stiffness=kb,
                                           status=status)
            finally:
                if status:
                    status.close()
        log(f"{protocol['name']}: {spec.n_grains} grains, {spec.n_clumps} clumps, {spec.n_disks} disks, "
            f"{spec.n_bonds} bonds, e = {spec.void_ratio():.3f} on the sub-disks, {spec.envelope_void_ratio():.3f} on "
            f"the grains' envelopes")
        t = time.perf_counter()
        checkpoint.stop_on_signals()  # SIGTERM: checkpoint, then stop (exit 143)
        rows = oedometer.run(spec, p, protocol, out, effects=effects, snapshot_stages=snaps,
                             max_stage_steps=a.max_stage_steps, progress=not a.quiet, specimen_path=spath, seed=a.seed,
                             log=log, checkpoint_every_steps=a.checkpoint_every,
                             checkpoint_every_s=a.checkpoint_minutes * 60 if a.checkpoint_minutes else None,
                             resume=a.resume)
    except (InputFileError, ValueError) as e:
        print(f"oedometer: error: {e}", file=sys.stderr)
        return 2
    except checkpoint.Stopped as e:
        print(f"oedometer: {e}; continue with the same command and --resume", file=sys.stderr)
        return 128 + e.signum
    except rf.StabilityError as e:
        ck = checkpoint.checkpoint_path(out)
        print(f"oedometer: {e}\noedometer: the last good checkpoint is "
              f"{ck if os.path.exists(ck) else 'none (no checkpoint was saved)'}", file=sys.stderr)
        return 3
    s = oedometer.summary(rows, spec.n_bonds)
    print(f"{protocol['name']} done in {time.perf_counter() - t:.0f} s: e0 {s['e0']:.4f} (sub-disks), "
          f"{s['e0_envelope']:.4f} (grain envelopes), e at peak {s['e_peak']:.4f} "
          f"(strain {100 * s['eps_peak']:.2f} %), bonds broken at peak {100 * s['broken_fraction_at_peak']:.2f} %, "
          f"broken during unloading {s['broken_during_unloading']}, irrecoverable strain {100 * s['irrecoverable_eps']:.2f} %")
    print(f"results: {out}/curve.csv, plots: {out}/curve.png, force chains: {out}/forcechains/")
    print(f"page: {os.path.join(out, 'index.html')} (open it in a browser)")
    return 0


if __name__ == "__main__":
    from rockfill.engines.yade_entry import run_main
    run_main(main)
