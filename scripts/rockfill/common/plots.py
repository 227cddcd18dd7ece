"""Plots people would rather look at than read (kept out of the engine): a run's curve with its
phases marked, and its breakage against stress."""
from __future__ import annotations

from typing import Mapping, Sequence

from rockfill.common.atomic import atomic_savefig

# A colour and marker per phase of a protocol; a wetting or a hold stays at its stress, so on
# e-sigma_v axes it is a vertical step that only its own marker shows.
PHASE_STYLE = {"seating": ("0.3", "s"), "loading": ("tab:blue", "o"), "reloading": ("tab:cyan", "o"),
               "unloading": ("tab:green", "v"), "wetting": ("tab:red", "D"), "hold": ("tab:purple", "P")}
OTHER_PHASE = ("tab:gray", "x")


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _along_path(ax, x, y, phases):
    """The readings in the test's order joined by a thin line, each marked in its phase's style
    (one legend entry a phase, in the order they come)."""
    ax.plot(x, y, "-", color="0.6", lw=0.8, zorder=1)
    for phase in dict.fromkeys(phases):
        colour, marker = PHASE_STYLE.get(phase, OTHER_PHASE)
        idx = [i for i, p in enumerate(phases) if p == phase]
        ax.plot([x[i] for i in idx], [y[i] for i in idx], marker, ls="none", ms=4, color=colour, label=phase,
                zorder=2)


def curve_plot(rows: Sequence[Mapping], path: str, title: str) -> None:
    """e and e/e0 against sigma_v, each in natural and log scale (the study's Figures 2 and 5),
    along the test's path with each phase marked."""
    plt = _plt()
    s = [max(r["sigma_v_kPa"], 1e-3) for r in rows]
    phases = [r["phase"] for r in rows]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    for row, (key, label) in enumerate((("e", "void ratio e"), ("e_over_e0", "e / e0"))):
        for col, scale in enumerate(("linear", "log")):
            a = axes[row, col]
            _along_path(a, s, [r[key] for r in rows], phases)
            a.set_xscale(scale)
            a.set_xlabel("vertical stress σv [kPa]" + (" (log scale)" if scale == "log" else ""))
            a.set_ylabel(label)
            a.grid(True, alpha=0.3)
    axes[0, 0].set_title(f"{title}: natural scale")
    axes[0, 1].set_title(f"{title}: log scale")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def breakage_plot(rows: Sequence[Mapping], path: str, title: str) -> None:
    """Broken share of the bonds against sigma_v (log scale), along the test's path."""
    plt = _plt()
    s = [max(r["sigma_v_kPa"], 1e-3) for r in rows]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    _along_path(ax, s, [100.0 * r["broken_fraction"] for r in rows], [r["phase"] for r in rows])
    ax.set_xscale("log")
    ax.set_xlabel("vertical stress σv [kPa]")
    ax.set_ylabel("bonds broken [%]")
    ax.set_title(f"{title}: breakage")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
