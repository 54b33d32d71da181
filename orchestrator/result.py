"""The result of one run as a value: :class:`SimulationResult` (values, units, the
run summary and its record) and how it is made from a recorder (:func:`result_from`).

Below :mod:`.api`, so that the study engine and the reports can use results without
the user-facing entry points.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .settings import path_argument

if TYPE_CHECKING:  # pragma: no cover
    import pandas

    from .check import Table
    from .master import ColumnInfo, RunSummary


@dataclass(frozen=True)
class SimulationResult:
    """Results of one run: values, units, statistics and the run record.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Time of each row [s].
    columns : tuple of str
        Result columns, ``INSTANCE.VARIABLE``, in CSV order (``time`` excluded).
    values : ndarray, shape (n, len(columns))
        One float column per result column, in the variable's unit (Integer and
        Enumeration values as their numbers, Boolean as 1/0; NaN for a String column).
    units : dict
        Column name -> unit (``None`` for a variable without one); ``time`` is ``s``.
    column_info : tuple of ColumnInfo
        Per column: component, variable, FMI type, unit, display unit.
    summary : RunSummary
        Steps, wall time, event times, FMU warnings, summary values, verdict.
    record : dict
        The run record (what ``<output>.run.json`` holds; kept in memory when no
        ``output`` was given).
    output : Path or None
        The CSV written, if any.
    text : dict
        String columns, name -> object array of ``str`` (``result[name]`` returns it).
    """

    time: np.ndarray = field(repr=False)
    columns: tuple[str, ...] = field(repr=False)
    values: np.ndarray = field(repr=False)
    units: dict[str, str | None] = field(repr=False)
    column_info: tuple[ColumnInfo, ...] = field(repr=False)
    summary: RunSummary = field(repr=False)
    record: dict[str, Any] = field(repr=False)
    output: Path | None = None
    text: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def __repr__(self) -> str:
        span = f"{self.time[0]:g} .. {self.time[-1]:g} s" if len(self.time) else "no rows"
        return (f"SimulationResult({len(self.time)} rows, {span}, {len(self.columns)} columns, "
                f"{self.status}, verdict {self.verdict or '-'})")

    @property
    def status(self) -> str:
        """``completed`` or ``failed``."""
        return self.summary.status

    @property
    def verdict(self) -> str:
        """``passed``, ``warnings`` or ``failed`` (see ``summary.verdict_reasons``)."""
        return self.summary.verdict

    def __len__(self) -> int:
        return len(self.time)

    def __getitem__(self, name: str) -> np.ndarray:
        """One column by name (``"time"`` included)."""
        if name == "time":
            return self.time
        if name in self.text:
            return self.text[name]
        try:
            return self.values[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no result column '{name}'") from None

    def arrays(self) -> dict[str, np.ndarray]:
        """``{"time": ..., "INSTANCE.VAR": ...}``: float arrays (views, not copies), an
        object array of ``str`` for a String column."""
        return {"time": self.time, **{n: self.text.get(n, self.values[:, k])
                                      for k, n in enumerate(self.columns)}}

    def structured(self) -> np.ndarray:
        """A numpy structured array, ``time`` first (the layout of ``fmpy.simulate_fmu``)."""
        kinds = {c.name: c.type for c in self.column_info}
        dtype = [("time", np.float64),
                 *((n, object if kinds.get(n) == "String" else np.float64)
                   for n in self.columns)]
        table = np.empty(len(self.time), dtype=dtype)
        for name, column in self.arrays().items():
            table[name] = column
        return table

    def dataframe(self) -> pandas.DataFrame:
        """A pandas DataFrame indexed by ``time`` [s], one column per result column.

        Integer and Enumeration variables get integer columns, Boolean ones bool,
        String ones ``str`` (object), Real ones float.
        ``df.attrs["units"]`` maps each column (and ``time``) to its unit, ``None``
        where the variable has none.
        """
        import pandas as pd

        kinds = {c.name: c.type for c in self.column_info}
        data: dict[str, np.ndarray] = {}
        for index, name in enumerate(self.columns):
            column = self.values[:, index]
            kind = kinds.get(name, "Real")
            if name in self.text:
                column = self.text[name]
            elif kind in ("Integer", "Enumeration"):
                column = column.astype(np.int64)
            elif kind == "Boolean":
                column = column != 0
            data[name] = column
        frame = pd.DataFrame(data, index=pd.Index(self.time, name="time"))
        frame.attrs["units"] = dict(self.units)
        return frame

    def to_table(self) -> Table:
        """The result as a :class:`orchestrator.check.compare.Table` (what ``compare`` reads)."""
        from .check import Table

        source = str(self.output) if self.output is not None else "simulation result"
        columns = {name: self.values[:, k] for k, name in enumerate(self.columns)
                   if name not in self.text}
        units = {k: v for k, v in self.units.items() if v and k != "time"}
        table = Table.from_arrays(source, self.time, columns, units)
        text = {name: tuple(column) for name, column in self.text.items()}
        return dataclasses.replace(table, text=text) if text else table

    def save_report(self, path: Path | str) -> Path:
        """Write the interactive HTML report of this run (docs/reports.md) to ``path``,
        an ``.html`` file; returns it."""
        from .reports import check_report_path, write_run_report

        return write_run_report(self, check_report_path(path_argument("path", path), "path"))

    def _repr_html_(self) -> str:
        """A notebook shows the run's report (docs/reports.md)."""
        from .reports import inline_frame, run_report_html

        return inline_frame(run_report_html(self))


def result_from(recorder: Any, record: dict[str, Any], output: Path | None) -> SimulationResult:
    info = recorder.summary.info
    names = tuple(recorder.columns[1:])
    strings = [k for k, c in enumerate(info.columns) if c.type == "String"] \
        if len(info.columns) == len(names) else []
    text: dict[str, np.ndarray] = {}
    cells = recorder.rows
    if strings:
        table = np.array(recorder.rows, dtype=object).reshape(len(recorder.rows), len(names) + 1)
        for k in strings:
            text[names[k]] = table[:, k + 1].copy()
            table[:, k + 1] = math.nan
        cells = table
    rows = np.array(cells, dtype=np.float64).reshape(len(recorder.rows), len(names) + 1)
    units: dict[str, str | None] = {"time": "s"}
    units.update({c.name: c.unit for c in info.columns})
    for name in names:
        units.setdefault(name, None)
    return SimulationResult(rows[:, 0].copy(), names, rows[:, 1:].copy(), units,
                            tuple(info.columns), recorder.summary, record, output, text)


def read_record(path: Path) -> dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
