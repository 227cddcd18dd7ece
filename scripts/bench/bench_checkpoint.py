#!/usr/bin/python3
"""Cost of checkpoints and of the stability guard in an oedometer scene (docs/checkpoint.md).

    /usr/bin/python3 scripts/bench/bench_checkpoint.py [--specimen FILE | --scale 0.1] [--steps 20000]

Times, on one specimen with the test properties: steps with and without the guard (best of
three, alternating), one
checkpoint (stability check + serialisation + atomic write with fsync) and one restore, and
prints the checkpoint's share of the run time for a few checkpoint intervals.
"""
import argparse
import os
import sys
import tempfile
import time


import rockfill as rf
from rockfill.engines import rockfill_engine
from rockfill.inputs import params
from rockfill.specimen import builder
from rockfill.specimen.cache import specimen_for


def per_step(S, n):
    t = time.perf_counter()
    S.run(n)
    return (time.perf_counter() - t) / n


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1])
    ap.add_argument("--specimen", default=None)
    ap.add_argument("--scale", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    rf.setNumThreads(a.threads)
    p = params.load_study()
    spec = builder.load(a.specimen) if a.specimen else specimen_for(p, a.scale, a.seed, "out/specimens", print)[0]
    oed = rockfill_engine.RockfillOedometer(spec, p)
    S = oed.S
    oed.servo.targetStress = 50e3
    S.run(2000)  # past the first rebuilds
    # Alternating, best of three: the machine may be shared.
    full = list(S.engines)
    guarded, plain = [], []
    for _ in range(3):
        S.engines = full[:-1]
        plain.append(per_step(S, a.steps))
        S.engines = full
        guarded.append(per_step(S, a.steps))
    guarded, plain = min(guarded), min(plain)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "checkpoint.rfck")
        reps = 20
        t = time.perf_counter()
        for _ in range(reps):
            S.checkStability()
            S.saveCheckpoint(path, b"{}")
        save = (time.perf_counter() - t) / reps
        size = os.path.getsize(path)
        t = time.perf_counter()
        for _ in range(reps):
            S.restoreCheckpoint(path)
        restore = (time.perf_counter() - t) / reps
    print(f"{spec.n_disks} disks, {S.nPairs} pairs, {S.nBonds} bonds, {a.threads} thread(s)")
    print(f"step: {1e6 * plain:.1f} us without the guard, {1e6 * guarded:.1f} us with it "
          f"({100 * (guarded / plain - 1):+.1f} %)")
    print(f"checkpoint: {1e3 * save:.1f} ms to save ({size / 1e3:.0f} kB), {1e3 * restore:.1f} ms to restore")
    for every in (10_000, 100_000, 1_000_000):
        print(f"  every {every:>9} steps: {100 * save / (save + every * guarded):.3f} % of the run time")
    for minutes in (1, 10):
        print(f"  every {minutes:>3} minutes: {100 * save / (60 * minutes):.4f} % of the run time")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
