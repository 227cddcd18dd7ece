"""A study's page, OUT/index.html (docs/study.md): the summary plot and the results table, each
row linking the page of its run (runs/KEY/index.html) or, for a failed row, its log."""
from __future__ import annotations

import os
from typing import Sequence

from rockfill.common import html_page

PAGE = "index.html"


def _cell(v):
    return f"{v:.4g}" if isinstance(v, float) else ("" if v is None else v)


def _row_link(out, row, log):
    run = os.path.join("runs", str(row["key"]), PAGE)
    if os.path.isfile(os.path.join(out, run)):
        return html_page.link(run, f"row {row['index']}")
    if log:
        return html_page.link(os.path.relpath(log, out), f"row {row['index']} (log)")
    return html_page.esc(f"row {row['index']}")


def title_of(out: str) -> str:
    """The page's title: the study's folder (out/study/NAME by default, NAME the table's stem)."""
    return f"Study {os.path.basename(os.path.abspath(out))}"


def write_study_page(title: str, columns: Sequence[str], rows: Sequence[dict], logs: Sequence, summary_png: str,
                     out: str) -> str:
    """OUT/index.html: `rows` are the lines of results.csv by column (in `columns`), `logs` the log
    file of each failed row (None otherwise); returns the page's path."""
    shown = [c for c in columns if c not in ("index", "key")]
    ok = sum(1 for r in rows if r.get("status") == "ok")
    body = [html_page.paragraph(f"{len(rows)} rows: {ok} ok, {len(rows) - ok} failed or not run yet."),
            html_page.heading("Summary"),
            html_page.figure(summary_png, "Each swept parameter against the final void ratio and the broken bonds "
                             "(rows that ran)."),
            html_page.heading("Results"),
            html_page.paragraph("Each row links the page of its run (curve, breakage, force chains, manifest); the "
                                "same numbers are in results.csv.", "note"),
            html_page.table(["run"] + shown, [[_row_link(out, r, log)] + [_cell(r.get(c)) for c in shown]
                                               for r, log in zip(rows, logs)], raw_columns=[0])]
    path = os.path.join(out, PAGE)
    html_page.write_page(path, title, body)
    return path
