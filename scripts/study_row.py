#!/usr/bin/python3
"""One row of a study table, as a yade-batch job (docs/study.md):

    ROCKFILL_STUDY_OUT=out/study/NAME yade-double-batch --log 'out/study/NAME/logs/line%.log' TABLE scripts/study_row.py

yade-batch runs this script once per row, with YADE_BATCH=TABLE:LINE; the row is read with
YADE's readParamsFromTable (and checked against study.py's reader), run into
OUT/runs/KEY/ exactly as scripts/study.py would, and skipped if already finished. Afterwards
`scripts/study.py TABLE --out OUT` gathers results.csv and summary.png without rerunning.
Options come from the environment: ROCKFILL_STUDY_OUT (default out/study/TABLE_STEM),
ROCKFILL_STUDY_PARAMS, ROCKFILL_STUDY_SPECIMENS, ROCKFILL_STUDY_MAX_STAGE_STEPS; the engine
threads from OMP_NUM_THREADS (yade's --threads, yade-batch's --job-threads).
"""
import os
import sys


from rockfill.inputs import params
from rockfill.study import runner
from rockfill.inputs.params import InputFileError


def yade_row():
    """(table, line, the row's values as YADE reads them)."""
    batch = os.environ.get("YADE_BATCH", "")
    if ":" not in batch:
        raise InputFileError("YADE_BATCH is not set: run this with yade-double-batch TABLE scripts/study_row.py "
                             "(or run the whole table with scripts/study.py TABLE)")
    from yade.utils import readParamsFromTable
    readParamsFromTable(noTableOk=False, unknownOk=True)
    from yade.params import table as yade_table
    path, line = batch.rsplit(":", 1)
    return path, int(line), {k: getattr(yade_table, k) for k in yade_table.__all__}


def main(argv):
    try:
        path, line, values = yade_row()
        env = os.environ.get
        out = env("ROCKFILL_STUDY_OUT") or os.path.join("out", "study", os.path.splitext(os.path.basename(path))[0])
        res = runner.run_line(path, line, out, base=params.load_study(env("ROCKFILL_STUDY_PARAMS")),
                             max_stage_steps=int(env("ROCKFILL_STUDY_MAX_STAGE_STEPS", runner.MAX_STAGE_STEPS)),
                             specimens=env("ROCKFILL_STUDY_SPECIMENS"), threads=int(env("OMP_NUM_THREADS", "1")),
                             host_values=values)
    except (InputFileError, ValueError) as e:
        print(f"study_row: error: {e}", file=sys.stderr)
        return 2
    print(f"study_row: {path} line {line}: {res['status']} (key {res['key']}, e_final {res['e_final']}, "
          f"broken bonds {res['broken_bonds']}){': ' + res['error'] if res['error'] else ''}"
          f"{'; traceback in ' + res['log'] if res.get('log') else ''}")
    return 0 if res["status"] == "ok" else 1


if __name__ == "__main__":
    from rockfill.engines.yade_entry import run_main
    run_main(main)
