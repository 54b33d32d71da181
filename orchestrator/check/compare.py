"""Compare a result CSV with a reference CSV: ``orchestrate compare`` and :func:`compare`.

Columns are matched by name and compared on the **reference's** time grid. At every
reference time the result is taken as is where one of its rows has the same time
(within :data:`TIME_MATCH`), and interpolated linearly between its two neighbouring
rows otherwise; nothing is extrapolated. Each column has a tolerance band

    |result(t) - ref(t)| <= atol + rtol * |ref(t)| + range_tol * (max ref - min ref)

(the last term, zero by default, is a band relative to the column's range as in the
FMI cross-check tools; the extrema are taken over the compared reference rows). A
column passes when every compared point is inside its band, the boundary included.

Events: a time stamp that appears twice in a row in a file is a jump, the first row
holding the value just before it (left limit), the last the value just after (right
limit); rows in between are not compared. Where both files have the jump, left is
compared with left and right with right. Where only one of them has it, the single
value of the other file is compared with the closer of the two limits (a result
recorded at an event time may hold either). Linear interpolation never crosses a jump
of the result: between two rows it uses the right limit of the earlier and the left
limit of the later.

Tolerances come from, most specific first: ``--tolerance COLUMN=...`` (an exact name
before a pattern), ``RelTol.COLUMN``/``AbsTol.COLUMN``/``RangeTol.COLUMN`` of the
tolerance file, ``--rtol``/``--atol``/``--range-tol``, ``RelTol``/``AbsTol``/``RangeTol``
of the file, then the defaults (numpy's ``isclose``: rtol 1e-5, atol 1e-8, range 0).
The tolerance file uses the FMI cross-check ``.opt`` form (``key, value`` lines); when
none is given, ``<reference stem>.opt`` beside the reference is used if it exists.

A failed comparison is summed up by its worst columns in the engineer's measure: the
largest |result - reference| of a column relative to the reference's range
(max - min over the compared rows), with the band ratio beside it. A column whose
range is below :data:`RANGE_FLOOR` of its largest magnitude (constant but for
rounding) is measured against that magnitude instead; one that is zero throughout has
no measure and is ranked after the others, by its band ratio. The parameters and
settings the two files were computed with are compared too, where both carry a record
(:mod:`orchestrator.parameter_records`).
"""

from __future__ import annotations

import csv
import fnmatch
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, UsageError
from ..parameter_records import ParameterDiff, parameter_diff_of
from ..values import parse_decimal

DEFAULT_RTOL = 1e-5
DEFAULT_ATOL = 1e-8
DEFAULT_RANGE_TOL = 0.0
#: Two time stamps closer than TIME_MATCH * max(1 s, largest |t| of the reference) are
#: the same instant (far below any communication step; absorbs ``n * h`` round-off).
TIME_MATCH = 1e-9
TOLERANCE_KEYS = {"reltol": "rtol", "abstol": "atol", "rangetol": "range_tol"}
KEY_SPELLING = {"rtol": "RelTol", "atol": "AbsTol", "range_tol": "RangeTol"}
_PATTERN_CHARS = "*?["
#: A reference column whose range (max - min) is below RANGE_FLOOR times its largest
#: magnitude is constant but for rounding: its deviation is measured against that
#: magnitude, not against the range.
RANGE_FLOOR = 1e-9
#: Columns a failed comparison's summary lists.
WORST_SHOWN = 5


# -- tables ----------------------------------------------------------------------------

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
    header = [name.strip() for name in numbered[0][1]]
    body = numbered[1:]
    if len(header) < 1 or not header[0]:
        raise InputError(f"{path}: the header must start with the time column")
    seen: set[str] = set()
    for name in header:
        if not name:
            raise InputError(f"{path}: line {numbered[0][0]}: empty column name")
        if name in seen:
            raise InputError(f"{path}: column '{name}' appears twice in the header")
        seen.add(name)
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
    try:
        # numpy reads cells as Python's float does ("1_5" is 15): only when every cell
        # is a plain decimal number is its fast conversion the same as the strict one.
        if not all(_is_decimal(cell) for row in cells for cell in row):
            raise ValueError("a cell is not a plain decimal number")
        data = np.array(cells, dtype=np.float64)
    except ValueError:
        data = np.empty((len(cells), len(header)))
        for col, name in enumerate(header):
            for index, row in enumerate(cells):
                try:
                    data[index, col] = _number(row[col])
                except ValueError:
                    raise InputError(f"{path}: column '{name}', line {lines[index]}: "
                                     f"{row[col].strip()!r} is not a number") from None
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


def _check_finite(table: Table, names: Iterable[str]) -> None:
    for name in names:
        column = table.column(name)
        bad = np.flatnonzero(~np.isfinite(column))
        if bad.size:
            row = int(bad[0])
            raise InputError(f"{table.source}: column '{name}' is {float(column[row])!r} at "
                             f"t = {table.time[row]:.9g} s (line {table.line(row)})")


# -- tolerances ------------------------------------------------------------------------

@dataclass(frozen=True)
class Tolerance:
    """The band of one column: ``atol + rtol * |ref| + range_tol * range(ref)``.

    ``origin`` says where each of the three numbers came from.
    """

    rtol: float = DEFAULT_RTOL
    atol: float = DEFAULT_ATOL
    range_tol: float = DEFAULT_RANGE_TOL
    origin: Mapping[str, str] = field(default_factory=dict)

    def band(self, reference: np.ndarray, span: float) -> np.ndarray:
        """Half-width of the band at each reference value (same unit as the column)."""
        return self.atol + self.rtol * np.abs(reference) + self.range_tol * span


@dataclass(frozen=True)
class ToleranceFile:
    """Tolerances read from a ``.opt`` file.

    ``values`` maps ``(quantity, column or None)`` to ``(value, line)``; quantity is
    ``rtol``, ``atol`` or ``range_tol``; column ``None`` is the global entry.
    """

    path: Path
    values: Mapping[tuple[str, str | None], tuple[float, int]]
    found_beside_reference: bool = False


def _tolerance_value(text: str, where: str) -> float:
    try:
        value = parse_decimal(text)
    except ValueError:
        raise InputError(f"{where}: {text.strip()!r} is not a number") from None
    if not (math.isfinite(value) and value >= 0):
        raise InputError(f"{where}: tolerance {value!r} must be a finite number >= 0")
    return value


def read_tolerance_file(path: Path | str, found_beside_reference: bool = False
                        ) -> ToleranceFile:
    """Read ``RelTol``/``AbsTol``/``RangeTol`` entries, global or ``.<column>``.

    Every other key (``StartTime``, ``StopTime``, ``StepSize``, ``StartValue.*``,
    ``Input*``, ...) is ignored; keys are case-insensitive, blank lines and lines
    starting with ``#`` are skipped.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read: {err}") from None
    values: dict[tuple[str, str | None], tuple[float, int]] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition(",")
        if not sep:
            raise InputError(f"{path}: line {number}: {line!r} is not 'key, value'")
        key = key.strip()
        head, dot, column = key.partition(".")
        quantity = TOLERANCE_KEYS.get(head.lower())
        if quantity is None:
            continue
        if dot and not column:
            raise InputError(f"{path}: line {number}: '{key}' names no column")
        values[(quantity, column or None)] = (
            _tolerance_value(value, f"{path}: line {number}: {key}"), number)
    return ToleranceFile(path, values, found_beside_reference)


def tolerance_file_beside(reference: Path | str) -> Path | None:
    """``<reference stem>.opt`` in the reference's folder, if it exists."""
    candidate = Path(reference).with_suffix(".opt")
    return candidate if candidate.is_file() else None


def parse_tolerance_override(text: str) -> tuple[str, float, float | None]:
    """``COLUMN=RTOL[,ATOL]`` of ``--tolerance`` -> (column or pattern, rtol, atol)."""
    name, sep, numbers = text.partition("=")
    parts = [p.strip() for p in numbers.split(",")] if sep else []
    if not name.strip() or not 1 <= len(parts) <= 2 or not all(parts):
        raise UsageError(f"--tolerance {text!r}: expected COLUMN=RTOL[,ATOL]")
    rtol = _tolerance_value(parts[0], f"--tolerance {text}")
    atol = _tolerance_value(parts[1], f"--tolerance {text}") if len(parts) == 2 else None
    return name.strip(), rtol, atol


def _is_pattern(name: str) -> bool:
    return any(ch in name for ch in _PATTERN_CHARS)


def _most_specific(column: str, entries: Sequence[tuple[str, Any]]) -> Any | None:
    """The entry for ``column``: its exact name, else the last pattern matching it."""
    for name, value in reversed(entries):
        if name == column:
            return value
    for name, value in reversed(entries):
        if _is_pattern(name) and fnmatch.fnmatchcase(column, name):
            return value
    return None


def resolve_tolerances(columns: Sequence[str], reference_columns: Sequence[str], *,
                       rtol: float | None = None, atol: float | None = None,
                       range_tol: float | None = None,
                       overrides: Sequence[tuple[str, float, float | None]] = (),
                       tolerance_file: ToleranceFile | None = None) -> dict[str, Tolerance]:
    """The tolerance of each compared column (precedence in the module docstring).

    A per-column name (``--tolerance`` or ``RelTol.<column>``) that names no reference
    column and matches none as a pattern is an error: a typo must not leave the
    default in force unnoticed.
    """
    for name, _, _ in overrides:
        _require_matches(name, reference_columns, f"--tolerance {name}")
    file_entries: dict[str, list[tuple[str, tuple[float, str]]]] = {
        q: [] for q in TOLERANCE_KEYS.values()}
    file_globals: dict[str, tuple[float, str]] = {}
    if tolerance_file is not None:
        label = tolerance_file.path.name
        for (quantity, column), (value, line) in tolerance_file.values.items():
            key = KEY_SPELLING[quantity]
            if column is None:
                file_globals[quantity] = (value, f"{label}:{line}")
            else:
                _require_matches(column, reference_columns,
                                 f"{tolerance_file.path}: line {line}: {key}.{column}")
                file_entries[quantity].append((column, (value, f"{label}:{line}")))
    cli_globals = {"rtol": rtol, "atol": atol, "range_tol": range_tol}
    defaults = {"rtol": DEFAULT_RTOL, "atol": DEFAULT_ATOL, "range_tol": DEFAULT_RANGE_TOL}
    cli_columns = {
        "rtol": [(n, (r, f"--tolerance {n}")) for n, r, _ in overrides],
        "atol": [(n, (a, f"--tolerance {n}")) for n, _, a in overrides if a is not None],
        "range_tol": []}
    result: dict[str, Tolerance] = {}
    for column in columns:
        chosen: dict[str, float] = {}
        origin: dict[str, str] = {}
        for quantity in ("rtol", "atol", "range_tol"):
            candidates = [
                _most_specific(column, cli_columns[quantity]),
                _most_specific(column, file_entries[quantity]),
                (cli_globals[quantity], f"--{quantity.replace('_', '-')}")
                if cli_globals[quantity] is not None else None,
                file_globals.get(quantity),
                (defaults[quantity], "default"),
            ]
            value, where = next(c for c in candidates if c is not None)
            chosen[quantity], origin[quantity] = float(value), where
        result[column] = Tolerance(chosen["rtol"], chosen["atol"], chosen["range_tol"], origin)
    return result


def _overruled_options(chosen: Mapping[str, Tolerance],
                       given: Mapping[str, float | None]) -> tuple[str, ...]:
    """For each global option given, the columns whose value a tolerance file set instead
    (a file's per-column entry is more specific, so it wins: it must be said)."""
    lines = []
    for quantity, value in given.items():
        if value is None:
            continue
        option = f"--{quantity.replace('_', '-')}"
        # a file's entry has the origin FILE:LINE; the others start with "--" or are "default"
        from_file = [tol.origin[quantity] for tol in chosen.values()
                     if not tol.origin[quantity].startswith("--")
                     and tol.origin[quantity] != "default"]
        if from_file:
            files = ", ".join(sorted({where.rsplit(":", 1)[0] for where in from_file}))
            lines.append(f"note: {files} sets {quantity} of {len(from_file)} column(s), "
                         f"overruling {option} {value:g} there (--no-tolerances: {option} "
                         "for every column)")
    return tuple(lines)


def _require_matches(name: str, columns: Sequence[str], where: str) -> None:
    if name in columns:
        return
    if _is_pattern(name) and any(fnmatch.fnmatchcase(c, name) for c in columns):
        return
    raise InputError(f"{where}: names no column of the reference")


# -- the comparison ---------------------------------------------------------------------

@dataclass(frozen=True)
class ColumnComparison:
    """How one column of the result compares with the reference.

    Attributes
    ----------
    name : str
    tolerance : Tolerance
    passed : bool
        Every compared point inside the band.
    worst_time, worst_deviation, worst_band, worst_ratio : float
        At the point of the largest ratio |deviation| / band: its time [s], the signed
        deviation result - reference and the band there (column unit), the ratio.
    max_abs_deviation, max_abs_time : float
        The largest |deviation| and its time [s] (may differ from the worst ratio).
    outside : int
        Number of compared points outside the band.
    time, reference, result, deviation, band : ndarray
        The compared points (for plots and further analysis).
    unit : str or None
    reference_range, reference_magnitude : float
        max - min and max |value| of the reference over the compared rows [column unit]
        (the range is the one ``range_tol`` multiplies).
    """

    name: str
    tolerance: Tolerance
    passed: bool
    worst_time: float
    worst_deviation: float
    worst_band: float
    worst_ratio: float
    max_abs_deviation: float
    max_abs_time: float
    outside: int
    time: np.ndarray = field(repr=False)
    reference: np.ndarray = field(repr=False)
    result: np.ndarray = field(repr=False)
    deviation: np.ndarray = field(repr=False)
    band: np.ndarray = field(repr=False)
    unit: str | None = None
    reference_range: float = math.nan
    reference_magnitude: float = math.nan

    @property
    def max_deviation(self) -> float:
        """The signed result - reference [column unit] where |deviation| is largest
        (at ``max_abs_time``)."""
        if not self.deviation.size:
            return 0.0
        return float(self.deviation[int(np.argmax(np.abs(self.deviation)))])

    @property
    def scale(self) -> tuple[float, str]:
        """What the largest deviation is measured against [column unit], and its name.

        ``(range, "range")``: the reference's max - min, unless that is below
        :data:`RANGE_FLOOR` times its largest magnitude; then
        ``(magnitude, "|reference|")``; ``(0.0, "zero")`` for a reference that is 0
        throughout.
        """
        if self.reference_range > RANGE_FLOOR * self.reference_magnitude:
            return self.reference_range, "range"
        if self.reference_magnitude > 0:
            return self.reference_magnitude, "|reference|"
        return 0.0, "zero"

    @property
    def relative_deviation(self) -> float:
        """``max_abs_deviation`` / :attr:`scale` (a fraction, not %); inf for a
        deviation from a reference that is 0 throughout, 0 for none."""
        scale, _ = self.scale
        if scale > 0:
            return self.max_abs_deviation / scale
        return math.inf if self.max_abs_deviation > 0 else 0.0


@dataclass(frozen=True)
class Comparison:
    """The outcome of :func:`compare`.

    Attributes
    ----------
    result_source, reference_source : str
    columns : list of ColumnComparison
        In the reference's column order.
    ignored : list of str
        Result columns not in the reference (not compared).
    not_selected : list of str
        Reference columns left out by ``variables``.
    not_numeric : list of str
        Non-numeric (String) reference columns: never compared, named in the report.
    tolerance_file : ToleranceFile or None
    unread_tolerance_file : Path or None
        The sidecar beside the reference that ``tolerances=False`` (``--no-tolerances``)
        left unread; the report says so.
    overruled : tuple of str
        One line per global option (``--rtol``, ``--atol``, ``--range-tol``) that a
        tolerance file's per-column entries overrule, with the count; the report prints
        them, so a file never beats a number on the command line silently.
    parameters : ParameterDiff or None
        How the parameters and settings recorded for the result differ from those of
        the reference (:mod:`orchestrator.parameter_records`); None when not looked for.
    reference_rows : int
        Rows of the reference.
    compared_rows : int
        Reference rows inside the result's time range (the others are not compared).
    result_range, reference_range : (float, float)
        First and last time [s] of each file.
    partial_allowed : bool
        Whether reference rows outside the result's time range are accepted.
    """

    result_source: str
    reference_source: str
    columns: list[ColumnComparison]
    ignored: list[str]
    not_selected: list[str]
    tolerance_file: ToleranceFile | None
    reference_rows: int
    compared_rows: int
    result_range: tuple[float, float]
    reference_range: tuple[float, float]
    result_rows: int
    partial_allowed: bool = False
    result_table: Table | None = field(default=None, repr=False)
    reference_table: Table | None = field(default=None, repr=False)
    unread_tolerance_file: Path | None = None
    overruled: tuple[str, ...] = ()
    not_numeric: list[str] = field(default_factory=list)
    parameters: ParameterDiff | None = None

    @property
    def uncovered_rows(self) -> int:
        """Reference rows outside the result's time range."""
        return self.reference_rows - self.compared_rows

    @property
    def failed_columns(self) -> list[ColumnComparison]:
        return [c for c in self.columns if not c.passed]

    @property
    def worst_columns(self) -> list[ColumnComparison]:
        """The failed columns, the largest deviation relative to the reference's range
        first (:attr:`ColumnComparison.relative_deviation`); columns whose reference is
        0 throughout last, by band ratio; ties in the reference's order."""
        return sorted(self.failed_columns, key=lambda col: (
            (1, -col.worst_ratio) if col.scale[1] == "zero" else (0, -col.relative_deviation)))

    @property
    def passed(self) -> bool:
        """All columns within tolerance, and the result covers the reference's time
        range (unless partial coverage was allowed)."""
        covered = self.partial_allowed or self.uncovered_rows == 0
        return covered and not self.failed_columns

    @property
    def exit_code(self) -> int:
        return 0 if self.passed else 1

    def __getitem__(self, name: str) -> ColumnComparison:
        for column in self.columns:
            if column.name == name:
                return column
        raise KeyError(name)

    def report(self) -> str:
        """The text ``orchestrate compare`` prints."""
        return format_comparison(self)

    def save_report(self, path: Path | str) -> Path:
        """Write the interactive HTML report of this comparison (docs/reports.md) to
        ``path``, an ``.html`` file; returns it."""
        from ..reports import check_report_path, write_comparison_report
        from ..settings import path_argument

        return write_comparison_report(
            self, check_report_path(path_argument("path", path), "path"))

    def _repr_html_(self) -> str:
        """A notebook shows the comparison's report (docs/reports.md)."""
        from ..reports import comparison_report_html, inline_frame

        return inline_frame(comparison_report_html(self))


def _side_values(result_time: np.ndarray, result_values: np.ndarray, times: np.ndarray,
                 match: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left and right result values at ``times`` (rows x columns) and whether the
    result has a jump (two or more rows) at each time."""
    lo = np.searchsorted(result_time, times - match, side="left")
    hi = np.searchsorted(result_time, times + match, side="right")
    coincide = hi > lo
    last = len(result_time) - 1
    # Interpolation: between the last row before t and the first row after it.
    after = np.clip(lo, 1, last)
    before = after - 1
    t0, t1 = result_time[before], result_time[after]
    with np.errstate(invalid="ignore", divide="ignore"):
        weight = np.where(t1 > t0, (times - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)
    weight = weight[:, None]
    interpolated = (1.0 - weight) * result_values[before] + weight * result_values[after]
    left_index = np.clip(lo, 0, last)
    right_index = np.clip(hi - 1, 0, last)
    left = np.where(coincide[:, None], result_values[left_index], interpolated)
    right = np.where(coincide[:, None], result_values[right_index], interpolated)
    jump = coincide & (hi - lo >= 2)
    return left, right, jump


def _reference_roles(time: np.ndarray) -> np.ndarray:
    """Per reference row: 0 single, 1 first of a repeated time, 2 last, 3 in between."""
    same_as_next = np.zeros(time.size, dtype=bool)
    same_as_next[:-1] = time[1:] == time[:-1]
    same_as_prev = np.zeros(time.size, dtype=bool)
    same_as_prev[1:] = same_as_next[:-1]
    roles = np.zeros(time.size, dtype=np.int8)
    roles[same_as_next & ~same_as_prev] = 1
    roles[same_as_prev & ~same_as_next] = 2
    roles[same_as_prev & same_as_next] = 3
    return roles


def _ratio(deviation: np.ndarray, band: np.ndarray) -> np.ndarray:
    magnitude = np.abs(deviation)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = magnitude / band
    return np.where(band > 0, ratio, np.where(magnitude > 0, np.inf, 0.0))


def _select(reference_columns: Sequence[str], variables: Sequence[str] | None,
            source: str) -> list[str]:
    if variables is None:
        return list(reference_columns)
    if not variables:  # else nothing is compared and the comparison passes vacuously
        raise UsageError(f"--variables: no column named (to compare with {source})")
    chosen: list[str] = []
    for name in variables:
        if _is_pattern(name):
            matches = [c for c in reference_columns if fnmatch.fnmatchcase(c, name)]
            if not matches:
                raise UsageError(f"--variables: pattern '{name}' matches no column of {source}")
        elif name in reference_columns:
            matches = [name]
        else:
            raise UsageError(f"--variables: '{name}' is not a column of {source}")
        chosen += [m for m in matches if m not in chosen]
    return [c for c in reference_columns if c in chosen]


def _as_table(data: Any, label: str) -> Table:
    if isinstance(data, Table):
        return data
    if isinstance(data, (str, Path)):
        return read_table(data)
    if hasattr(data, "to_table"):  # a SimulationResult of orchestrator.api
        return data.to_table()
    if hasattr(data, "columns") and hasattr(data, "index"):  # a pandas DataFrame
        units = {k: v for k, v in (data.attrs.get("units") or {}).items() if v}
        if "time" in data.columns:
            time = data["time"].to_numpy()
        elif data.index.name == "time":
            time = data.index.to_numpy()
        else:
            raise InputError(f"{label}: a DataFrame needs a 'time' column or index")
        names = [str(c) for c in data.columns if c != "time"]
        return Table.from_arrays(label, time, {n: data[n].to_numpy() for n in names}, units)
    raise TypeError(f"{label}: expected a CSV path, a SimulationResult or a DataFrame with a "
                    f"'time' column, not {type(data).__name__}")


def compare(result: Any, reference: Any, *, rtol: float | None = None,
            atol: float | None = None, range_tol: float | None = None,
            tolerance: Mapping[str, float | tuple[float, float]] | Sequence[
                tuple[str, float, float | None]] | None = None,
            tolerances: Path | str | bool | None = None,
            variables: Sequence[str] | None = None,
            allow_partial: bool = False, report: Path | str | None = None) -> Comparison:
    """Compare a result with a reference, column by column, on the reference's grid.

    Parameters
    ----------
    result, reference : path, SimulationResult or pandas.DataFrame
        CSV files (``time`` first), results of :func:`orchestrator.simulate`, or frames
        with a ``time`` column.
    rtol, atol, range_tol : float, optional
        Global tolerances (relative to |ref|, absolute in the column's unit, relative
        to the column's range max - min of the reference).
    tolerance : mapping or sequence, optional
        Per column (an exact name or a pattern such as ``integrator.*``): ``{name: rtol}``,
        ``{name: (rtol, atol)}`` or ``[(name, rtol, atol or None), ...]``.
    tolerances : path, False or None
        A ``.opt`` tolerance file. ``None`` (default): ``<reference stem>.opt`` beside a
        reference file if it exists; ``False``: none.
    variables : sequence of str, optional
        Reference columns to compare (names or patterns); default all.
    allow_partial : bool
        Accept a result that covers only part of the reference's time range (the rows
        outside it are not compared); by default that fails the comparison.
    report : Path or str, optional
        Also write the comparison's interactive HTML report there (``--report``,
        docs/reports.md).

    Returns
    -------
    Comparison
        ``.passed``, ``.exit_code``, per column ``.columns``, the failed ones ranked
        ``.worst_columns``, the parameter diff ``.parameters`` (from the records beside
        CSV paths, or a SimulationResult's run record), ``.report()``.

    Raises
    ------
    InputError
        Unreadable files, a reference column missing from the result, time ranges
        that do not overlap, a non-numeric, NaN or infinite value in a compared
        column, a tolerance naming no reference column.
    """
    report_path = _report_argument(report, result, reference)
    result_table = _as_table(result, "result")
    reference_table = _as_table(reference, "reference")
    tolerance_file: ToleranceFile | None = None
    beside = (tolerance_file_beside(reference) if isinstance(reference, (str, Path))
              and tolerances in (None, False) else None)
    if tolerances is None:
        if beside is not None:
            tolerance_file = read_tolerance_file(beside, found_beside_reference=True)
    elif tolerances is not False:
        tolerance_file = read_tolerance_file(tolerances)  # type: ignore[arg-type]

    overrides: list[tuple[str, float, float | None]] = []
    if isinstance(tolerance, Mapping):
        for name, value in tolerance.items():
            if isinstance(value, (tuple, list)):
                overrides.append((name, float(value[0]), float(value[1])))
            else:
                overrides.append((name, float(value), None))
    elif tolerance is not None:
        overrides = [(n, float(r), None if a is None else float(a)) for n, r, a in tolerance]
    for name, r, a in overrides:
        for value in (r, a):
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise UsageError(f"tolerance of '{name}': {value!r} must be a finite "
                                 "number >= 0")
    for label, value in (("rtol", rtol), ("atol", atol), ("range_tol", range_tol)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise UsageError(f"{label} {value!r} must be a finite number >= 0")

    reference_columns = list(reference_table.names)
    not_numeric = [c for c in reference_table.text
                   if variables is None or any(fnmatch.fnmatchcase(c, v) for v in variables)]
    if not reference_columns:
        raise InputError(f"{reference_table.source}: no column besides time to compare")
    columns = _select(reference_columns, variables, reference_table.source)
    not_selected = [c for c in reference_columns if c not in columns]
    textual = [c for c in columns if c in result_table.text]
    if textual:
        raise InputError(f"{result_table.source}: column '{textual[0]}' is not numeric, but "
                         f"it is in the reference {reference_table.source}")
    missing = [c for c in columns if c not in result_table.names]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise InputError(f"{result_table.source}: no column '{missing[0]}'{more} of the "
                         f"reference {reference_table.source}")
    ignored = [c for c in result_table.names if c not in reference_columns]
    _check_finite(reference_table, columns)
    _check_finite(result_table, columns)
    chosen = resolve_tolerances(columns, reference_columns, rtol=rtol, atol=atol,
                                range_tol=range_tol, overrides=overrides,
                                tolerance_file=tolerance_file)
    overruled = _overruled_options(chosen, {"rtol": rtol, "atol": atol,
                                            "range_tol": range_tol})

    ref_time, res_time = reference_table.time, result_table.time
    match = TIME_MATCH * max(1.0, float(np.max(np.abs(ref_time))))
    covered = (ref_time >= res_time[0] - match) & (ref_time <= res_time[-1] + match)
    if not covered.any():
        raise InputError(
            f"{result_table.source}: its time range {res_time[0]:.9g} .. {res_time[-1]:.9g} s "
            f"does not overlap the reference's {ref_time[0]:.9g} .. {ref_time[-1]:.9g} s "
            f"({reference_table.source})")
    rows = np.flatnonzero(covered)
    times = ref_time[rows]
    res_index = [result_table.names.index(c) for c in columns]
    left, right, jump = _side_values(res_time, result_table.values[:, res_index], times, match)
    ref_values = reference_table.values[np.ix_(rows, [reference_table.names.index(c)
                                                      for c in columns])]
    roles = _reference_roles(ref_time)[rows]

    comparisons = []
    for k, name in enumerate(columns):
        reference_column = ref_values[:, k]
        closer = np.where(np.abs(left[:, k] - reference_column)
                          <= np.abs(right[:, k] - reference_column), left[:, k], right[:, k])
        value = np.where(jump & (roles == 1), left[:, k],
                         np.where(jump & (roles == 2), right[:, k], closer))
        deviation = value - reference_column
        compared = roles != 3
        span = float(np.ptp(reference_column)) if reference_column.size else 0.0
        magnitude = float(np.max(np.abs(reference_column))) if reference_column.size else 0.0
        band = chosen[name].band(reference_column, span)
        ratio = _ratio(deviation, band)
        # A jump of the reference that the result does not resolve: its one value is
        # compared with the closer limit only.
        for first in np.flatnonzero((roles == 1) & ~jump):
            last = first + 1
            while last < len(roles) and roles[last] == 3:
                compared[last] = False
                last += 1
            if last < len(roles) and roles[last] == 2:
                worse = first if ratio[first] > ratio[last] else last
                compared[worse] = False
        inside = np.abs(deviation) <= band
        check_ratio = np.where(compared, ratio, -1.0)
        worst = int(np.argmax(check_ratio))
        size = np.where(compared, np.abs(deviation), -1.0)
        largest = int(np.argmax(size))
        comparisons.append(ColumnComparison(
            name=name, tolerance=chosen[name], passed=bool(np.all(inside[compared])),
            worst_time=float(times[worst]), worst_deviation=float(deviation[worst]),
            worst_band=float(band[worst]), worst_ratio=float(ratio[worst]),
            max_abs_deviation=float(abs(deviation[largest])),
            max_abs_time=float(times[largest]),
            outside=int(np.sum(~inside & compared)),
            time=times[compared], reference=reference_column[compared],
            result=value[compared], deviation=deviation[compared],
            band=band[compared],
            unit=reference_table.units.get(name) or result_table.units.get(name),
            reference_range=span, reference_magnitude=magnitude))
    comparison = Comparison(
        result_source=result_table.source, reference_source=reference_table.source,
        columns=comparisons, ignored=ignored, not_selected=not_selected,
        not_numeric=not_numeric,
        tolerance_file=tolerance_file, reference_rows=len(ref_time),
        compared_rows=int(rows.size), result_range=(float(res_time[0]), float(res_time[-1])),
        reference_range=(float(ref_time[0]), float(ref_time[-1])),
        result_rows=len(res_time), partial_allowed=allow_partial,
        result_table=result_table, reference_table=reference_table,
        unread_tolerance_file=Path(beside) if tolerances is False and beside else None,
        overruled=overruled, parameters=parameter_diff_of(result, reference))
    if report_path is not None:
        comparison.save_report(report_path)
    return comparison


def _report_argument(report: Any, *inputs: Any) -> Path | None:
    """``report``: None, or the path of an HTML report, refused before anything is read
    when it cannot be written or names an input file."""
    if report is None:
        return None
    from ..outputs import check_outputs
    from ..reports import check_report_path
    from ..settings import path_argument

    path = check_report_path(path_argument("report", report), "report")
    check_outputs([("report", path)], [Path(p) for p in inputs if isinstance(p, (str, Path))])
    return path


# -- the report -------------------------------------------------------------------------

def _g(value: float, digits: int = 3) -> str:
    if math.isinf(value):
        return "inf"
    return f"{value:.{digits}g}"


def format_comparison(comparison: Comparison) -> str:
    """Lines: files, tolerances, one row per column, the verdict (last line)."""
    c = comparison
    lines = [
        f"result:    {c.result_source} ({c.result_rows} rows, "
        f"{c.result_range[0]:.9g} .. {c.result_range[1]:.9g} s)",
        f"reference: {c.reference_source} ({c.reference_rows} rows, "
        f"{c.reference_range[0]:.9g} .. {c.reference_range[1]:.9g} s)",
    ]
    if c.tolerance_file is not None:
        how = " (found beside the reference)" if c.tolerance_file.found_beside_reference else ""
        lines.append(f"tolerances: {c.tolerance_file.path}{how}")
    elif c.unread_tolerance_file is not None:
        lines.append(f"tolerances: none; {c.unread_tolerance_file} beside the reference is "
                     "not read (--no-tolerances)")
    lines.extend(c.overruled)
    uses_range = any(col.tolerance.range_tol > 0 for col in c.columns)
    lines.append("band: |result - reference| <= atol + rtol*|reference|"
                 + (" + range_tol*(max - min of reference)" if uses_range else ""))
    notes = [f"{len(c.columns)} column(s) compared at {c.compared_rows} reference times"]
    if c.ignored:
        notes.append(f"{len(c.ignored)} result column(s) not in the reference ignored")
    if c.not_selected:
        notes.append(f"{len(c.not_selected)} reference column(s) not selected")
    if c.not_numeric:
        notes.append(f"{len(c.not_numeric)} non-numeric reference column(s) not compared: "
                     + ", ".join(c.not_numeric))
    lines.append("; ".join(notes))
    if c.uncovered_rows:
        lines.append(f"{c.uncovered_rows} reference row(s) outside the result's time range "
                     f"not compared" + ("" if c.partial_allowed else
                                        " (use --allow-partial to accept that)"))
    width = max([len("column"), *(len(col.name) for col in c.columns)])
    header = (f"{'column':<{width}}  {'worst dev':>10}  {'at t [s]':>10}  {'band':>9}  "
              f"{'ratio':>7}  {'rtol':>7}  {'atol':>7}")
    if uses_range:
        header += f"  {'range':>7}"
    lines.append(header + "  unit")
    for col in c.columns:
        row = (f"{col.name:<{width}}  {col.worst_deviation:>10.3e}  {col.worst_time:>10.6g}  "
               f"{col.worst_band:>9.3g}  {_g(col.worst_ratio):>7}  "
               f"{col.tolerance.rtol:>7.2g}  {col.tolerance.atol:>7.2g}")
        if uses_range:
            row += f"  {col.tolerance.range_tol:>7.2g}"
        row += f"  {col.unit or '':<5}" + ("" if col.passed else
                                           f"  FAIL ({col.outside} point(s) outside)")
        lines.append(row.rstrip())
    if c.parameters is not None:
        lines.extend(c.parameters.lines())
    lines.extend(worst_lines(c))
    lines.append(verdict(c))
    return "\n".join(lines)


def _percent(fraction: float) -> str:
    """A fraction as a percentage, 3 significant digits (``5.37``, ``1234``, ``inf``)."""
    value = 100.0 * fraction
    if math.isinf(value):
        return "inf"
    return f"{value:.0f}" if 1e3 <= value < 1e6 else f"{value:.3g}"


def _relative(col: ColumnComparison) -> str:
    """``5.37 % of range``, ``0.2 % of |reference|`` or ``reference 0 throughout``."""
    _, basis = col.scale
    if basis == "zero":
        return "reference 0 throughout"
    return f"{_percent(col.relative_deviation)} % of {basis}"


def _times_band(col: ColumnComparison) -> str:
    return "band 0" if math.isinf(col.worst_ratio) else f"{_g(col.worst_ratio)}x band"


def _deviation(col: ColumnComparison) -> str:
    """The largest deviation with its sign and unit: ``+0.169 rad``."""
    return f"{col.max_deviation:+.3g}" + (f" {col.unit}" if col.unit else "")


def worst_lines(comparison: Comparison) -> list[str]:
    """The summary of a failed comparison: up to :data:`WORST_SHOWN` failed columns,
    largest deviation relative to the reference's range first
    (:attr:`Comparison.worst_columns`), each with its largest deviation (signed, with
    unit), the time of it, the deviation relative to the range and the worst band
    ratio (that point may lie elsewhere, see the table). No lines when none failed."""
    ranked = comparison.worst_columns
    if not ranked:
        return []
    shown = ranked[:WORST_SHOWN]
    cells = [(col.name, _deviation(col), f"at t = {col.max_abs_time:.6g} s", _relative(col),
              _times_band(col)) for col in shown]
    widths = [max(len(row[k]) for row in cells) for k in range(4)]
    lines = ["worst columns, by the largest |result - reference| relative to the "
             "reference's range (max - min):"]
    for row in cells:
        lines.append("  " + "  ".join(f"{cell:<{w}}" for cell, w in zip(row, widths))
                     + f"  {row[4]}")
    if len(ranked) > WORST_SHOWN:
        lines.append(f"  ... and {len(ranked) - WORST_SHOWN} more failed column(s) in the "
                     "table above")
    return lines


def verdict(comparison: Comparison) -> str:
    """The final line: PASS with the column nearest its band, or FAIL with the column
    farthest off relative to its range (:attr:`Comparison.worst_columns`)."""
    c = comparison
    if not c.columns:
        return "FAIL: no column compared"
    if c.passed:
        worst = max(c.columns, key=lambda col: col.worst_ratio)
        return (f"PASS: {len(c.columns)} column(s) within tolerance (worst: {worst.name}, "
                f"{_g(worst.worst_ratio)} of its band at t = {worst.worst_time:.6g} s)")
    failed = c.worst_columns
    parts = []
    if failed:
        top = failed[0]
        parts.append(f"{len(failed)} of {len(c.columns)} column(s) outside tolerance, worst "
                     f"{top.name}: {_deviation(top)} at t = {top.max_abs_time:.6g} s "
                     f"({_relative(top)}, {_times_band(top)})")
    if c.uncovered_rows and not c.partial_allowed:
        parts.append(f"the result covers {c.result_range[0]:.9g} .. {c.result_range[1]:.9g} s "
                     f"of the reference's {c.reference_range[0]:.9g} .. "
                     f"{c.reference_range[1]:.9g} s")
    return "FAIL: " + "; ".join(parts)


# -- the plot ---------------------------------------------------------------------------

def plot_comparison(comparison: Comparison, path: Path | str) -> Path:
    """One row per column: result and reference (left), deviation and band (right).

    Raises
    ------
    UsageError
        ``path`` cannot be written (see :func:`orchestrator.plotting.check_plot_path`,
        which a caller should also run before comparing).
    """
    from ..plotting import check_plot_path

    check_plot_path(path)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    columns = comparison.columns
    rows = max(len(columns), 1)
    fig, axes = plt.subplots(rows, 2, figsize=(11, 2.2 * rows), squeeze=False,
                             sharex=True, layout="constrained")
    for (value_axis, deviation_axis), col in zip(axes, columns):
        unit = f" [{col.unit}]" if col.unit else ""
        reference, result = comparison.reference_table, comparison.result_table
        if reference is not None and result is not None:  # every row, jumps included
            inside = (result.time >= reference.time[0]) & (result.time <= reference.time[-1])
            value_axis.plot(reference.time, reference.column(col.name), lw=2.2, color="0.7",
                            label="reference")
            value_axis.plot(result.time[inside], result.column(col.name)[inside], lw=1,
                            color="C0", label="result")
        else:
            value_axis.plot(col.time, col.reference, lw=2.2, color="0.7", label="reference")
            value_axis.plot(col.time, col.result, lw=1, color="C0", label="result")
        value_axis.set_title(col.name + unit, fontsize=9, loc="left")
        value_axis.legend(fontsize=7, loc="best")
        deviation_axis.fill_between(col.time, -col.band, col.band, color="C2", alpha=0.25,
                                    lw=0, label="band")
        deviation_axis.plot(col.time, col.deviation, lw=1, color="C1",
                            label="result - reference")
        outside = np.abs(col.deviation) > col.band
        if outside.any():
            deviation_axis.plot(col.time[outside], col.deviation[outside], ".", ms=3,
                                color="C3", label="outside")
        status = "ok" if col.passed else "FAIL"
        deviation_axis.set_title(f"deviation{unit}: worst {_g(col.worst_ratio)} of band "
                                 f"({status})", fontsize=9, loc="right")
        deviation_axis.legend(fontsize=7, loc="best")
        for axis in (value_axis, deviation_axis):
            axis.grid(alpha=0.3)
            axis.tick_params(labelsize=7)
    for axis in axes[-1]:
        axis.set_xlabel("time [s]")
    fig.suptitle(verdict(comparison), fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
