#!/usr/bin/python3
"""Synthetic twin: a lab table made by the DEM with a hidden effect, for validating the diagnosis.

    /usr/bin/python3 scripts/make_twin.py --test DU50.2 --effect weakeningLoss=0.5 --seed 101 --out twins/e1_101.csv
    /usr/bin/python3 scripts/make_twin.py --test DU50.1 --seed 102 --out twins/null_102.csv      # a null twin
    yade-double -n -x scripts/make_twin.py --test DU50.2 --effect corrosionRate=5e-3 --out twins/e2.csv

Runs the test on a specimen seed (--seed, one the diagnosis does not use: its packing is the
seed-to-seed noise), adds lab noise N(0, sigma_e) to each reading of eps_v, and writes OUT.csv
with its sidecar OUT.json (rockfill-lab/1: rockfill.inputs.labdata.load_lab reads it) and the truth,
OUT.truth.json (effect, strength, seeds, noise levels), which the diagnosis never reads.
--replicates N also runs N other seeds and records their spread in the truth file.
Exit status: 0 done, 1 the twin's run failed (one line on stderr names the run and the log that
holds its traceback), 2 bad input.
"""
import argparse
import os
import sys


from rockfill.diagnosis.model import candidates, runs, stand_in, twin
from rockfill.diagnosis.model.runs import RunFailed
from rockfill.inputs.params import InputFileError


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[1], formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="\n".join(__doc__.split("\n")[2:]))
    ap.add_argument("--test", default="DU50.2", help="DU50.1, DU50.2, DU50.3 or a protocol file (installed in data/protocols)")
    ap.add_argument("--effect", default=None, metavar="NAME=VALUE", help="the hidden effect (engine value; none: a null twin)")
    ap.add_argument("--seed", type=int, default=101, help="specimen seed of the twin (default 101)")
    ap.add_argument("--noise-seed", type=int, default=None, help="seed of the lab noise (default: --seed)")
    ap.add_argument("--sigma-e", type=float, default=1e-4, help="lab uncertainty of eps_v, 1 s.d. (default 1e-4)")
    ap.add_argument("--set", action="append", metavar="NAME=VALUE", help="calibration, e.g. --set test.bond_strength=5e6")
    ap.add_argument("--effect-setting", action="append", metavar="NAME=VALUE", help="fixed effect shape parameter")
    ap.add_argument("--replicates", type=int, default=0, help="replicate seeds run to record the spread")
    ap.add_argument("--last-stage", type=int, default=None, help="read the protocol up to this stage only")
    ap.add_argument("--out", required=True, help="the twin's table, NAME.csv")
    ap.add_argument("--cache", default=os.path.join("out", "diagnosis", "dem-cache"), help="DEM runs")
    ap.add_argument("--scale", type=float, default=0.1, help="specimen scale (default 0.1: 32 grains, the diagnosis's)")
    ap.add_argument("--max-stage-steps", type=int, default=runs.MAX_STAGE_STEPS,
                    help=f"step cap per stage (default {runs.MAX_STAGE_STEPS})")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--stand-in", action="store_true", help="the analytic stand-in instead of the DEM")
    ap.add_argument("--quiet", action="store_true")
    a = ap.parse_args(argv)
    if not a.out.endswith(".csv"):
        ap.error("--out must end in .csv (the sidecar and the truth file go beside it)")
    return a


def _assignments(items, what):
    out = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        if not sep:
            raise InputFileError(f"{what} {item!r}: expected NAME=VALUE")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise InputFileError(f"{what} {item!r}: {value!r} is not a number") from None
    return out


def main(argv):
    a = parse_args(argv)
    log = (lambda m: None) if a.quiet else (lambda m: print(m, flush=True))
    try:
        effect = _assignments([a.effect] if a.effect else [], "--effect")
        calibration = _assignments(a.set, "--set")
        for name in calibration:
            candidates.parse_calibration(f"{name}=0:1")  # a test parameter the runner can set
        ev = stand_in.synthetic_evaluator if a.stand_in else runs.DEMEvaluator(
            a.cache, scale=a.scale, max_stage_steps=a.max_stage_steps, workers=a.workers, scheduler=a.scheduler,
            progress=not a.quiet, log=log)
        (name, value), = effect.items() if effect else ((None, 0.0),)
        truth = twin.make_twin(ev, a.test, a.out, effect=name, strength=value, seed=a.seed,
                               sigma_e=a.sigma_e, noise_seed=a.seed if a.noise_seed is None else a.noise_seed,
                               calibration=calibration, settings=candidates.parse_settings(a.effect_setting),
                               replicate_seeds=range(a.seed + 1, a.seed + 1 + a.replicates), last_stage=a.last_stage)
    except (InputFileError, RunFailed) as e:
        print(f"make_twin: error: {e}", file=sys.stderr)
        return 2 if isinstance(e, InputFileError) else 1
    base = os.path.splitext(a.out)[0]
    log(f"make_twin: {truth['test']}: {len(truth['clean_eps_v'])} readings; table {a.out}, sidecar {base}.json, "
        f"truth {base}.truth.json (hidden: {truth['hidden_effect'] or 'none'})")
    return 0


if __name__ == "__main__":
    from rockfill.engines.yade_entry import run_main
    run_main(main)
