"""The state of the packing between grains at a stage end (packing.csv, docs/run-outputs.md):
whether the grains are held in place, or the packing is near its frictional limit and creeps.

A stage can end at its step cap because the packing flows at the target stress (its static
strength is below it) rather than because the servo is slow: at study scale, on the specimen
of the earlier preparation, 2.7 disk contacts per grain with other grains and a third of them
sliding at 5 kPa. These numbers show it without a debugger."""
import numpy as np

from rockfill.specimen.builder import _grain_coordination, _grain_keys, internal_pressure

COLUMNS = ("stage", "grain_coordination", "inter_grain_contacts", "sliding_fraction", "grains_without_contact",
           "pressure_between_grains_kPa")


def sliding_fraction(fn, fs, friction, tolerance=1e-6):
    """Share of the contacts (normal forces fn > 0, shear forces fs) at the Coulomb limit
    |fs| >= friction * fn (to a relative tolerance). 0 when there is no contact."""
    fn, fs = np.asarray(fn, float), np.asarray(fs, float)
    loaded = fn > 0
    if not np.any(loaded):
        return 0.0
    return float(np.mean(np.abs(fs[loaded]) >= (1.0 - tolerance) * friction * fn[loaded]))


def packing_row(S, walls, friction, stage):
    """One row of packing.csv for the scene now: contacts between grains counted by disk pair;
    grain_coordination also counts wall contacts (as the preparation's jamming test does)."""
    key = _grain_keys(S)
    g = key[S.diskBodies()]
    c = S.contacts()
    inter = g[c["a"]] != g[c["b"]]
    touched = np.zeros(int(key.max()) + 1 if key.size else 0, dtype=bool)
    touched[g[c["a"][inter]]] = touched[g[c["b"][inter]]] = True
    touched[g[S.wallContacts()["disk"].astype(int)]] = True
    return {"stage": stage, "grain_coordination": _grain_coordination(S), "inter_grain_contacts": int(np.sum(inter)),
            "sliding_fraction": sliding_fraction(c["fn"][inter], c["fs"][inter], friction),
            "grains_without_contact": int(np.sum(~touched)),
            "pressure_between_grains_kPa": internal_pressure(S, walls) / 1e3}
