"""Time stock YADE on the clumped benchmark specimen.

    yade-double -n -j1 -x scripts/bench/yade_bench.py --clumps 1500 --steps 2000 --out result.json

Builds rockfill.cases.clumped_specimen (or loads --case CASE.json) in YADE, runs a warm-up,
times --steps steps and writes JSON {steps_per_s, disk_steps_per_s, n_disks, n_clumps,
n_interactions, ...}; n_interactions counts real contacts at the end.
"""

import argparse
import importlib.util
import json
import os
import sys
import tempfile


def _script_path():
    """This script's path: yade-double runs scripts with exec, where __file__ is the
    yade-double launcher, so take sys.argv[0] when it names this script."""
    cand = [sys.argv[0] if sys.argv else "", globals().get("__file__", "")]
    for c in cand:
        if c and os.path.basename(c) == "yade_bench.py":
            return os.path.abspath(c)
    raise RuntimeError("cannot locate yade_bench.py (sys.argv[0]=%r)" % (cand[0],))


_SCRIPTS = os.path.dirname(os.path.dirname(_script_path()))
_PKG = os.path.join(_SCRIPTS, "rockfill")
if _SCRIPTS not in sys.path:
    sys.path.insert(0, _SCRIPTS)


def _load(name, filename):
    """Load a rockfill module by file path, so rockfill/__init__.py need not import."""
    full = "rockfill." + name
    if full in sys.modules:
        return sys.modules[full]
    spec = importlib.util.spec_from_file_location("_rockfill_file_" + name,
                                                  os.path.join(_PKG, filename))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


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
    cases = _load("cases", "cases.py")
    yc = _load("yade_case", "yade_case.py")
    import time
    t0 = time.perf_counter()
    if args.case:
        case = cases.load_case(args.case)
    else:
        case = cases.clumped_specimen(n_clumps=args.clumps, seed=args.seed, scale=args.scale,
                                      v_init=args.v_init)
    t_case = time.perf_counter() - t0
    rmin = min(case["disks"]["r"])
    t0 = time.perf_counter()
    secs = yc.time_steps(case, args.steps, warmup=args.warmup, verlet_dist=args.verlet * rmin)
    t_total = time.perf_counter() - t0
    st = yc.scene_stats()
    n_disks = len(case["disks"]["x"])
    n_clumps = len(set(c for c in case["disks"]["clump"] if c >= 0))
    sps = args.steps / secs if secs > 0 else float("inf")
    try:
        threads = int(yc.O.numThreads)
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
        d = os.path.dirname(os.path.abspath(args.out))
        fd, tmp = tempfile.mkstemp(prefix=".yade-bench-", suffix=".json.tmp", dir=d)
        with os.fdopen(fd, "w") as f:
            f.write(text + "\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, args.out)
    print("yade_bench: %d clumps / %d disks, %d steps in %.3f s: %.1f steps/s, %.3g disk-steps/s, "
          "%d contacts" % (n_clumps, n_disks, args.steps, secs, sps, sps * n_disks,
                           st["n_interactions"]))
    sys.stdout.flush()


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else 1
        sys.stdout.flush()
        os._exit(code)
    except BaseException:
        import traceback
        traceback.print_exc()
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(1)
    sys.stdout.flush()
    os._exit(0)
