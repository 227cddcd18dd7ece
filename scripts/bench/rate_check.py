#!/usr/bin/python3
"""Rate independence of a test's curve at one size (outside the test suite: the suite checks it
on a small specimen; docs/results/study-reproduction.md).

    /usr/bin/python3 scripts/bench/rate_check.py [--test DU50.1] [--scale 0.1] [--seeds 1,2,3,4]
        [--jobs 2] [--out out/rate_check]

Runs the test on every seed's specimen with the parameter file's loading, and on the first seed
again with half the wall speed and with the test's density scaling doubled; prints, stage by
stage, εv of the first seed, the spread of εv over the seeds (max − min), and how far each
changed run moves from the first seed's, as a share of that spread. Runs already finished in
OUT are reused; the table goes to OUT/rate_check.csv.
"""
import argparse
import os
import sys


from rockfill.inputs import params
from rockfill.study import reproduction
from rockfill.common.atomic import atomic_write_text
from rockfill.inputs.params import InputFileError


def strains(folder, test, seeds):
    runs = reproduction.load_runs(folder, tests=[test], seeds=seeds)[test]
    return [[float(x) for x in r.curve["eps_v"]] for r in runs]


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--test", default="DU50.1")
    ap.add_argument("--scale", type=float, default=0.1)
    ap.add_argument("--seeds", default="1,2,3,4")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="out/rate_check")
    a = ap.parse_args(argv)
    try:
        seeds = [int(s) for s in a.seeds.split(",") if s.strip()]
    except ValueError:
        ap.error(f"--seeds {a.seeds!r}: expected integers separated by commas, e.g. 1,2,3,4")
    if len(seeds) < 2:
        ap.error(f"--seeds {a.seeds!r}: at least two seeds (the spread is over the seeds)")
    p = params.load_study()
    L = p["loading"]
    changes = {"half_wall_speed": ["--set", f"loading.wall_speed={0.5 * L['wall_speed']!r}"],
               "double_density_scaling": ["--set", f"loading.density_scaling={2.0 * L['density_scaling']!r}"]}
    base = os.path.join(a.out, "base")
    reproduction.make_runs(base, [a.test], seeds, a.scale, jobs=a.jobs)
    for name, extra in changes.items():
        reproduction.make_runs(os.path.join(a.out, name), [a.test], seeds[:1], a.scale, jobs=1, extra=extra)
    each = strains(base, a.test, seeds)
    n = min(len(c) for c in each)
    moved = {name: strains(os.path.join(a.out, name), a.test, seeds[:1])[0] for name in changes}
    head = ["stage", "eps_v_first_seed", "spread_over_seeds"] + [f"{k}_shift_over_spread" for k in changes]
    lines, worst = [",".join(head)], {k: 0.0 for k in changes}
    print(f"{a.test}, scale {a.scale:g}, seeds {a.seeds}: stage, eps_v (%), spread (%), shift/spread per change")
    for i in range(1, n):
        column = [c[i] for c in each]
        spread = max(column) - min(column)
        shifts = {k: abs(moved[k][i] - column[0]) / spread if spread > 0 else float("inf") for k in changes}
        for k, v in shifts.items():
            worst[k] = max(worst[k], v)
        lines.append(",".join([str(i), f"{column[0]:.6g}", f"{spread:.6g}"] + [f"{shifts[k]:.4g}" for k in changes]))
        print(f"  {i:2d}  {100 * column[0]:.4f}  {100 * spread:.4f}  " + "  ".join(f"{shifts[k]:.2f}" for k in changes))
    atomic_write_text(os.path.join(a.out, "rate_check.csv"), "\n".join(lines) + "\n")
    print("largest shift over the seeds' spread: " + ", ".join(f"{k} {v:.2f}" for k, v in worst.items()))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1:]))
    except InputFileError as e:
        print(f"rate_check: {e}", file=sys.stderr)
        sys.exit(2)
