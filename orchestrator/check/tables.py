"""Result and reference tables: reading a CSV (quoted or plain names, decimal
text, string columns beside it) into a :class:`Table`, with its checks."""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..values import parse_decimal


@dataclass(frozen=True)
class Table:
    """A time series: ``time`` and one float column per name.

    Parameters
    ----------
    source : str
        What the table was read from (a path, or a description), used in messages.
    names : tuple of str
        Column names without the time column.
    time : ndarray, shape (n,)
        [s], non-decreasing.
    values : ndarray, shape (n, len(names))
    lines : ndarray of int, optional
        File line of each row (for messages); row index + 2 when not from a file.
    units : dict
        Column name -> unit, where known.
    text : dict
        Non-numeric columns (String variables), name -> their cells; not in ``names``
        and never compared (a report names them).
    """

    source: str
    names: tuple[str, ...]
    time: np.ndarray
    values: np.ndarray
    lines: np.ndarray | None = None
    units: Mapping[str, str] = field(default_factory=dict)
    text: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]

    def line(self, row: int) -> int:
        return int(self.lines[row]) if self.lines is not None else row + 2

    @staticmethod
    def from_arrays(source: str, time: Sequence[float], columns: Mapping[str, Sequence[float]],
                    units: Mapping[str, str] | None = None) -> Table:
        """A table from in-memory arrays (checked like a file)."""
        names = tuple(columns)
        time_array = np.asarray(time, dtype=np.float64)
        values = np.empty((len(time_array), len(names)))
        for index, name in enumerate(names):
            column = np.asarray(columns[name], dtype=np.float64)
            if column.shape != time_array.shape:
                raise InputError(f"{source}: column '{name}' has {column.size} values for "
                                 f"{time_array.size} times")
            values[:, index] = column
        table = Table(source, names, time_array, values, None, dict(units or {}))
        _check_time(table)
        return table


def _number(text: str) -> float:
    try:
        return parse_decimal(text)
    except ValueError:
        lowered = text.strip().lower()
        if lowered == "true":
            return 1.0
        if lowered == "false":
            return 0.0
        raise


def _header(path: Path, numbered: list[tuple[int, list[str]]]) -> list[str]:
    """The header row's names, time first, none empty or repeated."""
    header = [name.strip() for name in numbered[0][1]]
    if len(header) < 1 or not header[0]:
        raise InputError(f"{path}: the header must start with the time column")
    seen: set[str] = set()
    for name in header:
        if not name:
            raise InputError(f"{path}: line {numbered[0][0]}: empty column name")
        if name in seen:
            raise InputError(f"{path}: column '{name}' appears twice in the header")
        seen.add(name)
    return header


def _numbers(path: Path, header: list[str], cells: list[list[str]],
             lines: np.ndarray) -> np.ndarray:
    """The cells as floats; a cell that is no number names its column and line."""
    try:
        # numpy reads cells as Python's float does ("1_5" is 15): only when every cell
        # is a plain decimal number is its fast conversion the same as the strict one.
        if not all(_is_decimal(cell) for row in cells for cell in row):
            raise ValueError("a cell is not a plain decimal number")
        return np.array(cells, dtype=np.float64)
    except ValueError:
        data = np.empty((len(cells), len(header)))
        for col, name in enumerate(header):
            for index, row in enumerate(cells):
                try:
                    data[index, col] = _number(row[col])
                except ValueError:
                    raise InputError(f"{path}: column '{name}', line {lines[index]}: "
                                     f"{row[col].strip()!r} is not a number") from None
        return data


def read_table(path: Path | str) -> Table:
    """Read a CSV with a header row, time first (FMI cross-check layout).

    Accepts what ``orchestrate``, ``fmpy simulate`` and the repository's references
    write: quoted or bare names (RFC 4180: a name may hold ``"`` doubled, ``,`` or a
    line break), ``true``/``false`` as 1/0. Units and types are taken from a run record
    (``<stem>.run.json``) beside the file when it lists them. A non-numeric column
    (type String in the run record, or no cell of it a number) goes to ``Table.text``.

    Raises
    ------
    InputError
        Missing or unreadable file, no header, a duplicate or empty name, a row of the
        wrong length, a value that is not a number, time not finite or decreasing.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        with path.open(newline="", encoding="utf-8-sig") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise InputError(f"{path}: cannot read: {err}") from None
    numbered = [(line, row) for line, row in enumerate(rows, start=1)
                if row and any(cell.strip() for cell in row)]
    if not numbered:
        raise InputError(f"{path}: empty file (no header row)")
    header = _header(path, numbered)
    body = numbered[1:]
    if not body:
        raise InputError(f"{path}: no data rows")
    for line, row in body:
        if len(row) != len(header):
            raise InputError(f"{path}: line {line}: {len(row)} values for {len(header)} "
                             "columns")
    cells = [row for _, row in body]
    lines = np.array([line for line, _ in body])
    strings = _strings_beside(path)
    text = {name: tuple(row[col] for row in cells) for col, name in enumerate(header)
            if col > 0 and (name in strings or not any(_is_number(row[col]) for row in cells))}
    if text:
        keep = [col for col, name in enumerate(header) if name not in text]
        header = [header[col] for col in keep]
        cells = [[row[col] for col in keep] for row in cells]
    data = _numbers(path, header, cells, lines)
    table = Table(str(path), tuple(header[1:]), data[:, 0].copy(), data[:, 1:].copy(), lines,
                  _units_beside(path), text)
    _check_time(table)
    return table


def _reads(parse: Any, text: str) -> bool:
    """Whether ``parse(text)`` reads ``text`` (raises no ValueError)."""
    try:
        parse(text)
    except ValueError:
        return False
    return True


def _is_decimal(text: str) -> bool:
    return _reads(parse_decimal, text)


def _is_number(text: str) -> bool:
    return _reads(_number, text)


def _strings_beside(path: Path) -> set[str]:
    """Names of the String columns the run record beside a result CSV lists."""
    import json

    try:
        record = json.loads(path.with_suffix(".run.json").read_text())
    except (OSError, ValueError):
        return set()
    columns = record.get("columns") if isinstance(record, dict) else None
    if not isinstance(columns, list):
        return set()
    return {str(c["name"]) for c in columns
            if isinstance(c, dict) and c.get("type") == "String" and c.get("name")}


def _units_beside(path: Path) -> dict[str, str]:
    """Units from the run record next to a result CSV, if it lists its columns."""
    import json

    record_path = path.with_suffix(".run.json")
    try:
        record = json.loads(record_path.read_text())
    except (OSError, ValueError):
        return {}
    columns = record.get("columns") if isinstance(record, dict) else None
    units: dict[str, str] = {}
    if isinstance(columns, dict):
        columns = [{"name": k, **v} if isinstance(v, dict) else {"name": k} for k, v in
                   columns.items()]
    if isinstance(columns, list):
        for entry in columns:
            if isinstance(entry, dict) and entry.get("unit") and entry.get("name"):
                units[str(entry["name"])] = str(entry["unit"])
    return units


def _check_time(table: Table) -> None:
    time = table.time
    bad = np.flatnonzero(~np.isfinite(time))
    if bad.size:
        row = int(bad[0])
        raise InputError(f"{table.source}: time is {float(time[row])!r} at line "
                         f"{table.line(row)}")
    steps = np.flatnonzero(np.diff(time) < 0)
    if steps.size:
        row = int(steps[0]) + 1
        raise InputError(f"{table.source}: time decreases at line {table.line(row)} "
                         f"({float(time[row - 1])!r} -> {float(time[row])!r})")


def check_finite(table: Table, names: Iterable[str]) -> None:
    for name in names:
        column = table.column(name)
        bad = np.flatnonzero(~np.isfinite(column))
        if bad.size:
            row = int(bad[0])
            raise InputError(f"{table.source}: column '{name}' is {float(column[row])!r} at "
                             f"t = {table.time[row]:.9g} s (line {table.line(row)})")


