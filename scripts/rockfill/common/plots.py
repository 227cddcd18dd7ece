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


# The background of each phase where a test is drawn along its readings (x = reading number).
PHASE_SPAN_COLOURS = {"seating": "0.85", "loading": "#deebf7", "unloading": "#fdd0a2", "reloading": "#e5f5e0",
                      "wetting": "#6baed6", "drying": "#fee391", "hold": "#bcbddc"}


def pyplot():
    """matplotlib's pyplot on the file-only Agg backend (no display needed)."""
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


def phase_runs(phases: Sequence[str]) -> list[tuple[str, int, int]]:
    """(phase, first, last) of each run of consecutive readings of one phase, in test order."""
    runs, start = [], 0
    for i in range(1, len(phases) + 1):
        if i == len(phases) or phases[i] != phases[start]:
            runs.append((phases[start], start, i - 1))
            start = i
    return runs


def phase_spans(ax, phases: Sequence[str], labelled: bool = True) -> None:
    """Each phase run as a shaded span behind the data, x = reading number (with its name at the
    top when `labelled`)."""
    for phase, a, b in phase_runs(phases):
        ax.axvspan(a - 0.5, b + 0.5, color=PHASE_SPAN_COLOURS.get(phase, "0.92"), alpha=0.45, lw=0, zorder=0)
        if labelled:
            ax.text((a + b) / 2, 0.98, phase, transform=ax.get_xaxis_transform(), ha="center", va="top",
                    fontsize=7, rotation=90 if b - a < 3 else 0, zorder=6)


def stress_ticks(ax, phases: Sequence[str], sigma_kPa: Sequence[float]) -> None:
    """sigma_v [kPa] on a top axis, at the last reading of each phase run where it changes."""
    ticks = []
    for _, _, b in phase_runs(phases):
        if not ticks or sigma_kPa[b] != sigma_kPa[ticks[-1]]:
            ticks.append(b)
    top = ax.secondary_xaxis("top")
    top.set_xticks(ticks, [f"{sigma_kPa[i]:.0f}" for i in ticks], fontsize=7)
    top.set_xlabel("σv [kPa] at the end of each phase", fontsize=8)


def curve_plot(rows: Sequence[Mapping], path: str, title: str) -> None:
    """e and e/e0 against sigma_v, each in natural and log scale (the study's Figures 2 and 5),
    along the test's path with each phase marked; below, e against the stage number with the
    phases shaded, where a wetting or a hold (no change of stress) shows as a step of its own."""
    plt = pyplot()
    s = [max(r["sigma_v_kPa"], 1e-3) for r in rows]
    phases = [r["phase"] for r in rows]
    fig, axes = plt.subplots(3, 2, figsize=(11, 10.5), gridspec_kw={"height_ratios": [1, 1, 0.8]})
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
    along = axes[2, 0].get_gridspec()
    for a in axes[2]:
        a.remove()
    a = fig.add_subplot(along[2, :])
    a.plot(range(len(rows)), [r["e"] for r in rows], "o-", color="k", ms=3, lw=0.8, zorder=3)
    phase_spans(a, phases)
    stress_ticks(a, phases, [r["target_kPa"] for r in rows])
    a.set_xlim(-0.5, len(rows) - 0.5)
    a.set_xlabel("stage end, in the test's order")
    a.set_ylabel("void ratio e")
    a.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def breakage_plot(rows: Sequence[Mapping], path: str, title: str) -> None:
    """Broken share of the bonds against sigma_v (log scale), along the test's path."""
    plt = pyplot()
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
