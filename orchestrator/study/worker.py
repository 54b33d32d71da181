"""The worker side of a sweep: one case on a dask worker, with the system kept loaded.

A worker receives the system as bytes in a dask worker plugin (:class:`SystemPlugin`:
the scheduler hands it to every worker, one that joins later or is restarted after a
crash included) and keeps, for every case of the sweep it runs:

* the unpacked archive (SSD, parameter sets, FMU files) and the parsed SSD;
* one extracted folder per FMU file (its library loaded once);
* one FMU instance per component, reset with ``fmi2Reset`` between cases.

Each case then runs what :func:`orchestrator.run.run_ssp` runs (the same assembly of
the system with the case's values, so a bad value is refused by the same checks; the
same :class:`~orchestrator.master.Master`, policies and observers), except that its
instances come from the previous case through ``fmi2Terminate`` + ``fmi2Reset`` rather
than ``fmi2Instantiate``. Why (memory that stays flat, cost) and the evidence that a
reset instance gives bit-identical results are in docs/sweeps.md.

Each case's row also holds the values its FMUs declare for the run summary, one column
each (:class:`SummaryColumn`), as the master reduced them at every communication point.

A case that fails in any way frees the instances (none is reset after an error); after
``fmi2Fatal`` the instances sharing the failed library are abandoned and their FMU is
extracted again, to a new folder, for the next case (no call is ever made to a library
that reported fmi2Fatal).
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import math
import os
import shutil
import sys
import threading
import time
import weakref
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from distributed.diagnostics.plugin import WorkerPlugin

from ..diagnostics import WarningLog
from ..errors import OrchestratorError, StepTimeoutError, one_line
from ..run import close_all
from ..slave import FmuSlave

KEPT_SYSTEMS = 4
"""Systems a long-lived worker keeps unpacked (one per sweep it served, oldest dropped)."""


class SystemPlugin(WorkerPlugin):
    """A dask worker plugin carrying a sweep's system (``data``: the archive's bytes) to
    every worker of the cluster, registered by the client for the sweep's duration
    under a name of its own (two sweeps of one system on one cluster do not share it)."""

    def __init__(self, name: str, digest: str, data: bytes) -> None:
        self.name = name
        self.digest = digest
        self.data = data

    def setup(self, worker: Any) -> None:
        # The bytes came with the plugin; unpacked on the first case that needs them. A
        # worker that replaces one killed mid-case removes the folders it left (and any
        # other orchestrate process's whose owner ended), before it makes its own.
        from ..scratch import reap_at_start

        reap_at_start()

    def teardown(self, worker: Any) -> None:
        release_kept(self.digest)


def system_bytes(spec: SweepSpec) -> bytes:
    """The system of ``spec`` on this worker (from its plugin)."""
    from distributed import get_worker

    plugin = get_worker().plugins.get(spec.plugin)
    if plugin is None:
        raise RuntimeError(f"this worker has no system plugin for {spec.name}")
    return plugin.data


@dataclass(frozen=True)
class SweepSpec:
    """Everything a worker needs besides the system's bytes and the case's values."""

    name: str  # file name of the system as shipped (an .ssp archive)
    digest: str  # SHA-256 of those bytes: the workers' cache key
    parameter_sets: tuple[tuple[str, bytes], ...]  # (original path, bytes), in order
    stop_time: float | None
    step_size: float | None
    algorithm: str | None
    event_times: tuple[float, ...]
    strict: bool
    variables: tuple[str, ...] | None  # result columns to record (None: every output)
    metrics: tuple[Any, ...]  # orchestrator.study.metrics.Metric
    keep: tuple[str, ...] | None  # columns to send back as time series (None: none)
    step_timeout: float | None
    input_record: dict[str, Any]  # the run record's "input" of the client
    reuse: bool = True  # False: a fresh fmi2Instantiate per case (for comparison)
    plugin: str = ""  # name of the worker plugin that carries the system's bytes
    fail_if: tuple[Any, ...] = ()  # user verdicts (orchestrator.study.metrics conditions)
    summary: tuple[str, ...] = ()  # the table's columns of FMU-declared summary values


# -- the values the FMUs declare for the run summary, as columns of the table ----------
# Both sides use these: the client names and types the columns, the worker fills them.

@dataclass(frozen=True)
class SummaryColumn:
    """A run-summary value an FMU declares (:mod:`orchestrator.diagnostics`), as a column
    of the sweep's table.

    Attributes
    ----------
    name : str
        :func:`summary_column_name`: ``INSTANCE.VARIABLE`` for the value at the end of
        the run (``final``), ``max(INSTANCE.VARIABLE)``, ``min(...)`` or ``any(...)``
        for the other reductions.
    component, variable, reduce : str
        The declaration.
    kind : {"Real", "Integer", "Boolean", "String"}
        The column's type: the variable's (an Enumeration is its number), Boolean for
        ``any``.
    unit : str or None
        The variable's unit; None for ``any`` (a truth value).
    label : str
        The FMU's label of the value (the run summary's).
    """

    name: str
    component: str
    variable: str
    reduce: str
    kind: str
    unit: str | None
    label: str


def summary_column_name(component: str, variable: str, reduce: str) -> str:
    """The column of a declared summary value: ``gain.y`` (final), ``max(gain.y)``."""
    column = f"{component}.{variable}"
    return column if reduce == "final" else f"{reduce}({column})"


def summary_columns(system: Any) -> list[SummaryColumn]:
    """The summary columns of an assembled system, in the run summary's order.

    Raises
    ------
    InputError
        A declaration names no numeric output (:func:`orchestrator.run.summary_values`).
    """
    from ..run import summary_values

    found = []
    for value in summary_values(system):
        var_type = system.components[value.component].variables[value.variable].type
        kind = "Boolean" if value.reduce == "any" else (
            "Integer" if var_type == "Enumeration" else var_type)
        found.append(SummaryColumn(
            summary_column_name(value.component, value.variable, value.reduce),
            value.component, value.variable, value.reduce, kind,
            None if value.reduce == "any" else value.unit, value.label))
    return found


def summary_row(values: Any) -> dict[str, Any]:
    """Column -> reduced value of a run's summary values (``RunSummary.values``, or the
    ``summary_values`` dicts of a run record); None where the run reached no
    communication point."""
    row = {}
    for value in values:
        item = value if isinstance(value, dict) else value.as_dict()
        row[summary_column_name(item["component"], item["variable"], item["reduce"])] = \
            item.get("value")
    return row


def recorded_summary(folder: Path, record: Any, names: Sequence[str]) -> dict[str, Any]:
    """The summary values ``names`` of a finished case from its run record
    (``record``: its path relative to the sweep's ``folder``); None for each that the
    record does not hold (no record, an unreadable one, a value it does not list)."""
    import json

    values: dict[str, Any] = {}
    if isinstance(record, str) and record:
        try:
            data = json.loads((folder / record).read_text(encoding="utf-8"))
            values = summary_row(data.get("summary_values") or [])
        except (OSError, ValueError, AttributeError, KeyError, TypeError):
            values = {}
    return {name: values.get(name) for name in names}


def typed_summary(column: Any, kind: str) -> Any:
    """A summary column of the table (a pandas Series) in its type: float (NaN where
    missing), nullable Int64 or boolean (NA), or text (None)."""
    import pandas as pd

    missing = column.isna()
    if kind == "Real":
        return pd.to_numeric(column, errors="coerce").astype(float)
    if kind == "Integer":
        return pd.to_numeric(column, errors="coerce").astype("Int64")
    if kind == "Boolean":
        values = [pd.NA if gone else bool(v) for v, gone in zip(column, missing, strict=True)]
        return pd.Series(pd.array(values, dtype="boolean"), index=column.index)
    return pd.Series([None if gone else str(v) for v, gone in zip(column, missing,
                                                                  strict=True)],
                     index=column.index, dtype=object)


class _ReusedSlave(FmuSlave):
    """An FmuSlave that outlives its case: :meth:`renew` prepares it for the next one,
    and :meth:`instantiate` then resets the instance instead of creating another."""

    def renew(self, component: Any) -> None:
        """Forget the previous case (its log, timings, state flags)."""
        self.component = component
        self.time = 0.0
        self.seconds = 0.0
        self.messages = []
        self.log = WarningLog()
        self.initialized = False

    def instantiate(self, start_time: float, stop_time: float) -> None:
        if not self.instantiated:
            super().instantiate(start_time, stop_time)
            return
        self.time = start_time
        with self._guard("fmi2Reset"):
            self.fmu.reset()
        with self._guard("fmi2SetupExperiment"):
            self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)

    def end_case(self) -> None:
        """fmi2Terminate after a successful case; the instance is kept for a reset."""
        if self.initialized:
            self.fmu.terminate()
        self.initialized = False


class _KeptSystem:
    """A system unpacked in a worker, with its FMUs extracted and instances kept."""

    def __init__(self, data: bytes, spec: SweepSpec) -> None:
        from ..ssp.archive import extract_ssp, private_tempdir
        from ..ssp.reader import open_ssp

        self.folder = private_tempdir("orchestrate_sweep_")
        self.digest = spec.digest
        self.lock = threading.Lock()  # one case at a time uses the instances
        archive = self.folder / spec.name
        archive.write_bytes(data)
        self.ssd = extract_ssp(archive, self.folder / "ssp")
        archive.unlink()
        self.parameter_sets = []
        self.originals: dict[str, str] = {}  # worker path -> the client's path
        for k, (original, payload) in enumerate(spec.parameter_sets):
            target = self.folder / "sets" / str(k) / Path(original).name  # named as given
            target.parent.mkdir(parents=True)
            target.write_bytes(payload)
            self.parameter_sets.append(target)
            self.originals[str(target.resolve())] = original
        # Parsed once; the folder is this object's, so the description stays valid
        # after the context (which must end in the task's own context) is left.
        with open_ssp(self.ssd) as desc:
            self.desc = desc
        self.extracted: dict[Path, Path] = {}  # FMU file -> its extracted folder
        self.slaves: dict[str, _ReusedSlave] = {}
        self._layout: dict[str, Any] = {}  # instance -> (read, write) its slave was made for
        self._extractions = 0
        self.renewed = 0  # instances taken from the previous case, in the current case
        # Removed at the worker's exit too (a worker of an external cluster is ended by
        # its owner, after the sweep).
        self._finalizer = weakref.finalize(self, shutil.rmtree, str(self.folder), True)

    def folder_of(self, fmu: Path) -> Path:
        from ..ssp.archive import extract_fmu

        found = self.extracted.get(fmu)
        if found is None:
            self._extractions += 1
            found = self.folder / "fmus" / f"{self._extractions}_{fmu.stem}"
            extract_fmu(fmu, found)
            self.extracted[fmu] = found
        return found

    def slave(self, component: Any, read: dict, write: dict) -> _ReusedSlave:
        """The kept instance of ``component`` (a new one if none fits)."""
        name = component.name
        layout = (component.fmu, {t: list(v) for t, v in read.items() if v},
                  {t: list(v) for t, v in write.items() if v})
        slave = self.slaves.get(name)
        if slave is not None and self._layout.get(name) == layout and not slave.fatal:
            slave.renew(component)
            self.renewed += 1
            return slave
        if slave is not None:
            slave.close()
        slave = _ReusedSlave(component, self.folder_of(component.fmu), read, write)
        self.slaves[name], self._layout[name] = slave, layout
        return slave

    def end_case(self, failed: bool) -> None:
        """Terminate and keep every instance after a successful case; after a failure
        free them all (after fmi2Fatal: abandon those sharing the failed library, whose
        FMU is extracted anew for the next case)."""
        if not failed:
            try:
                for slave in self.slaves.values():
                    slave.end_case()
                return
            except Exception:  # fmi2Terminate refused: start the next case afresh
                pass
        fatal = {s.unzip_dir for s in self.slaves.values() if s.fatal}
        for slave in self.slaves.values():
            slave.close(abandon=slave.unzip_dir in fatal)
        self.slaves.clear()
        self._layout.clear()
        for fmu, folder in list(self.extracted.items()):
            if folder in fatal:
                del self.extracted[fmu]  # its library stays loaded: never called again

    def remove(self) -> None:
        for slave in self.slaves.values():
            slave.close(abandon=slave.fatal)
        self.slaves.clear()
        self._finalizer()


_KEPT: dict[str, _KeptSystem] = {}
_KEPT_LOCK = threading.Lock()


def kept_system(data: bytes, spec: SweepSpec) -> _KeptSystem:
    """The worker's copy of the system (unpacked on its first case, then kept)."""
    key = hashlib.sha256(spec.digest.encode())  # the system and its parameter sets
    for original, payload in spec.parameter_sets:
        # The client's path too: the kept copy is named after it and the run records
        # name it (equal bytes at another path are another sweep's file).
        key.update(hashlib.sha256(original.encode()).digest())
        key.update(hashlib.sha256(payload).digest())
    with _KEPT_LOCK:
        found = _KEPT.get(key.hexdigest())
        if found is None:
            if len(_KEPT) >= KEPT_SYSTEMS:
                _KEPT.pop(next(iter(_KEPT))).remove()
            found = _KEPT[key.hexdigest()] = _KeptSystem(data, spec)
        return found


def release_kept(digest: str) -> None:
    """Free the kept systems of ``digest`` that no case is using (a case still running
    after its sweep was cancelled keeps its system; it is released with the worker)."""
    with _KEPT_LOCK:
        for key, kept in list(_KEPT.items()):
            if kept.digest == digest and kept.lock.acquire(blocking=False):
                try:
                    kept.remove()
                    del _KEPT[key]
                finally:
                    kept.lock.release()


class _KeptSlaves:
    """The slave source of a case on a worker (see :class:`orchestrator.run.SlaveSource`):
    the kept instances, reset from the previous case (``reuse``), or new instances of
    the kept extracted FMUs, freed after the case."""

    def __init__(self, kept: _KeptSystem, reuse: bool) -> None:
        self.kept = kept
        self.reuse = reuse

    @contextlib.contextmanager
    def session(self, system: Any) -> Iterator[None]:
        self.kept.renewed = 0
        yield  # the FMUs stay extracted for the worker's next case

    def slave(self, component: Any, read: dict, write: dict) -> FmuSlave:
        if self.reuse:
            return self.kept.slave(component, read, write)
        return FmuSlave(component, self.kept.folder_of(component.fmu), read, write)

    def release(self, slaves: dict[str, FmuSlave], failed: bool) -> None:
        if self.reuse:
            self.kept.end_case(failed)
        else:
            close_all(slaves)


def simulate_kept(kept: _KeptSystem, settings: Any, observers: list[Any],
                  reuse: bool = True) -> Any:
    """:func:`orchestrator.run.run_ssp` on the kept system: the same run, with the kept
    instances (``reuse``) or fresh ones from the kept extracted FMUs."""
    from ..run import run_system

    return run_system(kept.desc, settings, observers, kept.ssd.parent,
                      _KeptSlaves(kept, reuse))  # type: ignore[arg-type]


class _StepTimeout(BaseException):  # noqa: N818 - raised into the case's thread
    """Raised asynchronously into a case that exceeded ``step_timeout``."""


class _CallWatchdog(threading.Thread):
    """``--step-timeout`` on a worker: the case runs in a worker thread, where the
    command line's watchdog (signal based, main thread only) cannot act. This thread
    samples which FMI call the case's thread is in and, once one lasts longer than the
    limit, raises :class:`_StepTimeout` in that thread (at its next Python bytecode: a
    pythonfmu FMU's own code is Python, so a looping or sleeping slave is reached; a
    call hung in native code keeps its worker until it returns)."""

    def __init__(self, limit: float, target: int) -> None:
        super().__init__(name="orchestrate-sweep-watchdog", daemon=True)
        self.limit = limit
        self.target = target
        self.stopping = threading.Event()
        self.fired: tuple[str, float, str] | None = None

    def run(self) -> None:
        from ..interrupts import slave_call_on

        poll = max(min(self.limit / 4, 0.5), 0.01)
        current, since = None, time.monotonic()
        while not self.stopping.wait(poll):
            call = slave_call_on(sys._current_frames().get(self.target))
            now = time.monotonic()
            if call is None or current is None or call[0] is not current[0]:
                current, since = call, now
                continue
            if now - since > self.limit:
                _, slave, name = call
                self.fired = (slave.name, slave.time, name)
                ctypes.pythonapi.PyThreadState_SetAsyncExc(
                    ctypes.c_ulong(self.target), ctypes.py_object(_StepTimeout))
                return


def _timeout_message(fired: tuple[str, float, str], limit: float) -> str:
    component, at, call = fired
    return str(StepTimeoutError(component, at, f"{call} did not return within "
                                               f"--step-timeout {limit:g} s"))


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


def run_case(spec: SweepSpec, identifier: str, overrides: tuple[tuple[str, str], ...],
             data: bytes | None = None) -> dict[str, Any]:
    """Run one case on a worker; never raises for a failing case. ``data`` (the system's
    bytes) defaults to the worker's :class:`SystemPlugin`.

    Returns
    -------
    dict
        ``row`` (status, verdict, error, warnings, metrics, timings), ``units`` of the
        metrics and kept columns, ``record`` (the run record) and ``results`` (column ->
        array, with ``time``; only with ``spec.keep``).
    """
    from ..master import utc_now
    from ..observers import Recorder, RunRecordWriter
    from ..result import result_from
    from ..settings import RunSettings
    from .metrics import evaluate

    started, started_at = time.perf_counter(), utc_now()
    kept = kept_system(system_bytes(spec) if data is None else data, spec)
    settings = RunSettings(stop_time=spec.stop_time, step_size=spec.step_size,
                           algorithm=spec.algorithm, overrides=overrides,
                           parameter_sets=tuple(kept.parameter_sets),
                           variables=spec.variables, event_times=spec.event_times,
                           strict=spec.strict, fail_if=spec.fail_if,
                           fail_if_metrics=spec.metrics)
    recorder, writer = Recorder(), RunRecordWriter(None)  # the record in memory
    error: str | None = None
    with kept.lock:
        watchdog = None
        if spec.step_timeout is not None:
            watchdog = _CallWatchdog(spec.step_timeout, threading.get_ident())
            watchdog.start()
        try:
            try:
                simulate_kept(kept, settings, [writer, recorder],
                              spec.reuse)
            finally:
                if watchdog is not None:
                    watchdog.stopping.set()
                    watchdog.join()
        except _StepTimeout:
            error = _timeout_message(watchdog.fired, spec.step_timeout)  # type: ignore[union-attr,arg-type]
        except OrchestratorError as err:
            error = str(err)
            if watchdog is not None and watchdog.fired is not None:
                error = _timeout_message(watchdog.fired, spec.step_timeout)  # type: ignore[arg-type]
        except Exception as err:  # an unexpected failure still becomes this case's row
            error = one_line(f"{type(err).__name__}: {err}")
    record = writer.value
    _client_paths(record, kept)
    outcome = _outcome(spec, identifier, overrides, recorder, record, error, started,
                       started_at, result_from, evaluate)
    # How this case's instances were made: reset from the worker's previous case, or new.
    outcome["record"]["sweep"]["instances_reset"] = kept.renewed
    return outcome


def _client_paths(record: dict[str, Any], kept: _KeptSystem) -> None:
    """The record's file paths as the client knows them: members of the system (relative
    to its root) and the ``--parameter-set`` files' own paths, not the worker's copies."""
    root = kept.ssd.parent.resolve()
    for entry in [*record.get("files", []), *record.get("fmus", [])]:
        path = entry.get("path")
        if not isinstance(path, str):
            continue
        if path in kept.originals:
            entry["path"] = kept.originals[path]
        elif Path(path).is_relative_to(root):
            entry["path"] = Path(path).relative_to(root).as_posix()


def _outcome(spec: SweepSpec, identifier: str, overrides: tuple[tuple[str, str], ...],
             recorder: Any, record: dict[str, Any], error: str | None, started: float,
             started_at: str, to_result: Any, evaluate: Any) -> dict[str, Any]:
    """The case's row, units, record and kept results."""
    summary = recorder.summary
    row: dict[str, Any] = {"case_id": identifier}
    units: dict[str, str | None] = {}
    results = None
    notes: list[str] = []
    if summary is not None and recorder.rows:
        result = to_result(recorder, record, None)
        if spec.metrics:
            columns = {name: result[name] for name in result.columns
                       if name not in result.text}
            try:
                values = evaluate(spec.metrics, result.time, columns, result.units,
                                  problems=notes)
            except OrchestratorError as err:
                values = {}
                error = error or str(err)
            for name, (value, unit) in values.items():
                row[name] = value
                units[name] = unit
        if spec.keep is not None:
            results = {"time": result.time,
                       **{name: result[name] for name in spec.keep if name in result.columns}}
            units.update({name: result.units.get(name) for name in results})
    for metric in spec.metrics:
        row.setdefault(metric.name, math.nan)
    if summary is not None:  # what the master reduced at every communication point
        row.update(summary_row(summary.values))
    for name in spec.summary:
        row.setdefault(name, None)
    if summary is None:  # refused before the master started (e.g. an FMU failed to load)
        status, verdict, reasons, warnings, first = "failed", "failed", [], 0, ""
        end_time, steps, run_seconds = math.nan, 0, math.nan
    else:
        status, verdict, reasons = summary.status, summary.verdict, summary.verdict_reasons
        if error is not None:  # a run that completed but whose metrics could not be
            status = verdict = "failed"  # computed: no row reads "failed" and "passed"
        warnings = summary.warning_count + len(summary.check_warnings)
        entries = sorted(((name, e) for name, items in summary.warnings.items()
                          for e in items), key=lambda item: item[1].time)
        first = (f"t = {entries[0][1].time:.9g} s {entries[0][0]}: {entries[0][1].message}"
                 if entries else (summary.check_warnings[0] if summary.check_warnings else ""))
        end_time, steps, run_seconds = summary.end_time, summary.steps, summary.wall_seconds
    row.update({"status": status, "verdict": verdict or "failed",
                "verdict_reasons": "; ".join([*reasons, *notes]), "error": error or "",
                "warnings": int(warnings), "first_warning": one_line(first),
                "end_time": float(end_time), "steps": int(steps), "started_at": started_at,
                "wall_seconds": time.perf_counter() - started,
                "run_seconds": float(run_seconds), "worker": _worker_address()})
    if not record:  # nothing was run: a record that says why
        record = {"schema": 1, "status": "failed", "error": error}
    record.update(spec.input_record)
    if error and not record.get("error"):
        record["error"], record["status"] = error, "failed"
    if record.get("status") == "failed" and "verdict" in record:
        record["verdict"] = "failed"  # as the row: a failed case has no other verdict
    record["sweep"] = {"case_id": identifier, "worker": row["worker"],
                       "overrides": [list(p) for p in overrides],
                       "metrics": {m.name: row[m.name] for m in spec.metrics},
                       "metric_notes": notes}
    return {"row": row, "units": units, "record": record, "results": results}
