#!/usr/bin/python3
"""Record the outputs that a behaviour-preserving change must leave alone.

    /usr/bin/python3 scripts/bench/record_behaviour.py --out out/behaviour/before
    ... change the code ...
    /usr/bin/python3 scripts/bench/record_behaviour.py --out out/behaviour/after
    /usr/bin/python3 scripts/compare_outputs.py out/behaviour/before out/behaviour/after

Runs DU50.1, DU50.2 and DU50.3 at scale 0.1, seed 1 (each on its own specimen, built afresh
under OUT/out/specimens: every command runs in OUT),
then a stand-in twin of DU50.2 with a hidden weakening and the stand-in diagnosis of it. Each run
writes into its own folder under OUT; the log of every command is OUT/NAME.log.
"""
import argparse
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # scripts/


def runs(out):
    py = sys.executable
    for test in ("DU50.1", "DU50.2", "DU50.3"):
        yield test, [py, os.path.join(HERE, "oedometer.py"), "--test", test, "--scale", "0.1", "--seed", "1",
                     "--threads", "1", "--quiet", "--overwrite", "--out", os.path.join(out, "oedometer_" + test)]
    twin = os.path.join(out, "twin", "e1.csv")
    yield "twin", [py, os.path.join(HERE, "make_twin.py"), "--stand-in", "--test", "DU50.2", "--effect",
                   "weakeningLoss=0.4", "--seed", "101", "--out", twin, "--quiet"]
    yield "diagnosis", [py, os.path.join(HERE, "diagnose.py"), "--stand-in", twin, "--out",
                        os.path.join(out, "diagnosis"), "--workers", "1", "--quiet"]


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--out", required=True, help="folder for the outputs (created)")
    a = ap.parse_args(argv)
    a.out = os.path.abspath(a.out)
    os.makedirs(a.out, exist_ok=True)
    for name, cmd in runs(a.out):
        log = os.path.join(a.out, name + ".log")
        print(f"{name} ...", flush=True)
        with open(log, "w") as f:
            rc = subprocess.call(cmd, stdout=f, stderr=subprocess.STDOUT, cwd=a.out)
        if rc != 0:
            print(f"{name} failed (exit {rc}); see {log}", file=sys.stderr)
            return 1
    print(f"recorded in {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
