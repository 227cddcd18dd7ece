#!/usr/bin/python3
"""Oedometer benchmark: our preparation and test against their targets, and stock YADE on the same
specimen, in one run of this script; everything goes to OUT/bench.json.

    /usr/bin/python3 scripts/bench/bench_oedometer.py [--scale 1] [--seed 1] [--out out/bench_oedometer]
        [--test DU50.1] [--threads 1] [--max-stage-steps N] [--yade-stages K] [--specimen FILE]
        [--no-full] [--no-yade] [--all-tests]

1. Our preparation of the specimen from nothing: built into a fresh cache folder OUT/specimens
   (emptied first, never the shared out/specimens), with the test's own preparation bond
   stiffness, as scripts/oedometer.py builds it. Timed.
2. Our full test (default DU50.1) on it. Timed; the sum is printed against the target
   'preparation + DU50.1 under 5 minutes' (a target at the study's scale, --scale 1).
3. Stock YADE (yade-double -j1, scripts/yade_reference.py --bond-plus-contact) on the same
   specimen file, and our engine on the same protocol, each timed; prints the ratio of wall
   times and of time per step. A full YADE run at study scale takes hours: --yade-stages K
   runs the seating and the first K stages only, in both engines (our full run of 2. is kept).
4. --all-tests: DU50.1, DU50.2 and DU50.3, each with its own specimen built from nothing
   (its own fresh cache folder under OUT/all_tests), timed, the total printed against the target
   'the three tests under 15 minutes'. With --test DU50.1 the DU50.1 of 1. and 2. counts as the
   first (the same computation).

--specimen FILE skips 1. (a given specimen; no preparation time). --no-full skips 2., --no-yade 3.
Our engine runs on --threads threads in every part, YADE on one.
"""
import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))

import rockfill as rf
from rockfill.protocol import oedometer
from rockfill.inputs import params
from rockfill.common import atomic, manifest
from rockfill.specimen import builder
from rockfill.specimen.cache import preparation_bond_stiffness, specimen_for

TARGET_ONE_S = 300.0     # preparation + DU50.1 under 5 minutes (study scale)
TARGET_ALL_S = 900.0     # DU50.1, DU50.2, DU50.3, each with its own preparation, under 15 minutes
STUDY_TESTS = ("DU50.1", "DU50.2", "DU50.3")


def machine():
    cpu = platform.processor() or ""
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), cpu)
    except OSError:
        pass
    try:
        load = os.getloadavg()
    except OSError:
        load = None
    return {"uname": " ".join(os.uname()), "cpu": cpu, "nproc": os.cpu_count(), "load_average_at_start": load,
            "python": sys.version.split()[0]}


def prepare(p, scale, seed, test, folder, log):
    """Our specimen for `test` built from nothing in `folder` (emptied first): (spec, path, seconds)."""
    if os.path.isdir(folder):
        shutil.rmtree(folder)
    os.makedirs(folder)
    t0 = time.perf_counter()
    spec, path = specimen_for(p, scale, seed, folder, log, bond_stiffness=preparation_bond_stiffness(p, test))
    return spec, path, time.perf_counter() - t0


def ours(spec, spath, p, protocol, out, max_stage_steps):
    """Our run of the protocol: (seconds, steps, rows)."""
    t0 = time.perf_counter()
    rows = oedometer.run(spec, p, protocol, out, max_stage_steps=max_stage_steps, specimen_path=spath, progress=True,
                         log=print)
    return time.perf_counter() - t0, int(sum(r["steps"] for r in rows)), rows


def yade(spath, protocol_path, out, max_stage_steps):
    """The stock-YADE reference run: (wall seconds of the process, steps, its manifest)."""
    t0 = time.perf_counter()
    r = subprocess.run(["yade-double", "-n", "-j1", "-x", os.path.join(os.path.dirname(HERE), "yade_reference.py"),
                        "--specimen", spath, "--test", protocol_path, "--out", out, "--overwrite",
                        "--bond-plus-contact", "--max-stage-steps", str(max_stage_steps)],
                       capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if r.returncode != 0:
        print(r.stdout[-3000:], r.stderr[-3000:])
        raise SystemExit(f"bench_oedometer: the stock-YADE run failed (exit {r.returncode})")
    yc = oedometer.read_curve(os.path.join(out, "curve.csv"))
    with open(os.path.join(out, "manifest.json")) as f:
        man = json.load(f)
    return seconds, int(yc["steps"].sum()), man


def stage_summary(rows):
    return [{"stage": int(r["stage"]), "phase": r["phase"], "steps": int(r["steps"]), "converged": int(r["converged"])}
            for r in rows]


def verdict(seconds, target, scale):
    met = "met" if seconds < target else "NOT met"
    return met + ("" if scale == 1 else f" (the target is for the study's scale; this run is at scale {scale:g})")


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0], epilog="\n".join(__doc__.split("\n")[1:]),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--test", default="DU50.1")
    ap.add_argument("--threads", type=int, default=1, help="threads of our engine (YADE runs -j1)")
    ap.add_argument("--max-stage-steps", type=int, default=2_000_000)
    ap.add_argument("--out", default="out/bench_oedometer")
    ap.add_argument("--specimen", default=None, help="a saved specimen (skips the timed preparation)")
    ap.add_argument("--yade-stages", type=int, default=None, help="YADE runs the seating and the first K stages only")
    ap.add_argument("--no-yade", action="store_true", help="skip the stock-YADE comparison")
    ap.add_argument("--no-full", action="store_true",
                    help="skip our full run (with --yade-stages: time only the shortened protocol, both engines)")
    ap.add_argument("--all-tests", action="store_true",
                    help="also DU50.1, DU50.2, DU50.3, each with its own specimen from nothing (target 15 minutes)")
    a = ap.parse_args(argv)
    if not a.scale > 0:
        ap.error(f"--scale = {a.scale}: must be > 0")
    if a.threads < 1 or a.max_stage_steps < 1:
        ap.error("--threads and --max-stage-steps must be >= 1")
    if a.yade_stages is not None and a.yade_stages < 1:
        ap.error(f"--yade-stages = {a.yade_stages}: must be >= 1")
    if a.no_full and (a.yade_stages is None or a.no_yade):
        ap.error("--no-full needs --yade-stages K (and YADE): it skips our full run only")
    if not a.no_yade and shutil.which("yade-double") is None:
        ap.error("yade-double (stock YADE) is not installed: pass --no-yade")
    p = params.load_study()
    protocol = params.load_protocol(a.test)
    rf.setNumThreads(a.threads)
    spec = builder.load(a.specimen) if a.specimen else None
    scale = float(spec.header.get("scale", a.scale)) if spec else a.scale
    for name in [protocol["name"]] + (list(STUDY_TESTS) if a.all_tests else []):
        oedometer.check_quasi_static(p, scale, params.load_protocol(name))  # the rate guard, before any work
    os.makedirs(a.out, exist_ok=True)
    bench_path = os.path.join(a.out, "bench.json")
    t_start = time.perf_counter()
    res = {"format": "rockfill-bench-oedometer/1", "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
           "argv": sys.argv, "code_version": manifest.code_version(), "machine": machine(),
           "threads": {"rockfill": a.threads, "yade": 1}, "scale": scale, "seed": a.seed, "test": protocol["name"],
           "max_stage_steps": a.max_stage_steps,
           "targets": {"preparation_plus_test_s": TARGET_ONE_S, "three_tests_s": TARGET_ALL_S,
                       "note": "targets at the study's scale (--scale 1)"}}

    def save():
        res["bench_seconds"] = time.perf_counter() - t_start
        atomic.atomic_write_text(bench_path, json.dumps(res, indent=2) + "\n")

    # 1. preparation from nothing
    if spec is not None:
        spath = a.specimen
        res["preparation"] = {"timed": False, "specimen": os.path.abspath(spath)}
        print(f"specimen {spath} given: the preparation is not timed")
    else:
        spec, spath, prep_s = prepare(p, a.scale, a.seed, protocol["name"], os.path.join(a.out, "specimens"), print)
        res["preparation"] = {"timed": True, "seconds": prep_s, "steps": spec.header.get("preparation_steps"),
                              "specimen": os.path.abspath(spath)}
        print(f"preparation: {prep_s:.1f} s, {spec.header.get('preparation_steps')} steps ({a.threads} thread(s))")
    res["specimen"] = {"path": os.path.abspath(spath), "sha256": spec.digest(), "grains": spec.n_grains,
                       "clumps": spec.n_clumps, "disks": spec.n_disks, "bonds": spec.n_bonds,
                       "void_ratio": spec.void_ratio(), "envelope_void_ratio": spec.envelope_void_ratio()}
    save()

    # 2. our full test
    full = None
    if not a.no_full:
        s, n, rows = ours(spec, spath, p, protocol, os.path.join(a.out, "rockfill"), a.max_stage_steps)
        full = (s, n)
        res["rockfill_full"] = {"protocol": protocol["name"], "seconds": s, "steps": n, "steps_per_s": n / s,
                                "stages": stage_summary(rows), "all_converged": all(r["converged"] for r in rows)}
        print(f"rockfill: {protocol['name']} ({spec.n_disks} disks) in {s:.1f} s, {n} steps ({a.threads} thread(s))")
        if res["preparation"]["timed"]:
            tot = res["preparation"]["seconds"] + s
            res["preparation_plus_test"] = {"seconds": tot, "target_s": TARGET_ONE_S, "met": tot < TARGET_ONE_S}
            print(f"preparation + {protocol['name']}: {tot:.1f} s against the target 'preparation + DU50.1 under "
                  f"5 minutes' ({TARGET_ONE_S:.0f} s): {verdict(tot, TARGET_ONE_S, scale)}")
        save()

    # 3. stock YADE against our engine on the same (possibly shortened) protocol
    if not a.no_yade:
        short = protocol
        if a.yade_stages is not None and a.yade_stages < len(protocol["stages"]):
            short = dict(protocol, name=f"{protocol['name']}-first{a.yade_stages}",
                         stages=protocol["stages"][:a.yade_stages])
        ppath = os.path.join(a.out, "protocol.json")
        atomic.atomic_write_text(ppath, json.dumps(short, indent=1) + "\n")
        if short is protocol and full is not None:
            cmp_s, cmp_steps = full
        else:
            cmp_s, cmp_steps, _ = ours(spec, spath, p, params.load_protocol(ppath),
                                       os.path.join(a.out, "rockfill_short"), a.max_stage_steps)
            print(f"rockfill: {short['name']} in {cmp_s:.1f} s, {cmp_steps} steps")
        theirs, ysteps, yman = yade(spath, ppath, os.path.join(a.out, "yade"), a.max_stage_steps)
        ycurve = oedometer.read_curve(os.path.join(a.out, "yade", "curve.csv"))
        res["comparison"] = {
            "protocol": short["name"], "stages": len(short["stages"]),
            "rockfill_seconds": cmp_s, "rockfill_steps": cmp_steps,
            "yade_seconds": theirs, "yade_run_seconds": yman.get("run_seconds"), "yade_steps": ysteps,
            "yade_version": yman.get("yade", {}).get("yade_version"),
            "yade_stages": [{"stage": int(s), "steps": int(n), "converged": int(c)}
                            for s, n, c in zip(ycurve["stage"], ycurve["steps"], ycurve["converged"])],
            "ratio": theirs / cmp_s, "ratio_per_step": (theirs / ysteps) / (cmp_s / cmp_steps),
            "note": "wall times of the whole runs (scene build included; YADE's from the yade-double process, "
                    "start-up included; yade_run_seconds is its run_reference alone)"}
        c = res["comparison"]
        print(f"stock YADE: {short['name']} in {theirs:.1f} s, {ysteps} steps (1 thread)")
        print(f"ratio YADE / rockfill wall time on {short['name']}: {c['ratio']:.1f}x; per step: "
              f"{c['ratio_per_step']:.1f}x (rockfill on {a.threads} thread(s))")
        save()

    # 4. the three tests, each from nothing
    if a.all_tests:
        runs, total = {}, 0.0
        for name in STUDY_TESTS:
            if name == protocol["name"] and res["preparation"]["timed"] and full is not None:
                runs[name] = {"preparation_seconds": res["preparation"]["seconds"], "test_seconds": full[0],
                              "steps": full[1], "seconds": res["preparation"]["seconds"] + full[0],
                              "note": "the preparation and test of parts 1 and 2"}
            else:
                base = os.path.join(a.out, "all_tests", name)
                sp, pth, ps = prepare(p, scale, a.seed, name, os.path.join(base, "specimens"), print)
                ts, n, rows = ours(sp, pth, p, params.load_protocol(name), os.path.join(base, "run"), a.max_stage_steps)
                runs[name] = {"preparation_seconds": ps, "test_seconds": ts, "steps": n, "seconds": ps + ts,
                              "all_converged": all(r["converged"] for r in rows), "specimen": os.path.abspath(pth)}
            total += runs[name]["seconds"]
            print(f"{name}: preparation {runs[name]['preparation_seconds']:.1f} s + test "
                  f"{runs[name]['test_seconds']:.1f} s")
            res["all_tests"] = {"runs": runs, "seconds": total, "target_s": TARGET_ALL_S,
                                "met": total < TARGET_ALL_S if len(runs) == len(STUDY_TESTS) else None}
            save()
        print(f"DU50.1 + DU50.2 + DU50.3, each with its own preparation: {total:.1f} s against the target "
              f"'under 15 minutes' ({TARGET_ALL_S:.0f} s): {verdict(total, TARGET_ALL_S, scale)}")
    save()
    print(f"wrote {bench_path} ({res['bench_seconds']:.0f} s in all)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
