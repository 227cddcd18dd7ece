#!/usr/bin/python3
"""At which specimen size the gap diagnosis should run: packing spread, effect detectability, cost.

    /usr/bin/python3 scripts/bench/diagnosis_size.py [--sizes 0.03,0.1,0.316] [--seeds-per-size 8,6,6]
        [--effects-per-size all,all,all] [--first-seed 7001] [--max-stage-steps 50000]
        [--existing 1] [--existing-base out/reproduction] [--existing-effects out/flooding]
        [--out out/diagnosis-size]

For each specimen size (scale; grains from the runs' manifests) and test DU50.2 run to its end:
(a) the packing-to-packing spread: the s.d. over specimen seeds of the strain increments of the
    base runs (eps_v at a stage end minus at the one before) in three groups: loading (stages
    1-10 and 15-18; the root mean square of the 14 increments' s.d.), wetting (stage 19, RH to 1.0
    at 1 MPa) and hold (stage 20, 120 h after wetting);
(b) whether each effect acts: the same seeds (same packings) with the effect switched on; for a
    packing, the paired shift of each of the effect's increments (E1: wetting and hold; E2: hold;
    E3-E5: the loading increments) against the base run of that packing, over the detection noise
    of that increment, sqrt(packing variance + 2 * (1e-4)^2) (1e-4: the lab's strain uncertainty);
    the effect acts in the packing when the largest |shift| / noise exceeds 2; reported as the
    fraction of packings where it acts. Two references by the same criterion: a near-null
    control (E1 read on the loading increments, where at RH 0.75 it weakens bonds by 0.6 %) and
    the base runs of two different packings (no pairing);
(c) the wall time of one run (run_seconds of the runs' manifests; one engine thread each), and
    how many stages hit the step cap or end off their target stress.

It imports the installed rockfill package (scripts/build.sh installs this checkout's).

New runs go through the diagnosis's evaluator (rockfill.diagnosis.model.runs.DEMEvaluator, one
worker) under OUT/scaleS/; a rerun reuses the finished runs. Sizes in --existing are not run:
they are read from finished full-protocol runs, OUT_BASE/DU50.2_seedN/ (base) and
OUT_EFFECTS/<switch><value>/DU50.2_seedN/ (an effect, where present). Writes OUT/size.json,
OUT/size.md and OUT/size.png.
"""
import argparse
import glob
import json
import math
import os
import re
import sys
import time

import numpy as np

TEST = "DU50.2"
EFFECTS = {"E1": ("weakeningLoss", 0.3), "E2": ("corrosionRate", 1e-5), "E3": ("weibullModulus", 2.0),
           "E4": ("sideWallFriction", 0.3), "E5": ("rollingCoefficient", 0.3)}
GROUPS = {"loading": list(range(1, 11)) + list(range(15, 19)), "wetting": [19], "hold": [20]}
# The increments where each effect's mechanism works: E1 at RH 1.0 (its collapse on flooding spills
# into the hold where the wetting stage hits the step cap), E2 in the hold, E3-E5 under load.
EFFECT_GROUPS = {"E1": ("wetting", "hold"), "E2": ("hold",), "E3": ("loading",), "E4": ("loading",),
                 "E5": ("loading",)}
# A near-null control: E1 on the loading increments, at RH 0.75, where it weakens the bonds by only
# 1 - f1 = 0.3 exp(-38.9 MPa / 10 MPa) = 0.6 %: how often a tiny perturbation of a packing
# already "acts" by the criterion (chaotic divergence of the paired runs).
CONTROL = ("E1", "loading")
LAB_SIGMA = 1e-4     # the lab's strain uncertainty
ACTS_AT = 2.0        # |paired shift| / detection noise above which an effect acts in a packing
STAGES = max(max(s) for s in GROUPS.values())
RESERVED_SEEDS = ((1, 20), (101, 300), (1001, 1010))  # seeds used by other studies of the project
DIAGNOSIS_RUNS = 200  # the size of a diagnosis, for its cost


class UsageError(ValueError):
    """A bad command-line argument: the message names it, its value and what is allowed."""


# ---------------------------------------------------------------- arguments
def _list(text, name, convert, what):
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise UsageError(f"{name} {text!r}: empty; expected {what}")
    out = []
    for t in items:
        try:
            out.append(convert(t))
        except ValueError:
            raise UsageError(f"{name} {text!r}: {t!r} is not {what}") from None
    return out


def _effect_set(t):
    if t == "all":
        return list(EFFECTS)
    if t in ("none", "-"):
        return []
    names = t.split("+")
    for n in names:
        if n not in EFFECTS:
            raise ValueError(n)
    return names


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="0.03,0.1,0.316",
                    help="scales to run, comma-separated, each in (0, 1], or 'none' (default 0.03,0.1,0.316)")
    ap.add_argument("--seeds-per-size", default="8,6,6",
                    help="specimen seeds per run size, one per --sizes entry, each >= 2 (default 8,6,6)")
    ap.add_argument("--effects-per-size", default="all,all,all",
                    help="effects per run size, one per --sizes entry: 'all', 'none' or E1+E2... (default all,all,all)")
    ap.add_argument("--first-seed", type=int, default=7001, help="seeds are first-seed, first-seed+1, ... (default 7001)")
    ap.add_argument("--max-stage-steps", type=int, default=50_000, help="step cap per stage (default 50000, the diagnosis's)")
    ap.add_argument("--existing", default="1",
                    help="scales read from finished runs instead of run, comma-separated, or 'none' (default 1)")
    ap.add_argument("--existing-base", default="out/reproduction", help="folder of DU50.2_seedN/ base runs (default out/reproduction)")
    ap.add_argument("--existing-effects", default="out/flooding",
                    help="folder of <switch><value>/DU50.2_seedN/ effect runs (default out/flooding)")
    ap.add_argument("--out", default="out/diagnosis-size", help="output folder (default out/diagnosis-size)")
    a = ap.parse_args(argv)
    if a.sizes.strip() == "none":  # only the --existing sizes
        a.sizes, a.seeds_per_size, a.effects_per_size = [], "2", "none"
    else:
        a.sizes = _list(a.sizes, "--sizes", float, "a number")
    for s in a.sizes:
        if not (math.isfinite(s) and 0 < s <= 1):
            raise UsageError(f"--sizes: {s:g}: a scale must be in (0, 1] (1 = the study's box, 317 grains)")
    a.seeds_per_size = _list(a.seeds_per_size, "--seeds-per-size", int, "an integer")
    a.effects_per_size = _list(a.effects_per_size, "--effects-per-size", _effect_set,
                               f"'all', 'none' or effects joined by '+' (of {', '.join(EFFECTS)})")
    for name, vals in (("--seeds-per-size", a.seeds_per_size), ("--effects-per-size", a.effects_per_size)):
        if a.sizes and len(vals) != len(a.sizes):
            raise UsageError(f"{name}: {len(vals)} entries; expected one per --sizes entry ({len(a.sizes)})")
    for n in a.seeds_per_size:
        if not 2 <= n <= 100:
            raise UsageError(f"--seeds-per-size: {n}: must be in [2, 100] (an s.d. needs two packings)")
    if not 1000 <= a.max_stage_steps <= 2_000_000:
        raise UsageError(f"--max-stage-steps: {a.max_stage_steps}: must be in [1000, 2000000]")
    last = a.first_seed + max(a.seeds_per_size) - 1
    for lo, hi in RESERVED_SEEDS:
        if a.first_seed <= hi and last >= lo:
            raise UsageError(f"--first-seed: {a.first_seed}: the seeds {a.first_seed}-{last} overlap {lo}-{hi}, used by "
                             f"other studies; allowed: seeds >= 0 outside "
                             + ", ".join(f"{x}-{y}" for x, y in RESERVED_SEEDS))
    if a.first_seed < 0:
        raise UsageError(f"--first-seed: {a.first_seed}: must be >= 0")
    a.existing = [] if a.existing.strip() in ("none", "") else _list(a.existing, "--existing", float, "a number")
    both = sorted(set(a.existing) & set(a.sizes))
    if both:
        raise UsageError(f"--existing: {both[0]:g} is also in --sizes; a size is either run or read")
    for s in a.existing:
        if not os.path.isdir(a.existing_base):
            raise UsageError(f"--existing-base: {a.existing_base}: no such folder (needed for --existing {s:g})")
    return a


# ---------------------------------------------------------------- runs
def increments(eps):
    """Strain increments of stages 1..STAGES from eps_v at seating and every stage end."""
    eps = np.asarray(eps, float)
    return eps[1:STAGES + 1] - eps[:STAGES]


def off_target(curve, tolerance=0.05):
    """Stage ends 1..STAGES whose vertical stress is more than `tolerance` off the stage's target
    (a stage stopped by the step cap before its servo got there)."""
    return sum(1 for r in curve[1:STAGES + 1]
               if abs(float(r["sigma_v_kPa"]) - float(r["target_kPa"])) > tolerance * float(r["target_kPa"]))


def _manifest(folder):
    with open(os.path.join(folder, "manifest.json")) as f:
        return json.load(f)


def run_new_size(scale, seeds, effects, a, log):
    """Base and effect runs at one scale through the diagnosis's evaluator: {label: [run or None per seed]},
    a run = {"inc", "seconds", "grains", "unconverged"}."""
    from rockfill.diagnosis.model.runs import DEMEvaluator, RunRequest
    from rockfill.diagnosis.model.twin import reading_points
    from rockfill.inputs.params import load_protocol
    from rockfill.study import runner
    from rockfill.common import csv_table

    points = tuple(reading_points(load_protocol(TEST), hold_readings=()))  # seating + every stage end
    if [int(s) for s, _ in points] != list(range(len(points))):
        raise RuntimeError(f"{TEST}: expected one reading per stage end, got {points}")
    ev = DEMEvaluator(os.path.join(a.out, f"scale{scale:g}"), scale=scale, max_stage_steps=a.max_stage_steps,
                      specimens=os.path.join(a.out, "specimens"), workers=1, progress=False, log=lambda m: None)
    out, batches = {}, []
    for label in ["base"] + effects:
        switch = () if label == "base" else (EFFECTS[label],)
        t0, before, load0 = time.time(), ev.runs_done, os.getloadavg()[0]
        requests = [RunRequest(TEST, points, (), switch, seed) for seed in seeds]
        res = ev(requests)
        failures = [ev.failures[q] for q in requests if q in ev.failures]
        rows = runner.read_results(os.path.join(ev.out, "dem", "results.csv"))
        runs = []
        for r, row in zip(res, rows):
            if r is None:
                runs.append(None)
                continue
            folder = os.path.join(ev.out, "dem", "runs", row["key"])
            m = _manifest(folder)
            curve = csv_table.read_table(os.path.join(folder, "curve.csv")).rows()
            seating = curve[0]
            runs.append({"inc": increments(r["eps_v"]).tolist(), "seconds": float(m["run_seconds"]),
                         "off_target": off_target(curve),
                         "grains": int(m["specimen"]["grains"]), "unconverged": int(row["unconverged_stages"]),
                         "seating_converged": bool(int(seating["converged"])),
                         "seating_sigma_kPa": float(seating["sigma_v_kPa"]), "key": row["key"]})
        out[label] = runs
        ok = [x for x in runs if x]
        new = ev.runs_done - before
        batches.append({"label": label, "runs": len(runs), "new": new, "failed": len(runs) - len(ok),
                        "elapsed_s": time.time() - t0, "load_before": load0, "load_after": os.getloadavg()[0]})
        what = "base" if label == "base" else f"{label} {EFFECTS[label][0]}={EFFECTS[label][1]:g}"
        secs = [x["seconds"] for x in ok]
        log(f"scale {scale:g}: {what}: {len(runs)} runs ({new} new, {len(runs) - len(ok)} failed), "
            f"{np.mean(secs) if secs else float('nan'):.1f} s per run, {time.time() - t0:.0f} s elapsed"
            + "".join(f"; {f}" for f in failures))
    return out, batches


def _read_existing_run(folder, scale, seed, effect, cap):
    m = _manifest(folder)
    if m.get("status") != "finished" or m.get("test") != TEST or int(m.get("seed", -1)) != seed \
            or float(m.get("scale", -1)) != scale:
        raise RuntimeError(f"{folder}: not a finished {TEST} run of seed {seed} at scale {scale:g}")
    switches = {k: v for k, v in (m.get("effects") or {}).items() if k in (e[0] for e in EFFECTS.values())}
    want = {k: 0.0 for k in switches}
    if effect:
        want[EFFECTS[effect][0]] = EFFECTS[effect][1]
    if any(abs(float(switches[k]) - want[k]) > 1e-12 * max(1.0, abs(want[k])) for k in switches):
        raise RuntimeError(f"{folder}: effect switches {switches}, expected {want}")
    from rockfill.common import csv_table
    rows = csv_table.read_table(os.path.join(folder, "curve.csv")).rows()
    if [int(r["stage"]) for r in rows[:STAGES + 1]] != list(range(STAGES + 1)):
        raise RuntimeError(f"{folder}/curve.csv: rows are not seating then one per stage end")
    steps = [int(r["steps"]) for r in rows]  # per stage (the seating's included)
    return {"inc": increments([float(r["eps_v"]) for r in rows]).tolist(), "seconds": float(m["run_seconds"]),
            "grains": int(m["specimen"]["grains"]), "unconverged": sum(1 for r in rows if int(r["converged"]) == 0),
            "seating_converged": bool(int(rows[0]["converged"])), "seating_sigma_kPa": float(rows[0]["sigma_v_kPa"]),
            "off_target": off_target(rows),
            "folder": folder, "code_version": m.get("code_version"), "steps": sum(steps),
            "steps_at_cap": sum(min(n, cap) for n in steps),
            "stages_over_cap": sum(1 for n in steps if n > cap)}


def read_existing_size(scale, a, log):
    """The finished runs of one scale: base seeds found under --existing-base, and the effects found
    under --existing-effects for those seeds (None where an effect run of a seed is missing)."""
    seeds = sorted(int(re.search(r"seed(\d+)$", d).group(1))
                   for d in glob.glob(os.path.join(a.existing_base, f"{TEST}_seed*")) if re.search(r"seed\d+$", d))
    base = [_read_existing_run(os.path.join(a.existing_base, f"{TEST}_seed{s}"), scale, s, None, a.max_stage_steps)
            for s in seeds]
    out = {"base": base}
    for label, (name, value) in EFFECTS.items():
        runs = []
        for s in seeds:
            folder = os.path.join(a.existing_effects, f"{name}{value:g}", f"{TEST}_seed{s}")
            ok = os.path.isfile(os.path.join(folder, "curve.csv")) and os.path.isfile(os.path.join(folder, "manifest.json"))
            runs.append(_read_existing_run(folder, scale, s, label, a.max_stage_steps) if ok else None)
        if any(runs):
            out[label] = runs
    log(f"scale {scale:g}: read {len(seeds)} base runs (seeds {seeds}) and "
        + (", ".join(f"{k} on seeds {[s for s, r in zip(seeds, v) if r]}" for k, v in out.items() if k != "base") or "no effect runs")
        + " from finished runs")
    return seeds, out


# ---------------------------------------------------------------- statistics
def analyse(scale, seeds, runs, source, none_is_failure=True):
    """Statistics of one size; runs: {label: [run or None per seed]} (None: a failed run, or with
    none_is_failure=False an effect run that was never made)."""
    base = [r for r in runs["base"] if r]
    if len(base) < 2:
        raise RuntimeError(f"scale {scale:g}: {len(base)} base run(s) finished; an s.d. needs two")
    B = np.array([r["inc"] for r in base])
    sd = B.std(axis=0, ddof=1)                          # per increment, stage s at index s - 1
    noise = np.sqrt(sd ** 2 + 2 * LAB_SIGMA ** 2)
    group_sd = {g: float(np.sqrt(np.mean(sd[np.array(st) - 1] ** 2))) for g, st in GROUPS.items()}
    all_runs = [r for v in runs.values() for r in v if r]
    res = {"scale": scale, "grains": sorted({r["grains"] for r in all_runs}), "source": source,
           "seeds": seeds, "base_seeds": [s for s, r in zip(seeds, runs["base"]) if r],
           "runs": len(all_runs), "failed": sum(1 for v in runs.values() for r in v if r is None) if none_is_failure else 0,
           "unconverged_stages": sum(r["unconverged"] for r in all_runs),
           "seating_unconverged": sum(not r["seating_converged"] for r in all_runs),
           "stage_ends_off_target": sum(r["off_target"] for r in all_runs), "stage_ends": STAGES * len(all_runs),
           "seating_sigma_kPa_base": [r["seating_sigma_kPa"] for r in base],
           "seconds_per_run": {"mean": float(np.mean([r["seconds"] for r in all_runs])),
                               "min": float(min(r["seconds"] for r in all_runs)),
                               "max": float(max(r["seconds"] for r in all_runs)),
                               "base_mean": float(np.mean([r["seconds"] for r in base]))},
           "increment_sd": sd.tolist(), "base_mean_increment": B.mean(axis=0).tolist(),
           "group_sd": group_sd, "effects": {}}
    if all("steps" in r for r in all_runs):  # finished runs of another step cap: their cost at this one
        res["seconds_per_run"]["estimated_at_cap"] = float(np.mean([r["seconds"] * r["steps_at_cap"] / r["steps"]
                                                                    for r in all_runs]))
        res["stages_over_cap"] = sum(r["stages_over_cap"] for r in all_runs)
    for label, effect_runs in runs.items():
        if label == "base":
            continue
        per = []
        for seed, b, e in zip(seeds, runs["base"], effect_runs):
            if not (b and e):
                continue
            shift = np.array(e["inc"]) - np.array(b["inc"])
            ratio = np.abs(shift) / noise
            by_group = {g: float(ratio[np.array(st) - 1].max()) for g, st in GROUPS.items()}
            st = np.array([s for g in EFFECT_GROUPS[label] for s in GROUPS[g]])
            k = int(st[np.argmax(ratio[st - 1])])
            largest = float(ratio[k - 1])
            per.append({"seed": seed, "largest_ratio": largest, "at_stage": k,
                        "shift": float(shift[k - 1]), "acts": largest > ACTS_AT,
                        "largest_ratio_by_group": by_group,
                        "shift_wetting": float(shift[18]), "shift_hold": float(shift[19])})
        n = len(per)
        res["effects"][label] = {
            "switch": EFFECTS[label][0], "value": EFFECTS[label][1], "increments": list(EFFECT_GROUPS[label]),
            "packings": n, "acts": sum(p["acts"] for p in per), "fraction": (sum(p["acts"] for p in per) / n) if n else None,
            "fraction_any_group": (sum(max(p["largest_ratio_by_group"].values()) > ACTS_AT for p in per) / n) if n else None,
            "per_packing": per}
    # The reference of no pairing at all: the base runs of two different packings, by the same
    # criterion per group; an effect whose paired shifts look like these is not told apart from a
    # change of packing.
    cross = {g: [] for g in GROUPS}
    for i in range(len(B)):
        for j in range(i + 1, len(B)):
            ratio = np.abs(B[i] - B[j]) / noise
            for g, st in GROUPS.items():
                cross[g].append(float(ratio[np.array(st) - 1].max()))
    res["different_packings"] = {g: {"pairs": len(v), "median_ratio": float(np.median(v)),
                                     "fraction": float(np.mean(np.array(v) > ACTS_AT))} for g, v in cross.items()}
    c = res["effects"].get(CONTROL[0])
    if c and c["packings"]:
        hits = sum(p["largest_ratio_by_group"][CONTROL[1]] > ACTS_AT for p in c["per_packing"])
        res["control"] = {"acts": hits, "packings": c["packings"], "fraction": hits / c["packings"]}
    return res


# ---------------------------------------------------------------- outputs
def _grains(r):
    g = r["grains"]
    return str(g[0]) if len(g) == 1 else "/".join(map(str, g))


def _fmt_fraction(e):
    return "-" if e is None or not e["packings"] else f"{e['fraction']:.0%} ({e['acts']}/{e['packings']})"


def table_md(results):
    head = ("| size (grains, scale) | runs | wall s per run (min-max) | 200 runs (h) | packing s.d. loading / wetting / hold"
            " | " + " | ".join(f"{k} acts" for k in EFFECTS) + f" | control: {CONTROL[0]} on {CONTROL[1]}"
            " | two packings' base runs: loading / wetting / hold |")
    lines = [head, "|" + "---|" * (7 + len(EFFECTS))]
    for r in results:
        s, g = r["seconds_per_run"], r["group_sd"]
        lines.append(f"| {_grains(r)}, {r['scale']:g} | {r['runs']} | {s['mean']:.0f} ({s['min']:.0f}-{s['max']:.0f}) | "
                     f"{DIAGNOSIS_RUNS * s['mean'] / 3600:.1f} | {g['loading']:.1e} / {g['wetting']:.1e} / {g['hold']:.1e} | "
                     + " | ".join(_fmt_fraction(r["effects"].get(k)) for k in EFFECTS) + " | "
                     + _fmt_fraction(r.get("control")) + " | "
                     + " / ".join(f"{r['different_packings'][g]['fraction']:.0%}" for g in GROUPS)
                     + f" ({r['different_packings']['loading']['pairs']} pairs) |")
    return "\n".join(lines) + "\n"


def write_md(path, results, a):
    text = (f"# Diagnosis size: {TEST}, packing spread and effect detection by specimen size\n\n"
            f"Written by scripts/bench/diagnosis_size.py. Effects: "
            + ", ".join(f"{k} {n}={v:g}" for k, (n, v) in EFFECTS.items())
            + f". An effect acts in a packing when its largest paired |shift| / sqrt(packing variance + 2 x "
              f"({LAB_SIGMA:g})^2) over its increments ({'; '.join(f'{k}: ' + ' + '.join(g) for k, g in EFFECT_GROUPS.items())}) "
              f"exceeds {ACTS_AT:g}. Loading s.d.: root mean square of the 14 loading increments' s.d. "
              f"Step cap of new runs: {a.max_stage_steps} per stage.\n\n" + table_md(results) + "\n")
    for r in results:
        text += (f"- scale {r['scale']:g}: {r['source']}; seeds {r['seeds']}; {r['failed']} failed runs, "
                 f"{r['unconverged_stages']} unconverged stages over all runs, {r['stage_ends_off_target']} of "
                 f"{r['stage_ends']} ends of stages 1-{STAGES} over 5 % off their target stress (seating: {r['seating_unconverged']} "
                 f"of {r['runs']}; base runs' seating sigma_v "
                 + ", ".join(f"{x:.0f}" for x in r["seating_sigma_kPa_base"]) + " kPa, target 5)")
        if "estimated_at_cap" in r["seconds_per_run"]:
            text += (f"; {r['stages_over_cap']} stages took more than {a.max_stage_steps} steps; at that cap a run "
                     f"would take about {r['seconds_per_run']['estimated_at_cap']:.0f} s (run_seconds x capped "
                     f"steps / steps), 200 runs {DIAGNOSIS_RUNS * r['seconds_per_run']['estimated_at_cap'] / 3600:.1f} h")
        text += "\n"
    with open(path, "w") as f:
        f.write(text)


def write_figure(path, results):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.8))
    x = [r["grains"][0] for r in results]
    for g, mark in (("loading", "s:"), ("wetting", "o-"), ("hold", "^-")):
        y = [r["group_sd"][g] for r in results]
        pts = [(xi, yi) for xi, yi in zip(x, y) if yi > 0]
        ax1.plot([p[0] for p in pts], [p[1] for p in pts], mark, label=f"{g}" + (" (r.m.s. of 14)" if g == "loading" else ""))
    ax1.axhline(LAB_SIGMA, color="grey", ls="--", lw=1, label="lab strain uncertainty 1e-4")
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.set_xlabel("grains")
    ax1.set_ylabel("packing s.d. of the strain increment")
    ax1.set_title(f"{TEST}: spread over specimen seeds")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3, which="both")
    for i, k in enumerate(EFFECTS):
        pts = [(r["grains"][0], r["effects"][k]["fraction"], r["effects"][k]["packings"]) for r in results
               if k in r["effects"] and r["effects"][k]["packings"]]
        if not pts:
            continue
        dx = 1 + 0.03 * (i - 2)  # a small offset so that equal fractions stay visible
        ax2.plot([p[0] * dx for p in pts], [p[1] for p in pts], "o-",
                 label=f"{k} {EFFECTS[k][0]}={EFFECTS[k][1]:g} ({'/'.join(str(p[2]) for p in pts)} packings)")
    ref = [(r["grains"][0], r["different_packings"]["loading"]["fraction"]) for r in results]
    ax2.plot([p[0] for p in ref], [p[1] for p in ref], "k--", lw=1, label="reference: two packings' base runs, loading")
    ctl = [(r["grains"][0], r["control"]["fraction"]) for r in results if r.get("control")]
    ax2.plot([p[0] for p in ctl], [p[1] for p in ctl], ":", color="grey", lw=1.5,
             label=f"control: {CONTROL[0]} on {CONTROL[1]} (RH 0.75)")
    ax2.set_xscale("log")
    ax2.set_ylim(-0.05, 1.05)
    ax2.axhline(0.5, color="grey", ls="--", lw=1)
    ax2.set_xlabel("grains")
    ax2.set_ylabel("fraction of packings where the effect acts")
    ax2.set_title("effect acts: paired shift > 2 x detection noise")
    ax2.legend(fontsize=7)
    ax2.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv):
    try:
        a = parse_args(argv)
    except UsageError as e:
        print(f"diagnosis_size: {e}", file=sys.stderr)
        return 2
    os.makedirs(a.out, exist_ok=True)

    def log(m):
        print(f"diagnosis_size: {m}", flush=True)

    t0 = time.time()
    results, batches = [], {}
    try:
        for scale, n, effects in zip(a.sizes, a.seeds_per_size, a.effects_per_size):
            seeds = list(range(a.first_seed, a.first_seed + n))
            runs, batches[f"{scale:g}"] = run_new_size(scale, seeds, effects, a, log)
            results.append(analyse(scale, seeds, runs, f"new runs under {a.out}/scale{scale:g} (max {a.max_stage_steps} "
                                                        "steps per stage)"))
        for scale in a.existing:
            seeds, runs = read_existing_size(scale, a, log)
            res = analyse(scale, seeds, runs, f"finished runs of {a.existing_base} and {a.existing_effects}",
                          none_is_failure=False)
            res["code_versions"] = sorted({r["code_version"] for v in runs.values() for r in v if r})
            results.append(res)
    except (OSError, ValueError, RuntimeError, KeyError) as e:
        print(f"diagnosis_size: {type(e).__name__}: {e}", file=sys.stderr)
        return 1
    results.sort(key=lambda r: r["scale"])
    doc = {"test": TEST, "effects": {k: {"switch": n, "value": v, "increments": list(EFFECT_GROUPS[k])}
                                     for k, (n, v) in EFFECTS.items()},
           "control": {"effect": CONTROL[0], "increments": CONTROL[1]},
           "groups": GROUPS, "lab_sigma": LAB_SIGMA, "acts_at": ACTS_AT, "max_stage_steps": a.max_stage_steps,
           "command": "/usr/bin/python3 scripts/bench/diagnosis_size.py " + " ".join(argv),
           "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "batches": batches, "sizes": results}
    with open(os.path.join(a.out, "size.json"), "w") as f:
        json.dump(doc, f, indent=1)
    write_md(os.path.join(a.out, "size.md"), results, a)
    write_figure(os.path.join(a.out, "size.png"), results)
    log(f"{sum(r['runs'] for r in results)} runs over {len(results)} sizes; {time.time() - t0:.0f} s; "
        f"wrote {a.out}/size.json, size.md, size.png")
    print(table_md(results), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
