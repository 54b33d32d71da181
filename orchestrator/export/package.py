"""Pack a checked system into one FMI 2.0 co-simulation FMU (``orchestrate export``).

The system is read and checked exactly as a run reads it (:func:`orchestrator.run`'s
``assemble_checked``, ``stepping``, ``time_span``, ``io_sets``); every decision the
master would make is then written into the FMU as data (``resources/container.json``):

* the components in the master's order, their FMUs unpacked under ``resources/fmus/``
  (instances of one FMU share one folder, and so one loaded library, as in a run);
* per component the value references it reads (every output, the connection sources,
  the event announcements) and writes (its connected inputs), and the values its
  connected inputs start from;
* the start values of every binding (SSD, SSV, ``--parameter-set``, ``--set``), already
  converted to the variable's unit, in the order a run sets them;
* the connections as ``target = scale * source + offset`` (unit conversions and
  ``LinearTransformation`` folded in, :mod:`orchestrator.system`);
* the algorithm, the step in ticks, the event times, the settle order and the
  components a Jacobi step reads (:func:`orchestrator.master.reread_by_settle`).

The runtime (:mod:`orchestrator.export.runtime`, the standard library and pythonfmu
only) is copied beside it under a module name derived from the FMU's content, so two
exported FMUs never share a module in one interpreter, and pythonfmu's export library
(every platform the installed pythonfmu ships) becomes the FMU's binary.
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import math
import os
import re
import tempfile
import uuid
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.dom.minidom import parseString
from xml.etree.ElementTree import Element, SubElement, tostring

from ..errors import InputError, OutputError, UsageError, did_you_mean
from ..master import TICKS_PER_SECOND, to_ticks
from ..policies import POLICIES, reread_by_settle
from ..run import assemble_checked, io_sets
from ..settings import RunSettings, stepping
from ..ssp.reader import MAX_TIME, open_ssp
from ..system import System, declared_bounds, is_event_output, split_instance_name, unit_name
from . import fmi_binding, runtime

#: uuid5 namespace of the exported FMUs' GUIDs (a GUID is a digest of the content).
GUID_NAMESPACE = uuid.UUID("0b6a3f0e-3f0c-4f59-9d1f-5d0f4d3b9c27")
#: A name pythonfmu's structured naming accepts (dots between identifiers).
_STRUCTURED = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*")
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)  # entries dated alike: the bytes depend on the content
_LOG_CATEGORIES = ("logStatusWarning", "logStatusDiscard", "logStatusError",
                   "logStatusFatal", "logAll")


@dataclass
class ExportResult:
    """What :func:`export_fmu` wrote.

    Attributes
    ----------
    path : Path
        The FMU.
    model_identifier : str
    components : list of str
        Instance names, in the master's order.
    outputs, parameters : list of str
        The container's ``INSTANCE.VAR`` outputs and parameters.
    algorithm : str
    step_size : float
        The system's communication step [s], the container's internal grid.
    event_times : list of float
        Fixed event times [s] (announced ones come at run time).
    """

    path: Path
    model_identifier: str
    components: list[str]
    outputs: list[str]
    parameters: list[str]
    algorithm: str
    step_size: float
    event_times: list[float] = field(default_factory=list)

    def summary(self) -> str:
        """One line for the command line."""
        return (f"{self.path}: FMI 2.0 co-simulation FMU '{self.model_identifier}' of "
                f"{len(self.components)} components ({self.algorithm}, step "
                f"{self.step_size:g} s), {len(self.outputs)} outputs, "
                f"{len(self.parameters)} parameters")


def model_identifier(output: Path) -> str:
    """The FMU's model identifier: the output file's stem as a C identifier."""
    name = re.sub(r"[^A-Za-z0-9_]", "_", output.stem.encode("ascii", "replace").decode())
    if not name or name[0].isdigit():
        name = f"fmu_{name}"
    return name


def _settable_parameters(system: System) -> dict[str, tuple[str, Any]]:
    """``INSTANCE.VAR`` -> (instance, variable) of every parameter a container may
    expose (causality parameter, fixed or tunable)."""
    found = {}
    for name in system.order:
        for var in system.components[name].model.modelVariables:
            if var.causality == "parameter" and var.variability in ("fixed", "tunable"):
                found[f"{name}.{var.name}"] = (name, var)
    return found


def chosen_parameters(system: System, names: Sequence[str] | None
                      ) -> list[tuple[str, Any]]:
    """The parameters the container exposes: the named ones (``INSTANCE.VAR`` or shell
    patterns), or by default every parameter a binding of the system sets.

    Raises
    ------
    UsageError
        A name that is no parameter of the system, or a pattern matching none.
    """
    settable = _settable_parameters(system)
    if names is None:
        bound = {(a.component, a.variable) for a in system.assignments}
        return [entry for key, entry in settable.items()
                if (entry[0], entry[1].name) in bound]
    chosen: dict[str, tuple[str, Any]] = {}
    for name in names:
        if any(ch in name for ch in "*?["):
            matches = [k for k in settable if fnmatch.fnmatchcase(k, name)]
            if not matches:
                raise UsageError(f"--parameter: pattern '{name}' matches no parameter of "
                                 "the system")
            chosen.update({k: settable[k] for k in matches})
            continue
        if name not in settable:
            split = split_instance_name(name, system.components)
            if split is None:
                raise UsageError(f"--parameter: '{name}' is not INSTANCE.VARIABLE of this "
                                 f"system{did_you_mean(name, list(settable))}")
            owner, var_name = split
            var = system.components[owner].variables.get(var_name)
            if var is not None:
                raise UsageError(f"--parameter: '{name}' is a {var.variability} "
                                 f"{var.causality}, not a parameter (fixed or tunable)")
            # the variable's name alone: a shared "INSTANCE." would make any name look close
            hint = did_you_mean(var_name, [k.split(".", 1)[1] for k, (c, _) in
                                           settable.items() if c == owner], f"{owner}.")
            raise UsageError(f"--parameter: component '{owner}' has no variable "
                             f"'{var_name}'{hint}")
        chosen[name] = settable[name]
    return list(chosen.values())


def _typed(value: Any, var_type: str) -> Any:
    """A start value as the JSON type the runtime hands to ctypes."""
    if value is None:
        return "" if var_type == "String" else 0
    if var_type == "Real":
        return float(value)
    if var_type in ("Integer", "Enumeration"):
        return int(value)
    if var_type == "Boolean":
        return value if isinstance(value, bool) else str(value).lower() in ("true", "1")
    return str(value)


def _check_times(start: float, stop: float | None, step: float,
                 event_times: Sequence[float]) -> int:
    """The step in ticks; the master's checks of the times."""
    for what, value in (("step size", step), ("start time", start),
                        *((("stop time", stop),) if stop is not None else ()),
                        *(("event time", t) for t in event_times)):
        if not (math.isfinite(value) and abs(value) <= MAX_TIME):
            raise UsageError(f"{what} {value!r} must be a finite number of seconds of "
                             f"magnitude at most {MAX_TIME:g}")
    ticks = to_ticks(step)
    if ticks <= 0:
        raise UsageError(f"step size {step!r} s is not a positive number of seconds of at "
                         f"least 1/{TICKS_PER_SECOND} s")
    if stop is not None and not to_ticks(stop) > to_ticks(start):
        raise UsageError(f"stop time {stop!r} must be after the start time {start!r}")
    return ticks


def container_config(system: System, start: float, stop: float | None, step: float,
                     algorithm: str, event_times: Sequence[float],
                     parameters: Sequence[tuple[str, Any]],
                     folders: dict[Path, str]) -> dict[str, Any]:
    """``container.json``: everything the runtime executes (see the module docstring).

    ``folders`` maps each component FMU file to its folder under ``resources/``.
    """
    read, write = io_sets(system, system.columns())
    assigned: dict[str, dict[str, Any]] = {}
    for a in system.assignments:
        assigned.setdefault(a.component, {})[a.variable] = a.value
    fmus: list[dict[str, Any]] = []
    fmu_index: dict[Path, int] = {}
    components = []
    for name in system.order:
        comp = system.components[name]
        if comp.fmu not in fmu_index:
            fmu_index[comp.fmu] = len(fmus)
            fmus.append({"folder": folders[comp.fmu],
                         "model_identifier": comp.model.coSimulation.modelIdentifier})
        variables = comp.variables
        initial: dict[str, list[Any]] = {}
        for var_type, names in write[name].items():
            initial[var_type] = [_typed(assigned.get(name, {}).get(n, variables[n].start),
                                        var_type) for n in names]
        components.append({
            "name": name, "fmu": fmu_index[comp.fmu], "guid": comp.model.guid,
            "read": {t: [variables[n].valueReference for n in names]
                     for t, names in read[name].items()},
            "read_names": read[name],
            "write": {t: [variables[n].valueReference for n in names]
                      for t, names in write[name].items()},
            "initial_inputs": initial,
            "start_values": [[a.type, variables[a.variable].valueReference,
                              _typed(a.value, a.type)]
                             for a in system.assignments if a.component == name],
        })
    connections = []
    for conn in system.connections:
        s_type = system.components[conn.source].variables[conn.source_var].type
        connections.append([conn.source, s_type, read[conn.source][s_type].index(conn.source_var),
                            conn.target, conn.type,
                            write[conn.target][conn.type].index(conn.target_var),
                            conn.scale, conn.offset])
    event_sources = [[name, "Real", read[name]["Real"].index(var)]
                     for name in system.order for var in system.components[name].event_outputs]
    finite = []
    for name in system.order:
        names = read[name].get("Real", [])
        lo = 0
        for index, var in enumerate([*names, "next_event_time"]):
            if index == len(names) or is_event_output(var):
                if index > lo:
                    finite.append([name, lo, index])
                lo = index + 1
    reread = reread_by_settle(system)
    variables: list[dict[str, Any]] = []
    for name, var_name in system.columns():
        var = system.components[name].variables[var_name]
        variables.append({"name": f"{name}.{var_name}", "type": var.type,
                          "causality": "output", "component": name, "buffer": var.type,
                          "index": read[name][var.type].index(var_name),
                          "variability": _output_variability(var)})
    variables.append({"name": "next_event_time", "type": "Real", "causality": "output",
                      "variability": "discrete"})
    exposed = []
    for name, var in parameters:
        value = _typed(assigned.get(name, {}).get(var.name, var.start), var.type)
        exposed.append({"name": f"{name}.{var.name}", "component": name,
                        "fmi_type": var.type, "vr": var.valueReference, "start": value})
        variables.append({"name": f"{name}.{var.name}", "type": var.type,
                          "causality": "parameter", "parameter": len(exposed) - 1,
                          "start": value})
    return {
        "format": runtime.CONFIG_FORMAT,
        "start_time": start, "stop_time": stop, "step_ticks": to_ticks(step),
        "algorithm": algorithm, "event_times": list(event_times),
        "fmus": fmus, "components": components, "order": list(system.order),
        "settle_order": list(system.settle_order),
        "step_reads": [n for n in system.order if n not in reread],
        "connections": connections, "event_sources": event_sources,
        "finite_ranges": finite, "parameters": exposed, "variables": variables,
    }


def _output_variability(var: Any) -> str:
    """The container output's variability: a continuous Real stays continuous, every
    other output (FMI 2.0: non-Real outputs are discrete) is discrete."""
    return "continuous" if var.type == "Real" and var.variability == "continuous" \
        else "discrete"


# -- the model description -------------------------------------------------------------

def _number(value: float) -> str:
    return repr(float(value))


def _start_text(value: Any, var_type: str) -> str:
    if var_type == "Real":
        return _number(value)
    if var_type == "Boolean":
        return "true" if value else "false"
    return str(value)


def _unit_elements(definitions: Element, units: dict[str, Any]) -> None:
    """One ``Unit`` (with its base unit and display units) per unit the container's
    variables use."""
    for unit in units.values():
        element = SubElement(definitions, "Unit", {"name": unit.name})
        base = unit.baseUnit
        if base is not None:
            b = {k: str(int(getattr(base, k))) for k in
                 ("kg", "m", "s", "A", "K", "mol", "cd", "rad") if int(getattr(base, k) or 0)}
            if float(base.factor) != 1.0:
                b["factor"] = _number(base.factor)
            if float(base.offset) != 0.0:
                b["offset"] = _number(base.offset)
            SubElement(element, "BaseUnit", b)
        for display in unit.displayUnits:
            d = {"name": display.name}
            if float(display.factor) != 1.0:
                d["factor"] = _number(display.factor)
            if float(display.offset) != 0.0:
                d["offset"] = _number(display.offset)
            SubElement(element, "DisplayUnit", d)


def _type_elements(types: Element, enumerations: dict[str, Any]) -> None:
    """One enumeration ``SimpleType`` per enumeration the container's variables use."""
    for type_name, items in enumerations.items():
        simple = SubElement(types, "SimpleType", {"name": type_name})
        enumeration = SubElement(simple, "Enumeration")
        for item in items:
            entry = {"name": item.name, "value": str(item.value)}
            if item.description:
                entry["description"] = item.description
            SubElement(enumeration, "Item", entry)


def _scalar_variable(variables: Element, vr: int, entry: dict[str, Any], var: Any,
                     enum_name: str | None, units: dict[str, Any]) -> bool:
    """The ``ScalarVariable`` of container variable ``vr``; True for an output."""
    attributes = {"name": entry["name"], "valueReference": str(vr),
                  "causality": entry["causality"]}
    description = getattr(var, "description", None) if var is not None else None
    output = entry["causality"] == "output"
    if output:
        attributes["variability"] = entry["variability"]
        if entry["name"] == "next_event_time":
            description = ("the next event time of the system [s] (+inf: none): a "
                           "host that lands on it steps as the system's master does")
    else:
        attributes.update(variability="fixed", initial="exact")
    if description:
        attributes["description"] = description
    scalar = SubElement(variables, "ScalarVariable", attributes)
    SubElement(scalar, entry["type"], _typed_attributes(entry, var, enum_name, units))
    return output


def _typed_attributes(entry: dict[str, Any], var: Any, enum_name: str | None,
                      units: dict[str, Any]) -> dict[str, str]:
    """The attributes of a variable's type element: bounds, unit and display unit,
    enumeration type, a parameter's start value."""
    typed: dict[str, str] = {}
    var_type = entry["type"]
    if var is not None and var_type in ("Real", "Integer"):
        low, high = declared_bounds(var)
        if low is not None and math.isfinite(low):
            typed["min"] = _number(low) if var_type == "Real" else str(int(low))
        if high is not None and math.isfinite(high):
            typed["max"] = _number(high) if var_type == "Real" else str(int(high))
    if var_type == "Real":
        unit = "s" if var is None else unit_name(var)
        if unit:
            typed["unit"] = unit
            declared = var.declaredType if var is not None else None
            display = (var.displayUnit or (declared.displayUnit if declared else None)
                       ) if var is not None else None
            if display and any(d.name == display for d in units[unit].displayUnits):
                typed["displayUnit"] = display
    if enum_name is not None:
        typed["declaredType"] = enum_name
    if entry["causality"] == "parameter":
        typed["start"] = _start_text(entry["start"], var_type)
    return typed


def model_description(system: System, config: dict[str, Any], identifier: str,
                      name: str, step: float, guid: str) -> bytes:
    """The container's ``modelDescription.xml``: its variables in the order of
    ``config['variables']`` (value reference = position), with the units and
    enumeration types of the components' variables."""
    attrs = {"fmiVersion": "2.0", "modelName": name, "guid": guid,
             "description": (f"{name}: {len(system.order)} components "
                             f"({', '.join(system.order)}) coupled {config['algorithm']} "
                             f"at {step:g} s, exported by orchestrate"),
             "generationTool": "PythonFMU (orchestrate export)",
             "variableNamingConvention": "structured" if all(
                 _STRUCTURED.fullmatch(v["name"]) for v in config["variables"]) else "flat",
             "numberOfEventIndicators": "0"}
    root = Element("fmiModelDescription", attrs)
    once = any(c.model.coSimulation.canBeInstantiatedOnlyOncePerProcess
               for c in system.components.values())
    SubElement(root, "CoSimulation", {
        "modelIdentifier": identifier, "needsExecutionTool": "true",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "true" if once else "false",
        "canNotUseMemoryManagementFunctions": "true", "canGetAndSetFMUstate": "false",
        "canSerializeFMUstate": "false"})
    exposed = _exposed_variables(system, config)
    units = _unit_definitions(system, exposed)
    if units:
        _unit_elements(SubElement(root, "UnitDefinitions"), units)
    enumerations = _enumeration_types(exposed)
    if enumerations:
        _type_elements(SubElement(root, "TypeDefinitions"), enumerations)
    categories = SubElement(root, "LogCategories")
    for category in _LOG_CATEGORIES:
        SubElement(categories, "Category", {"name": category})
    experiment = {"startTime": _number(config["start_time"]), "stepSize": _number(step)}
    if config["stop_time"] is not None:
        experiment["stopTime"] = _number(config["stop_time"])
    SubElement(root, "DefaultExperiment", experiment)
    variables = SubElement(root, "ModelVariables")
    outputs = [vr + 1 for vr, (entry, _, var, enum_name) in enumerate(exposed)
               if _scalar_variable(variables, vr, entry, var, enum_name, units)]
    structure = SubElement(root, "ModelStructure")
    listed = SubElement(structure, "Outputs")
    for index in outputs:
        SubElement(listed, "Unknown", {"index": str(index), "dependencies": ""})
    initial = SubElement(structure, "InitialUnknowns")
    for index in outputs:
        SubElement(initial, "Unknown", {"index": str(index)})
    return parseString(tostring(root, encoding="UTF-8")).toprettyxml(indent="  ",
                                                                     encoding="UTF-8")


def _exposed_variables(system: System, config: dict[str, Any]
                       ) -> list[tuple[dict[str, Any], str | None, Any, str | None]]:
    """(config entry, component, its variable, enumeration type name) of every container
    variable; component and variable are None for the container's own event output."""
    parameters = config["parameters"]
    found: list[tuple[dict[str, Any], str | None, Any, str | None]] = []
    for entry in config["variables"]:
        component = (entry.get("component") if entry["causality"] == "output"
                     else parameters[entry["parameter"]]["component"])
        var = (None if component is None else
               system.components[component].variables[entry["name"][len(component) + 1:]])
        enum_name = None
        if var is not None and var.type == "Enumeration" and var.declaredType is not None:
            enum_name = f"{component}.{var.declaredType.name}"
        found.append((entry, component, var, enum_name))
    return found


def _unit_definitions(system: System,
                      exposed: list[tuple[dict[str, Any], str | None, Any, str | None]]
                      ) -> dict[str, Any]:
    """Name -> fmpy unit definition of every unit the container's variables use.

    Raises
    ------
    InputError
        Two components define one unit name differently.
    """
    from fmpy.model_description import BaseUnit, Unit

    units: dict[str, Any] = {}
    owners: dict[str, str] = {}
    for _, component, var, _ in exposed:
        if var is None:  # the container's own next_event_time [s]
            name, definition, owner = "s", Unit("s"), "the container"
            definition.baseUnit = BaseUnit()
            definition.baseUnit.s = 1
        else:
            name = unit_name(var) or ""
            if not name:
                continue
            owner = f"component '{component}'"
            definition = next((u for u in system.components[component].model.unitDefinitions
                               if u.name == name), None) or Unit(name)
        if name not in units:
            units[name], owners[name] = definition, owner
        elif _unit_key(units[name]) != _unit_key(definition) and var is not None:
            raise InputError(f"unit '{name}' is defined differently by {owners[name]} and "
                             f"{owner}: the exported FMU can hold one definition per unit "
                             "name")
    return units


def _unit_key(unit: Any) -> tuple[Any, ...]:
    base = unit.baseUnit
    key: tuple[Any, ...] = ()
    if base is not None:
        key = tuple(int(getattr(base, k) or 0) for k in
                    ("kg", "m", "s", "A", "K", "mol", "cd", "rad"))
        key += (float(base.factor), float(base.offset))
    return key + tuple((d.name, float(d.factor), float(d.offset)) for d in unit.displayUnits)


def _enumeration_types(exposed: list[tuple[dict[str, Any], str | None, Any, str | None]]
                       ) -> dict[str, list[Any]]:
    found: dict[str, list[Any]] = {}
    for _, _, var, enum_name in exposed:
        if enum_name is not None and enum_name not in found:
            found[enum_name] = list(var.declaredType.items)
    return found


# -- the archive ------------------------------------------------------------------------

def _pythonfmu_files() -> tuple[list[tuple[str, Path]], list[tuple[str, str, Path]]]:
    """(package modules, (platform, suffix, export library)) of the installed pythonfmu."""
    import pythonfmu

    root = Path(pythonfmu.__file__).parent
    modules = [(p.name, p) for p in sorted(root.glob("*.py"))]
    binaries = [(p.parent.name, p.suffix, p)
                for p in sorted((root / "resources" / "binaries").rglob("*"))
                if p.is_file() and p.suffix in (".so", ".dll", ".dylib")]
    return modules, binaries


def _fmu_entries(fmu: Path, prefix: str) -> list[tuple[str, bytes]]:
    """Every file member of a component FMU, under ``prefix``."""
    entries = []
    with zipfile.ZipFile(fmu) as archive:
        for info in archive.infolist():
            if info.is_dir():
                continue
            member = info.filename.replace("\\", "/").lstrip("/")
            entries.append((f"{prefix}/{member}", archive.read(info)))
    return entries


def _write_zip(target: Path, entries: list[tuple[str, bytes]]) -> None:
    """A reproducible zip (sorted entries, fixed dates), renamed into place."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    partial = Path(name)
    try:
        with os.fdopen(fd, "wb") as raw, zipfile.ZipFile(raw, "w") as archive:
            for arcname, data in sorted(entries):
                info = zipfile.ZipInfo(arcname, date_time=_ZIP_TIME)
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                archive.writestr(info, data)
        os.chmod(partial, 0o644)
        os.replace(partial, target)
    except OSError as err:
        partial.unlink(missing_ok=True)
        raise OutputError(f"{target}: cannot write the FMU: {err.strerror or err}") from None
    except BaseException:
        partial.unlink(missing_ok=True)
        raise


def export_fmu(path: Path | str, output: Path | str, parameters: Sequence[str] | None = None,
               settings: RunSettings | None = None) -> ExportResult:
    """Export the system at ``path`` as one FMI 2.0 co-simulation FMU.

    Parameters
    ----------
    path : Path or str
        ``.ssp`` archive, SSP folder or ``.ssd`` file (as ``orchestrate run`` takes).
    output : Path or str
        The ``.fmu`` to write (replaced atomically).
    parameters : sequence of str, optional
        ``INSTANCE.VAR`` names or shell patterns of the parameters to expose; None:
        every parameter a binding of the system sets.
    settings : RunSettings, optional
        ``step_size``, ``algorithm``, ``stop_time`` (the FMU's DefaultExperiment),
        ``event_times``, ``overrides``, ``parameter_sets`` and
        ``allow_outside_sources``, as for a run.

    Returns
    -------
    ExportResult

    Raises
    ------
    InputError
        Not a system, an invalid one, an unknown parameter, an output that is a folder.
    OutputError
        The FMU cannot be written.
    """
    settings = settings or RunSettings()
    output = Path(output)
    if output.is_dir() or not output.name:
        raise UsageError(f"-o {output}: is a folder; give a file name such as system.fmu")
    identifier = model_identifier(output)
    with open_ssp(path, settings.allow_outside_sources) as desc:
        system = assemble_checked(desc, settings)
        start = desc.start_time if desc.start_time is not None else 0.0
        stop = settings.stop_time if settings.stop_time is not None else desc.stop_time
        step, _, algorithm, _ = stepping(desc, settings)
        if algorithm not in POLICIES:
            raise UsageError(f"algorithm '{algorithm}' is not one of {', '.join(POLICIES)}")
        event_times = [*desc.event_times, *settings.event_times]
        _check_times(start, stop, step, event_times)
        exposed = chosen_parameters(system, parameters)
        folders: dict[Path, str] = {}
        for name in system.order:
            fmu = system.components[name].fmu
            if fmu not in folders:
                stem = re.sub(r"[^A-Za-z0-9_.-]", "_", fmu.stem)
                folders[fmu] = f"fmus/{len(folders)}_{stem}"
        config = container_config(system, start, stop, step, algorithm, event_times,
                                  exposed, folders)
        entries: list[tuple[str, bytes]] = []
        for fmu, folder in folders.items():
            entries += _fmu_entries(fmu, f"resources/{folder}")
        config_bytes = json.dumps(config, indent=1).encode("utf-8")
        runtime_bytes = Path(runtime.__file__).read_bytes()
        binding_bytes = Path(fmi_binding.__file__).read_bytes()
        modules, binaries = _pythonfmu_files()
        digest = hashlib.sha256()
        for part in (config_bytes, runtime_bytes, binding_bytes, identifier.encode(),
                     *(data for _, data in sorted(entries))):
            digest.update(hashlib.sha256(part).digest())
        description_name = desc.name or identifier
        probe = model_description(system, config, identifier, description_name, step, "")
        digest.update(probe)
        guid = "{" + str(uuid.uuid5(GUID_NAMESPACE, digest.hexdigest())) + "}"
        module = f"orchestrate_container_{digest.hexdigest()[:16]}"
        entries += [
            ("modelDescription.xml",
             model_description(system, config, identifier, description_name, step, guid)),
            ("resources/container.json", config_bytes),
            (f"resources/{module}.py", runtime_bytes),
            (f"resources/{module}_fmi.py", binding_bytes),  # the runtime's companion
            ("resources/slavemodule.txt", module.encode()),
        ]
        entries += [(f"resources/pythonfmu/{name}", p.read_bytes()) for name, p in modules]
        entries += [(f"binaries/{platform}/{identifier}{suffix}", p.read_bytes())
                    for platform, suffix, p in binaries]
        _write_zip(output, entries)
    return ExportResult(output, identifier, list(system.order),
                        [v["name"] for v in config["variables"] if v["causality"] == "output"],
                        [p["name"] for p in config["parameters"]], algorithm,
                        config["step_ticks"] / TICKS_PER_SECOND, event_times)
