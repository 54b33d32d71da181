"""The table of a sweep: its rows as they finish (Parquet and CSV, units beside),
the run records and results kept, and reading them back."""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import UsageError, one_line
from .worker import (
    typed_summary,
)

if TYPE_CHECKING:  # pragma: no cover
    import pandas




TABLE = "cases.parquet"


CSV_TABLE = "cases.csv"


UNITS_FILE = "cases.units.json"


MANIFEST = "sweep.json"


RUNS = "runs"


RESULTS = "results"


WRITE_INTERVAL = 0.5
"""Least time [s] between two rewrites of the table while cases finish (the last
finished cases are always written when the sweep ends, however it ends)."""


STATUS_COLUMNS = ("status", "verdict", "verdict_reasons", "error", "warnings",
                  "first_warning", "end_time", "steps", "started_at", "wall_seconds",
                  "run_seconds", "worker", "run_record")


RESERVED = frozenset({"case", "case_id", *STATUS_COLUMNS})


def typed_value(text: str, kind: str) -> Any:
    try:
        if kind == "Real":
            return float(text)
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            return text.strip().lower() in ("true", "1")
        if kind == "Enumeration":
            return int(text)
    except ValueError:
        pass
    return text


class CaseTable:
    """The sweep's table in memory, written atomically to Parquet and CSV."""

    def __init__(self, folder: Path | None, parameters: Sequence[str],
                 kinds: Mapping[str, tuple[str, str | None]], metrics: Sequence[str],
                 units: dict[str, str | None], summary: Mapping[str, str] | None = None
                 ) -> None:
        self.folder = folder
        self.parameters = list(parameters)
        self.kinds = dict(kinds)
        self.metrics = list(metrics)
        self.summary = dict(summary or {})  # FMU-declared summary column -> its type
        self.units = units
        self.rows: list[dict[str, Any]] = []
        self.written_at = 0.0
        self.dirty = False

    def add(self, row: dict[str, Any]) -> None:
        self.rows.append(row)
        self.dirty = True

    def frame(self) -> pandas.DataFrame:
        import pandas as pd

        columns = ["case", "case_id", *self.parameters, *self.metrics, *self.summary,
                   *STATUS_COLUMNS]
        for row in self.rows:
            for name in row:
                if name not in columns:
                    columns.append(name)
        frame = pd.DataFrame(sorted(self.rows, key=lambda r: r["case"]), columns=columns)
        for name in self.parameters:
            kind = self.kinds.get(name, ("String", None))[0]
            if kind == "Boolean":
                frame[name] = frame[name].astype("boolean")
            elif kind in ("Integer", "Enumeration") and all(
                    isinstance(v, (int, np.integer)) for v in frame[name].dropna()):
                frame[name] = frame[name].astype("Int64")
        for name in self.metrics:
            frame[name] = frame[name].astype(float)
        for name, kind in self.summary.items():
            frame[name] = typed_summary(frame[name], kind)
        frame = frame.reset_index(drop=True)
        frame.attrs["units"] = {name: self.units.get(name) for name in frame.columns
                                if name in self.units}
        from ..reports.sweep import SweepTable  # a DataFrame that a notebook shows as a report

        return SweepTable.of(frame, [*self.metrics, *self.summary], parameters=self.parameters)

    def write(self, force: bool = False) -> None:
        if self.folder is None or not (self.dirty or force):
            return
        if not force and time.monotonic() - self.written_at < WRITE_INTERVAL:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        from ..result_files import write_atomically

        frame = self.frame()
        table = pa.Table.from_pandas(frame, preserve_index=False)
        units = json.dumps(frame.attrs["units"], sort_keys=True)
        table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                               b"orchestrator.ssp.units": units.encode()})
        sink = pa.BufferOutputStream()
        pq.write_table(table, sink)
        write_atomically(self.folder / TABLE, sink.getvalue().to_pybytes())
        write_atomically(self.folder / CSV_TABLE, frame.to_csv(index=False).encode())
        write_atomically(self.folder / UNITS_FILE, (units + "\n").encode())
        self.written_at, self.dirty = time.monotonic(), False


#: Columns every sweep table has, and what each must hold.
TABLE_COLUMNS = {"case": "a whole number", "case_id": "text", "status": "text",
                  "verdict": "text"}


def read_sweep_table(folder: Path | str) -> pandas.DataFrame:
    """``DIR/cases.parquet`` as a DataFrame, units in ``attrs["units"]``.

    Raises
    ------
    UsageError
        No such file, a file that is no readable Parquet, a Parquet file that is not a
        sweep table (a column of :data:`TABLE_COLUMNS` missing or of another type), or
        damaged units metadata: one line naming the file.
    """
    import pandas as pd
    import pyarrow.parquet as pq

    path = Path(folder) / TABLE
    try:
        table = pq.read_table(path)
        frame = table.to_pandas()
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except Exception as err:  # pyarrow raises several types for a damaged file
        raise UsageError(f"{path}: not a readable sweep table: {one_line(err)}") from None
    for name, holds in TABLE_COLUMNS.items():
        if name not in frame.columns:
            raise UsageError(f"{path}: not a sweep table (no column '{name}')")
        column = frame[name]
        kind_ok = (pd.api.types.is_integer_dtype(column) or column.empty if name == "case"
                   else all(isinstance(v, str) for v in column))
        if not kind_ok:
            raise UsageError(f"{path}: not a sweep table (column '{name}' does not hold "
                             f"{holds} in every row)")
    raw = (table.schema.metadata or {}).get(b"orchestrator.ssp.units", b"{}")
    try:
        units = json.loads(raw)
    except ValueError:
        units = None
    if not isinstance(units, dict) or not all(
            isinstance(k, str) and (v is None or isinstance(v, str)) for k, v in units.items()):
        raise UsageError(f"{path}: damaged metadata: 'orchestrator.ssp.units' is not a JSON "
                         "object of column units")
    frame.attrs["units"] = units
    from ..reports.sweep import SweepTable  # a DataFrame that a notebook shows as a report

    return SweepTable.of(frame, folder=folder)


def write_json(path: Path, data: dict[str, Any]) -> None:
    from ..result_files import write_atomically

    write_atomically(path, (json.dumps(data, indent=1, default=str) + "\n").encode())


def write_results(path: Path, results: Mapping[str, np.ndarray],
                   units: Mapping[str, str | None]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..result_files import write_atomically

    table = pa.table({name: np.asarray(values) for name, values in results.items()})
    table = table.replace_schema_metadata({b"orchestrator.ssp.units": json.dumps(
        {name: units.get(name) for name in results}, sort_keys=True).encode()})
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    write_atomically(path, sink.getvalue().to_pybytes())


def read_results(folder: Path | str, identifier: str) -> pandas.DataFrame:
    """A kept case's time series (``DIR/results/<case_id>.parquet``), indexed by time."""
    import pyarrow.parquet as pq

    path = Path(folder) / RESULTS / f"{identifier}.parquet"
    try:
        table = pq.read_table(path)
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file (was the sweep run with --keep-results?)") \
            from None
    frame = table.to_pandas().set_index("time")
    frame.attrs["units"] = json.loads((table.schema.metadata or {}).get(
        b"orchestrator.ssp.units", b"{}"))
    return frame
