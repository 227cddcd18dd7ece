"""Time stock YADE on the clumped benchmark specimen.

    yade-double -n -j1 -x scripts/bench/yade_bench.py --clumps 1500 --steps 2000 --out result.json

Builds rockfill.engines.case_format.clumped_specimen (or loads --case CASE.json) in YADE, runs a warm-up,
times --steps steps and writes JSON {steps_per_s, disk_steps_per_s, n_disks, n_clumps,
n_interactions, ...}; n_interactions counts real contacts at the end.
"""

import argparse
import json
import os
import sys

# yade-double runs scripts with exec (__file__ is the launcher); sys.argv[0] is this script.

from rockfill.engines import case_format, yade_case_runner
from rockfill.common.atomic import atomic_write_text
from rockfill.engines.yade_entry import run_main


def main(argv):
    ap = argparse.ArgumentParser(prog="yade_bench.py", description=__doc__)
    ap.add_argument("--case", default=None,
                    help="time this case file (e.g. a prepared dense specimen) instead of "
                         "building clumped_specimen")
    ap.add_argument("--clumps", type=int, default=1500)
    ap.add_argument("--scale", type=float, default=1.0,
                    help="clumped_specimen scale (grain size kept, box grows)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=200)
    ap.add_argument("--verlet", type=float, default=0.2,
                    help="collider verletDist as a fraction of the smallest radius")
    ap.add_argument("--v-init", type=float, default=0.0,
                    help="random initial clump speed (m/s), 0 = at rest as in the case")
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    import time
    t0 = time.perf_counter()
    if args.case:
        case = case_format.load_case(args.case)
    else:
        case = case_format.clumped_specimen(n_clumps=args.clumps, seed=args.seed, scale=args.scale,
                                      v_init=args.v_init)
    t_case = time.perf_counter() - t0
    rmin = min(case["disks"]["r"])
    t0 = time.perf_counter()
    secs = yade_case_runner.time_steps(case, args.steps, warmup=args.warmup, verlet_dist=args.verlet * rmin)
    t_total = time.perf_counter() - t0
    st = yade_case_runner.scene_stats()
    n_disks = len(case["disks"]["x"])
    n_clumps = len(set(c for c in case["disks"]["clump"] if c >= 0))
    sps = args.steps / secs if secs > 0 else float("inf")
    try:
        threads = int(yade_case_runner.O.numThreads)
    except Exception:
        threads = None
    res = {
        "engine": "yade-2023.02a",
        "steps_per_s": sps,
        "disk_steps_per_s": sps * n_disks,
        "n_disks": n_disks,
        "n_clumps": n_clumps,
        "n_interactions": st["n_interactions"],
        "n_interactions_all": st["n_interactions_all"],
        "steps": args.steps,
        "warmup": args.warmup,
        "seconds": secs,
        "build_and_warmup_s": t_total - secs,
        "case_build_s": t_case,
        "dt": case["dt"],
        "verlet_dist": args.verlet * rmin,
        "threads": threads,
        "seed": args.seed,
        "scale": args.scale,
        "v_init": args.v_init,
        "case": os.path.abspath(args.case) if args.case else None,
    }
    text = json.dumps(res, indent=1)
    if args.out:
        atomic_write_text(args.out, text + "\n")
    print("yade_bench: %d clumps / %d disks, %d steps in %.3f s: %.1f steps/s, %.3g disk-steps/s, "
          "%d contacts" % (n_clumps, n_disks, args.steps, secs, sps, sps * n_disks,
                           st["n_interactions"]))
    sys.stdout.flush()


if __name__ == "__main__":
    run_main(main)
