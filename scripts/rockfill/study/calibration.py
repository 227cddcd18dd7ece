"""Calibration by bisection in log(value) over DEM runs of several packings (docs/oedometer.md,
calibration): the test's bond strength at which the mean share of bonds broken when a DU50.1
first reaches 1 MPa is the target; or an effect's strength at which the mean collapse of
DU50.2 on flooding is the lab's.

The broken share falls monotonically with the strength over the mean of the packings, and the
collapse rises with an effect's strength; one packing's can jump (a grain that splits), so each
value is judged on the mean."""
import json
import math
import os
import time

from rockfill.inputs import params
from rockfill.study import reproduction
from rockfill.common.atomic import atomic_write_text

FACTS = ("broken_top", "broken_unloading", "eps_top", "irrecoverable_share", "yield_kPa")


def _run_trial(folder, what, seeds, scale, test, jobs, extra, log):
    """Runs `test` for every seed into FOLDER (finished runs kept) and returns each run's summary
    numbers with its seed; raises if a run failed. what: the trial, for the error message."""
    made, failed = reproduction.make_runs(folder, [test], seeds, scale, jobs=jobs, extra=extra, log=log)
    if failed:
        raise RuntimeError(f"calibration: {len(failed)} run(s) at {what} failed (see above)")
    found = reproduction.load_runs(folder, tests=[test], seeds=seeds)[test]
    return [dict(seed=r.seed, **reproduction.run_numbers(r.curve, 474.0)) for r in found]


def evaluate(strength, runs, seeds, scale, test, jobs, extra, log):
    """Runs `test` for every seed at this strength (parameter-file units) into RUNS/F<strength>;
    returns {"strength", "runs": [run_numbers...], "mean_broken"} or raises if a run failed."""
    rows = _run_trial(os.path.join(runs, f"F{strength:.6g}"), f"strength {strength:g}", seeds, scale, test, jobs,
                      ["--set", f"test.bond_strength={strength!r}", *extra], log)
    mean = sum(r["broken_top"] for r in rows) / len(rows)
    shares = ", ".join(f"{100 * r['broken_top']:.2f}" for r in rows)
    log(f"calibration: strength {strength:.4g}: broken at the top stress {shares} % (mean {100 * mean:.2f} %)")
    return {"strength": strength, "mean_broken": mean, "runs": rows}


def evaluate_effect(value, name, runs, seeds, scale, test, jobs, extra, log):
    """Runs `test` for every seed with the effect parameter `name` at `value` (on from the start)
    into RUNS/<name><value>; returns {"strength", "runs", "mean_collapse"} (collapse on flooding,
    strain)."""
    rows = _run_trial(os.path.join(runs, f"{name}{value:.6g}"), f"{name} = {value:g}", seeds, scale, test, jobs,
                      ["--effect", f"{name}={value!r}", *extra], log)
    if any(r.get("collapse") is None for r in rows):
        raise ValueError(f"calibration: test {test} has no flooding (wetting then hold) to measure a collapse on")
    mean = sum(r["collapse"] for r in rows) / len(rows)
    each = ", ".join(f"{r['collapse']:.3g}" for r in rows)
    log(f"calibration: {name} {value:.4g}: collapse on flooding {each} (mean {mean:.3g})")
    return {"strength": value, "mean_collapse": mean, "runs": rows}


def bisect(lo, hi, target, evaluate_at, iterations, tolerance, key="mean_broken", increasing=False):
    """Bisection in log(strength) for evaluate_at(strength)[key] = target, that value falling as
    the strength rises (the broken share against the bond strength), or rising with
    increasing=True (a collapse against an effect's strength). Returns (best evaluation, all)."""
    done = [evaluate_at(lo), evaluate_at(hi)]
    sign = -1.0 if increasing else 1.0  # the search runs on sign * value, which falls with strength
    if not (sign * done[0][key] >= sign * target >= sign * done[1][key]):
        share = key == "mean_broken"  # shares shown in %
        show = (lambda v: f"{100 * v:.2f} %") if share else (lambda v: f"{v:.4g}")
        raise ValueError(f"the target {f'{100 * target:g} %' if share else f'{target:g}'} is not between the values at "
                         f"the bracket's ends ({show(done[0][key])} at {lo:g}, {show(done[1][key])} at {hi:g}); widen --lo/--hi")
    for _ in range(iterations):
        best = min(done, key=lambda d: abs(d[key] - target))
        if abs(best[key] - target) <= tolerance:
            break
        mid = math.sqrt(lo * hi)
        d = evaluate_at(mid)
        done.append(d)
        if sign * d[key] > sign * target:
            lo = mid
        else:
            hi = mid
    return min(done, key=lambda d: abs(d[key] - target)), done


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


def calibrate_effect(runs, seeds, scale, name, test="DU50.2", target=5.4e-4, lo=0.05, hi=0.9, iterations=5,
                     tolerance=1e-4, jobs=1, extra=(), log=print, command=""):
    """The effect parameter `name` at which the mean collapse of `test` on flooding is `target`
    (the lab's 0.257 mm of 474 mm); writes RUNS/effect_<name>.json and returns its content (the
    effects are candidates, off by default: nothing is stored in the parameter file)."""
    t0 = time.perf_counter()
    best, done = bisect(lo, hi, target, lambda v: evaluate_effect(v, name, runs, seeds, scale, test, jobs, extra, log),
                        iterations, tolerance, key="mean_collapse", increasing=True)
    out = {"parameter": name, "value": best["strength"], "target_collapse": target, "tolerance": tolerance,
           "test": test, "scale": scale, "seeds": list(seeds), "evaluations": done, "best": best, "command": command,
           "seconds": time.perf_counter() - t0, "date": time.strftime("%Y-%m-%d", time.gmtime())}
    atomic_write_text(os.path.join(runs, f"effect_{name}.json"), json.dumps(out, indent=2) + "\n")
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
