#!/usr/bin/python3
"""Reproduction report of the study: its Figures 4 and 5 and its numbers, over seeds (docs/reproduction.md).

    /usr/bin/python3 scripts/study_reproduction.py --runs DIR [--out DIR/report]
    /usr/bin/python3 scripts/study_reproduction.py --runs DIR --run --scale 0.05 [--seeds 1,2,3]
        [--tests DU50.1,DU50.2,DU50.3] [--jobs 2] [-- extra oedometer.py arguments]

DIR holds one oedometer run folder per test and seed, named TEST_seedN (e.g. DU50.2_seed3). With
--run, the missing ones (no finished manifest.json) are made first with scripts/oedometer.py,
--jobs at a time. The report (compression.png, breakage.png, forcechains_TEST_seedN.png,
summary.json, summary.md) is written from the finished runs into --out.
Exit status: 0 done, 1 some runs failed (the report is made from the others), 2 bad input.
"""
import argparse
import os
import sys


from rockfill.study import reproduction
from rockfill.inputs.params import InputFileError


def _list(text, kind, what):
    try:
        items = [kind(x) for x in text.split(",") if x.strip()]
    except ValueError:
        items = []
    if not items:
        raise argparse.ArgumentTypeError(f"{what} = {text!r}: a comma-separated list, e.g. "
                                         f"{'1,2,3' if kind is int else 'DU50.1,DU50.2'}")
    return items


def parse_args(argv):
    extra = []
    if "--" in argv:  # what follows goes to oedometer.py as it is
        i = argv.index("--")
        argv, extra = argv[:i], argv[i + 1:]
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n".join(__doc__.split("\n")[2:]))
    ap.add_argument("--runs", required=True, metavar="DIR", help="folder of the run folders TEST_seedN")
    ap.add_argument("--out", default=None, metavar="DIR", help="report folder (default RUNS/report)")
    ap.add_argument("--run", action="store_true", help="make the missing runs first")
    ap.add_argument("--scale", type=float, default=None, help="with --run: specimen scale of the runs (required)")
    ap.add_argument("--seeds", type=lambda t: _list(t, int, "--seeds"), default=None,
                    help="seeds (default with --run: 1,2,3; for the report: every seed found)")
    ap.add_argument("--tests", type=lambda t: _list(t, str, "--tests"), default=None,
                    help=f"tests (default: {','.join(reproduction.TESTS)} with --run; every test found for the report)")
    ap.add_argument("--jobs", type=int, default=1, help="with --run: runs at a time (default 1)")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    if a.run:
        if a.scale is None:
            ap.error("--run needs --scale (e.g. --scale 0.05; 1 is the study's specimen)")
        if not (a.scale > 0):
            ap.error(f"--scale = {a.scale}: must be > 0")
        if a.jobs < 1:
            ap.error(f"--jobs = {a.jobs}: must be >= 1")
        if a.seeds is not None and min(a.seeds) < 0:
            ap.error(f"--seeds = {a.seeds}: seeds are >= 0")
    elif extra or a.scale is not None:
        ap.error("--scale and oedometer.py arguments after -- go with --run")
    a.extra = extra
    a.out = a.out or os.path.join(a.runs, "report")
    return a


def main(argv):
    a = parse_args(argv)
    log = (lambda m: None) if a.quiet else (lambda m: print(m, flush=True))
    failed = []
    try:
        if a.run:
            _, failed = reproduction.make_runs(a.runs, a.tests or list(reproduction.TESTS), a.seeds or [1, 2, 3],
                                               a.scale, a.jobs, a.extra, log=log)
        s = reproduction.report(a.runs, a.out, tests=a.tests, seeds=a.seeds, log=log)
    except InputFileError as e:
        print(f"study_reproduction: error: {e}", file=sys.stderr)
        return 1 if failed else 2  # no report because the runs failed: not a mistake of use
    for test, t in s["tests"].items():
        log(f"{test}: {t['seeds']} seed(s) {t['seed_list']}")
    print(f"report: {a.out}/summary.md, compression.png, breakage.png, forcechains_*.png"
          + (f"; {len(failed)} run(s) failed: {', '.join(f'{t} seed {n}' for t, n in failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
