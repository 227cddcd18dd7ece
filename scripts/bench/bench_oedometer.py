#!/usr/bin/python3
"""Oedometer benchmark: a DU50.1 run with our engine and the same run in the stock-YADE
reference, on the same specimen, in one run of this script; prints both wall times and the ratio.

    /usr/bin/python3 scripts/bench/bench_oedometer.py [--scale 1] [--seed 1] [--out out/bench_oedometer]
        [--test DU50.1] [--max-stage-steps N] [--threads 1]

The specimen is built (or reused from out/specimens) first and is not timed. Bonds use the
study's strengths in both runs; YADE runs with --bond-plus-contact (docs/yade-reference.md).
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
from rockfill import oedometer, params, runio  # noqa: E402


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--test", default="DU50.1")
    ap.add_argument("--threads", type=int, default=1, help="threads of our engine (YADE runs -j1)")
    ap.add_argument("--max-stage-steps", type=int, default=2_000_000)
    ap.add_argument("--out", default="out/bench_oedometer")
    ap.add_argument("--no-yade", action="store_true")
    a = ap.parse_args(argv)
    import importlib.util
    spec_cli = importlib.util.spec_from_file_location("oedometer_cli", os.path.join(os.path.dirname(HERE), "oedometer.py"))
    cli = importlib.util.module_from_spec(spec_cli)
    spec_cli.loader.exec_module(cli)
    p = params.load_study()
    protocol = params.load_protocol(a.test)
    spec, spath = cli.specimen_for(p, a.scale, a.seed, os.path.join("out", "specimens"), print)
    rf.setNumThreads(a.threads)
    t0 = time.perf_counter()
    rows = oedometer.run(spec, p, protocol, os.path.join(a.out, "rockfill"), max_stage_steps=a.max_stage_steps,
                         specimen_path=spath, progress=True, log=print)
    ours = time.perf_counter() - t0
    res = {"scale": a.scale, "disks": spec.n_disks, "bonds": spec.n_bonds, "test": protocol["name"],
           "rockfill_seconds": ours, "rockfill_threads": a.threads, "rockfill_steps": int(sum(r["steps"] for r in rows)),
           "code_version": runio.code_version(), "machine": " ".join(os.uname())}
    print(f"rockfill: {protocol['name']} at scale {a.scale:g} ({spec.n_disks} disks) in {ours:.0f} s, "
          f"{res['rockfill_steps']} steps ({a.threads} thread(s))")
    if not a.no_yade:
        t0 = time.perf_counter()
        r = subprocess.run(["yade-double", "-n", "-j1", "-x", os.path.join(os.path.dirname(HERE), "yade_reference.py"),
                            "--specimen", spath, "--test", a.test, "--out", os.path.join(a.out, "yade"), "--overwrite",
                            "--bond-plus-contact", "--max-stage-steps", str(a.max_stage_steps)],
                           capture_output=True, text=True)
        theirs = time.perf_counter() - t0
        if r.returncode != 0:
            print(r.stdout[-3000:], r.stderr[-3000:])
            return 1
        yc = oedometer.read_curve(os.path.join(a.out, "yade", "curve.csv"))
        res.update(yade_seconds=theirs, yade_steps=int(yc["steps"].sum()), ratio=theirs / ours)
        res["ratio_per_step"] = (theirs / res["yade_steps"]) / (ours / res["rockfill_steps"])
        print(f"stock YADE: the same run in {theirs:.0f} s, {res['yade_steps']} steps (1 thread)")
        print(f"ratio YADE / rockfill wall time: {res['ratio']:.1f}x; per step: {res['ratio_per_step']:.1f}x")
    runio.atomic_write_text(os.path.join(a.out, "bench.json"), json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
