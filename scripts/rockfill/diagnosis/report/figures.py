"""Figures of the diagnosis report: curves (lab, base, best), residual heat map before/after,
candidate ranking with uncertainty, emulator check, coverage per phase. PNG, written atomically."""
import math

import numpy as np

from rockfill.common import plots
from rockfill.common.atomic import atomic_savefig

NOMINAL = 0.95


def _save(fig, path):
    if fig.get_layout_engine() is None:  # a figure made with layout="constrained" keeps it
        fig.tight_layout()
    atomic_savefig(fig, path, dpi=90)
    plots.pyplot().close(fig)


MODELS = (("base", "C0", "base"), ("best", "C3", "best"))


def _model_along(ax, x, st, test, colour, label):
    """A model's mean along the protocol and its ±2 s.d. band (under the readings)."""
    m, s = st.mean[test], st.marginal_sd[test]
    ax.fill_between(x, m - 2 * s, m + 2 * s, color=colour, alpha=0.18, lw=0, zorder=1)
    ax.plot(x, m, "-", color=colour, lw=1.2, label=f"{label} (±2 s.d.)", zorder=2)


def _residuals(ax, x, t, st, colour, label):
    """(lab - model mean) / the band's s.d., per reading."""
    m, s = st.mean[t.test], st.marginal_sd[t.test]
    z = np.divide(t.value - m, s, out=np.full(t.n, np.nan), where=s > 0)
    ax.plot(x, z, "o-", color=colour, ms=3, lw=0.8, label=label, zorder=3)


def curves_figure(result, dataset):
    """(figure, axes 2 x tests): per test, the readings along the protocol (x = reading number,
    phases shaded, sigma_v on the top axis) with the lab's ±2 s.d., the base's and the best's
    mean ±2 s.d. band; below, each reading's residual in s.d. of that band, with ±2 lines."""
    plt = plots.pyplot()
    f, n = result.figures, len(dataset.tests)
    fig, axes = plt.subplots(2, n, figsize=(6.5 * n, 6.4), squeeze=False, sharex="col",
                             gridspec_kw={"height_ratios": [3, 1.3]})
    models = [(f[key], colour, label) for key, colour, label in MODELS if f.get(key) is not None]
    for j, t in enumerate(dataset.tests):
        top, bottom, x = axes[0][j], axes[1][j], np.arange(t.n)
        for ax in (top, bottom):
            plots.phase_spans(ax, t.phase, ax is top)
        for st, colour, label in models:
            _model_along(top, x, st, t.test, colour, label)
            _residuals(bottom, x, t, st, colour, label)
        top.errorbar(x, t.value, yerr=2 * t.sigma, fmt="o", ms=3.5, color="k", ecolor="k", elinewidth=1,
                     capsize=2, label="lab (±2 s.d.)", zorder=5)
        lo, hi = top.get_ylim()
        top.set_ylim(hi, lo - 0.15 * (hi - lo))  # compression down; room at the top for the phase names
        top.set_ylabel("eps_v [-] (compression down)")
        top.set_title(t.test, pad=28)
        top.legend(fontsize=7, loc="lower left")
        plots.stress_ticks(top, t.phase, t.sigma_v_kPa)
        for level in (-2, 2):
            bottom.axhline(level, color="k", ls="--", lw=0.7, zorder=2)
        bottom.axhline(0, color="k", lw=0.5, zorder=2)
        bottom.set_xlabel("reading, in test order")
        bottom.set_ylabel("(lab - mean) / s.d.")
        bottom.set_xlim(-0.5, t.n - 0.5)
        zlo, zhi = bottom.get_ylim()
        bottom.set_ylim(min(zlo, -3.0), max(zhi, 3.0))
    return fig, axes


def curves(result, dataset, path):
    fig, _ = curves_figure(result, dataset)
    _save(fig, path)


def _cell_grid(cells, dataset):
    rows = list(dict.fromkeys((c["test"], c["phase"]) for c in cells))
    bands = dataset.band_labels()
    Z = np.full((len(rows), len(bands)), np.nan)
    mark = np.zeros_like(Z, bool)
    for c in cells:
        i, j = rows.index((c["test"], c["phase"])), bands.index(c["band"])
        Z[i, j], mark[i, j] = c["z"], c["flagged"]
    return rows, bands, Z, mark


def _shared_limit(grids):
    """One colour limit for every panel: the largest |z| of any, at least 3."""
    zs = np.concatenate([np.abs(Z[np.isfinite(Z)]) for _, _, Z, _ in grids])
    return max(3.0, float(zs.max()) if zs.size else 3.0)


def heatmap(result, dataset, path):
    """Signed z per test x phase x stress band, base and best side by side on one colour scale
    (value in each cell, * BH-flagged). Returns the colour limits of each panel, read back from
    the drawn images."""
    plt = plots.pyplot()
    f = result.figures
    panels = [("base", f["cells_before"])] + ([("best", f["cells_after"])] if "cells_after" in f else [])
    grids = [_cell_grid(cells, dataset) for _, cells in panels]
    lim = _shared_limit(grids)
    n_rows = len(grids[0][0])
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels) + 1.0, 0.4 * n_rows + 2.0), squeeze=False,
                             layout="constrained")
    clims = []
    for ax, (title, _), (rows, bands, Z, mark) in zip(axes[0], panels, grids):
        im = ax.imshow(Z, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto")
        clims.append(tuple(float(c) for c in im.get_clim()))
        for i, j in zip(*np.nonzero(np.isfinite(Z))):
            ax.text(j, i, f"{Z[i, j]:+.1f}" + ("*" if mark[i, j] else ""), ha="center", va="center", fontsize=7,
                    color="w" if abs(Z[i, j]) > 0.6 * lim else "k")
        ax.set_xticks(range(len(bands)), bands, rotation=30, fontsize=7)
        ax.set_yticks(range(len(rows)), [f"{a} {b}" for a, b in rows], fontsize=7)
        ax.set_title(f"{title}: signed z per cell (* BH-flagged)", fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), shrink=0.9, label="signed z (> 0: lab more compressed)")
    _save(fig, path)
    return clims


def ranking(result, path):
    plt = plots.pyplot()
    rows = result.doc["which"]["candidates"]
    names = [r["candidate"] for r in rows]
    held = "skill" in rows[0]
    vals = np.array([r["skill"] if held else r["Lambda"] for r in rows])
    err = np.array([2 * r["skill_se"] if held and r["skill_se"] is not None else 0.0 for r in rows])
    colours = ["C3" if r["flagged"] else ("0.6" if not result.doc["testability"][r["candidate"]]["testable"] else "C0")
               for r in rows]
    fig, ax = plt.subplots(figsize=(6, 0.5 * len(rows) + 1.5))
    ax.barh(range(len(rows)), vals, xerr=err if held else None, color=colours)
    ax.set_yticks(range(len(rows)), names)
    ax.invert_yaxis()
    ax.set_xlabel("held-out log-likelihood gain over base (±2 s.e.)" if held else "Lambda (2 x log-likelihood gain)")
    if not held:
        ax.axvline(2.706, color="k", ls="--", lw=0.8, label="boundary-LRT critical value, alpha 0.05")
        ax.legend(fontsize=7)
    ax.set_title("candidates (red: flagged; grey: not testable)", fontsize=9)
    _save(fig, path)


def emulator_check(result, path):
    plt = plots.pyplot()
    doc = result.doc["emulators"]
    em = result.figures.get("emulators")
    names = list(doc)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    cov = [doc[n].get("coverage_95", math.nan) for n in names]
    axes[0].bar(range(len(names)), cov, color=["C3" if "refused" in doc[n] else "C0" for n in names])
    axes[0].axhline(NOMINAL, color="k", ls="--", lw=0.8, label="nominal 95 %")
    axes[0].axhline(0.80, color="C3", ls=":", lw=0.8, label="refused below 80 %")
    axes[0].set_xticks(range(len(names)), names, rotation=30, fontsize=7)
    axes[0].set_ylim(0, 1.05)
    axes[0].set_ylabel("held-out coverage of the 95 % interval")
    axes[0].legend(fontsize=7)
    if em is not None:
        X, Y = em.runs["base"]["holdout"]
        m, s = em.base.predict(X, include_noise=True)
        axes[1].errorbar(Y.ravel(), m.ravel(), yerr=2 * s.ravel(), fmt=".", ms=2, alpha=0.5)
        lo, hi = float(np.nanmin(Y)), float(np.nanmax(Y))
        axes[1].plot([lo, hi], [lo, hi], "k-", lw=0.8)
        axes[1].set_xlabel("held-out DEM run (every reading)")
        axes[1].set_ylabel("base emulator (±2 s.d., seed noise included)")
    _save(fig, path)


def coverage(result, path):
    plt = plots.pyplot()
    by = result.doc["how_far"]["by_phase"]
    phases = list(by)
    before = [by[p]["before"]["coverage_95"] for p in phases]
    after = [by[p].get("after", {}).get("coverage_95", math.nan) for p in phases]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    x = np.arange(len(phases))
    ax.bar(x - 0.2, before, 0.4, label="base")
    ax.bar(x + 0.2, after, 0.4, label="best")
    ax.axhline(NOMINAL, color="k", ls="--", lw=0.8, label="nominal 95 %")
    ax.set_xticks(x, phases, rotation=20)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("coverage of the 95 % interval")
    ax.set_title("held-out tests" if result.doc["how_far"]["held_out"] else "in-sample (one test)", fontsize=9)
    ax.legend(fontsize=7)
    _save(fig, path)


def write_all(result, dataset, folder):
    import os
    if result.doc["status"] != "done":
        if "emulators" in result.doc:
            emulator_check(result, os.path.join(folder, "emulator_check.png"))
        return
    curves(result, dataset, os.path.join(folder, "curves.png"))
    heatmap(result, dataset, os.path.join(folder, "heatmap.png"))
    ranking(result, os.path.join(folder, "ranking.png"))
    emulator_check(result, os.path.join(folder, "emulator_check.png"))
    coverage(result, os.path.join(folder, "coverage.png"))


def facts_figure(doc, path):
    """|z| of each quantitative fact at each model's best point (dashed: the reproduction limit)."""
    plt = plots.pyplot()
    models = doc["models"]
    ids = sorted({k for m in models for k in m["best_z"]})
    fig, ax = plt.subplots(figsize=(7, 0.5 * len(models) + 1.8))
    width = 0.8 / max(len(ids), 1)
    for j, fid in enumerate(ids):
        z = [abs(m["best_z"].get(fid) or 0.0) if m["best_z"].get(fid) is not None else 50.0 for m in models]
        ax.barh(np.arange(len(models)) + j * width, np.minimum(z, 50.0), width, label=fid)
    ax.axvline(2.0, color="k", ls="--", lw=0.8)
    ax.set_yticks(np.arange(len(models)) + 0.4 - width / 2, [m["model"] for m in models])
    ax.invert_yaxis()
    ax.set_xlabel("|z| at the model's best point (capped at 50)")
    ax.legend(fontsize=7)
    _save(fig, path)


def confirmation_figure(doc, path):
    """The direct runs at each model's best point, one dot per packing, beside the fact's
    +-2 s.d. band and the emulator's mean +-2 s.d. of one specimen: an all-or-nothing effect shows
    as dots at 0 and far beyond the fact, around an emulated mean that no specimen has."""
    plt = plots.pyplot()
    c, values = doc["confirmation"], doc.get("fact_values", {})
    panels = [(fid, doc["fact_targets"][fid][0]) for fid, v in values.items()
              if v["relation"] != "order" and fid in doc["fact_targets"]]
    if not panels:
        return
    models = [e for e in c["models"] if e.get("features")]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 0.45 * len(models) + 1.8), squeeze=False)
    rng = np.random.default_rng(0)
    for ax, (fid, feat) in zip(axes[0], panels):
        v = values[fid]
        lo, hi = v["value"] - 2 * v["sigma"], v["value"] + 2 * v["sigma"]
        if v["relation"] == "lt":
            lo = min(lo, 0.0)
        ax.axvspan(lo, hi, color="tab:green", alpha=0.2, label=f"fact ±2 s.d. ({v['relation']})")
        for i, e in enumerate(models):
            f = e["features"][feat]
            y = i + 0.15 * rng.uniform(-1, 1, len(f["runs"]))
            bends = e["features"].get(feat.replace("yield_stress_kPa", "log_bend_ratio"), {}).get("runs")
            hollow = [b < math.log(1.5) for b in bends] if "yield" in feat and bends else [False] * len(f["runs"])
            ax.scatter(f["runs"], y, s=18, facecolors=["none" if h else "tab:blue" for h in hollow],
                       edgecolors="tab:blue", label="direct runs" if i == 0 else None, zorder=3)
            ax.errorbar(f["emulated"], i + 0.3, xerr=2 * math.hypot(f["emulated_sd"], f["scatter"]), fmt="D",
                        color="tab:red", ms=4, label="emulator ±2 s.d. (one specimen)" if i == 0 else None)
        ax.set_yticks(np.arange(len(models)), [e["model"] for e in models])
        ax.invert_yaxis()
        ax.set_xlabel(feat + ("  (hollow: no bend)" if "yield" in feat else ""))
        ax.set_title(fid, fontsize=9)
    axes[0][0].legend(fontsize=7, loc="lower right")
    _save(fig, path)
