"""The files of an oedometer run (docs/run-outputs.md), one writer and one schema for both engines:
our engine's run (rockfill.protocol.oedometer) and the stock-YADE reference
(rockfill.engines.yade_oedometer) write the same files with the same columns and types.

SCHEMA gives each CSV's columns in order with the type of their values (int, float or str);
tests/python/test_output_schema.py checks both engines against it."""
import json
import os

import rockfill as rf

from rockfill.common import csv_table, manifest, plots
from rockfill.protocol import forcechains, packing_state, run_page


def _typed(columns, ints=(), strs=()):
    return tuple((c, int if c in ints else str if c in strs else float) for c in columns)


CURVE_COLUMNS = ("stage", "phase", "target_kPa", "sigma_v_kPa", "sigma_h_kPa", "eps_v", "e", "e_over_e0", "e_envelope",
                 "e_envelope_over_e0", "height_m",
                 "broken_bonds", "broken_fraction", "coordination", "unbalanced", "sim_time_s", "lab_time_s",
                 "suction_MPa", "steps", "converged")
GRAIN_SIZE_COLUMNS = ("stage", "fragments", "mean_diameter_m", "median_diameter_m", "intact_grain_fraction")
STRONG_NETWORK_COLUMNS = ("stage", "phase", "target_kPa", "contacts", "strong_share", "chains", "mean_chain", "max_chain",
                          "vertical_share")

SCHEMA = {
    "curve.csv": _typed(CURVE_COLUMNS, ints=("stage", "broken_bonds", "steps", "converged"), strs=("phase",)),
    "breaks.csv": _typed(rf.BREAK_COLUMNS, ints=rf.INT_COLUMNS),
    "packing.csv": _typed(packing_state.COLUMNS, ints=("stage", "inter_grain_contacts", "grains_without_contact")),
    "grain_sizes.csv": _typed(GRAIN_SIZE_COLUMNS, ints=("stage", "fragments")),
    "strong_network.csv": _typed(STRONG_NETWORK_COLUMNS, ints=("stage", "contacts", "chains", "max_chain"),
                                 strs=("phase",)),
    "forcechains/stage_NN.csv": _typed(forcechains.CSV_COLUMNS, ints=forcechains.INT_COLUMNS),
    "forcechains/stage_NN_disks.csv": _typed(forcechains.DISK_COLUMNS, ints=forcechains.INT_COLUMNS),
}
BREAK_DIGITS = 9  # significant digits of breaks.csv (the other tables: csv_table's 10)


def snapshot_name(stage: int) -> str:
    """The file stem of a stage's force-chain snapshot under forcechains/."""
    return f"stage_{stage:02d}"


class RunOutputs:
    """The output folder of one run: every file written atomically, the tables rewritten after
    each stage so that an interrupted run keeps every finished stage."""

    def __init__(self, outdir: str):
        self.outdir = outdir
        os.makedirs(outdir, exist_ok=True)

    def path(self, name: str) -> str:
        return os.path.join(self.outdir, name)

    def write_tables(self, record, break_events: dict) -> None:
        """curve.csv, packing.csv, grain_sizes.csv, strong_network.csv (once there is a
        snapshot) from the run's record (driver.RunRecord), and breaks.csv from the engine's
        break events (a column -> array dict of rf.BREAK_COLUMNS)."""
        for name, rows in (("curve.csv", record.rows), ("packing.csv", record.packing),
                           ("grain_sizes.csv", record.grains), ("strong_network.csv", record.strong)):
            if rows:
                csv_table.write_table(self.path(name), [c for c, _ in SCHEMA[name]], rows)
        csv_table.write_columns(self.path("breaks.csv"), break_events, rf.BREAK_COLUMNS, digits=BREAK_DIGITS,
                                int_columns=rf.INT_COLUMNS)

    def write_snapshot(self, network, stage: int, title: str) -> dict:
        """The force-chain files of a stage (forcechains/stage_NN.*); returns the strong-network
        statistics."""
        return forcechains.write_snapshot(network.contacts, network.disks, self.path("forcechains"), snapshot_name(stage),
                                          network.box, title)

    def write_plot(self, rows, title: str) -> None:
        plots.curve_plot(rows, self.path("curve.png"), title)

    def write_manifest(self, p, seed, fields: dict) -> None:
        manifest.write_manifest(self.outdir, p, seed, fields)

    def write_page(self) -> str:
        """index.html, the run's page, from the files written so far; returns its path."""
        return run_page.write_run_page(self.outdir)


def read_curve(path):
    """curve.csv (or any CSV of a run) as a csv_table.Table: column -> numpy array."""
    return csv_table.read_table(path)


def dumps(o) -> str:
    """JSON as the run summaries write it: indented, keys sorted."""
    return json.dumps(o, indent=2, sort_keys=True)
