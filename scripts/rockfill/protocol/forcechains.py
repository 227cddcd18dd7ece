"""Force-chain snapshots: contacts with forces and the disks as CSV, the contacts as VTK PolyData,
a picture like the study's Figure 4 (the grains in grey, contact forces as lines of width
proportional to the normal force, over the whole specimen and over a detail of its top), and
strong-network statistics.

Strong network and chains (documented criterion): a contact is *strong* when its normal force
exceeds the mean normal force of all touching contacts (Radjai et al. 1998). A *chain* is a
connected component of the graph whose nodes are disks and whose edges are strong contacts
(bonded pairs included, with their bond force added). Chain length = number of contacts in it.
"""
import io
import os

import numpy as np

from rockfill.common import csv_table
from rockfill.common.atomic import atomic_write_text

CSV_COLUMNS = ("a", "b", "xa", "ya", "xb", "yb", "fn", "fs", "bonded")
DISK_COLUMNS = ("x", "y", "r", "clump", "grain")
INT_COLUMNS = frozenset(("a", "b", "bonded", "clump", "grain"))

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


def disks(S):
    """Every disk of the scene: centre, radius, clump (its body) and grain (-1: a body outside any
    grain); a dict of arrays (DISK_COLUMNS)."""
    xy, body = S.diskPositions(), S.diskBodies()
    return {"x": xy[:, 0], "y": xy[:, 1], "r": S.diskRadii(), "clump": body, "grain": S.bodyGrains()[body]}


def write_table(table, columns, path):
    """A dict of arrays as CSV: integer columns (INT_COLUMNS) as integers, the others to 9 digits."""
    csv_table.write_columns(path, table, columns, digits=9, int_columns=INT_COLUMNS)


def write_csv(snap, path):
    write_table(snap, CSV_COLUMNS, path)


def read_table(path):
    """A CSV written by write_table, back as a dict of numpy arrays (an empty table gives empty
    arrays)."""
    t = csv_table.read_table(path)
    return {k: np.asarray(t[k], dtype=np.int64 if k in INT_COLUMNS else float) for k in t.columns}


def read_snapshot(stem):
    """(contacts, disks) of a snapshot from its files STEM.csv and STEM_disks.csv."""
    return read_table(stem + ".csv"), read_table(stem + "_disks.csv")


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


# The grains in two light greys by grain id (neighbouring grains of different parity stand
# apart), a thin darker outline; contact categories drawn on top in this order.
GREYS = ("0.86", "0.72")
NO_GRAIN_GREY = "0.95"
OUTLINE = "0.4"
CATEGORIES = (("contact", "black", "contact"), ("bonded", "tab:red", "bonded pair"),
              ("tension", "tab:blue", "bond in tension (fn < 0)"))
TOP_SHARE = 0.4  # the top detail: a square at the top centre, this share of the width wide


def top_window(box, share=TOP_SHARE):
    """The detail of the top of the specimen: a square window at the top centre, `share` of the
    width wide (no higher than the specimen)."""
    x0, x1, y0, y1 = box
    w = share * (x1 - x0)
    h = min(w, y1 - y0)
    xc = 0.5 * (x0 + x1)
    return (xc - 0.5 * w, xc + 0.5 * w, y1 - h, y1)


def disk_envelope(dk):
    """The box the disks fill (the walls' positions to within the wall overlaps), for a snapshot
    read from files without its box."""
    x, y, r = dk["x"], dk["y"], dk["r"]
    return (float(np.min(x - r)), float(np.max(x + r)), float(np.min(y - r)), float(np.max(y + r)))


def _points_per_metre(ax, window):
    """Scale of `ax` once the equal aspect fits `window` into it (known before the figure draws)."""
    fig = ax.get_figure()
    pos = ax.get_position()
    w_in, h_in = fig.get_figwidth() * pos.width, fig.get_figheight() * pos.height
    x0, x1, y0, y1 = window
    return 72.0 / max((x1 - x0) / w_in, (y1 - y0) / h_in)


def category(snap):
    """The drawing category of each contact: 'tension' where fn < 0, else 'bonded' or 'contact'."""
    return np.where(snap["fn"] < 0, "tension", np.where(snap["bonded"] == 1, "bonded", "contact"))


def legend_handles(kinds=None):
    """Legend entries: the grains, then the contact categories in `kinds` (default all)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    return [Patch(facecolor=GREYS[0], edgecolor=OUTLINE, label="grain (sub-disks)")] + [
        Line2D([], [], color=colour, lw=2, label=label) for key, colour, label in CATEGORIES
        if kinds is None or key in kinds]


def draw(ax, snap, dk, box, window=None, mark=None, title=None, legend=True):
    """The one drawing of a snapshot, on `ax`: the disks of `dk` in grey, the contacts of `snap` as
    lines between disk centres, width proportional to |fn| (the largest force in `window` gets a
    line 0.7 of the median disk diameter wide), the box outline, and `mark` (a window drawn dashed,
    e.g. where the top detail is). window: the part to show (default the box). Returns that
    largest force. Line widths follow the axes' size at the call: lay the figure out first."""
    from matplotlib.collections import EllipseCollection, LineCollection
    from matplotlib.colors import to_rgba, to_rgba_array
    from matplotlib.patches import Rectangle
    win = tuple(box if window is None else window)
    x0, x1, y0, y1 = win
    ppm = _points_per_metre(ax, win)
    r = dk["r"]
    pad = 2 * float(r.max()) if r.size else 0.0
    inside = (dk["x"] + r >= x0) & (dk["x"] - r <= x1) & (dk["y"] + r >= y0) & (dk["y"] - r <= y1)
    diam_pt = 2 * float(np.median(r)) * ppm if r.size else 10.0
    if inside.any():
        face = to_rgba_array(GREYS)[dk["grain"][inside] % 2]
        face[dk["grain"][inside] < 0] = to_rgba(NO_GRAIN_GREY)
        d = 2 * r[inside]
        ax.add_collection(EllipseCollection(d, d, np.zeros_like(d), units="xy", offset_transform=ax.transData,
                                            offsets=np.column_stack([dk["x"][inside], dk["y"][inside]]),
                                            facecolors=face, edgecolors=OUTLINE,
                                            linewidths=float(np.clip(0.05 * diam_pt, 0.1, 0.8)), zorder=1))
    # Drawn: contacts with a disk centre near the window (a line may reach in); the largest force
    # of those with a centre inside sets the widths (a line reaching in from outside with a larger
    # force is drawn no wider).
    def near(x, y, pad):
        return (x >= x0 - pad) & (x <= x1 + pad) & (y >= y0 - pad) & (y <= y1 + pad)
    shown = near(snap["xa"], snap["ya"], pad) | near(snap["xb"], snap["yb"], pad)
    within = near(snap["xa"], snap["ya"], 0.0) | near(snap["xb"], snap["yb"], 0.0)
    fmag = np.abs(snap["fn"])
    fmax = float(fmag[within].max()) if within.any() else 0.0
    if fmax <= 0 and shown.any():  # no force inside: scale by the lines reaching in
        fmax = float(fmag[shown].max())
    widest = float(np.clip(0.7 * diam_pt, 0.5, 20.0))
    kind = category(snap)
    seg = np.stack([np.column_stack([snap["xa"], snap["ya"]]), np.column_stack([snap["xb"], snap["yb"]])], axis=1)
    drawn = []
    for z, (key, colour, _) in enumerate(CATEGORIES):
        m = shown & (kind == key) & (fmag > 0)
        if m.any():
            ax.add_collection(LineCollection(seg[m], linewidths=widest * np.minimum(fmag[m] / fmax, 1.0), colors=colour,
                                             capstyle="round", zorder=2 + z))
            drawn.append(key)
    ax.add_patch(Rectangle((box[0], box[2]), box[1] - box[0], box[3] - box[2], fill=False, ec="0.2", lw=1.2,
                           zorder=6))
    if mark is not None:
        ax.add_patch(Rectangle((mark[0], mark[2]), mark[1] - mark[0], mark[3] - mark[2], fill=False, ec="tab:orange",
                               lw=1.2, ls="--", zorder=7))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title is not None:
        ax.set_title(title, fontsize=9)
    if legend:
        handles = legend_handles(drawn)
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, 0.0), ncol=len(handles), fontsize=7,
                  frameon=False, handlelength=1.5, columnspacing=1.0,
                  title=f"line width ∝ |fn|; widest {fmax:.3g} N" if fmax > 0 else "no contact force",
                  title_fontsize=7)
    return fmax


def plot(snap, dk, box, path, title="", window=None, width_in=7.0, dpi=150):
    """A snapshot drawn (draw) into a PNG of its own; window: the part shown (default the box, with
    the top detail marked)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rockfill.common.atomic import atomic_savefig
    win = tuple(box if window is None else window)
    fig, ax = plt.subplots(figsize=(width_in, width_in * (win[3] - win[2]) / (win[1] - win[0])))
    draw(ax, snap, dk, box, window=win, mark=top_window(box) if window is None else None,
         title=title or "force chains (line width ∝ normal force)")
    atomic_savefig(fig, path, dpi=dpi, bbox_inches="tight")
    plt.close(fig)


def plot_files(stem, box=None, title=""):
    """STEM.png (the whole specimen) and STEM_top.png (the top detail, top_window) from the files
    STEM.csv and STEM_disks.csv alone; box: the walls (default the disks' envelope). The run's
    own pictures are drawn this way. Returns the two paths."""
    snap, dk = read_snapshot(stem)
    box = disk_envelope(dk) if box is None else tuple(box)
    plot(snap, dk, box, stem + ".png", title)
    plot(snap, dk, box, stem + "_top.png", (title + ": " if title else "") + "top detail", window=top_window(box))
    return stem + ".png", stem + "_top.png"


def write_all(S, outdir: str, name: str, box: tuple, title: str = "") -> dict:
    """The snapshot files of our engine's scene (write_snapshot); returns the strong-network
    statistics."""
    return write_snapshot(snapshot(S), disks(S), outdir, name, box, title)


def write_snapshot(snap: dict, dk: dict, outdir: str, name: str, box: tuple, title: str = "") -> dict:
    """Contacts CSV, disks CSV, VTP and the two PNGs (drawn from the CSVs) of a force network
    (snap: CSV_COLUMNS, dk: DISK_COLUMNS, from either engine); returns the strong-network
    statistics."""
    os.makedirs(outdir, exist_ok=True)
    stem = os.path.join(outdir, name)
    write_csv(snap, stem + ".csv")
    write_table(dk, DISK_COLUMNS, stem + "_disks.csv")
    write_vtp(snap, np.column_stack([dk["x"], dk["y"]]), dk["r"], stem + ".vtp")
    plot_files(stem, box, title)
    return strong_network(snap)
