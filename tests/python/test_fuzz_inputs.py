"""Input hardening (docs/study.md, "Input hardening"): every loader of user files, fed malformed
and random input (fields deleted or of the wrong type, NaN, infinities, negative numbers,
truncated files, random bytes), either accepts something valid or raises InputFileError whose
message names the file and the field; never another exception, never a hang.

The number of examples per loader is printed at the end (pytest -s shows it)."""
import collections
import contextlib
import copy
import io
import json
import math
import os
import signal
import tempfile
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.configuration import set_hypothesis_home_dir

from rockfill.inputs import params
from rockfill.specimen import builder
from rockfill.study import runner, table
from rockfill.inputs.params import InputFileError

set_hypothesis_home_dir(os.path.join(tempfile.gettempdir(), "rockfill-hypothesis"))  # not in the checkout
EXAMPLES = collections.Counter()
FUZZ = settings(max_examples=200, deadline=None, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
FEW = settings(FUZZ, max_examples=100)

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


def clean_error(call, where, loader):
    """call() returns a value or raises InputFileError starting with `where`; anything else fails.
    Returns (value, None) or (None, message)."""
    EXAMPLES[loader] += 1
    try:
        with time_limit():
            return call(), None
    except InputFileError as e:
        msg = str(e)
        assert msg.startswith(f"{where}: ") and len(msg) > len(where) + 8, msg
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


@FUZZ
@given(mutations([STUDY, STUDY_LITERAL]))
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


@FUZZ
@given(mutations(PROTOCOLS))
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


JSON_LOADERS = {"load_study": (params.load_study, valid_study, json.dumps(STUDY)),
                "load_protocol": (params.load_protocol, valid_protocol, json.dumps(PROTOCOLS[1]))}


@FEW
@given(st.sampled_from(sorted(JSON_LOADERS)), mutations([STUDY] + PROTOCOLS))
def test_json_files_mutated(folder, loader, m):
    load, valid, _ = JSON_LOADERS[loader]
    path = write_bytes(folder, "doc.json", json.dumps(m[1]).encode())
    ok, _ = clean_error(lambda: load(path), path, loader)
    if ok is not None:
        valid(ok)


@FEW
@given(st.sampled_from(sorted(JSON_LOADERS)), st.data())
def test_json_files_truncated_or_random(folder, loader, data):
    load, _, text = JSON_LOADERS[loader]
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
VALUE_BREAKS = [("disk_r", -0.01), ("disk_r", 0.0), ("disk_clump", 5), ("disk_clump", -1), ("bond_a", 3),
                ("bond_b", -2), ("bond_intact", 0.5), ("bond_damage", 1.5), ("clump_grain", -1),
                ("grain_radius", 0.0), ("grain_radius", -0.03)]
ONE_D = [k for k in builder.ARRAYS if k != "wall_point"]  # "2d" makes these two-dimensional


def save(spec, folder, name="s.npz"):
    path = os.path.join(folder, name)
    spec.save(path)
    return path


def test_tiny_specimen_is_accepted(folder):
    spec = builder.load(save(tiny_specimen(), folder))
    assert spec.n_disks == 3 and spec.n_bonds == 1


@FUZZ
@given(st.data())
def test_specimen_arrays_broken(folder, data):
    spec = tiny_specimen()
    a = spec.a
    if data.draw(st.booleans()):
        kind = data.draw(st.sampled_from(sorted(BREAKS)))
        name = data.draw(st.sampled_from(_float_array(a) if kind == "nan" else ONE_D if kind == "2d" else builder.ARRAYS))
        BREAKS[kind](a, name, data.draw(st.integers(0, 10)))
    else:
        name, value = data.draw(st.sampled_from(VALUE_BREAKS))
        a[name] = a[name].copy()
        a[name][data.draw(st.integers(0, len(a[name]) - 1))] = value
    path = save(spec, folder)
    ok, msg = clean_error(lambda: builder.load(path), path, "specimen.load")
    assert msg is not None, name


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


@FUZZ
@given(st.data())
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


@FUZZ
@given(st.lists(st.lists(TOKENS, min_size=0, max_size=6), min_size=0, max_size=6)
       | st.text(max_size=200).map(lambda s: [s.split(" ")]))
def test_table_parser(folder, lines):
    path = write_bytes(folder, "t.table", "\n".join(" ".join(f) for f in lines).encode("utf-8", "surrogatepass"))
    ok, msg = clean_error(lambda: table.read_table(path), path, "read_table")
    if ok is not None:
        valid_table(ok)
    else:
        assert "line " in msg or "empty table" in msg or "UTF-8" in msg, msg


@FUZZ
@given(st.binary(max_size=300))
def test_table_random_bytes(folder, blob):
    path = write_bytes(folder, "t.table", blob)
    ok, _ = clean_error(lambda: table.load(path), path, "read_table")
    if ok is not None:
        valid_table(ok)


OPTIONS = {}


@FUZZ
@given(st.tuples(*(st.just(VALID[c]) | TOKENS for c in COLUMNS)))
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


@FUZZ
@given(mutations(SWEEPS))
def test_sweep(m):
    check_mutated(m, table.sweep_table, valid_sweep, "sweep", also=("n:", "seed:"))


@FEW
@given(st.binary(max_size=300) | st.integers(0, 150).map(lambda k: json.dumps(SWEEPS[1])[:k].encode()))
def test_sweep_files_random_or_truncated(folder, blob):
    path = write_bytes(folder, "s.json", blob)
    ok, msg = clean_error(lambda: table.load_sweep(path), path, "sweep")
    assert msg is not None


def test_report_example_counts(capsys):
    with capsys.disabled():
        print("\nfuzz examples per loader: " + ", ".join(f"{k} {v}" for k, v in sorted(EXAMPLES.items())))
