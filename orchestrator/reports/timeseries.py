"""The report of one run: every column by component and unit, against time.

A figure per component, a panel per unit and magnitude (the panels of ``--plot``,
:func:`orchestrator.plotting.split_panels`, with the limit lines it draws), each panel
with its own legend; event times (dotted grey), FMU warnings (dashed orange) and the
failure of a failed run (red) are lines across every figure, and a timeline at the top
names them on hover. The run record's summary, warnings, summary values and parameters
are tables above the plots.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .page import Figure, Page, badge, escape, facts, number, table

if TYPE_CHECKING:  # pragma: no cover
    from ..observers import Recorder
    from ..result import SimulationResult

#: Points drawn per column at most: a longer run is drawn from the smallest and the
#: largest value of each of ``MAX_POINTS / 2`` equal runs of rows, so that every peak,
#: step and spike stays visible (an even thinning would drop them). 1500 rows x 170
#: columns (the shipped robot arm's 15 s run) are drawn exactly.
MAX_POINTS = 4000
PANEL_HEIGHT = 210  # px per panel
PANEL_GAP = 46  # px between panels (room for the panel's title)
MAX_MARKS = 300  # lines of each kind (event, warning) drawn at most
WARNINGS_LISTED = 200
STEP_TYPES = frozenset({"Integer", "Boolean", "Enumeration"})
EVENT_LINE = {"color": "rgba(90,90,90,0.55)", "width": 1, "dash": "dot"}
WARNING_LINE = {"color": "rgba(230,120,0,0.8)", "width": 1, "dash": "dash"}
FAILURE_LINE = {"color": "rgba(214,39,40,0.9)", "width": 2}


def extremes(values: np.ndarray, buckets: int) -> np.ndarray:
    """Rows that keep the shape of a long column: first and last row, and the rows of
    the smallest and largest value in each of ``buckets`` equal runs of rows (NaN
    ignored), in time order without repeats.

    Parameters
    ----------
    values : ndarray, shape (n,)
    buckets : int
        Runs of rows (about ``2 * buckets`` rows are kept).

    Returns
    -------
    ndarray of int
        Row indices, increasing; every row when ``n <= 2 * buckets``.
    """
    n = values.size
    if n <= 2 * buckets:
        return np.arange(n)
    size = -(-n // buckets)
    padded = np.full(size * buckets, np.nan)
    padded[:n] = values
    runs = padded.reshape(buckets, size)
    nan = np.isnan(runs)
    low = np.argmin(np.where(nan, np.inf, runs), axis=1)
    high = np.argmax(np.where(nan, -np.inf, runs), axis=1)
    start = np.arange(buckets) * size
    rows = np.concatenate([[0, n - 1], start + low, start + high])
    return np.unique(rows[rows < n])


def recorder_of(result: SimulationResult) -> Recorder:
    """The rows of ``result`` as a :class:`~orchestrator.observers.Recorder` (what the
    panel and limit rules of :mod:`orchestrator.plotting` read)."""
    from ..observers import Recorder

    recorder = Recorder()
    recorder.start(result.columns, result.summary.info)
    recorder.rows = result.structured().tolist()
    recorder.summary = result.summary
    return recorder


def _marks(record: Mapping[str, Any]) -> list[tuple[float, str, str]]:
    """(time, kind, text) of every event time, FMU warning and the failure."""
    marks: list[tuple[float, str, str]] = []
    for time in record.get("event_times") or []:
        marks.append((float(time), "event", f"event time {number(time, 9)} s"))
    components = ((record.get("warnings") or {}).get("components") or {})
    for name, entry in components.items():
        for warning in entry.get("entries") or []:
            text = f"{name}: {warning.get('status', 'warning')}: {warning.get('message', '')}"
            marks.append((float(warning.get("time", 0.0)), "warning", text))
    if record.get("error"):
        marks.append((float(record.get("end_time") or 0.0), "failure",
                      f"failed: {record['error']}"))
    return marks


def _lines(marks: Sequence[tuple[float, str, str]]) -> tuple[list[dict[str, Any]], list[str]]:
    """Vertical lines across a figure for the marks (at most :data:`MAX_MARKS` of a
    kind), and a note for each kind that had more."""
    shapes: list[dict[str, Any]] = []
    notes: list[str] = []
    styles = {"event": EVENT_LINE, "warning": WARNING_LINE, "failure": FAILURE_LINE}
    for kind, style in styles.items():
        times = sorted({t for t, k, _ in marks if k == kind})
        if len(times) > MAX_MARKS:
            notes.append(f"{len(times)} {kind} times: the first {MAX_MARKS} are drawn")
            times = times[:MAX_MARKS]
        shapes += [{"type": "line", "xref": "x", "yref": "paper", "x0": t, "x1": t,
                    "y0": 0, "y1": 1, "line": style, "layer": "below"} for t in times]
    return shapes, notes


def _timeline(page: Page, marks: Sequence[tuple[float, str, str]], start: float,
              end: float) -> Figure:
    """A strip naming every mark on hover, one row per kind."""
    labels = {"event": "event times", "warning": "FMU warnings", "failure": "failure"}
    colors = {"event": "#555", "warning": "#e67800", "failure": "#d62728"}
    symbols = {"event": "line-ns-open", "warning": "triangle-down", "failure": "x"}
    traces = []
    for kind, label in labels.items():
        chosen = [(t, text) for t, k, text in marks if k == kind][:20 * MAX_MARKS]
        if not chosen:
            continue
        traces.append({"type": "scatter", "mode": "markers", "name": label,
                       "x": page.array([t for t, _ in chosen], precise=True),
                       "y": [label] * len(chosen), "text": [text for _, text in chosen],
                       "marker": {"color": colors[kind], "symbol": symbols[kind],
                                  "size": 11, "line": {"width": 2, "color": colors[kind]}},
                       "hovertemplate": "t = %{x:.9g} s<br>%{text}<extra></extra>"})
    height = 70 + 34 * len(traces)
    layout = {"height": height, "margin": {"l": 110, "r": 230, "t": 26, "b": 36},
              "title": {"text": "events, warnings and failure (hover for what)",
                        "font": {"size": 13}, "x": 0, "xanchor": "left"},
              "xaxis": {"range": [start, end], "title": {"text": "time [s]"},
                        "zeroline": False},
              "yaxis": {"type": "category", "fixedrange": True},
              "showlegend": False, "hovermode": "closest"}
    return Figure("timeline", traces, layout, time_axis=True)


def _component_figure(page: Page, index: int, component: str, panels: Sequence[Any],
                      result: SimulationResult, recorder: Recorder,
                      shapes: list[dict[str, Any]]) -> Figure:
    """The figure of one component: one panel (row) per :class:`Panel`."""
    from ..plotting import MAGNITUDE_FACTOR, panel_limits, resolve_limits

    info = {c.name: c for c in result.column_info}
    limits = resolve_limits(recorder.info)
    rows = len(panels)
    height = rows * PANEL_HEIGHT + (rows - 1) * PANEL_GAP + 90
    plot_top, plot_bottom = 40 / height, 50 / height  # margins as fractions of the figure
    span = 1.0 - plot_top - plot_bottom
    gap = PANEL_GAP / height
    each = (span - gap * (rows - 1)) / rows
    layout: dict[str, Any] = {
        "height": height, "hovermode": "x unified", "showlegend": True,
        "margin": {"l": 80, "r": 230, "t": 40, "b": 50},
        "title": {"text": f"<b>{escape(component)}</b>", "x": 0, "xanchor": "left",
                  "font": {"size": 15}},
        "shapes": list(shapes), "annotations": []}
    traces: list[dict[str, Any]] = []
    time = result.time
    decimated = len(time) > MAX_POINTS
    for row, panel in enumerate(panels, 1):
        suffix = "" if row == 1 else str(row)
        top = 1.0 - plot_top - (row - 1) * (each + gap)
        layout[f"xaxis{suffix}"] = {
            "anchor": f"y{suffix}", "domain": [0, 1], "showticklabels": row == rows,
            **({"matches": "x"} if row > 1 else {}),
            **({"title": {"text": "time [s]"}} if row == rows else {})}
        unit = "" if panel.unit == "no unit" else panel.unit
        layout[f"yaxis{suffix}"] = {"anchor": f"x{suffix}", "domain": [top - each, top],
                                    "title": {"text": unit or "(no unit)"},
                                    "exponentformat": "power"}
        drawn, off_scale = panel_limits(panel, limits, MAGNITUDE_FACTOR)
        title = escape(panel.title)
        if off_scale:
            title += " <i>off scale: " + escape(", ".join(lim.label for lim in off_scale)) + "</i>"
        layout["annotations"].append({
            "text": title, "xref": "paper", "yref": "paper", "x": 0, "y": top,
            "xanchor": "left", "yanchor": "bottom", "showarrow": False,
            "font": {"size": 12}})
        legend = "legend" if row == 1 else f"legend{row}"
        layout[legend] = {"x": 1.01, "xanchor": "left", "y": top, "yanchor": "top",
                          "font": {"size": 11}, "tracegroupgap": 2,
                          "bgcolor": "rgba(255,255,255,0.6)"}
        for limit in drawn:
            layout["shapes"].append({
                "type": "line", "xref": f"x{suffix} domain", "yref": f"y{suffix}", "x0": 0,
                "x1": 1, "y0": limit.value, "y1": limit.value,
                "line": {"color": "black", "width": 1, "dash": "dash"},
                "label": {"text": escape(limit.label), "textposition": "end",
                          "font": {"size": 10}, "yanchor": "bottom"}})
        for column in panel.columns:
            values = result[column].astype(float)
            meta = info.get(column)
            variable = meta.variable if meta is not None else column
            if decimated:
                rows_kept = extremes(values, MAX_POINTS // 2)
                x = page.array(time[rows_kept], precise=True)
                y = page.array(values[rows_kept])
            else:
                x = page.array(time, precise=True, key="time")
                y = page.array(values)
            shown_unit = f" {unit}" if unit else ""
            trace = {"type": "scatter", "mode": "lines", "name": escape(variable),
                     "x": x, "y": y, "xaxis": f"x{suffix}", "yaxis": f"y{suffix}",
                     "legend": legend, "line": {"width": 1.5},
                     "hovertemplate": f"%{{y:.7g}}{escape(shown_unit)}<extra>"
                                      f"{escape(variable)}</extra>"}
            if meta is not None and meta.type in STEP_TYPES:
                trace["line"]["shape"] = "hv"  # a discrete value holds until it changes
            traces.append(trace)
    return Figure(f"component-{index}", traces, layout, time_axis=True)


def _summary(result: SimulationResult) -> str:
    record = result.record
    summary = result.summary
    source = (record.get("input") or {}).get("path")
    status = record.get("status") or summary.status
    verdict = record.get("verdict") or summary.verdict or "-"
    rate = record.get("real_time_factor")
    pairs = [
        ("input", source), ("sha256", (record.get("input") or {}).get("sha256")),
        ("results", str(result.output) if result.output else None),
        ("status", status), ("verdict", verdict),
        ("time span [s]", f"{number(record.get('start_time'))} .. "
                          f"{number(record.get('stop_time'))} (reached "
                          f"{number(record.get('end_time', summary.end_time))})"),
        ("step size [s]", f"{number(record.get('step_size'))} "
                          f"({record.get('step_size_origin') or 'default'})"),
        ("algorithm", f"{record.get('algorithm')} "
                      f"({record.get('algorithm_origin') or 'default'})"),
        ("tolerance", record.get("tolerance")),
        ("steps", record.get("steps", summary.steps)),
        ("wall time [s]", number(record.get("wall_seconds", summary.wall_seconds), 4)),
        ("real-time factor", number(rate, 4) if rate is not None else None),
        ("started", record.get("started_at")), ("finished", record.get("finished_at")),
        ("rows x columns", f"{len(result.time)} x {len(result.columns)}"),
        ("FMU warnings", (record.get("warnings") or {}).get("count",
                                                            summary.warning_count)),
        ("terminated by", record.get("terminated_by")),
        ("interrupted by", record.get("interrupted_by")),
        ("error", record.get("error")),
    ]
    versions = record.get("versions") or {}
    if versions:
        pairs.append(("versions", ", ".join(f"{k} {v}" for k, v in versions.items())))
    name = Path(source).name if source else "simulation"
    parts = [f"<h1>Run of {escape(name)} {badge(status)} {badge(verdict)}</h1>",
             facts(pairs)]
    reasons = record.get("verdict_reasons") or summary.verdict_reasons
    if reasons:
        parts.append("<h3>Verdict reasons</h3><ul>"
                     + "".join(f"<li>{escape(r)}</li>" for r in reasons) + "</ul>")
    return "".join(parts)


def _details(result: SimulationResult) -> str:
    """Summary values, warnings, system-check warnings, component times, parameters."""
    record = result.record
    parts: list[str] = []
    values = record.get("summary_values") or []
    if values:
        parts.append("<h2>Summary values</h2><div class=\"scroll\">" + table(
            ["component", "summary value", "value", "unit", "reduce", "at t [s]"],
            [(v.get("component"), v.get("label") or v.get("variable"), number(v.get("value")),
              v.get("unit") or "", v.get("reduce"), number(v.get("time"), 9))
             for v in values]) + "</div>")
    warnings = [(name, w) for name, entry in
                ((record.get("warnings") or {}).get("components") or {}).items()
                for w in entry.get("entries") or []]
    checks = record.get("check_warnings") or []
    if warnings or checks:
        parts.append("<h2>Warnings</h2>")
        if checks:
            parts.append("<h3>System check</h3><ul>" + "".join(
                f"<li>{escape(c)}</li>" for c in checks) + "</ul>")
        if warnings:
            warnings.sort(key=lambda item: float(item[1].get("time", 0.0)))
            more = len(warnings) - WARNINGS_LISTED
            parts.append('<div class="scroll">' + table(
                ["t [s]", "component", "status", "category", "message"],
                [(number(w.get("time"), 9), name, w.get("status"), w.get("category"),
                  w.get("message")) for name, w in warnings[:WARNINGS_LISTED]]) + "</div>"
                + (f'<p class="note">{more} more in the run record</p>' if more > 0 else ""))
    seconds = record.get("component_seconds") or {}
    if seconds:
        total = sum(seconds.values()) or 1.0
        parts.append("<details><summary>Time per component</summary>" + table(
            ["component", "FMI calls [s]", "share"],
            [(k, number(v, 4), f"{100 * v / total:.1f} %") for k, v in seconds.items()])
            + "</details>")
    parameters = record.get("parameters") or []
    if parameters:
        parts.append(f"<details><summary>Parameters ({len(parameters)})</summary>"
                     '<div class="scroll">' + table(
                         ["component", "variable", "value", "unit", "origin"],
                         [(p.get("component"), p.get("variable"), p.get("value"),
                           p.get("unit") or "", p.get("origin")) for p in parameters])
                     + "</div></details>")
    return "".join(parts)


def build_run_page(result: SimulationResult) -> Page:
    """The page of a run report (see the module docstring)."""
    from ..plotting import not_plotted, split_panels

    recorder = recorder_of(result)
    record = result.record
    source = (record.get("input") or {}).get("path")
    page = Page(f"Run of {Path(source).name if source else 'simulation'}")
    page.add(_summary(result))
    page.add(_details(result))
    panels = split_panels(recorder) if len(result.time) else []
    by_component: dict[str, list[Any]] = {}
    for panel in panels:
        by_component.setdefault(panel.component, []).append(panel)
    page.add("<h2>Results</h2>")
    if not len(result.time):
        page.add('<p class="note">The run recorded no row.</p>')
        return page
    marks = _marks(record)
    shapes, notes = _lines(marks)
    start, end = float(result.time[0]), float(result.time[-1])
    intro = ("Drag to zoom (every plot follows the time axis), double-click to reset; "
             "click a legend entry to hide a line, double-click it to show that line "
             "alone.")
    if len(result.time) > MAX_POINTS:
        intro += (f" The run has {len(result.time)} rows: each line is drawn from the "
                  f"smallest and largest value of each of {MAX_POINTS // 2} equal runs of "
                  "rows (every peak kept).")
    page.add(f'<p class="note">{escape(intro)}</p>')
    links = " ".join(f'<a href="#component-{k}">{escape(name)}</a> '
                     f'({sum(len(p.columns) for p in group)})'
                     for k, (name, group) in enumerate(by_component.items()))
    page.add(f'<p class="columns-index">Components: {links}</p>')
    strings = not_plotted(recorder)
    if strings:
        page.add(f'<p class="note">Text columns, not plotted: {escape(", ".join(strings))}</p>')
    for text in notes:
        page.add(f'<p class="note">{escape(text)}</p>')
    if marks:
        page.add(page.figure(_timeline(page, marks, start, end)))
    for k, (component, group) in enumerate(by_component.items()):
        page.add(page.figure(_component_figure(page, k, component, group, result, recorder,
                                               shapes)))
    return page


def run_report_html(result: SimulationResult) -> str:
    """The run report of ``result`` as one HTML page (text)."""
    return build_run_page(result).html()


def write_run_report(result: SimulationResult, path: Path | str) -> Path:
    """Write the run report of ``result`` to ``path`` (an ``.html`` file)."""
    return build_run_page(result).write(path)


def write_recorded_report(recorder: Recorder, record_path: Path, output: Path | None,
                          path: Path | str) -> Path:
    """The command line's ``--report``: the report of the rows a
    :class:`~orchestrator.observers.Recorder` kept and the run record written beside
    the results."""
    from ..result import read_record, result_from

    return write_run_report(result_from(recorder, read_record(record_path), output), path)
