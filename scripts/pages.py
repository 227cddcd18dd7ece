#!/usr/bin/python3
"""Make the page (index.html) of output folders again, from their files: a run's folder (curve.csv
and manifest.json), a study's (results.csv) or a diagnosis's (report.md). Runs, studies and
diagnoses write their page themselves; this is for folders made before pages existed, or after a
folder's files were edited. Docs: docs/run-outputs.md.

    /usr/bin/python3 scripts/pages.py out/oedometer/DU50.1_scale0.1_seed1 out/study/NAME
"""
import argparse
import os
import sys

from rockfill.diagnosis.report import writer
from rockfill.protocol import run_page
from rockfill.study import runner, study_page


def _number(v):
    try:
        return int(v) if v.lstrip("-").isdigit() else float(v)
    except ValueError:
        return v


def study_from_results(folder):
    """The study page from results.csv alone (the table the study ran is not needed)."""
    path = os.path.join(folder, "results.csv")
    rows = [{k: _number(v) if v != "" else None for k, v in r.items()} for r in runner.read_results(path)]
    columns = list(rows[0]) if rows else []
    logs = [os.path.join(folder, "runs", str(r["key"]), runner.RUN_LOG) for r in rows]
    logs = [log if os.path.isfile(log) and r.get("status") != "ok" else None for log, r in zip(logs, rows)]
    return study_page.write_study_page(study_page.title_of(folder), columns, rows, logs,
                                       runner.SUMMARY_PNG, folder)


def page_of(folder):
    """The page of one folder, by what it holds; None where it holds no run, study or diagnosis."""
    if os.path.isfile(os.path.join(folder, "curve.csv")) and os.path.isfile(os.path.join(folder, "manifest.json")):
        return run_page.write_run_page(folder)
    if os.path.isfile(os.path.join(folder, "results.csv")):
        return study_from_results(folder)
    if os.path.isfile(os.path.join(folder, "report.md")):
        return writer.write_page(folder)
    return None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="+", help="run, study or diagnosis output folders")
    a = ap.parse_args(argv)
    status = 0
    for folder in a.folders:
        path = page_of(folder) if os.path.isdir(folder) else None
        if path is None:
            print(f"pages: error: {folder}: not a run (curve.csv, manifest.json), study (results.csv) or diagnosis "
                  "(report.md) folder", file=sys.stderr)
            status = 2
        else:
            print(f"page: {path}")
    return status


if __name__ == "__main__":
    sys.exit(main())
