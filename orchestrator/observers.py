"""Observers of a run: CSV streaming, in-memory recording, progress bar.

Observers only watch (libcosim's rule): the master calls ``start`` once, ``record``
after initialization and after every communication step, then ``finish`` or ``fail``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import IO

import numpy as np

from .master import RunInfo, RunSummary


class CsvWriter:
    """Streams rows to a CSV file as they are computed.

    Each row is flushed, so a crash (or a failing component) loses nothing that was
    computed; the file stays a plain CSV (the failure itself goes to
    :class:`RunRecordWriter`). Values are
    written with 17 significant digits (round-trip exact). The layout follows the FMI
    cross-check convention: a header with quoted names, ``time`` first.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file: IO[str] | None = None

    def start(self, columns: Sequence[str], info: RunInfo) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("w", encoding="utf-8", newline="\n")
        self._file.write(",".join(f'"{c}"' for c in ["time", *columns]) + "\n")
        self._file.flush()

    def record(self, time: float, values: Sequence[float]) -> None:
        assert self._file is not None
        self._file.write(f"{time:.17g}," + ",".join(f"{v:.17g}" for v in values) + "\n")
        self._file.flush()

    def finish(self, summary: RunSummary) -> None:
        self._close()

    def fail(self, error: Exception, summary: RunSummary) -> None:
        self._close()

    def _close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


class RunRecordWriter:
    """Writes ``<results>.run.json``: status, error, settings and statistics of a run.

    Written at the end of every run, successful or failed, next to the CSV.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)

    @staticmethod
    def for_results(csv: Path) -> RunRecordWriter:
        return RunRecordWriter(Path(csv).with_suffix(".run.json"))

    def start(self, columns: Sequence[str], info: RunInfo) -> None:
        self.columns = list(columns)

    def record(self, time: float, values: Sequence[float]) -> None:
        pass

    def _write(self, summary: RunSummary, status: str) -> None:
        import json

        info = summary.info
        record = {
            "status": status, "error": summary.error,
            "start_time": info.start_time, "stop_time": info.stop_time,
            "end_time": summary.end_time, "step_size": info.step_size,
            "step_size_origin": info.step_size_origin, "algorithm": info.algorithm,
            "algorithm_origin": info.algorithm_origin,
            "steps": summary.steps, "wall_seconds": summary.wall_seconds,
            "real_time_factor": summary.real_time_factor, "event_times": summary.event_times,
            "component_seconds": summary.component_seconds, "columns": len(self.columns),
        }
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.path.write_text(json.dumps(record, indent=1) + "\n")

    def finish(self, summary: RunSummary) -> None:
        self._write(summary, "completed")

    def fail(self, error: Exception, summary: RunSummary) -> None:
        self._write(summary, "failed")


class Recorder:
    """Keeps every row in memory; :meth:`array` gives a numpy structured array."""

    def __init__(self) -> None:
        self.columns: list[str] = []
        self.rows: list[tuple[float, ...]] = []
        self.summary: RunSummary | None = None
        self.error: Exception | None = None

    def start(self, columns: Sequence[str], info: RunInfo) -> None:
        self.columns = ["time", *columns]
        self.rows = []

    def record(self, time: float, values: Sequence[float]) -> None:
        self.rows.append((time, *values))

    def finish(self, summary: RunSummary) -> None:
        self.summary = summary

    def fail(self, error: Exception, summary: RunSummary) -> None:
        self.summary, self.error = summary, error

    def array(self) -> np.ndarray:
        dtype = [(name, np.float64) for name in self.columns]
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
        self._start = info.start_time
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
    if summary.event_times:
        shown = ", ".join(f"{t:g}" for t in summary.event_times[:12])
        more = " ..." if len(summary.event_times) > 12 else ""
        lines.append(f"event times hit: {shown}{more}")
    shares = summary.shares()
    if shares:
        parts = ", ".join(f"{name} {100 * share:.0f}%" for name, share in
                          sorted(shares.items(), key=lambda kv: -kv[1]))
        lines.append(f"time in components: {parts}")
    if summary.error:
        lines.append(f"FAILED: {summary.error}")
    return "\n".join(lines)
