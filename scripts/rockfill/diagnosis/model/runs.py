"""Model runs for the diagnosis (docs/diagnosis.md). An evaluator is any callable that takes a
list of RunRequest and returns, for each, a dict of arrays at the request's points (eps_v, e,
sigma_v_kPa, broken_fraction) or None for a failed run. DEMEvaluator runs the DEM through the
study runner (rockfill.study.runner: local pool or dask, one folder per run key, resumable); tests use a
cheap analytic stand-in with the same interface (diagnosis.synthetic).

A reading is taken at (stage, time in stage). The protocol a run follows is the test's protocol
up to the last stage read, each stage cut at its reading times: the stage itself runs for the
first reading's hours, then holds (same target) run to the next readings, then a hold for what
is left of the stage's hours, so lab time (E2) advances as in the protocol."""
import hashlib
import json
import os
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from rockfill.inputs import params
from rockfill.common import csv_table
from rockfill.study import runner, table as studytable
from rockfill.common.atomic import atomic_write_text
from rockfill.diagnosis.model.candidates import SWITCHES

OUTPUTS = ("eps_v", "e", "sigma_v_kPa", "broken_fraction")


class RunFailed(RuntimeError):
    """A model run that the caller cannot do without failed; the message names the run and, for
    a DEM run, the log file that holds its traceback."""


@dataclass(frozen=True)
class RunRequest:
    test: str                 # test name (a protocol of data/protocols)
    points: tuple             # ((stage, time_h), ...): the readings to produce
    calibration: tuple = ()   # ((study parameter, value), ...)
    effects: tuple = ()       # ((effect parameter, engine value), ...), switches off when absent
    seed: int = 1             # specimen seed

    def effect_values(self):
        return dict(self.effects)


# An evaluator: RunRequests in, for each a dict of arrays at its points (OUTPUTS) or None (failed).
Evaluator = Callable[[list[RunRequest]], list[Optional[dict]]]


def _reading_times(points, last):
    times = {s: set() for s in range(last + 1)}
    for s, t in points:
        times[int(s)].add(float(t))
    return {s: sorted(ts) for s, ts in times.items()}


def _cut_stage(stage, times):
    """A protocol stage cut at its reading times: [(sub-stage, reading time or None), ...]."""
    hours = float(stage.get("hours", 0.0))
    if not times:
        return [(dict(stage), None)]
    first = dict(stage, hours=times[0])
    out = [(first, times[0])]
    for a, b in zip(times[:-1], times[1:]):
        out.append(({"phase": "hold", "hours": b - a}, b))
    if hours > times[-1]:
        out.append(({"phase": "hold", "hours": hours - times[-1]}, None))
    return out


def sub_protocol(protocol, points):
    """(protocol to run, curve row of each point): the protocol up to the last stage read, cut at
    the reading times (module docstring). Row 0 is seating (readings of stage 0, any time)."""
    last = max(int(s) for s, _ in points)
    times = _reading_times(points, last)
    stages, row_of = [], {(0, t): 0 for t in times[0]}
    for s in range(1, last + 1):
        for sub, t in _cut_stage(protocol["stages"][s - 1], times[s]):
            stages.append(sub)
            if t is not None:
                row_of[(s, t)] = len(stages)
    # the test's own name: the specimen is prepared with its bond stiffness (bond_stiffness_by_test)
    run = {"format": "rockfill-protocol/1", "name": protocol["name"],
           "description": f"{protocol['name']} to stage {last}, cut at the reading times (rockfill.diagnosis.model.runs)",
           "initial": dict(protocol["initial"]), "stages": stages}
    params.validate_protocol(run, f"{protocol['name']} cut at its readings")
    return run, [row_of[(int(s), float(t))] for s, t in points]


def failure_of(evaluator: Evaluator, request: RunRequest) -> str | None:
    """What an evaluator says of a request it returned None for (DEMEvaluator: the run, its error
    and its log, one line), or None if it says nothing (the stand-in)."""
    return getattr(evaluator, "failures", {}).get(request)


def at_points(curve_rows, rows):
    """The outputs of a run (curve rows as dicts) at the curve rows of the points."""
    return {k: np.array([float(curve_rows[i][k]) for i in rows]) for k in OUTPUTS}


# ---------------------------------------------------------------- the DEM, through the study runner
# The diagnosis's step cap per stage: at 32 and 100 grains it lets the seating and nearly every
# stage reach its target (50 000 left half the 32-grain seatings at 0.02-1.7 MPa, where E1 cannot
# collapse them; docs/results/diagnosis-size.md).
MAX_STAGE_STEPS = 200_000


class DEMEvaluator:
    """Runs requests as rows of a study (rockfill.study.runner.run_study) under out/: runs/KEY/ per run;
    a rerun finds finished runs by their key and reads them back (resume after interruption).

    scale, max_stage_steps: the specimen scale and the step cap per stage (docs/oedometer.md).
    workers / scheduler: the study runner's local pool or dask cluster (docs/study.md).
    settings: fixed effect shape parameters (e.g. weakeningSuction), the same in every run."""

    def __init__(self, out, scale=0.03, max_stage_steps=20000, base=None, specimens=None, workers=1,
                 scheduler=None, settings=None, progress=True, log=print):
        self.out = os.path.abspath(out)
        self.scale, self.max_stage_steps = float(scale), int(max_stage_steps)
        self.base = params.load_study() if base is None else base
        self.specimens = specimens or os.path.join(self.out, "specimens")
        self.workers, self.scheduler = workers, scheduler
        self.settings = dict(settings or {})
        self.progress, self.log = progress, log
        self.runs_done = 0
        self.failures = {}  # RunRequest -> one line: the run, its error, its log (the last call's failures)

    def _protocol_file(self, protocol):
        text = json.dumps(protocol, indent=1, sort_keys=True)
        path = os.path.join(self.out, "protocols", hashlib.sha256(text.encode()).hexdigest()[:16] + ".json")
        if not os.path.exists(path):
            atomic_write_text(path, text + "\n")
        return path

    def _columns(self, requests):
        calib = sorted({k for r in requests for k, _ in r.calibration})
        effects = list(SWITCHES) + sorted(set(self.settings) - set(SWITCHES))
        return calib, effects

    def _row(self, index, request, calib, effects, protocol_path):
        values = {"test": protocol_path, "seed": int(request.seed), "scale": self.scale}
        c = dict(request.calibration)
        for name in calib:
            values[name] = float(c[name]) if name in c else params.lookup(self.base, name)
        e = dict(self.settings, **request.effect_values())
        for name in effects:
            values["effect." + name] = float(e.get(name, 0.0))
        return studytable.Row(index, None, values)

    def __call__(self, requests):
        if not requests:
            return []
        calib, effects = self._columns(requests)
        rows, maps = [], []
        for i, r in enumerate(requests, start=1):
            run, point_rows = sub_protocol(params.load_protocol(r.test), r.points)
            rows.append(self._row(i, r, calib, effects, self._protocol_file(run)))
            maps.append(point_rows)
        table = studytable.Table(os.path.join(self.out, "design"), ["test", "seed", "scale"] + calib
                                 + ["effect." + e for e in effects], rows)
        rep = runner.run_study(table, os.path.join(self.out, "dem"), base=self.base, workers=self.workers,
                              scheduler=self.scheduler, max_stage_steps=self.max_stage_steps,
                              specimens=self.specimens, progress=self.progress, log=self.log)
        self.runs_done += len(rep.ran)
        return [self._outputs(req, res, m) for req, res, m in zip(requests, rep.results, maps)]

    def _outputs(self, request, result, point_rows):
        self.failures.pop(request, None)
        if result["status"] != "ok":
            log = f"; traceback in {result['log']}" if result.get("log") else ""
            self.failures[request] = (f"DEM run {result['key']} ({request.test}, seed {request.seed}) failed: "
                                      f"{result['error']}{log}")
            self.log(f"diagnosis: {self.failures[request]}")
            return None
        curve = csv_table.read_table(os.path.join(self.out, "dem", "runs", result["key"], "curve.csv")).rows()
        return at_points(curve, point_rows)
