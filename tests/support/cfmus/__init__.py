"""C test FMUs, compiled from their sources in this folder by :func:`build_c_fmu`."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import fmpy

SOURCES = Path(__file__).resolve().parent
MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CStatus"
  guid="{{6b1c3f9e-8d2a-4e61-9c55-0c2f5a1e7d30}}" generationTool="tests/support/cfmus"
  variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="CStatus" canHandleVariableCommunicationStepSize="true"
    canRunAsynchronuously="{asynchronous}"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous"
      initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="1" causality="parameter" variability="fixed"
      initial="exact"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="at" valueReference="2" causality="parameter" variability="fixed"
      initial="exact"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="polls" valueReference="3" causality="parameter"
      variability="fixed" initial="exact"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="last" valueReference="4" causality="parameter"
      variability="fixed" initial="exact"><Real start="-1"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure><Outputs><Unknown index="1" dependencies=""/></Outputs></ModelStructure>
</fmiModelDescription>
"""


def compiler() -> str | None:
    """A C compiler on Linux, else None (the tests that need one skip)."""
    if sys.platform != "linux":
        return None
    return shutil.which("cc") or shutil.which("gcc")


def build_c_fmu(dest: Path, asynchronous: bool = True) -> Path:
    """Compile ``cstatus.c`` against fmpy's FMI 2 headers into ``dest/CStatus.fmu``."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler")
    dest = Path(dest)
    work = dest / "cstatus_build"
    binary = work / "binaries" / "linux64" / "CStatus.so"
    binary.parent.mkdir(parents=True, exist_ok=True)
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    subprocess.run([cc, "-shared", "-fPIC", "-O1", "-Wall", "-Werror", "-I", str(headers),
                    "-o", str(binary), str(SOURCES / "cstatus.c")],
                   check=True, capture_output=True, timeout=120)
    fmu = dest / "CStatus.fmu"
    with zipfile.ZipFile(fmu, "w") as archive:
        archive.writestr("modelDescription.xml", MODEL_DESCRIPTION.format(
            asynchronous="true" if asynchronous else "false"))
        archive.write(binary, "binaries/linux64/CStatus.so")
    return fmu
