"""The Python API: run an SSP system and get its results (:func:`simulate`); check
results against a reference (:func:`orchestrator.check.compare.compare`).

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
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import OrchestratorError, SimulationError, UsageError
from .result import SimulationResult, result_from
from .settings import (
    conditions_argument,
    flag_argument,
    number_argument,
    parameter_overrides,
    path_argument,
    paths_argument,
    seconds_argument,
    variables_argument,
)

if TYPE_CHECKING:  # pragma: no cover

    pass


def _report_argument(report: Any) -> Path | None:
    """``report``: None, or the path of an HTML report, checked before anything runs."""
    if report is None:
        return None
    from .reports import check_report_path

    return check_report_path(path_argument("report", report), "report")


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
    from .run import run_ssp
    from .settings import RunSettings

    # Every path absolute first: another thread may be loading an FMU (see
    # path_argument), and the run itself must not depend on the working folder.
    path = path_argument("path", path)
    output_path = path_argument("output", output) if output is not None else None
    report_path = _report_argument(report)
    seconds = number_argument
    settings = RunSettings(
        stop_time=seconds("stop_time", stop_time), step_size=seconds("step_size", step_size),
        algorithm=algorithm, overrides=parameter_overrides(parameters),
        parameter_sets=paths_argument("parameter_sets", parameter_sets),
        variables=variables_argument(variables),
        event_times=seconds_argument("event_times", event_times),
        strict=flag_argument("strict", strict), tolerance=seconds("tolerance", tolerance),
        min_step=seconds("min_step", min_step), max_step=seconds("max_step", max_step),
        fail_if=conditions_argument(fail_if))
    if algorithm is not None and not isinstance(algorithm, str):
        raise UsageError(f"algorithm: {algorithm!r} is not 'gauss-seidel' or 'jacobi'")
    ensure_built(path)  # raises BuildFailedError (an InputError) if its sources do not build
    recorder = Recorder()
    with contextlib.ExitStack() as stack:
        if output_path is not None:  # the command line's rules for -o: checked and locked
            from .result_files import OutputLock, check_outputs, input_files

            check_outputs([("output", output_path),
                           ("run record", RunRecordWriter.for_results(output_path).path),
                           *([("report", report_path)] if report_path else [])],
                          input_files(path, settings.parameter_sets))
            stack.enter_context(OutputLock(output_path))
        elif report_path is not None:  # never over an input of the run
            from .result_files import check_outputs, input_files

            check_outputs([("report", report_path)], input_files(path, settings.parameter_sets))
        if output_path is not None:
            writer = RunRecordWriter.for_results(output_path)
            observers: list[Any] = [CsvWriter(output_path), writer, recorder]
        else:  # the record in memory only
            writer = RunRecordWriter(None)
            observers = [writer, recorder]
        try:
            run_ssp(path, settings, observers)
        except OrchestratorError as err:
            partial = None
            if recorder.summary is not None and recorder.rows:
                partial = result_from(recorder, writer.value, output_path)
            err.result = partial  # type: ignore[attr-defined]
            if partial is not None and report_path is not None:
                partial.save_report(report_path)
            raise
        result = result_from(recorder, writer.value, output_path)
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
