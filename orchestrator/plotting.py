"""``--plot``: a page per component, a panel per unit and magnitude, declared limits drawn
(matplotlib, Agg backend).

Every recorded numeric column is drawn (Real, Integer, Enumeration; Boolean as 0/1):

* **pages**: one page per component (:func:`page_paths`): a multi-page PDF for a
  ``.pdf`` file, else one file per component beside the one asked for
  (``out.png`` -> ``out.drive.png``, ``out.gain.png``, ...). A page holds at most
  :data:`PANELS_PER_ROW` x :data:`ROWS_PER_PAGE` panels (a larger component continues
  on ``out.drive.page2.png``), so that at :data:`DPI` no image is larger than
  1512 x 1368 pixels;
* **panels**: the columns of one component are grouped by unit, and within a unit by
  magnitude (:func:`magnitude_groups`): in one panel the largest typical magnitude
  (max |value| over the run) is at most :data:`MAGNITUDE_FACTOR` times the smallest, so
  a joint angle of 1.57 rad and a tracking error of 2e-6 rad get panels of their own;
* **limits**: horizontal dashed lines at the bounds the FMUs declare
  (:func:`resolve_limits`): a variable's FMI ``min``/``max``, and the bounds of the
  vendor annotation :data:`~orchestrator.diagnostics.LIMITS_TOOL` that name a
  parameter (``y`` within ``±y_max``), at the parameter's value in the run;
  a limit so far from the values that they would fill less than 1/:data:`MAGNITUDE_FACTOR`
  of the axis is named in the panel ("off scale") instead.

String columns cannot be drawn against time: they are left out and named in a note at
the foot of their component's page (:func:`not_plotted`).
"""

from __future__ import annotations

import math
import os
import re
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import UsageError
from .master import RunInfo
from .observers import Recorder
from .values import NUMERIC_TYPES

NO_UNIT = "no unit"
PANEL_HEIGHT = 2.1  # inches per panel
PANEL_WIDTH = 4.2  # inches per panel
PANELS_PER_ROW = 4
ROWS_PER_PAGE = 7
DPI = 90  # dots per inch of a raster page: 4 x 4.2 in = 1512 px, 7 x 2.1 + 0.5 in = 1368 px
#: Largest ratio of typical magnitudes (max |value| over the run) of two columns in one
#: panel. A panel's plot area is about 1.4 in = 125 px high at :data:`DPI`; with a ratio
#: of at most 10 every line of a panel reaches at least a tenth of the largest one, about
#: 12 px on an axis from 0 (6 px on one from -M to M), enough to see its shape. At 30 it
#: would be about 4 px (seen, but not its shape), at 100 one pixel: a flat line at zero,
#: what the one-figure plot showed. On the shipped robot arm's default run (6 components)
#: a factor of 10 makes 96 panels,
#: 30 would make 93 and 100 91: the finer split costs little.
MAGNITUDE_FACTOR = 10.0
LIMIT_STYLE = {"color": "black", "linestyle": "--", "linewidth": 0.9}
LIMIT_GID = "limit"  # the gid of every limit line (tell them from the data's lines)


def writable_formats() -> dict[str, str]:
    """File extensions (without the dot) matplotlib can write -> description."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    return dict(Figure().canvas.get_supported_filetypes())


def check_plot_path(path: Path | str) -> Path:
    """Refuse, before a run, a ``--plot`` file whose format matplotlib cannot write.

    Raises
    ------
    UsageError
        The extension is missing or not a format matplotlib writes, the path is a
        folder, or its folder cannot be created or written.
    """
    path = Path(path)
    formats = writable_formats()
    extension = path.suffix.lower().lstrip(".")
    if extension not in formats:
        raise UsageError(f"--plot {path}: cannot write '{path.suffix or 'no extension'}' "
                         f"files; use one of {', '.join('.' + f for f in sorted(formats))}")
    if path.is_dir():
        raise UsageError(f"--plot {path}: is a folder, not a file")
    folder = next((p for p in [path.parent, *path.parent.parents] if p.exists()), Path("."))
    if not folder.is_dir():
        raise UsageError(f"--plot {path}: '{folder}' is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"--plot {path}: folder '{folder}' is not writable")
    return path


def _types(recorder: Recorder) -> dict[str, str]:
    return {c.name: c.type for c in recorder.info.columns} if recorder.info else {}


def not_plotted(recorder: Recorder) -> list[str]:
    """The recorded columns that are not drawn (String columns), in column order."""
    types = _types(recorder)
    return [c for c in recorder.columns[1:] if types.get(c, "Real") not in NUMERIC_TYPES]


def _component_of(recorder: Recorder, column: str) -> str:
    info = next((c for c in recorder.info.columns if c.name == column), None) \
        if recorder.info is not None else None
    return info.component if info is not None else column.split(".", 1)[0]


def panels(recorder: Recorder) -> dict[tuple[str, str], list[str]]:
    """(component, unit label) -> the numeric columns of that component and unit, in
    column order (before the split by magnitude of :func:`split_panels`)."""
    units = recorder.units
    groups: dict[tuple[str, str], list[str]] = {}
    skipped = set(not_plotted(recorder))
    for column in recorder.columns[1:]:
        if column in skipped:
            continue
        key = (_component_of(recorder, column), units.get(column) or NO_UNIT)
        groups.setdefault(key, []).append(column)
    return groups


# -- magnitudes -------------------------------------------------------------------------

def typical_magnitude(values: Any) -> float:
    """The typical magnitude of a column: its largest finite |value| (in its unit); 0.0
    when it has no finite non-zero value."""
    array = np.abs(np.asarray(values, dtype=float))
    finite = array[np.isfinite(array)]
    return float(finite.max()) if finite.size else 0.0


def magnitude_groups(magnitudes: Mapping[str, float],
                     factor: float = MAGNITUDE_FACTOR) -> list[list[str]]:
    """Split columns into groups whose typical magnitudes differ by at most ``factor``.

    Parameters
    ----------
    magnitudes : mapping of str to float
        Column -> typical magnitude (:func:`typical_magnitude`, in the columns' common
        unit), in the order the columns are to be listed.
    factor : float
        Largest ratio of the largest to the smallest magnitude in one group (> 1).

    Returns
    -------
    list of list of str
        The groups, the one with the largest magnitude first, each in the order of
        ``magnitudes``. Going down the magnitudes, a column joins the group open so far
        while the group's largest magnitude is at most ``factor`` times its own, else it
        opens the next group. A column without magnitude (0, non-finite: all zero or
        empty) fits any panel and joins the first group. Empty input: no group.
    """
    if not factor > 1.0:
        raise ValueError(f"factor {factor!r} must be > 1")
    sized = [c for c, m in magnitudes.items() if math.isfinite(m) and m > 0.0]
    order = sorted(sized, key=lambda c: -magnitudes[c])  # stable: ties keep their order
    groups: list[list[str]] = []
    largest = 0.0
    for column in order:
        if groups and largest <= factor * magnitudes[column]:
            groups[-1].append(column)
        else:
            groups.append([column])
            largest = magnitudes[column]
    unsized = [c for c in magnitudes if c not in set(sized)]
    if unsized:
        if groups:
            groups[0] += unsized
        else:
            groups.append(unsized)
    position = {c: i for i, c in enumerate(magnitudes)}
    return [sorted(group, key=position.__getitem__) for group in groups]


@dataclass(frozen=True)
class Panel:
    """One panel: columns of one component and unit, of similar magnitude.

    Attributes
    ----------
    component, unit : str
        Whose columns, and their unit (:data:`NO_UNIT` for none).
    columns : tuple of str
        The columns drawn, in column order.
    part, parts : int
        This panel is part ``part`` of the ``parts`` the unit's columns were split
        into by magnitude (1 of 1 when not split).
    magnitude : float
        The largest typical magnitude of its columns, in ``unit`` (0.0 for none).
    low, high : float
        The smallest and largest finite value of its columns, in ``unit`` (0.0 for
        none).
    """

    component: str
    unit: str
    columns: tuple[str, ...]
    part: int = 1
    parts: int = 1
    magnitude: float = 0.0
    low: float = 0.0
    high: float = 0.0

    @property
    def title(self) -> str:
        """``drive [rad]``; ``drive [rad] (2/2)`` for the second of two parts."""
        title = (f"{self.component} [{self.unit}]" if self.unit != NO_UNIT
                 else f"{self.component} ({NO_UNIT})")
        return title + (f" ({self.part}/{self.parts})" if self.parts > 1 else "")


def split_panels(recorder: Recorder, factor: float = MAGNITUDE_FACTOR) -> list[Panel]:
    """Every panel of the plot, per component (in column order) and unit, each unit's
    columns split by :func:`magnitude_groups` with ``factor``."""
    data = recorder.array() if recorder.rows else None
    found: list[Panel] = []
    for (component, unit), columns in panels(recorder).items():
        magnitudes = {c: typical_magnitude(data[c]) if data is not None else 0.0
                      for c in columns}
        groups = magnitude_groups(magnitudes, factor)
        for part, group in enumerate(groups, 1):
            values = (np.concatenate([data[c].astype(float) for c in group])
                      if data is not None else np.zeros(0))
            values = values[np.isfinite(values)]
            low, high = (float(values.min()), float(values.max())) if values.size else (0.0, 0.0)
            found.append(Panel(component, unit, tuple(group), part, len(groups),
                               max(magnitudes[c] for c in group), low, high))
    return found


# -- limits -----------------------------------------------------------------------------

@dataclass(frozen=True)
class Limit:
    """A horizontal line to draw in the panel of a column.

    Attributes
    ----------
    value : float
        Where, in the column's unit.
    label : str
        What the legend calls it, e.g. ``y_max = 24 V``.
    """

    value: float
    label: str


def _parameter_values(info: RunInfo) -> dict[tuple[str, str], Any]:
    rows = dict(info.provenance).get("parameters") or []
    return {(row.get("component"), row.get("variable")): row.get("value")
            for row in rows if isinstance(row, Mapping)}


def resolve_limits(info: RunInfo | None) -> dict[str, list[Limit]]:
    """The limit lines of every column of a run, from what its FMUs declare.

    Each column's :attr:`~orchestrator.master.ColumnInfo.limits`: a fixed bound (the
    variable's FMI ``min``/``max``) as it is, labelled ``q max = 1.5 rad``; a bound
    naming a parameter at that parameter's value in the run (the run's ``parameters``
    in ``info.provenance``: the value set, else the FMU's start value), times its sign,
    labelled ``y_max = 24 V`` or ``-y_max = -24 V``. A parameter without a finite value
    (``I_max = inf``: no limit) draws nothing.

    Parameters
    ----------
    info : RunInfo or None
        The run (None: no limits).

    Returns
    -------
    dict of str to list of Limit
        Column -> its limits (columns without any are left out).
    """
    if info is None:
        return {}
    values = _parameter_values(info)
    found: dict[str, list[Limit]] = {}
    for column in info.columns:
        unit = f" {column.unit}" if column.unit else ""
        for spec in column.limits:
            if spec.parameter is None:
                value, label = spec.value, f"{column.variable} {spec.side} = "
            else:
                raw = values.get((column.component, spec.parameter))
                try:
                    value = spec.sign * float(raw)  # type: ignore[arg-type]
                except (TypeError, ValueError):
                    continue
                label = f"{spec.text} = "
            if value is None or not math.isfinite(value):
                continue
            found.setdefault(column.name, []).append(Limit(value, f"{label}{value:g}{unit}"))
    return found


def panel_limits(panel: Panel, limits: Mapping[str, Sequence[Limit]],
                  factor: float) -> tuple[list[Limit], list[Limit]]:
    """(drawn, off scale): the limits of a panel's columns without repeats.

    A limit is drawn when the axis that takes it in spans at most ``factor`` times the
    range of the panel's values (their magnitude for constant values), so that the lines
    keep at least 1/``factor`` of the axis, as :func:`magnitude_groups` keeps them; a
    panel of zeros takes any limit. A limit farther away would flatten the lines (a
    winding at 298-302 K under its limit of 398 K): it is named in the panel instead.
    """
    unique: list[Limit] = []
    for column in panel.columns:
        for limit in limits.get(column, ()):
            if limit not in unique:
                unique.append(limit)
    spread = panel.high - panel.low or panel.magnitude

    def fits(limit: Limit) -> bool:
        span = max(panel.high, limit.value) - min(panel.low, limit.value)
        return spread == 0.0 or span <= factor * spread

    drawn = [lim for lim in unique if fits(lim)]
    return drawn, [lim for lim in unique if lim not in drawn]


# -- pages ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Page:
    """One page of the plot.

    Attributes
    ----------
    title : str
        The component (``drive``; ``drive (2/3)`` when it continues).
    path : Path
        The file holding the page (the PDF for every page of a ``.pdf``).
    figure : matplotlib Figure
        The page, closed (its axes, lines and texts can be inspected).
    panels : tuple of Panel
        Its panels, in drawing order (row by row).
    """

    title: str
    path: Path
    figure: Any
    panels: tuple[Panel, ...]


def _slug(name: str) -> str:
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")
    return slug or "component"


def page_paths(path: Path | str, names: Sequence[str]) -> list[Path]:
    """The file of each page: ``path`` itself for every page of a ``.pdf`` (one
    multi-page file); else ``NAME.SLUG.EXT`` beside ``path`` per page (``out.png`` ->
    ``out.drive.png``), SLUG the page's name with every run of characters other
    than letters, digits, ``.``, ``_`` and ``-`` replaced by ``_`` (and no leading or
    trailing ``.`` or ``_``), made unique with ``-2``, ``-3``."""
    path = Path(path)
    if path.suffix.lower() == ".pdf":
        return [path] * len(names)
    found: list[Path] = []
    for name in names:
        slug, count = _slug(name), 2
        candidate = path.with_name(f"{path.stem}.{slug}{path.suffix}")
        while candidate in found:
            candidate = path.with_name(f"{path.stem}.{slug}-{count}{path.suffix}")
            count += 1
        found.append(candidate)
    return found


def written_files(pages: Sequence[Page]) -> list[Path]:
    """The files the pages were written to, each once, in page order."""
    return list(dict.fromkeys(page.path for page in pages))


def _note(strings: Sequence[str], width_inches: float) -> str:
    shown = ", ".join(strings[:8]) + (f" and {len(strings) - 8} more" if len(strings) > 8
                                      else "")
    # About 17 characters of 7-point text per inch of figure width.
    return textwrap.fill(f"not plotted (String): {shown}", width=int(17 * width_inches))


def _draw_page(plt: Any, recorder: Recorder, data: Any, entries: Sequence[Panel],
               strings: Sequence[str], limits: Mapping[str, Sequence[Limit]],
               factor: float) -> Any:
    cols = max(min(len(entries), PANELS_PER_ROW), 1)
    rows = max(math.ceil(len(entries) / cols), 1)
    fig, axes = plt.subplots(rows, cols, figsize=(PANEL_WIDTH * cols,
                                                  PANEL_HEIGHT * rows + 0.5),
                             sharex=True, squeeze=False)
    names = {c.name: c.variable for c in recorder.info.columns} if recorder.info else {}
    flat = [axis for row in axes for axis in row]
    for axis in flat[len(entries):]:
        axis.set_visible(False)
    for axis, panel in zip(flat, entries, strict=False):
        for column in panel.columns:
            label = names.get(column) or column.split(".", 1)[-1]
            axis.plot(data["time"], data[column].astype(float), label=label, lw=1)
        drawn, off_scale = panel_limits(panel, limits, factor)
        for limit in drawn:
            axis.axhline(limit.value, label=limit.label, gid=LIMIT_GID, **LIMIT_STYLE)
        if off_scale:
            axis.text(0.99, 0.02, "off scale: " + ", ".join(lim.label for lim in off_scale),
                      transform=axis.transAxes, ha="right", va="bottom", fontsize=6)
        axis.set_title(panel.title, fontsize=9, loc="left")
        axis.set_ylabel(panel.unit, fontsize=8)
        axis.tick_params(labelsize=7)
        axis.legend(fontsize=6, ncol=min(3, len(panel.columns) + len(drawn)), loc="best")
        axis.grid(alpha=0.3)
    # The time axis on every panel with no panel below it (also above an empty cell).
    for index, axis in enumerate(flat[:len(entries)]):
        if index + cols >= len(entries):
            axis.set_xlabel("time [s]", fontsize=8)
            axis.xaxis.set_tick_params(labelbottom=True)
    if strings:
        note = _note(strings, fig.get_figwidth())
        fig.text(0.01, 0.005, note, fontsize=7, va="bottom")
        height = fig.get_figheight()
        fig.tight_layout(rect=(0, min(0.5, 0.14 * (note.count("\n") + 1) / height), 1, 1))
    else:
        fig.tight_layout()
    return fig


def plot_results(recorder: Recorder, path: Path | str,
                 limits: Mapping[str, Sequence[Limit]] | None = None,
                 factor: float = MAGNITUDE_FACTOR) -> list[Page]:
    """Plot every recorded numeric column against time, a page per component.

    Parameters
    ----------
    recorder : Recorder
        The run's rows and column information.
    path : Path or str
        The ``--plot`` file: a ``.pdf`` receives every page; for any other format each
        page is a file of its own beside it (:func:`page_paths`), and ``path`` itself
        is written only when there is nothing to draw (one empty panel, with the note).
    limits : mapping of str to sequence of Limit, optional
        Column -> the horizontal lines to draw in its panel, in its unit; default: what
        the run's FMUs declare (:func:`resolve_limits`).
    factor : float
        Largest ratio of typical magnitudes in one panel (:func:`magnitude_groups`).

    Returns
    -------
    list of Page
        The pages in order, each with its file and its closed figure.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    data = recorder.array()
    limits = resolve_limits(recorder.info) if limits is None else limits
    every = split_panels(recorder, factor)
    strings = not_plotted(recorder)
    by_component: dict[str, list[Panel]] = {}
    for panel in every:
        by_component.setdefault(panel.component, []).append(panel)
    per_page = PANELS_PER_ROW * ROWS_PER_PAGE
    layout: list[tuple[str, str, list[Panel]]] = []  # (title, file name part, panels)
    for component, entries in by_component.items():
        count = math.ceil(len(entries) / per_page)
        for k in range(count):
            title = component + (f" ({k + 1}/{count})" if count > 1 else "")
            layout.append((title, component + (f".page{k + 1}" if k else ""),
                           entries[k * per_page:(k + 1) * per_page]))
    # A String column is noted on its component's first page; one of a component without
    # a page on the first page.
    noted: dict[int, list[str]] = {}
    firsts: dict[str, int] = {}
    for index, (_, _, entries) in enumerate(layout):
        firsts.setdefault(entries[0].component, index)
    for column in strings:
        noted.setdefault(firsts.get(_component_of(recorder, column), 0), []).append(column)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not layout:
        fig = _draw_page(plt, recorder, data, [], strings, limits, factor)
        fig.savefig(path, dpi=DPI)
        plt.close(fig)
        return [Page("", path, fig, ())]
    files = page_paths(path, [name for _, name, _ in layout])
    pages: list[Page] = []
    pdf = None
    if path.suffix.lower() == ".pdf":
        from matplotlib.backends.backend_pdf import PdfPages

        pdf = PdfPages(path)
    try:
        for index, ((title, _, entries), file) in enumerate(zip(layout, files, strict=True)):
            fig = _draw_page(plt, recorder, data, entries, noted.get(index, []), limits,
                             factor)
            if pdf is not None:
                pdf.savefig(fig, dpi=DPI)
            else:
                fig.savefig(file, dpi=DPI)
            plt.close(fig)
            pages.append(Page(title, file, fig, tuple(entries)))
    finally:
        if pdf is not None:
            pdf.close()
    return pages
