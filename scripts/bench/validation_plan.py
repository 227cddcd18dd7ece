#!/usr/bin/python3
"""Write a pre-registered validation plan of the gap diagnosis (docs/results/diagnosis-validation-plan.md)
from a pilot diagnosis's minimum detectable strengths.

    /usr/bin/python3 scripts/bench/validation_plan.py --pilot out/pilot/e1_9001/report.json \\
        --out docs/results/diagnosis-validation-plan.json

The pilot is a diagnosis of a twin the plan never uses; only its MDEs are read. Each candidate
testable there gets twins at 0.5, 1.25, 1.5, 1.75 and 2 times its MDE (strength units,
capped at the top of its range); an untestable one two twins at the top of its range; ten null
twins; three misspecified twins: the grain friction halved (not a candidate), E1 and E2 together,
and a null twin at another size (100 grains). Seeds from --seed0 on, one per table, never used by
the diagnosis (docs/diagnosis.md, synthetic twins). With --tests T1,T2,... each twin is a table
of every test, each on a specimen seed of its own (the lab's tests are separate specimens). With
--predict T each twin is diagnosed without its table of T, which is then predicted from that
choice. The held-out part (--heldout, default 4): seeds, each a twin of DU50.1, DU50.2 and DU50.3
with E1 at twice its MDE."""
import argparse
import itertools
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
    ap.add_argument("--tests", default="DU50.2", help="each twin's tests, comma-separated (default DU50.2)")
    ap.add_argument("--heldout", type=int, default=4, help="held-out seeds (default 4)")
    ap.add_argument("--predict", default=None, help="a test of --tests each twin is diagnosed without and that "
                    "is then predicted from the choice (default: none)")
    a = ap.parse_args(argv)
    a.tests = [t.strip() for t in a.tests.split(",") if t.strip()]
    if not a.tests or len(set(a.tests)) != len(a.tests):
        ap.error(f"--tests = {','.join(a.tests)!r}: one or more distinct tests")
    if a.predict is not None and (a.predict not in a.tests or len(a.tests) < 2):
        ap.error(f"--predict = {a.predict!r}: must be one of --tests, beside at least one other")
    if a.heldout < 0:
        ap.error(f"--heldout = {a.heldout}: must be >= 0")
    if a.seed0 < 7000:
        ap.error(f"--seed0 = {a.seed0}: must be >= 7000 (lower seeds are the diagnosis's own)")
    return a


def twin(name, kind, seeds, scale, effects, calibration, tests, hidden=None, multiple=None):
    """A twin entry: one table (test, seed) or, for several tests, one per test on its own seed."""
    where = ({"test": tests[0], "seed": seeds[0]} if len(tests) == 1 else {"tests": list(tests), "seeds": list(seeds)})
    return dict({"name": name, "kind": kind, "scale": scale}, **where, effects=effects, calibration=calibration,
                hidden=hidden, mde_multiple=multiple)


def plan(pilot, a):
    name, _, value = a.true.partition("=")
    truth = {name: float(value)}
    # the pilot's candidates at their default ranges (the plan's diagnosis uses the defaults too)
    cands = {c["name"]: candidates.parse_candidates([c["name"]])[0] for c in pilot["inputs"]["candidates"]}
    tests = pilot["testability"]
    next_seed = itertools.count(a.seed0 + 1)

    def add(label, kind, scale, effects, calibration, hidden=None, multiple=None):
        s = [next(next_seed) for _ in a.tests]  # one specimen per table
        twins.append(twin(f"{label}_{s[0]}", kind, s, scale, effects, calibration, a.tests, hidden, multiple))

    twins, mde = [], {}
    for n, c in cands.items():
        t = tests[n]
        if t["testable"]:
            mde[n] = t["mde"]
            for m in MULTIPLES:
                add(f"{c.effect}_x{m:g}", "candidate", a.scale, {n: c.engine_value(min(m * t["mde"], c.hi))}, truth,
                    n, m)
        else:
            for _ in range(2):
                add(f"{c.effect}_top", "candidate", a.scale, {n: c.engine_value(c.hi)}, truth, n)
    for _ in range(NULLS):
        add("null", "null", a.scale, {}, truth)
    friction = lookup(load_study(), "test.friction")
    add("mis_friction", "misspecified", a.scale, {}, dict(truth, **{"test.friction": 0.5 * friction}))

    def strength(n, m):
        c = cands[n]
        return c.engine_value(min(m * mde[n], c.hi) if n in mde else c.hi)
    add("mis_E1E2", "misspecified", a.scale,
        {"weakeningLoss": strength("weakeningLoss", 1.5), "corrosionRate": strength("corrosionRate", 1.5)}, truth)
    add("mis_size", "misspecified", a.other_scale, {}, truth)
    heldout = [{"seed": next(next_seed), "effects": {"weakeningLoss": strength("weakeningLoss", 2.0)}, "calibration": truth,
                "tests": ["DU50.1", "DU50.3", "DU50.2"], "scale": a.scale} for _ in range(a.heldout)]
    return {"format": PLAN_FORMAT, "name": os.path.splitext(os.path.basename(a.out))[0], "sigma_e": 1e-4,
            "diagnosis_scale": a.scale, "pilot_mde": mde,
            "pilot_testable": {n: t["testable"] for n, t in tests.items()}, "twins": twins, "heldout": heldout,
            **({"predict": a.predict} if a.predict else {})}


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
