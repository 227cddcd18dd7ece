"""CSV tables as every output of rockfill writes and reads them: a header line of column names,
then one line per row, comma-separated (a cell with a comma or a quote is quoted, as spreadsheets
do), written atomically.

Numbers are written to `digits` significant digits (None: Python's repr, exact), integer columns
as integers; strings as they are; None as an empty cell."""
from __future__ import annotations

import csv
import io
from typing import Iterable, Mapping, Sequence

import numpy as np

from rockfill.common.atomic import atomic_write_text


def format_cell(value: object, digits: int | None = 10, integer: bool = False) -> str:
    """One cell: an int, a str or None as it is (None empty), a float to `digits` significant
    digits (repr when digits is None); integer=True writes the value as an integer."""
    if value is None:
        return ""
    if integer:
        return str(int(value))
    if isinstance(value, (str, int)):
        return str(value)
    return repr(float(value)) if digits is None else f"{float(value):.{digits}g}"


def table_text(columns: Sequence[str], rows: Iterable[Mapping | Sequence], digits: int | None = 10,
               int_columns: Iterable[str] = ()) -> str:
    """The CSV text of rows: each row a dict by column name or a sequence in column order."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for row in rows:
        cells = (row[c] for c in columns) if isinstance(row, dict) else row
        w.writerow([format_cell(v, digits, c in int_columns) for c, v in zip(columns, cells)])
    return buf.getvalue()


def write_table(path: str, columns: Sequence[str], rows: Iterable[Mapping | Sequence], digits: int | None = 10,
                int_columns: Iterable[str] = ()) -> None:
    """table_text written atomically to path."""
    atomic_write_text(path, table_text(columns, rows, digits, int_columns))


def write_columns(path: str, table: Mapping[str, Sequence], columns: Sequence[str], digits: int | None = 10,
                  int_columns: Iterable[str] = ()) -> None:
    """A dict of equal-length arrays (an event table, a snapshot) as CSV."""
    write_table(path, columns, zip(*(table[c] for c in columns)), digits, int_columns)


class Table(dict):
    """A CSV read back: column name -> numpy array (float for numeric columns, str otherwise),
    in the file's column order."""

    @property
    def columns(self) -> list[str]:
        return list(self)

    def __len__(self) -> int:  # the number of rows, like a data frame
        return len(next(iter(self.values()))) if dict.__len__(self) else 0

    def rows(self) -> list[dict]:
        """The rows as dicts of Python values."""
        cols = [self[c].tolist() for c in self.columns]
        return [dict(zip(self.columns, r)) for r in zip(*cols)]


def _column(cells):
    try:
        return np.array([float(c) if c != "" else np.nan for c in cells], dtype=float)
    except ValueError:
        return np.array(cells, dtype=str)


def read_table(path: str) -> Table:
    """A CSV written by write_table (or any CSV with a header line) as a Table."""
    with open(path, newline="") as f:
        lines = [r for r in csv.reader(f) if r]
    if not lines:
        raise ValueError(f"{path}: empty file (no header line)")
    columns, body = lines[0], lines[1:]
    for i, cells in enumerate(body):
        if len(cells) != len(columns):
            raise ValueError(f"{path}, line {i + 2}: {len(cells)} cells, the header has {len(columns)}")
    return Table((c, _column([r[k] for r in body])) for k, c in enumerate(columns))
