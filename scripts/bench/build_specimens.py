#!/usr/bin/python3
"""Build the specimen for many seeds and report failures and the spread of what they give
(outside the test suite: docs/results/study-reproduction.md).

    /usr/bin/python3 scripts/bench/build_specimens.py --scale 0.03 --seeds 0-199 [--out out/build_specimens.csv]

One line per seed in the CSV: seed, ok, seconds, grains, e (sub-disks), e on the envelopes,
contacts per grain, steps, and the error of a failed build.
"""
import argparse
import os
import sys
import time


import rockfill as rf
from rockfill.inputs import params
from rockfill.specimen import builder
from rockfill.common.atomic import atomic_write_text


def seeds_of(text):
    if "-" in text:
        a, b = text.split("-", 1)
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in text.split(",") if s.strip()]


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scale", type=float, required=True)
    ap.add_argument("--seeds", default="0-199", help="a range a-b or a list a,b,c")
    ap.add_argument("--out", default=None)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    try:
        seeds = seeds_of(a.seeds)
    except ValueError:
        ap.error(f"--seeds {a.seeds!r}: expected a range a-b or integers separated by commas")
    rf.setNumThreads(a.threads)
    p = params.load_study()
    out = a.out or os.path.join("out", f"build_specimens_scale{a.scale:g}.csv")
    os.makedirs(os.path.dirname(out) or ".", exist_ok=True)
    lines = ["seed,ok,seconds,grains,e,e_envelope,grain_coordination,steps,error"]
    failed = 0
    for k, seed in enumerate(seeds, 1):
        t = time.perf_counter()
        try:
            s = builder.build(p, scale=a.scale, seed=seed)
            h = s.header
            lines.append(f"{seed},1,{time.perf_counter() - t:.2f},{s.n_grains},{s.void_ratio():.5f},"
                         f"{s.envelope_void_ratio():.5f},{h['grain_coordination']:.3f},{h['preparation_steps']},")
        except Exception as e:  # noqa: BLE001 - a failed seed is what this script counts
            failed += 1
            lines.append(f"{seed},0,{time.perf_counter() - t:.2f},,,,,,\"{type(e).__name__}: {e}\"")
        atomic_write_text(out, "\n".join(lines) + "\n")
        print(f"\r{k}/{len(seeds)} seeds, {failed} failed", end="", file=sys.stderr, flush=True)
    print(f"\n{len(seeds)} seeds at scale {a.scale:g}: {failed} failed; {out}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
