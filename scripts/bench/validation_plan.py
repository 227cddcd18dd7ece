#!/usr/bin/python3
"""Write a pre-registered validation plan of the gap diagnosis (docs/results/diagnosis-validation-plan.md)
from a pilot diagnosis's minimum detectable strengths.

    /usr/bin/python3 scripts/bench/validation_plan.py --pilot out/pilot/e1_9001/report.json \\
        --out docs/results/diagnosis-validation-plan.json

The pilot is a diagnosis of a twin the plan never uses; only its MDEs are read. Each candidate
testable there gets twins at 0.5, 1.25, 1.5, 1.75 and 2 times its MDE (strength units,
capped at the top of its range); an untestable one two twins at the top of its range; ten null
twins; three misspecified twins: the grain friction halved (not a candidate), E1 and E2 together,
and a null twin at another size (100 grains). Seeds from --seed0 on, one per twin, never used by
the diagnosis (docs/diagnosis.md, synthetic twins). The held-out part: four seeds, each a twin of
DU50.1, DU50.2 and DU50.3 with E1 at twice its MDE."""
import argparse
import json
import os
import sys

from rockfill.common.atomic import atomic_write_text
from rockfill.diagnosis.model import candidates
from rockfill.diagnosis.analysis.validation import PLAN_FORMAT
from rockfill.inputs.params import InputFileError, load_study, lookup, read_json

MULTIPLES = (0.5, 1.25, 1.5, 1.75, 2.0)
NULLS = 10


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0], epilog=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--pilot", required=True, help="report.json of the pilot diagnosis")
    ap.add_argument("--out", required=True, help="the plan (JSON)")
    ap.add_argument("--seed0", type=int, default=8100, help="twin seeds are seed0 + 1, + 2, ... (default 8100)")
    ap.add_argument("--true", default="test.bond_strength=2000", metavar="NAME=VALUE", help="the twins' calibration")
    ap.add_argument("--scale", type=float, default=0.1, help="the twins' and the diagnosis's scale")
    ap.add_argument("--other-scale", type=float, default=0.316, help="the misspecified twin's scale")
    a = ap.parse_args(argv)
    if a.seed0 < 7000:
        ap.error(f"--seed0 = {a.seed0}: must be >= 7000 (lower seeds are the diagnosis's own)")
    return a


def twin(name, kind, seed, scale, effects, calibration, hidden=None, multiple=None, test="DU50.2"):
    return {"name": name, "kind": kind, "test": test, "scale": scale, "seed": seed, "effects": effects,
            "calibration": calibration, "hidden": hidden, "mde_multiple": multiple}


def plan(pilot, a):
    name, _, value = a.true.partition("=")
    truth = {name: float(value)}
    # the pilot's candidates at their default ranges (the plan's diagnosis uses the defaults too)
    cands = {c["name"]: candidates.parse_candidates([c["name"]])[0] for c in pilot["inputs"]["candidates"]}
    tests = pilot["testability"]
    seed = a.seed0
    twins, mde = [], {}
    for n, c in cands.items():
        t = tests[n]
        if t["testable"]:
            mde[n] = t["mde"]
            for m in MULTIPLES:
                seed += 1
                s = min(m * t["mde"], c.hi)
                twins.append(twin(f"{c.effect}_x{m:g}_{seed}", "candidate", seed, a.scale, {n: c.engine_value(s)},
                                  truth, n, m))
        else:
            for _ in range(2):
                seed += 1
                twins.append(twin(f"{c.effect}_top_{seed}", "candidate", seed, a.scale, {n: c.engine_value(c.hi)},
                                  truth, n, None))
    for _ in range(NULLS):
        seed += 1
        twins.append(twin(f"null_{seed}", "null", seed, a.scale, {}, truth))
    friction = lookup(load_study(), "test.friction")
    seed += 1
    twins.append(twin(f"mis_friction_{seed}", "misspecified", seed, a.scale, {},
                      dict(truth, **{"test.friction": 0.5 * friction})))

    def strength(n, m):
        c = cands[n]
        return c.engine_value(min(m * mde[n], c.hi) if n in mde else c.hi)
    seed += 1
    twins.append(twin(f"mis_E1E2_{seed}", "misspecified", seed, a.scale,
                      {"weakeningLoss": strength("weakeningLoss", 1.5), "corrosionRate": strength("corrosionRate", 1.5)},
                      truth))
    seed += 1
    twins.append(twin(f"mis_size_{seed}", "misspecified", seed, a.other_scale, {}, truth))
    heldout = [{"seed": seed + i, "effects": {"weakeningLoss": strength("weakeningLoss", 2.0)}, "calibration": truth,
                "tests": ["DU50.1", "DU50.3", "DU50.2"], "scale": a.scale} for i in range(1, 5)]
    return {"format": PLAN_FORMAT, "name": os.path.splitext(os.path.basename(a.out))[0], "sigma_e": 1e-4,
            "diagnosis_scale": a.scale, "pilot_mde": mde,
            "pilot_testable": {n: t["testable"] for n, t in tests.items()}, "twins": twins, "heldout": heldout}


def main(argv):
    a = parse_args(argv)
    try:
        doc = plan(read_json(a.pilot), a)
    except (InputFileError, KeyError) as e:
        print(f"validation_plan: error: {a.pilot}: {e}", file=sys.stderr)
        return 2
    atomic_write_text(a.out, json.dumps(doc, indent=1) + "\n")
    print(f"validation_plan: {len(doc['twins'])} twins, {len(doc['heldout'])} held-out seeds -> {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
