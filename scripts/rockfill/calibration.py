"""Calibration of the test's bond strength on the study's reported breakage (docs/oedometer.md,
calibration): the strength at which the mean share of bonds broken when a DU50.1 first reaches
1 MPa is the target, found by bisection in log(strength) over DEM runs of several packings.

The broken share falls monotonically with the strength over the mean of the packings; one
packing's can jump (a grain that splits), so each strength is judged on the mean."""
import json
import math
import os
import time

from . import params, reproduction
from .atomic import atomic_write_text

FACTS = ("broken_top", "broken_unloading", "eps_top", "irrecoverable_share", "yield_kPa")


def evaluate(strength, runs, seeds, scale, test, jobs, extra, log):
    """Runs `test` for every seed at this strength (parameter-file units) into RUNS/F<strength>;
    returns {"strength", "runs": [run_numbers...], "mean_broken"} or raises if a run failed."""
    folder = os.path.join(runs, f"F{strength:.6g}")
    args = ["--set", f"test.bond_strength={strength!r}", *extra]
    made, failed = reproduction.make_runs(folder, [test], seeds, scale, jobs=jobs, extra=args, log=log)
    if failed:
        raise RuntimeError(f"calibration: {len(failed)} run(s) at strength {strength:g} failed (see above)")
    found = reproduction.load_runs(folder, tests=[test], seeds=seeds)[test]
    rows = [dict(seed=r.seed, **reproduction.run_numbers(r.curve, 474.0)) for r in found]
    mean = sum(r["broken_top"] for r in rows) / len(rows)
    shares = ", ".join(f"{100 * r['broken_top']:.2f}" for r in rows)
    log(f"calibration: strength {strength:.4g}: broken at the top stress {shares} % (mean {100 * mean:.2f} %)")
    return {"strength": strength, "mean_broken": mean, "runs": rows}


def bisect(lo, hi, target, evaluate_at, iterations, tolerance):
    """Bisection in log(strength) for the mean broken share `target` (broken falls as strength
    rises). Returns (best evaluation, all evaluations)."""
    done = [evaluate_at(lo), evaluate_at(hi)]
    if not (done[0]["mean_broken"] >= target >= done[1]["mean_broken"]):
        raise ValueError(f"the target {100 * target:g} % is not between the broken shares at the bracket's ends "
                         f"({100 * done[0]['mean_broken']:.2f} % at {lo:g}, {100 * done[1]['mean_broken']:.2f} % at "
                         f"{hi:g}); widen --lo/--hi")
    for _ in range(iterations):
        best = min(done, key=lambda d: abs(d["mean_broken"] - target))
        if abs(best["mean_broken"] - target) <= tolerance:
            break
        mid = math.sqrt(lo * hi)
        d = evaluate_at(mid)
        done.append(d)
        if d["mean_broken"] > target:
            lo = mid
        else:
            hi = mid
    return min(done, key=lambda d: abs(d["mean_broken"] - target)), done


def calibrate(runs, seeds, scale, test="DU50.1", target=0.05, lo=300.0, hi=3000.0, iterations=5, tolerance=0.005,
              jobs=1, extra=(), log=print, command=""):
    """The calibration (module docstring); writes RUNS/calibration.json and returns its content."""
    t0 = time.perf_counter()
    best, done = bisect(lo, hi, target, lambda f: evaluate(f, runs, seeds, scale, test, jobs, extra, log),
                        iterations, tolerance)
    out = {"parameter": "test.bond_strength", "value": best["strength"], "target_broken_at_1MPa": target,
           "tolerance": tolerance, "test": test, "scale": scale, "seeds": list(seeds), "evaluations": done,
           "best": best, "command": command, "seconds": time.perf_counter() - t0,
           "date": time.strftime("%Y-%m-%d", time.gmtime())}
    atomic_write_text(os.path.join(runs, "calibration.json"), json.dumps(out, indent=2) + "\n")
    return out


def write_into(path, result, units):
    """Store the calibrated strength in a study parameter file (test.bond_strength and its entry
    under `calibrated`), atomically."""
    p = params.read_json(path)
    p["test"]["bond_strength"] = result["value"]
    facts = {k: [r.get(k) for r in result["best"]["runs"]] for k in FACTS}
    p.setdefault("calibrated", {})["test.bond_strength"] = {
        "value": result["value"], "unit": units,
        "targets": (f"mean share of bonds broken when {result['test']} first reaches 1 MPa = "
                    f"{100 * result['target_broken_at_1MPa']:g} % (within {100 * result['tolerance']:g} %), over seeds "
                    f"{', '.join(map(str, result['seeds']))} at scale {result['scale']:g}"),
        "measured": facts, "command": result["command"], "date": result["date"]}
    params.validate_study(p, path)
    atomic_write_text(path, json.dumps(p, indent=2) + "\n")
