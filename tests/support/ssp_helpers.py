"""Write small SSP 1.0 systems for the orchestrator tests."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

from fmus.build import FmuSource, build_fmu

TEST_FMUS = Path(__file__).resolve().parent / "fmus"
HEAD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="{name}"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
"""


def build_test_fmus(dest: Path) -> dict[str, Path]:
    """Build CoRamp, CoGain, CoIntegrator into ``dest``."""
    return {name: build_fmu(FmuSource(name, TEST_FMUS, ()), dest)
            for name in ("CoRamp", "CoGain", "CoIntegrator")}


def component(name: str, fmu: str, connectors: str = "", bindings: str = "") -> str:
    conn = f"<ssd:Connectors>{connectors}</ssd:Connectors>" if connectors else ""
    return (f'<ssd:Component name="{name}" source="resources/{fmu}.fmu" '
            f'type="application/x-fmu-sharedlibrary">{conn}{bindings}</ssd:Component>')


def connection(start: str, end: str, extra: str = "", attrs: str = "") -> str:
    (se, sc), (ee, ec) = start.split(".", 1), end.split(".", 1)
    return (f'<ssd:Connection startElement="{se}" startConnector="{sc}" '
            f'endElement="{ee}" endConnector="{ec}" {attrs}>{extra}</ssd:Connection>')


def inline_parameters(values: dict[str, float]) -> str:
    params = "".join(f'<ssv:Parameter name="{k}"><ssv:Real value="{v!r}"/></ssv:Parameter>'
                     for k, v in values.items())
    return ("<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
            f'<ssv:ParameterSet version="1.0" name="inline"><ssv:Parameters>{params}'
            "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"
            "</ssd:ParameterBinding></ssd:ParameterBindings>")


def write_ssv(path: Path, values: dict[str, float | int | str]) -> Path:
    rows = []
    for name, value in values.items():
        kind = {float: "Real", int: "Integer", str: "String"}[type(value)]
        text = repr(value) if kind == "Real" else str(value)
        rows.append(f'<ssv:Parameter name="{name}"><ssv:{kind} value="{text}"/></ssv:Parameter>')
    path.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet version="1.0" name="set" '
        'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">'
        f"<ssv:Parameters>{''.join(rows)}</ssv:Parameters></ssv:ParameterSet>\n")
    return path


def write_ssd(folder: Path, elements: list[str], connections: list[str], *,
              stop_time: float | None = 1.0, step_size: float | None = None,
              system_bindings: str = "", units: str = "", name: str = "test") -> Path:
    """Write ``folder/SystemStructure.ssd``; FMUs must be in ``folder/resources``."""
    experiment = f'<ssd:DefaultExperiment startTime="0" stopTime="{stop_time}"/>' \
        if stop_time is not None else ""
    annotation = ""
    if step_size is not None:
        annotation = ('<ssd:Annotations><ssc:Annotation type="org.open-simulation-platform">'
                      '<osp:SimulationInformation xmlns:osp="http://opensimulationplatform.com/'
                      f'SSP/OSPAnnotations"><osp:FixedStepMaster description="fixed" '
                      f'stepSize="{step_size}"/></osp:SimulationInformation></ssc:Annotation>'
                      "</ssd:Annotations>")
    conns = f"<ssd:Connections>{''.join(connections)}</ssd:Connections>" if connections else ""
    text = (HEAD.format(name=name) + f'<ssd:System name="{name}">{system_bindings}'
            f"<ssd:Elements>{''.join(elements)}</ssd:Elements>{conns}"
            f"{annotation}</ssd:System>{units}{experiment}</ssd:SystemStructureDescription>\n")
    path = folder / "SystemStructure.ssd"
    path.write_text(text)
    return path


def build_unit_fmu(dest: Path) -> Path:
    """Build the CoUnits test FMU (values in K, degC, degF, ms, s, rad, deg and none;
    bounded, typed and enumeration parameters) into ``dest``."""
    return build_fmu(FmuSource("CoUnits", TEST_FMUS, ()), dest)


def units_block(definitions: dict[str, str], element: str = "ssd:Units") -> str:
    """``<ssd:Units>`` (or ``ssv:Units``) from ``name -> BaseUnit attributes``, e.g.
    ``{"ms": 's="1" factor="0.001"'}``."""
    units = "".join(f'<ssc:Unit name="{name}"><ssc:BaseUnit {attrs}/></ssc:Unit>'
                    for name, attrs in definitions.items())
    return f"<{element}>{units}</{element}>"


def inline_values(values: dict[str, tuple[str, str, str | None]]) -> str:
    """Inline ParameterBindings from ``name -> (ssv type, value text, unit or None)``."""
    params = "".join(
        f'<ssv:Parameter name="{name}"><ssv:{kind} value="{text}"'
        + (f' unit="{unit}"' if unit else "") + "/></ssv:Parameter>"
        for name, (kind, text, unit) in values.items())
    return ("<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
            f'<ssv:ParameterSet version="1.0" name="inline"><ssv:Parameters>{params}'
            "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"
            "</ssd:ParameterBinding></ssd:ParameterBindings>")


def load_script(name: str, path: Path) -> ModuleType:
    """A standalone script of the repository (a reference generator) as a module."""
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None, path
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(spec.name, module)
    spec.loader.exec_module(module)
    return module
