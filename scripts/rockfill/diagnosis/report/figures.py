"""Figures of the diagnosis report: curves (lab, base, best), residual heat map before/after,
candidate ranking with uncertainty, emulator check, coverage per phase. PNG, written atomically."""
import math

import numpy as np

from rockfill.common.atomic import atomic_savefig

NOMINAL = 0.95


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path):
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=90)
    _plt().close(fig)


def _phase_runs(phases):
    """Index ranges of consecutive readings of one phase, each extended by the reading before it
    (so the runs join up): along each, sigma_v is monotone and a band can be filled."""
    runs, start = [], 0
    for i in range(1, len(phases) + 1):
        if i == len(phases) or phases[i] != phases[start]:
            runs.append(np.arange(max(start - 1, 0), i))
            start = i
    return runs


def curves(result, dataset, path):
    plt = _plt()
    f = result.figures
    fig, axes = plt.subplots(1, len(dataset.tests), figsize=(5.5 * len(dataset.tests), 4.2), squeeze=False)
    for ax, t in zip(axes[0], dataset.tests):
        x = np.maximum(t.sigma_v_kPa, 1.0)
        ax.errorbar(x, t.value, yerr=2 * t.sigma, fmt="o", ms=3, color="k", label="lab (±2 s.d.)")
        for key, colour, label in (("base", "C0", "base"), ("best", "C3", "best")):
            st = f.get(key)
            if st is None:
                continue
            m, s = st.mean[t.test], st.marginal_sd[t.test]
            ax.plot(x, m, "-", color=colour, lw=1, label=f"{label} (±2 s.d.)")
            for idx in _phase_runs(t.phase):
                ax.fill_between(x[idx], (m - 2 * s)[idx], (m + 2 * s)[idx], color=colour, alpha=0.12, lw=0)
        ax.set_xscale("log")
        ax.invert_yaxis()
        ax.set_xlabel("sigma_v [kPa]")
        ax.set_ylabel("eps_v [-]")
        ax.set_title(t.test)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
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


def heatmap(result, dataset, path):
    plt = _plt()
    f = result.figures
    panels = [("base", f["cells_before"])] + ([("best", f["cells_after"])] if "cells_after" in f else [])
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 0.4 * 12 + 1.5), squeeze=False)
    for ax, (title, cells) in zip(axes[0], panels):
        rows, bands, Z, mark = _cell_grid(cells, dataset)
        lim = max(3.0, float(np.nanmax(np.abs(Z))) if np.isfinite(Z).any() else 3.0)
        im = ax.imshow(Z, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto")
        for i, j in zip(*np.nonzero(mark)):
            ax.text(j, i, "*", ha="center", va="center", fontsize=14)
        ax.set_xticks(range(len(bands)), bands, rotation=30, fontsize=7)
        ax.set_yticks(range(len(rows)), [f"{a} {b}" for a, b in rows], fontsize=7)
        ax.set_title(f"{title}: signed z per cell (* BH-flagged)", fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.8)
    _save(fig, path)


def ranking(result, path):
    plt = _plt()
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
    plt = _plt()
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
    plt = _plt()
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
    plt = _plt()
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
    plt = _plt()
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
