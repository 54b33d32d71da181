"""The report of a sweep: its table, sortable and filterable, and every metric against
every varied parameter.

The table lists every case (click a heading to sort, type in the box under it to
filter: ``> 2``, ``<= 0.5``, ``1..3`` on a numeric column, a substring on any, ``!``
before it to negate); failed cases are red, cases with warnings yellow. The scatter
plots have one row per metric and one column per varied parameter, and a last row of
each case's verdict (passed, warnings, failed) so that a failed case, which has no
metric value, still shows where it lies; a filter of the table dims the cases it leaves
out in the plots.

:class:`SweepTable` is what :func:`orchestrator.sweep` and
:func:`orchestrator.study.sweep.read_sweep_table` return: a pandas DataFrame that a notebook shows
as this report and that :meth:`SweepTable.save_report` writes.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .page import Figure, Page, badge, escape, inline_frame

#: The varied parameters and metrics plotted at most (the table has every column).
MAX_PARAMETERS = 8
MAX_METRICS = 12
CELL_HEIGHT = 230  # px per row of scatter plots
SHOWN_ROWS = 1000  # table rows shown at once (the filter reaches every case)
CLASSES = {"passed": ("#1f77b4", "circle"), "warnings": ("#ff9f1a", "diamond"),
           "failed": ("#d62728", "x")}
#: Table columns that are not parameters or metrics (orchestrator.study.table.STATUS_COLUMNS).
_CASE_COLUMNS = ("case", "case_id")


def _status_columns() -> tuple[str, ...]:
    from ..study.table import STATUS_COLUMNS

    return STATUS_COLUMNS


def roles(table: pd.DataFrame, folder: Path | str | None = None
          ) -> tuple[list[str], list[str]]:
    """``(parameters, metrics)`` of a sweep table: what the plots put on x and on y.

    ``table.attrs["parameters"]`` and ``table.attrs["metrics"]`` when set (a table from
    :func:`orchestrator.sweep`), else the metrics and the FMU-declared summary columns
    that the sweep's ``sweep.json`` in ``folder`` names; the parameters are then the
    other columns between ``case_id`` and the status columns (``status``, ...).
    """
    status = set(_status_columns())
    middle = [c for c in table.columns if c not in status and c not in _CASE_COLUMNS]
    metrics = table.attrs.get("metrics")
    if metrics is None and folder is not None:
        from ..study.table import MANIFEST

        try:
            manifest = json.loads((Path(folder) / MANIFEST).read_text(encoding="utf-8"))
            metrics = [*(m["name"] for m in manifest.get("metrics") or []),
                       *(manifest.get("summary_columns") or [])]
        except (OSError, ValueError, TypeError, KeyError, AttributeError):
            metrics = None
    metrics = [m for m in (metrics or []) if m in middle]
    parameters = table.attrs.get("parameters")
    if parameters is None:
        parameters = [c for c in middle if c not in metrics]
    return [c for c in parameters if c in middle], metrics


def case_classes(table: pd.DataFrame) -> list[str]:
    """``failed`` (not completed, or the verdict failed), ``warnings`` or ``passed``
    for each row."""
    classes = []
    for status, verdict in zip(table.get("status", pd.Series(["completed"] * len(table))),
                               table.get("verdict", pd.Series([""] * len(table)))):
        if status != "completed" or verdict == "failed":
            classes.append("failed")
        elif verdict == "warnings":
            classes.append("warnings")
        else:
            classes.append("passed")
    return classes


def _cell(value: Any) -> Any:
    """A table cell for JSON: a number, text, a bool, or None for nothing."""
    if value is None or value is pd.NA:
        return None
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, (list, tuple, np.ndarray)):
        return "; ".join(str(v) for v in value)
    return str(value)


def _numeric(series: pd.Series) -> bool:
    return (pd.api.types.is_numeric_dtype(series)
            and not pd.api.types.is_bool_dtype(series))


def _axis_values(series: pd.Series) -> tuple[Any, bool]:
    """Values for an axis: floats (numbers, NaN for none) or text (categories)."""
    if _numeric(series):
        return pd.to_numeric(series, errors="coerce").astype(float).to_numpy(), True
    return ["" if v is None or v is pd.NA or (isinstance(v, float) and math.isnan(v))
            else str(v) for v in series], False


def _label(name: str, units: dict[str, Any]) -> str:
    unit = units.get(name)
    return f"{name} [{unit}]" if unit else name


def _scatter(page: Page, table: pd.DataFrame, parameters: Sequence[str],
             metrics: Sequence[str], classes: Sequence[str]) -> Figure:
    """Metrics (rows) against parameters (columns), and a last row of verdicts."""
    units = dict(table.attrs.get("units") or {})
    xs = list(parameters) or ["case"]
    ys = [*metrics, "verdict"]
    nx, ny = len(xs), len(ys)
    height = ny * CELL_HEIGHT + 110
    gap_x, gap_y = 0.04, 60 / height
    width = (1 - gap_x * (nx - 1)) / nx
    cell = (1 - 80 / height - gap_y * (ny - 1)) / ny
    layout: dict[str, Any] = {"height": height, "hovermode": "closest",
                              "margin": {"l": 90, "r": 20, "t": 40, "b": 70},
                              "legend": {"orientation": "h", "x": 0, "y": 1,
                                         "yanchor": "bottom"}}
    labels = [f"case {c} ({i})" for c, i in zip(table["case"], table["case_id"])]
    groups = {name: [k for k, c in enumerate(classes) if c == name] for name in CLASSES}
    traces: list[dict[str, Any]] = []
    x_values = {x: _axis_values(table[x]) for x in xs}
    y_values = {y: _axis_values(table[y]) for y in metrics}
    for row, y in enumerate(ys):
        for col, x in enumerate(xs):
            n = row * nx + col + 1
            suffix = "" if n == 1 else str(n)
            top = 1 - 80 / height * 0.5 - row * (cell + gap_y)
            left = col * (width + gap_x)
            layout[f"xaxis{suffix}"] = {
                "anchor": f"y{suffix}", "domain": [left, left + width],
                **({"title": {"text": escape(_label(x, units)), "font": {"size": 11}}}
                   if row == ny - 1 else {}),
                **({"matches": f"x{col + 1 if col else ''}"} if row else {})}
            layout[f"yaxis{suffix}"] = {
                "anchor": f"x{suffix}", "domain": [top - cell, top],
                **({"title": {"text": escape(_label(y, units)), "font": {"size": 11}}}
                   if col == 0 else {}),
                **({"matches": f"y{row * nx + 1 if row else ''}"} if col else {}),
                **({"type": "category", "categoryorder": "array",
                    "categoryarray": list(CLASSES)} if y == "verdict" else
                   {"exponentformat": "power"})}
            values, numeric = x_values[x]
            x_format = ":.6g" if numeric else ""
            for name, (color, symbol) in CLASSES.items():
                chosen = groups[name]
                if not chosen:
                    continue
                xs_chosen = (page.array(values[chosen], precise=True) if numeric
                             else [values[k] for k in chosen])
                if y == "verdict":
                    ys_chosen: Any = [name] * len(chosen)
                    y_text = "%{y}"
                else:
                    found, y_numeric = y_values[y]
                    ys_chosen = (page.array(found[chosen], precise=True) if y_numeric
                                 else [found[k] for k in chosen])
                    unit = units.get(y)
                    y_text = (f"{escape(y)} = %{{y{':.6g' if y_numeric else ''}}}"
                              + (f" {escape(unit)}" if unit else ""))
                x_unit = units.get(x)
                traces.append({
                    "type": "scatter", "mode": "markers", "name": name, "legendgroup": name,
                    "showlegend": n == 1 or (y == "verdict" and col == 0 and not any(
                        t.get("showlegend") and t["name"] == name for t in traces)),
                    "x": xs_chosen, "y": ys_chosen, "xaxis": f"x{suffix}",
                    "yaxis": f"y{suffix}", "customdata": page.array(chosen, precise=True),
                    "text": [labels[k] for k in chosen],
                    "marker": {"color": color, "symbol": symbol, "size": 8,
                               "line": {"width": 1, "color": "white"}},
                    "unselected": {"marker": {"opacity": 0.12}},
                    "hovertemplate": (f"%{{text}}<br>{escape(x)} = %{{x{x_format}}}"
                                      + (f" {escape(x_unit)}" if x_unit else "")
                                      + f"<br>{y_text}<extra>{name}</extra>")})
    return Figure("sweep-plots", traces, layout, points=True)


def build_sweep_page(table: pd.DataFrame, folder: Path | str | None = None) -> Page:
    """The page of a sweep report (see the module docstring)."""
    parameters, metrics = roles(table, folder)
    classes = case_classes(table)
    counts = {name: classes.count(name) for name in CLASSES}
    units = dict(table.attrs.get("units") or {})
    page = Page(f"Sweep of {len(table)} cases")
    worst = "failed" if counts["failed"] else "warnings" if counts["warnings"] else "passed"
    page.add(f"<h1>Sweep of {len(table)} cases {badge(worst)}</h1>"
             f"<p>{counts['passed']} passed, {counts['warnings']} with warnings, "
             f"{counts['failed']} failed; varied: {escape(', '.join(parameters) or '-')}; "
             f"metrics: {escape(', '.join(metrics) or '-')}.</p>")
    page.add("<h2>Cases</h2>"
             '<p class="note">Click a heading to sort; type under it to filter '
             "(numbers: &gt; 2, &lt;= 0.5, 1..3; text: a part of it, ! to negate). "
             "Failed cases are red, cases with warnings yellow.</p>"
             '<div id="sweep-table"></div>')
    columns = [{"name": str(c), "label": str(c), "unit": units.get(c),
                "numeric": _numeric(table[c])} for c in table.columns]
    rows = [[_cell(v) for v in row] for row in table.itertuples(index=False, name=None)]
    page.extra["table"] = {"id": "sweep-table", "columns": columns, "rows": rows,
                           "classes": classes, "shown": SHOWN_ROWS}
    shown_parameters = parameters[:MAX_PARAMETERS]
    shown_metrics = metrics[:MAX_METRICS]
    page.add("<h2>Metrics against parameters</h2>")
    left_out = [*parameters[MAX_PARAMETERS:], *metrics[MAX_METRICS:]]
    if left_out:
        page.add(f'<p class="note">Not plotted (at most {MAX_PARAMETERS} parameters and '
                 f"{MAX_METRICS} metrics): {escape(', '.join(left_out))}</p>")
    if not len(table):
        page.add('<p class="note">The table has no case.</p>')
        return page
    figure = _scatter(page, table, shown_parameters, shown_metrics, classes)
    page.add(page.figure(figure))
    return page


def sweep_report_html(table: pd.DataFrame, folder: Path | str | None = None) -> str:
    """The report of a sweep table as one HTML page (text)."""
    return build_sweep_page(table, folder).html()


def write_sweep_report(table: pd.DataFrame, path: Path | str,
                       folder: Path | str | None = None) -> Path:
    """Write the report of a sweep table to ``path`` (an ``.html`` file); ``folder``:
    the sweep's folder, where ``sweep.json`` names the metrics (see :func:`roles`)."""
    return build_sweep_page(table, folder).write(path)


class SweepTable(pd.DataFrame):
    """A sweep's table: a pandas DataFrame (one row per case) that a notebook shows as
    the sweep's report and that :meth:`save_report` writes.

    ``attrs["parameters"]`` names the varied parameters and ``attrs["metrics"]`` the
    metric and summary columns. Operations on it (selection, ``drop``, arithmetic)
    return plain DataFrames.
    """

    @classmethod
    def of(cls, frame: pd.DataFrame, metrics: Sequence[str] | None = None,
           folder: Path | str | None = None,
           parameters: Sequence[str] | None = None) -> SweepTable:
        """``frame`` as a SweepTable (the same data): ``attrs["metrics"]`` and
        ``attrs["parameters"]`` from the arguments, else from ``folder``'s
        ``sweep.json`` (:func:`roles`)."""
        table = cls(frame)
        table.attrs.update(frame.attrs)
        found_parameters, found_metrics = roles(frame, folder)
        table.attrs["metrics"] = list(found_metrics if metrics is None else metrics)
        table.attrs["parameters"] = list(found_parameters if parameters is None
                                         else parameters)
        return table

    def save_report(self, path: Path | str) -> Path:
        """Write the sweep's report (docs/reports.md) to ``path``, an ``.html`` file.

        Returns
        -------
        Path
            The file written.
        """
        from .page import check_report_path

        return write_sweep_report(self, check_report_path(path, "path"))

    def _repr_html_(self) -> str:  # type: ignore[override]
        """A notebook shows the report (in a frame: its scripts stay apart)."""
        return inline_frame(sweep_report_html(self))
