"""The study's reproduction report: compression curves over seeds like its Figure 5, the bond
breakage, force-chain panels like its Figure 4 and a summary of the numbers it reports, from one
oedometer run folder per test and seed (docs/reproduction.md)."""
import concurrent.futures
import glob
import json
import math
import os
import re
import subprocess
import sys
import time

import numpy as np

from rockfill.protocol import forcechains
from rockfill import repoRoot
from rockfill.inputs import params
from rockfill.common.atomic import atomic_write_text
from rockfill.protocol.outputs import dumps, read_curve
from rockfill.inputs.params import InputFileError

TESTS = ("DU50.1", "DU50.2", "DU50.3")
COLOURS = {"DU50.1": "tab:blue", "DU50.2": "tab:orange", "DU50.3": "tab:green"}
RUN_NAME = re.compile(r"^(?P<test>.+)_seed(?P<seed>[0-9]+)$")
OEDOMETER = os.path.join(repoRoot(), "scripts", "oedometer.py")
YIELD_FACTOR = 1.5  # compliance over its 100 -> 200 kPa value that marks yield
REFERENCE_STEP_KPA = (100.0, 200.0)


def run_folder(runs, test, seed):
    return os.path.join(runs, f"{test}_seed{seed}")


def finished(folder):
    """True when the folder holds a run that ran to its end (manifest status 'finished')."""
    try:
        with open(os.path.join(folder, "manifest.json")) as f:
            return json.load(f).get("status") == "finished"
    except (OSError, ValueError):
        return False


# ---------------------------------------------------------------- making the runs
def oedometer_command(test, seed, scale, folder, extra=()):
    return [sys.executable, OEDOMETER, "--test", test, "--seed", str(seed), "--scale", f"{scale:g}", "--out", folder,
            "--threads", "1", "--overwrite", "--quiet", *extra]


def make_runs(runs, tests, seeds, scale, jobs=1, extra=(), log=print, command=None):
    """Runs the missing (not finished) runs of tests x seeds into RUNS/TEST_seedN, `jobs` at a
    time, one line per finished run; a failed run is reported with the tail of its stderr and
    the others go on. command(test, seed, folder): the argv of one run (default oedometer.py).
    Returns (made, failed): lists of (test, seed)."""
    command = command or (lambda t, s, f: oedometer_command(t, s, scale, f, extra))
    if os.path.exists(runs) and not os.path.isdir(runs):
        raise InputFileError(f"{runs}: not a folder (the runs' folder, one TEST_seedN folder per run)")
    # Test by test, each over the seeds: runs side by side are of different seeds while the first
    # test builds each seed's specimen (the cache is shared by the tests).
    todo = [(t, s) for t in tests for s in seeds if not finished(run_folder(runs, t, s))]
    os.makedirs(runs, exist_ok=True)
    if not todo:
        return [], []
    log(f"reproduction: {len(todo)} run(s) to make, {jobs} at a time")

    def one(ts):
        t0 = time.perf_counter()
        p = subprocess.run(command(*ts, run_folder(runs, *ts)), capture_output=True, text=True)
        return ts, p.returncode, p.stderr, time.perf_counter() - t0

    made, failed = [], []
    with concurrent.futures.ThreadPoolExecutor(max(1, jobs)) as pool:
        for k, fut in enumerate(concurrent.futures.as_completed([pool.submit(one, ts) for ts in todo]), start=1):
            (test, seed), rc, err, dt = fut.result()
            where = f"[{k}/{len(todo)}] {test} seed {seed}"
            if rc == 0 and finished(run_folder(runs, test, seed)):
                made.append((test, seed))
                log(f"{where}: finished in {dt:.0f} s")
            else:
                failed.append((test, seed))
                tail = "\n".join("    " + ln for ln in err.strip().splitlines()[-12:])
                log(f"{where}: FAILED (exit status {rc}) after {dt:.0f} s" + (f"; its stderr ends:\n{tail}" if tail else ""))
    return sorted(made), sorted(failed)


# ---------------------------------------------------------------- reading the runs
class Run:
    def __init__(self, test, seed, folder, curve, manifest):
        self.test, self.seed, self.folder, self.curve, self.manifest = test, seed, folder, curve, manifest


def load_runs(runs, tests=None, seeds=None):
    """The finished runs in RUNS (folders TEST_seedN), as {test: [Run, ...]} in seed order, for
    `tests` (default every test found) and `seeds` (default all). Raises InputFileError for a
    missing folder, a folder with no finished run, or a manifest that contradicts its folder's name."""
    if not os.path.isdir(runs):
        raise InputFileError(f"{runs}: {'not a folder' if os.path.exists(runs) else 'no such folder'} (the runs' "
                             f"folder, one TEST_seedN folder per run)")
    found = {}
    for name in sorted(os.listdir(runs)):
        m = RUN_NAME.match(name)
        folder = os.path.join(runs, name)
        if not m or not finished(folder) or not os.path.isfile(os.path.join(folder, "curve.csv")):
            continue
        test, seed = m["test"], int(m["seed"])
        if (tests is not None and test not in tests) or (seeds is not None and seed not in seeds):
            continue
        with open(os.path.join(folder, "manifest.json")) as f:
            man = json.load(f)
        if man.get("test", test) != test or int(man.get("seed", seed)) != seed:
            raise InputFileError(f"{folder}: manifest.json is of test {man.get('test')!r} seed {man.get('seed')!r}, "
                                 f"not what the folder's name says")
        found.setdefault(test, []).append(Run(test, seed, folder, read_curve(os.path.join(folder, "curve.csv")), man))
    if not found:
        want = f" of {', '.join(tests)}" if tests else ""
        raise InputFileError(f"{runs}: no finished run folder{want} (TEST_seedN holding manifest.json with status "
                             f"'finished' and curve.csv)")
    order = [t for t in TESTS if t in found] + sorted(t for t in found if t not in TESTS)
    return {t: sorted(found[t], key=lambda r: r.seed) for t in order}


# ---------------------------------------------------------------- one run's numbers
def _col(curve, name):
    return np.asarray(curve[name], dtype=float)


def top_row(curve):
    """Index of the first stage end at the protocol's highest target stress."""
    target = _col(curve, "target_kPa")
    return int(np.argmax(target >= target.max() * (1 - 1e-9)))


def end_of_unloading(curve, after):
    """Index of the last row of the first run of 'unloading' rows after row `after` (None if none)."""
    phase = list(curve["phase"])
    start = next((i for i in range(after + 1, len(phase)) if phase[i] == "unloading"), None)
    if start is None:
        return None
    end = start
    while end + 1 < len(phase) and phase[end + 1] == "unloading":
        end += 1
    return end


def flooding_rows(curve):
    """(row before the first 'wetting' row, last row of the 'hold' rows right after it), or None."""
    phase = list(curve["phase"])
    if "wetting" not in phase or phase.index("wetting") == 0:
        return None
    w = phase.index("wetting")
    end = w
    while end + 1 < len(phase) and phase[end + 1] == "hold":
        end += 1
    return w - 1, end


def yield_stress(curve, top=None):
    """Target stress (kPa) at the end of the first loading step after the 100 -> 200 kPa step whose
    compliance d eps_v / d sigma_v exceeds YIELD_FACTOR times that step's; None if none does, or
    if the curve has no such reference step (or it is not compliant at all). sigma_v: the
    measured stress."""
    top = top_row(curve) if top is None else top
    target, sigma, eps = _col(curve, "target_kPa"), _col(curve, "sigma_v_kPa"), _col(curve, "eps_v")
    ref = next((k for k in range(1, top + 1) if np.isclose(target[k - 1], REFERENCE_STEP_KPA[0])
                and np.isclose(target[k], REFERENCE_STEP_KPA[1])), None)
    if ref is None:
        return None

    def compliance(k):
        ds = sigma[k] - sigma[k - 1]
        return (eps[k] - eps[k - 1]) / ds if ds > 0 else math.nan

    c_ref = compliance(ref)
    if not c_ref > 0:
        return None
    for k in range(ref + 1, top + 1):
        if compliance(k) > YIELD_FACTOR * c_ref:
            return float(target[k])
    return None


def run_numbers(curve, lab_height_mm):
    """The summary quantities of one run (docs/reproduction.md); None where a quantity does not
    apply (no unloading after the top stress, no flooding, no yield)."""
    eps, broken = _col(curve, "eps_v"), _col(curve, "broken_fraction")
    top = top_row(curve)
    out = {"e0": float(_col(curve, "e")[0]), "eps_top": float(eps[top]), "broken_top": float(broken[top]),
           "yield_kPa": yield_stress(curve, top)}
    if "e_envelope" in curve:
        out["e0_envelope"] = float(_col(curve, "e_envelope")[0])
    un = end_of_unloading(curve, top)
    out["eps_irrecoverable"] = float(eps[un]) if un is not None else None
    out["irrecoverable_share"] = float(eps[un] / eps[top]) if un is not None and eps[top] > 0 else None
    out["broken_unloading"] = float(broken[un] - broken[top]) if un is not None else None
    fl = flooding_rows(curve)
    if fl is not None:
        out["collapse"] = float(eps[fl[1]] - eps[fl[0]])
        out["collapse_mm"] = out["collapse"] * lab_height_mm
    return out


# Summary quantities in report order: key, label, unit shown, factor, format (3 significant
# digits where values span decades from run to run).
QUANTITIES = (("e0", "e0 (sub-disks)", "", 1, ".4f"), ("e0_envelope", "e0 (grain envelopes)", "", 1, ".4f"),
              ("eps_top", "eps_v at the top stress", "%", 100, "#.3g"),
              ("eps_irrecoverable", "irrecoverable eps_v (after the first unloading)", "%", 100, "#.3g"),
              ("irrecoverable_share", "irrecoverable share of the peak strain", "%", 100, "#.3g"),
              ("broken_top", "broken bonds at the top stress", "%", 100, "#.3g"),
              ("broken_unloading", "bonds broken during the following unloading", "%", 100, "#.3g"),
              ("collapse", "collapse on flooding (eps_v)", "%", 100, "#.3g"),
              ("collapse_mm", "collapse on flooding, {h:g} mm lab specimen", "mm", 1, "#.3g"),
              ("yield_kPa", "yield indicator (compliance > {f:g} x the {a:g}-{b:g} kPa step's)", "kPa", 1, ".0f"))


def _stats(values):
    v = [x for x in values if x is not None]
    if not v:
        return None
    return {"mean": float(np.mean(v)), "min": float(np.min(v)), "max": float(np.max(v)), "n": len(v)}


def summarise(runs_by_test, lab_height_mm=None):
    """Per test, mean/min/max over seeds of each quantity (n: the seeds it applies to), the seeds,
    and the order of the tests in eps_v at the top stress (most compressible first)."""
    if lab_height_mm is None:
        lab_height_mm = 1000.0 * params.load_study()["box"]["height"]
    tests = {}
    for test, runs in runs_by_test.items():
        per_run = [run_numbers(r.curve, lab_height_mm) for r in runs]
        q = {k: _stats([n.get(k) for n in per_run]) for k, *_ in QUANTITIES}
        tests[test] = {"seeds": len(runs), "seed_list": [r.seed for r in runs],
                       "quantities": {k: v for k, v in q.items() if v is not None},
                       "per_seed": {str(r.seed): n for r, n in zip(runs, per_run)}}
    order = sorted((t for t in tests if "eps_top" in tests[t]["quantities"]),
                   key=lambda t: -tests[t]["quantities"]["eps_top"]["mean"])
    return {"tests": tests, "order_eps_top": order, "order": " > ".join(order), "lab_height_mm": lab_height_mm}


def summary_markdown(summary):
    """The summary as a small markdown table (mean, and min-max over seeds), then the order."""
    tests = list(summary["tests"])
    head = "| quantity | " + " | ".join(f"{t} ({summary['tests'][t]['seeds']} seeds)" for t in tests) + " |"
    lines = [head, "|---|" + "---|" * len(tests)]
    for key, label, unit, factor, fmt in QUANTITIES:
        cells = []
        for t in tests:
            s = summary["tests"][t]["quantities"].get(key)
            if s is None:
                cells.append("–")
                continue
            f = [format(factor * s[k], fmt) for k in ("mean", "min", "max")]
            extra = f", {s['n']} of {summary['tests'][t]['seeds']} seeds" if s["n"] != summary["tests"][t]["seeds"] else ""
            cells.append(f"{f[0]} ({f[1]}–{f[2]}{extra})")
        if any(c != "–" for c in cells):
            label = label.format(h=summary["lab_height_mm"], f=YIELD_FACTOR, a=REFERENCE_STEP_KPA[0], b=REFERENCE_STEP_KPA[1])
            lines.append(f"| {label}{f' [{unit}]' if unit else ''} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(f"Mean over seeds (min–max). Order in eps_v at the top stress: {summary['order'] or '–'}.")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- curves over seeds
def protocol_curve(runs, columns):
    """The runs' rows stage by stage in protocol order (the stages all runs have): stage, phase,
    the mean sigma_v_kPa, and mean/min/max of each column over the runs."""
    common = sorted(set.intersection(*(set(int(s) for s in r.curve["stage"]) for r in runs)))
    rows = []
    for r in runs:
        idx = {int(s): i for i, s in enumerate(r.curve["stage"])}
        rows.append([idx[s] for s in common])
    out = {"stage": np.array(common), "phase": [list(runs[0].curve["phase"])[i] for i in rows[0]]}
    for c in ("sigma_v_kPa",) + tuple(columns):
        v = np.array([_col(r.curve, c)[i] for r, i in zip(runs, rows)])
        out[c] = {"mean": v.mean(axis=0), "min": v.min(axis=0), "max": v.max(axis=0)}
    return out


def _colour(test, k):
    return COLOURS.get(test, f"C{3 + k}")


def _band(ax, x, y, colour, label, scale=1.0):
    """The mean as a line along the protocol and the min-max band around it. The band is one quad
    per step, all turned the same way and filled as one path (nonzero winding): it follows a loop
    (loading, then unloading at the same stresses) instead of filling it as fill_between would,
    and is no darker where steps overlap."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path
    x = np.asarray(x, dtype=float)
    lo, hi = scale * y["min"], scale * y["max"]
    quads = []
    for i in range(len(x) - 1):
        q = [(x[i], lo[i]), (x[i + 1], lo[i + 1]), (x[i + 1], hi[i + 1]), (x[i], hi[i])]
        if x[i + 1] < x[i]:  # an unloading step: the same turn as a loading step
            q = q[::-1]
        quads.append(q)
    if quads:
        verts = [v for q in quads for v in q + [q[0]]]
        codes = [c for _ in quads for c in (Path.MOVETO, Path.LINETO, Path.LINETO, Path.LINETO, Path.CLOSEPOLY)]
        ax.add_patch(PathPatch(Path(verts, codes), facecolor=colour, alpha=0.2, lw=0))
    ax.plot(x, scale * y["mean"], "o-", ms=3, lw=1.3, color=colour, label=label)


def compression_figure(runs_by_test, path):
    """e/e0 against log and natural sigma_v and eps_v against log sigma_v: per test the mean over
    seeds along the protocol and the min-max band."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rockfill.common.atomic import atomic_savefig
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.8))
    for k, (test, runs) in enumerate(runs_by_test.items()):
        c = protocol_curve(runs, ("e_over_e0", "eps_v"))
        s = c["sigma_v_kPa"]["mean"]
        label = f"{test} ({len(runs)} seed{'s' if len(runs) > 1 else ''})"
        for a, y, scale in ((ax[0], "e_over_e0", 1.0), (ax[1], "e_over_e0", 1.0), (ax[2], "eps_v", 100.0)):
            _band(a, s, c[y], _colour(test, k), label, scale)
    for a, ylabel, title in ((ax[0], "e / e0", "normalised void ratio (log scale)"),
                             (ax[1], "e / e0", "natural scale"), (ax[2], "vertical strain εv [%]", "vertical strain")):
        a.set_xlabel("vertical stress σv [kPa]")
        a.set_ylabel(ylabel)
        a.set_title(title)
        a.grid(True, alpha=0.3, which="both")
        a.legend(fontsize=8)
    ax[0].set_xscale("log")
    ax[2].set_xscale("log")
    ax[2].invert_yaxis()  # compression downwards, as e/e0
    fig.suptitle("compression curves: mean over seeds along the protocol, band min–max")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def breakage_figure(runs_by_test, path):
    """Broken bond fraction against sigma_v and against the stage, along the protocol."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rockfill.common.atomic import atomic_savefig
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.5))
    for k, (test, runs) in enumerate(runs_by_test.items()):
        c = protocol_curve(runs, ("broken_fraction",))
        label = f"{test} ({len(runs)} seed{'s' if len(runs) > 1 else ''})"
        _band(ax[0], c["sigma_v_kPa"]["mean"], c["broken_fraction"], _colour(test, k), label, 100.0)
        _band(ax[1], c["stage"], c["broken_fraction"], _colour(test, k), label, 100.0)
    ax[0].set_xlabel("vertical stress σv [kPa]")
    ax[1].set_xlabel("stage (protocol order)")
    for a in ax:
        a.set_ylabel("broken bonds [%]")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    ax[0].set_title("bond breakage along the protocol")
    ax[1].set_title("by stage (wetting at constant σv shows here)")
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


# ---------------------------------------------------------------- force chains of a run
def snapshot_stems(folder):
    """The run's force-chain snapshots that can be redrawn (stage_NN.csv and stage_NN_disks.csv)."""
    stems = sorted(p[:-len("_disks.csv")] for p in glob.glob(os.path.join(folder, "forcechains", "stage_*_disks.csv")))
    return [s for s in stems if os.path.isfile(s + ".csv")]


def _stage_titles(folder):
    path = os.path.join(folder, "strong_network.csv")
    if not os.path.isfile(path):
        return {}
    t = read_curve(path)
    return {int(s): f"stage {int(s)} ({ph}, {tk:g} kPa)" for s, ph, tk in zip(t["stage"], t["phase"], t["target_kPa"])}


def forcechains_figure(run, path):
    """The run's snapshots side by side (like the study's Figure 4): the whole specimen with the
    detail's window dashed above, the top detail below; drawn from the files alone. Returns
    False (writing nothing) when the run has no snapshot that can be redrawn."""
    stems = snapshot_stems(run.folder)
    if not stems:
        return False
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rockfill.common.atomic import atomic_savefig
    snaps = [forcechains.read_snapshot(s) for s in stems]
    boxes = [forcechains.disk_envelope(dk) for _, dk in snaps]
    aspect = max((b[3] - b[2]) / (b[1] - b[0]) for b in boxes)
    col = 3.6
    fig, ax = plt.subplots(2, len(stems), figsize=(col * len(stems), col * (aspect + 1) + 1.2), squeeze=False,
                           gridspec_kw={"height_ratios": [aspect, 1.0]})
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.08, top=0.9, wspace=0.05, hspace=0.12)  # before drawing: widths
    titles = _stage_titles(run.folder)
    for j, (stem, (snap, dk), box) in enumerate(zip(stems, snaps, boxes)):
        stage = int(re.search(r"stage_([0-9]+)$", stem).group(1))
        win = forcechains.top_window(box)
        f_all = forcechains.draw(ax[0, j], snap, dk, box, mark=win, legend=False)
        f_top = forcechains.draw(ax[1, j], snap, dk, box, window=win, legend=False)
        ax[0, j].set_title(f"{titles.get(stage, f'stage {stage}')}\nwidest {f_all:.3g} N", fontsize=8)
        ax[1, j].set_title(f"top detail: widest {f_top:.3g} N", fontsize=8)
    handles = forcechains.legend_handles()
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, frameon=False,
               title="line width ∝ |fn| (per panel)", title_fontsize=8)
    fig.suptitle(f"{run.test} seed {run.seed}: force chains over the grains")
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return True


# ---------------------------------------------------------------- the report
def report(runs, out, tests=None, seeds=None, log=print):
    """Reads the finished runs in RUNS and writes the figures and the summary into OUT; returns
    the summary."""
    by_test = load_runs(runs, tests, seeds)
    if tests:
        for t in tests:
            if t not in by_test:
                log(f"reproduction: note: {t} has no finished run in {runs}")
    os.makedirs(out, exist_ok=True)
    compression_figure(by_test, os.path.join(out, "compression.png"))
    breakage_figure(by_test, os.path.join(out, "breakage.png"))
    for test, rs in by_test.items():
        for r in rs:
            if not forcechains_figure(r, os.path.join(out, f"forcechains_{test}_seed{r.seed}.png")):
                log(f"reproduction: note: {r.folder} has no force-chain snapshot with its disks file: no panel")
    s = summarise(by_test)
    atomic_write_text(os.path.join(out, "summary.json"), dumps(s) + "\n")
    atomic_write_text(os.path.join(out, "summary.md"), summary_markdown(s))
    return s
