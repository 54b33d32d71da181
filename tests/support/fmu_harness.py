"""Drive any built FMU of the project through fmpy's FMU2Slave, without knowing it.

Used by the tests that must hold for EVERY FMU that ``fmus/build.py`` builds (FMU
state, declared dependencies): they read the interface from the model description.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from fmus.build import FMU_SOURCES

#: Model identifiers of every FMU the builder makes (file ``<identifier>.fmu``).
BUILT = [source.model_identifier for source in FMU_SOURCES.values()]

_LIBC = ctypes.CDLL(None)


class Slave:
    """One instance of an FMU with its log messages and its variables by kind."""

    def __init__(self, fmu: Path, unzipped: str, instance_name: str) -> None:
        self.md = read_model_description(str(fmu))
        self.messages: list[tuple[int, str, str]] = []

        def logger(env: Any, instance: bytes, status: int, category: bytes,
                   message: bytes) -> None:
            self.messages.append((status, (category or b"").decode(),
                                  (message or b"").decode("utf-8", "replace")))

        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_LIBC.calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_LIBC.free)
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipped,
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.real_inputs = [v for v in self.md.modelVariables
                            if v.causality == "input" and v.type == "Real"]
        self.outputs = [v for v in self.md.modelVariables if v.causality == "output"]

    def start(self, start_time: float = 0.0, stop_time: float | None = None,
              values: dict[str, Any] | None = None) -> None:
        """Instantiate, set ``values`` (else the start values), set up and initialize."""
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        for name, value in (values or {}).items():
            self.set(name, value)
        self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def read_outputs(self) -> list[Any]:
        """Every output, Real/Integer/Boolean/String, in model-description order."""
        return [self.get(v.name) for v in self.outputs]

    def get(self, name: str) -> Any:
        var = self.variables[name]
        getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                  "Enumeration": self.fmu.getInteger, "Boolean": self.fmu.getBoolean,
                  "String": self.fmu.getString}[var.type]
        value = getter([var.valueReference])[0]
        return value.decode() if isinstance(value, bytes) else value

    def set(self, name: str, value: Any) -> None:
        var = self.variables[name]
        if var.type == "Real":
            self.fmu.setReal([var.valueReference], [float(value)])
        elif var.type in ("Integer", "Enumeration"):
            self.fmu.setInteger([var.valueReference], [int(value)])
        elif var.type == "Boolean":
            self.fmu.setBoolean([var.valueReference], [bool(value)])
        else:
            self.fmu.setString([var.valueReference], [str(value)])

    def excite(self, k: int) -> None:
        """Set every Real input to a smooth, deterministic function of step ``k``.

        Input i is its start value plus 0.1 * max(1, |start|) * sin(2 pi f_i t) with
        t = k * 1e-3 s and f_i = 0.5 + 0.1 i Hz: small enough to keep every model in
        its normal range, different per input so that no two inputs cancel.
        """
        t = k * 1e-3
        for i, var in enumerate(self.real_inputs):
            start = float(var.start or 0.0)
            self.set(var.name, start + 0.1 * max(1.0, abs(start))
                     * math.sin(2.0 * math.pi * (0.5 + 0.1 * i) * t))

    def run(self, first: int, count: int, step: float = 1e-3) -> list[list[Any]]:
        """Steps ``first`` … ``first + count - 1`` (inputs excited); outputs after each."""
        rows = []
        for k in range(first, first + count):
            self.excite(k)
            self.fmu.doStep(currentCommunicationPoint=k * step, communicationStepSize=step)
            rows.append(self.read_outputs())
        return rows

    def warnings(self) -> list[str]:
        """Messages logged with status fmi2Warning (1) or worse."""
        return [text for status, _, text in self.messages if status >= 1]

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@contextmanager
def open_slaves(fmu: Path, count: int = 1) -> Iterator[list[Slave]]:
    """``count`` instances of ``fmu`` (not yet instantiated); freed on exit."""
    unzipped = extract(str(fmu))
    slaves = [Slave(fmu, unzipped, f"instance{k}") for k in range(count)]
    try:
        yield slaves
    finally:
        for slave in slaves:
            try:
                slave.close()
            except Exception:  # noqa: BLE001 - a failed test must still free the others
                pass
        shutil.rmtree(unzipped, ignore_errors=True)


def rewritten_fmu(fmu: Path, target: Path,
                  edit: Callable[[ElementTree.Element], None]) -> Path:
    """A copy of ``fmu`` at ``target`` whose model description went through
    ``edit(root)`` (every other member unchanged)."""
    with zipfile.ZipFile(fmu) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    root = ElementTree.fromstring(entries["modelDescription.xml"])
    edit(root)
    entries["modelDescription.xml"] = ElementTree.tostring(root, encoding="UTF-8")
    with zipfile.ZipFile(target, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    return target
