"""The text report of a comparison: the table of columns, the worst columns in the
engineer's measure, the one-line verdict."""

from __future__ import annotations

import math

from .compare import ColumnComparison, Comparison

#: Columns a failed comparison's summary lists.
WORST_SHOWN = 5


def compact_number(value: float, digits: int = 3) -> str:
    """``value`` to ``digits`` significant digits (``inf`` as such), for ratios."""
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
               f"{col.worst_band:>9.3g}  {compact_number(col.worst_ratio):>7}  "
               f"{col.tolerance.rtol:>7.2g}  {col.tolerance.atol:>7.2g}")
        if uses_range:
            row += f"  {col.tolerance.range_tol:>7.2g}"
        row += f"  {col.unit or '':<5}" + ("" if col.passed else
                                           f"  FAIL ({col.outside} point(s) outside)")
        lines.append(row.rstrip())
    if c.parameters is not None:
        lines.extend(c.parameters.lines())
    lines.extend(worst_lines(c))
    lines.append(comparison_verdict(c))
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
    return "band 0" if math.isinf(col.worst_ratio) else f"{compact_number(col.worst_ratio)}x band"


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


def comparison_verdict(comparison: Comparison) -> str:
    """The final line: PASS with the column nearest its band, or FAIL with the column
    farthest off relative to its range (:attr:`Comparison.worst_columns`)."""
    c = comparison
    if not c.columns:
        return "FAIL: no column compared"
    if c.passed:
        worst = max(c.columns, key=lambda col: col.worst_ratio)
        return (f"PASS: {len(c.columns)} column(s) within tolerance (worst: {worst.name}, "
                f"{compact_number(worst.worst_ratio)} of its band at t = {worst.worst_time:.6g} s)")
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


