"""One function that runs an SSP file end to end: :func:`simulate`.

files → :mod:`.ssp` (description) → :mod:`.system` (checked structure) →
:mod:`.slave` (running FMUs) → :mod:`.master` (execution) → observers (results).
Temporary folders (the extracted archive and FMUs) are removed and every FMU is
terminated and freed on every way out, failures included.
"""

from __future__ import annotations

import contextlib
import fnmatch
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import fmpy

from .errors import UsageError
from .master import DEFAULT_STEP_SIZE, POLICIES, Master, Observer, RunSummary
from .slave import FmuSlave
from .ssp import ParameterBindingDecl, open_ssp, read_ssv
from .system import System, assemble, split_instance_name


@dataclass(frozen=True)
class RunSettings:
    """What the command line (or a caller) asks for; ``None`` means: from the SSD."""

    stop_time: float | None = None
    step_size: float | None = None
    algorithm: str | None = None
    overrides: tuple[tuple[str, str], ...] = ()
    parameter_sets: tuple[Path, ...] = ()
    variables: tuple[str, ...] | None = None
    event_times: tuple[float, ...] = ()


def check(path: Path | str, settings: RunSettings = RunSettings()) -> System:
    """Load and assemble without running; raises on the first file error or all
    system problems at once."""
    with open_ssp(path) as desc:
        return assemble(desc, _parameter_sets(settings), settings.overrides)


def _parameter_sets(settings: RunSettings) -> list[ParameterBindingDecl]:
    sets = []
    for ssv in settings.parameter_sets:
        sets.append(read_ssv(Path(ssv)))
    return sets


def _columns(system: System, variables: Sequence[str] | None) -> list[tuple[str, str]]:
    """Result columns: every output, or the named INSTANCE.VARIABLEs; a name with
    ``*``, ``?`` or ``[`` is a shell-style pattern over every output (``body.*``)."""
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
            raise UsageError(f"--variables: '{name}' is not INSTANCE.VARIABLE of this system")
        owner = split[0]
        var = system.components[owner].variables[split[1]]
        if var.type == "String":
            raise UsageError(f"--variables: '{name}' is a String and cannot be a CSV column")
        if (owner, var.name) not in chosen:
            chosen.append((owner, var.name))
    return chosen


def io_sets(system: System, columns: Sequence[tuple[str, str]]
             ) -> tuple[dict[str, dict[str, list[str]]], dict[str, dict[str, list[str]]]]:
    """Per component: variables to read (by type) and connected inputs to write."""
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
    return read, write


@contextlib.contextmanager
def _extracted(system: System) -> Iterator[dict[Path, Path]]:
    tmp = Path(tempfile.mkdtemp(prefix="orchestrate_fmu_"))
    try:
        folders: dict[Path, Path] = {}
        for comp in system.components.values():
            if comp.fmu not in folders:
                target = tmp / f"{len(folders)}_{comp.fmu.stem}"
                fmpy.extract(str(comp.fmu), str(target))
                folders[comp.fmu] = target
        yield folders
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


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


def simulate(path: Path | str, settings: RunSettings = RunSettings(),
             observers: Sequence[Observer] = ()) -> RunSummary:
    """Run an SSP system; results go to ``observers``.

    Raises
    ------
    InputError
        Invalid files or settings (nothing was run).
    SimulationError
        A component failed; observers have received every completed row.
    """
    with open_ssp(path) as desc:
        system = assemble(desc, _parameter_sets(settings), settings.overrides)
        start = desc.start_time if desc.start_time is not None else 0.0
        stop = settings.stop_time if settings.stop_time is not None else desc.stop_time
        if stop is None:
            raise UsageError(f"{desc.ssd_path.name}: no stop time: give --stop-time or an "
                             "ssd:DefaultExperiment stopTime")
        if settings.step_size is not None:
            step, origin = settings.step_size, "--step-size"
        elif desc.step_size is not None:
            step, origin = desc.step_size, desc.step_size_origin or "SSD"
        else:
            step, origin = DEFAULT_STEP_SIZE, "default"
        algorithm = settings.algorithm or desc.algorithm or "gauss-seidel"
        algorithm_origin = ("--algorithm" if settings.algorithm else
                            "SSD annotation" if desc.algorithm else "default")
        if algorithm not in POLICIES:
            raise UsageError(f"algorithm '{algorithm}' is not one of {', '.join(POLICIES)}")
        columns = _columns(system, settings.variables)
        read, write = io_sets(system, columns)
        slaves: dict[str, FmuSlave] = {}
        with _extracted(system) as folders:
            try:
                for name in system.order:
                    comp = system.components[name]
                    slaves[name] = FmuSlave(comp, folders[comp.fmu], read[name], write[name])
                    _initial_inputs(system, slaves[name])
                master = Master(system, slaves, columns, POLICIES[algorithm](), start, stop,
                                step, origin, [*desc.event_times, *settings.event_times],
                                observers, algorithm_origin)


                def prepare() -> None:
                    for name in system.order:
                        slaves[name].instantiate(start, stop)
                    for name in system.order:
                        values = [(a.variable, a.type, a.value) for a in system.assignments
                                  if a.component == name]
                        if values:
                            slaves[name].set_start_values(values)
                    for name in system.order:
                        slaves[name].enter_initialization()

                return master.run(prepare)
            finally:
                fatal = {s.component.fmu for s in slaves.values() if s.fatal}
                for slave in slaves.values():
                    slave.close(abandon=slave.component.fmu in fatal)
