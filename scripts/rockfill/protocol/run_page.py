"""A run's page, OUT/index.html (docs/run-outputs.md): the curve with its phases marked, breakage
against stress, the strong-network statistics, the force chains of every saved stage in a viewer
that steps through them (whole specimen and top detail), the manifest as a table, and links to
the run's files. Everything is read from the run's folder, so a page can be made again for any
run (scripts/pages.py) and reads the same as the one the run wrote."""
from __future__ import annotations

import glob
import json
import math
import os
import re

from rockfill.common import csv_table, html_page, plots

PAGE = "index.html"
BREAKAGE_PNG = "breakage.png"
TABLES = ("curve.csv", "breaks.csv", "packing.csv", "grain_sizes.csv", "strong_network.csv", "manifest.json")


def _read(folder, name):
    path = os.path.join(folder, name)
    return csv_table.read_table(path).rows() if os.path.isfile(path) else []


def flatten(d, prefix=""):
    """A nested dict as (dotted key, value) pairs in key order; lists as JSON text."""
    for k in sorted(d):
        v = d[k]
        if isinstance(v, dict):
            yield from flatten(v, f"{prefix}{k}.")
        else:
            yield prefix + k, json.dumps(v) if isinstance(v, (list, tuple)) else v


def _pct(x):
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{100 * x:.2f} %"


def _manifest(folder):
    """manifest.json of the run ({} where it cannot be read: a run that died before writing it)."""
    try:
        with open(os.path.join(folder, "manifest.json")) as f:
            return json.load(f)
    except (OSError, ValueError):
        return {}


def _summary(rows, man):
    from rockfill.protocol.oedometer import summary  # the curve's numbers, as the run prints them
    s = summary(rows, man.get("bonds") or 1)
    return html_page.table(["e0 (sub-disks)", "e0 (grain envelopes)", "e at the peak", "strain at the peak",
                            "bonds broken at the peak", "broken during unloading", "strain left after unloading"],
                           [(f"{s['e0']:.4f}", f"{s['e0_envelope']:.4f}", f"{s['e_peak']:.4f}", _pct(s["eps_peak"]),
                             _pct(s["broken_fraction_at_peak"]), int(s["broken_during_unloading"]),
                             _pct(s["irrecoverable_eps"]))])


def saved_stages(folder, strong_rows):
    """The force-chain snapshots in forcechains/, in stage order: label and the two images of each."""
    by_stage = {int(r["stage"]): r for r in strong_rows}
    stages = []
    for png in sorted(glob.glob(os.path.join(folder, "forcechains", "stage_[0-9][0-9].png"))):
        n = int(re.search(r"stage_(\d+)\.png$", png).group(1))
        r = by_stage.get(n)
        label = f"stage {n}" + (f" ({r['phase']}, {r['target_kPa']:.0f} kPa): {int(r['chains'])} chains, longest "
                                f"{int(r['max_chain'])} contacts, {100 * r['strong_share']:.0f} % of the contacts strong"
                                if r else "")
        name = os.path.basename(png)[:-4]
        stages.append({"label": label, "images": {"whole": f"forcechains/{name}.png",
                                                  "top": f"forcechains/{name}_top.png"}})
    return stages


def _strong_table(rows):
    if not rows:
        return html_page.paragraph("No force-chain snapshot was saved.", "note")
    return html_page.table(["stage", "phase", "target kPa", "contacts", "strong share", "chains", "mean chain",
                            "longest chain", "strong within 30° of vertical"],
                           [(int(r["stage"]), r["phase"], f"{r['target_kPa']:.0f}", int(r["contacts"]),
                             f"{r['strong_share']:.2f}", int(r["chains"]), f"{r['mean_chain']:.2f}",
                             int(r["max_chain"]), f"{r['vertical_share']:.2f}") for r in rows])


def write_run_page(folder: str) -> str:
    """OUT/index.html of the run in `folder` (and breakage.png, drawn from curve.csv); returns its path."""
    rows, strong = _read(folder, "curve.csv"), _read(folder, "strong_network.csv")
    man = _manifest(folder)
    test = man.get("test") or "run"
    title = f"{test} run, seed {man.get('seed')}, scale {man.get('scale')} ({man.get('engine', '?')})"
    body = [html_page.paragraph(f"Status: {man.get('status', 'unknown')}; code version "
                                f"{man.get('code_version', '?')}; made {man.get('created_utc', '?')}; "
                                f"run time {man.get('run_seconds') or 0:.0f} s.")]
    if rows:
        plots.breakage_plot(rows, os.path.join(folder, BREAKAGE_PNG), test)
        body += [_summary(rows, man) if man.get("status") == "finished" else "",
                 html_page.heading("Curve"),
                 html_page.figure("curve.png", "Void ratio e and e/e0 against the vertical stress, natural and log "
                                  "scale, readings in the test's order, each phase in its own colour and marker; "
                                  "below, e stage by stage with the phases shaded (a wetting or a hold, at a "
                                  "constant stress, shows there as a step of its own)."),
                 html_page.heading("Breakage"),
                 html_page.figure(BREAKAGE_PNG, "Share of the bonds broken against the vertical stress.")]
    viewer, script = html_page.stage_viewer("chains", saved_stages(folder, strong), {
        "whole": "whole specimen (grains in grey, line width ∝ normal force, bonded pairs in red; dashed: the top "
                 "detail)", "top": "top of the specimen (detail)"})
    body += [html_page.heading("Force chains"),
             html_page.paragraph("Step through the saved stages with the buttons, the slider or the arrow keys.",
                                 "note"), viewer,
             html_page.heading("Strong network"),
             html_page.paragraph("Strong: a contact whose normal force exceeds the mean; a chain: a connected set of "
                                 "strong contacts.", "note"), _strong_table(strong),
             html_page.heading("Manifest"), html_page.table(["key", "value"], flatten(man)),
             html_page.heading("Files"),
             "<ul>" + "".join(f"<li>{html_page.link(n, n)}</li>" for n in TABLES
                              if os.path.isfile(os.path.join(folder, n))) + "</ul>"]
    path = os.path.join(folder, PAGE)
    html_page.write_page(path, title, body, script)
    return path
