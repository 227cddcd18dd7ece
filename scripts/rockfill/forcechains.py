"""Force-chain snapshots (SPEC 7): contacts with forces as CSV and VTK PolyData, a picture like
the study's Figure 4 (line width proportional to normal force), and strong-network statistics.

Strong network and chains (documented criterion): a contact is *strong* when its normal force
exceeds the mean normal force of all touching contacts (Radjai et al. 1998). A *chain* is a
connected component of the graph whose nodes are disks and whose edges are strong contacts
(bonded pairs included, with their bond force added). Chain length = number of contacts in it.
"""
import io
import os

import numpy as np

from .atomic import atomic_write_bytes, atomic_write_text

CSV_COLUMNS = ("a", "b", "xa", "ya", "xb", "yb", "fn", "fs", "bonded")


def snapshot(S):
    """Touching disk-disk contacts of the scene, with the force of any intact bond of the same
    pair added (compression positive); returns a dict of arrays (CSV_COLUMNS)."""
    c = S.contacts()
    xy = S.diskPositions()
    b = S.bonds()
    key = c["a"] * (S.nDisks + 1) + c["b"]
    fn, fs = c["fn"].copy(), c["fs"].copy()
    bonded = np.zeros(len(key), dtype=np.int64)
    if len(b["a"]):
        live = b["intact"] == 1
        bkey = b["a"][live] * (S.nDisks + 1) + b["b"][live]
        pos = {k: i for i, k in enumerate(key)}
        extra_a, extra_b, extra_fn, extra_fs = [], [], [], []
        for k, bfn, bfs, ba, bb in zip(bkey, b["fn"][live], b["fs"][live], b["a"][live], b["b"][live]):
            i = pos.get(k)
            if i is None:  # a bond across a gap: a line of its own
                extra_a.append(ba)
                extra_b.append(bb)
                extra_fn.append(bfn)
                extra_fs.append(bfs)
            else:
                fn[i] += bfn
                fs[i] += bfs
                bonded[i] = 1
        if extra_a:
            c_a = np.concatenate([c["a"], extra_a]).astype(np.int64)
            c_b = np.concatenate([c["b"], extra_b]).astype(np.int64)
            fn = np.concatenate([fn, extra_fn])
            fs = np.concatenate([fs, extra_fs])
            bonded = np.concatenate([bonded, np.ones(len(extra_a), dtype=np.int64)])
        else:
            c_a, c_b = c["a"], c["b"]
    else:
        c_a, c_b = c["a"], c["b"]
    return {"a": c_a, "b": c_b, "xa": xy[c_a, 0], "ya": xy[c_a, 1], "xb": xy[c_b, 0], "yb": xy[c_b, 1],
            "fn": fn, "fs": fs, "bonded": bonded}


def write_csv(snap, path):
    lines = [",".join(CSV_COLUMNS)]
    for row in zip(*(snap[k] for k in CSV_COLUMNS)):
        lines.append(",".join(str(int(v)) if k in ("a", "b", "bonded") else f"{v:.9g}" for k, v in zip(CSV_COLUMNS, row)))
    atomic_write_text(path, "\n".join(lines) + "\n")


def write_vtp(snap, disk_xy, disk_r, path):
    """VTK XML PolyData (ASCII): points = all disk centres (point data radius), lines = contacts
    (cell data fn, fs, bonded). Opens in ParaView."""
    n, m = len(disk_xy), len(snap["a"])
    out = io.StringIO()
    out.write('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">\n<PolyData>\n')
    out.write(f'<Piece NumberOfPoints="{n}" NumberOfVerts="0" NumberOfLines="{m}" NumberOfStrips="0" NumberOfPolys="0">\n')
    out.write('<PointData Scalars="radius"><DataArray type="Float64" Name="radius" format="ascii">\n')
    out.write(" ".join(f"{v:.9g}" for v in disk_r) + "\n</DataArray></PointData>\n")
    out.write('<CellData Scalars="fn">\n')
    for name, fmt in (("fn", "Float64"), ("fs", "Float64"), ("bonded", "Int32")):
        out.write(f'<DataArray type="{fmt}" Name="{name}" format="ascii">\n')
        out.write(" ".join(f"{v:.9g}" if fmt == "Float64" else str(int(v)) for v in snap[name]) + "\n</DataArray>\n")
    out.write('</CellData>\n<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">\n')
    out.write("\n".join(f"{x:.9g} {y:.9g} 0" for x, y in disk_xy) + "\n</DataArray></Points>\n")
    out.write('<Lines><DataArray type="Int64" Name="connectivity" format="ascii">\n')
    out.write(" ".join(f"{a} {b}" for a, b in zip(snap["a"], snap["b"])) + "\n</DataArray>\n")
    out.write('<DataArray type="Int64" Name="offsets" format="ascii">\n')
    out.write(" ".join(str(2 * (i + 1)) for i in range(m)) + "\n</DataArray></Lines>\n")
    out.write("</Piece>\n</PolyData>\n</VTKFile>\n")
    atomic_write_text(path, out.getvalue())


def strong_network(snap):
    """Share of strong contacts, chains (connected components of strong contacts) and the share
    of strong contacts within 30 degrees of the vertical (the loading direction)."""
    fn = snap["fn"]
    touching = fn > 0
    n = int(touching.sum())
    if n == 0:
        return {"contacts": 0, "strong_share": 0.0, "chains": 0, "mean_chain": 0.0, "max_chain": 0, "vertical_share": 0.0}
    mean = fn[touching].mean()
    strong = fn > mean
    a, b = snap["a"][strong], snap["b"][strong]
    parent = {}

    def find(x):
        parent.setdefault(x, x)
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for u, v in zip(a, b):
        ru, rv = find(int(u)), find(int(v))
        if ru != rv:
            parent[ru] = rv
    sizes = {}
    for u in a:
        r = find(int(u))
        sizes[r] = sizes.get(r, 0) + 1
    dx = snap["xb"][strong] - snap["xa"][strong]
    dy = snap["yb"][strong] - snap["ya"][strong]
    vertical = np.abs(dy) >= np.cos(np.radians(30)) * np.hypot(dx, dy)
    lengths = np.array(list(sizes.values()))
    return {"contacts": n, "strong_share": float(strong.sum() / n), "chains": int(len(lengths)),
            "mean_chain": float(lengths.mean()), "max_chain": int(lengths.max()),
            "vertical_share": float(vertical.mean()) if strong.any() else 0.0}


def plot(snap, box, path, title=""):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection
    x0, x1, y0, y1 = box
    fig, ax = plt.subplots(figsize=(6, 6 * (y1 - y0) / (x1 - x0)))
    fn = np.clip(snap["fn"], 0, None)
    wmax = fn.max() if fn.size and fn.max() > 0 else 1.0
    seg = np.stack([np.column_stack([snap["xa"], snap["ya"]]), np.column_stack([snap["xb"], snap["yb"]])], axis=1)
    for mask, colour, label in ((snap["bonded"] == 0, "black", "contact"), (snap["bonded"] == 1, "tab:red", "bonded pair")):
        if mask.any():
            ax.add_collection(LineCollection(seg[mask], linewidths=0.2 + 4.0 * fn[mask] / wmax, colors=colour, label=label))
    ax.plot([x0, x1, x1, x0, x0], [y0, y0, y1, y1, y0], color="0.5", lw=1)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_title(title or "force chains (line width ∝ normal force)")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_xticks([])
    ax.set_yticks([])
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def write_all(S, outdir, name, box, title=""):
    """CSV, VTP and PNG of the scene's force network; returns the strong-network statistics."""
    os.makedirs(outdir, exist_ok=True)
    snap = snapshot(S)
    write_csv(snap, os.path.join(outdir, name + ".csv"))
    write_vtp(snap, S.diskPositions(), S.diskRadii(), os.path.join(outdir, name + ".vtp"))
    plot(snap, box, os.path.join(outdir, name + ".png"), title)
    return strong_network(snap)
