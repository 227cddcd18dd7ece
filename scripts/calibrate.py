#!/usr/bin/python3
"""Calibrate the test's bond strength on the study's reported breakage, or an effect on DU50.2's collapse.

    /usr/bin/python3 scripts/calibrate.py --scale 1 --seeds 1,2,3 [--target 0.05] [--lo 300] [--hi 3000]
        [--iterations 5] [--jobs 2] [--out out/calibration] [--write]
    /usr/bin/python3 scripts/calibrate.py --effect weakeningLoss --scale 1 --seeds 1 --lo 0.05 --hi 0.9

Runs DU50.1 on each seed's specimen at trial strengths (bisection in log strength, in the
parameter file's unit) until the mean share of bonds broken when the test first reaches 1 MPa is
the target; writes OUT/calibration.json (every trial, its runs' numbers, the pick) and, with
--write, stores the pick in data/study.json (test.bond_strength and its `calibrated` entry, with
this command). Runs already finished in OUT are reused.

With --effect NAME (an effect parameter, e.g. weakeningLoss for E1, corrosionRate for E2) it
finds instead the value at which DU50.2's mean collapse on flooding is the target (default the
lab's 5.4e-4, 0.257 mm of 474 mm), the effect on from the start; the result goes to
OUT/effect_NAME.json only (the effects stay off by default).
"""
import argparse
import os
import shlex
import sys


from rockfill import EFFECT_PARAMETERS
from rockfill.study import calibration
from rockfill.inputs import params
from rockfill.inputs.params import InputFileError


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n".join(__doc__.split("\n")[2:]))
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--test", default=None, help="default DU50.1 (DU50.2 with --effect)")
    ap.add_argument("--effect", default=None, metavar="NAME", help="calibrate this effect parameter on the collapse")
    ap.add_argument("--target", type=float, default=None,
                    help="mean broken share at 1 MPa (default 0.05), or with --effect the collapse (default 5.4e-4)")
    ap.add_argument("--tolerance", type=float, default=None, help="stop when within this of the target "
                    "(default 0.005, with --effect 1e-4)")
    ap.add_argument("--lo", type=float, default=300.0, help="bracket: a strength that breaks more than the target")
    ap.add_argument("--hi", type=float, default=3000.0, help="bracket: a strength that breaks less")
    ap.add_argument("--iterations", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--out", default="out/calibration")
    ap.add_argument("--params", default=None, help="study parameter file (default data/study.json)")
    ap.add_argument("--write", action="store_true", help="store the result in the parameter file")
    a = ap.parse_args(argv)
    effect = a.effect is not None
    a.test = a.test or ("DU50.2" if effect else "DU50.1")
    a.target = a.target if a.target is not None else (5.4e-4 if effect else 0.05)
    a.tolerance = a.tolerance if a.tolerance is not None else (1e-4 if effect else 0.005)
    if effect and a.effect not in EFFECT_PARAMETERS:
        ap.error(f"--effect {a.effect}: unknown effect parameter; known: {', '.join(EFFECT_PARAMETERS)}")
    try:
        seeds = [int(s) for s in a.seeds.split(",") if s.strip()]
    except ValueError:
        ap.error(f"--seeds {a.seeds!r}: expected integers separated by commas, e.g. 1,2,3")
    for name, v, ok in (("--scale", a.scale, a.scale > 0), ("--target", a.target, 0 < a.target < 1),
                        ("--tolerance", a.tolerance, a.tolerance > 0), ("--lo", a.lo, 0 < a.lo < a.hi),
                        ("--iterations", a.iterations, a.iterations >= 0), ("--jobs", a.jobs, a.jobs >= 1)):
        if not ok:
            ap.error(f"{name} = {v}: out of range (scale > 0, 0 < target < 1, tolerance > 0, 0 < lo < hi, "
                     f"iterations >= 0, jobs >= 1)")
    if not seeds:
        ap.error("--seeds: no seed given")
    path = a.params or os.path.join(params.DATA, "study.json")
    extra = ["--params", path] if a.params else []
    command = "/usr/bin/python3 scripts/calibrate.py " + " ".join(shlex.quote(x) for x in argv)
    try:
        p = params.load_study(path)
        if effect:
            res = calibration.calibrate_effect(a.out, seeds, a.scale, a.effect, a.test, a.target, a.lo, a.hi,
                                               a.iterations, a.tolerance, a.jobs, extra, print, command)
            b = res["best"]
            print(f"{a.effect} = {res['value']:.4g}: mean collapse on flooding {b['mean_collapse']:.3g} (target "
                  f"{a.target:g}); {len(res['evaluations'])} trials, {res['seconds']:.0f} s; "
                  f"{a.out}/effect_{a.effect}.json")
            return 0
        res = calibration.calibrate(a.out, seeds, a.scale, a.test, a.target, a.lo, a.hi, a.iterations, a.tolerance,
                                    a.jobs, extra, print, command)
        if a.write:
            calibration.write_into(path, res, p["bond_strength_units"])
    except (InputFileError, ValueError, RuntimeError) as e:
        print(f"calibrate: error: {e}", file=sys.stderr)
        return 2
    b = res["best"]
    print(f"calibrated test.bond_strength = {res['value']:.4g} {p['bond_strength_units']}: mean broken at 1 MPa "
          f"{100 * b['mean_broken']:.2f} % (target {100 * a.target:g} %); {len(res['evaluations'])} trials, "
          f"{res['seconds']:.0f} s; {a.out}/calibration.json" + (f"; written to {path}" if a.write else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
