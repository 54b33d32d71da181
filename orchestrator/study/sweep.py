"""Sweeps: many runs of one SSP system on dask.distributed, one tidy table of results.

    import orchestrator

    table = orchestrator.sweep("system.ssp", grid={"gain.k": [1, 2, 3]},
                               metrics=["peak=max(integrator.x)"], stop_time=2.0,
                               output_dir="study")
    table["peak"], table.attrs["units"]["peak"]

:func:`sweep` (and ``orchestrate sweep``) builds the cases (:mod:`orchestrator.study.cases`),
checks every value as ``--set`` would and every metric against the system before
anything runs, then hands the cases to a dask cluster: a ``LocalCluster`` of worker
processes (one thread each) started for the sweep, or an existing scheduler. The
system travels to the workers as bytes (the archive, or the SSP folder packed as one),
so no shared file system is needed; each worker unpacks it once and keeps it for every
case it runs. Each case is then the same run as ``orchestrate``/``simulate`` performs
(the steps of :func:`orchestrator.run.run_ssp`, on instances kept from the worker's
previous case and reset: :mod:`orchestrator.study.worker`): its metrics are computed
on the worker from the in-memory result and only a small row travels back, with the
run record and, with ``keep_results``, the chosen columns. The client writes, as cases finish:

* ``DIR/cases.parquet`` and ``DIR/cases.csv``: one row per case (rewritten atomically,
  so an interrupted sweep keeps every finished case), units in the Parquet metadata,
  in ``df.attrs["units"]`` and in ``DIR/cases.units.json``;
* ``DIR/runs/<case_id>.run.json``: each case's run record (the schema of a run's
  ``.run.json``, with a ``sweep`` entry);
* ``DIR/results/<case_id>.parquet`` with ``keep_results``: the case's time series;
* ``DIR/sweep.json``: what the sweep was (input, common settings, metrics).

A row holds the case's values, its metrics (the user's; without any, the default set
of the product whose archive is swept, :func:`orchestrator.plugins.product_default_metrics`),
a column per run-summary value the FMUs declare (:mod:`orchestrator.study.worker`), its
status, verdict and timings.

Why instances are reset rather than instantiated again, and the evidence that a reset
instance gives bit-identical results, are in docs/sweeps.md.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import UsageError, one_line
from ..interrupts import DEFAULT_STEP_TIMEOUT, step_timeout_argument
from ..scratch import dask_scratch
from .cases import MAX_CASES, Case, build_cases, case_id, check_cases
from .cluster import (
    Progress,
    dask_client,
    refuse_worker_import,
    stop_on_signals,
)
from .inputs import (
    as_overrides,
    case_labels,
    case_source,
    derive_texts,
    distribution_specs,
    fail_conditions,
    given_metrics,
    grid_specs,
    label_kinds,
    packed_system,
    parameter_kinds,
    recorded_variables,
)
from .table import (
    CSV_TABLE,
    MANIFEST,
    RESULTS,
    RUNS,
    TABLE,
    UNITS_FILE,
    CaseTable,
    read_results,
    read_sweep_table,
    typed_value,
    write_json,
    write_results,
)
from .worker import (
    SweepSpec,
    SystemPlugin,
    recorded_summary,
    run_case,
    summary_columns,
)

if TYPE_CHECKING:  # pragma: no cover
    import pandas


IN_FLIGHT_PER_WORKER = 2
"""Cases submitted ahead per worker: enough to keep each busy, few to cancel on Ctrl-C."""


def sweep(path: Path | str, cases: Any = None, *,
          grid: Mapping[str, Any] | Sequence[str] | None = None,
          sample: int | None = None,
          distributions: Mapping[str, str] | Sequence[str] | None = None,
          lhs: bool = False, seed: int | None = None,
          metrics: Sequence[Any] = (), metric_files: Sequence[Path | str] = (),
          parameters: Mapping[str, Any] | Sequence[tuple[str, Any]] | None = None,
          parameter_sets: Sequence[Path | str] = (),
          stop_time: float | None = None, step_size: float | None = None,
          algorithm: str | None = None, event_times: Sequence[float] = (),
          strict: bool = False, step_timeout: float | None = DEFAULT_STEP_TIMEOUT,
          workers: int | None = None, scheduler: str | None = None,
          output_dir: Path | str | None = None, resume: bool = False,
          keep_results: bool = False, variables: str | Sequence[str] | None = None,
          progress: bool | None = None,
          on_case: Any = None, reuse: bool = True,
          max_cases: int = MAX_CASES, dry_run: bool = False,
          derive: Mapping[str, str] | Sequence[str] = (),
          fail_if: Sequence[str] = (), default_metrics: bool = True,
          report: Path | str | bool | None = None) -> pandas.DataFrame:
    """Run one SSP system over many cases on dask.distributed; one row per case.

    Parameters
    ----------
    path : Path or str
        ``.ssp`` archive, SSP folder or ``.ssd`` file (built first when
        :func:`orchestrator.artifacts.ensure_built` knows how).
    cases : path, list of dict or DataFrame, optional
        A case file (CSV, header of ``INSTANCE.VARIABLE`` names, one case a row), or
        the cases themselves (``[{"gain.k": 2}, ...]``).
    grid : mapping or sequence of str, optional
        ``{"gain.k": [1, 2, 3], "ramp.slope": "0:1:5"}`` (values, or ``start:stop:count``
        for ``count`` evenly spaced values), or ``["gain.k=1,2,3"]``: the full factorial.
    sample : int, optional
        Draw this many cases from ``distributions``.
    distributions : mapping or sequence of str
        ``{"gain.k": "uniform(1, 2)"}``: ``uniform(a,b)``, ``normal(mu,sigma)``,
        ``lognormal(mu,sigma)``, ``loguniform(a,b)``, ``triangular(a,mode,b)``,
        ``choice(v1,...)``.
    lhs : bool
        Latin hypercube instead of independent draws.
    seed : int, optional
        Seed of the sample (default 0): the same seed gives the same cases.
    metrics : sequence of str or Metric
        ``"NAME=EXPR"`` (docs/metrics.md), computed on each case's result.
    metric_files : sequence of path
        Files of metrics, one ``NAME=EXPR`` a line.
    parameters, parameter_sets, stop_time, step_size, algorithm, event_times, strict
        As for :func:`orchestrator.simulate`, common to every case (a case's own values
        are applied after ``parameters``).
    step_timeout : float, optional
        Fail a case (its row, not the sweep) when one FMI call takes longer [s]
        (default :data:`orchestrator.interrupts.DEFAULT_STEP_TIMEOUT`, 600 s; 0 or None:
        no limit).
    workers : int, optional
        Processes of the LocalCluster started for the sweep (default: the CPU count,
        at most one per case).
    scheduler : str, optional
        Address (``tcp://host:8786``) or scheduler file of an existing dask cluster;
        ``workers`` is then ignored.
    output_dir : Path or str, optional
        Write the table, run records (and results) there as cases finish.
    resume : bool
        Skip the cases whose id is already in ``output_dir``'s table.
    keep_results : bool
        Keep each case's time series (``variables``, default every output) in
        ``output_dir/results/<case_id>.parquet``.
    variables : str or sequence of str, optional
        Result columns (names or patterns) to keep; the metrics' columns are always
        recorded.
    progress : bool, optional
        Progress bar over cases (default: when stderr is a terminal).
    on_case : callable, optional
        Called with each finished row (a dict) on the client.
    reuse : bool
        Keep each worker's FMU instances from case to case (``fmi2Reset``, the default);
        ``False`` instantiates them afresh for every case (for comparison).
    max_cases : int
        Refuse a sweep of more cases (default
        :data:`orchestrator.study.cases.MAX_CASES`), counted before any case is built.
    dry_run : bool
        Check everything and return the cases (``case``, ``case_id`` and the varied
        values) without running one or writing anything.
    derive : mapping or sequence of str
        Derived values, ``{"plan.times": "0 {T}"}`` or
        ``["plan.times=0 {T}"]`` (:func:`orchestrator.study.cases.parse_derivation`):
        each case's variable computed from its values (a grid or case-file column
        without a dot, such as ``T``, is a value of the case that no variable takes).
    fail_if : sequence of str
        Conditions (docs/metrics.md) that fail a case's verdict when they hold; they may
        name the sweep's metrics (``"clipped > 0"``).
    default_metrics : bool
        Without ``metrics`` and ``metric_files``, compute the default metric set of the
        product whose archive ``path`` is (:func:`orchestrator.plugins.product_default_metrics`;
        default True); False: no metrics (``--metrics none``).
    report : Path, str or bool, optional
        Also write the sweep's interactive HTML report (docs/reports.md) there when the
        sweep ends; True: ``output_dir/report.html``. Default None: none (the command
        line writes ``DIR/report.html`` unless ``--no-report``).

    Returns
    -------
    pandas.DataFrame
        One row per case, ordered by ``case``: ``case``, ``case_id``, the varied
        parameters, the metrics, ``status`` (completed/failed), ``verdict``, ``error``,
        ``warnings``, timings, ``worker`` and ``run_record`` (relative to
        ``output_dir``), and a column per run-summary value the FMUs declare
        (``INSTANCE.VARIABLE``, ``max(INSTANCE.VARIABLE)``, ...).
        ``df.attrs["units"]`` maps parameters, metrics and those columns to units,
        ``df.attrs["metric_set"]`` says which metrics were computed and from where.

    Raises
    ------
    InputError
        A bad case, value, metric or option (before any case runs).
    Interrupted
        SIGINT/SIGTERM/SIGHUP: pending cases cancelled, finished ones kept.
    """
    from ..artifacts import ensure_built
    from ..plugins import product_default_metrics
    from ..provenance import sha256_file
    from ..run import assemble_checked, result_columns, time_span
    from ..settings import (
        RunSettings,
        flag_argument,
        number_argument,
        path_argument,
        paths_argument,
        seconds_argument,
        stepping,
        variables_argument,
    )
    from ..ssp.reader import open_ssp
    from ..system import unit_name
    from .metrics import check_metrics, choose_metric_set, fit_to_run, result_units

    if scheduler is None:
        refuse_worker_import()
    # Every path absolute first (see orchestrator.settings.path_argument), every flag a bool.
    path = path_argument("path", path)
    sets = paths_argument("parameter_sets", parameter_sets)
    metric_paths = paths_argument("metric_files", metric_files)
    output_dir = path_argument("output_dir", output_dir) if output_dir is not None else None
    lhs, strict, resume, keep_results, reuse = (
        flag_argument(name, value) for name, value in (
            ("lhs", lhs), ("strict", strict), ("resume", resume),
            ("keep_results", keep_results), ("reuse", reuse)))
    event_times = seconds_argument("event_times", event_times)
    stop_time = number_argument("stop_time", stop_time)
    step_size = number_argument("step_size", step_size)
    step_timeout = number_argument("step_timeout", step_timeout)
    if step_timeout is not None:  # None: no limit, as 0
        step_timeout = step_timeout_argument(step_timeout)
    if resume and output_dir is None:
        raise UsageError("--resume needs -o DIR (the table of the sweep to continue)")
    if keep_results and output_dir is None:
        raise UsageError("--keep-results needs -o DIR (where the time series go)")
    common = as_overrides(parameters)
    for ssv in sets:
        if not ssv.is_file():
            raise UsageError(f"--parameter-set {ssv}: no such file")
    chosen = variables_argument(variables)
    resumed = (_read_manifest(output_dir) if resume and output_dir is not None
               and output_dir.is_dir() else None)
    metric_set = choose_metric_set(
        bool(metrics) or bool(metric_paths), metric_paths, product_default_metrics(path),
        flag_argument("default_metrics", default_metrics), resumed)
    metric_list = given_metrics(metrics, metric_paths if metric_set.applied == "given"
                           else [Path(f) for f in metric_set.files])
    dist_specs, derive_specs = distribution_specs(distributions), derive_texts(derive)
    conditions = fail_conditions(fail_if, metric_list)
    case_file, case_rows = case_source(cases)
    case_list = build_cases(grid=grid_specs(grid), cases_file=case_file,
                            case_rows=case_rows, sample_count=sample,
                            distributions=dist_specs, seed=seed, lhs=lhs, common=common,
                            derivations=derive_specs, max_cases=max_cases)
    labels = case_labels(case_list, metric_list)
    ensure_built(path)
    settings = RunSettings(stop_time=stop_time, step_size=step_size, algorithm=algorithm,
                           overrides=common, parameter_sets=sets, strict=bool(strict))
    with open_ssp(path) as desc:
        system = assemble_checked(desc, settings)  # the common values: refused here if bad
        summary = summary_columns(system)
        check_cases(case_list, system)
        start, stop = time_span(desc, settings)
        metric_list, metric_set = fit_to_run(metric_set, metric_list, start, stop)
        step, _, chosen_algorithm, _ = stepping(desc, settings)
        outputs = {f"{c}.{v}": unit_name(system.components[c].variables[v])
                   for c, v in system.columns()}
        kept = [f"{c}.{v}" for c, v in result_columns(system, chosen)] if chosen else None
        text_outputs = {f"{c}.{v}" for c, v in system.columns()
                        if system.components[c].variables[v].type == "String"}
        check_metrics([*metric_list, *conditions], outputs, start_time=start,
                      stop_time=stop, text_columns=text_outputs)
        metric_units = result_units(metric_list, outputs)
        varied = [n for c in case_list for n, _ in c.overrides[len(common):]]
        varied = list(dict.fromkeys(varied))
        kinds = parameter_kinds(system, varied) | label_kinds(case_list, labels)
        varied = [*labels, *varied]
    needed = sorted({c for m in [*metric_list, *conditions] for c in m.columns()})
    run_variables = recorded_variables(kept, needed, keep_results)
    name, data = packed_system(path)
    digest = hashlib.sha256(data).hexdigest()
    set_digests = [sha256_file(p) for p in sets]
    inputs = {"system": digest, "parameter_sets": set_digests, "start_time": start,
              "stop_time": stop, "step_size": step, "algorithm": chosen_algorithm,
              "event_times": sorted(float(t) for t in event_times), "strict": bool(strict)}
    input_record = {"input": {"path": str(path.resolve()),
                              "kind": "archive" if path.is_file() and
                              path.suffix.lower() != ".ssd" else "folder",
                              "sha256": digest}}
    spec = SweepSpec(name=name, digest=digest,
                     parameter_sets=tuple((str(p.resolve()), p.read_bytes()) for p in sets),
                     stop_time=stop_time, step_size=step_size, algorithm=algorithm,
                     event_times=tuple(float(t) for t in event_times), strict=bool(strict),
                     variables=run_variables, metrics=tuple(metric_list),
                     keep=(tuple(kept) if kept else tuple(outputs)) if keep_results else None,
                     step_timeout=step_timeout, input_record=input_record,
                     reuse=bool(reuse),
                     plugin=f"orchestrate-system-{digest[:16]}-{os.urandom(4).hex()}",
                     fail_if=tuple(conditions), summary=tuple(c.name for c in summary))
    ids = [case_id(inputs, c.overrides, c.labels) for c in case_list]
    units = {n: kinds[n][1] for n in varied} | dict(metric_units) | {
        c.name: c.unit for c in summary}
    if flag_argument("dry_run", dry_run):
        return _planned(case_list, ids, varied, len(common), units)
    folder = Path(output_dir) if output_dir is not None else None
    report_path = _report_argument(report, folder, path, sets)
    table = CaseTable(folder, varied, kinds, [m.name for m in metric_list], units,
                   {c.name: c.kind for c in summary})
    manifest = {"schema": 1, "input": input_record["input"], "inputs": inputs,
                "common": [list(p) for p in common],
                "parameter_sets": [str(p.resolve()) for p in sets],
                "metrics": [{"name": m.name, "expression": m.expression}
                            for m in metric_list],
                "metric_set": metric_set.as_dict(),
                "summary_columns": [c.name for c in summary],
                "variables": list(kept) if kept else None, "cases": len(case_list),
                **({"fail_if": [c.expression for c in conditions]} if conditions else {}),
                **({"derive": derive_specs} if derive_specs else {}),
                "seed": seed, "lhs": bool(lhs)}
    with contextlib.ExitStack() as stack:
        done: set[str] = set()
        if folder is not None:
            from ..result_files import input_files

            done = _prepare_folder(folder, manifest, table, resume, stack,
                                   input_files(path, sets))
        todo = [(c, i) for c, i in zip(case_list, ids) if i not in done]
        if todo:
            _execute(todo, data, spec, table, workers, scheduler, progress, on_case, stack)
        table.write(force=True)
        frame = table.frame()
        frame.attrs["metric_set"] = {**metric_set.as_dict(), "count": len(metric_list)}
        if report_path is not None:
            frame.save_report(report_path)
        return frame


def _report_argument(report: Path | str | bool | None, folder: Path | None, path: Path,
                     sets: Sequence[Path]) -> Path | None:
    """``report``: where the sweep's HTML report goes (None: nowhere), checked before a
    case runs."""
    if report is None or report is False:
        return None
    from ..reports import REPORT_NAME, check_report_path
    from ..result_files import check_outputs, input_files
    from ..settings import path_argument

    if report is True:
        if folder is None:
            raise UsageError("report=True: writes output_dir/report.html; give output_dir "
                             "or a path")
        report = folder / REPORT_NAME
    chosen = check_report_path(path_argument("report", report), "report")
    check_outputs([("report", chosen)], input_files(path, sets))
    return chosen


def _planned(case_list: Sequence[Case], ids: Sequence[str], varied: Sequence[str],
             common: int, units: Mapping[str, str | None]) -> pandas.DataFrame:
    """The cases of a dry run: number, id and the value text of each varied variable."""
    import pandas as pd

    rows = [{"case": case.index, "case_id": identifier, **dict(case.labels),
             **dict(case.overrides[common:])}
            for case, identifier in zip(case_list, ids, strict=True)]
    frame = pd.DataFrame(rows, columns=["case", "case_id", *varied])
    frame.attrs["units"] = {name: units.get(name) for name in varied}
    return frame


def _prepare_folder(folder: Path, manifest: dict[str, Any], table: CaseTable, resume: bool,
                    stack: contextlib.ExitStack, inputs: Sequence[Path]) -> set[str]:
    """Create ``folder`` (locked for the sweep); with ``resume`` load its finished rows.
    A table file that is one of the sweep's ``inputs`` is refused."""
    from ..result_files import OutputLock, check_outputs

    if folder.exists() and not folder.is_dir():
        raise UsageError(f"-o {folder}: exists and is not a folder")
    check_outputs([("-o", folder / name) for name in (TABLE, CSV_TABLE, UNITS_FILE, MANIFEST)],
                  inputs)
    folder.mkdir(parents=True, exist_ok=True)
    stack.enter_context(OutputLock(folder / TABLE))
    done: set[str] = set()
    if (folder / TABLE).exists():
        previous = read_sweep_table(folder)
        if not resume and len(previous):  # an empty table (no case ever finished) is free
            raise UsageError(f"-o {folder}: holds a sweep already ({TABLE}); give --resume "
                             "to continue it or choose another folder")
        old = _read_manifest(folder)
        if old is not None and old.get("metrics") != manifest["metrics"]:
            was = old.get("metric_set")
            was = f" (its metric set: {was['reason']})" if isinstance(was, dict) else ""
            raise UsageError(f"--resume {folder}: the metrics differ from the sweep's in "
                             f"{MANIFEST}; resume with the same metrics{was}")
        # A table from before summary columns: its rows' run records hold the values.
        missing = [name for name in table.summary if name not in previous.columns]
        for row in previous.to_dict("records"):
            if missing:
                row.update(recorded_summary(folder, row.get("run_record"), missing))
            table.rows.append(row)
            done.add(str(row["case_id"]))
        table.units = {**previous.attrs.get("units", {}), **table.units}
    (folder / RUNS).mkdir(exist_ok=True)
    write_json(folder / MANIFEST, manifest)
    return done


def _read_manifest(folder: Path) -> dict[str, Any] | None:
    """The sweep's ``sweep.json``; None when there is none. A damaged one (unreadable,
    not JSON, not an object) is a one-line UsageError: resuming would skip its checks."""
    path = folder / MANIFEST
    try:
        manifest = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as err:
        raise UsageError(f"{path}: damaged sweep manifest ({one_line(err)})") from None
    if not isinstance(manifest, dict):
        raise UsageError(f"{path}: damaged sweep manifest (not a JSON object)")
    return manifest


def _execute(todo: Sequence[tuple[Case, str]], data: bytes, spec: SweepSpec, table: CaseTable,
             workers: int | None, scheduler: str | None, progress: bool | None,
             on_case: Any, stack: contextlib.ExitStack) -> None:
    """Submit the cases (a bounded number ahead), collect rows as they finish."""
    from distributed import as_completed

    folder = table.folder
    bar = Progress(len(todo), progress)
    stack.callback(bar.close)
    stack.callback(table.write, True)  # runs before the cluster closes: rows kept first
    stop = stack.enter_context(stop_on_signals())
    stack.enter_context(dask_scratch(scheduler is None))  # removed after the cluster closes
    client = stack.enter_context(dask_client(workers, scheduler, len(todo)))
    stack.callback(table.write, True)
    plugin = SystemPlugin(spec.plugin, spec.digest, data)
    client.register_plugin(plugin, name=plugin.name)
    stack.callback(_unregister, client, plugin.name)
    width = max(1, IN_FLIGHT_PER_WORKER * max(1, len(client.scheduler_info()["workers"])))
    pending = iter(todo)
    cases = {}
    finished = as_completed()

    def submit() -> bool:
        try:
            case, identifier = next(pending)
        except StopIteration:
            return False
        future = client.submit(run_case, spec, identifier, case.overrides,
                               key=f"orchestrate-case-{identifier}-{time.monotonic_ns()}",
                               pure=False, retries=0)
        cases[future.key] = (case, identifier)
        finished.add(future)
        return True

    try:
        for _ in range(width):
            if not submit():
                break
        for future in finished:
            case, identifier = cases.pop(future.key)
            # A signal waits until the row is in the table and the caller was told of
            # it, so that what the caller counts is what the table keeps.
            with stop.hold():
                row = _collect(future, case, identifier, spec, table, folder)
                table.add(row)
                table.write()
                bar.update(row["status"] != "completed")
                if on_case is not None:
                    on_case(row)
            submit()
    finally:  # cancelled before the cluster closes: no case is left to run or recover
        client.cancel(list(finished.futures), force=True)


def _unregister(client: Any, name: str) -> None:
    """Remove the system's plugin (its workers free the kept system) after the sweep."""
    with contextlib.suppress(Exception):  # a cluster already gone has nothing to free
        client.unregister_worker_plugin(name)


def _collect(future: Any, case: Case, identifier: str, spec: SweepSpec, table: CaseTable,
             folder: Path | None) -> dict[str, Any]:
    """A finished future -> the case's row (its record and results written)."""
    try:
        outcome = future.result()
    except Exception as err:  # the worker died (KilledWorker) or the task was lost
        if type(err).__name__ == "KilledWorker":
            why = ("its worker process died each time it ran the case (a crash in an "
                   "FMU?); dask gave up (KilledWorker)")
        else:
            why = f"the case's worker failed: {type(err).__name__}: {err}"
        outcome = {"row": {"case_id": identifier, "status": "failed", "verdict": "failed",
                           "error": one_line(why),
                           **{m.name: math.nan for m in spec.metrics}},
                   "units": {}, "record": None, "results": None}
    row = dict(outcome["row"])
    row["case"] = case.index
    values = case.values
    for name in table.parameters:
        if name in values:
            row[name] = typed_value(values[name], table.kinds.get(name, ("String", None))[0])
    for name, unit in outcome["units"].items():
        table.units.setdefault(name, unit)
    row["run_record"] = ""
    if folder is not None:
        if outcome["record"] is not None:
            relative = f"{RUNS}/{identifier}.run.json"
            write_json(folder / relative, outcome["record"])
            row["run_record"] = relative
        if outcome["results"] is not None:
            (folder / RESULTS).mkdir(exist_ok=True)
            write_results(folder / RESULTS / f"{identifier}.parquet", outcome["results"],
                           outcome["units"])
    return row


__all__ = ["sweep", "read_sweep_table", "read_results"]
