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

import fnmatch
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, UsageError
from ..parameter_records import ParameterDiff, parameter_diff_of
from .tables import Table, check_finite, read_table
from .tolerances import (
    Tolerance,
    ToleranceFile,
    is_pattern,
    overruled_options,
    read_tolerance_file,
    resolve_tolerances,
    tolerance_file_beside,
)

#: Two time stamps closer than TIME_MATCH * max(1 s, largest |t| of the reference) are
#: the same instant (far below any communication step; absorbs ``n * h`` round-off).
TIME_MATCH = 1e-9
#: A reference column whose range (max - min) is below RANGE_FLOOR times its largest
#: magnitude is constant but for rounding: its deviation is measured against that
#: magnitude, not against the range.
RANGE_FLOOR = 1e-9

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
        from .report import format_comparison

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
        if is_pattern(name):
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


def _tolerance_file(reference: Any, tolerances: Path | str | bool | None
                    ) -> tuple[ToleranceFile | None, Path | None]:
    """(the tolerance file to use, the ``.opt`` found beside a reference file):
    ``tolerances`` None takes the one beside the reference, False none."""
    beside = (tolerance_file_beside(reference) if isinstance(reference, (str, Path))
              and tolerances in (None, False) else None)
    if tolerances is None:
        if beside is not None:
            return read_tolerance_file(beside, found_beside_reference=True), beside
        return None, beside
    if tolerances is not False:
        return read_tolerance_file(tolerances), beside  # type: ignore[arg-type]
    return None, beside


def _tolerance_overrides(tolerance: Any, *, rtol: float | None, atol: float | None,
                         range_tol: float | None) -> list[tuple[str, float, float | None]]:
    """``compare``'s per-column ``tolerance`` as (name, rtol, atol or None), every
    value and the global ones checked finite and >= 0."""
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
    return overrides


def _compared_columns(result_table: Table, reference_table: Table,
                      variables: Sequence[str] | None) -> list[str]:
    """The reference columns to compare (``variables`` selects), each one numeric and
    present in the result."""
    reference_columns = list(reference_table.names)
    if not reference_columns:
        raise InputError(f"{reference_table.source}: no column besides time to compare")
    columns = _select(reference_columns, variables, reference_table.source)
    textual = [c for c in columns if c in result_table.text]
    if textual:
        raise InputError(f"{result_table.source}: column '{textual[0]}' is not numeric, but "
                         f"it is in the reference {reference_table.source}")
    missing = [c for c in columns if c not in result_table.names]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise InputError(f"{result_table.source}: no column '{missing[0]}'{more} of the "
                         f"reference {reference_table.source}")
    return columns


def _column(name: str, tolerance: Tolerance, times: np.ndarray, reference: np.ndarray,
            left: np.ndarray, right: np.ndarray, jump: np.ndarray, roles: np.ndarray,
            unit: str | None) -> ColumnComparison:
    """One column compared at the reference's ``times`` (module docstring, "Events"):
    the result's ``left``/``right`` limits there, whether it jumps (``jump``) and each
    reference row's role (0 plain, 1 and 2 the limits of a jump, 3 between them)."""
    closer = np.where(np.abs(left - reference) <= np.abs(right - reference), left, right)
    value = np.where(jump & (roles == 1), left, np.where(jump & (roles == 2), right, closer))
    deviation = value - reference
    compared = roles != 3
    span = float(np.ptp(reference)) if reference.size else 0.0
    magnitude = float(np.max(np.abs(reference))) if reference.size else 0.0
    band = tolerance.band(reference, span)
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
    return ColumnComparison(
        name=name, tolerance=tolerance, passed=bool(np.all(inside[compared])),
        worst_time=float(times[worst]), worst_deviation=float(deviation[worst]),
        worst_band=float(band[worst]), worst_ratio=float(ratio[worst]),
        max_abs_deviation=float(abs(deviation[largest])),
        max_abs_time=float(times[largest]),
        outside=int(np.sum(~inside & compared)),
        time=times[compared], reference=reference[compared],
        result=value[compared], deviation=deviation[compared],
        band=band[compared], unit=unit, reference_range=span, reference_magnitude=magnitude)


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
    tolerance_file, beside = _tolerance_file(reference, tolerances)
    overrides = _tolerance_overrides(tolerance, rtol=rtol, atol=atol, range_tol=range_tol)
    reference_columns = list(reference_table.names)
    not_numeric = [c for c in reference_table.text
                   if variables is None or any(fnmatch.fnmatchcase(c, v) for v in variables)]
    columns = _compared_columns(result_table, reference_table, variables)
    not_selected = [c for c in reference_columns if c not in columns]
    ignored = [c for c in result_table.names if c not in reference_columns]
    check_finite(reference_table, columns)
    check_finite(result_table, columns)
    chosen = resolve_tolerances(columns, reference_columns, rtol=rtol, atol=atol,
                                range_tol=range_tol, overrides=overrides,
                                tolerance_file=tolerance_file)
    overruled = overruled_options(chosen, {"rtol": rtol, "atol": atol,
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

    unit = {name: reference_table.units.get(name) or result_table.units.get(name)
            for name in columns}
    comparisons = [_column(name, chosen[name], times, ref_values[:, k], left[:, k],
                           right[:, k], jump, roles, unit[name])
                   for k, name in enumerate(columns)]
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
    from ..reports import check_report_path
    from ..result_files import check_outputs
    from ..settings import path_argument

    path = check_report_path(path_argument("report", report), "report")
    check_outputs([("report", path)], [Path(p) for p in inputs if isinstance(p, (str, Path))])
    return path


