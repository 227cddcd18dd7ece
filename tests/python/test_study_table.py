"""The inputs of a study (rockfill.study.table, docs/study.md): parameter tables in yade-batch's
format and sweep descriptions (grid, Latin hypercube); every error names the file, the line or
field and the column."""
import json
import re

import numpy as np
import pytest

from rockfill.study import table as studytable
from rockfill.inputs.params import InputFileError


def write(path, text):
    path.write_text(text)
    return str(path)


def test_table_header_notes_comments_quotes_and_repeats(tmp_path):
    t = studytable.read_table(write(tmp_path / "t.table", """
# comment line

a.b!   c      !OMP_NUM_THREADS   d
1      'xy'   2                  "q"   # trailing comment
=      3.5    =                  bare
-2     True   4                  1e3
"""))
    assert t.columns == ["a.b", "c", "!OMP_NUM_THREADS", "d"] and t.header_line == 4
    assert [r.line for r in t.rows] == [5, 6, 7]
    assert t.rows[0].values == {"a.b": 1, "c": "xy", "!OMP_NUM_THREADS": 2, "d": "q"}
    assert t.rows[1].values == {"a.b": 1, "c": 3.5, "!OMP_NUM_THREADS": 2, "d": "bare"}
    assert t.rows[2].values == {"a.b": -2, "c": True, "!OMP_NUM_THREADS": 4, "d": 1000.0}
    assert type(t.rows[2].values["d"]) is float and type(t.rows[0].values["a.b"]) is int
    assert [studytable.is_note(c) for c in t.columns] == [False, False, True, False]
    # With a description column, YADE keeps a trailing '!' in the name.
    t = studytable.read_table(write(tmp_path / "d.table", "a! description\n1 x\n"))
    assert t.columns == ["a!", "description"]


@pytest.mark.parametrize("text, match", [
    ("", "empty table: no header"),
    ("# only comments\n\n", "empty table: no header"),
    ("a b\n", "line 1: a header but no rows"),
    ("a b\n1 2\n3\n", "line 3: 1 fields, but the header has 2"),
    ("a b\n1 2 3\n", "line 2: 3 fields, but the header has 2"),
    ("a b\n= 2\n", "line 2: column a: '=' on the first row"),
    ("a b\n1 'x\n", "line 2: column b: .*unterminated or stray quote"),
    ("a b\n1 x'y\n", "line 2: column b: .*stray quote"),
    ("a a\n1 2\n", "line 1: column 'a' appears twice"),
    ("a 'b'\n1 2\n", "line 1: column 2 \"'b'\": not a column name"),
    ("a 3x\n1 2\n", "line 1: column 2 '3x': not a column name"),
])
def test_table_errors_name_file_line_and_field(tmp_path, text, match):
    path = write(tmp_path / "bad.table", text)
    with pytest.raises(InputFileError, match=f"^{re.escape(path)}: {match}"):
        studytable.read_table(path)


def test_table_file_errors(tmp_path):
    with pytest.raises(InputFileError, match="no such file"):
        studytable.read_table(str(tmp_path / "missing.table"))
    (tmp_path / "bin.table").write_bytes(b"a b\n\xff\xfe 1\n")
    with pytest.raises(InputFileError, match="bin.table: not a UTF-8 text file"):
        studytable.load(str(tmp_path / "bin.table"))


def test_grid_sweep_rows():
    t = studytable.sweep_table({"format": "rockfill-sweep/1", "method": "grid",
                                "parameters": {"test.friction": [0.3, 0.5], "seed": [1, 2, 3]},
                                "fixed": {"test": "DU50.1", "scale": 0.03}}, "g.json")
    assert t.columns == ["test.friction", "seed", "test", "scale"] and len(t.rows) == 6
    assert [(r.values["test.friction"], r.values["seed"]) for r in t.rows] == [
        (0.3, 1), (0.3, 2), (0.3, 3), (0.5, 1), (0.5, 2), (0.5, 3)]
    assert all(r.values["scale"] == 0.03 and r.line is None for r in t.rows)
    assert t.where(t.rows[1]) == "g.json: row 2"


def test_latin_hypercube_is_stratified_and_deterministic_per_seed():
    d = {"format": "rockfill-sweep/1", "method": "lhs", "n": 8, "seed": 5,
         "parameters": {"test.friction": [0.2, 0.6], "test.bond_strength": [1e5, 1e7]}}
    a = studytable.sweep_table(d)
    assert [r.values for r in a.rows] == [r.values for r in studytable.sweep_table(dict(d)).rows]
    assert [r.values for r in a.rows] != [r.values for r in studytable.sweep_table(dict(d, seed=6)).rows]
    for name, (lo, hi) in d["parameters"].items():
        x = np.array([r.values[name] for r in a.rows])
        assert np.all((x >= lo) & (x <= hi))
        assert sorted(np.floor((x - lo) / (hi - lo) * 8).astype(int)) == list(range(8))  # one per stratum


@pytest.mark.parametrize("change, match", [
    ({"format": "rockfill-sweep/0"}, "format: 'rockfill-sweep/0'"),
    ({"method": "random"}, "method: 'random': allowed 'grid', 'lhs'"),
    ({"paramters": {}}, "top level: unknown field.*paramters"),
    ({"parameters": {}}, "parameters: empty"),
    ({"parameters": []}, "parameters: must be an object"),
    ({"parameters": {"test.friction": []}}, r"parameters.test.friction: a grid needs a non-empty list"),
    ({"parameters": {"test.friction": [0.3, None]}}, r"parameters.test.friction\[1\]: None: expected"),
    ({"parameters": {"test.friction": [0.3, float("nan")]}}, r"parameters.test.friction\[1\]: nan"),
    ({"parameters": {"!x": [1]}}, r"parameters.!x: not a parameter name"),
    ({"n": 4}, "n: only for method 'lhs'"),
    ({"seed": 4}, "seed: only for method 'lhs'"),
    ({"fixed": {"test.friction": 0.3}}, "fixed: test.friction both swept and fixed"),
    ({"fixed": {"scale": [1]}}, r"fixed.scale: \[1\]: expected a number"),
    ({"method": "lhs"}, "n: None: must be an integer >= 1"),
    ({"method": "lhs", "n": 3, "parameters": {"test.friction": [0.5, 0.2]}},
     r"parameters.test.friction: \[0.5, 0.2\]: LHS needs a range"),
    ({"method": "lhs", "n": 3, "parameters": {"seed": [1, 4]}}, "parameters.seed: the specimen seed is an integer"),
    ({"method": "lhs", "n": 3, "seed": -1, "parameters": {"a": [0, 1]}}, "seed: -1: must be an integer >= 0"),
    ({"parameters": {"a": list(range(400)), "b": list(range(400))}}, "parameters: the grid has 160000 rows"),
])
def test_sweep_errors_name_file_and_field(tmp_path, change, match):
    d = dict({"format": "rockfill-sweep/1", "method": "grid", "parameters": {"test.friction": [0.3]}}, **change)
    path = write(tmp_path / "s.json", json.dumps(d))
    with pytest.raises(InputFileError, match=f"^{re.escape(path)}: {match}"):
        studytable.load(path)
