"""The Python API: run an SSP system and get its results (:func:`simulate`); check
results against a reference (:func:`orchestrator.comparison.compare`).

    import orchestrator

    result = orchestrator.simulate("system.ssp", stop_time=2.0,
                                   parameters={"gain.k": 3})
    df = result.dataframe()              # pandas, time index, columns INSTANCE.VAR
    df.attrs["units"]["integrator.x"]    # the column's unit, e.g. 'm'
    result.record["status"]              # the run record, as written to .run.json

Everything the command line does for a run is available here with the same meaning
(docs/api.md); errors are those of :mod:`orchestrator.errors`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import OrchestratorError, SimulationError, UsageError
from .scratch import temporary_folder

if TYPE_CHECKING:  # pragma: no cover
    import pandas

    from .comparison import Table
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
        """The result as a :class:`orchestrator.comparison.Table` (what ``compare`` reads)."""
        from .comparison import Table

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


def _parameter_text(name: str, value: Any) -> str:
    """A ``parameters`` value as the text ``--set`` would take."""
    from .cases import value_text

    if isinstance(value, (bool, np.bool_, int, np.integer, float, np.floating, str)):
        return value_text(value)  # the same text a sweep's case gives the value
    if isinstance(value, (Sequence, np.ndarray)) and not isinstance(value, (bytes, bytearray)):
        return " ".join(_parameter_text(name, item) for item in value)
    raise UsageError(f"parameters['{name}']: {type(value).__name__} {value!r} is not a "
                     "number, bool, string or sequence of numbers")


def _overrides(parameters: Mapping[str, Any] | None) -> tuple[tuple[str, str], ...]:
    if parameters is not None and not isinstance(parameters, Mapping):
        raise UsageError(f"parameters: {type(parameters).__name__} {parameters!r} is not a "
                         "mapping of INSTANCE.VARIABLE to value (e.g. {'gain.k': 2})")
    if not parameters:
        return ()
    pairs = []
    for name, value in parameters.items():
        if not isinstance(name, str) or "." not in name or not name.split(".", 1)[1]:
            raise UsageError(f"parameters: {name!r} is not 'INSTANCE.VARIABLE'")
        pairs.append((name, _parameter_text(name, value)))
    return tuple(pairs)


def variables_argument(variables: str | Iterable[str] | None) -> tuple[str, ...] | None:
    if variables is None:
        return None
    if isinstance(variables, str):
        variables = variables.split(",")
    chosen = tuple(v.strip() for v in variables if v.strip())
    if not chosen:
        raise UsageError("variables: no column named")
    return chosen


def path_argument(name: str, value: Any) -> Path:
    """``value`` (a ``str`` or path-like) as an absolute path, resolved while no FMU
    library is being loaded (:data:`orchestrator.slave.WORKING_FOLDER_LOCK`): fmpy
    changes the process's working folder for that moment, so a relative path resolved
    by another thread then would point into the FMU's files."""
    import os

    from .slave import absolute_path

    if isinstance(value, bytes) or not isinstance(value, (str, os.PathLike)):
        raise UsageError(f"{name}: {type(value).__name__} {value!r} is not a path")
    if not str(value):
        raise UsageError(f"{name}: an empty path")
    return absolute_path(value)


def paths_argument(name: str, values: Any) -> tuple[Path, ...]:
    """A sequence of paths (see :func:`path_argument`); one path alone is refused, since
    a string is a sequence of letters."""
    import os

    if isinstance(values, (str, bytes, os.PathLike)):
        raise UsageError(f"{name}: {values!r} is one path; give a list of paths "
                         f"({name}=[{str(values)!r}])")
    if not isinstance(values, Iterable):
        raise UsageError(f"{name}: {type(values).__name__} {values!r} is not a list of paths")
    return tuple(path_argument(f"{name}[{k}]", value) for k, value in enumerate(values))


def flag_argument(name: str, value: Any) -> bool:
    """``value`` if it is a bool (numpy's too); any other value is refused: ``"no"``
    would otherwise be true."""
    if not isinstance(value, (bool, np.bool_)):
        raise UsageError(f"{name}: {value!r} is not True or False")
    return bool(value)


def seconds_argument(name: str, values: Any) -> tuple[float, ...]:
    """A sequence of times [s], each checked by :func:`number_argument`."""
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise UsageError(f"{name}: {values!r} is not a list of numbers of seconds")
    return tuple(number_argument(f"{name}[{k}]", value)  # type: ignore[misc]
                 for k, value in enumerate(values))


def number_argument(name: str, value: float | None) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise UsageError(f"{name}: {value!r} is not a number of seconds")
    value = float(value)
    if not math.isfinite(value):
        raise UsageError(f"{name}: {value!r} is not finite")
    return value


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


def _report_argument(report: Any) -> Path | None:
    """``report``: None, or the path of an HTML report, checked before anything runs."""
    if report is None:
        return None
    from .reports import check_report_path

    return check_report_path(path_argument("report", report), "report")


def _conditions_argument(fail_if: Any) -> tuple[str, ...]:
    """``fail_if``: one condition or a sequence of them, each text."""
    items = [fail_if] if isinstance(fail_if, str) else fail_if
    if not isinstance(items, Sequence) or not all(isinstance(c, str) for c in items):
        raise UsageError(f"fail_if: {fail_if!r} is not a condition or a list of them "
                         "(text, such as 'max(x.y) > 1')")
    return tuple(items)


def simulate(path: Path | str, *, stop_time: float | None = None,
             step_size: float | None = None, algorithm: str | None = None,
             parameters: Mapping[str, Any] | None = None,
             parameter_sets: Sequence[Path | str] = (),
             variables: str | Sequence[str] | None = None,
             event_times: Sequence[float] = (),
             output: Path | str | None = None, strict: bool = False,
             tolerance: float | None = None, min_step: float | None = None,
             max_step: float | None = None,
             fail_if: Sequence[str] | str = (),
             report: Path | str | None = None) -> SimulationResult:
    """Run an SSP system and return its results.

    Parameters
    ----------
    path : Path or str
        ``.ssp`` archive, unpacked SSP folder or ``.ssd`` file. An archive that
        :func:`orchestrator.artifacts.ensure_built` knows how to build from sources is
        built (or rebuilt) first when needed.
    stop_time, step_size : float, optional
        [s]; default: the SSD's ``DefaultExperiment`` stop time and step annotation
        (else 1 ms).
    algorithm : {"gauss-seidel", "jacobi"}, optional
        Default: the SSD's annotation, else Gauss-Seidel.
    parameters : mapping, optional
        ``{"INSTANCE.VAR": value}``, applied last like ``--set``; values are numbers,
        bools, strings, or sequences of numbers (written space-separated, e.g. a
        via-point table ``[0, 1, 5, 10]``).
    parameter_sets : sequence of path
        System-level ``.ssv`` files (names ``INSTANCE.VAR``), applied in order before
        ``parameters``.
    variables : str or sequence of str, optional
        Result columns, names or patterns (``"integrator.*"``); default every output.
    event_times : sequence of float
        Extra communication points [s].
    output : Path or str, optional
        Also write the CSV and its ``.run.json`` run record there.
    strict : bool
        Any FMU warning fails the run: :class:`SimulationError` is raised after the
        run completed (its ``result`` holds every row).
    tolerance : float, optional
        Error-controlled variable step with rollback (``--tolerance``): TOL in [1e-12, 1),
        relative and, times each coupling input's nominal value, absolute;
        ``step_size`` is then the first step tried. Every FMU must declare
        ``canGetAndSetFMUstate``. See docs/orchestrator.md.
    min_step, max_step : float, optional
        Step limits [s] with ``tolerance`` (default: initial step / 1000 and
        (stop - start) / 10); an estimate above TOL at ``min_step`` fails the run.
    fail_if : sequence of str
        Conditions (docs/metrics.md, "User verdicts") that make the verdict ``failed``
        when they hold on the run, e.g. ``"max(abs(drive.U)) >= 24[V]"``;
        the result's ``verdict`` and ``summary.verdict_reasons`` say which held.
    report : Path or str, optional
        Also write the run's interactive HTML report there (``--report``,
        docs/reports.md), for a failed run too (the rows computed so far).

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        Invalid files, parameters or settings (exit code 2 on the command line),
        including an FMU rejecting its values at initialization.
    SimulationError
        A component failed, an output became NaN/inf, or (``strict``) an FMU warned.
        The exception's ``result`` attribute is the :class:`SimulationResult` of the
        rows computed up to the failure (``None`` if no row was computed).
    """
    from .artifacts import ensure_built
    from .observers import CsvWriter, Recorder, RunRecordWriter
    from .run import RunSettings
    from .run import simulate as run_system

    # Every path absolute first: another thread may be loading an FMU (see
    # path_argument), and the run itself must not depend on the working folder.
    path = path_argument("path", path)
    output_path = path_argument("output", output) if output is not None else None
    report_path = _report_argument(report)
    seconds = number_argument
    settings = RunSettings(
        stop_time=seconds("stop_time", stop_time), step_size=seconds("step_size", step_size),
        algorithm=algorithm, overrides=_overrides(parameters),
        parameter_sets=paths_argument("parameter_sets", parameter_sets),
        variables=variables_argument(variables),
        event_times=seconds_argument("event_times", event_times),
        strict=flag_argument("strict", strict), tolerance=seconds("tolerance", tolerance),
        min_step=seconds("min_step", min_step), max_step=seconds("max_step", max_step),
        fail_if=_conditions_argument(fail_if))
    if algorithm is not None and not isinstance(algorithm, str):
        raise UsageError(f"algorithm: {algorithm!r} is not 'gauss-seidel' or 'jacobi'")
    ensure_built(path)  # raises BuildFailedError (an InputError) if its sources do not build
    recorder = Recorder()
    with contextlib.ExitStack() as stack:
        if output_path is not None:  # the command line's rules for -o: checked and locked
            from .outputs import OutputLock, check_outputs, input_files

            check_outputs([("output", output_path),
                           ("run record", RunRecordWriter.for_results(output_path).path),
                           *([("report", report_path)] if report_path else [])],
                          input_files(path, settings.parameter_sets))
            stack.enter_context(OutputLock(output_path))
        elif report_path is not None:  # never over an input of the run
            from .outputs import check_outputs, input_files

            check_outputs([("report", report_path)], input_files(path, settings.parameter_sets))
        tmp = stack.enter_context(temporary_folder("orchestrate_api_"))  # marked, reaped
        if output_path is not None:
            writer = RunRecordWriter.for_results(output_path)
            observers: list[Any] = [CsvWriter(output_path), writer, recorder]
        else:
            writer = RunRecordWriter(Path(tmp) / "run.json")
            observers = [writer, recorder]
        try:
            run_system(path, settings, observers)
        except OrchestratorError as err:
            partial = None
            if recorder.summary is not None and recorder.rows:
                partial = result_from(recorder, read_record(writer.path), output_path)
            err.result = partial  # type: ignore[attr-defined]
            if partial is not None and report_path is not None:
                partial.save_report(report_path)
            raise
        result = result_from(recorder, read_record(writer.path), output_path)
    if report_path is not None:
        result.save_report(report_path)
    if strict and result.verdict == "failed":
        first = min(((name, entry) for name, entries in result.summary.warnings.items()
                     for entry in entries), key=lambda item: item[1].time, default=None)
        checks = list(getattr(result.summary, "check_warnings", []) or [])
        if first is not None:
            component, time, detail = first[0], first[1].time, first[1].message
        else:  # only warnings of the system check (units, ranges): no component to name
            component, time, detail = "(system)", result.time[0], checks[0] if checks else ""
        detail = f"; first warning: {detail}" if detail else ""
        error = SimulationError(component, time,
                                "; ".join(result.summary.verdict_reasons) + detail)
        error.result = result  # type: ignore[attr-defined]
        raise error
    return result
