"""Input hardening (docs/study.md, "Input hardening"): every loader of user files (study
parameters, protocols, lab tables and their sidecars, the study's facts, specimens, study tables
and sweeps, case files, checkpoints), fed malformed and random input (fields deleted or of the
wrong type, NaN, infinities, negative numbers, truncated files, random bytes), either accepts
something valid or raises its own error (InputFileError; ValueError for case files and
checkpoints) whose message names the file and the field; never another exception, never a hang.

Each fuzz test runs CASES cases, 200 in the default suite and 1000 with ROCKFILL_FUZZ=long
(ROCKFILL_FUZZ=long /usr/bin/python3 -m pytest tests/python/test_fuzz_inputs.py), and fails if
fewer reached its loader. The cases are derandomized (Hypothesis's seed is fixed per test): a
failure repeats on every run, and Hypothesis prints the failing case ("Falsifying example") and
a @reproduce_failure line that replays it."""
import collections
import contextlib
import copy
import csv
import functools
import io
import json
import math
import os
import re
import signal
import struct
import tempfile
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

import rockfill as rf
from rockfill.inputs import labdata, params
from rockfill.specimen import builder
from rockfill.study import runner, table
from rockfill.engines import case_format
from rockfill.diagnosis.model import twin
from rockfill.inputs.params import InputFileError

set_hypothesis_home_dir(os.path.join(tempfile.gettempdir(), "rockfill-hypothesis"))  # not in the checkout


def fuzz_cases():
    """Cases per fuzz test: 1000 with ROCKFILL_FUZZ=long, else 200 (the environment is read once,
    when this module is imported)."""
    mode = os.environ.get("ROCKFILL_FUZZ", "")
    if mode not in ("", "long"):
        raise ValueError(f"ROCKFILL_FUZZ={mode!r}: allowed 'long' (1000 cases per fuzz test) or unset (200)")
    return 1000 if mode == "long" else 200


CASES = fuzz_cases()
REACHED = collections.Counter()  # cases that reached each loader (clean_error)
SETTINGS = settings(max_examples=CASES, deadline=None, database=None, derandomize=True, print_blob=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def fuzz(*strategies):
    """A fuzz test: Hypothesis runs it on CASES cases drawn from `strategies` (derandomized), then
    at least CASES of them must have reached a loader (through clean_error)."""
    def decorate(test):
        cases = SETTINGS(given(*strategies)(test))

        @functools.wraps(cases)
        def run(*args, **kwargs):
            before = sum(REACHED.values())
            cases(*args, **kwargs)
            reached = sum(REACHED.values()) - before
            assert reached >= CASES, f"{test.__name__}: {reached} fuzz cases reached the loader, {CASES} required"
        return run
    return decorate

scalars = (st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8)
           | st.sampled_from([math.nan, math.inf, -math.inf, -1, 0, -0.0, 1e308, 10 ** 30, "1", "DU50.1"]))
json_values = st.recursive(scalars, lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=6), c, max_size=3),
                           max_leaves=6)
bad_numbers = st.sampled_from([math.nan, math.inf, -math.inf, -1, -1e-300, 0, -0.0, 1e308, 10 ** 20, 10 ** 400, 2, 0.5,
                               True, False, "1", None, [], {}]) | st.floats() | st.integers()


@contextlib.contextmanager
def time_limit(seconds=10):
    def fail(*_):
        raise AssertionError(f"a loader ran for more than {seconds} s (a hang)")
    old = signal.signal(signal.SIGALRM, fail)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def clean_error(call, where, loader, errors=(InputFileError,)):
    """call() returns a value or raises one of `errors` whose message starts with `where` (or one of
    several places: a table and its sidecar) and says more, or matches `where` if it is a regular
    expression; anything else fails. Returns (value, None) or (None, message)."""
    REACHED[loader] += 1
    places = (where,) if isinstance(where, (str, re.Pattern)) else tuple(where)
    try:
        with time_limit():
            return call(), None
    except errors as e:
        msg = str(e)
        assert any(w.match(msg) if isinstance(w, re.Pattern) else msg.startswith(f"{w}: ") and len(msg) > len(w) + 8
                   for w in places), msg
        return None, msg


# ---------------------------------------------------------------- mutating documents
def paths(doc, prefix=()):
    yield prefix
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        yield from paths(v, prefix + (k,))


def mutate(doc, path, action, value):
    if not path:
        return value
    doc = copy.deepcopy(doc)
    node = doc
    for k in path[:-1]:
        node = node[k]
    if action == "delete":
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


@st.composite
def mutations(draw, docs):
    """(path, mutated document): one field deleted, or replaced by a random or a bad value."""
    doc = draw(st.sampled_from(docs))
    path = draw(st.sampled_from(list(paths(doc))))
    action = draw(st.sampled_from(["delete", "replace", "number"]))
    value = draw(json_values if action == "replace" else bad_numbers)
    return path, mutate(doc, path, action, value)


def names_field(msg, path, also=()):
    """The message names the changed field (its key, its group, or its stage), or one of `also`
    (a field the change made inconsistent)."""
    words = [k for k in path if isinstance(k, str)] + [f"stage {k + 1}" for k in path if isinstance(k, int)]
    return not path or "top level" in msg or any(w in msg for w in words + ["stages"] + list(also))


def check_mutated(m, validate, valid, loader, also=()):
    """A mutated document is accepted only if valid, else refused naming the changed field."""
    path, doc = m
    ok, msg = clean_error(lambda: validate(doc, "fuzz.json"), "fuzz.json", loader)
    if msg is None:
        valid(ok)
    else:
        assert names_field(msg, path, also), (path, msg)


def finite(v, lo=-math.inf, lo_open=False, hi=math.inf):
    return (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= lo
            and not (lo_open and v == lo) and v <= hi)


# ---------------------------------------------------------------- study parameters
STUDY = params.load_study()
STUDY_LITERAL = params.load_study(os.path.join(params.DATA, "study-literal.json"))


def valid_study(p):
    """The contract of a study file, checked on what the loader accepted."""
    for k in params.POSITIVE | params.NONNEGATIVE:
        assert finite(params.lookup(p, k), lo=0.0, lo_open=k in params.POSITIVE), k
    for k in ("preparation.density_scaling", "loading.density_scaling"):
        assert finite(params.lookup(p, k), lo=1.0, hi=params.MAX_DENSITY_SCALING), k
    g, prep = p["grains"], p["preparation"]
    assert isinstance(g["count"], int) and not isinstance(g["count"], bool) and g["count"] >= 1
    for k, least in (("max_steps", 1000), ("relax_steps", 0)):
        assert isinstance(prep[k], int) and not isinstance(prep[k], bool) and prep[k] >= least, k
    assert prep["coordination"] <= 12
    assert g["radius_min"] <= g["radius_max"] and g["undersize"] <= 1 and g["subdisk_ratio"] <= 0.5
    assert p["loading"]["damping"] <= 1 and p["loading"]["servo_band"] <= 10
    assert g["radius_distribution"] in ("log-uniform", "uniform")
    # Bond units in one convention: per bond (N/m with N) or per area (Pa/m with Pa).
    assert (p["bond_stiffness_units"], p["bond_strength_units"]) in (("N/m", "N"), ("Pa/m", "Pa"))
    assert all(finite(v, lo=0.0, lo_open=True) for v in p.get("bond_stiffness_by_test", {}).values())


@fuzz(mutations([STUDY, STUDY_LITERAL]))
def test_validate_study(m):
    check_mutated(m, params.validate_study, valid_study, "validate_study")


# ---------------------------------------------------------------- protocols
PROTOCOLS = [params.load_protocol(n) for n in params.protocol_names()]
STRESS_PHASES = ("loading", "unloading", "reloading")


def valid_stage(s):
    assert isinstance(s, dict) and s["phase"] in params.PHASES
    assert set(s) <= {"phase", "stress", "relative_humidity", "hours", "label"}
    assert ("stress" in s) == (s["phase"] in STRESS_PHASES)
    assert ("relative_humidity" in s) == (s["phase"] in ("wetting", "drying"))
    assert "stress" not in s or finite(s["stress"], lo=0.0, lo_open=True)
    assert "relative_humidity" not in s or finite(s["relative_humidity"], lo=0.0, lo_open=True, hi=1.0)
    assert ("hours" in s or s["phase"] != "hold") and ("hours" not in s or finite(s["hours"], lo=0.0))


def valid_protocol(p):
    assert p["format"] == "rockfill-protocol/1" and isinstance(p["name"], str) and p["name"]
    assert finite(p["initial"]["relative_humidity"], lo=0.0, lo_open=True, hi=1.0)
    assert finite(p["initial"]["stress"], lo=0.0, lo_open=True)
    assert isinstance(p["stages"], list) and p["stages"]
    for s in p["stages"]:
        valid_stage(s)


@fuzz(mutations(PROTOCOLS))
def test_validate_protocol(m):
    check_mutated(m, params.validate_protocol, valid_protocol, "validate_protocol")


# ---------------------------------------------------------------- the same through files
@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def write_bytes(folder, name, data):
    path = os.path.join(folder, name)
    with open(path, "wb") as f:
        f.write(data)
    return path


JSON_LOADERS = {"load_study": (params.load_study, valid_study, [STUDY, STUDY_LITERAL]),
                "load_protocol": (params.load_protocol, valid_protocol, PROTOCOLS)}


@pytest.mark.parametrize("loader", sorted(JSON_LOADERS))
@fuzz(st.data())
def test_json_files_mutated(folder, loader, data):
    load, valid, docs = JSON_LOADERS[loader]
    where, doc = data.draw(mutations(docs))
    path = write_bytes(folder, "doc.json", json.dumps(doc).encode())
    ok, msg = clean_error(lambda: load(path), path, loader)
    if ok is not None:
        valid(ok)
    else:
        assert names_field(msg, where), (where, msg)


@pytest.mark.parametrize("loader", sorted(JSON_LOADERS))
@fuzz(st.data())
def test_json_files_truncated_or_random(folder, loader, data):
    load, _, docs = JSON_LOADERS[loader]
    text = json.dumps(docs[1])
    blob = data.draw(st.binary(max_size=400) | st.integers(0, len(text) - 2).map(lambda k: text[:k].encode())
                     | st.sampled_from([b"\xff\xfe" + text.encode(), b"[" * 100000, b'{"a": ' + b"1" * 5000 + b"}"]))
    path = write_bytes(folder, "doc.json", blob)
    ok, msg = clean_error(lambda: load(path), path, loader)
    assert msg is not None, blob[:80]


def test_study_groups_must_be_objects():
    p = copy.deepcopy(STUDY)
    p["box.height"], p["box.width"] = p["box"]["height"], p["box"]["width"]
    del p["box"]
    with pytest.raises(InputFileError, match="box.height: missing"):
        params.validate_study(p, "flat.json")


def test_json_file_missing_or_a_folder(folder):
    for load in (params.load_study, params.load_protocol):
        with pytest.raises(InputFileError, match="no such file|unknown test"):
            load(os.path.join(folder, "missing.json"))
        with pytest.raises(InputFileError, match="cannot be read"):
            load(str(folder))


# ---------------------------------------------------------------- specimen files
def tiny_specimen():
    """A valid specimen made by hand: three disks in two clumps of one grain (exo-disk radius
    0.03 m), one bond."""
    a = {"disk_x": np.array([0.01, 0.03, 0.05]), "disk_y": np.array([0.01, 0.01, 0.01]),
         "disk_r": np.array([0.01, 0.01, 0.01]), "disk_clump": np.array([0, 0, 1]), "clump_grain": np.array([0, 0]),
         "bond_a": np.array([1]), "bond_b": np.array([2]), "bond_fn": np.array([0.0]), "bond_fs": np.array([0.0]),
         "bond_moment": np.array([0.0]), "bond_intact": np.array([1.0]), "bond_damage": np.array([0.0]),
         "wall_point": np.array([[0.0, 0.0], [0.06, 0.0], [0.0, 0.0], [0.0, 0.02]]),
         "grain_radius": np.array([0.03])}
    return builder.Specimen(a, {"seed": 1, "scale": 0.01})


def _float_array(a):
    return sorted(k for k in a if a[k].dtype.kind == "f")


# Array changes that always make a specimen invalid (the checksum is recomputed on saving).
BREAKS = {
    "nan": lambda a, k, i: a[k].__setitem__(np.unravel_index(i % a[k].size, a[k].shape), np.nan),
    "2d": lambda a, k, i: a.__setitem__(k, np.repeat(a[k].reshape(-1, 1), 2, axis=1)) if a[k].ndim == 1 else None,
    "longer": lambda a, k, i: a.__setitem__(k, np.concatenate([a[k].reshape(-1), a[k].reshape(-1)[:1]])),
    "text": lambda a, k, i: a.__setitem__(k, np.array(["x"] * a[k].size)),
}
BAD_DISK = st.integers(3, 2 ** 62) | st.integers(-2 ** 62, -1)  # the tiny specimen has disks 0-2
VALUE_BREAKS = {  # values that are out of range wherever they go in these arrays
    "disk_r": st.floats(max_value=0.0, allow_nan=False), "grain_radius": st.floats(max_value=0.0, allow_nan=False),
    "disk_clump": st.integers(2, 2 ** 62) | st.integers(-2 ** 62, -1),
    "clump_grain": st.integers(-2 ** 62, 2 ** 62).filter(bool),
    "bond_a": BAD_DISK, "bond_b": BAD_DISK,
    "bond_intact": st.floats(allow_nan=False).filter(lambda v: v not in (0.0, 1.0)),
    "bond_damage": st.floats(allow_nan=False).filter(lambda v: not 0.0 <= v <= 1.0)}
ONE_D = [k for k in builder.ARRAYS if k != "wall_point"]  # "2d" makes these two-dimensional


def save(spec, folder, name="s.npz"):
    path = os.path.join(folder, name)
    spec.save(path)
    return path


def test_tiny_specimen_is_accepted(folder):
    spec = builder.load(save(tiny_specimen(), folder))
    assert spec.n_disks == 3 and spec.n_bonds == 1


@fuzz(st.data())
def test_specimen_arrays_broken(folder, data):
    """One to three breaks, each enough to make the specimen invalid (three cannot mend a group of
    arrays: no group of equal-length arrays has fewer than four members but the single ones, whose
    lengths are checked against the others)."""
    spec = tiny_specimen()
    a = spec.a
    names = []
    for _ in range(data.draw(st.integers(1, 3))):
        if data.draw(st.booleans()):
            kind = data.draw(st.sampled_from(sorted(BREAKS)))
            name = data.draw(st.sampled_from(_float_array(a) if kind == "nan" else ONE_D if kind == "2d" else builder.ARRAYS))
            BREAKS[kind](a, name, data.draw(st.integers(0, 100)))
        else:
            name = data.draw(st.sampled_from(sorted(VALUE_BREAKS)))
            a[name] = a[name].copy()
            a[name][data.draw(st.integers(0, len(a[name]) - 1))] = data.draw(VALUE_BREAKS[name])
        names.append(name)
    path = save(spec, folder)
    ok, msg = clean_error(lambda: builder.load(path), path, "specimen.load")
    assert msg is not None, names


def _archive(members):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)
    return buf.getvalue()


def _npy(arr):
    buf = io.BytesIO()
    np.save(buf, arr)
    return buf.getvalue()


@fuzz(st.data())
def test_specimen_files_broken(folder, data):
    blob = open(save(tiny_specimen(), folder, "valid.npz"), "rb").read()
    with zipfile.ZipFile(io.BytesIO(blob)) as z:
        members = {n: z.read(n) for n in z.namelist()}
    header = json.loads(np.load(io.BytesIO(members["header.npy"])).tobytes().decode())
    how = data.draw(st.sampled_from(["bytes", "truncated", "drop", "header", "header-field", "npy"]))
    if how == "bytes":
        bad = data.draw(st.binary(max_size=400))
    elif how == "truncated":
        bad = blob[:data.draw(st.integers(0, len(blob) - 1))]
    elif how == "drop":
        drop = data.draw(st.sampled_from(sorted(members)))
        bad = _archive({n: b for n, b in members.items() if n != drop})
    elif how == "npy":
        bad = _npy(np.zeros(data.draw(st.integers(0, 5))))
    else:
        h = data.draw(json_values) if how == "header" else dict(header, **{data.draw(st.sampled_from(
            ["format", "sha256"])): data.draw(json_values)})
        raw = data.draw(st.sampled_from([json.dumps(h).encode(), b"\xff\x00{", json.dumps(h).encode()[:-1]]))
        bad = _archive(dict(members, **{"header.npy": _npy(np.frombuffer(raw, dtype=np.uint8))}))
    path = write_bytes(folder, "bad.npz", bad)
    ok, msg = clean_error(lambda: builder.load(path), path, "specimen.load")
    assert msg is not None, how


# ---------------------------------------------------------------- study tables
EDGE_NUMBERS = st.sampled_from(["nan", "inf", "-inf", "1e400", "-1", "0", "-0", "1e-300", "2.5", "9" * 400, "True"])
WORDS = st.sampled_from(["'DU50.1'", "DU50.1", "'x'", "\"y\"", "=", "'", "'a", "a'b", "''", "*", "#", "!x", "x!"])
TOKENS = (EDGE_NUMBERS | WORDS | st.from_regex(r"[+-]?[0-9]{1,3}(\.[0-9]{0,3})?(e[+-]?[0-9]{1,3})?", fullmatch=True)
          | st.text(alphabet=st.characters(blacklist_categories=("Cs", "Zs", "Cc")), min_size=1, max_size=6))
VALID = {"test.friction": "0.3", "seed": "1", "scale": "0.05", "test": "'DU50.1'", "effect.weakeningLoss": "0.2",
         "grains.count": "317"}
COLUMNS = list(VALID)


def valid_table(t):
    assert t.columns and len(set(t.columns)) == len(t.columns) and t.rows and t.header_line >= 1
    for r in t.rows:
        assert list(r.values) == t.columns and r.line > t.header_line
        assert all(isinstance(v, (int, float, str, bool)) for v in r.values.values())


@fuzz(st.lists(st.lists(TOKENS, min_size=0, max_size=6), min_size=0, max_size=6)
      | st.text(max_size=200).map(lambda s: [s.split(" ")]))
def test_table_parser(folder, lines):
    path = write_bytes(folder, "t.table", "\n".join(" ".join(f) for f in lines).encode("utf-8", "surrogatepass"))
    ok, msg = clean_error(lambda: table.read_table(path), path, "read_table")
    if ok is not None:
        valid_table(ok)
    else:
        assert "line " in msg or "empty table" in msg or "UTF-8" in msg, msg


@fuzz(st.binary(max_size=300))
def test_table_random_bytes(folder, blob):
    path = write_bytes(folder, "t.table", blob)
    ok, _ = clean_error(lambda: table.load(path), path, "read_table")
    if ok is not None:
        valid_table(ok)


OPTIONS = {}


@fuzz(st.tuples(*(st.just(VALID[c]) | TOKENS for c in COLUMNS)))
def test_table_row_resolution(folder, tokens):
    """A row of random values: a valid run, or a failed row naming the file, line and column."""
    OPTIONS.setdefault("o", runner.run_options(folder, 1000, None))
    path = write_bytes(folder, "r.table", (" ".join(COLUMNS) + "\n" + " ".join(tokens) + "\n").encode())
    t, msg = clean_error(lambda: table.read_table(path), path, "resolve_row")
    if t is None:
        return
    with time_limit():
        task = runner.resolve_row(t, t.rows[0], STUDY, OPTIONS["o"])
    if task["status"] == "failed":
        assert task["error"].startswith(f"{path}: line 2: "), task["error"]
    else:
        valid_study(params.validate_study(task["p"]))
        assert isinstance(task["seed"], int) and task["seed"] >= 0 and finite(task["scale"], lo=0.0, lo_open=True)
        assert finite(task["effects"]["weakeningLoss"], lo=0.0) and task["effects"]["weakeningLoss"] < 1


# ---------------------------------------------------------------- sweeps
SWEEPS = [{"format": "rockfill-sweep/1", "method": "grid", "parameters": {"test.friction": [0.3, 0.5], "seed": [1, 2]},
           "fixed": {"test": "DU50.1", "scale": 0.05}},
          {"format": "rockfill-sweep/1", "method": "lhs", "n": 5, "seed": 3,
           "parameters": {"test.friction": [0.2, 0.6], "test.bond_strength": [1e5, 1e7]}, "fixed": {"seed": 2}}]


def valid_sweep(t):
    assert 1 <= len(t.rows) <= table.MAX_ROWS and t.columns
    for r in t.rows:
        assert set(r.values) == set(t.columns)
        assert all(isinstance(v, (str, bool)) or finite(v) for v in r.values.values())


@fuzz(mutations(SWEEPS))
def test_sweep(m):
    check_mutated(m, table.sweep_table, valid_sweep, "sweep", also=("n:", "seed:"))


@fuzz(st.binary(max_size=300) | st.integers(0, 150).map(lambda k: json.dumps(SWEEPS[1])[:k].encode()))
def test_sweep_files_random_or_truncated(folder, blob):
    path = write_bytes(folder, "s.json", blob)
    ok, msg = clean_error(lambda: table.load_sweep(path), path, "sweep")
    assert msg is not None


# ---------------------------------------------------------------- lab tables and their sidecars
LAB_PROTOCOL = params.load_protocol("DU50.2")
LAB_POINTS = twin.reading_points(LAB_PROTOCOL)
LAB_TEXT = twin.table_text(LAB_PROTOCOL, LAB_POINTS, np.linspace(0.0, 0.01, len(LAB_POINTS)), 0.3, 1e-4, "a, quoted note")
LAB_ROWS = list(csv.reader(io.StringIO(LAB_TEXT)))  # a valid table of DU50.2 (its eps_v rising)
LAB_SIDECAR = twin.sidecar("DU50.2", "lab.csv")
CELLS = (st.sampled_from(["", " ", "nan", "NaN", "inf", "-inf", "-1", "0", "-0", "1e400", "1e-300", "2.5", "9" * 400,
                          "True", "75", "26", "2.5", "-3", '"', "x,y", "\ufeff", "e", "rh"] + list(labdata.LAB_PHASES)
                         + list(labdata.ROW_KINDS) + ["DU50.1", "DU50.2", "DU50.9"] + list(labdata.COLUMNS))
         | st.floats().map(repr) | st.integers(-5, 40).map(str) | st.text(max_size=6))


def _csv(rows):
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()


@st.composite
def lab_inputs(draw):
    """(what was broken, table bytes, sidecar bytes): a valid twin table of DU50.2 and its sidecar,
    one of them broken (cells, columns, rows, truncation, random bytes; a sidecar field)."""
    rows = copy.deepcopy(LAB_ROWS)
    sidecar = json.dumps(LAB_SIDECAR).encode()
    how = draw(st.sampled_from(["cell", "cells", "ragged", "drop column", "repeat column", "rows", "truncated", "bytes",
                                "sidecar", "sidecar bytes", "blank lines"]))
    if how in ("cell", "cells"):
        for _ in range(1 if how == "cell" else draw(st.integers(2, 6))):
            r = draw(st.integers(0, len(rows) - 1))
            rows[r][draw(st.integers(0, len(rows[r]) - 1))] = draw(CELLS)
    elif how == "ragged":
        r = draw(st.integers(0, len(rows) - 1))
        rows[r] = rows[r][:-1] if draw(st.booleans()) else rows[r] + [draw(CELLS)]
    elif how in ("drop column", "repeat column"):
        c = draw(st.integers(0, len(rows[0]) - 1))
        rows = [r[:c] + r[c + 1:] if how == "drop column" else r + [r[c]] for r in rows]
    elif how == "rows":
        i, j = draw(st.integers(1, len(rows) - 1)), draw(st.integers(1, len(rows) - 1))
        op = draw(st.sampled_from(["swap", "drop", "repeat", "header only"]))
        if op == "swap":
            rows[i], rows[j] = rows[j], rows[i]
        elif op == "drop":
            del rows[i]
        elif op == "repeat":
            rows.insert(j, list(rows[i]))
        else:
            rows = rows[:1]
    text = _csv(rows).encode()
    if how == "truncated":
        text = text[:draw(st.integers(0, len(text) - 1))]
    elif how == "bytes":
        text = draw(st.binary(max_size=400) | st.sampled_from([b"\xff\xfe" + text, b"\xef\xbb\xbf" + text, b""]))
    elif how == "blank lines":
        text = text.replace(b"\n", b"\n\n,,,\n", draw(st.integers(1, 3)))
    elif how == "sidecar":
        sidecar = json.dumps(draw(mutations([LAB_SIDECAR]))[1]).encode()
    elif how == "sidecar bytes":
        sidecar = draw(st.binary(max_size=200) | st.integers(0, len(sidecar) - 1).map(lambda k: sidecar[:k]))
    return how, text, sidecar


def valid_lab(frame, meta):
    """The contract of a lab table, checked on what the loader accepted."""
    n = len(LAB_PROTOCOL["stages"])
    assert list(frame.columns) == list(labdata.COLUMNS) and len(frame) == meta["rows"]  # 0: a header only, as shipped
    assert meta["test"] == "DU50.2" and (frame["test"] == "DU50.2").all() and frame["stage"].dtype.kind == "i"
    for r in frame.to_dict("records"):
        assert 0 <= r["stage"] <= n and r["kind"] in labdata.ROW_KINDS
        assert r["phase"] == ("seating" if r["stage"] == 0 else LAB_PROTOCOL["stages"][r["stage"] - 1]["phase"])
        assert finite(r["sigma_e"], lo=0.0, lo_open=True) and finite(r["sigma_v_kPa"], lo=0.0)
        assert finite(r["time_in_stage_h"], lo=0.0) and finite(r[meta["uncertainty_of"]])
        assert finite(r["rh"], lo=0.0, hi=1.0) and finite(r["suction_MPa"], lo=0.0)
    stages = frame["stage"].to_list()
    assert stages == sorted(stages)


LAB_PLACE = r": (row \d+: .+?: |header: .*?: |sidecar: .+?: |top level: |empty file|not valid JSON|not a UTF-8)"


@fuzz(lab_inputs())
def test_lab_tables_broken(folder, case):
    how, text, sidecar = case
    path = write_bytes(folder, "lab.csv", text)
    side = write_bytes(folder, "lab.json", sidecar)
    ok, msg = clean_error(lambda: labdata.load_lab(path), (path, side), "load_lab")
    if ok is not None:
        valid_lab(*ok)
    else:
        assert re.match(f"(?:{re.escape(path)}|{re.escape(side)})" + LAB_PLACE, msg), (how, msg)


def test_the_lab_fuzzer_starts_from_a_valid_table(folder):
    frame, meta = labdata.load_lab(write_bytes(folder, "valid.csv", _csv(LAB_ROWS).encode()),
                                   write_bytes(folder, "valid.json", json.dumps(LAB_SIDECAR).encode()))
    valid_lab(frame, meta)
    assert meta["rows"] == len(LAB_POINTS) == 29


# ---------------------------------------------------------------- the study's facts
FACTS = labdata.load_facts()


def valid_facts(doc):
    """The contract of a facts file, checked on what the loader accepted."""
    known = params.protocol_names()
    assert doc["format"] == labdata.FACTS_FORMAT and doc["source"].strip() and doc["facts"]
    ids = [f["id"] for f in doc["facts"]]
    assert len(set(ids)) == len(ids)
    for f in doc["facts"]:
        assert set(f) <= set(labdata.FACT_FIELDS) and f["kind"] == "reported" and f["origin"] in labdata.FACT_ORIGINS
        assert all(isinstance(f[k], str) and f[k].strip() for k in ("id", "quantity", "quote", "uncertainty_note"))
        assert f["tests"] and all(t in known for t in f["tests"])
        assert all(isinstance(k, int) and not isinstance(k, bool) and k >= 0 for k in f["stages"])
        assert f.get("sigma_v_kPa") is None or finite(f["sigma_v_kPa"], lo=0.0, lo_open=True)
        if f["relation"] == "order":
            assert len(f["value"]) >= 2 and all(t in known for t in f["value"]) and f.get("sigma") is None
        else:
            assert f["relation"] in labdata.FACT_RELATIONS and finite(f["value"]) and isinstance(f["unit"], str)
            assert finite(f["sigma"], lo=0.0, lo_open=True)


FACTS_PLACE = r": (document: \w+: |fact \d+( \(.*?\))?: .+?: |top level: |not valid JSON|not a UTF-8)"


@fuzz(mutations([FACTS]) | st.binary(max_size=300).map(lambda b: (None, b))
      | st.integers(0, 2000).map(lambda k: (None, json.dumps(FACTS).encode()[:k])))
def test_facts_files_broken(folder, case):
    where, doc = case
    path = write_bytes(folder, "facts.json", doc if where is None else json.dumps(doc).encode())
    ok, msg = clean_error(lambda: labdata.load_facts(path), path, "load_facts")
    if ok is not None:
        valid_facts(ok)
    else:
        assert re.match(re.escape(path) + FACTS_PLACE, msg), (where, msg)
        if where and where[0] == "facts" and len(where) > 1 and "fact " in msg:
            assert "given twice" in msg or f"fact {where[1] + 1}" in msg, (where, msg)


# ---------------------------------------------------------------- case files (the YADE cross-checks)
CASES_FILES = [case_format._jsonable(c) for c in (case_format.two_disk_collision(), case_format.bonded_pair_tension())]


def valid_case(c):
    """The contract of a case file, checked on what the loader accepted."""
    d = c["disks"]
    n = len(d["x"])
    assert c["format"] == case_format.FORMAT and n >= 1
    assert all(len(d[k]) == n for k in ("x", "y", "r", "clump", "vx", "vy", "omega", "fixed") if k in d)
    assert all(finite(v) for k in ("x", "y", "vx", "vy", "omega") if k in d for v in d[k])
    assert all(finite(v, lo=0.0, lo_open=True) for v in d["r"]) and all(v == int(v) and v >= -1 for v in d["clump"])
    assert finite(c["dt"], lo=0.0, lo_open=True) and finite(c.get("damping", 0.0), lo=0.0, hi=1.0)
    assert all(0 <= t < n for t in c.get("track", []))
    for w in c.get("walls", []):
        assert abs(math.hypot(*w["normal"]) - 1) <= 1e-9 and finite(w["kn"], lo=0.0, lo_open=True)
    for i, j in c.get("bonds", {}).get("pairs", []):
        assert 0 <= i < n and 0 <= j < n and i != j


CASE_FIELD = re.compile(r"case: .+? = ")  # case: FIELD = VALUE: why (FIELD an unknown key too)


DISK_ARRAYS = ("x", "y", "r", "clump", "vx", "vy", "omega")


@fuzz(st.data())
def test_case_files_broken(folder, data):
    if data.draw(st.booleans()):
        _, doc = data.draw(mutations(CASES_FILES))
        blob, not_json = json.dumps(doc).encode(), False
    else:
        text = json.dumps(CASES_FILES[1]).encode()
        blob = data.draw(st.binary(max_size=300) | st.integers(0, len(text) - 1).map(lambda k: text[:k]))
        not_json = True
    path = write_bytes(folder, "case.json", blob)
    expected = (CASE_FIELD, path) if not_json else CASE_FIELD  # a file that is not JSON: named
    ok, msg = clean_error(lambda: case_format.load_case(path), expected, "load_case", errors=(ValueError,))
    if ok is not None:
        valid_case(ok)


def _case_with(path, value):
    return mutate(CASES_FILES[1], path, "replace", value)


def test_a_case_file_nested_too_deep_is_refused_naming_it(folder):
    path = write_bytes(folder, "case.json", b"[" * 100000)
    with pytest.raises(InputFileError, match=re.escape(path) + ": not valid JSON"):
        case_format.load_case(path)


@pytest.mark.parametrize("path, value", [(("disks", "x", 0), []), (("disks", "r", 1), [0.01]),
                                         (("gravity",), {"a": 0.0, "b": 0.0})])
def test_a_case_whose_arrays_are_not_flat_lists_is_refused_naming_the_field(path, value):
    doc = _case_with(path, value)
    with pytest.raises(ValueError, match=CASE_FIELD.pattern):
        case_format.validate_case(doc)


@pytest.mark.parametrize("path, value", [(("disks", "x"), [[-0.01], [0.01]]), (("disks", "x", 0), False)])
def test_a_case_whose_disk_array_is_2d_or_boolean_is_refused(path, value):
    doc = _case_with(path, value)
    with pytest.raises(ValueError, match=r"case: disks\.x"):
        case_format.validate_case(doc)


# ---------------------------------------------------------------- checkpoints
HEADER_BYTES = 36  # magic 8, version 4, byte order 4, sizes 4, payload size 8, checksum 8 (pkg/core/ArchiveIO.cpp)


def fnv1a64(data):
    h = 0xcbf29ce484222325
    for b in data:
        h = ((h ^ b) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h


def small_scene():
    """Walls, two free disks and a bonded two-disk clump, its engines, 20 steps run."""
    S = rf.Scene()
    m = S.addMaterial(rf.BondedClumpMat(density=2052, kn=5e8, ks=5e8, mu=0.5, bondKn=1e12, bondKs=1e12,
                                        bondTensile=1e6, bondShear=1e6, radiusMultiplier=1.0))
    rf.box(S, 0.0, 0.0, 0.1, 0.1, m)
    S.addDisk(0.03, 0.03, 0.01, m)
    S.addDisk(0.05, 0.03, 0.01, m)
    S.appendClumped([(0.03, 0.07), (0.05, 0.07)], [0.01, 0.01], m)
    S.engines = rf.defaultEngines(damping=0.7, gravity=(0.0, -9.81), timeStepper=0.5) + [rf.StabilityGuard()]
    S.dt = 0.5 * S.criticalDt()
    S.run(20)
    return S


@pytest.fixture(scope="module")
def checkpoint_bytes(folder):
    path = os.path.join(folder, "valid.checkpoint")
    small_scene().saveCheckpoint(path, b'{"runner": "state"}')
    with open(path, "rb") as f:
        return f.read()


@st.composite
def checkpoint_damage(draw, blob):
    """A checkpoint damaged in its frame (header, length, checksum: truncated, bytes changed, random
    bytes) or in its payload with the frame made right again (so that the reader's own checks of
    sizes, indices and values are what stands between the file and the engine)."""
    if draw(st.booleans()):
        how = draw(st.sampled_from(["truncated", "bytes changed", "random"]))
        if how == "truncated":
            return how, blob[:draw(st.integers(0, len(blob) - 1))]
        if how == "random":
            return how, draw(st.binary(max_size=200))
        b = bytearray(blob)
        for _ in range(draw(st.integers(1, 4))):
            b[draw(st.integers(0, len(b) - 1))] = draw(st.integers(0, 255))
        return how, bytes(b)
    p = bytearray(blob[HEADER_BYTES:])
    how = "payload " + draw(st.sampled_from(["bytes changed", "count changed", "cut", "inserted"]))
    i = draw(st.integers(0, len(p) - 8))
    if how == "payload bytes changed":
        for _ in range(draw(st.integers(1, 4))):
            p[draw(st.integers(0, len(p) - 1))] = draw(st.integers(0, 255))
    elif how == "payload count changed":  # a size, an index, a float's bits
        p[i:i + 8] = struct.pack("<Q", draw(st.sampled_from([0, 1, 2, 7, 1000, 2 ** 31, 2 ** 63, 2 ** 64 - 1])
                                            | st.integers(0, 2 ** 64 - 1)))
    elif how == "payload cut":
        del p[i:draw(st.integers(i, len(p)))]
    else:
        p[i:i] = draw(st.binary(min_size=1, max_size=16))
    return how, blob[:20] + struct.pack("<QQ", len(p), fnv1a64(p)) + bytes(p)


def test_the_checkpoint_fuzzer_frames_payloads_as_the_engine_does(checkpoint_bytes):
    p = checkpoint_bytes[HEADER_BYTES:]
    assert checkpoint_bytes[:20] + struct.pack("<QQ", len(p), fnv1a64(p)) + p == checkpoint_bytes


def checkpoint_error(msg, path):
    """A refusal of a damaged checkpoint names the file and says more."""
    return msg.startswith(f"checkpoint {path}: ") and len(msg) > len(path) + 20


@fuzz(st.data())
def test_checkpoints_damaged(folder, checkpoint_bytes, data):
    """Scene.loadCheckpoint (engines recreated) and restoreCheckpoint (into a scene with the same
    engines, which a refused file leaves as it was)."""
    how, blob = data.draw(checkpoint_damage(checkpoint_bytes))
    path = write_bytes(folder, "damaged.checkpoint", blob)
    anything = re.compile(".*", re.DOTALL)  # the message is checked below
    if data.draw(st.booleans()):
        S, msg = clean_error(lambda: rf.Scene.loadCheckpoint(path), anything, "checkpoint", errors=(ValueError,))
    else:
        S = small_scene()
        before = (S.iter, S.diskPositions().tolist(), len(S.bonds()["a"]))
        _, msg = clean_error(lambda: S.restoreCheckpoint(path), anything, "checkpoint", errors=(ValueError,))
        if msg is not None:
            assert (S.iter, S.diskPositions().tolist(), len(S.bonds()["a"])) == before, how
    assert msg is None or checkpoint_error(msg, path), (how, msg)
    if msg is None:  # a damage the reader cannot see (a float's bits): a scene whose arrays agree
        n = S.nDisks
        assert S.diskPositions().shape == (n, 2) and len(S.diskBodies()) == n and S.bodyPositions().shape[1] == 2
        assert all(0 <= k < n for k in S.contacts()["a"]) and all(0 <= k < n for k in S.bonds()["b"])


def test_a_checkpoint_whose_section_name_is_damaged_is_refused_naming_the_file(folder, checkpoint_bytes):
    p = bytearray(checkpoint_bytes[HEADER_BYTES:])
    p[8:16] = b"\xff" * 8  # the first section's name ("materials", after its length)
    path = write_bytes(folder, "damaged.checkpoint", checkpoint_bytes[:20] + struct.pack("<QQ", len(p), fnv1a64(p)) + p)
    with pytest.raises(ValueError) as e:
        rf.Scene.loadCheckpoint(path)
    assert str(e.value).startswith(f"checkpoint {path}: ") and "\\xff\\xff" in str(e.value), repr(str(e.value))
