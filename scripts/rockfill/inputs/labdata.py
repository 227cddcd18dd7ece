"""Lab data for the gap diagnosis (docs/lab-data.md): one CSV table per test (data/lab/TEST.csv)
with a JSON sidecar (data/lab/TEST.json, format rockfill-lab/1), and the study's reported facts
(data/lab/study_facts.json, format rockfill-facts/1).

Every validation error is an InputFileError whose message names the file, the place (data row,
1-based, or fact) and the field, as the other loaders of rockfill.inputs.params do."""
from __future__ import annotations

import csv
import io
import math
import os
from typing import TYPE_CHECKING, Mapping

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

from rockfill import kelvinSuction, relativeHumidityFromSuction
from rockfill.inputs.params import (DATA, PHASES, InputFileError, finite_number, load_protocol, protocol_names, read_json,
                                    read_text, short_repr)

LAB_DIR = os.path.join(DATA, "lab")
LAB_FORMAT = "rockfill-lab/1"
FACTS_FORMAT = "rockfill-facts/1"
FACTS_FILE = os.path.join(LAB_DIR, "study_facts.json")

# Stage 0 is the seating of every protocol; the other labels are the protocol's own phases.
LAB_PHASES = ("seating",) + PHASES
ROW_KINDS = ("measured", "reported")
OBSERVABLES = ("e", "eps_v")
HUMIDITY_COLUMNS = ("rh", "suction_MPa")
REQUIRED_COLUMNS = ("test", "stage", "phase", "sigma_v_kPa", "time_in_stage_h", "sigma_e", "kind")
COLUMNS = ("test", "stage", "phase", "sigma_v_kPa", "e", "eps_v", "rh", "suction_MPa", "time_in_stage_h",
           "sigma_e", "kind", "note")
UNITS = {"sigma_v_kPa": "kPa", "e": "-", "eps_v": "-", "rh": "fraction", "suction_MPa": "MPa",
         "time_in_stage_h": "h", "sigma_e": "-"}
LAB_TEMPERATURE_K = 293.15  # Kelvin's law at 20 C, as docs/suction.md

# Load-cell noise: a loading reading may fall below the previous one by this much (and an
# unloading one rise) without being called non-monotone.
SIGMA_V_NOISE_KPA = 0.5
SIGMA_V_NOISE_RELATIVE = 0.005

SIDECAR_FIELDS = ("format", "test", "source", "units", "uncertainty_of", "notes", "specimen", "specimen_cv", "example")
SPECIMEN_CV_MAX = 1.0  # specimen_cv: the relative spread of strain increments between lab specimens, [0, 1)
FACT_FIELDS = ("id", "kind", "origin", "tests", "stages", "sigma_v_kPa", "quantity", "relation", "value", "unit",
               "sigma", "inputs", "derivation", "quote", "uncertainty_note")
FACT_RELATIONS = ("eq", "lt", "gt", "order")
FACT_ORIGINS = ("lab", "numerical")


def _bad(path, where, field, msg):
    raise InputFileError(f"{path}: {where}: {field}: {msg}")


# ---------------------------------------------------------------- the sidecar
def sidecar_path(csv_path: str) -> str:
    return os.path.splitext(csv_path)[0] + ".json"


def load_sidecar(path: str) -> dict:
    """The JSON sidecar of a lab table, validated (format, test, source, units, uncertainty_of, notes)."""
    meta = read_json(path)
    if not isinstance(meta, dict):
        raise InputFileError(f"{path}: top level: must be a JSON object")
    if meta.get("format") != LAB_FORMAT:
        _bad(path, "sidecar", "format", f"{short_repr(meta.get('format'))}: expected '{LAB_FORMAT}'")
    unknown = sorted(set(meta) - set(SIDECAR_FIELDS))
    if unknown:
        _bad(path, "sidecar", unknown[0], f"unknown field (allowed: {', '.join(SIDECAR_FIELDS)})")
    _check_known_test(path, "sidecar", meta.get("test"))
    for field in ("source", "notes"):
        if not isinstance(meta.get(field), str) or not meta[field].strip():
            _bad(path, "sidecar", field, "missing or empty (a text)")
    if meta.get("uncertainty_of") not in OBSERVABLES:
        _bad(path, "sidecar", "uncertainty_of",
             f"{short_repr(meta.get('uncertainty_of'))}: allowed {', '.join(OBSERVABLES)} (the observable sigma_e is the s.d. of)")
    _check_units(path, meta.get("units"))
    _check_specimen(path, meta.get("specimen", {}))
    cv = meta.get("specimen_cv", 0.0)
    if not finite_number(cv) or not 0 <= cv < SPECIMEN_CV_MAX:
        _bad(path, "sidecar", "specimen_cv", f"{short_repr(cv)}: the lab specimens' relative spread of each strain "
             f"increment (s.d. / mean, from repeat tests): a number in [0, {SPECIMEN_CV_MAX:g})")
    if not isinstance(meta.get("example", False), bool):
        _bad(path, "sidecar", "example", f"{short_repr(meta.get('example'))}: true for a table made up as an example")
    return meta


def _check_specimen(path, specimen):
    """Optional specimen sizes, e.g. {"height_mm": 474, "diameter_mm": 500}."""
    if not isinstance(specimen, dict):
        _bad(path, "sidecar", "specimen", "must be an object of size_mm: value")
    for k, v in specimen.items():
        if not k.endswith("_mm") or not finite_number(v) or v <= 0:
            _bad(path, "sidecar", f"specimen.{k}", f"{short_repr(v)}: sizes are NAME_mm: a number > 0")


def _check_units(path, units):
    """The loader converts nothing: each unit given must be the column's own."""
    if not isinstance(units, dict):
        _bad(path, "sidecar", "units", "missing (an object of column: unit)")
    for col, unit in units.items():
        if col not in UNITS:
            _bad(path, "sidecar", f"units.{col}", f"not a numeric column (known: {', '.join(UNITS)})")
        if unit != UNITS[col]:
            _bad(path, "sidecar", f"units.{col}", f"{short_repr(unit)}: this column is in {UNITS[col]!r} (no conversion)")


def _check_known_test(path, where, test):
    known = protocol_names()
    if test not in known:
        _bad(path, where, "test", f"{short_repr(test)}: no protocol for this test (known: {', '.join(known)})")
    return test


# ---------------------------------------------------------------- the table
def _read_table(path):
    """Header and data rows of a CSV file (every row as many cells as the header)."""
    rows = list(csv.reader(io.StringIO(read_text(path), newline="")))
    rows = [r for r in rows if any(c.strip() for c in r)]  # blank lines are not rows
    if not rows:
        raise InputFileError(f"{path}: empty file (needs a header row: {', '.join(REQUIRED_COLUMNS)}, ...)")
    header = [c.strip().lstrip("\ufeff") for c in rows[0]]  # a spreadsheet's byte-order mark is not a name
    for i, r in enumerate(rows[1:], start=1):
        if len(r) != len(header):
            _bad(path, f"row {i}", "cells", f"{len(r)} cells, the header has {len(header)}")
    return header, [dict(zip(header, (c.strip() for c in r))) for r in rows[1:]]


def _check_columns(path, header, uncertainty_of):
    where = "header"
    duplicated = sorted({c for c in header if header.count(c) > 1})
    if duplicated:
        _bad(path, where, duplicated[0], "column given twice")
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        _bad(path, where, missing[0], f"missing column (missing: {', '.join(missing)})")
    unknown = [c for c in header if c not in COLUMNS]
    if unknown:
        _bad(path, where, unknown[0], f"unknown column (allowed: {', '.join(COLUMNS)})")
    if not any(c in header for c in OBSERVABLES):
        _bad(path, where, "e", "missing column: a table needs e or eps_v (or both)")
    if uncertainty_of not in header:
        _bad(path, where, uncertainty_of, "missing column: the sidecar says sigma_e is its uncertainty")
    if not any(c in header for c in HUMIDITY_COLUMNS):
        _bad(path, where, "rh", "missing column: a table needs rh or suction_MPa (or both)")


def _number(path, where, field, text, allow_nan=False):
    if text == "" or text.lower() == "nan":
        if allow_nan:
            return math.nan
        _bad(path, where, field, "missing value")
    try:
        v = float(text)
    except ValueError:
        _bad(path, where, field, f"{short_repr(text)} is not a number")
    if not math.isfinite(v):
        _bad(path, where, field, f"{short_repr(text)} is not finite")
    return v


def _integer(path, where, field, text):
    try:
        return int(text)
    except ValueError:
        _bad(path, where, field, f"{short_repr(text)} is not an integer")


def _parse_row(path, i, cells, uncertainty_of):
    """One data row as typed values; checks each field on its own."""
    where = f"row {i}"
    row = {"test": cells["test"], "phase": cells["phase"], "kind": cells["kind"], "note": cells.get("note", "")}
    row["stage"] = _integer(path, where, "stage", cells["stage"])
    for field in ("sigma_v_kPa", "time_in_stage_h", "sigma_e"):
        row[field] = _number(path, where, field, cells[field])
    for field in OBSERVABLES + HUMIDITY_COLUMNS:
        optional = field != uncertainty_of
        row[field] = _number(path, where, field, cells[field], allow_nan=optional) if field in cells else math.nan
    if row["kind"] not in ROW_KINDS:
        _bad(path, where, "kind", f"{short_repr(row['kind'])}: allowed {', '.join(ROW_KINDS)}")
    if row["phase"] not in LAB_PHASES:
        _bad(path, where, "phase", f"{short_repr(row['phase'])}: unknown phase label (allowed: {', '.join(LAB_PHASES)})")
    if row["sigma_e"] <= 0:
        _bad(path, where, "sigma_e", f"{row['sigma_e']!r}: an uncertainty (1 s.d.) must be > 0")
    if row["sigma_v_kPa"] < 0:
        _bad(path, where, "sigma_v_kPa", f"{row['sigma_v_kPa']!r}: must be >= 0 (compression positive)")
    if row["time_in_stage_h"] < 0:
        _bad(path, where, "time_in_stage_h", f"{row['time_in_stage_h']!r}: must be >= 0")
    _check_humidity(path, where, row)
    return row


def _check_humidity(path, where, row):
    rh, psi = row["rh"], row["suction_MPa"]
    if math.isnan(rh) and math.isnan(psi):
        _bad(path, where, "rh", "missing value: give rh or suction_MPa")
    if not math.isnan(rh) and not 0 < rh <= 1:
        _bad(path, where, "rh", f"{rh!r}: a relative humidity is a fraction in (0, 1] (50 % is 0.5)")
    if not math.isnan(psi) and psi < 0:
        _bad(path, where, "suction_MPa", f"{psi!r}: a suction must be >= 0")


def _check_against_protocol(path, i, row, test, protocol):
    where = f"row {i}"
    if row["test"] != test:
        _check_known_test(path, where, row["test"])
        _bad(path, where, "test", f"{short_repr(row['test'])}: the sidecar says this table is {test}")
    n = len(protocol["stages"])
    if not 0 <= row["stage"] <= n:
        _bad(path, where, "stage", f"{row['stage']}: outside the protocol of {test} (0 = seating, 1..{n})")
    expected = "seating" if row["stage"] == 0 else protocol["stages"][row["stage"] - 1]["phase"]
    if row["phase"] != expected:
        _bad(path, where, "phase", f"{row['phase']!r}: stage {row['stage']} of {test} is a {expected} stage")


def _check_order(path, rows):
    """Rows in test order: stages do not go back, time runs forward within a stage, and sigma_v
    is monotone within each run of loading/reloading (up) or unloading (down) rows."""
    for i in range(2, len(rows) + 1):
        prev, row = rows[i - 2], rows[i - 1]
        where = f"row {i}"
        if row["stage"] < prev["stage"]:
            _bad(path, where, "stage", f"{row['stage']} after stage {prev['stage']}: rows must be in test order")
        if row["stage"] == prev["stage"] and row["time_in_stage_h"] < prev["time_in_stage_h"]:
            _bad(path, where, "time_in_stage_h",
                 f"{row['time_in_stage_h']!r} after {prev['time_in_stage_h']!r} in the same stage: time goes back")
        if row["phase"] == prev["phase"]:
            _check_monotone_stress(path, where, row["phase"], prev["sigma_v_kPa"], row["sigma_v_kPa"])


def _check_monotone_stress(path, where, phase, before, now):
    slack = max(SIGMA_V_NOISE_KPA, SIGMA_V_NOISE_RELATIVE * abs(before))
    if phase in ("loading", "reloading") and now < before - slack:
        _bad(path, where, "sigma_v_kPa", f"{now!r} after {before!r}: sigma_v decreases within a {phase} phase")
    if phase == "unloading" and now > before + slack:
        _bad(path, where, "sigma_v_kPa", f"{now!r} after {before!r}: sigma_v increases within an unloading phase")


def _fill_humidity(frame):
    """Each row gets both rh and suction_MPa (Kelvin's law at 20 C) where one was left blank."""
    rh, psi = frame["rh"].to_numpy(float), frame["suction_MPa"].to_numpy(float)
    frame["rh"] = [relativeHumidityFromSuction(p * 1e6, LAB_TEMPERATURE_K) if math.isnan(r) else r for r, p in zip(rh, psi)]
    frame["suction_MPa"] = [kelvinSuction(r, LAB_TEMPERATURE_K) / 1e6 if math.isnan(p) else p for r, p in zip(rh, psi)]


def load_lab(path: str, sidecar: str | None = None) -> tuple[pd.DataFrame, dict]:
    """A lab table and its sidecar: (pandas DataFrame with the columns of COLUMNS, metadata dict).
    Raises InputFileError naming the file, the row (1-based data row) and the field."""
    import pandas as pd
    sidecar = sidecar or sidecar_path(path)
    meta = load_sidecar(sidecar)
    test, uncertainty_of = meta["test"], meta["uncertainty_of"]
    protocol = load_protocol(test)
    header, cells = _read_table(path)
    _check_columns(path, header, uncertainty_of)
    rows = [_parse_row(path, i, c, uncertainty_of) for i, c in enumerate(cells, start=1)]
    for i, row in enumerate(rows, start=1):
        _check_against_protocol(path, i, row, test, protocol)
    _check_order(path, rows)
    frame = pd.DataFrame(rows, columns=COLUMNS)
    frame["stage"] = frame["stage"].astype(int)
    for col in UNITS:
        frame[col] = frame[col].astype(float)
    _fill_humidity(frame)
    return frame, dict(meta, path=path, sidecar=sidecar, rows=len(rows),
                       measured_rows=int((frame["kind"] == "measured").sum()))


def lab_tables(folder: str = LAB_DIR) -> list[str]:
    """The CSV tables of a lab folder, by file name (each with its sidecar next to it)."""
    return sorted(os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".csv"))


def load_all_lab(folder: str = LAB_DIR) -> dict[str, tuple[pd.DataFrame, dict]]:
    """{test: (DataFrame, metadata)} for every table of the folder; a test given twice is an error."""
    out = {}
    for path in lab_tables(folder):
        frame, meta = load_lab(path)
        if meta["test"] in out:
            raise InputFileError(f"{path}: sidecar: test: {meta['test']} is also in {out[meta['test']][1]['path']}")
        out[meta["test"]] = (frame, meta)
    return out


# ---------------------------------------------------------------- the reported facts
def load_facts(path: str = FACTS_FILE) -> dict:
    """The study's reported facts (rockfill-facts/1), validated; returns the document (a dict
    whose "facts" is a list of fact objects)."""
    doc = read_json(path)
    if not isinstance(doc, dict):
        raise InputFileError(f"{path}: top level: must be a JSON object")
    if doc.get("format") != FACTS_FORMAT:
        _bad(path, "document", "format", f"{short_repr(doc.get('format'))}: expected '{FACTS_FORMAT}'")
    if not isinstance(doc.get("source"), str) or not doc["source"].strip():
        _bad(path, "document", "source", "missing or empty (a text)")
    facts = doc.get("facts")
    if not isinstance(facts, list) or not facts:
        _bad(path, "document", "facts", "missing or empty (a list of facts)")
    seen = set()
    for i, fact in enumerate(facts, start=1):
        _check_fact(path, i, fact)
        if fact["id"] in seen:
            _bad(path, f"fact {i}", "id", f"{fact['id']!r} given twice")
        seen.add(fact["id"])
    return doc


def _fact_text(path, where, fact, field):
    if not isinstance(fact.get(field), str) or not fact[field].strip():
        _bad(path, where, field, "missing or empty (a text)")


def _check_fact(path, i, fact):
    where = f"fact {i}"
    if not isinstance(fact, dict):
        _bad(path, where, "fact", "must be a JSON object")
    _fact_text(path, where, fact, "id")
    where = f"fact {i} ({fact['id']})"
    unknown = sorted(set(fact) - set(FACT_FIELDS))
    if unknown:
        _bad(path, where, unknown[0], f"unknown field (allowed: {', '.join(FACT_FIELDS)})")
    for field in ("quantity", "quote", "uncertainty_note"):
        _fact_text(path, where, fact, field)
    if fact.get("kind") != "reported":
        _bad(path, where, "kind", f"{short_repr(fact.get('kind'))}: a fact is a statement of the study: 'reported'")
    if fact.get("origin") not in FACT_ORIGINS:
        _bad(path, where, "origin", f"{short_repr(fact.get('origin'))}: allowed {', '.join(FACT_ORIGINS)} "
             "(lab: the study's tests; numerical: the study's own DEM)")
    tests = fact.get("tests")
    if not isinstance(tests, list) or not tests:
        _bad(path, where, "tests", "missing or empty (a list of test ids)")
    for test in tests:
        _check_known_test(path, where, test)
    _check_fact_stages(path, where, fact.get("stages"), tests)
    sv = fact.get("sigma_v_kPa")
    if sv is not None and (not finite_number(sv) or sv <= 0):
        _bad(path, where, "sigma_v_kPa", f"{short_repr(sv)}: a stress in kPa > 0, or null")
    _check_fact_value(path, where, fact)


def _check_fact_stages(path, where, stages, tests):
    if not isinstance(stages, list):
        _bad(path, where, "stages", f"{short_repr(stages)}: a list of stage numbers of the protocol")
    for test in tests:
        n = len(load_protocol(test)["stages"])
        for s in stages:
            if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s <= n:
                _bad(path, where, "stages", f"{short_repr(s)}: outside the protocol of {test} (0 = seating, 1..{n})")


def _check_fact_value(path, where, fact):
    rel, value, sigma = fact.get("relation"), fact.get("value"), fact.get("sigma")
    if rel not in FACT_RELATIONS:
        _bad(path, where, "relation", f"{short_repr(rel)}: allowed {', '.join(FACT_RELATIONS)}")
    if rel == "order":
        known = protocol_names()
        if not isinstance(value, list) or len(value) < 2 or len(set(map(str, value))) != len(value) \
                or any(v not in known for v in value):
            _bad(path, where, "value", f"{short_repr(value)}: an ordering is a list of two or more distinct test ids")
        if sigma is not None:
            _bad(path, where, "sigma", "an ordering has no numeric uncertainty: null (say why in uncertainty_note)")
        return
    if not finite_number(value):
        _bad(path, where, "value", f"{short_repr(value)} is not a finite number")
    if not finite_number(sigma) or sigma <= 0:
        _bad(path, where, "sigma", f"{short_repr(sigma)}: an uncertainty (1 s.d.) must be a finite number > 0")
    if not isinstance(fact.get("unit"), str):
        _bad(path, where, "unit", "missing (a text; '-' for a ratio)")


def facts_by_id(doc: dict) -> dict[str, dict]:
    return {f["id"]: f for f in doc["facts"]}


def fact_zscore(fact: dict, predicted: float, sigma_model: float = 0.0) -> float:
    """How far a prediction sits from a quantitative fact, in standard deviations combining the
    fact's uncertainty and the model's: for 'eq' the signed z, for 'lt'/'gt' the one-sided excess
    (0 when the bound holds)."""
    if fact["relation"] == "order":
        raise ValueError(f"fact {fact['id']} is an ordering: compare ranks, not a z-score")
    z = (predicted - fact["value"]) / math.hypot(fact["sigma"], sigma_model)
    if fact["relation"] == "lt":
        return max(z, 0.0)
    if fact["relation"] == "gt":
        return min(z, 0.0)
    return z


def order_holds(fact: dict, values: Mapping[str, float]) -> bool:
    """Whether {test: value} ranks the tests as an 'order' fact does (first = largest)."""
    ranked = [values[t] for t in fact["value"]]
    return bool(np.all(np.diff(ranked) < 0))
