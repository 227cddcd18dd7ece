"""Run a rockfill case in stock YADE and write the output CSV (docs/case-format.md).

    yade-double -n -x scripts/yade_run_case.py CASE.json OUT.csv [--steps N]
                                              [--bond-check-every K]

For a case with bonds the CSV ends with an ``intact_bonds`` column and the summary line adds
the bonds broken (with the step and mode of the first few).

The CSV is written atomically (temp file in the same directory, then os.replace).
"""

import argparse
import os
import sys

# yade-double runs scripts with exec (__file__ is the launcher); sys.argv[0] is this script.

from rockfill.engines import case_format, yade_case_runner
from rockfill.common import csv_table
from rockfill.engines.yade_entry import run_main


INT_COLUMNS = ("step", "intact_bonds")


def main(argv):
    ap = argparse.ArgumentParser(prog="yade_run_case.py", description=__doc__)
    ap.add_argument("case")
    ap.add_argument("out")
    ap.add_argument("--steps", type=int, default=None, help="override case['steps']")
    ap.add_argument("--bond-check-every", type=int, default=None, metavar="K",
                    help="scan the bonds every K steps too (default: at recorded rows only)")
    args = ap.parse_args(argv)
    case = case_format.load_case(args.case)
    info = {}
    result = yade_case_runner.run_case_yade(case, steps=args.steps, info=info,
                                     bond_check_every=args.bond_check_every)
    cols = yade_case_runner.columns(case)
    csv_table.write_columns(args.out, result, cols, digits=None, int_columns=INT_COLUMNS)
    last = {c: result[c][-1] for c in cols}
    wf = " ".join("wall%d=(%.4g,%.4g)" % (i, last["wall%d_fx" % i], last["wall%d_fy" % i])
                  for i in range(len(case.get("walls", []))))
    print("yade_run_case: %s -> %s: %d disks, %d clumps, %d steps, %d rows, %.2f s, "
          "%d contacts at end, stiffness verified on %s; last %s"
          % (os.path.basename(args.case), args.out, len(case["disks"]["x"]), info["n_clumps"],
             info["steps"], len(result["step"]), info["wall_s"], info["n_interactions"],
             ",".join("%s:%d" % kv for kv in sorted(info["verified"].items())) or "none",
             wf or "-") + bond_summary(info))
    sys.stdout.flush()


def bond_summary(info, show=5):
    """'' for a case without bonds; else '; bonds: ...' with the breaks."""
    if "n_bonds" not in info:
        return ""
    br = info["breaks"]
    modes = {}
    for b in br:
        modes[b["mode"]] = modes.get(b["mode"], 0) + 1
    s = "; bonds: %d of %d intact, %d broken" % (info["intact_bonds"], info["n_bonds"], len(br))
    if br:
        s += " (%s; %s%s)" % (
            ", ".join("%s %d" % kv for kv in sorted(modes.items())),
            ", ".join("bond %d %s at step %d" % (b["bond"], b["mode"], b["step"])
                      for b in br[:show]),
            ", ..." if len(br) > show else "")
    return s


if __name__ == "__main__":
    run_main(main)
