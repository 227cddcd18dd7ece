#!/usr/bin/python3
"""Validate the gap diagnosis on synthetic twins (docs/diagnosis.md; not a CI test: many model runs).

    /usr/bin/python3 scripts/validate_diagnosis.py twins --hidden weakeningLoss=0.6 --hidden corrosionRate=5e-3 \\
        --seeds 101,102,103,104,105 --null-seeds 201,202,203,204,205,206,207,208,209,210 --out out/diagnosis/validation
    /usr/bin/python3 scripts/validate_diagnosis.py heldout --hidden weakeningLoss=0.6 --seeds 101
    /usr/bin/python3 scripts/validate_diagnosis.py twins --stand-in ...        # the analytic stand-in, seconds
    /usr/bin/python3 scripts/validate_diagnosis.py plan --plan docs/results/diagnosis-validation-plan.json --out OUT

twins: each hidden effect on each seed (is it ranked first and flagged?) and null twins (is
nothing flagged?), all on one test (--test, default DU50.2), diagnosed with one set of model runs
and emulators; writes OUT/twins.json and OUT/twins.md (confusion matrix, run times).
heldout: twins of DU50.1, DU50.2 and DU50.3 with the hidden effect; the diagnosis calibrates and
chooses on DU50.1 and DU50.3 and predicts DU50.2; writes OUT/heldout.json.
plan: the twins of a pre-registered plan (docs/results/diagnosis-validation-plan.md), each made at
its own scale with its effects and calibration, diagnosed at --scale; writes OUT/validation.json
and OUT/validation.md (confusion matrix, rates with exact 95 % intervals, wall time).
Model options (--scale, --cache, --candidate, --calibrate, design sizes) as in diagnose.py.
Exit status: 0 done, 1 a model run failed (one line on stderr for each twin not made, naming the
run and the log that holds its traceback; the twins made are still diagnosed), 2 bad input,
3 the held-out diagnosis was refused.
"""
import argparse
import json
import os
import sys


import diagnose as cli
from rockfill.common.atomic import atomic_write_text
from rockfill.diagnosis.report import writer
from rockfill.diagnosis.analysis import validation
from rockfill.diagnosis.model.runs import RunFailed
from rockfill.inputs.params import InputFileError


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n".join(__doc__.split("\n")[2:]))
    ap.add_argument("mode", choices=("twins", "heldout", "plan"))
    ap.add_argument("--plan", default=None, help="plan mode: the pre-registered plan (rockfill-validation-plan/1 JSON)")
    ap.add_argument("--hidden", action="append", default=[], metavar="NAME=VALUE", help="hidden effect (engine value)")
    ap.add_argument("--seeds", default="101,102,103,104,105", help="twin specimen seeds")
    ap.add_argument("--null-seeds", default="", help="seeds of the null twins (twins mode)")
    ap.add_argument("--true", action="append", default=[], metavar="NAME=VALUE",
                    help="the twins' calibration (default test.bond_strength=5e6)")
    ap.add_argument("--sigma-e", type=float, default=1e-4)
    ap.add_argument("--test", default="DU50.2", help="twins mode: the test")
    ap.add_argument("--out", default=os.path.join("out", "diagnosis", "validation"))
    cli.add_model_options(ap)
    a = ap.parse_args(argv)
    cli.check_model_options(ap, a)
    if (a.mode == "plan") != bool(a.plan):
        ap.error("--plan PLAN.json goes with the plan mode (and the plan mode needs it)")
    return a


def run_plan(a, space, options, log):
    """Every twin of the plan made at its own scale, diagnosed at --scale with the plan's options."""
    plan = validation.load_plan(a.plan)
    scales = sorted({float(t["scale"]) for t in plan["twins"]} | {a.scale})
    evaluators = {}
    for sc in scales:
        a_scale = argparse.Namespace(**dict(vars(a), scale=sc))
        evaluators[sc] = cli.evaluator_for(a_scale, log)
    folder = os.path.join(a.out, "twins")
    os.makedirs(folder, exist_ok=True)
    summary = validation.run_plan(evaluators, space, options, plan, folder, a.scale, log)
    atomic_write_text(os.path.join(a.out, "validation.json"), json.dumps(writer.jsonable(summary), indent=1) + "\n")
    atomic_write_text(os.path.join(a.out, "validation.md"), validation.plan_markdown(summary) + "\n")
    log(validation.plan_markdown(summary))
    return 1 if summary["failures"] else 0


def _pairs(items):
    out = []
    for item in items:
        name, _, value = item.partition("=")
        try:
            out.append((name.strip(), float(value)))
        except ValueError:
            raise InputFileError(f"{item!r}: expected NAME=VALUE with a number") from None
    return out


def _seeds(text):
    return [int(s) for s in text.split(",") if s.strip()]


def _failed(failures):
    """Each twin not made, one line on stderr; whether there was any."""
    for f in failures:
        print(f"validate_diagnosis: not made: {f}", file=sys.stderr)
    return bool(failures)


def main(argv):
    a = parse_args(argv)
    log = (lambda m: None) if a.quiet else (lambda m: print(m, flush=True))
    try:
        space, evaluator, options = cli.space_for(a), cli.evaluator_for(a, log), cli.options_for(a)
        hidden, calibration = _pairs(a.hidden), dict(_pairs(a.true) or [("test.bond_strength", 5e6)])
        if a.mode == "plan":
            return run_plan(a, space, options, log)
        folder = os.path.join(a.out, "twins" if a.mode == "twins" else "heldout-twins")
        os.makedirs(folder, exist_ok=True)
        if a.mode == "twins":
            twins, failures = validation.make_twins(evaluator, folder, a.test, hidden, _seeds(a.seeds),
                                                    _seeds(a.null_seeds), calibration, a.sigma_e, log)
            if _failed(failures) and not twins:
                return 1
            summary = validation.validate_twins(evaluator, space, options, twins, log)
            atomic_write_text(os.path.join(a.out, "twins.json"), json.dumps(writer.jsonable(summary), indent=1) + "\n")
            atomic_write_text(os.path.join(a.out, "twins.md"), validation.markdown(summary) + "\n")
            log(validation.markdown(summary))
            return 1 if failures else 0
        paths = []
        for test in ("DU50.1", "DU50.3", "DU50.2"):
            made, failures = validation.make_twins(evaluator, folder, test, hidden, _seeds(a.seeds)[:1], [],
                                                   calibration, a.sigma_e, log)
            if _failed(failures):
                return 1
            paths.append(made[0][0])
        res = validation.validate_heldout(evaluator, space, options, paths, "DU50.2", log)
        atomic_write_text(os.path.join(a.out, "heldout.json"), json.dumps(writer.jsonable(res), indent=1) + "\n")
        log(json.dumps(writer.jsonable(res), indent=1))
        return 0 if res["status"] == "done" else 3
    except (InputFileError, RunFailed) as e:  # RunFailed: runs the diagnosis cannot do without (its replicates)
        print(f"validate_diagnosis: error: {e}", file=sys.stderr)
        return 2 if isinstance(e, InputFileError) else 1


if __name__ == "__main__":
    from rockfill.engines.yade_entry import run_main
    run_main(main)
