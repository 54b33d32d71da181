"""What produced a run: input files and their SHA-256, every parameter with its value,
unit and origin, the FMUs' identity, software versions and the platform.

:func:`provenance` returns plain JSON-ready data; the run record
(:class:`~orchestrator.observers.RunRecordWriter`) stores it.
"""

from __future__ import annotations

import hashlib
import platform
import sys
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

from lxml import etree

from .ssp.reader import SystemDescription
from .system import System

# Distribution names whose versions a run record states (orchestrate is arm2-cosim).
PACKAGES = {"orchestrate": "arm2-cosim", "fmpy": "fmpy", "pythonfmu": "pythonfmu",
            "numpy": "numpy"}
FMU_DEFAULT = "FMU default"
_SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"


def sha256_file(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def versions() -> dict[str, str | None]:
    """Installed versions of orchestrate and its FMI stack, and Python's."""
    found: dict[str, str | None] = {}
    for label, distribution in PACKAGES.items():
        try:
            found[label] = metadata.version(distribution)
        except metadata.PackageNotFoundError:
            found[label] = None
    found["python"] = platform.python_version()
    return found


def platform_facts() -> dict[str, str]:
    return {"system": platform.system(), "release": platform.release(),
            "machine": platform.machine(), "platform": platform.platform(),
            "python_implementation": platform.python_implementation(),
            "python_executable": sys.executable}


def parameter_set_files(ssd: Path) -> list[Path]:
    """Every ``.ssv`` file an SSD's ParameterBindings reference (``source``), resolved
    against the SSD's folder, in document order, without duplicates."""
    try:
        # From bytes: lxml cannot take a file name that is not valid UTF-8.
        root = etree.fromstring(Path(ssd).read_bytes())
    except (OSError, etree.XMLSyntaxError):
        return []
    found: list[Path] = []
    for binding in root.iter(f"{{{_SSD_NS}}}ParameterBinding"):
        source = binding.get("source")
        if not source:
            continue
        parsed = urlparse(source)
        if parsed.scheme not in ("", "file"):
            continue
        path = ssd.parent / unquote(parsed.path)  # an absolute path stays as it is
        if path.is_file() and path not in found:
            found.append(path)
    return found


def _shown(path: Path, base: Path | None) -> str:
    """A path inside an extracted archive relative to its root, else absolute."""
    if base is not None and path.resolve().is_relative_to(base.resolve()):
        return path.resolve().relative_to(base.resolve()).as_posix()
    return str(path.resolve())


def _typed_start(variable: Any) -> Any:
    start = variable.start
    if start is None:
        return None
    try:
        if variable.type == "Real":
            return float(start)
        if variable.type in ("Integer", "Enumeration"):
            return int(start)
        if variable.type == "Boolean":
            return str(start).strip().lower() in ("true", "1")
    except ValueError:
        return start
    return start


def parameters(system: System) -> list[dict[str, Any]]:
    """Every parameter of every component (and every other variable given a value),
    with the value the run sets or the FMU's start value, unit and origin (the
    ``.ssv``/SSD element, ``--parameter-set`` file or ``--set`` that won, else
    ``FMU default``)."""
    assigned = {(a.component, a.variable): a for a in system.assignments}
    rows: list[dict[str, Any]] = []
    for name in system.order:
        comp = system.components[name]
        for var in comp.model.modelVariables:
            assignment = assigned.get((name, var.name))
            if assignment is None and var.causality != "parameter":
                continue
            unit = var.unit or (var.declaredType.unit if var.declaredType else None)
            rows.append({
                "component": name, "variable": var.name, "type": var.type,
                "value": assignment.value if assignment else _typed_start(var),
                "unit": unit or None,
                "origin": assignment.origin if assignment else FMU_DEFAULT})
    return rows


def fmus(system: System, base: Path | None) -> list[dict[str, Any]]:
    """One entry per FMU file: identity (GUID, generation tool, FMI version), SHA-256 and
    the instances using it."""
    entries: dict[Path, dict[str, Any]] = {}
    for name in system.order:
        comp = system.components[name]
        entry = entries.get(comp.fmu)
        if entry is None:
            model = comp.model
            entry = entries[comp.fmu] = {
                "path": _shown(comp.fmu, base), "sha256": sha256_file(comp.fmu),
                "model_name": model.modelName, "guid": model.guid,
                "generation_tool": model.generationTool, "fmi_version": model.fmiVersion,
                "instances": []}
        entry["instances"].append(name)
    return list(entries.values())


def provenance(path: Path | str, desc: SystemDescription, system: System,
               parameter_sets: Sequence[Path] = ()) -> dict[str, Any]:
    """Everything a run record states about what produced the run.

    Parameters
    ----------
    path : Path or str
        What the user ran (archive, SSP folder or ``.ssd``).
    desc : SystemDescription
        Its parsed SSD (``desc.ssd_path`` lies in the extracted archive for an archive).
    system : System
        The assembled system (parameters with their origin, FMUs).
    parameter_sets : sequence of Path
        ``--parameter-set`` files.
    """
    path = Path(path)
    archive = path.is_file() and path.suffix.lower() != ".ssd"
    base = desc.ssd_path.parent if archive else None
    files: list[dict[str, str]] = []
    if archive:
        files.append({"role": "archive", "path": str(path.resolve()),
                      "sha256": sha256_file(path)})
    else:
        files.append({"role": "ssd", "path": str(desc.ssd_path.resolve()),
                      "sha256": sha256_file(desc.ssd_path)})
        for ssv in parameter_set_files(desc.ssd_path):
            files.append({"role": "ssv", "path": str(ssv.resolve()), "sha256": sha256_file(ssv)})
    fmu_entries = fmus(system, base)
    if not archive:
        files += [{"role": "fmu", "path": e["path"], "sha256": e["sha256"]} for e in fmu_entries]
    for ssv in parameter_sets:
        files.append({"role": "parameter-set", "path": str(Path(ssv).resolve()),
                      "sha256": sha256_file(Path(ssv))})
    return {
        "input": {"path": str(path.resolve()),
                  "kind": "archive" if archive else ("ssd" if path.is_file() else "folder"),
                  "sha256": files[0]["sha256"] if archive else None},
        "files": files,
        "fmus": fmu_entries,
        "parameters": parameters(system),
        "versions": versions(),
        "platform": platform_facts(),
    }
