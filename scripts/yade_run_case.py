"""Run a rockfill case in stock YADE and write the output CSV (docs/case-format.md).

    yade-double -n -x scripts/yade_run_case.py CASE.json OUT.csv [--steps N]

The CSV is written atomically (temp file in the same directory, then os.replace).
"""

import argparse
import importlib.util
import os
import sys
import tempfile


def _script_path():
    """This script's path: yade-double runs scripts with exec, where __file__ is the
    yade-double launcher, so take sys.argv[0] when it names this script."""
    cand = [sys.argv[0] if sys.argv else "", globals().get("__file__", "")]
    for c in cand:
        if c and os.path.basename(c) == "yade_run_case.py":
            return os.path.abspath(c)
    raise RuntimeError("cannot locate yade_run_case.py (sys.argv[0]=%r)" % (cand[0],))


_HERE = os.path.dirname(_script_path())
_PKG = os.path.join(_HERE, "rockfill")
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)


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


def write_csv_atomic(result, cols, path):
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".yade-run-", suffix=".csv.tmp", dir=d)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(",".join(cols) + "\n")
            n = len(result[cols[0]])
            for k in range(n):
                vals = []
                for c in cols:
                    v = result[c][k]
                    vals.append("%d" % v if c == "step" else repr(float(v)))
                f.write(",".join(vals) + "\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def main(argv):
    ap = argparse.ArgumentParser(prog="yade_run_case.py", description=__doc__)
    ap.add_argument("case")
    ap.add_argument("out")
    ap.add_argument("--steps", type=int, default=None, help="override case['steps']")
    args = ap.parse_args(argv)
    cases = _load("cases", "cases.py")
    yc = _load("yade_case", "yade_case.py")
    case = cases.load_case(args.case)
    info = {}
    result = yc.run_case_yade(case, steps=args.steps, info=info)
    cols = yc.columns(case)
    write_csv_atomic(result, cols, args.out)
    last = {c: result[c][-1] for c in cols}
    wf = " ".join("wall%d=(%.4g,%.4g)" % (i, last["wall%d_fx" % i], last["wall%d_fy" % i])
                  for i in range(len(case.get("walls", []))))
    print("yade_run_case: %s -> %s: %d disks, %d clumps, %d steps, %d rows, %.2f s, "
          "%d contacts at end, stiffness verified on %s; last %s"
          % (os.path.basename(args.case), args.out, len(case["disks"]["x"]), info["n_clumps"],
             info["steps"], len(result["step"]), info["wall_s"], info["n_interactions"],
             ",".join("%s:%d" % kv for kv in sorted(info["verified"].items())) or "none",
             wf or "-"))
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
