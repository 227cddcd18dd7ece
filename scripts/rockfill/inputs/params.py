"""Study parameters (data/study.json) and protocols (data/protocols/*.json): loading with
validation, and overrides by dotted name. Each error names the file, the field and the value."""
from __future__ import annotations

import copy
import json
import math
import os
from typing import Any, Iterable

from rockfill import EFFECT_PARAMETERS, repoRoot

DATA = os.path.join(repoRoot(), "data")
PROTOCOLS = os.path.join(DATA, "protocols")
PHASES = ("loading", "unloading", "reloading", "wetting", "drying", "hold")


class InputFileError(ValueError):
    """A malformed input file: the message names the file, the place and the field."""


def _bad(path, where, msg):
    raise InputFileError(f"{path}: {where}: {msg}")


def read_text(path: str) -> str:
    """A UTF-8 text file's content; InputFileError naming the file if it cannot be read."""
    try:
        with open(path, encoding="utf-8") as f:
            return f.read()
    except FileNotFoundError:
        raise InputFileError(f"{path}: no such file") from None
    except UnicodeDecodeError as e:
        raise InputFileError(f"{path}: not a UTF-8 text file (byte {e.start})") from None
    except OSError as e:
        raise InputFileError(f"{path}: cannot be read ({e.strerror or e})") from None


def read_json(path: str) -> Any:
    text = read_text(path)
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise InputFileError(f"{path}: not valid JSON ({e.msg} at line {e.lineno}, column {e.colno})") from None
    except (ValueError, RecursionError) as e:  # e.g. an integer of more than 4300 digits, or nesting too deep
        raise InputFileError(f"{path}: not valid JSON ({type(e).__name__}: {e})") from None


def _num(path, where, v, lo=None, hi=None, lo_open=False):
    if not finite_number(v):
        _bad(path, where, f"{short_repr(v)} is not a finite number")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        _bad(path, where, f"{v!r} out of range: must be {'>' if lo_open else '>='} {lo}")
    if hi is not None and v > hi:
        _bad(path, where, f"{v!r} out of range: must be <= {hi}")
    return float(v)


def finite_number(v: object) -> bool:
    """A real number (not a bool), finite and within the range of a float."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:  # an integer too large for a float
        return False


def short_repr(v: object, n: int = 60) -> str:
    """repr(v), cut to n characters (an input's bad value can be a whole document)."""
    try:
        r = repr(v)
    except ValueError:  # an integer of more than 4300 digits
        return "an integer too long to print"
    return r if len(r) <= n else r[:n] + "..."


# ---------------------------------------------------------------- study parameters
POSITIVE = {
    "box.height", "box.width", "grains.radius_min", "grains.radius_max", "grains.undersize", "grains.subdisk_ratio",
    "grains.clump_size", "density", "generation.normal_stiffness", "generation.wall_stiffness",
    "preparation.normal_stiffness", "preparation.wall_stiffness", "preparation.bond_stiffness",
    "preparation.bond_strength", "preparation.radius_multiplier", "preparation.wall_speed",
    "test.normal_stiffness",
    "test.wall_stiffness", "test.bond_strength", "test.radius_multiplier", "loading.wall_speed",
    "loading.stress_tolerance", "loading.unbalanced_force", "loading.servo_band", "loading.max_inertial_number"}
# Density scaling factors: 1 (off) up to this (docs/engine.md).
SCALING = {"preparation.density_scaling", "loading.density_scaling"}
MAX_DENSITY_SCALING = 1e8
# Bond units: stiffness and strength in one convention (docs/study-parameters.md).
BOND_UNITS = {"N/m": "N", "Pa/m": "Pa"}
NONNEGATIVE = {"generation.friction", "generation.shear_stiffness", "preparation.friction", "preparation.coordination",
               "preparation.shear_stiffness", "test.friction", "test.shear_stiffness", "test.wall_friction",
               "grains.clump_size_tolerance", "loading.damping"}


MISSING = object()


def lookup(p: dict, dotted: str) -> Any:
    """p["a"]["b"] for "a.b", or MISSING where a group is absent or not an object."""
    node = p
    for k in dotted.split("."):
        if not isinstance(node, dict) or k not in node:
            return MISSING
        node = node[k]
    return node


def has_parameter(p: dict, name: str) -> bool:
    """Whether the dotted name ('test.friction') is a parameter of p, not a group."""
    v = lookup(p, name)
    return v is not MISSING and not isinstance(v, dict)


def validate_study(p: Any, path: str = "study parameters") -> dict:
    if not isinstance(p, dict):
        _bad(path, "top level", "must be a JSON object")
    if p.get("format") != "rockfill-study/1":
        _bad(path, "format", f"{short_repr(p.get('format'))}: expected 'rockfill-study/1'")
    flat = {k: lookup(p, k) for k in POSITIVE | NONNEGATIVE | SCALING}
    for k in sorted(flat):
        if flat[k] is MISSING:
            _bad(path, k, "missing")
        if k in SCALING:
            _num(path, k, flat[k], lo=1.0, hi=MAX_DENSITY_SCALING)
        else:
            _num(path, k, flat[k], lo=0.0, lo_open=k in POSITIVE)
    if flat["grains.radius_min"] > flat["grains.radius_max"]:
        _bad(path, "grains.radius_min", f"{flat['grains.radius_min']} > radius_max {flat['grains.radius_max']}")
    if flat["grains.undersize"] > 1:
        _bad(path, "grains.undersize", f"{flat['grains.undersize']}: must be in (0, 1]")
    if flat["grains.subdisk_ratio"] > 0.5:
        _bad(path, "grains.subdisk_ratio", f"{flat['grains.subdisk_ratio']}: must be in (0, 0.5]")
    if flat["loading.damping"] > 1:
        _bad(path, "loading.damping", f"{flat['loading.damping']}: must be in [0, 1]")
    if flat["loading.servo_band"] > 10:
        _bad(path, "loading.servo_band", f"{flat['loading.servo_band']}: must be in (0, 10]")
    for k, least in (("max_steps", 1000), ("relax_steps", 0)):
        ms = p["preparation"].get(k)
        if isinstance(ms, bool) or not isinstance(ms, int) or ms < least:
            _bad(path, f"preparation.{k}", f"{short_repr(ms)}: must be an integer >= {least}")
    if flat["preparation.coordination"] > 12:
        _bad(path, "preparation.coordination", f"{flat['preparation.coordination']}: must be in [0, 12] contacts per grain")

    if p["loading"].get("stage_end") not in ("stress", "equilibrium"):
        _bad(path, "loading.stage_end", f"{short_repr(p['loading'].get('stage_end'))}: allowed 'stress' (a stage ends when the "
             f"walls carry its target, at the loading rate) or 'equilibrium' (and the packing is at rest)")
    c = p["grains"].get("count")
    if isinstance(c, bool) or not isinstance(c, int) or c < 1:
        _bad(path, "grains.count", f"{short_repr(c)}: must be an integer >= 1")
    if p["grains"].get("radius_distribution") not in ("log-uniform", "uniform"):
        _bad(path, "grains.radius_distribution", f"{short_repr(p['grains'].get('radius_distribution'))}: allowed 'log-uniform', 'uniform'")
    _check_bond_units(p, path)
    bst = p.get("bond_stiffness_by_test", {})
    if not isinstance(bst, dict):
        _bad(path, "bond_stiffness_by_test", f"{short_repr(bst)}: must be an object of test name: stiffness")
    for name, v in bst.items():
        _num(path, f"bond_stiffness_by_test.{name}", v, lo=0.0, lo_open=True)
    return p


def _check_bond_units(p, path):
    """Bond stiffness and strength must be given in one convention: per bond (N/m, N: the force
    stiffness and breaking force of a bond of the specimen's mean size) or per area (Pa/m, Pa:
    the law's stress per displacement and stress). Mixing them is what made a bond's breaking
    stretch sigma_c / k_n 28 mm, ten sub-disk radii (docs/study-parameters.md)."""
    ks, fs = p.get("bond_stiffness_units", MISSING), p.get("bond_strength_units", MISSING)
    for name, v, allowed in (("bond_stiffness_units", ks, tuple(BOND_UNITS)), ("bond_strength_units", fs,
                                                                                tuple(BOND_UNITS.values()))):
        if v is MISSING:
            _bad(path, name, f"missing: the unit of the bond {name.split('_')[1]} values ({', '.join(map(repr, allowed))})")
        if v not in allowed:
            _bad(path, name, f"{short_repr(v)}: allowed {', '.join(map(repr, allowed))}")
    if BOND_UNITS[ks] != fs:
        _bad(path, "bond_strength_units", f"{fs!r} with bond_stiffness_units {ks!r}: inconsistent; a stiffness in {ks} goes "
             f"with a strength in {BOND_UNITS[ks]!r} (per bond N/m and N, or per area Pa/m and Pa)")


def load_study(path: str | None = None) -> dict:
    path = path or os.path.join(DATA, "study.json")
    return validate_study(read_json(path), path)


def parse_effects(items: Iterable[str] | None) -> dict[str, float]:
    """Effect switches from 'name=value' strings (names in rockfill.EFFECT_PARAMETERS)."""
    out = {}
    for it in items or []:
        if "=" not in it:
            raise InputFileError(f"--effect {it!r}: expected name=value, e.g. --effect weakeningLoss=0.3")
        k, v = it.split("=", 1)
        if k not in EFFECT_PARAMETERS:
            raise InputFileError(f"--effect {k}: unknown effect parameter; known: {', '.join(EFFECT_PARAMETERS)}")
        try:
            out[k] = int(v) if k == "weibullSeed" else float(v)
        except ValueError:
            raise InputFileError(f"--effect {k}={v!r}: not a number") from None
    return out


def override(p: dict, assignments: Iterable[str] | None) -> dict:
    """Apply 'a.b=value' overrides (value parsed as JSON, else kept as a string) to a copy."""
    q = copy.deepcopy(p)
    for a in assignments or []:
        if "=" not in a:
            raise InputFileError(f"override {a!r}: expected name=value, e.g. test.friction=0.4")
        name, raw = a.split("=", 1)
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        node = q
        keys = name.strip().split(".")
        for k in keys[:-1]:
            if not isinstance(node.get(k), dict):
                raise InputFileError(f"override {name}: no parameter group '{k}'")
            node = node[k]
        if keys[-1] not in node:
            raise InputFileError(f"override {name}: no such parameter (known in this group: {', '.join(sorted(node))})")
        node[keys[-1]] = value
    return validate_study(q, "parameters after overrides")


# ---------------------------------------------------------------- protocols
def validate_protocol(p: Any, path: str = "protocol") -> dict:
    if not isinstance(p, dict):
        _bad(path, "top level", "must be a JSON object")
    if p.get("format") != "rockfill-protocol/1":
        _bad(path, "format", f"{short_repr(p.get('format'))}: expected 'rockfill-protocol/1'")
    if not isinstance(p.get("name"), str) or not p["name"]:
        _bad(path, "name", "missing or empty")
    init = p.get("initial")
    if not isinstance(init, dict):
        _bad(path, "initial", "missing (needs relative_humidity and stress)")
    for k in ("relative_humidity", "stress"):
        if k not in init:
            _bad(path, f"initial.{k}", "missing")
    _num(path, "initial.relative_humidity", init["relative_humidity"], lo=0.0, hi=1.0, lo_open=True)
    _num(path, "initial.stress", init["stress"], lo=0.0, lo_open=True)
    stages = p.get("stages")
    if not isinstance(stages, list) or not stages:
        _bad(path, "stages", "missing or empty")
    for i, s in enumerate(stages):
        where = f"stage {i + 1}"
        if not isinstance(s, dict):
            _bad(path, where, "must be an object")
        ph = s.get("phase")
        if ph not in PHASES:
            _bad(path, f"{where}.phase", f"{short_repr(ph)}: allowed {', '.join(PHASES)}")
        unknown = set(s) - {"phase", "stress", "relative_humidity", "hours", "label"}
        if unknown:
            _bad(path, where, f"unknown field(s) {', '.join(sorted(unknown))}")
        if ph in ("loading", "unloading", "reloading"):
            if "stress" not in s:
                _bad(path, f"{where}.stress", f"missing (a {ph} stage needs a target stress in Pa)")
            _num(path, f"{where}.stress", s["stress"], lo=0.0, lo_open=True)
        elif "stress" in s:
            _bad(path, f"{where}.stress", f"a {ph} stage keeps the stress; remove it")
        if ph in ("wetting", "drying"):
            if "relative_humidity" not in s:
                _bad(path, f"{where}.relative_humidity", f"missing (a {ph} stage sets the humidity)")
            _num(path, f"{where}.relative_humidity", s["relative_humidity"], lo=0.0, hi=1.0, lo_open=True)
        elif "relative_humidity" in s:
            _bad(path, f"{where}.relative_humidity", "only wetting/drying stages change the humidity")
        if ph == "hold" and "hours" not in s:
            _bad(path, f"{where}.hours", "missing (a hold stage needs its duration)")
        if "hours" in s:
            _num(path, f"{where}.hours", s["hours"], lo=0.0)
    return p


def protocol_names() -> list[str]:
    return sorted(f[:-5] for f in os.listdir(PROTOCOLS) if f.endswith(".json"))


def load_protocol(name_or_path: str) -> dict:
    """A protocol by name (data/protocols/NAME.json) or by path to a file in the same format."""
    if os.path.exists(name_or_path):
        path = name_or_path
    else:
        path = os.path.join(PROTOCOLS, name_or_path + ".json")
        if not os.path.exists(path):
            raise InputFileError(f"unknown test '{name_or_path}': known tests are {', '.join(protocol_names())} "
                                 f"(or give the path of a protocol file)")
    return validate_protocol(read_json(path), path)
