"""Stock-YADE reference run of the oedometer on a saved specimen (docs/run-outputs.md).

    yade-double -n -j1 -x scripts/yade_reference.py --specimen specimen.npz --test DU50.1 --out DIR
                [--overwrite] [--max-stage-steps N] [--unbreakable] [--set name=value ...]
                [--params study.json] [--servo-period K] [--check-every K] [--bond-plus-contact]
                [--snapshots 2,6,10,11] [--quiet]

Builds the specimen in stock YADE 2023.02a (clumps of spheres with blockedDOFs='zXY',
CohFrictMat bonds, four walls; mapping in scripts/rockfill/engines/yade_oedometer.py), runs the
test's protocol through the protocol driver our engine's runs use (seating at the initial
stress, then each stage) with a servo on the top and bottom walls that mirrors our engine's
OedometerServo, and writes our engine's files, in the same schema, into DIR (manifest.json with
engine "yade", curve.csv, curve.png, breaks.csv, packing.csv, grain_sizes.csv,
strong_network.csv, forcechains/; docs/run-outputs.md), atomically, the tables after each stage.
"""
import argparse
import os
import sys

# yade-double runs scripts with exec (__file__ is the launcher); sys.argv[0] is this script.

from rockfill.inputs import params
from rockfill.specimen import builder
from rockfill.inputs.params import InputFileError
from rockfill.engines.yade_entry import run_main


def main(argv):
    ap = argparse.ArgumentParser(prog="yade_reference.py", description=__doc__.split("\n")[0],
                                 epilog="\n".join(__doc__.split("\n")[1:]),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--specimen", required=True, help="a saved specimen file (rockfill-specimen/2)")
    ap.add_argument("--test", default="DU50.1",
                    help=f"test name ({', '.join(params.protocol_names())}) or a protocol file")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--overwrite", action="store_true", help="reuse an output folder that already holds a run")
    ap.add_argument("--max-stage-steps", type=float, default=2e6, metavar="N",
                    help="step cap per stage (default 2e6); a stage stopped there has converged = 0")
    ap.add_argument("--unbreakable", action="store_true", help="bond strengths 1e30 (no bond breaks)")
    ap.add_argument("--set", action="append", metavar="NAME=VALUE",
                    help="override a study parameter, e.g. --set test.friction=0.4")
    ap.add_argument("--params", default=None, help="study parameter file (default data/study.json)")
    ap.add_argument("--servo-period", type=int, default=1, metavar="K",
                    help="servo update every K steps (default 1, as our engine; 10 overshoots at low targets)")
    ap.add_argument("--bond-plus-contact", action="store_true",
                    help="bond kn, ks = bond stiffness + contact series stiffness (our engine's compression "
                         "stiffness of a bonded pair; default: the bond stiffness alone)")
    ap.add_argument("--check-every", type=int, default=1000, metavar="K",
                    help="stage-end check (and bond scan) every K steps (default 1000)")
    ap.add_argument("--snapshots", default=None,
                    help="stages for force-chain snapshots, e.g. 2,6,10,11 (default: like Figure 4)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    a = ap.parse_args(argv)
    if not (a.max_stage_steps >= 1) or a.max_stage_steps != int(a.max_stage_steps):
        ap.error(f"--max-stage-steps = {a.max_stage_steps:g}: must be a whole number >= 1")
    if a.servo_period < 1 or a.check_every < 1:
        ap.error(f"--servo-period = {a.servo_period}, --check-every = {a.check_every}: both must be >= 1")
    try:
        snaps = [int(x) for x in a.snapshots.split(",")] if a.snapshots else None
    except ValueError:
        ap.error(f"--snapshots = {a.snapshots!r}: stage numbers separated by commas, e.g. 2,6,10,11")
    log = (lambda m: None) if a.quiet else (lambda m: print(m, flush=True))
    try:
        p = params.override(params.load_study(a.params), a.set)
        protocol = params.load_protocol(a.test)
        spec = builder.load(a.specimen)
        from rockfill.engines import yade_oedometer
        rows = yade_oedometer.run_reference(spec, p, protocol, a.out, unbreakable=a.unbreakable,
                                            max_stage_steps=int(a.max_stage_steps), servo_period=a.servo_period,
                                            check_every=a.check_every, overwrite=a.overwrite,
                                            specimen_path=a.specimen, log=log,
                                            bond_plus_contact=a.bond_plus_contact, snapshot_stages=snaps)
    except (InputFileError, FileExistsError) as e:
        print(f"yade_reference.py: error: {e}", file=sys.stderr)
        return 2
    bad = [r["stage"] for r in rows if not r["converged"]]
    log(f"wrote {os.path.join(a.out, 'curve.csv')} ({len(rows)} rows"
        + (f"; not converged: stages {bad}" if bad else "") + ")")
    return 0


if __name__ == "__main__":
    run_main(main)
