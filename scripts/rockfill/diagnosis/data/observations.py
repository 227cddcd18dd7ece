"""The readings the diagnosis compares the DEM with (docs/diagnosis.md): lab tables loaded and
validated by rockfill.inputs.labdata, turned into one observable, the vertical strain eps_v from
seating, with its lab uncertainty.

A table whose sidecar gives the uncertainty of e is converted by one-dimensional compression,
eps_v = (e0 - e) / (1 + e0), sigma_eps = sigma_e / (1 + e0), e0 its seating reading (stage 0):
the DEM's specimen has its own initial void ratio, which the base calibration does not fit."""
import math
from dataclasses import dataclass, field

import numpy as np

from rockfill.diagnosis.data.increments import Coordinates
from rockfill.inputs import labdata
from rockfill.inputs.params import InputFileError, load_protocol

DEFAULT_BANDS_KPA = (150.0, 450.0, 750.0)  # stress band edges of the heat map


@dataclass
class TestData:
    """The readings of one test, in test order."""
    test: str
    path: str
    protocol: dict
    stage: np.ndarray
    phase: list
    sigma_v_kPa: np.ndarray
    time_h: np.ndarray
    value: np.ndarray        # eps_v
    sigma: np.ndarray        # lab s.d. of eps_v
    row: np.ndarray          # 1-based data row of the table
    meta: dict = field(default_factory=dict)

    @property
    def n(self):
        return len(self.value)

    def points(self):
        """(stage, time in stage) of each reading: what a model run must produce."""
        return list(zip(self.stage.tolist(), self.time_h.tolist()))


@dataclass
class Dataset:
    tests: list              # of TestData, in the order given
    bands_kPa: tuple = DEFAULT_BANDS_KPA

    @property
    def names(self):
        return [t.test for t in self.tests]

    def by_name(self, name):
        return next(t for t in self.tests if t.test == name)

    def band_labels(self):
        edges = (0.0,) + tuple(self.bands_kPa)
        labels = [f"{a:g}-{b:g} kPa" for a, b in zip(edges[:-1], edges[1:])]
        return labels + [f">= {edges[-1]:g} kPa"]

    def band_of(self, sigma_kPa):
        return np.searchsorted(np.asarray(self.bands_kPa), sigma_kPa, side="right")

    def subset(self, names):
        return Dataset([self.by_name(n) for n in names], self.bands_kPa)

    @property
    def n(self):
        return sum(t.n for t in self.tests)

    def slices(self):
        """{test: slice} of each test's readings in the concatenation of all tests."""
        out, start = {}, 0
        for t in self.tests:
            out[t.test] = slice(start, start + t.n)
            start += t.n
        return out

    def concat(self, attribute):
        return np.concatenate([np.asarray(getattr(t, attribute)) for t in self.tests])

    def coordinates(self):
        """The Coordinates the emulators of these readings use (diagnosis.increments)."""
        return Coordinates.anchored(list(self.slices().values()), list(self.concat("phase")))


def _strain_from_void_ratio(path, frame):
    """eps_v and its s.d. from e, by the seating reading e0."""
    seat = frame.index[frame["stage"] == 0]
    if len(seat) == 0:
        raise InputFileError(f"{path}: row 1: stage: a table whose uncertainty is of e needs its seating reading "
                             f"(stage 0) to convert e to eps_v")
    e0 = float(frame.loc[seat[0], "e"])
    e = frame["e"].to_numpy(float)
    return (e0 - e) / (1.0 + e0), frame["sigma_e"].to_numpy(float) / (1.0 + e0)


def load_test(path):
    """One lab table (rockfill.inputs.labdata.load_lab validates it) as TestData."""
    frame, meta = labdata.load_lab(path)
    if meta["rows"] == 0:
        raise InputFileError(f"{path}: no readings (the table has a header only): nothing to diagnose")
    if meta["uncertainty_of"] == "eps_v":
        value, sigma = frame["eps_v"].to_numpy(float), frame["sigma_e"].to_numpy(float)
    else:
        value, sigma = _strain_from_void_ratio(path, frame)
    return TestData(test=meta["test"], path=path, protocol=load_protocol(meta["test"]),
                    stage=frame["stage"].to_numpy(int), phase=frame["phase"].tolist(),
                    sigma_v_kPa=frame["sigma_v_kPa"].to_numpy(float), time_h=frame["time_in_stage_h"].to_numpy(float),
                    value=value, sigma=sigma, row=np.arange(1, meta["rows"] + 1), meta=meta)


def load_dataset(paths, bands_kPa=DEFAULT_BANDS_KPA):
    """The lab tables of the diagnosis; a test given twice is an error naming both files."""
    tests = []
    for path in paths:
        t = load_test(path)
        twin = next((u for u in tests if u.test == t.test), None)
        if twin is not None:
            raise InputFileError(f"{path}: sidecar: test: {t.test} is also given by {twin.path}")
        tests.append(t)
    if not tests:
        raise InputFileError("no lab tables given")
    bands = tuple(float(b) for b in bands_kPa)
    if any(not math.isfinite(b) or b <= 0 for b in bands) or list(bands) != sorted(set(bands)):
        raise InputFileError(f"--bands {bands}: stress band edges in kPa, increasing, > 0")
    return Dataset(tests, bands)
