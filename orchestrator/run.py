"""Run an SSP file end to end (:func:`simulate`) or check it without running
(:func:`check`).

files → :mod:`.ssp` (description) → :mod:`.system` (checked structure) →
:mod:`.slave` (running FMUs) → :mod:`.master` (execution) → observers (results).
Temporary folders (the extracted archive and FMUs) are removed and every FMU is
terminated and freed on every way out, failures included; after fmi2Fatal no further
call is made to any instance sharing the failed instance's loaded library.
"""

from __future__ import annotations

import contextlib
import fnmatch
import math
import shutil
from collections.abc import Callable, Collection, Iterator, Sequence
from pathlib import Path
from typing import Any

from . import interrupts
from .diagnostics import LIMITS_TOOL, SummaryValue, limit_specs, summary_specs
from .errors import (
    InitializationError,
    InputError,
    OrchestratorError,
    SystemCheckError,
    UsageError,
    did_you_mean,
)
from .master import Exchange, Master, Observer, RunSummary
from .policies import POLICIES, SteppingPolicy
from .provenance import provenance
from .settings import RunSettings, stepping
from .slave import FmuSlave
from .ssp.archive import extract_fmu, private_tempdir
from .ssp.reader import ParameterBindingDecl, SystemDescription, open_ssp, read_ssv
from .system import Component, System, assemble, split_instance_name, unit_name


def check(path: Path | str, settings: RunSettings = RunSettings(),
          initialize: bool = False) -> System:
    """Load and assemble without running.

    Parameters
    ----------
    path : Path or str
        ``.ssp`` archive, SSP folder or ``.ssd`` file.
    settings : RunSettings
        Parameter sets and ``--set`` values are applied as a run would.
    initialize : bool
        After the static checks pass, also instantiate every FMU, set its parameters
        and start values and enter and exit initialization mode (no step), so that an
        FMU's own rejection of its values is found too.

    Raises
    ------
    SspFormatError, UnsupportedError
        The first file error.
    SystemCheckError
        Every static problem of the system, at once.
    InitializationError
        Every component that failed to initialize (``problems``, one line each).
    """
    with open_ssp(path, settings.allow_outside_sources) as desc:
        try:
            system = assemble_checked(desc, settings)
        except SystemCheckError as err:
            if not initialize or not isinstance(err.system, System):
                raise
            # Only problems of values (a typo, a range): initialize the other components
            # too, so that validate lists their problems in the same report.
            found = initialize_all(err.system, *time_span(desc, settings)[:2],
                                   skip=err.rejected)
            raise SystemCheckError(err.problems + [message for _, message in found]) from None
        summary_values(system)
        if initialize:
            problems = initialize_all(system, *time_span(desc, settings)[:2])
            if problems:
                first = problems[0]
                raise InitializationError(first[0], first[1],
                                          [message for _, message in problems])
        return system


def assemble_checked(desc: SystemDescription, settings: RunSettings) -> System:
    """assemble(), then refuse non-finite parameter values (NaN and ±inf alike)."""
    system = assemble(desc, _parameter_sets(settings), settings.overrides)
    bad = [f"{a.origin} -> {a.component}.{a.variable}: value {a.value!r} is not finite"
           for a in system.assignments
           if a.type == "Real" and isinstance(a.value, float) and not math.isfinite(a.value)]
    if bad:
        raise SystemCheckError(bad)
    return system


def time_span(desc: SystemDescription, settings: RunSettings) -> tuple[float, float]:
    """Start and stop time [s] of a run with ``settings``."""
    start = desc.start_time if desc.start_time is not None else 0.0
    stop = settings.stop_time if settings.stop_time is not None else desc.stop_time
    if stop is None:
        raise UsageError(f"{desc.ssd_path.name}: no stop time: give --stop-time or an "
                         "ssd:DefaultExperiment stopTime")
    return start, stop


def summary_values(system: System) -> list[SummaryValue]:
    """The run-summary values every component's FMU declares (vendor annotation
    ``org.arm2-cosim.summary``), checked against its variables.

    Raises
    ------
    InputError
        A declared variable does not exist or cannot be read after a step.
    """
    found: list[SummaryValue] = []
    # In the SSD's document order: the order a user wrote the components in.
    for name in (n for n in system.description.components if n in system.components):
        comp = system.components[name]
        for spec in summary_specs(comp.fmu):
            var = comp.variables.get(spec.variable)
            # A String has no order: only its final value can be stated.
            if var is None or var.causality not in ("output", "local") or (
                    var.type == "String" and spec.reduce != "final"):
                what = "is not a variable" if var is None else (
                    f"is a {var.type} {var.causality}, not a numeric output"
                    if var.type != "String" else "is a String: only reduce=\"final\" applies")
                raise InputError(f"{comp.fmu.name}: component '{name}': summary variable "
                                 f"'{spec.variable}' {what}")
            unit = var.unit or (var.declaredType.unit if var.declaredType else None)
            found.append(SummaryValue(name, spec.variable, spec.reduce, spec.label,
                                      unit or None))
    return found


def check_limits(system: System) -> None:
    """Check the bounds every component's FMU declares (vendor annotation
    ``org.arm2-cosim.limits``) against its variables: each bounds a Real or Integer
    output or local, and a bound that names a parameter names a Real or Integer
    parameter of the same FMU (whose value in the run is the bound).

    Raises
    ------
    InputError
        A declared variable or parameter does not exist or is of the wrong kind.
    """
    for name in (n for n in system.description.components if n in system.components):
        comp = system.components[name]
        for spec in limit_specs(comp.fmu):
            var = comp.variables.get(spec.variable)
            where = f"{comp.fmu.name}: component '{name}': {LIMITS_TOOL}"
            if var is None or var.causality not in ("output", "local") or var.type not in (
                    "Real", "Integer"):
                what = "is not a variable" if var is None else (
                    f"is a {var.type} {var.causality}, not a Real or Integer output")
                raise InputError(f"{where}: limit variable '{spec.variable}' {what}")
            if spec.parameter is None:
                continue
            bound = comp.variables.get(spec.parameter)
            if bound is None or bound.causality != "parameter" or bound.type not in (
                    "Real", "Integer"):
                what = "is not a variable" if bound is None else (
                    f"is a {bound.type} {bound.causality}, not a Real or Integer parameter")
                raise InputError(f"{where}: {spec.side} of '{spec.variable}' names "
                                 f"'{spec.parameter}', which {what}")
            if unit_name(bound) != unit_name(var):
                raise InputError(f"{where}: {spec.side} of '{spec.variable}' names "
                                 f"'{spec.parameter}' [{unit_name(bound) or 'no unit'}], "
                                 f"not in the variable's unit "
                                 f"[{unit_name(var) or 'no unit'}]")


def _parameter_sets(settings: RunSettings) -> list[ParameterBindingDecl]:
    sets = []
    for ssv in settings.parameter_sets:
        sets.append(read_ssv(Path(ssv)))
    return sets


def result_columns(system: System, variables: Sequence[str] | None) -> list[tuple[str, str]]:
    """Result columns: every output, or the named INSTANCE.VARIABLEs; a name with
    ``*``, ``?`` or ``[`` is a shell-style pattern over every output (``integrator.*``)."""
    if variables is None:
        return system.columns()
    outputs = system.columns()
    chosen: list[tuple[str, str]] = []
    for name in variables:
        if any(ch in name for ch in "*?["):
            matches = [c for c in outputs if fnmatch.fnmatchcase(f"{c[0]}.{c[1]}", name)]
            if not matches:
                raise UsageError(f"--variables: pattern '{name}' matches no output")
            chosen += [m for m in matches if m not in chosen]
            continue
        split = split_instance_name(name, system.components)
        if split is None or split[1] not in system.components[split[0]].variables:
            known = split is not None
            hint = (did_you_mean(split[1], [v for c, v in outputs if c == split[0]],
                                 f"{split[0]}.") if known
                    else did_you_mean(name, [f"{c}.{v}" for c, v in outputs]))
            raise UsageError(f"--variables: '{name}' is not INSTANCE.VARIABLE of this "
                             f"system{hint}")
        owner = split[0]
        var = system.components[owner].variables[split[1]]
        if (owner, var.name) not in chosen:
            chosen.append((owner, var.name))
    return chosen


def io_sets(system: System, columns: Sequence[tuple[str, str]],
            extra: Sequence[tuple[str, str]] = ()
            ) -> tuple[dict[str, dict[str, list[str]]], dict[str, dict[str, list[str]]]]:
    """Per component: variables to read (by type) and connected inputs to write.

    Read: the columns, connection sources, event announcements and ``extra``
    (instance, variable) pairs such as summary values.
    """
    read: dict[str, dict[str, list[str]]] = {n: {} for n in system.components}
    write: dict[str, dict[str, list[str]]] = {n: {} for n in system.components}

    def add(table: dict[str, dict[str, list[str]]], comp: str, var: str) -> None:
        var_type = system.components[comp].variables[var].type
        names = table[comp].setdefault(var_type, [])
        if var not in names:
            names.append(var)

    for comp, var in columns:
        add(read, comp, var)
    for conn in system.connections:
        add(read, conn.source, conn.source_var)
        add(write, conn.target, conn.target_var)
    for name, comp in system.components.items():
        for var in comp.event_outputs:
            add(read, name, var)
    for comp, var in extra:
        add(read, comp, var)
    return read, write


@contextlib.contextmanager
def _extracted(system: System, per_component: bool = False) -> Iterator[dict[str, Path]]:
    """Instance name -> folder of its extracted FMU. Instances of one FMU share a folder
    (one loaded library) unless ``per_component``: then each gets its own copy, so one
    instance's fmi2Fatal does not stop the others from being checked."""
    tmp = private_tempdir("orchestrate_fmu_")  # plain ASCII: see orchestrator.ssp.archive
    interrupts.track_temp(tmp)  # removed by the watchdog if it must end the run
    try:
        by_fmu: dict[Path, Path] = {}
        folders: dict[str, Path] = {}
        for name, comp in system.components.items():
            key = Path(f"{comp.fmu}#{name}") if per_component else comp.fmu
            if key not in by_fmu:
                target = tmp / f"{len(by_fmu)}_{comp.fmu.stem}"
                extract_fmu(comp.fmu, target)
                by_fmu[key] = target
            folders[name] = by_fmu[key]
        yield folders
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def close_all(slaves: dict[str, FmuSlave]) -> None:
    """Terminate and free every instance; none sharing a library with a fatal one."""
    fatal = {s.unzip_dir for s in slaves.values() if s.fatal}
    for slave in slaves.values():
        slave.close(abandon=slave.unzip_dir in fatal)


def _start_values(system: System, name: str) -> list[tuple[str, str, object]]:
    return [(a.variable, a.type, a.value) for a in system.assignments if a.component == name]


def _exchange_initial_values(live: Sequence[str], exchange: Exchange | None,
                             attempt: Callable[[str, Callable[[FmuSlave], None]], None],
                             failed: Collection[str]) -> None:
    """In initialization mode, each component's inputs set and outputs read and passed
    on in order, then the same with the exit from initialization between them; a
    component that failed gets no further call (``attempt``)."""
    for stage in ("inputs", "exit"):
        for name in live:
            if stage == "exit":
                attempt(name, lambda s: (s.set_values(), s.exit_initialization(),
                                         s.get_values()))
            else:
                attempt(name, lambda s: (s.set_values(), s.get_values()))
            if name not in failed and exchange is not None:
                exchange.propagate(name)


def _after_initialization(system: System, slave: FmuSlave) -> list[tuple[str, str]]:
    """The first output of an initialized component that is not finite (an event
    announcement may be), as a problem; its warnings go to ``system.warnings``."""
    name = slave.name
    problems = []
    for index, var in enumerate(slave.read_names.get("Real", [])):
        value = slave.read["Real"].values[index]
        if not math.isfinite(value) and var not in system.components[name].event_outputs:
            problems.append((name, f"component '{name}': output '{var}' is "
                             f"{value!r} after initialization"))
            break
    system.warnings.extend(
        f"component '{name}': the FMU warned at initialization: {entry.message}"
        for entry in slave.log.entries if entry.status == "warning")
    return problems


def initialize_all(system: System, start: float, stop: float,
                   skip: Collection[str] = ()) -> list[tuple[str, str]]:
    """Instantiate and initialize every component as a run would (no step); returns
    (component, message) of every one that failed, in order. Components in ``skip``
    are left out (their consumers' inputs keep their start values).

    Each component uses its own copy of its FMU's library, and a component that failed
    gets no further call. Inputs hold their start values, then their producers'
    initialization outputs, as in a run; an output that is not finite after
    initialization is a problem too. What a component that initialized logged as a
    warning is added to ``system.warnings`` (``validate`` prints them).
    """
    read, write = io_sets(system, system.columns())  # every output is checked
    slaves: dict[str, FmuSlave] = {}
    problems: list[tuple[str, str]] = []
    failed: set[str] = set()

    def attempt(name: str, call: Callable[[FmuSlave], None]) -> None:
        if name in failed:
            return
        try:
            call(slaves[name])
        except OrchestratorError as err:
            failed.add(name)
            problems.append((name, str(err)))

    with _extracted(system, per_component=True) as folders:
        try:
            for name in system.order:
                if name in skip:
                    continue
                try:
                    slaves[name] = FmuSlave(system.components[name], folders[name],
                                            read[name], write[name])
                except InputError as err:
                    failed.add(name)
                    problems.append((name, str(err)))
                    continue
                _initial_inputs(system, slaves[name])
            live = [n for n in system.order if n in slaves]
            for name in live:
                attempt(name, lambda s: s.instantiate(start, stop))
            for name in live:
                values = _start_values(system, name)
                attempt(name, lambda s, values=values: s.set_start_values(values))  # type: ignore[misc]
            for name in live:
                attempt(name, lambda s: s.enter_initialization())
            exchange = Exchange(system, slaves) if len(live) == len(system.order) else None
            _exchange_initial_values(live, exchange, attempt, failed)
            for name in live:
                if name not in failed:
                    problems += _after_initialization(system, slaves[name])
        finally:
            close_all(slaves)
    order = {name: i for i, name in enumerate(system.order)}
    problems.sort(key=lambda p: order.get(p[0], len(order)))
    return problems


def _initial_inputs(system: System, slave: FmuSlave) -> None:
    """Fill input buffers with start values (SSP/--set assignments win)."""
    comp = system.components[slave.name]
    assigned = {a.variable: a.value for a in system.assignments if a.component == slave.name}
    for var_type, names in slave.write_names.items():
        batch = slave.write[var_type]
        for index, name in enumerate(names):
            value = assigned.get(name, comp.variables[name].start)
            if value is None:
                value = "" if var_type == "String" else 0
            if var_type == "Real":
                value = float(value)
            elif var_type in ("Integer", "Enumeration"):
                value = int(value)
            elif var_type == "Boolean":
                value = str(value).lower() in ("true", "1")
            batch.values[index] = value


def _policy(system: System, base: SteppingPolicy, settings: RunSettings, step: float,
            start: float, stop: float) -> SteppingPolicy:
    """``base``, or with ``settings.tolerance`` the error-controlled policy around it
    (every FMU must be able to save and restore its state)."""
    if settings.tolerance is None:
        for flag, value in (("--min-step", settings.min_step),
                            ("--max-step", settings.max_step)):
            if value is not None:
                raise UsageError(f"{flag} applies only with --tolerance (error-controlled "
                                 "stepping)")
        return base
    from .adaptive import ErrorControlled, check_tolerance, require_rollback, step_limits

    tolerance = check_tolerance(settings.tolerance)
    limits = step_limits(step, start, stop, settings.min_step, settings.max_step,
                         initial_given=settings.step_size is not None)
    require_rollback(system)
    return ErrorControlled(base, tolerance, limits)


def user_verdicts(system: System, columns: Sequence[tuple[str, str]],
                  settings: RunSettings, start: float, stop: float) -> list[Any]:
    """The judges of ``settings.fail_if`` (:class:`orchestrator.judges.FailIf`),
    checked against the recorded ``columns``: unknown, unrecorded or text columns,
    incompatible units and windows outside [start, stop] are refused before the run."""
    if not settings.fail_if:
        return []
    from .judges import FailIf
    from .study.metrics import Metric, check_metrics, parse_condition

    conditions = [c if isinstance(c, Metric) else
                  parse_condition(str(c), definitions=settings.fail_if_metrics)
                  for c in settings.fail_if]
    recorded = {f"{c}.{v}": unit_name(system.components[c].variables[v]) for c, v in columns}
    outputs = {f"{c}.{v}" for c, v in system.columns()}
    text = {f"{c}.{v}" for c, v in columns
            if system.components[c].variables[v].type == "String"}
    for condition in conditions:
        for column in sorted(condition.columns()):
            if column in outputs and column not in recorded:
                raise UsageError(f"{condition.source} '{condition.expression}': column "
                                 f"'{column}' is not recorded (add it to --variables)")
    check_metrics(conditions, recorded, start_time=start, stop_time=stop,
                  text_columns=text)
    return [FailIf(conditions)]


class SlaveSource:
    """Where the FMU instances of a run come from, and where they go after it.

    The default, used by :func:`simulate`: every FMU file is extracted into a private
    temporary folder for the run (instances of one FMU share it, and so one loaded
    library), each component gets a new :class:`~orchestrator.slave.FmuSlave`, and every
    instance is terminated and freed when the run ends, however it ends. A sweep worker
    substitutes a source that keeps the extracted FMUs and the instances from case to
    case (:mod:`orchestrator.study.worker`).
    """

    def __init__(self) -> None:
        self._folders: dict[str, Path] = {}

    @contextlib.contextmanager
    def session(self, system: System) -> Iterator[None]:
        """The FMUs of ``system`` are available inside this context."""
        with _extracted(system) as folders:
            self._folders = folders
            try:
                yield
            finally:
                self._folders = {}

    def slave(self, component: Component, read: dict[str, list[str]],
              write: dict[str, list[str]]) -> FmuSlave:
        """The (not yet instantiated) slave of ``component`` reading ``read`` and
        writing ``write`` (variable names by FMI type)."""
        return FmuSlave(component, self._folders[component.name], read, write)

    def release(self, slaves: dict[str, FmuSlave], failed: bool) -> None:
        """After the run (``failed``: it raised or its summary has an error)."""
        close_all(slaves)


def run_ssp(path: Path | str, settings: RunSettings = RunSettings(),
             observers: Sequence[Observer] = ()) -> RunSummary:
    """Run an SSP system; results go to ``observers``.

    Returns
    -------
    RunSummary
        Statistics, FMU warnings, the FMU-declared summary values and the verdict
        (``failed`` with ``settings.strict`` and any warning: the caller decides the
        exit code).

    Raises
    ------
    InputError
        Invalid files or settings (nothing was run), or an FMU rejected its values while
        initializing (:class:`~orchestrator.errors.InitializationError`; observers have
        been told).
    SimulationError
        A component failed or an output became non-finite; observers have received
        every completed row.
    """
    with open_ssp(path, settings.allow_outside_sources) as desc:
        interrupts.track_unpacked(path, desc.ssd_path)
        return run_system(desc, settings, observers, path, SlaveSource())


def run_system(desc: SystemDescription, settings: RunSettings, observers: Sequence[Observer],
               source: Path | str, slaves_from: SlaveSource) -> RunSummary:
    """Run the parsed system ``desc`` with the instances of ``slaves_from``.

    What :func:`simulate` does once the SSP is open, for callers that keep a parsed
    description (a sweep worker): assemble and check the system with ``settings``,
    choose the step, algorithm and policy, build the master and run it. ``source`` is
    the path the run record names as the run's input. Returns and raises as
    :func:`simulate`.
    """
    system = assemble_checked(desc, settings)
    start, stop = time_span(desc, settings)
    step, origin, algorithm, algorithm_origin = stepping(desc, settings)
    if algorithm not in POLICIES:
        raise UsageError(f"algorithm '{algorithm}' is not one of {', '.join(POLICIES)}")
    policy = _policy(system, POLICIES[algorithm](), settings, step, start, stop)
    if settings.tolerance is not None:  # the first step tried, within the limits
        step, origin = policy.limits.initial, f"{origin}, initial step"  # type: ignore[attr-defined]
    columns = result_columns(system, settings.variables)
    values = summary_values(system)
    check_limits(system)
    extra = [(v.component, v.variable) for v in values]
    if settings.tolerance is not None:  # the estimate compares every output, whatever
        extra += system.columns()       # --variables records
    read, write = io_sets(system, columns, extra)
    record = provenance(source, desc, system, settings.parameter_sets)
    judges = user_verdicts(system, columns, settings, start, stop)
    if judges:
        record["fail_if"] = [c.expression for c in judges[0].conditions]
    slaves: dict[str, FmuSlave] = {}
    failed = True
    with slaves_from.session(system):
        try:
            for name in system.order:
                slaves[name] = slaves_from.slave(system.components[name], read[name],
                                                 write[name])
                _initial_inputs(system, slaves[name])
            master = Master(system, slaves, columns, policy, start, stop,
                            step, origin, [*desc.event_times, *settings.event_times],
                            observers, algorithm_origin, values, settings.strict, record,
                            judges)

            def prepare() -> None:
                for name in system.order:
                    slaves[name].instantiate(start, stop)
                for name in system.order:
                    values = _start_values(system, name)
                    if values:
                        slaves[name].set_start_values(values)
                for name in system.order:
                    slaves[name].enter_initialization()

            summary = master.run(prepare)
            failed = summary.error is not None
            return summary
        finally:
            slaves_from.release(slaves, failed)
