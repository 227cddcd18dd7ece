"""Force-chain snapshots drawn over the grains: the disks file, the two pictures, and the redraw
from the files alone (a hand-built scene of a few bonded grains: no specimen generation)."""
import os

import numpy as np
import pytest

import rockfill as rf
from rockfill.protocol import forcechains

R = 0.005  # sub-disk radius


def grains_scene(nx=4, ny=3):
    """nx x ny grains of 7 disks (a centre and a ring of 6), each disk a clump of its own, bonded
    within the grain, packed 1 % closer than touching inside a tight box so that the contacts
    between grains and with the walls carry force."""
    S = rf.Scene()
    m = S.addMaterial(rf.BondedClumpMat(density=2000, kn=1e7, ks=1e7, mu=0.5, bondKn=1e8, bondKs=1e8,
                                        bondTensile=1e9, bondShear=1e9, radiusMultiplier=0.5))
    wall = S.addMaterial(rf.FrictMat(density=2000, kn=1e7, ks=0.0, mu=0.0))
    ang = np.arange(6) * np.pi / 3
    hx = np.concatenate([[0.0], 2 * R * np.cos(ang)])
    hy = np.concatenate([[0.0], 2 * R * np.sin(ang)])
    sx, sy = 0.99 * 6 * R, 0.99 * (2 * np.sqrt(3) + 2) * R  # the grain's extent across and up
    cx, cy = np.meshgrid(sx * (np.arange(nx) + 0.5), sy * (np.arange(ny) + 0.5))
    x = (cx.ravel()[:, None] + hx).ravel()
    y = (cy.ravel()[:, None] + hy).ravel()
    S.addClumps(x, y, np.full(x.size, R), np.arange(x.size, dtype=float), m)
    grain = np.repeat(np.arange(nx * ny), 7)
    S.setGrains(grain.astype(float))
    assert S.bondGrains(tolerance=0.01) > 0
    box = (0.0, nx * sx, 0.0, ny * sy)
    rf.box(S, box[0], box[2], box[1], box[3], wall)
    S.engines = rf.defaultEngines(damping=0.7)
    S.dt = 0.2 * S.criticalDt()
    S.run(300)
    return S, box, grain


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    S, box, grain = grains_scene()
    out = tmp_path_factory.mktemp("fc")
    stats = forcechains.write_all(S, str(out), "stage_03", box, "test stage 3")
    return S, box, grain, str(out / "stage_03"), stats


def image(path):
    import matplotlib.image as mpimg
    return mpimg.imread(path)[..., :3]


def test_disks_file_has_every_disk_with_radius_clump_and_grain(written):
    S, _, grain, stem, _ = written
    dk = forcechains.read_table(stem + "_disks.csv")
    assert tuple(dk) == forcechains.DISK_COLUMNS
    assert len(dk["r"]) == S.nDisks == len(grain)
    np.testing.assert_allclose(dk["r"], S.diskRadii(), rtol=1e-8)
    np.testing.assert_allclose(np.column_stack([dk["x"], dk["y"]]), S.diskPositions(), rtol=1e-8, atol=1e-12)
    np.testing.assert_array_equal(dk["clump"], S.diskBodies())
    np.testing.assert_array_equal(dk["grain"], grain)  # as the scene was built, not as read from it


def test_contacts_file_reads_back(written):
    S, _, _, stem, stats = written
    snap, dk = forcechains.read_snapshot(stem)
    mem = forcechains.snapshot(S)
    for k in forcechains.CSV_COLUMNS:
        np.testing.assert_allclose(snap[k], mem[k], rtol=1e-8, atol=1e-9 * np.abs(mem["fn"]).max(), err_msg=k)
    assert stats == forcechains.strong_network(snap)
    assert snap["bonded"].any() and (snap["bonded"] == 0).any()  # both kinds are drawn below


def grey_share(img):
    """Share of pixels that are a light grey (the disks), neither white nor black."""
    spread = img.max(axis=2) - img.min(axis=2)
    level = img.mean(axis=2)
    return float(np.mean((spread < 0.02) & (level > 0.6) & (level < 0.93)))


@pytest.mark.parametrize("suffix", ["", "_top"])
def test_pictures_show_grey_grains_and_coloured_forces(written, suffix):
    stem = written[3]
    img = image(stem + suffix + ".png")
    colours = np.unique((img * 255).round().astype(int).reshape(-1, 3), axis=0)
    assert len(colours) > 20
    assert grey_share(img) > 0.15
    level = img.mean(axis=2)
    assert np.mean((level > 0.02) & (level < 0.98)) > 0.25  # not mostly white or black
    red = (img[..., 0] > 0.7) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)  # bonded pairs
    black = img.max(axis=2) < 0.1  # contacts between grains (and the text)
    assert red.mean() > 0.002 and black.mean() > 0.002


def test_redraw_from_files_matches_the_drawing_in_memory(written, tmp_path):
    S, box, _, stem, _ = written
    snap, dk = forcechains.snapshot(S), forcechains.disks(S)
    for suffix, window in (("", None), ("_top", forcechains.top_window(box))):
        mem = str(tmp_path / f"mem{suffix}.png")
        title = "test stage 3" + (": top detail" if window else "")
        forcechains.plot(snap, dk, box, mem, title, window=window)
        a, b = image(mem), image(stem + suffix + ".png")
        assert a.shape == b.shape
        assert np.mean(np.any(np.abs(a - b) > 1 / 255, axis=2)) < 1e-3, suffix
    # A snapshot read without its box is drawn in the disks' envelope, walls to within an overlap.
    env = forcechains.disk_envelope(dk)
    assert np.allclose(env, box, atol=0.05 * R)  # soft walls here: overlaps of 3 % of R
    copy = str(tmp_path / "copy")
    for ext in (".csv", "_disks.csv"):
        with open(stem + ext) as f, open(copy + ext, "w") as g:
            g.write(f.read())
    png, top = forcechains.plot_files(copy)
    assert os.path.exists(png) and os.path.exists(top)


def test_line_widths_proportional_to_normal_force_and_top_window(written):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection, LineCollection
    S, box, _, _, _ = written
    snap, dk = forcechains.snapshot(S), forcechains.disks(S)
    snap["fn"][0] = -0.5 * np.abs(snap["fn"]).max()  # a bond in tension, drawn in its own colour
    fig, ax = plt.subplots(figsize=(5, 5))
    fmax = forcechains.draw(ax, snap, dk, box)
    lines = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(lines) == 3  # contacts, bonded pairs, tension
    kind = forcechains.category(snap)
    for col, (key, _, _) in zip(lines, forcechains.CATEGORIES):
        f = np.abs(snap["fn"][(kind == key) & (snap["fn"] != 0)])
        ratio = col.get_linewidths() / f
        np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)
    assert fmax == pytest.approx(np.abs(snap["fn"]).max())
    disks = [c for c in ax.collections if isinstance(c, EllipseCollection)]
    assert len(disks) == 1 and len(disks[0].get_offsets()) == S.nDisks
    plt.close(fig)
    # The top detail: a square at the top centre, 40 % of the width wide.
    x0, x1, y0, y1 = forcechains.top_window(box)
    assert x1 - x0 == pytest.approx(0.4 * (box[1] - box[0])) and y1 - y0 == pytest.approx(x1 - x0)
    assert y1 == box[3] and (x0 + x1) / 2 == pytest.approx((box[0] + box[1]) / 2)
