"""``--plot``: one figure with a panel per component and unit (matplotlib, Agg backend).

Every recorded numeric column is drawn (Real, Integer, Enumeration; Boolean as 0/1):
the columns of one component are grouped by unit, one panel per (component, unit) with
the unit on its y axis, so quantities of different units never share an axis and none
is dropped. String columns cannot be drawn against time: they are left out and named in
a note at the foot of the figure (:func:`not_plotted`).
"""

from __future__ import annotations

import os
import textwrap
from pathlib import Path
from typing import Any

from .errors import UsageError
from .observers import Recorder
from .values import NUMERIC_TYPES

NO_UNIT = "no unit"
PANEL_HEIGHT = 2.1  # inches per panel
PANEL_WIDTH = 4.2  # inches per panel
PANELS_PER_ROW = 4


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


def panels(recorder: Recorder) -> dict[tuple[str, str], list[str]]:
    """(component, unit label) -> the columns drawn in that panel, in column order."""
    units = recorder.units
    groups: dict[tuple[str, str], list[str]] = {}
    skipped = set(not_plotted(recorder))
    for column in recorder.columns[1:]:
        if column in skipped:
            continue
        component = column.split(".", 1)[0]
        info = next((c for c in recorder.info.columns if c.name == column), None) \
            if recorder.info is not None else None
        if info is not None:
            component = info.component
        groups.setdefault((component, units.get(column) or NO_UNIT), []).append(column)
    return groups


def plot_results(recorder: Recorder, path: Path) -> Any:
    """Plot every recorded column against time; returns the closed matplotlib figure
    (its axes and lines can be inspected).

    Layout: each component starts a new row of panels, one panel per unit, at most
    :data:`PANELS_PER_ROW` per row (a component with more units wraps onto further
    rows); all panels share the time axis.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = recorder.array()
    groups = panels(recorder)
    by_component: dict[str, list[tuple[str, list[str]]]] = {}
    for (component, unit), columns in groups.items():
        by_component.setdefault(component, []).append((unit, columns))
    cols = max([min(len(v), PANELS_PER_ROW) for v in by_component.values()] or [1])
    layout: list[list[tuple[str, str, list[str]]]] = []
    for component, entries in by_component.items():
        for first in range(0, len(entries), cols):
            layout.append([(component, unit, columns)
                           for unit, columns in entries[first:first + cols]])
    rows = max(len(layout), 1)
    fig, axes = plt.subplots(rows, cols, figsize=(PANEL_WIDTH * cols, PANEL_HEIGHT * rows + 0.5),
                             sharex=True, squeeze=False)
    names = {c.name: c.variable for c in recorder.info.columns} if recorder.info else {}
    for row, entries in zip(axes, layout or [[]], strict=False):
        for axis in row[len(entries):]:
            axis.set_visible(False)
        for axis, (component, unit, columns) in zip(row, entries, strict=False):
            for column in columns:
                label = names.get(column) or column.split(".", 1)[-1]
                axis.plot(data["time"], data[column].astype(float), label=label, lw=1)
            axis.set_title(f"{component} [{unit}]" if unit != NO_UNIT else
                           f"{component} ({NO_UNIT})", fontsize=9, loc="left")
            axis.set_ylabel(unit, fontsize=8)
            axis.tick_params(labelsize=7)
            axis.legend(fontsize=6, ncol=min(3, len(columns)), loc="best")
            axis.grid(alpha=0.3)
    for axis in axes[-1]:
        axis.set_xlabel("time [s]", fontsize=8)
        axis.xaxis.set_tick_params(labelbottom=True)
    skipped = not_plotted(recorder)
    if skipped:
        shown = ", ".join(skipped[:8]) + (f" and {len(skipped) - 8} more" if len(skipped) > 8
                                          else "")
        # About 17 characters of 7-point text per inch of figure width.
        note = textwrap.fill(f"not plotted (String): {shown}",
                             width=int(17 * fig.get_figwidth()))
        fig.text(0.01, 0.005, note, fontsize=7, va="bottom")
        height = fig.get_figheight()
        fig.tight_layout(rect=(0, min(0.5, 0.14 * (note.count("\n") + 1) / height), 1, 1))
    else:
        fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return fig
