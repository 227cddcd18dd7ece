"""Synthetic twins (docs/diagnosis.md): lab tables made by the model with a hidden effect (or
none), for validating the diagnosis on data whose answer is known.

The twin's curve is one model run on a specimen seed the diagnosis does not use (its packing is
the seed-to-seed noise a new specimen brings), plus independent lab noise N(0, sigma_e) on each
reading of eps_v. It is written as a lab table (rockfill-lab/1, read back by
rockfill.inputs.labdata.load_lab to check it) with a sidecar that does not name the effect; the truth
(effect, strength, seeds, noise levels) goes to a separate JSON file that the diagnosis never
reads. Optionally, replicate runs on other seeds record the seed-to-seed spread in the truth."""
from __future__ import annotations

import json
import math
import os
from typing import Iterable, Sequence

import numpy as np

import rockfill as rf

from rockfill.inputs import labdata
from rockfill.common import csv_table
from rockfill.common.atomic import atomic_write_text
from rockfill.inputs.params import InputFileError, load_protocol, protocol_names
from rockfill.diagnosis.model.candidates import SWITCHES
from rockfill.diagnosis.model.runs import Evaluator, RunFailed, RunRequest, failure_of

TRUTH_FORMAT = "rockfill-twin-truth/1"
HOLD_READINGS_H = (1.0, 6.0, 24.0, 120.0)


def reading_points(protocol: dict, last_stage: int | None = None,
                   hold_readings: Iterable[float] = HOLD_READINGS_H) -> list[tuple[int, float]]:
    """(stage, time) of the readings a twin has: seating, every stage end (time = its hours), and
    holds read at hold_readings hours too (creep)."""
    n = len(protocol["stages"]) if last_stage is None else int(last_stage)
    if not 1 <= n <= len(protocol["stages"]):
        raise InputFileError(f"--last-stage {last_stage}: the protocol {protocol['name']} has stages 1..{len(protocol['stages'])}")
    points = [(0, 0.0)]
    for s, st in enumerate(protocol["stages"][:n], start=1):
        hours = float(st.get("hours", 0.0))
        times = [t for t in hold_readings if t < hours] if st["phase"] == "hold" else []
        points += [(s, float(t)) for t in times] + [(s, hours)]
    return points


def carried(protocol: dict, stage: int, key: str) -> float:
    """The value of `key` (stress, relative_humidity) in force at the end of `stage`: a stage
    that does not set it keeps the one before (the protocol's initial value at seating)."""
    v = protocol["initial"][key]
    for st in protocol["stages"][:stage]:
        v = st.get(key, v)
    return v


def table_text(protocol: dict, points: Sequence[tuple[int, float]], eps: Sequence[float], e0: float, sigma_e: float,
               note: str) -> str:
    """The lab table: nominal (target) stresses, eps_v with noise, e consistent with it."""
    rows = []
    for (stage, t), x in zip(points, eps):
        phase = "seating" if stage == 0 else protocol["stages"][stage - 1]["phase"]
        rh = carried(protocol, stage, "relative_humidity")
        rows.append([protocol["name"], stage, phase, repr(carried(protocol, stage, "stress") / 1e3), repr(e0 - x * (1 + e0)),
                    repr(float(x)), repr(rh), repr(rf.kelvinSuction(rh, labdata.LAB_TEMPERATURE_K) / 1e6), repr(t),
                    repr(sigma_e), "measured", note])
    return csv_table.table_text(labdata.COLUMNS, rows)


def lab_specimen(test: str) -> dict:
    """The specimen sizes of the lab test a twin stands for (data/lab/TEST.json), so that its
    report gives lengths in mm of that specimen; none for a test without a lab sidecar."""
    path = os.path.join(labdata.LAB_DIR, f"{test}.json")
    return labdata.load_sidecar(path).get("specimen", {}) if os.path.isfile(path) else {}


def sidecar(test: str, csv_name: str) -> dict:
    specimen = lab_specimen(test)
    return {"format": labdata.LAB_FORMAT, "test": test, **({"specimen": specimen} if specimen else {}),
            "source": f"synthetic twin {csv_name}, made by scripts/make_twin.py (rockfill DEM or a stand-in); "
                      "what was hidden in it is in a separate truth file",
            "units": dict(labdata.UNITS), "uncertainty_of": "eps_v",
            "notes": "sigma_v_kPa: the protocol's nominal stress of the stage; eps_v: the model's strain at the "
                     "reading plus independent lab noise N(0, sigma_e); e = e0 - eps_v (1 + e0), e0 the model "
                     "specimen's void ratio at seating; time_in_stage_h: the reading's time in its stage."}


def check_test(test: str) -> str:
    """A twin's test must be one labdata reads (data/protocols/NAME.json)."""
    if os.path.isfile(test):
        name = load_protocol(test)["name"]
        if name not in protocol_names():
            raise InputFileError(f"{test}: protocol {name!r}: rockfill.inputs.labdata reads tables of the tests in "
                                 f"data/protocols only; install it there as {name}.json to make a twin of it")
        return name
    load_protocol(test)
    return test


def check_effect(effect: str | None, strength: float) -> dict[str, float]:
    if effect is None:
        return {}
    if effect not in SWITCHES:
        raise InputFileError(f"--effect {effect!r}: the hidden effect is a switch: {', '.join(SWITCHES)}")
    rf.Scene().setEffect(**{effect: strength})
    return {effect: float(strength)}


def twin_request(test: str, effect: str | None = None, strength: float = 0.0, seed: int = 101,
                 calibration: dict[str, float] | None = None, settings: dict[str, float] | None = None,
                 last_stage: int | None = None, hold_readings: Iterable[float] = HOLD_READINGS_H) -> RunRequest:
    """The model run a twin is read from (make_twin): so that many twins' runs can go to the
    evaluator at once."""
    name = check_test(test)
    points = tuple(reading_points(load_protocol(name), last_stage, hold_readings))
    effects = dict(settings or {}, **check_effect(effect, strength))
    return RunRequest(name, points, tuple(sorted((calibration or {}).items())), tuple(sorted(effects.items())),
                      int(seed))


def make_twin(evaluator: Evaluator, test: str, out_csv: str, effect: str | None = None, strength: float = 0.0,
              seed: int = 101, sigma_e: float = 1e-4, noise_seed: int = 0, calibration: dict[str, float] | None = None,
              settings: dict[str, float] | None = None, replicate_seeds: Iterable[int] = (),
              last_stage: int | None = None, hold_readings: Iterable[float] = HOLD_READINGS_H) -> dict:
    """Write a twin table (and sidecar) and its truth file (out_csv minus .csv plus .truth.json).
    Returns the truth document. Raises RunFailed, naming the run and its log, if the twin's run
    fails (a replicate run that fails is left out of the spread)."""
    if not (math.isfinite(sigma_e) and sigma_e > 0):
        raise InputFileError(f"--sigma-e {sigma_e!r}: a lab uncertainty must be > 0")
    seeds = [int(seed)] + [int(s) for s in replicate_seeds]
    requests = [twin_request(test, effect, strength, s, calibration, settings, last_stage, hold_readings)
                for s in seeds]
    name, points, effects = requests[0].test, requests[0].points, requests[0].effect_values()
    protocol = load_protocol(name)
    runs = evaluator(requests)
    if runs[0] is None:
        raise RunFailed(f"twin {out_csv}: " + (failure_of(evaluator, requests[0])
                                               or f"its run (seed {seed}) failed (the evaluator gave no reason)"))
    rng = np.random.default_rng(noise_seed)
    clean = np.asarray(runs[0]["eps_v"], float)
    noisy = clean + sigma_e * rng.standard_normal(len(clean))
    noisy[[i for i, (s, _) in enumerate(points) if s == 0]] = 0.0  # eps_v is 0 at seating by definition
    e0 = float(runs[0]["e"][0])
    base = os.path.splitext(out_csv)[0]
    atomic_write_text(out_csv, table_text(protocol, points, noisy, e0, sigma_e, "synthetic twin"))
    atomic_write_text(base + ".json", json.dumps(sidecar(name, os.path.basename(out_csv)), indent=2) + "\n")
    labdata.load_lab(out_csv)  # the twin must be a valid lab table
    truth = truth_doc(name, effect, strength, effects, seeds, sigma_e, noise_seed, calibration, runs, clean)
    atomic_write_text(base + ".truth.json", json.dumps(truth, indent=2, sort_keys=True) + "\n")
    return truth


def truth_doc(test: str, effect: str | None, strength: float, effects: dict[str, float], seeds: Sequence[int],
              sigma_e: float, noise_seed: int, calibration: dict[str, float] | None, runs: Sequence[dict | None],
              clean: np.ndarray) -> dict:
    reps = [np.asarray(r["eps_v"], float) for r in runs[1:] if r is not None]
    spread = np.std(reps, axis=0, ddof=1) if len(reps) >= 2 else None
    return {"format": TRUTH_FORMAT, "test": test, "hidden_effect": effect,
            "hidden_strength": float(strength) if effect else 0.0, "effects": effects,
            "twin_seed": seeds[0], "replicate_seeds": seeds[1:], "noise_seed": int(noise_seed), "sigma_e": sigma_e,
            "calibration": dict(calibration or {}), "clean_eps_v": clean.tolist(),
            "seed_spread_eps_v": None if spread is None else spread.tolist(),
            "median_seed_spread": None if spread is None else float(np.median(spread))}
