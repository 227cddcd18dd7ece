"""The state of the packing between grains at a stage end (packing.csv, docs/run-outputs.md):
whether the grains are held in place, or the packing is near its frictional limit and creeps.

A stage can end at its step cap because the packing flows at the target stress (its static
strength is below it) rather than because the servo is slow: at study scale, on the specimen
of the earlier preparation, 2.7 disk contacts per grain with other grains and a third of them
sliding at 5 kPa. These numbers show it without a debugger."""
import numpy as np

from rockfill.specimen import grain_contacts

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
    """One row of packing.csv for our engine's scene now (packing_row_of)."""
    return packing_row_of(grain_contacts.of_scene(S, walls), friction, stage)


def packing_row_of(gc: grain_contacts.GrainContacts, friction: float, stage: int) -> dict:
    """One row of packing.csv from the grain contacts of either engine: contacts between grains
    counted by disk pair; grain_coordination also counts wall contacts (as the preparation's
    jamming test does)."""
    inter = gc.grain_a != gc.grain_b
    touched = np.zeros(gc.n_grains, dtype=bool)
    touched[gc.grain_a[inter]] = touched[gc.grain_b[inter]] = True
    touched[gc.wall_grain] = True
    return {"stage": stage, "grain_coordination": grain_contacts.coordination(gc),
            "inter_grain_contacts": int(np.sum(inter)),
            "sliding_fraction": sliding_fraction(gc.fn[inter], gc.fs[inter], friction),
            "grains_without_contact": int(np.sum(~touched)),
            "pressure_between_grains_kPa": grain_contacts.pressure(gc) / 1e3}
