#!/usr/bin/python3
"""The main job (until the oedometer lands): confined compression of a random disk packing.

    /usr/bin/python3 scripts/compress.py [--n 2000] [--seed 0] [--out out/compress] [--overwrite]
    yade-double -n -x scripts/compress.py [same options]

Writes curve.csv (top-wall stress against vertical strain), compress.png and manifest.json
(parameters, seed, code version) into the output folder.
"""
import argparse
import os
import sys


import numpy as np

import rockfill as rf
from rockfill.engines import rockfill_case_runner, case_format
from rockfill.common import atomic, manifest, progress


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n", type=int, default=2000, help="number of disks (default 2000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--strain", type=float, default=0.02, help="vertical strain applied by the top wall")
    p.add_argument("--steps", type=int, default=100000)
    p.add_argument("--threads", type=int, default=rf.numThreads())
    p.add_argument("--out", default="out/compress")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output folder's files")
    a = p.parse_args(argv)
    if a.n < 10:
        p.error(f"--n = {a.n}: must be >= 10")
    if not (0 < a.strain < 0.2):
        p.error(f"--strain = {a.strain}: allowed range is (0, 0.2)")
    if os.path.exists(os.path.join(a.out, "manifest.json")) and not a.overwrite:
        p.error(f"output folder {a.out} already holds a run; pass --overwrite or choose another --out")
    rf.setNumThreads(a.threads)

    case = case_format.confined_compression(n=a.n, seed=a.seed, strain=a.strain, steps=a.steps, record_every=a.steps // 200)
    S, _, _ = rockfill_case_runner.build_scene(case)
    left, right, bottom, top = range(4)
    height0 = S.wallPoint(top)[1] - S.wallPoint(bottom)[1]
    width = S.wallPoint(right)[0] - S.wallPoint(left)[0]
    rows = []
    bar = progress.Progress(a.steps, "compress", force=True)
    every = case["record_every"]
    while S.iter < a.steps:
        S.run(min(every, a.steps - S.iter))
        h = S.wallPoint(top)[1] - S.wallPoint(bottom)[1]
        stress = S.wallForce(top)[1] / width  # disks push the top wall up; per (length x unit thickness)
        rows.append((S.iter, S.time, (height0 - h) / height0, stress, len(S.contacts()["a"])))
        bar.update(S.iter, f"strain {rows[-1][2]:.4f} stress {stress / 1e3:8.1f} kPa")
    bar.close()

    data = np.array(rows)
    header = "step,time_s,strain,stress_Pa,contacts"
    csv = header + "\n" + "\n".join(",".join(f"{v:.10g}" for v in r) for r in data) + "\n"
    atomic.atomic_write_text(os.path.join(a.out, "curve.csv"), csv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(data[:, 2] * 100, data[:, 3] / 1e3, "-")
    ax.set_xlabel("vertical strain [%]")
    ax.set_ylabel("top-wall stress [kPa]")
    ax.set_title(f"Confined compression, {a.n} disks, seed {a.seed}")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    atomic.atomic_savefig(fig, os.path.join(a.out, "compress.png"), dpi=120)
    manifest.write_manifest(a.out, {"n": a.n, "strain": a.strain, "steps": a.steps, "threads": a.threads}, a.seed)
    print(f"compress: {a.n} disks, final stress {data[-1, 3] / 1e3:.1f} kPa at strain {data[-1, 2]:.4f}; "
          f"wrote {a.out}/curve.csv, {a.out}/compress.png, {a.out}/manifest.json")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
