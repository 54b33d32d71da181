"""Assemble and check a co-simulation system from an SSP description.

:func:`assemble` reads every component's modelDescription (fmpy), resolves every
connection and parameter, converts units, builds the dependency graph from the FMUs'
``ModelStructure`` and returns a :class:`System` — or raises
:class:`~orchestrator.errors.SystemCheckError` listing *all* problems at once.

Ordering rules (documented in docs/orchestrator.md):

* Gauss–Seidel order: the strongly connected components of the component graph
  (A → B when an output of A feeds an input of B) in topological order; inside a
  feedback loop, the SSD's document order.
* Feedthrough ("settle") order: the components whose outputs depend directly on
  inputs, in the topological order of the port graph; a cycle in that graph is an
  algebraic loop, which is refused.
"""

from __future__ import annotations

import math
import re
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fmpy
from fmpy.model_description import ModelDescription, ModelVariable

from .diagnostics import VALUES_TOOL, allowed_values
from .errors import InputError, SystemCheckError, did_you_mean
from .ssp.archive import read_fmu_description
from .ssp.reader import ConnectionDecl, ParameterBindingDecl, ParameterValue, SystemDescription
from .ssp.units import Unit, definition_problem, from_fmpy
from .values import parse_decimal

EVENT_OUTPUT = "next_event_time"


def is_event_output(name: str) -> bool:
    """Whether output ``name`` announces event times (``next_event_time`` or
    ``<prefix>.next_event_time``); +inf there means "no event", not a failure."""
    return name == EVENT_OUTPUT or name.endswith("." + EVENT_OUTPUT)
SETTABLE_CAUSALITIES = ("parameter", "input")
#: FMI 2.0 causality -> the SSD connector kinds that may stand for such a variable
#: (``inout`` is SSP's kind for a connector that is both; FMI 2.0 has no such causality).
CONNECTOR_KINDS = {"input": ("input", "inout"), "output": ("output", "inout"),
                   "parameter": ("parameter",),
                   "calculatedParameter": ("calculatedParameter",)}
# FMI 2.0 fmi2Integer (and Enumeration values) is a 32-bit signed integer.
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


@dataclass
class Component:
    """One FMU instance of the system.

    Attributes
    ----------
    name : str
        Instance name (the SSD component name).
    fmu : Path
        The FMU archive.
    model : fmpy ModelDescription
    variables : dict
        Name -> fmpy ``ModelVariable``.
    feedthrough : dict
        Output name -> names of the inputs it depends on directly.
    allowed : dict
        Variable name -> the only values the FMU accepts for it (its vendor annotation
        :data:`orchestrator.diagnostics.VALUES_TOOL`), checked like a range.
    """

    name: str
    fmu: Path
    model: ModelDescription
    variables: dict[str, ModelVariable]
    units: dict[str, Unit]
    feedthrough: dict[str, list[str]] = field(default_factory=dict)
    allowed: dict[str, tuple[int, ...]] = field(default_factory=dict)

    @property
    def outputs(self) -> list[ModelVariable]:
        return [v for v in self.model.modelVariables if v.causality == "output"]

    @property
    def event_outputs(self) -> list[str]:
        return [v.name for v in self.outputs if v.type == "Real"
                and is_event_output(v.name)]


@dataclass(frozen=True)
class Connection:
    """A checked connection: ``target = scale * source + offset`` (units included)."""

    source: str
    source_var: str
    target: str
    target_var: str
    type: str
    scale: float
    offset: float
    origin: str


@dataclass(frozen=True)
class Assignment:
    """A parameter or start value to set before initialization."""

    component: str
    variable: str
    type: str
    value: Any
    origin: str


@dataclass
class System:
    """A checked system, ready to be executed by :class:`orchestrator.master.Master`."""

    description: SystemDescription
    components: dict[str, Component]
    connections: list[Connection]
    assignments: list[Assignment]
    order: list[str]
    settle_order: list[str]
    warnings: list[str] = field(default_factory=list)
    """Suspicious but valid constructs (one line each), e.g. a connection that drops a
    unit; listed by ``orchestrate validate`` and in the run record."""

    def columns(self) -> list[tuple[str, str]]:
        """Every output of every component, in component order: (instance, variable)."""
        return [(name, v.name) for name in self.order for v in self.components[name].outputs]


# -- helpers ---------------------------------------------------------------------------

def split_instance_name(name: str, instances: Iterable[str]) -> tuple[str, str] | None:
    """'motor.shaft.speed' -> ('motor', 'shaft.speed'): the longest instance prefix wins
    (variable names may contain dots themselves); None if no instance matches."""
    owner = next((c for c in sorted(instances, key=len, reverse=True)
                  if name.startswith(c + ".")), None)
    return None if owner is None else (owner, name[len(owner) + 1:])


def unit_name(variable: ModelVariable) -> str | None:
    """The unit a Real variable declares, itself or through its declaredType."""
    if variable.type != "Real":
        return None
    declared = variable.declaredType
    return variable.unit or (declared.unit if declared is not None else None) or None


def _unit_of(component: Component, variable: ModelVariable) -> Unit | None:
    """The variable's unit from its FMU's UnitDefinitions; a unit name the FMU does not
    define is known by name only; None when the variable has no unit."""
    name = unit_name(variable)
    if not name:
        return None
    return component.units.get(name) or Unit(name, (), defined=False)


def declared_bounds(variable: ModelVariable) -> tuple[float | None, float | None]:
    """(min, max) of a Real, Integer or Enumeration variable, from the variable or else
    its declaredType; None where no bound is declared."""
    declared = variable.declaredType
    bounds = []
    for key in ("min", "max"):
        text = getattr(variable, key, None)
        if text is None and declared is not None:
            text = getattr(declared, key, None)
        try:
            bounds.append(None if text is None else float(text))
        except ValueError:
            bounds.append(None)  # fmpy validated the XML; never reached for a valid FMU
    return bounds[0], bounds[1]


def _range_problems(value: Any, var: ModelVariable, unit: str | None, where: str,
                    allowed: tuple[int, ...] = ()) -> list[str]:
    """Every declared bound ``value`` violates (min/max, Enumeration items, the values
    ``allowed`` by the FMU's annotation), one line each; ``value`` is already in the
    variable's unit."""
    found: list[str] = []
    if var.type not in ("Real", "Integer", "Enumeration") or value is None:
        return found
    low, high = declared_bounds(var)
    suffix = f" {unit}" if unit else ""
    if low is not None and value < low:
        found.append(f"{where}: value {value!r}{suffix} is below the minimum {low:g}{suffix}")
    if high is not None and value > high:
        found.append(f"{where}: value {value!r}{suffix} is above the maximum {high:g}{suffix}")
    if allowed and not found and value not in allowed:  # within min/max, not in the set
        values = ", ".join(str(v) for v in allowed)
        found.append(f"{where}: value {value!r} is not one of the values the FMU accepts "
                     f"({values})")
    declared = var.declaredType
    if var.type == "Enumeration" and declared is not None and declared.items:
        allowed = {int(item.value): item.name for item in declared.items}
        if value not in allowed:
            items = ", ".join(f"{v} ({n})" for v, n in sorted(allowed.items()))
            found.append(f"{where}: value {value!r} is not an item of enumeration "
                         f"'{declared.name}' ({items})")
    return found


def _items(var: ModelVariable) -> dict[str, int]:
    """Item name -> value of an Enumeration variable's declared type ({} if none)."""
    declared = var.declaredType
    return {item.name: int(item.value) for item in (declared.items if declared else [])}


def _enumeration_item(text: str, var: ModelVariable, where: str, problems: list[str]) -> Any:
    """An Enumeration value given as text: an item name -> its value; an integer literal
    is left to :func:`_coerce` (and the range check); anything else is a problem."""
    items = _items(var)
    name = text.strip()
    if name in items:
        return items[name]
    try:
        int(name)
    except ValueError:
        listed = ", ".join(f"{v} ({n})" for n, v in sorted(items.items(), key=lambda i: i[1]))
        problems.append(f"{where}: value {text!r} is not an item of enumeration "
                        f"'{var.declaredType.name if var.declaredType else '?'}' ({listed})")
    return text


#: An integer as text: ASCII digits with an optional sign, blanks around it.
_INTEGER = re.compile(r"[ \t]*[+-]?[0-9]+[ \t]*")


def _coerce(value: Any, var_type: str, where: str, problems: list[str]) -> Any:
    try:
        if var_type == "Real":
            if isinstance(value, bool):
                raise ValueError
            # Text is read as a CSV reader reads it ("1_5" is not 15).
            number = parse_decimal(value) if isinstance(value, str) else float(value)
            if not math.isfinite(number):
                problems.append(f"{where}: value {number!r} is not a finite number")
            return number
        if var_type in ("Integer", "Enumeration"):
            if isinstance(value, float):
                if not value.is_integer():
                    raise ValueError
                value = int(value)
            if isinstance(value, bool):
                raise ValueError
            if isinstance(value, str) and not _INTEGER.fullmatch(value):
                raise ValueError  # int() takes "1_5" and any script's digits too
            number = int(value)
            if not INT32_MIN <= number <= INT32_MAX:
                problems.append(f"{where}: value {number} is outside the 32-bit range of "
                                f"FMI 2.0 {var_type} [{INT32_MIN}, {INT32_MAX}]")
            return number
        if var_type == "Boolean":
            if isinstance(value, str):
                lowered = value.strip().lower()
                if lowered not in ("true", "false", "1", "0"):
                    raise ValueError
                return lowered in ("true", "1")
            return bool(value)
        return str(value)
    except (TypeError, ValueError, OverflowError):
        problems.append(f"{where}: value {value!r} does not fit type {var_type}")
        return None


def _strongly_connected(nodes: Sequence[str], edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components (Tarjan) in topological order, ties by document
    order."""
    return _condensation_order(nodes, edges, _tarjan(nodes, edges))


def _tarjan(nodes: Sequence[str], edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of the graph, each in document order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    result: list[list[str]] = []
    counter = [0]

    def visit(node: str) -> None:
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for succ in sorted(edges.get(node, ()), key=nodes.index):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            group = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                group.append(top)
                if top == node:
                    break
            result.append(sorted(group, key=nodes.index))

    for node in nodes:
        if node not in index:
            visit(node)
    return result


def _condensation_order(nodes: Sequence[str], edges: dict[str, set[str]],
                        result: list[list[str]]) -> list[list[str]]:
    """The components ``result`` in topological order of the condensation; among
    ready groups, document order first."""
    group_of = {n: i for i, g in enumerate(result) for n in g}
    succ: dict[int, set[int]] = {i: set() for i in range(len(result))}
    indegree = dict.fromkeys(range(len(result)), 0)
    for node, targets in edges.items():
        for target in targets:
            a, b = group_of[node], group_of[target]
            if a != b and b not in succ[a]:
                succ[a].add(b)
                indegree[b] += 1
    first = {i: min(nodes.index(n) for n in g) for i, g in enumerate(result)}
    ready = sorted((i for i, d in indegree.items() if d == 0), key=first.get)
    ordered: list[list[str]] = []
    while ready:
        current = ready.pop(0)
        ordered.append(result[current])
        for nxt in succ[current]:
            indegree[nxt] -= 1
            if indegree[nxt] == 0:
                ready.append(nxt)
        ready.sort(key=first.get)
    return ordered


def _find_cycle(nodes: Iterable[tuple[str, str]],
                edges: dict[tuple[str, str], list[tuple[str, str]]]) -> list[tuple[str, str]]:
    """A cycle in the port graph as a list of ports, or [] if it is acyclic."""
    state: dict[tuple[str, str], int] = {}
    path: list[tuple[str, str]] = []

    def visit(node: tuple[str, str]) -> list[tuple[str, str]]:
        state[node] = 1
        path.append(node)
        for succ in edges.get(node, []):
            if state.get(succ) == 1:
                return path[path.index(succ):] + [succ]
            if succ not in state:
                found = visit(succ)
                if found:
                    return found
        state[node] = 2
        path.pop()
        return []

    for node in nodes:
        if node not in state:
            found = visit(node)
            if found:
                return found
    return []


def _topological_ports(nodes: list[tuple[str, str]],
                       edges: dict[tuple[str, str], list[tuple[str, str]]]
                       ) -> list[tuple[str, str]]:
    indegree = {n: 0 for n in nodes}
    for succs in edges.values():
        for s in succs:
            indegree[s] += 1
    ready = [n for n in nodes if indegree[n] == 0]
    ordered: list[tuple[str, str]] = []
    while ready:
        node = ready.pop(0)
        ordered.append(node)
        for s in edges.get(node, []):
            indegree[s] -= 1
            if indegree[s] == 0:
                ready.append(s)
    return ordered


# -- assembly ---------------------------------------------------------------------

def _missing_binary(fmu: Path, model_identifier: str) -> str | None:
    """Why the FMU cannot run on this platform (no ``binaries/<platform>/<model
    identifier><extension>`` member), or None. Read from the archive's member list: the
    library is not loaded."""
    wanted = f"binaries/{fmpy.platform}/{model_identifier}{fmpy.sharedLibraryExtension}"
    try:
        with zipfile.ZipFile(fmu) as archive:
            names = {n.replace("\\", "/") for n in archive.namelist()}
    except (OSError, zipfile.BadZipFile):
        return None  # fmpy has read its model description: reported elsewhere if broken
    if wanted in names:
        return None
    platforms = sorted({n.split("/")[1] for n in names
                        if n.startswith("binaries/") and n.count("/") >= 2 and n.split("/")[1]})
    has = f"it has binaries for {', '.join(platforms)}" if platforms else "it has no binaries"
    return (f"has no binary for this platform ({fmpy.platform}): '{wanted}' is missing; "
            f"{has}")


def load_component(name: str, fmu: Path, problems: list[str], origin: str) -> Component | None:
    """Read and check one FMU's model description; problems are appended."""
    if not fmu.is_file():
        problems.append(f"{origin}: component '{name}': FMU '{fmu.name}' not found")
        return None
    try:
        model = read_fmu_description(fmu, fmu.name)  # checked members, reason in full
    except Exception as err:  # fmpy raises many types for a broken FMU
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        problems.append(f"{origin}: component '{name}': invalid FMU '{fmu.name}': {first}")
        return None
    if model.fmiVersion != "2.0":
        problems.append(f"{origin}: component '{name}': FMI {model.fmiVersion} is not "
                        "supported (FMI 2.0 co-simulation only)")
        return None
    if model.coSimulation is None:
        problems.append(f"{origin}: component '{name}': FMU has no co-simulation interface")
        return None
    missing = _missing_binary(fmu, model.coSimulation.modelIdentifier)
    if missing:  # the other checks of the component still run: every problem at once
        problems.append(f"{origin}: component '{name}': FMU '{fmu.name}' {missing}")
    units: dict[str, Unit] = {}
    for definition in model.unitDefinitions:
        unit = from_fmpy(definition)
        problem = definition_problem(unit.factor, unit.offset)
        if problem:
            problems.append(f"{origin}: component '{name}': FMU '{fmu.name}' UnitDefinitions "
                            f"unit '{unit.name}': {problem}")
            continue
        units[unit.name] = unit
    component = Component(name, fmu, model, {v.name: v for v in model.modelVariables}, units)
    try:
        component.allowed = allowed_values(fmu)
    except InputError as err:
        problems.append(f"{origin}: component '{name}': {err}")
        return None
    for variable in component.allowed:
        var = component.variables.get(variable)
        if var is None or var.type not in ("Integer", "Enumeration"):
            what = "is not a variable" if var is None else f"is a {var.type}"
            problems.append(f"{origin}: component '{name}': FMU '{fmu.name}' "
                            f"{VALUES_TOOL} lists '{variable}', which {what}, not an Integer")
            return None
    inputs = [v.name for v in model.modelVariables if v.causality == "input"]
    declared = {u.variable.name: u for u in model.outputs}
    for output in component.outputs:
        unknown = declared.get(output.name)
        if unknown is None or unknown.dependencies is None:
            component.feedthrough[output.name] = list(inputs)  # FMI 2.0: depends on all
        else:
            component.feedthrough[output.name] = [d.name for d in unknown.dependencies
                                                  if d.causality == "input"]
    return component


def bind_values(system_desc: SystemDescription, components: dict[str, Component],
                 bindings: list[tuple[str | None, ParameterBindingDecl]],
                 problems: list[str], value_problems: dict[str, int] | None = None
                 ) -> list[Assignment]:
    """Resolve parameter values; later entries override earlier ones.

    Every value is checked for its type and unit where it is bound; the declared range
    (min/max, Enumeration items) is checked on the value that is finally applied, so a
    later binding (``--set``) can replace an out-of-range value of a file. Every
    problem of a value (an unknown or unsettable name, a wrong type or unit, a range) is
    counted in ``value_problems`` under the component it belongs to (``""``: a name that
    names no component), so a caller can tell them from problems of the structure.
    """
    resolved: dict[tuple[str, str], tuple[Assignment, str]] = {}
    for scope, binding in bindings:
        for value in binding.values:
            before = len(problems)
            target = _resolve_name(scope, value, components, system_desc.components, problems)
            if target is None:
                _count(value_problems, _owner(scope, value, system_desc.components),
                       len(problems) - before)
                continue
            comp, var = target
            assignment = _assignment(comp, var, value, binding, system_desc, problems)
            _count(value_problems, comp.name, len(problems) - before)
            if assignment is not None:
                where = f"{value.origin} -> {comp.name}.{var.name}"
                # Re-insert so that problems come in the order of the values applied.
                resolved.pop((comp.name, var.name), None)
                resolved[(comp.name, var.name)] = (assignment, where)
    checked = []
    for (comp_name, var_name), (assignment, where) in resolved.items():
        comp = components[comp_name]
        var = comp.variables[var_name]
        unit = _unit_of(comp, var)
        found = _range_problems(assignment.value, var, unit.name if unit else None, where,
                                comp.allowed.get(var_name, ()))
        if found:
            problems += found
            _count(value_problems, comp_name, len(found))
        else:
            checked.append(assignment)
    return checked


def _owner(scope: str | None, value: ParameterValue, declared: Iterable[str]) -> str:
    """The component a value is meant for (``""`` when its name names none)."""
    if scope is not None:
        return scope
    split = split_instance_name(value.name, declared)
    return split[0] if split is not None else ""


def _count(counts: dict[str, int] | None, component: str, found: int) -> None:
    if counts is not None and found:
        counts[component] = counts.get(component, 0) + found


def _settable_names(components: dict[str, Component]) -> list[str]:
    """``INSTANCE.VAR`` of every variable a value may be given to (the suggestions for a
    mistyped name)."""
    return [f"{name}.{var.name}" for name, comp in components.items()
            for var in comp.variables.values()
            if var.causality in SETTABLE_CAUSALITIES
            or (var.initial in ("exact", "approx") and var.variability != "constant")]


def _resolve_name(scope: str | None, value: ParameterValue, components: dict[str, Component],
                  declared: Iterable[str], problems: list[str]
                  ) -> tuple[Component, ModelVariable] | None:
    if scope is not None:
        comp = components[scope]
        name = value.name
    else:
        split = split_instance_name(value.name, declared)
        if split is None:
            hint = did_you_mean(value.name, _settable_names(components))
            problems.append(f"{value.origin}: '{value.name}' names no component of the "
                            f"system{hint}")
            return None
        owner, name = split
        if owner not in components:
            return None  # its FMU failed to load: already reported
        comp = components[owner]
    var = comp.variables.get(name)
    if var is None:
        # the variable's name alone: a shared "INSTANCE." would make any name look close
        hint = did_you_mean(name, [n.split(".", 1)[1] for n in
                                   _settable_names({comp.name: comp})], f"{comp.name}.")
        problems.append(f"{value.origin}: component '{comp.name}' has no variable "
                        f"'{name}'{hint}")
        return None
    settable = (var.causality in SETTABLE_CAUSALITIES
                or (var.initial in ("exact", "approx") and var.variability != "constant"))
    if not settable:
        problems.append(f"{value.origin}: '{comp.name}.{name}' (causality {var.causality}) "
                        "cannot be set before initialization")
        return None
    return comp, var


def _assignment(comp: Component, var: ModelVariable, value: ParameterValue,
                binding: ParameterBindingDecl | None, desc: SystemDescription,
                problems: list[str]) -> Assignment | None:
    """The value to set: coerced to the variable's type (finite, 32-bit integers) and
    converted from the value's unit to the variable's; None (and every problem appended)
    otherwise. The declared range is checked by :func:`bind_values`."""
    where = f"{value.origin} -> {comp.name}.{var.name}"
    if value.type != "text" and value.type != var.type and (value.type, var.type) not in (
            ("Integer", "Real"), ("Integer", "Enumeration")):
        # e.g. ssv:Real 1.5 for a String (silently "1.5") or ssv:String for a Boolean
        problems.append(f"{where}: an ssv:{value.type} value cannot set {var.type} variable "
                        f"'{comp.name}.{var.name}'")
        return None
    before = len(problems)
    raw = value.value
    if var.type == "Enumeration" and isinstance(raw, str):
        raw = _enumeration_item(raw, var, where, problems)
        if len(problems) > before:
            return None
    converted = _coerce(raw, var.type, where, problems)
    if len(problems) > before:
        return None
    target_unit = _unit_of(comp, var)
    if value.unit:
        source_unit = ((binding.units.get(value.unit) if binding else None)
                       or desc.units.get(value.unit) or comp.units.get(value.unit))
        if (source_unit is None and target_unit is not None
                and target_unit.name == value.unit):
            source_unit = target_unit  # named by the FMU itself without a definition
        if source_unit is None:
            problems.append(f"{where}: unit '{value.unit}' is not defined (no ssv:Unit, "
                            f"ssd:Unit or UnitDefinitions unit of {comp.fmu.name} has "
                            "that name)")
            return None
        if target_unit is None:
            problems.append(f"{where}: value {value.value!r} has unit '{value.unit}' but "
                            f"'{comp.name}.{var.name}' has no unit: give the variable a "
                            "unit or the value none (it would be applied as a plain number)")
            return None
        if not source_unit.compatible(target_unit):
            problems.append(f"{where}: unit '{value.unit}' ({source_unit.describe()}) is "
                            f"incompatible with '{target_unit.name}' "
                            f"({target_unit.describe()})")
            return None
        scale, shift = source_unit.conversion_to(target_unit)
        converted = scale * converted + shift
        if not math.isfinite(converted):
            problems.append(f"{where}: value {value.value!r} {value.unit} is "
                            f"{converted!r} in '{target_unit.name}' (not finite)")
            return None
    return Assignment(comp.name, var.name, var.type, converted, value.origin)


def _end_units(desc: SystemDescription, comp: Component, var: ModelVariable,
               ) -> tuple[Unit | None, Unit | None]:
    """(FMU variable unit, SSD connector unit) of one connection end; a connector unit
    is only used when it is defined and compatible (checked in :func:`_check_connectors`)."""
    fmu_unit = _unit_of(comp, var)
    connector = _connector_unit(desc, comp, var.name)
    if connector is None or fmu_unit is None or not connector.compatible(fmu_unit):
        return fmu_unit, None
    return fmu_unit, connector


def _connection_warning(where: str, src: str, src_unit: Unit | None, dst: str,
                        dst_unit: Unit | None) -> str | None:
    """The warning for a Real connection that has a unit on exactly one side."""
    if (src_unit is None) == (dst_unit is None):
        return None
    unit = src_unit or dst_unit
    if unit is not None and unit.is_plain_number:
        return None
    with_unit, without = (src, dst) if src_unit is not None else (dst, src)
    return (f"{where}: '{with_unit}' has unit '{unit.name}' but '{without}' has none: "  # type: ignore[union-attr]
            "the number is passed unchanged; give both a unit or set "
            'suppressUnitConversion="true"')


def _check_connections(desc: SystemDescription, components: dict[str, Component],
                       problems: list[str], warnings: list[str]) -> list[Connection]:
    connections: list[Connection] = []
    fed: dict[tuple[str, str], str] = {}
    for decl in desc.connections:
        where = f"{decl.origin} connection {decl.label}"
        ends = [_connection_end(desc, components, element, connector, role, where, problems)
                for element, connector, role in (
                    (decl.start_element, decl.start_connector, "start"),
                    (decl.end_element, decl.end_connector, "end"))]
        if None in ends:
            continue
        (src, src_var), (dst, dst_var) = ends  # type: ignore[misc]
        _check_kinds(where, src, src_var, dst, dst_var, problems)
        key = (dst.name, dst_var.name)
        if key in fed:
            problems.append(f"{where}: input '{dst.name}.{dst_var.name}' is already fed by "
                            f"{fed[key]}")
        fed[key] = decl.label
        scale, offset = _conversion(desc, decl, where, src, src_var, dst, dst_var, problems,
                                    warnings)
        connections.append(Connection(src.name, src_var.name, dst.name, dst_var.name,
                                      dst_var.type, scale, offset, decl.origin))
    return connections


def _connection_end(desc: SystemDescription, components: dict[str, Component],
                    element: str, connector: str, role: str, where: str,
                    problems: list[str]) -> tuple[Component, ModelVariable] | None:
    """One end of a connection as (component, variable); None (a problem noted) when
    it names no component or variable. An SSD connector type that differs from the
    FMU's is noted too."""
    comp = components.get(element)
    if comp is None:
        if element not in desc.components:
            problems.append(f"{where}: {role} element '{element}' is not a component")
        return None
    var = comp.variables.get(connector)
    if var is None:
        problems.append(f"{where}: component '{element}' has no variable '{connector}'")
        return None
    ssd_connector = desc.components[element].connectors.get(connector)
    if ssd_connector is not None and ssd_connector.type not in (None, var.type):
        problems.append(f"{where}: SSD connector type {ssd_connector.type} differs "
                        f"from the FMU's {var.type} for '{element}.{connector}'")
    return comp, var


def _check_kinds(where: str, src: Component, src_var: ModelVariable, dst: Component,
                 dst_var: ModelVariable, problems: list[str]) -> None:
    """Causalities and types of a connection's ends (an output or parameter feeds an
    input of the same type, an Integer feeds a Real, enumerations with the same items)."""
    if src_var.causality not in ("output", "parameter", "calculatedParameter"):
        problems.append(f"{where}: start '{src.name}.{src_var.name}' has causality "
                        f"'{src_var.causality}' (needs output or parameter)")
    if dst_var.causality != "input":
        problems.append(f"{where}: end '{dst.name}.{dst_var.name}' has causality "
                        f"'{dst_var.causality}' (needs input)")
    compatible = (src_var.type == dst_var.type
                  or (src_var.type == "Integer" and dst_var.type == "Real"))
    if not compatible:
        problems.append(f"{where}: type {src_var.type} cannot feed type {dst_var.type}")
    elif src_var.type == "Enumeration" and _items(src_var) != _items(dst_var):
        names = [v.declaredType.name if v.declaredType else "?" for v in (src_var, dst_var)]
        problems.append(f"{where}: enumeration '{names[0]}' of '{src.name}.{src_var.name}' "
                        f"has other items than enumeration '{names[1]}' of "
                        f"'{dst.name}.{dst_var.name}'")


def _conversion(desc: SystemDescription, decl: ConnectionDecl, where: str, src: Component,
                src_var: ModelVariable, dst: Component, dst_var: ModelVariable,
                problems: list[str], warnings: list[str]) -> tuple[float, float]:
    """(scale, offset) of a connection: target = scale * source + offset, from the
    units of its ends and its LinearTransformation.

    target = after(factor * before(source) + offset): ``before`` converts the source's
    unit to the unit the transformation acts in (the end connector's unit, else the end
    variable's), ``after`` from there to the end variable's unit.
    """
    before, after = (1.0, 0.0), (1.0, 0.0)
    if (dst_var.type == "Real" and src_var.type == "Real"
            and not decl.suppress_unit_conversion):
        src_unit, _ = _end_units(desc, src, src_var)
        dst_unit, dst_connector = _end_units(desc, dst, dst_var)
        middle = dst_connector or dst_unit
        if src_unit is not None and middle is not None:
            if not src_unit.compatible(middle):
                problems.append(f"{where}: unit '{src_unit.name}' ({src_unit.describe()}) "
                                f"is incompatible with '{middle.name}' "
                                f"({middle.describe()})")
            else:
                before = src_unit.conversion_to(middle)
                if dst_connector is not None and dst_unit is not None:
                    after = dst_connector.conversion_to(dst_unit)
        warning = _connection_warning(where, f"{src.name}.{src_var.name}", src_unit,
                                      f"{dst.name}.{dst_var.name}", dst_unit)
        if warning:
            warnings.append(warning)
    factor, shift = 1.0, 0.0
    if decl.transform is not None:
        if dst_var.type != "Real":
            problems.append(f"{where}: LinearTransformation needs Real connectors")
        factor, shift = decl.transform.factor, decl.transform.offset
    scale = after[0] * factor * before[0]
    offset = after[0] * (factor * before[1] + shift) + after[1]
    if not (math.isfinite(scale) and math.isfinite(offset)):
        problems.append(f"{where}: unit conversion and LinearTransformation give "
                        f"target = {scale!r} * source + {offset!r} (not finite)")
    return scale, offset


def _connector_unit(desc: SystemDescription, comp: Component, connector: str) -> Unit | None:
    """The unit an SSD connector declares, from ``ssd:Units`` else the FMU's
    UnitDefinitions; None if it declares none or an undefined one."""
    decl = desc.components[comp.name].connectors.get(connector)
    if decl is None or not decl.unit:
        return None
    return desc.units.get(decl.unit) or comp.units.get(decl.unit)


def _check_connectors(desc: SystemDescription, comp: Component, problems: list[str]) -> None:
    """Every SSD connector of ``comp`` names an FMU variable; a connector unit is defined,
    and the variable has a compatible unit."""
    decl = desc.components[comp.name]
    for connector in decl.connectors.values():
        var = comp.variables.get(connector.name)
        where = f"{decl.origin}: connector '{comp.name}.{connector.name}'"
        if var is None:
            problems.append(f"{where} is not a variable of {decl.source.name}")
            continue
        allowed = CONNECTOR_KINDS.get(var.causality, ())
        if connector.kind and connector.kind not in allowed:
            problems.append(f"{where}: kind '{connector.kind}' contradicts the FMU variable's "
                            f"causality '{var.causality}'"
                            + (f" (expected kind {' or '.join(repr(k) for k in allowed)})"
                               if allowed else " (it cannot be a connector)"))
        if not connector.unit:
            continue
        unit = _connector_unit(desc, comp, connector.name)
        fmu_unit = _unit_of(comp, var)
        if unit is None and fmu_unit is not None and fmu_unit.name == connector.unit:
            continue  # the FMU names the unit without defining it: the same name
        if unit is None:
            problems.append(f"{where}: unit '{connector.unit}' is not defined (no ssd:Unit "
                            f"or UnitDefinitions unit of {decl.source.name} has that name)")
        elif fmu_unit is None:
            problems.append(f"{where} has unit '{connector.unit}' but FMU variable "
                            f"'{var.name}' of {decl.source.name} has no unit")
        elif not unit.compatible(fmu_unit):
            problems.append(f"{where}: unit '{connector.unit}' ({unit.describe()}) is "
                            f"incompatible with the FMU variable's '{fmu_unit.name}' "
                            f"({fmu_unit.describe()})")


def _check_single_instance(components: dict[str, Component], desc: SystemDescription,
                           problems: list[str]) -> None:
    """An FMU declaring ``canBeInstantiatedOnlyOncePerProcess="true"`` (by its GUID: the
    same FMU however many copies of the file) may be used by one component only."""
    users: dict[str, list[Component]] = {}
    for comp in components.values():
        if comp.model.coSimulation.canBeInstantiatedOnlyOncePerProcess:
            users.setdefault(comp.model.guid, []).append(comp)
    for group in users.values():
        if len(group) > 1:
            names = ", ".join(f"'{c.name}'" for c in group)
            problems.append(f"{desc.components[group[1].name].origin}: components {names} "
                            f"all instantiate FMU '{group[0].fmu.name}', which declares "
                            'canBeInstantiatedOnlyOncePerProcess="true" (one instance per '
                            "process)")


def _bindings_in_order(desc: SystemDescription, components: dict[str, Component],
                       extra_bindings: Sequence[ParameterBindingDecl],
                       overrides: Sequence[tuple[str, str]]
                       ) -> list[tuple[str | None, ParameterBindingDecl]]:
    """Every parameter binding as (component or None for system level, binding), the
    later taking precedence: the components' own, the SSD's system level, the extra
    parameter sets, then the ``--set`` values."""
    bindings: list[tuple[str | None, ParameterBindingDecl]] = []
    for name, decl in desc.components.items():
        if name in components:
            bindings += [(name, b) for b in decl.bindings]
    bindings += [(None, b) for b in desc.system_bindings]  # system level takes precedence
    bindings += [(None, b) for b in extra_bindings]
    cli_values = []
    for name, text in overrides:
        cli_values.append(ParameterValue(name, "text", text, None, f"--set {name}={text}"))
    if cli_values:
        bindings.append((None, ParameterBindingDecl("--set", cli_values)))
    return bindings


def assemble(desc: SystemDescription,
             extra_bindings: Sequence[ParameterBindingDecl] = (),
             overrides: Sequence[tuple[str, str]] = ()) -> System:
    """Check everything and return the executable system.

    Parameters
    ----------
    desc : SystemDescription
        From :func:`orchestrator.ssp.reader.read_ssd`.
    extra_bindings : sequence of ParameterBindingDecl
        System-level parameter sets (``--parameter-set``), applied after the SSD's.
    overrides : sequence of (name, text)
        ``--set INSTANCE.VAR=VALUE`` pairs, applied last; text parsed by variable type.
    """
    problems: list[str] = []
    warnings: list[str] = []
    components: dict[str, Component] = {}
    for name, decl in desc.components.items():
        comp = load_component(name, decl.source, problems, decl.origin)
        if comp is not None:
            components[name] = comp
            _check_connectors(desc, comp, problems)
    _check_single_instance(components, desc, problems)
    connections = _check_connections(desc, components, problems, warnings)

    bindings = _bindings_in_order(desc, components, extra_bindings, overrides)
    value_problems: dict[str, int] = {}
    assignments = bind_values(desc, components, bindings, problems, value_problems)

    names = [n for n in desc.components if n in components]
    edges: dict[str, set[str]] = {n: set() for n in names}
    port_edges: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for conn in connections:
        edges[conn.source].add(conn.target)
        port_edges.setdefault((conn.source, conn.source_var), []).append(
            (conn.target, conn.target_var))
    for comp in components.values():
        for output, inputs in comp.feedthrough.items():
            for inp in inputs:
                port_edges.setdefault((comp.name, inp), []).append((comp.name, output))
    ports = sorted({p for p in port_edges} | {s for v in port_edges.values() for s in v},
                   key=lambda p: (names.index(p[0]) if p[0] in names else -1, p[1]))
    cycle = _find_cycle(ports, port_edges)
    if cycle:
        loop = " -> ".join(f"{c}.{v}" for c, v in cycle)
        problems.append(f"algebraic loop (direct feedthrough cycle): {loop}; declare the "
                        "real output dependencies in the FMUs' ModelStructure or break the loop")
    if len(problems) > sum(value_problems.values()):
        raise SystemCheckError(problems)

    order = [n for group in _strongly_connected(names, edges) for n in group]
    connected_inputs = {(c.target, c.target_var) for c in connections}
    settle: list[str] = []
    for comp_name, var in _topological_ports(ports, port_edges):
        comp = components[comp_name]
        deps = comp.feedthrough.get(var)
        if deps and any((comp_name, d) in connected_inputs for d in deps):
            if not settle or settle[-1] != comp_name:
                settle.append(comp_name)
    system = System(desc, components, connections, assignments, order, settle, warnings)
    if problems:  # problems of values only: the structure is sound (see SystemCheckError)
        raise SystemCheckError(problems, system, frozenset(value_problems) - {""})
    return system
