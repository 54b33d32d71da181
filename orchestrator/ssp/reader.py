"""Read and validate SSP 1.0 files into plain dataclasses (no FMU is touched here).

Accepted inputs: an ``.ssp`` archive (extracted into a temporary folder that
:func:`open_ssp` removes on every way out), an unpacked SSP folder holding
``SystemStructure.ssd``, or an ``.ssd`` file. Every SSD and SSV is validated
against the SSP 1.0 XML schemas shipped with fmpy before anything is interpreted.

Supported: one flat ``ssd:System`` of FMU components (``application/x-fmu-sharedlibrary``),
connections between component connectors with an optional ``LinearTransformation``
and ``suppressUnitConversion``, connector types with units, ``ssd:Units``,
``ParameterBindings`` on components and on the system (inline ``ssv:ParameterSet`` or
``.ssv`` files resolved against the SSD, with ``prefix``), ``DefaultExperiment`` and
two annotations on the system:

* on ``ssd:DefaultExperiment``, ``com.opensimulationplatform``:
  ``osp:Algorithm/osp:FixedStepAlgorithm/@baseStepSize`` (the form current libcosim reads);
* ``org.open-simulation-platform``: ``osp:SimulationInformation/osp:FixedStepMaster/@stepSize``
  (the form of older OSP tools);
* ``org.arm2-cosim.master`` (namespace :data:`MASTER_NS`): ``<m:Master stepSize=".."
  algorithm="gauss-seidel|jacobi"><m:EventTime value=".."/>...</m:Master>``.

Every number read here is checked with a one-line error naming file, line and element:
times and step sizes finite, at most :data:`MAX_TIME` in magnitude, steps > 0, stop after
start; ``LinearTransformation`` factor and offset finite; unit definitions with a finite,
non-zero factor and a finite offset. Parameter values are checked against their variables
in :mod:`orchestrator.system`.

Anything else that changes the meaning of the system (nested systems, signal
dictionaries, parameter mappings, other transformations, system connectors, other
component types) raises :class:`~orchestrator.errors.UnsupportedError` naming the element.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import io
import math
import os
import shutil
import zipfile
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from lxml import etree

from ..errors import SspFormatError, UnsupportedError
from .archive import check_fmu, extract_ssp, private_tempdir
from .units import BASE_UNITS, Unit, definition_problem

NS = {
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
MASTER_NS = "https://arm2-cosim.org/SSP/master"
MASTER_ANNOTATION = "org.arm2-cosim.master"
OSP_ANNOTATION = "org.open-simulation-platform"
OSP_EXPERIMENT_ANNOTATION = "com.opensimulationplatform"
FMU_MIME = "application/x-fmu-sharedlibrary"
SSV_MIME = "application/x-ssp-parameter-set"
SCALAR_TYPES = ("Real", "Integer", "Boolean", "String")
# Largest time [s] accepted from an SSD (start, stop, step, event times): 1e15 s is 32
# million years, and keeps every time an exact integer count of nanoseconds far from
# float overflow (the master counts time in 1 ns ticks).
MAX_TIME = 1e15


def _schema_dir() -> Path:
    import fmpy.ssp

    return Path(fmpy.ssp.__file__).resolve().parent / "schema"


_SCHEMAS: dict[str, etree.XMLSchema] = {}


def _schema(name: str) -> etree.XMLSchema:
    if name not in _SCHEMAS:
        _SCHEMAS[name] = etree.XMLSchema(etree.parse(str(_schema_dir() / name)))
    return _SCHEMAS[name]


@dataclass(frozen=True)
class ConnectorDecl:
    """An ``ssd:Connector`` of a component."""

    name: str
    kind: str
    type: str | None
    unit: str | None


@dataclass(frozen=True)
class ParameterValue:
    """One ``ssv:Parameter``; ``origin`` names file and line for messages."""

    name: str
    type: str
    value: Any
    unit: str | None
    origin: str


@dataclass
class ParameterBindingDecl:
    """The resolved values of one ``ssd:ParameterBinding`` (``prefix`` already applied)."""

    origin: str
    values: list[ParameterValue]
    units: dict[str, Unit] = field(default_factory=dict)


@dataclass(frozen=True)
class LinearTransform:
    """``ssc:LinearTransformation``: target = factor · source + offset."""

    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class ConnectionDecl:
    """An ``ssd:Connection`` from ``start`` to ``end`` (element, connector) pairs."""

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    transform: LinearTransform | None
    suppress_unit_conversion: bool
    origin: str

    @property
    def label(self) -> str:
        return (f"{self.start_element}.{self.start_connector} -> "
                f"{self.end_element}.{self.end_connector}")


@dataclass
class ComponentDecl:
    """An ``ssd:Component`` (an FMU) with its connectors and bindings."""

    name: str
    source: Path
    connectors: dict[str, ConnectorDecl]
    bindings: list[ParameterBindingDecl]
    origin: str


@dataclass
class SystemDescription:
    """Everything the master needs from an SSD, in plain data.

    Attributes
    ----------
    start_time, stop_time : float or None
        From ``ssd:DefaultExperiment`` [s].
    step_size : float or None
        From an annotation (see module docstring) [s]; ``step_size_origin`` says which.
    event_times : list of float
        Fixed event times from the master annotation [s].
    """

    name: str
    ssd_path: Path
    components: dict[str, ComponentDecl]
    connections: list[ConnectionDecl]
    system_bindings: list[ParameterBindingDecl]
    units: dict[str, Unit]
    start_time: float | None = None
    stop_time: float | None = None
    step_size: float | None = None
    step_size_origin: str | None = None
    algorithm: str | None = None
    event_times: list[float] = field(default_factory=list)


# -- helpers ------------------------------------------------------------------------

@dataclass(frozen=True)
class _Package:
    """What :func:`open_ssp` tells the readers: the folder sources must stay in, whether
    they may leave it, and the archive files were unpacked from (for messages)."""

    root: Path | None = None
    allow_outside: bool = False
    archive: Path | None = None


_NO_PACKAGE = _Package()
_PACKAGE: contextvars.ContextVar[_Package] = contextvars.ContextVar(
    "ssp_package", default=_NO_PACKAGE)  # noqa: B039 - _Package is frozen


def _label(path: Path) -> str:
    """``path`` as messages show it: ``archive.ssp:member`` for a file unpacked from an
    archive (never the temporary folder), else the path itself."""
    package = _PACKAGE.get()
    if package.archive is not None and package.root is not None:
        member = _member_name(Path(path), package.root)
        if member is not None:
            return f"{package.archive.name}:{member}"
    return str(path)


@functools.lru_cache(maxsize=256)
def _member_name(path: Path, root: Path) -> str | None:
    """``path`` relative to ``root`` (both resolved), or None outside it. Cached: every
    parameter's origin names its file (a system of a hundred parameters asks that many
    times for a few paths), and each resolution is a system call per path component."""
    try:
        return path.resolve().relative_to(root.resolve()).as_posix()
    except ValueError:
        return None


def _where(path: Path, element: etree._Element) -> str:
    package = _PACKAGE.get()
    name = _label(path) if package.archive is not None else path.name
    return f"{name}:{element.sourceline}"


def _parse(path: Path, schema_name: str) -> etree._ElementTree:
    label = _label(path)
    try:
        # From bytes: lxml cannot encode a file name (or the current folder) that is
        # not UTF-8, and a file name it would resolve external references against.
        tree = etree.parse(io.BytesIO(Path(path).read_bytes()))
    except OSError:
        raise SspFormatError(f"{label}: cannot be read") from None
    except etree.XMLSyntaxError as err:
        line = f":{err.lineno}" if getattr(err, "lineno", None) else ""
        raise SspFormatError(f"{label}{line}: not well-formed XML: {err.msg}") from None
    schema = _schema(schema_name)
    if not schema.validate(tree):
        errors = [f"line {e.line}: {e.message}" for e in schema.error_log]
        extra = f" (+{len(errors) - 1} more)" if len(errors) > 1 else ""
        raise SspFormatError(f"{label}: invalid against the SSP 1.0 schema {schema_name}: "
                             f"{errors[0]}{extra}")
    return tree


def _float(text: str | None, what: str) -> float | None:
    """A finite number from an attribute; None if absent; SspFormatError naming ``what``
    for text that is not a number, NaN or infinite."""
    if text is None:
        return None
    try:
        number = float(text)
    except ValueError:
        raise SspFormatError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(number):
        raise SspFormatError(f"{what}: {text!r} is not a finite number")
    return number


def _time(text: str | None, what: str) -> float | None:
    """A time [s] from an attribute: finite and at most :data:`MAX_TIME` in magnitude."""
    number = _float(text, what)
    if number is not None and abs(number) > MAX_TIME:
        raise SspFormatError(f"{what}: {text!r} s is beyond the largest supported time "
                             f"{MAX_TIME:g} s")
    return number


def _resolve_uri(base_dir: Path, uri: str, what: str) -> Path:
    parsed = urlparse(uri)
    if parsed.scheme not in ("", "file"):
        raise UnsupportedError(f"{what}: source URI scheme '{parsed.scheme}' is not supported")
    relative = unquote(parsed.path)
    path = Path(relative) if Path(relative).is_absolute() else base_dir / relative
    package = _PACKAGE.get()
    # normpath, not resolve: a symlink inside an unpacked folder is the user's choice.
    if package.root is not None and not Path(os.path.normpath(path)).is_relative_to(
            os.path.normpath(package.root)):
        where = "archive" if package.archive is not None else "SSP folder"
        if not package.allow_outside:
            raise SspFormatError(f"{what}: source '{uri}' points outside the {where}; "
                                 "pass --allow-outside-sources to allow it")
        if package.archive is not None and not Path(relative).is_absolute():
            # As if the archive were unpacked into a folder of its name beside it, not
            # relative to the temporary folder it was unpacked into.
            unpacked = package.archive.parent / package.archive.stem
            path = unpacked / os.path.relpath(path, package.root)
    return path


def _units(parent: etree._Element | None, path: Path) -> dict[str, Unit]:
    """The ``ssc:Unit`` children of ``parent`` (``ssd:Units``/``ssv:Units``), checked:
    a zero or non-finite factor, a non-finite offset or a name defined twice is an
    SspFormatError naming file, line and unit."""
    units: dict[str, Unit] = {}
    if parent is None:
        return units
    for unit in parent.findall("ssc:Unit", NS):
        name = unit.get("name")
        where = f"{_where(path, unit)} ssc:Unit '{name}'"
        if name in units:
            raise SspFormatError(f"{where}: defined twice")
        base = unit.find("ssc:BaseUnit", NS)
        exps: list[tuple[str, int]] = []
        factor, offset = 1.0, 0.0
        if base is not None:
            for key in BASE_UNITS:
                value = int(base.get(key, "0"))
                if value:
                    exps.append((key, value))
            # float() accepts the xs:double spellings NaN/INF; definition_problem refuses.
            factor = float(base.get("factor", "1"))
            offset = float(base.get("offset", "0"))
            problem = definition_problem(factor, offset)
            if problem:
                raise SspFormatError(f"{where}: {problem}")
        units[name] = Unit(name, tuple(exps), factor, offset)
    return units


def _parameter_set(root: etree._Element, path: Path, prefix: str) -> ParameterBindingDecl:
    """Values of an ``ssv:ParameterSet`` element, names prefixed with ``prefix``."""
    values: list[ParameterValue] = []
    params = root.find("ssv:Parameters", NS)
    for param in params.findall("ssv:Parameter", NS) if params is not None else []:
        name = prefix + param.get("name")
        origin = f"{_where(path, param)} parameter '{param.get('name')}'"
        typed = [child for child in param if isinstance(child.tag, str)
                 and etree.QName(child).localname not in ("Annotations",)]
        kind = etree.QName(typed[0]).localname
        raw = typed[0].get("value")
        if kind == "Real":
            value: Any = float(raw)
        elif kind == "Integer":
            value = int(raw)
        elif kind == "Boolean":
            value = raw.strip() in ("true", "1")
        elif kind in ("String", "Enumeration"):  # an Enumeration value is an item name
            value = raw
        else:
            raise UnsupportedError(f"{origin}: parameter type ssv:{kind} is not supported")
        values.append(ParameterValue(name, kind, value, typed[0].get("unit"), origin))
    return ParameterBindingDecl(origin=f"{path.name}:{root.sourceline}", values=values,
                                units=_units(root.find("ssv:Units", NS), path))


def read_ssv(path: Path, prefix: str = "") -> ParameterBindingDecl:
    """Read and validate an ``.ssv`` file; names get ``prefix`` prepended (SSP rule)."""
    tree = _parse(path, "SystemStructureParameterValues.xsd")
    binding = _parameter_set(tree.getroot(), path, prefix)
    binding.origin = str(path.name)
    return binding


def _bindings(element: etree._Element, ssd: Path) -> list[ParameterBindingDecl]:
    found: list[ParameterBindingDecl] = []
    container = element.find("ssd:ParameterBindings", NS)
    if container is None:
        return found
    for binding in container.findall("ssd:ParameterBinding", NS):
        where = _where(ssd, binding)
        mime = binding.get("type", SSV_MIME)
        if mime != SSV_MIME:
            raise UnsupportedError(f"{where}: ParameterBinding type '{mime}' is not supported")
        if binding.find("ssd:ParameterMapping", NS) is not None:
            raise UnsupportedError(f"{where}: ssd:ParameterMapping is not supported")
        if binding.get("sourceBase", "SSD") != "SSD":
            raise UnsupportedError(f"{where}: ParameterBinding sourceBase='component' "
                                   "is not supported")
        prefix = binding.get("prefix", "")
        source = binding.get("source")
        inline = binding.find("ssd:ParameterValues", NS)
        if source:
            ssv = _resolve_uri(ssd.parent, source, where)
            if not ssv.is_file():
                raise SspFormatError(f"{where}: parameter set '{source}' not found")
            decl = read_ssv(ssv, prefix)
            decl.origin = f"{where} -> {source}"
        elif inline is not None:
            sets = inline.findall("ssv:ParameterSet", NS)
            if len(sets) != 1:
                raise SspFormatError(f"{where}: ParameterValues must hold one ssv:ParameterSet")
            # Inline content is xs:any in the 1.0 XSD: validate it with the SSV schema.
            schema = _schema("SystemStructureParameterValues.xsd")
            if not schema.validate(etree.ElementTree(sets[0])):
                error = schema.error_log[0]
                raise SspFormatError(f"{_label(ssd)}:{error.line}: inline ssv:ParameterSet "
                                     f"invalid: {error.message}")
            decl = _parameter_set(sets[0], ssd, prefix)
            decl.origin = where
        else:
            raise SspFormatError(f"{where}: ParameterBinding has neither source nor values")
        found.append(decl)
    return found


def _connector_decl(connector: etree._Element) -> ConnectorDecl:
    typed = None
    unit = None
    for child in connector:
        if not isinstance(child.tag, str):
            continue
        local = etree.QName(child).localname
        if local in SCALAR_TYPES or local in ("Enumeration", "Binary"):
            typed = local
            unit = child.get("unit")
    return ConnectorDecl(connector.get("name"), connector.get("kind"), typed, unit)


def _experiment_annotation(experiment: etree._Element, ssd: Path,
                           desc: SystemDescription) -> None:
    """libcosim's current form: DefaultExperiment/Annotations/Annotation
    [@type='com.opensimulationplatform']/osp:Algorithm/osp:FixedStepAlgorithm/@baseStepSize."""
    annotations = experiment.find("ssd:Annotations", NS)
    for annotation in annotations.findall("ssc:Annotation", NS) if annotations is not None else []:
        if annotation.get("type") != OSP_EXPERIMENT_ANNOTATION:
            continue
        algorithm = annotation.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
        if algorithm is not None and algorithm.get("baseStepSize") is not None:
            where = _where(ssd, annotation)
            desc.step_size = _step(algorithm.get("baseStepSize"),
                                   f"{where} osp:FixedStepAlgorithm/@baseStepSize")
            desc.step_size_origin = f"SSD annotation {OSP_EXPERIMENT_ANNOTATION} ({where})"


def _step(text: str | None, what: str) -> float | None:
    """A communication step [s] from an annotation: a finite time > 0."""
    step = _time(text, what)
    if step is not None and step <= 0.0:
        raise SspFormatError(f"{what}: step size {text!r} s must be > 0")
    return step


def _master_annotation(system: etree._Element, ssd: Path, desc: SystemDescription) -> None:
    annotations = system.find("ssd:Annotations", NS)
    if annotations is None:
        return
    for annotation in annotations.findall("ssc:Annotation", NS):
        kind = annotation.get("type")
        where = _where(ssd, annotation)
        if kind == OSP_ANNOTATION:
            master = annotation.find("osp:SimulationInformation/osp:FixedStepMaster", NS)
            if master is not None and master.get("stepSize") is not None:
                desc.step_size = _step(master.get("stepSize"),
                                       f"{where} osp:FixedStepMaster/@stepSize")
                desc.step_size_origin = f"SSD annotation {OSP_ANNOTATION} ({where})"
        elif kind == MASTER_ANNOTATION:
            master = annotation.find(f"{{{MASTER_NS}}}Master")
            if master is None:
                raise SspFormatError(f"{where}: annotation {kind} needs a Master element")
            if master.get("stepSize") is not None:
                desc.step_size = _step(master.get("stepSize"), f"{where} Master/@stepSize")
                desc.step_size_origin = f"SSD annotation {MASTER_ANNOTATION} ({where})"
            if master.get("algorithm") is not None:
                desc.algorithm = master.get("algorithm")
            for event in master.findall(f"{{{MASTER_NS}}}EventTime"):
                value = _time(event.get("value"), f"{_where(ssd, event)} EventTime/@value")
                if value is None:
                    raise SspFormatError(f"{_where(ssd, event)}: EventTime needs a value")
                desc.event_times.append(value)


def _component_decl(element: etree._Element, ssd: Path, known: Collection[str]
                    ) -> ComponentDecl:
    """One ``ssd:Elements`` child: an FMU component for co-simulation (anything else is
    refused, and so is a name in ``known``), its connectors and parameter bindings."""
    local = etree.QName(element).localname
    where = _where(ssd, element)
    if local != "Component":
        raise UnsupportedError(f"{where}: ssd:{local} '{element.get('name')}' is not "
                               "supported (flat systems of FMU components only)")
    mime = element.get("type", FMU_MIME)
    if mime != FMU_MIME:
        raise UnsupportedError(f"{where}: component '{element.get('name')}' has type "
                               f"'{mime}'; only {FMU_MIME} is supported")
    if element.get("implementation", "any") not in ("any", "CoSimulation"):
        raise UnsupportedError(f"{where}: component '{element.get('name')}' requests "
                               f"implementation '{element.get('implementation')}'")
    name = element.get("name")
    if name in known:
        raise SspFormatError(f"{where}: duplicate component name '{name}'")
    connectors: dict[str, ConnectorDecl] = {}
    container = element.find("ssd:Connectors", NS)
    for connector in container if container is not None else []:
        if isinstance(connector.tag, str) and etree.QName(connector).localname == "Connector":
            decl = _connector_decl(connector)
            if decl.type == "Binary":  # no FMI 2.0 type (Enumeration is one)
                raise UnsupportedError(f"{_where(ssd, connector)}: connector "
                                       f"'{name}.{decl.name}' of type {decl.type} "
                                       "is not supported")
            connectors[decl.name] = decl
    return ComponentDecl(name=name, source=_resolve_uri(ssd.parent, element.get("source"), where),
                         connectors=connectors, bindings=_bindings(element, ssd), origin=where)


def _connection_decl(conn: etree._Element, ssd: Path) -> ConnectionDecl:
    """One ``ssd:Connection`` between two components, with its linear transformation."""
    where = _where(ssd, conn)
    start, end = conn.get("startElement"), conn.get("endElement")
    if not start or not end:
        raise UnsupportedError(f"{where}: connections to system connectors are not "
                               "supported (flat systems of components only)")
    transform = None
    for child in conn:
        if not isinstance(child.tag, str):
            continue
        local = etree.QName(child).localname
        if local == "LinearTransformation":
            what = f"{_where(ssd, child)} ssc:LinearTransformation"
            transform = LinearTransform(
                _float(child.get("factor", "1"), f"{what}/@factor"),  # type: ignore[arg-type]
                _float(child.get("offset", "0"), f"{what}/@offset"))  # type: ignore[arg-type]
        elif local.endswith("Transformation"):
            raise UnsupportedError(f"{where}: ssc:{local} is not supported")
    return ConnectionDecl(
        start, conn.get("startConnector"), end, conn.get("endConnector"), transform,
        conn.get("suppressUnitConversion", "false").strip() in ("true", "1"), where)


def _default_experiment(experiment: etree._Element, ssd: Path,
                        desc: SystemDescription) -> None:
    """Start and stop time of ``ssd:DefaultExperiment`` into ``desc``."""
    where = _where(ssd, experiment)
    desc.start_time = _time(experiment.get("startTime"),
                            f"{where} DefaultExperiment/@startTime")
    desc.stop_time = _time(experiment.get("stopTime"), f"{where} DefaultExperiment/@stopTime")
    start = desc.start_time if desc.start_time is not None else 0.0
    if desc.stop_time is not None and desc.stop_time <= start:
        raise SspFormatError(f"{where} DefaultExperiment: stopTime {desc.stop_time!r} s "
                             f"must be after startTime {start!r} s")


def read_ssd(ssd: Path) -> SystemDescription:
    """Parse and validate one ``.ssd`` file (component sources resolved, not opened)."""
    tree = _parse(ssd, "SystemStructureDescription.xsd")
    root = tree.getroot()
    system = root.find("ssd:System", NS)
    desc = SystemDescription(name=system.get("name"), ssd_path=ssd, components={},
                             connections=[], system_bindings=[],
                             units=_units(root.find("ssd:Units", NS), ssd))
    if system.find("ssd:Connectors", NS) is not None:
        raise UnsupportedError(f"{_where(ssd, system)}: system connectors are not supported "
                               "(flat systems of components only)")
    if system.find("ssd:SignalDictionaries", NS) is not None:
        raise UnsupportedError(f"{_where(ssd, system)}: ssd:SignalDictionaries are not supported")
    elements = system.find("ssd:Elements", NS)
    for element in elements if elements is not None else []:
        if not isinstance(element.tag, str):
            continue
        component = _component_decl(element, ssd, desc.components)
        desc.components[component.name] = component
    connections = system.find("ssd:Connections", NS)
    for conn in connections if connections is not None else []:
        if isinstance(conn.tag, str):
            desc.connections.append(_connection_decl(conn, ssd))
    desc.system_bindings = _bindings(system, ssd)
    experiment = root.find("ssd:DefaultExperiment", NS)
    if experiment is not None:
        _default_experiment(experiment, ssd, desc)
    _master_annotation(system, ssd, desc)
    if experiment is not None:  # libcosim's DefaultExperiment form wins if present
        _experiment_annotation(experiment, ssd, desc)
    return desc


@contextlib.contextmanager
def open_ssp(path: Path | str, allow_outside_sources: bool = False
             ) -> Iterator[SystemDescription]:
    """Read an ``.ssp`` archive, an SSP folder or an ``.ssd`` file.

    From an archive only the SSD and the files it references are unpacked
    (:func:`orchestrator.ssp.archive.extract_ssp`, with its size and member checks), into
    a temporary folder that lives as long as the context and is removed on every way
    out (the FMUs are loaded from it). Messages name ``archive.ssp:member``.

    Component and parameter-set sources must stay inside the archive (or the folder
    holding the SSD) unless ``allow_outside_sources``. The members of every
    component's FMU are checked (:func:`orchestrator.ssp.archive.check_fmu`).
    """
    path = Path(path)
    if not path.exists():
        raise SspFormatError(f"{path}: no such file or directory")
    if path.is_dir():
        ssd = path / "SystemStructure.ssd"
        if not ssd.is_file():
            raise SspFormatError(f"{path}: folder has no SystemStructure.ssd")
        with _reading(_Package(path, allow_outside_sources)):
            yield _read_checked(ssd)
        return
    if path.suffix.lower() == ".ssd":
        with _reading(_Package(path.parent, allow_outside_sources)):
            yield _read_checked(path)
        return
    if not zipfile.is_zipfile(path):
        raise SspFormatError(f"{path}: neither an SSP (zip) archive nor an .ssd file")
    tmp = private_tempdir("orchestrate_")
    try:
        root = tmp / "ssp"  # the members only: the folder's owner marker stays beside them
        ssd = extract_ssp(path, root)
        with _reading(_Package(root, allow_outside_sources, path)):
            yield _read_checked(ssd)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


@contextlib.contextmanager
def _reading(package: _Package) -> Iterator[None]:
    token = _PACKAGE.set(package)
    try:
        yield
    finally:
        _PACKAGE.reset(token)


def _read_checked(ssd: Path) -> SystemDescription:
    """read_ssd, then check the members of every component's FMU that exists."""
    desc = read_ssd(ssd)
    for decl in desc.components.values():
        if decl.source.is_file():
            check_fmu(decl.source, _label(decl.source))
    return desc
