#!/usr/bin/python3
"""Time our engine on the first stages of a test, from a saved specimen, in this checkout.

    /usr/bin/python3 scripts/bench/time_protocol.py --specimen SPECIMEN.npz --test DU50.1 --stages 2 --threads 2

Runs the seating and the first --stages stages of the test (oedometer.run, outputs into a
temporary folder) and prints the wall time of the run and its steps. Run it in two checkouts
(before and after a change) on one specimen, one after the other on a quiet machine, to tell a
change of the code's speed from a change of the machine's.
"""
import argparse
import sys
import tempfile
import time

from rockfill.inputs import params
from rockfill.inputs.params import InputFileError
from rockfill.protocol import oedometer
from rockfill.specimen import builder


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--specimen", required=True, help="a saved specimen file")
    ap.add_argument("--test", default="DU50.1")
    ap.add_argument("--stages", type=int, default=2, help="stages after the seating (default 2)")
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    if a.stages < 0 or a.threads < 1:
        ap.error(f"--stages = {a.stages} must be >= 0 and --threads = {a.threads} >= 1")
    try:
        p, protocol, spec = params.load_study(), params.load_protocol(a.test), builder.load(a.specimen)
    except InputFileError as e:
        print(f"time_protocol: {e}", file=sys.stderr)
        return 2
    protocol = dict(protocol, stages=protocol["stages"][:a.stages])
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        rows = oedometer.run(spec, p, protocol, out, threads=a.threads, progress=False, log=lambda m: None)
        seconds = time.perf_counter() - t0
    print(f"{a.test}, seating + {a.stages} stages, {a.threads} thread(s): {seconds:.1f} s, "
          f"{sum(r['steps'] for r in rows)} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
