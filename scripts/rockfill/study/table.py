"""The inputs of a parametric study (docs/study.md): a parameter table in the format yade-batch
reads (YADE's TableParamReader), or a sweep description (rockfill-sweep/1) that expands into the
same rows. Each error names the file, the line (or the field) and the column."""
from __future__ import annotations

import itertools
import math
import re
from typing import Any, Mapping
from dataclasses import dataclass, field

import numpy as np

from rockfill.inputs.params import InputFileError, finite_number, read_json, read_text

SWEEP_FORMAT = "rockfill-sweep/1"
SWEEP_KEYS = {"format", "method", "parameters", "n", "seed", "fixed", "description"}
MAX_ROWS = 100_000
_NAME = re.compile(r"!?[A-Za-z_][A-Za-z0-9_.]*!?$")
_INT = re.compile(r"[+-]?[0-9]+$")


@dataclass
class Row:
    index: int        # 1.. in table order
    line: int | None  # line of the table file (yade-batch's job number); None for a sweep
    values: dict      # column -> value


@dataclass
class Table:
    path: str
    columns: list     # in file order (a trailing "!" dropped as YADE does, see _header)
    rows: list = field(default_factory=list)
    header_line: int | None = None

    def where(self, row: Row) -> str:
        return f"{self.path}: line {row.line}" if row.line is not None else f"{self.path}: row {row.index}"


def is_note(column: str) -> bool:
    """'description' and '!NAME' columns describe a row (yade-batch reads '!' columns itself);
    they are no parameters."""
    return column == "description" or column.startswith("!")


# ---------------------------------------------------------------- the table format
def _fields(line):
    """The blank-separated fields of a line, '#' starting a comment (as in YADE)."""
    return line.split("#", 1)[0].split()


def _header(path, lineno, fields):
    """Column names; as in YADE, a trailing '!' (a column that names the row in yade-batch's
    job list) is dropped unless there is a 'description' column."""
    columns = []
    for i, name in enumerate(fields, start=1):
        if not _NAME.match(name):
            raise InputFileError(f"{path}: line {lineno}: column {i} {name!r}: not a column name "
                                 f"(a dotted parameter name like test.friction, unquoted)")
        if name.endswith("!") and not name.startswith("!") and "description" not in fields:
            name = name[:-1]
        if name in columns:
            raise InputFileError(f"{path}: line {lineno}: column {name!r} appears twice (columns "
                                 f"{columns.index(name) + 1} and {i})")
        columns.append(name)
    return columns


def parse_value(token: str) -> int | float | bool | str:
    """A table value as YADE evaluates it: a quoted string, an int, a float, True/False; other
    words are kept as strings. Raises ValueError for a broken quote."""
    if token[0] in "'\"":
        q = token[0]
        if len(token) < 2 or token[-1] != q or q in token[1:-1]:
            raise ValueError(f"{token!r}: unterminated or stray quote (values cannot contain blanks, as in YADE's tables)")
        return token[1:-1]
    if "'" in token or '"' in token:
        raise ValueError(f"{token!r}: stray quote")
    if _INT.match(token):
        return int(token)
    if token in ("True", "False"):
        return token == "True"
    try:
        return float(token)
    except ValueError:
        return token


def _row(path, lineno, columns, fields, previous, index):
    if len(fields) != len(columns):
        raise InputFileError(f"{path}: line {lineno}: {len(fields)} fields, but the header has {len(columns)} "
                             f"({' '.join(columns)})")
    values = {}
    for col, tok in zip(columns, fields):
        if tok == "=":  # YADE: the value of the previous row
            if previous is None:
                raise InputFileError(f"{path}: line {lineno}: column {col}: '=' on the first row (no previous value)")
            values[col] = previous.values[col]
            continue
        try:
            values[col] = parse_value(tok)
        except ValueError as e:
            raise InputFileError(f"{path}: line {lineno}: column {col}: {e}") from None
    return Row(index, lineno, values)


def read_table(path: str) -> Table:
    """A parameter table: the first non-comment line names the columns, then one row per line."""
    table = None
    for lineno, line in enumerate(read_text(path).splitlines(), start=1):
        fields = _fields(line)
        if not fields:
            continue
        if table is None:
            table = Table(path, _header(path, lineno, fields), header_line=lineno)
            continue
        prev = table.rows[-1] if table.rows else None
        table.rows.append(_row(path, lineno, table.columns, fields, prev, len(table.rows) + 1))
    if table is None:
        raise InputFileError(f"{path}: empty table: no header line (column names)")
    if not table.rows:
        raise InputFileError(f"{path}: line {table.header_line}: a header but no rows")
    return table


# ---------------------------------------------------------------- the sweep format
def _bad(path, where, msg):
    raise InputFileError(f"{path}: {where}: {msg}")


def _scalar(path, where, v):
    if isinstance(v, (str, bool)) or finite_number(v):
        return v
    _bad(path, where, f"{str(v)[:60]}: expected a number, a string or true/false")


def _count(path, where, v, lo):
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        _bad(path, where, f"{str(v)[:60]}: must be an integer >= {lo}")
    return v


def _names(path, group, d):
    if not isinstance(d, dict):
        _bad(path, group, "must be an object of column name: value")
    for name in d:
        if not _NAME.match(name) or is_note(name) or name.endswith("!"):
            _bad(path, f"{group}.{name}", "not a parameter name (like test.friction)")


def _grid(path, parameters):
    for name, v in parameters.items():
        if not isinstance(v, list) or not v:
            _bad(path, f"parameters.{name}", "a grid needs a non-empty list of values")
        for i, x in enumerate(v):
            _scalar(path, f"parameters.{name}[{i}]", x)
    size = math.prod(len(v) for v in parameters.values())
    if size > MAX_ROWS:
        _bad(path, "parameters", f"the grid has {size} rows (more than {MAX_ROWS})")
    names = list(parameters)
    return [dict(zip(names, combo)) for combo in itertools.product(*parameters.values())]


def latin_hypercube(ranges: Mapping[str, tuple[float, float]], n: int, seed: int) -> list[dict[str, float]]:
    """n samples, one per stratum of each range [lo, hi] (NumPy's Generator, deterministic per
    seed): each range is cut into n equal strata, each stratum used once, at a uniform point."""
    rng = np.random.default_rng(seed)
    cols = {}
    for name, (lo, hi) in ranges.items():
        strata = rng.permutation(n)
        cols[name] = lo + (strata + rng.random(n)) / n * (hi - lo)
    return [{name: float(cols[name][i]) for name in ranges} for i in range(n)]


def _lhs(path, d, parameters):
    n = _count(path, "n", d.get("n"), 1)
    if n > MAX_ROWS:
        _bad(path, "n", f"{n}: more than {MAX_ROWS} rows")
    seed = _count(path, "seed", d.get("seed", 0), 0)
    for name, v in parameters.items():
        if not (isinstance(v, list) and len(v) == 2 and all(finite_number(x) for x in v) and v[0] < v[1]):
            _bad(path, f"parameters.{name}", f"{str(v)[:60]}: LHS needs a range [lo, hi] of finite numbers, lo < hi")
        if name == "seed":
            _bad(path, "parameters.seed", "the specimen seed is an integer: give it in 'fixed' or sweep it in a grid")
    return latin_hypercube(parameters, n, seed)


def _check_sweep_keys(path, d):
    if not isinstance(d, dict):
        _bad(path, "top level", "must be a JSON object")
    if d.get("format") != SWEEP_FORMAT:
        _bad(path, "format", f"{str(d.get('format'))[:60]!r}: expected {SWEEP_FORMAT!r}")
    unknown = set(d) - SWEEP_KEYS
    if unknown:
        _bad(path, "top level", f"unknown field(s) {', '.join(sorted(unknown))} (allowed: {', '.join(sorted(SWEEP_KEYS))})")
    if d.get("method") not in ("grid", "lhs"):
        _bad(path, "method", f"{str(d.get('method'))[:60]!r}: allowed 'grid', 'lhs'")
    if d["method"] == "grid" and ("n" in d or "seed" in d):
        _bad(path, "n" if "n" in d else "seed", "only for method 'lhs' (the specimen seed of a grid goes in "
             "'fixed' or 'parameters')")


def sweep_table(d: Any, path: str = "sweep") -> Table:
    """The rows of a sweep description (already read from JSON)."""
    _check_sweep_keys(path, d)
    parameters, fixed = d.get("parameters"), d.get("fixed", {})
    _names(path, "parameters", parameters)
    if not parameters:
        _bad(path, "parameters", "empty: name at least one swept parameter")
    _names(path, "fixed", fixed)
    for name, v in fixed.items():
        _scalar(path, f"fixed.{name}", v)
    both = set(parameters) & set(fixed)
    if both:
        _bad(path, "fixed", f"{', '.join(sorted(both))} both swept and fixed")
    samples = _grid(path, parameters) if d["method"] == "grid" else _lhs(path, d, parameters)
    rows = [Row(i, None, dict(fixed, **s)) for i, s in enumerate(samples, start=1)]
    return Table(path, list(parameters) + list(fixed), rows)


def load_sweep(path: str) -> Table:
    return sweep_table(read_json(path), path)


def load(path: str) -> Table:
    """A study's rows from a table or a sweep file (JSON: a file whose first character is '{')."""
    text = read_text(path)
    return load_sweep(path) if text.lstrip().startswith("{") else read_table(path)
