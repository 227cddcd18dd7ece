#!/usr/bin/python3
"""Parametric study: one oedometer run per row of a parameter table or sweep (docs/study.md).

    /usr/bin/python3 scripts/study.py TABLE_OR_SWEEP --out out/study/NAME [--workers N]
    /usr/bin/python3 scripts/study.py TABLE_OR_SWEEP --out out/study/NAME --scheduler tcp://HOST:8786

TABLE: the format yade-batch reads (a header of column names, one row per run; columns are
study parameters like test.friction, and test, seed, scale, effect.NAME). SWEEP: a JSON
rockfill-sweep/1 file (grid or Latin hypercube). Each row runs in OUT/runs/KEY/; OUT/results.csv
gathers the rows and OUT/summary.png plots them. A rerun skips the finished rows.
Exit status: 0 all rows ok, 1 some rows failed (one line each on stderr, with the log that holds
the traceback of a failed run: OUT/runs/KEY/run.log), 2 bad input.
"""
import argparse
import os
import sys


from rockfill.inputs import params
from rockfill.study import runner
from rockfill.inputs.params import InputFileError


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n".join(__doc__.split("\n")[2:]))
    ap.add_argument("source", help="parameter table, or sweep description (JSON)")
    ap.add_argument("--out", default=None, help="study folder (default out/study/NAME, NAME the source file's stem)")
    ap.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per CPU)")
    ap.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT", help="run on this dask.distributed scheduler")
    ap.add_argument("--params", default=None, help="study parameter file (default data/study.json)")
    ap.add_argument("--specimens", default=None, help="specimen cache folder (default out/specimens)")
    ap.add_argument("--max-stage-steps", type=int, default=runner.MAX_STAGE_STEPS)
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    if a.workers is not None and a.workers < 1:
        ap.error(f"--workers = {a.workers}: must be >= 1")
    if a.max_stage_steps < 1:
        ap.error(f"--max-stage-steps = {a.max_stage_steps}: must be >= 1")
    a.out = a.out or os.path.join("out", "study", os.path.splitext(os.path.basename(a.source))[0])
    return a


def main(argv):
    a = parse_args(argv)
    log = (lambda m: None) if a.quiet else (lambda m: print(m, flush=True))
    try:
        rep = runner.run_study(a.source, a.out, base=params.load_study(a.params), workers=a.workers,
                              scheduler=a.scheduler, max_stage_steps=a.max_stage_steps, specimens=a.specimens,
                              progress=not a.quiet, log=log)
    except InputFileError as e:
        print(f"study: error: {e}", file=sys.stderr)
        return 2
    for r in rep.results:
        if r["status"] != "ok":
            print(f"study: {runner.failure_line(r)}", file=sys.stderr)
    print(f"study: {len(rep.results) - len(rep.failed)} of {len(rep.results)} rows ok ({len(rep.ran)} run now, "
          f"{len(rep.skipped)} finished earlier); results: {rep.out}/results.csv, plot: {rep.out}/summary.png")
    return 1 if rep.failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
