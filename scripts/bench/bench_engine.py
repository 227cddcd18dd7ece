#!/usr/bin/python3
"""Engine benchmark: our engine against stock YADE on the same dense clumped specimen, in one run.

    /usr/bin/python3 scripts/bench/bench_engine.py [--clumps 1500] [--steps 2000] [--out out/bench]
        [--no-yade] [--no-scaling]

1. Builds ~6000 disks in ~1500 clumps of 4 hex sub-disks in a 0.5 m box (cases.clumped_specimen),
   packs it densely with our engine (prepare.py) and saves it as a case.
2. Times that case with our engine (1 and 2 threads) and with stock YADE (yade-double -j1,
   scripts/bench/yade_bench.py: spheres with blockedDOFs='zXY', FrictMat, the same stiffnesses,
   friction, damping, walls and dt), and prints steps/s, disk-steps/s and the ratio.
3. Cost per disk-step of our engine at about 1k, 10k and 100k disks (specimens deposited under
   gravity the same way).
Writes bench.json (and the specimen) to --out.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))

import rockfill as rf
from rockfill.engines import rockfill_case_runner, case_format
from rockfill.common import atomic, manifest

import prepare


def time_ours(case, steps, threads, warmup=200, repeats=3):
    rf.setNumThreads(threads)
    S, _, _ = rockfill_case_runner.build_scene(case)
    S.run(warmup)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        S.run(steps)
        best = min(best, time.perf_counter() - t0)
    return {"steps_per_s": steps / best, "disk_steps_per_s": steps * S.nDisks / best, "n_disks": S.nDisks,
            "n_bodies": S.nBodies, "touching_contacts": int(len(S.contacts()["a"])), "threads": threads}


def bonded_case(case, grain_cell=0.03, tolerance=0.05, bond_kn=5e8):
    """The dense case with grains (clumps whose centroids share a cell of `grain_cell` m) and
    a bond between every touching pair of disks of different clumps of one grain; bonds are
    unbreakable (the benchmark times the law, not breakage) and carry moments in both engines."""
    S, disk_of_input, _ = rockfill_case_runner.build_scene(case, bonded_material=True)
    cell = np.floor(S.bodyPositions() / grain_cell).astype(np.int64)
    S.setGrains((cell[:, 1] * (int(cell[:, 0].max()) + 1) + cell[:, 0]).astype(float))
    S.bondGrains(tolerance)
    b = S.bonds()
    input_of_disk = np.empty_like(disk_of_input)
    input_of_disk[disk_of_input] = np.arange(disk_of_input.size)
    out = dict(case)
    out["bonds"] = {"pairs": np.column_stack([input_of_disk[b["a"]], input_of_disk[b["b"]]]).tolist(),
                    "kn": bond_kn, "ks": bond_kn, "normal_strength": 1e12, "shear_strength": 1e12, "moment": True}
    return out


def time_yade(case_path, steps):
    exe = "yade-double"
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "yade.json")
        cmd = [exe, "-n", "-j1", "-x", os.path.join(HERE, "yade_bench.py"), "--case", case_path,
               "--steps", str(steps), "--out", out]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
        if r.returncode != 0 or not os.path.exists(out):
            raise RuntimeError(f"stock YADE benchmark failed ({r.returncode}):\n{r.stdout[-2000:]}\n{r.stderr[-2000:]}")
        with open(out) as f:
            return json.load(f)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--clumps", type=int, default=1500)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="out/bench")
    p.add_argument("--no-yade", action="store_true")
    p.add_argument("--no-scaling", action="store_true")
    a = p.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    res = {"machine": {"nproc": os.cpu_count(), "uname": " ".join(os.uname())}, "code_version": manifest.code_version()}

    print(f"preparing a dense specimen of {a.clumps} clumps ...", flush=True)
    case = prepare.dense_case(n_clumps=a.clumps, seed=a.seed, bench_steps=a.steps)
    case_path = os.path.join(a.out, "specimen_case.json")
    case_format.save_case(case, case_path)

    ours1 = time_ours(case, a.steps, 1)
    ours2 = time_ours(case, a.steps, 2)
    res["ours_1thread"], res["ours_2threads"] = ours1, ours2
    print(f"rockfill, 1 thread : {ours1['steps_per_s']:9.1f} steps/s  {ours1['disk_steps_per_s'] / 1e6:7.2f} M disk-steps/s"
          f"  ({ours1['n_disks']} disks, {ours1['n_bodies']} bodies, {ours1['touching_contacts']} contacts)")
    print(f"rockfill, 2 threads: {ours2['steps_per_s']:9.1f} steps/s  speed-up {ours2['steps_per_s'] / ours1['steps_per_s']:.2f}x")
    if not a.no_yade:
        y = time_yade(case_path, a.steps)
        res["yade_1thread"] = y
        ratio = ours1["steps_per_s"] / y["steps_per_s"]
        res["ratio_ours_over_yade_1thread"] = ratio
        print(f"stock YADE, 1 thread: {y['steps_per_s']:9.1f} steps/s  {y['disk_steps_per_s'] / 1e6:7.2f} M disk-steps/s"
              f"  ({y.get('n_interactions', '?')} interactions)")
        print(f"ratio rockfill / YADE (1 thread each, same specimen, same run): {ratio:.1f}x")

    print("bonded specimen: grains and bonds ...", flush=True)
    bcase = bonded_case(case)
    bcase_path = os.path.join(a.out, "bonded_case.json")
    case_format.save_case(bcase, bcase_path)
    b1 = time_ours(bcase, a.steps, 1)
    b2 = time_ours(bcase, a.steps, 2)
    b1["bonds"] = len(bcase["bonds"]["pairs"])
    res["bonded_ours_1thread"], res["bonded_ours_2threads"] = b1, b2
    print(f"bonded, rockfill 1 thread : {b1['steps_per_s']:9.1f} steps/s ({b1['bonds']} bonds)")
    print(f"bonded, rockfill 2 threads: {b2['steps_per_s']:9.1f} steps/s  speed-up {b2['steps_per_s'] / b1['steps_per_s']:.2f}x")
    if not a.no_yade:
        yb = time_yade(bcase_path, a.steps)
        res["bonded_yade_1thread"] = yb
        res["bonded_ratio_ours_over_yade_1thread"] = b1["steps_per_s"] / yb["steps_per_s"]
        print(f"bonded, stock YADE (CohFrictMat, moments on), 1 thread: {yb['steps_per_s']:9.1f} steps/s")
        print(f"bonded ratio rockfill / YADE (1 thread each, same specimen, same run): "
              f"{res['bonded_ratio_ours_over_yade_1thread']:.1f}x")

    if not a.no_scaling:
        res["scaling"] = []
        for n_disks in (1000, 10000, 100000):
            scale = n_disks / (4.0 * a.clumps)
            c = prepare.deposited_case(n_clumps=a.clumps, scale=scale, seed=a.seed, bench_steps=500)
            t = time_ours(c, 500, 1, warmup=50, repeats=2)
            ns = 1e9 / t["disk_steps_per_s"]
            res["scaling"].append({"n_disks": t["n_disks"], "ns_per_disk_step": ns, "steps_per_s": t["steps_per_s"],
                                   "touching_contacts": t["touching_contacts"]})
            print(f"scaling: {t['n_disks']:7d} disks  {ns:6.1f} ns per disk-step (1 thread)", flush=True)
        s = res["scaling"]
        res["cost_ratio_100k_over_1k"] = s[-1]["ns_per_disk_step"] / s[0]["ns_per_disk_step"]
        print(f"cost per disk-step, 100k / 1k: {res['cost_ratio_100k_over_1k']:.2f}")
    atomic.atomic_write_text(os.path.join(a.out, "bench.json"), json.dumps(res, indent=2) + "\n")
    print(f"wrote {a.out}/bench.json")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
