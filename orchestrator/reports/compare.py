"""The report of a comparison: result, reference and tolerance band per column.

One figure per compared column, the failed columns first (largest deviation relative
to the reference's range first, :attr:`~orchestrator.check.compare.Comparison.worst_columns`),
then the passed ones in the reference's order. Each figure has two panels: the
reference inside its band (reference +- band) with the result over it and the points
outside the band marked, and the deviation result - reference inside +- band. A table
lists every column with its verdict and links to its figure; the text that
``orchestrate compare`` prints is included as it is.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .page import Figure, Page, badge, escape, number
from .timeseries import MAX_POINTS, extremes

if TYPE_CHECKING:  # pragma: no cover
    from ..check import ColumnComparison, Comparison

FIGURE_HEIGHT = 430  # px
RESULT_COLOR = "#1f77b4"
REFERENCE_COLOR = "#222"
PASS_BAND = "rgba(44,160,44,0.18)"
FAIL_BAND = "rgba(214,39,40,0.16)"


def ordered(comparison: Comparison) -> list[ColumnComparison]:
    """The columns in report order: the failed ones worst first, then the others."""
    failed = comparison.worst_columns
    return [*failed, *(c for c in comparison.columns if c.passed)]


def _rows(column: ColumnComparison) -> np.ndarray:
    """The points drawn: all, or for a long comparison the extremes of the result, the
    reference and the deviation (:func:`~orchestrator.reports.timeseries.extremes`)
    and every point outside the band up to :data:`MAX_POINTS`."""
    n = column.time.size
    if n <= MAX_POINTS:
        return np.arange(n)
    buckets = MAX_POINTS // 6
    outside = np.flatnonzero(np.abs(column.deviation) > column.band)[:MAX_POINTS]
    return np.unique(np.concatenate([
        extremes(column.result, buckets), extremes(column.reference, buckets),
        extremes(column.deviation, buckets), outside]))


def _figure(page: Page, index: int, column: ColumnComparison) -> Figure:
    unit = column.unit or ""
    shown = f" {unit}" if unit else ""
    rows = _rows(column)
    whole = rows.size == column.time.size
    # The columns of a comparison share their compared times: stored once.
    key = hashlib.sha1(column.time.tobytes()).hexdigest() if whole else None
    time = page.array(column.time if whole else column.time[rows], precise=True, key=key)
    reference = column.reference[rows]
    band = column.band[rows]
    deviation = column.deviation[rows]
    fill = PASS_BAND if column.passed else FAIL_BAND
    hover = f"%{{y:.9g}}{escape(shown)}"
    traces: list[dict[str, Any]] = [
        {"type": "scatter", "mode": "lines", "x": time, "y": page.array(reference - band),
         "line": {"width": 0}, "hoverinfo": "skip", "showlegend": False},
        {"type": "scatter", "mode": "lines", "x": time, "y": page.array(reference + band),
         "line": {"width": 0}, "fill": "tonexty", "fillcolor": fill, "name": "band",
         "hoverinfo": "skip"},
        {"type": "scatter", "mode": "lines", "x": time, "y": page.array(reference),
         "name": "reference", "line": {"color": REFERENCE_COLOR, "width": 1.5},
         "hovertemplate": hover},
        {"type": "scatter", "mode": "lines", "x": time, "y": page.array(column.result[rows]),
         "name": "result", "line": {"color": RESULT_COLOR, "width": 1.5, "dash": "dot"},
         "hovertemplate": hover},
        {"type": "scatter", "mode": "lines", "x": time, "y": page.array(-band),
         "xaxis": "x2", "yaxis": "y2", "line": {"width": 0}, "hoverinfo": "skip",
         "showlegend": False},
        {"type": "scatter", "mode": "lines", "x": time, "y": page.array(band),
         "xaxis": "x2", "yaxis": "y2", "line": {"width": 0}, "fill": "tonexty",
         "fillcolor": fill, "showlegend": False, "name": "band",
         "hovertemplate": f"+-%{{y:.3g}}{escape(shown)}"},
        {"type": "scatter", "mode": "lines", "x": time, "y": page.array(deviation),
         "xaxis": "x2", "yaxis": "y2", "name": "result - reference",
         "line": {"color": "#9467bd", "width": 1.2}, "hovertemplate": hover}]
    outside = np.flatnonzero(np.abs(deviation) > band)
    if outside.size:
        traces.append({
            "type": "scatter", "mode": "markers", "name": f"outside ({column.outside})",
            "x": page.array(column.time[rows][outside], precise=True),
            "y": page.array(column.result[rows][outside]),
            "marker": {"color": "rgba(214,39,40,0.6)", "symbol": "x", "size": 4},
            "hovertemplate": hover})
    traces.append({
        "type": "scatter", "mode": "markers", "name": "worst ratio",
        "x": [column.worst_time], "y": [column.worst_deviation], "xaxis": "x2",
        "yaxis": "y2", "marker": {"color": "#d62728" if not column.passed else "#2ca02c",
                                  "size": 9, "symbol": "circle-open", "line": {"width": 2}},
        "hovertemplate": (f"worst: %{{y:.3g}}{escape(shown)} = "
                          f"{number(column.worst_ratio, 3)} x band<extra></extra>")})
    verdict = "PASS" if column.passed else f"FAIL ({column.outside} point(s) outside)"
    title = (f"<b>{escape(column.name)}</b> [{escape(unit or 'no unit')}]: {verdict}; "
             f"largest |deviation| {number(column.max_abs_deviation, 3)}{escape(shown)} at "
             f"t = {number(column.max_abs_time, 6)} s, worst {number(column.worst_ratio, 3)}"
             " x band")
    tol = column.tolerance
    layout = {
        "height": FIGURE_HEIGHT, "hovermode": "x unified",
        "margin": {"l": 80, "r": 170, "t": 46, "b": 44},
        "title": {"text": title, "x": 0, "xanchor": "left", "font": {"size": 13}},
        "xaxis": {"anchor": "y", "domain": [0, 1], "showticklabels": False},
        "xaxis2": {"anchor": "y2", "domain": [0, 1], "matches": "x",
                   "title": {"text": "time [s]"}},
        "yaxis": {"anchor": "x", "domain": [0.42, 1], "title": {"text": unit or "value"},
                  "exponentformat": "power"},
        "yaxis2": {"anchor": "x2", "domain": [0, 0.32], "exponentformat": "power",
                   "title": {"text": "deviation"}},
        "legend": {"x": 1.01, "xanchor": "left", "y": 1, "font": {"size": 11},
                   "traceorder": "normal"},
        "annotations": [{
            "text": escape(f"band = {tol.atol:.3g} + {tol.rtol:.3g}*|ref|"
                           + (f" + {tol.range_tol:.3g}*range" if tol.range_tol else "")),
            "xref": "paper", "yref": "paper", "x": 1.01, "y": 0.3, "xanchor": "left",
            "showarrow": False, "font": {"size": 10}, "align": "left"}]}
    if not whole:
        layout["annotations"].append({
            "text": f"{rows.size} of {column.time.size} points drawn", "xref": "paper",
            "yref": "paper", "x": 1.01, "y": 0.2, "xanchor": "left", "showarrow": False,
            "font": {"size": 10}})
    return Figure(f"column-{index}", traces, layout, time_axis=True)


def _column_table(columns: Sequence[ColumnComparison]) -> str:
    head = ("<tr><th>column</th><th>verdict</th><th>unit</th><th>largest |dev|</th>"
            "<th>at t [s]</th><th>% of range</th><th>worst x band</th><th>outside</th>"
            "<th>rtol</th><th>atol</th><th>range_tol</th></tr>")
    rows = []
    for k, column in enumerate(columns):
        verdict = "PASS" if column.passed else "FAIL"
        relative = column.relative_deviation
        cells = [f'<a href="#column-{k}">{escape(column.name)}</a>', badge(verdict),
                 escape(column.unit or ""), number(column.max_abs_deviation, 3),
                 number(column.max_abs_time, 9),
                 "-" if column.scale[1] == "zero" else number(100 * relative, 3),
                 number(column.worst_ratio, 3), str(column.outside),
                 number(column.tolerance.rtol, 3), number(column.tolerance.atol, 3),
                 number(column.tolerance.range_tol, 3)]
        rows.append(f'<tr class="{"pass" if column.passed else "fail"}">'
                    + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    return f"<table><thead>{head}</thead><tbody>{''.join(rows)}</tbody></table>"


def build_comparison_page(comparison: Comparison) -> Page:
    """The page of a comparison report (see the module docstring)."""
    verdict = "PASS" if comparison.passed else "FAIL"
    page = Page(f"{verdict}: {Path(comparison.result_source).name} against "
                f"{Path(comparison.reference_source).name}")
    columns = ordered(comparison)
    failed = len(comparison.failed_columns)
    page.add(f"<h1>Comparison {badge(verdict)}</h1>"
             f"<p>{escape(comparison.result_source)} against "
             f"{escape(comparison.reference_source)}: {len(columns)} column(s) compared at "
             f"{comparison.compared_rows} reference times, {failed} outside tolerance.</p>")
    page.add("<h2>Columns</h2>" + (
        '<p class="note">Failed columns first, largest deviation relative to the '
        "reference's range first.</p>" if failed else "")
        + f'<div class="scroll">{_column_table(columns)}</div>')
    page.add("<details><summary>The text <code>orchestrate compare</code> prints</summary>"
             f"<pre>{escape(comparison.report())}</pre></details>")
    page.add("<h2>Result, reference and band</h2>"
             '<p class="note">Upper panel: the reference (solid) inside its tolerance band '
             "(shaded), the result (dotted), points outside the band as crosses. Lower "
             "panel: result - reference inside +- band. Drag to zoom: every plot follows "
             "the time axis.</p>")
    for k, column in enumerate(columns):
        page.add(page.figure(_figure(page, k, column)))
    if not columns:
        page.add('<p class="note">No column was compared.</p>')
    return page


def comparison_report_html(comparison: Comparison) -> str:
    """The report of ``comparison`` as one HTML page (text)."""
    return build_comparison_page(comparison).html()


def write_comparison_report(comparison: Comparison, path: Path | str) -> Path:
    """Write the report of ``comparison`` to ``path`` (an ``.html`` file)."""
    return build_comparison_page(comparison).write(path)
