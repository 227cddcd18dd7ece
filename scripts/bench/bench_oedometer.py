#!/usr/bin/python3
"""Oedometer benchmark: a DU50.1 run with our engine and the same run in the stock-YADE
reference, on the same specimen, in one run of this script; prints both wall times and the ratio.

    /usr/bin/python3 scripts/bench/bench_oedometer.py [--scale 1] [--seed 1] [--out out/bench_oedometer]
        [--test DU50.1] [--max-stage-steps N] [--threads 1] [--specimen FILE] [--yade-stages K]

The specimen is built (or reused from out/specimens) first and is not timed. Bonds use the
study's strengths in both runs; YADE runs with --bond-plus-contact (docs/yade-reference.md).

--yade-stages K: a full study-scale run in stock YADE takes hours, so YADE may run only the
seating and the first K stages; our engine then runs that same shortened protocol too (timed
separately), and the ratio is taken on the identical shortened run. Our full run is timed and
reported as well.
"""
import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

import rockfill as rf  # noqa: E402
from rockfill import oedometer, params, runio, specimen  # noqa: E402
from rockfill.specimen_cache import specimen_for  # noqa: E402


def ours(spec, spath, p, protocol, out, max_stage_steps):
    t0 = time.perf_counter()
    rows = oedometer.run(spec, p, protocol, out, max_stage_steps=max_stage_steps, specimen_path=spath, progress=True,
                         log=print)
    return time.perf_counter() - t0, int(sum(r["steps"] for r in rows)), rows


def yade(spath, protocol_path, out, max_stage_steps):
    t0 = time.perf_counter()
    r = subprocess.run(["yade-double", "-n", "-j1", "-x", os.path.join(os.path.dirname(HERE), "yade_reference.py"),
                        "--specimen", spath, "--test", protocol_path, "--out", out, "--overwrite",
                        "--bond-plus-contact", "--max-stage-steps", str(max_stage_steps)],
                       capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if r.returncode != 0:
        print(r.stdout[-3000:], r.stderr[-3000:])
        raise SystemExit(1)
    yc = oedometer.read_curve(os.path.join(out, "curve.csv"))
    return seconds, int(yc["steps"].sum())


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--test", default="DU50.1")
    ap.add_argument("--threads", type=int, default=1, help="threads of our engine (YADE runs -j1)")
    ap.add_argument("--max-stage-steps", type=int, default=2_000_000)
    ap.add_argument("--out", default="out/bench_oedometer")
    ap.add_argument("--specimen", default=None, help="a saved specimen (default: built or reused for scale and seed)")
    ap.add_argument("--yade-stages", type=int, default=None, help="YADE runs the seating and the first K stages only")
    ap.add_argument("--no-yade", action="store_true")
    ap.add_argument("--no-full", action="store_true",
                    help="skip our full run (with --yade-stages: time only the shortened protocol, both engines)")
    a = ap.parse_args(argv)
    if a.yade_stages is not None and a.yade_stages < 1:
        ap.error(f"--yade-stages = {a.yade_stages}: must be >= 1")
    if a.no_full and (a.yade_stages is None or a.no_yade):
        ap.error("--no-full needs --yade-stages K (and YADE): it skips our full run only")
    p = params.load_study()
    protocol = params.load_protocol(a.test)
    if a.specimen:
        spec, spath = specimen.load(a.specimen), a.specimen
    else:
        spec, spath = specimen_for(p, a.scale, a.seed, os.path.join("out", "specimens"), print)
    rf.setNumThreads(a.threads)
    os.makedirs(a.out, exist_ok=True)
    res = {"scale": spec.header.get("scale"), "disks": spec.n_disks, "bonds": spec.n_bonds, "test": protocol["name"],
           "rockfill_threads": a.threads, "code_version": runio.code_version(), "machine": " ".join(os.uname()),
           "specimen": os.path.abspath(spath)}
    full_s = full_steps = None
    if not a.no_full:
        full_s, full_steps, _ = ours(spec, spath, p, protocol, os.path.join(a.out, "rockfill"), a.max_stage_steps)
        res.update(rockfill_seconds=full_s, rockfill_steps=full_steps)
        print(f"rockfill: {protocol['name']} ({spec.n_disks} disks) in {full_s:.0f} s, {full_steps} steps "
              f"({a.threads} thread(s))")
    if a.no_yade:
        runio.atomic_write_text(os.path.join(a.out, "bench.json"), json.dumps(res, indent=2) + "\n")
        return 0
    short = protocol
    if a.yade_stages is not None and a.yade_stages < len(protocol["stages"]):
        short = dict(protocol, name=f"{protocol['name']}-first{a.yade_stages}", stages=protocol["stages"][:a.yade_stages])
    ppath = os.path.join(a.out, "protocol.json")
    runio.atomic_write_text(ppath, json.dumps(short, indent=1) + "\n")
    if short is protocol:
        cmp_s, cmp_steps = full_s, full_steps
    else:
        cmp_s, cmp_steps, _ = ours(spec, spath, p, params.load_protocol(ppath), os.path.join(a.out, "rockfill_short"),
                                   a.max_stage_steps)
        print(f"rockfill: the first {a.yade_stages} stages in {cmp_s:.0f} s, {cmp_steps} steps")
    theirs, ysteps = yade(spath, ppath, os.path.join(a.out, "yade"), a.max_stage_steps)
    res.update(compared_protocol=short["name"], rockfill_compared_seconds=cmp_s, rockfill_compared_steps=cmp_steps,
               yade_seconds=theirs, yade_steps=ysteps, ratio=theirs / cmp_s,
               ratio_per_step=(theirs / ysteps) / (cmp_s / cmp_steps))
    print(f"stock YADE: {short['name']} in {theirs:.0f} s, {ysteps} steps (1 thread)")
    print(f"ratio YADE / rockfill wall time on {short['name']}: {res['ratio']:.1f}x; per step: {res['ratio_per_step']:.1f}x")
    runio.atomic_write_text(os.path.join(a.out, "bench.json"), json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
