"""The page every report is: static HTML, then plotly.js and the plot data inline.

A report is one ``.html`` file that needs nothing else: no network, no other file. Its
text (summaries, tables, messages) is plain HTML, readable before any script runs. The
plots are drawn by plotly.js, which the plotly wheel ships; the library and the data are
stored gzip-compressed and base64-encoded in ``<script>`` elements of a non-JavaScript
type, and unpacked by the browser's ``DecompressionStream`` (about 1.5 MB instead of
4.8 MB for the library). Numeric arrays travel as raw little-endian bytes in one blob
(time in float64, values in float32 where they fit: 7 significant digits on screen), so
a run's time axis is stored once for every column that shares it.

Figures are drawn when they come near the window (an ``IntersectionObserver``): a report
of hundreds of columns opens at once. Zooming the time axis of one figure zooms every
figure that shows time (:attr:`Figure.time_axis`).
"""

from __future__ import annotations

import base64
import functools
import gzip
import html
import json
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UsageError

#: File name endings a report may have.
SUFFIXES = (".html", ".htm")
#: Largest value float32 holds; a column beyond it is stored in float64.
FLOAT32_MAX = float(np.finfo(np.float32).max)
#: Height of the inline frame a notebook shows a report in [px].
FRAME_HEIGHT = 640


def check_report_path(path: Path | str, option: str = "--report") -> Path:
    """Refuse, before anything runs, a report path that cannot be one.

    Parameters
    ----------
    path : Path or str
        Where the report is to go.
    option : str
        How the user named it (``--report``, ``report``), for the message.

    Returns
    -------
    Path

    Raises
    ------
    UsageError
        Not an ``.html``/``.htm`` name, a folder, or under something that is no folder.
    """
    import os

    path = Path(path)
    if path.suffix.lower() not in SUFFIXES:
        raise UsageError(f"{option} {path}: a report is an HTML page; give a name ending "
                         f"in .html (e.g. {path.with_suffix('.html').name})")
    if path.is_dir():
        raise UsageError(f"{option} {path}: is a folder, not a file")
    folder = next((p for p in [path.parent, *path.parent.parents] if p.exists()), Path("."))
    if not folder.is_dir():
        raise UsageError(f"{option} {path}: '{folder}' is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"{option} {path}: folder '{folder}' is not writable")
    return path


def _pack(data: bytes) -> str:
    """gzip (no time stamp: the same input gives the same page) and base64."""
    return base64.b64encode(gzip.compress(data, compresslevel=9, mtime=0)).decode("ascii")


@functools.lru_cache(maxsize=1)
def plotly_bundle() -> tuple[str, str]:
    """``(version, packed library)``: plotly.js as the plotly package ships it, packed
    once per process (compressing 4.8 MB takes a fraction of a second)."""
    from plotly.offline import get_plotlyjs, get_plotlyjs_version

    return get_plotlyjs_version(), _pack(get_plotlyjs().encode("utf-8"))


@functools.lru_cache(maxsize=1)
def _asset(name: str) -> str:
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def escape(value: Any) -> str:
    """``value`` as HTML text."""
    return html.escape(str(value), quote=True)


def number(value: Any, digits: int = 6) -> str:
    """A number for a table cell: ``digits`` significant digits, ``-`` for none."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return str(value)
    try:
        value = float(value)
    except (TypeError, ValueError):
        return str(value)
    if math.isnan(value):
        return "-"
    return f"{value:.{digits}g}"


def table(header: Sequence[str], rows: Iterable[Sequence[Any]], css: str = "") -> str:
    """An HTML table of already formatted cells (escaped here)."""
    head = "".join(f"<th>{escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in row) + "</tr>"
                   for row in rows)
    return f'<table class="{css}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


def facts(pairs: Iterable[tuple[str, Any]]) -> str:
    """A two-column table of label and value (a value of ``None`` is left out)."""
    rows = "".join(f"<tr><th>{escape(k)}</th><td>{escape(v)}</td></tr>"
                   for k, v in pairs if v is not None)
    return f'<table class="facts"><tbody>{rows}</tbody></table>'


def badge(text: str) -> str:
    """``passed``/``warnings``/``failed``... as a coloured label."""
    return f'<span class="badge badge-{escape(text)}">{escape(text)}</span>'


@dataclass
class Figure:
    """One plotly figure: its traces and layout (plotly.js JSON, arrays as references
    from :meth:`Page.array`).

    Attributes
    ----------
    id : str
        The ``id`` of the element it is drawn in.
    data : list of dict
        Traces.
    layout : dict
        Layout; ``height`` [px] is also the space the element keeps before drawing.
    time_axis : bool
        Its x axes show simulation time: zooming one such figure zooms them all.
    points : bool
        Its traces' ``customdata`` are rows of the page's table: filtering the table
        dims the points of the rows it leaves out.
    """

    id: str
    data: list[dict[str, Any]]
    layout: dict[str, Any]
    time_axis: bool = False
    points: bool = False

    def placeholder(self) -> str:
        """The element the figure is drawn in."""
        height = int(self.layout.get("height", 400))
        return (f'<div class="figure" id="{escape(self.id)}" '
                f'style="min-height:{height}px"></div>')


@dataclass
class Page:
    """A report page being built: static HTML sections, figures and arrays.

    Attributes
    ----------
    title : str
        The page title.
    sections : list of str
        HTML, in page order (a figure's :meth:`Figure.placeholder` among them).
    figures : list of Figure
    extra : dict
        More data for the page's script (the sweep table: ``extra["table"]``).
    """

    title: str
    sections: list[str] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    _arrays: list[tuple[int, int, str]] = field(default_factory=list, repr=False)
    _blob: bytearray = field(default_factory=bytearray, repr=False)
    _known: dict[str, dict[str, int]] = field(default_factory=dict, repr=False)

    def array(self, values: Any, precise: bool = False, key: str | None = None
              ) -> dict[str, int]:
        """Store a numeric array; returns the reference a trace holds instead.

        Parameters
        ----------
        values : array-like
            Numbers (NaN is a gap in a line).
        precise : bool
            Keep float64 (time); otherwise float32 unless a finite value is beyond
            float32's range.
        key : str, optional
            A name for an array stored once and referenced many times (a run's time):
            a second call with the same key returns the first reference.
        """
        if key is not None and key in self._known:
            return self._known[key]
        array = np.asarray(values, dtype=np.float64).ravel()
        finite = array[np.isfinite(array)]
        wide = precise or bool(finite.size and float(np.abs(finite).max()) > FLOAT32_MAX)
        data = array.astype("<f8" if wide else "<f4").tobytes()
        self._blob.extend(b"\0" * (-len(self._blob) % 8))  # Float64Array wants 8-byte steps
        self._arrays.append((len(self._blob), array.size, "f8" if wide else "f4"))
        self._blob.extend(data)
        reference = {"$a": len(self._arrays) - 1}
        if key is not None:
            self._known[key] = reference
        return reference

    def add(self, section: str) -> None:
        self.sections.append(section)

    def figure(self, figure: Figure) -> str:
        """Register ``figure`` and return its placeholder (to place in a section)."""
        self.figures.append(figure)
        return figure.placeholder()

    def html(self) -> str:
        """The whole page."""
        version, library = plotly_bundle()
        meta = {"arrays": self._arrays,
                "figures": [{"id": f.id, "data": f.data, "layout": f.layout,
                             "time_axis": f.time_axis, "points": f.points}
                            for f in self.figures],
                **self.extra}
        text = json.dumps(meta, separators=(",", ":"), allow_nan=False, default=_plain)
        return "".join([
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f"<title>{escape(self.title)}</title><style>{_asset('report.css')}</style>",
            "</head>\n<body>\n<main>", *self.sections,
            '<p id="report-status" class="note">The plots are drawn by the page\'s scripts '
            "(JavaScript must be on).</p></main>\n",
            f'<script type="application/gzip-base64" id="report-plotly" '
            f'data-version="{escape(version)}">{library}</script>\n',
            f'<script type="application/gzip-base64" id="report-meta">'
            f"{_pack(text.encode('utf-8'))}</script>\n",
            f'<script type="application/gzip-base64" id="report-blob">'
            f"{_pack(bytes(self._blob))}</script>\n",
            f"<script>{_asset('report.js')}</script>\n</body></html>\n"])

    def write(self, path: Path | str) -> Path:
        """Write the page to ``path`` (atomically; its folder is created)."""
        from ..result_files import write_atomically

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomically(path, self.html().encode("utf-8"))
        return path


def _plain(value: Any) -> Any:
    """JSON for what ``json`` does not know: numpy scalars, NaN as null."""
    if isinstance(value, np.generic):
        value = value.item()
        if isinstance(value, float) and not math.isfinite(value):
            return None
        return value
    if isinstance(value, np.ndarray):
        return [_plain(v) if isinstance(v, np.generic) else v for v in value.tolist()]
    raise TypeError(f"{type(value).__name__} is not JSON")


def inline_frame(page: str, height: int = FRAME_HEIGHT) -> str:
    """A report as a notebook shows it: the whole page in a sandboxed ``<iframe>``
    (its scripts run apart from the notebook's, and it stays self-contained)."""
    return (f'<iframe srcdoc="{html.escape(page, quote=True)}" sandbox="allow-scripts" '
            f'style="width:100%;height:{int(height)}px;border:1px solid #ccc" '
            'title="report"></iframe>')

