"""Plots people would rather look at than read (kept out of the engine)."""
from __future__ import annotations

import io
from typing import Mapping, Sequence

from rockfill.common.atomic import atomic_write_bytes


def curve_plot(rows: Sequence[Mapping], path: str, title: str, lab: object = None) -> None:
    """e against sigma_v in natural and log scale, and e/e0 (the study's Figures 2 and 5)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    s = [r["sigma_v_kPa"] for r in rows]
    e = [r["e"] for r in rows]
    en = [r["e_over_e0"] for r in rows]
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    for a, x, y, lab_y in ((ax[0], s, e, "void ratio e"), (ax[1], s, e, "void ratio e"), (ax[2], s, en, "e / e0")):
        a.plot(x, y, "o-", ms=3, label="DEM")
        a.set_xlabel("vertical stress σv [kPa]")
        a.set_ylabel(lab_y)
        a.grid(True, alpha=0.3)
    ax[1].set_xscale("log")
    ax[0].set_title(f"{title}: natural scale")
    ax[1].set_title("log scale")
    ax[2].set_title("normalised")
    if lab is not None:
        for a in ax:
            a.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
