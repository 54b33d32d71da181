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
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fmpy
from fmpy.model_description import ModelDescription, ModelVariable

from .diagnostics import VALUES_TOOL, allowed_values
from .errors import InputError, SystemCheckError
from .ssp.archive import read_fmu_description
from .ssp.reader import ConnectionDecl, ParameterBindingDecl, SystemDescription
from .ssp.units import Unit, definition_problem, from_fmpy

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


def unit_of(component: Component, variable: ModelVariable) -> Unit | None:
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


def enumeration_items(var: ModelVariable) -> dict[str, int]:
    """Item name -> value of an Enumeration variable's declared type ({} if none)."""
    declared = var.declaredType
    return {item.name: int(item.value) for item in (declared.items if declared else [])}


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


def _end_units(desc: SystemDescription, comp: Component, var: ModelVariable,
               ) -> tuple[Unit | None, Unit | None]:
    """(FMU variable unit, SSD connector unit) of one connection end; a connector unit
    is only used when it is defined and compatible (checked in :func:`_check_connectors`)."""
    fmu_unit = unit_of(comp, var)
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
    elif src_var.type == "Enumeration" and enumeration_items(src_var) != enumeration_items(dst_var):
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
        fmu_unit = unit_of(comp, var)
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
    from .bindings import bind_values, bindings_in_order  # built on this module's types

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

    bindings = bindings_in_order(desc, components, extra_bindings, overrides)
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
