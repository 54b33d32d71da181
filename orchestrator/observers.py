"""Observers of a run: CSV streaming, in-memory recording, progress bar.

Observers only watch (libcosim's rule): the master calls ``start`` once, ``record``
after initialization and after every communication step, then ``finish`` or ``fail``.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np

from .master import RunInfo, RunSummary
from .result_files import RowFile, write_atomically
from .values import RowFormat, column_types, csv_header, numpy_dtype

WARNINGS_SHOWN = 5  # warnings printed in the summary; all are in the run record


class CsvWriter:
    """Streams rows to a CSV file as they are computed.

    Each row is flushed, so a crash (or a failing component) loses nothing that was
    computed; the file stays a plain CSV (the failure itself goes to
    :class:`RunRecordWriter`). Values are
    written per FMI type as :mod:`orchestrator.values` documents (Real with 17
    significant digits, round-trip exact; String quoted per RFC 4180). The layout
    follows the FMI cross-check convention: a header with quoted names, ``time`` first.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file: RowFile | None = None

    def start(self, columns: Sequence[str], info: RunInfo) -> None:
        # Rows go to a temporary file renamed to ``path`` when the run ends, however it
        # ends: a reader never sees two runs mixed (orchestrator.result_files).
        self._file = RowFile(self.path)
        self._format = RowFormat(column_types(columns, info.columns))
        self._file.write(csv_header(columns).encode("utf-8"))

    def record(self, time: float, values: Sequence[float]) -> None:
        assert self._file is not None
        self._file.write(self._format(time, values).encode("utf-8"))  # unbuffered: flushed

    def finish(self, summary: RunSummary) -> None:
        self._close()

    def fail(self, error: Exception, summary: RunSummary) -> None:
        self._close()

    def _close(self) -> None:
        if self._file is not None:
            file, self._file = self._file, None
            file.publish()

    def close(self) -> None:
        """Publish the rows if the run ended without telling this writer (idempotent)."""
        self._close()


class RunRecordWriter:
    """Keeps the run record (what produced a run and how it went) and writes it to
    ``<results>.run.json``.

    At ``start`` a record with status ``running`` replaces any earlier one (so a killed
    run never leaves the previous run's record beside a new CSV); ``finish``/``fail``
    rewrite it with status ``completed``/``failed``, the verdict, warnings, summary
    values and statistics. Each write goes to a temporary file renamed into place.
    :attr:`value` is the record last written, as a reader of the file gets it (JSON
    values), so no caller reads the file back; with ``path`` None nothing is written.
    The schema is documented in docs/orchestrator.md.
    """

    SCHEMA = 1

    def __init__(self, path: Path | None, results: Path | None = None) -> None:
        self.path = Path(path) if path is not None else None
        self.results = Path(results) if results is not None else None
        self.columns: list[str] = []
        self.info: RunInfo | None = None
        self._record: dict[str, Any] | None = None
        #: The record last written, as JSON values ({} before the run starts).
        self.value: dict[str, Any] = {}

    @staticmethod
    def for_results(csv: Path) -> RunRecordWriter:
        return RunRecordWriter(Path(csv).with_suffix(".run.json"), Path(csv))

    def start(self, columns: Sequence[str], info: RunInfo) -> None:
        self.columns, self.info = list(columns), info
        self._write(self._base(info) | {"status": "running"})

    def record(self, time: float, values: Sequence[float]) -> None:
        pass

    def _base(self, info: RunInfo) -> dict[str, Any]:
        provenance = dict(info.provenance)
        return {
            "schema": self.SCHEMA, "status": "running",
            "results": str(self.results.resolve()) if self.results else None,
            "input": provenance.get("input"), "strict": info.strict,
            "start_time": info.start_time, "stop_time": info.stop_time,
            "step_size": info.step_size, "step_size_origin": info.step_size_origin,
            "algorithm": info.algorithm, "algorithm_origin": info.algorithm_origin,
            "tolerance": info.tolerance,
            "columns": [c.as_dict() for c in info.columns] if info.columns
            else [{"name": c} for c in self.columns],
            **{k: v for k, v in provenance.items() if k != "input"},
        }

    def _write(self, record: dict[str, Any]) -> None:
        text = json.dumps(record, indent=1, default=str) + "\n"
        if self.path is not None:
            write_atomically(self.path, text.encode())
        self._record = record
        self.value = json.loads(text)

    def add_plots(self, paths: Sequence[Path]) -> None:
        """Rewrite the record last written with ``plots``: the absolute paths of the
        ``--plot`` files written after the run (nothing when no record was written)."""
        if self._record is not None:
            self._write(self._record | {"plots": [str(Path(p).resolve()) for p in paths]})

    def _final(self, summary: RunSummary) -> None:
        record = self._base(summary.info)
        record.update({
            "status": summary.status, "verdict": summary.verdict,
            "verdict_reasons": summary.verdict_reasons, "error": summary.error,
            "terminated_by": summary.terminated_by, "terminated_at": summary.terminated_at,
            "interrupted_by": summary.interrupted_by,
            "started_at": summary.started_at, "finished_at": summary.finished_at,
            "end_time": summary.end_time, "steps": summary.steps,
            "adaptive": summary.adaptive,
            "wall_seconds": summary.wall_seconds,
            "real_time_factor": summary.real_time_factor,
            "event_times": summary.event_times,
            "component_seconds": summary.component_seconds,
            "summary_values": [v.as_dict() for v in summary.values],
            "check_warnings": summary.check_warnings,
            "warnings": {
                "count": summary.warning_count,
                "components": {
                    name: {"count": len(summary.warnings.get(name, []))
                           + summary.warnings_dropped.get(name, 0),
                           "dropped": summary.warnings_dropped.get(name, 0),
                           "entries": [e.as_dict() for e in summary.warnings.get(name, [])]}
                    for name in sorted(set(summary.warnings) | set(summary.warnings_dropped))},
            },
        })
        self._write(record)

    def finish(self, summary: RunSummary) -> None:
        self._final(summary)

    def fail(self, error: Exception, summary: RunSummary) -> None:
        self._final(summary)


class Recorder:
    """Keeps every row in memory; :meth:`array` gives a numpy structured array."""

    def __init__(self) -> None:
        self.columns: list[str] = []
        self.rows: list[tuple[float, ...]] = []
        self.info: RunInfo | None = None
        self.summary: RunSummary | None = None
        self.error: Exception | None = None

    def start(self, columns: Sequence[str], info: RunInfo) -> None:
        self.columns = ["time", *columns]
        self.rows = []
        self.info = info

    @property
    def units(self) -> dict[str, str | None]:
        """Column name -> unit (None when the variable has none); ``time`` is in s."""
        units: dict[str, str | None] = {"time": "s"}
        if self.info is not None:
            units.update({c.name: c.unit for c in self.info.columns})
        return units

    def record(self, time: float, values: Sequence[float]) -> None:
        self.rows.append((time, *values))

    def finish(self, summary: RunSummary) -> None:
        self.summary = summary

    def fail(self, error: Exception, summary: RunSummary) -> None:
        self.summary, self.error = summary, error

    def array(self) -> np.ndarray:
        types = column_types(self.columns[1:], self.info.columns if self.info else ())
        dtype = [("time", np.float64),
                 *((name, numpy_dtype(t)) for name, t in zip(self.columns[1:], types,
                                                              strict=True))]
        return np.array(self.rows, dtype=dtype)


class ProgressBar:
    """A tqdm bar over simulated time, shown only on a terminal.

    tqdm is used because it handles terminal width, rate estimates and redraw
    throttling well; it stays silent when stderr is not a TTY (CI logs, pipes).
    """

    def __init__(self, stream: IO[str] | None = None, enabled: bool | None = None) -> None:
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self._bar = None
        self._last = 0.0

    def start(self, columns: Sequence[str], info: RunInfo) -> None:
        if not self.enabled:
            return
        from tqdm import tqdm

        total = info.stop_time - info.start_time
        self._bar = tqdm(total=total, file=self.stream, unit="s", unit_scale=True,
                         desc="simulating", leave=False, mininterval=0.25, delay=0.5,
                         bar_format="{desc} {percentage:3.0f}%|{bar}| {n:.3g}/{total:.3g} s "
                                    "[{elapsed}<{remaining}]")
        self._last = info.start_time

    def record(self, time: float, values: Sequence[float]) -> None:
        if self._bar is not None and time > self._last:
            self._bar.update(time - self._last)
            self._last = time

    def finish(self, summary: RunSummary) -> None:
        self._close()

    def fail(self, error: Exception, summary: RunSummary) -> None:
        self._close()

    def _close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def format_summary(summary: RunSummary) -> str:
    """The closing summary printed by the command line."""
    info = summary.info
    lines = [
        f"simulated {info.start_time:g} .. {summary.end_time:.9g} s with {info.algorithm} "
        f"({info.algorithm_origin or 'default'}), step {info.step_size:g} s "
        f"({info.step_size_origin})",
        f"{summary.steps} steps in {summary.wall_seconds:.3f} s wall time, "
        f"real-time factor {summary.real_time_factor:.3g}",
    ]
    if summary.adaptive is not None:
        stats = summary.adaptive
        used = (f", step {stats['min_step']:.3g} .. {stats['max_step']:.3g} s"
                if stats["accepted"] else "")
        lines.append(f"error control: tolerance {stats['tolerance']:g}, {stats['accepted']} "
                     f"steps accepted, {stats['rejected']} rejected{used} (limits "
                     f"{stats['min_step_limit']:g} .. {stats['max_step_limit']:g} s)")
    if summary.event_times:
        shown = ", ".join(f"{t:g}" for t in summary.event_times[:12])
        more = " ..." if len(summary.event_times) > 12 else ""
        lines.append(f"event times hit: {shown}{more}")
    shares = summary.shares()
    if shares:
        parts = ", ".join(f"{name} {100 * share:.0f}%" for name, share in
                          sorted(shares.items(), key=lambda kv: -kv[1]))
        lines.append(f"time in components: {parts}")
    by_component: dict[str, list[str]] = {}
    for value in summary.values:
        by_component.setdefault(value.component, []).append(value.text())
    for name, texts in by_component.items():
        lines.append(f"{name}: {', '.join(texts)}")
    for warning in summary.check_warnings[:WARNINGS_SHOWN]:
        lines.append(f"system check warning: {warning}")
    if len(summary.check_warnings) > WARNINGS_SHOWN:
        lines.append(f"  ... {len(summary.check_warnings) - WARNINGS_SHOWN} more system "
                     "check warnings in the run record")
    count = summary.warning_count
    if count:
        per = ", ".join(f"{name} {len(summary.warnings.get(name, [])) + dropped}"
                        for name in summary.warnings
                        for dropped in [summary.warnings_dropped.get(name, 0)])
        lines.append(f"{count} FMU warning{'s' if count != 1 else ''} ({per}); first:")
        shown = sorted(((name, e) for name, entries in summary.warnings.items()
                        for e in entries), key=lambda item: item[1].time)[:WARNINGS_SHOWN]
        for name, entry in shown:
            lines.append(f"  t = {entry.time:.9g} s {name}: [{entry.status}] {entry.message}")
        if count > len(shown):
            lines.append(f"  ... {count - len(shown)} more in the run record")
    if summary.error:
        lines.append(f"FAILED: {summary.error}")
    if summary.verdict == "failed":
        lines.append("verdict: FAILED: " + ("the run failed" if summary.error else
                                            "; ".join(summary.verdict_reasons)))
    elif summary.verdict:
        lines.append(f"verdict: {summary.verdict}" + (
            f" ({'; '.join(summary.verdict_reasons)})" if summary.verdict_reasons else ""))
    return "\n".join(lines)
