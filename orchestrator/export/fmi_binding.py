"""The FMI 2.0 co-simulation binding of the FMU exported by ``orchestrate export``.

A companion of :mod:`orchestrator.export.runtime`, copied with it into the exported
FMU's ``resources/`` (as ``<runtime module>_fmi.py``), so it imports nothing but the
standard library: no ``orchestrator``, numpy or fmpy. It loads the component FMUs'
binaries from the container's ``resources/fmus/`` over :mod:`ctypes`
(:class:`Library`, :class:`Component`). The libraries are loaded with
:class:`ctypes.CDLL`, which releases the GIL during every call: a component exported by
pythonfmu takes the GIL itself (``PyGILState_Ensure``) in every FMI function, in the
same thread.
"""

from __future__ import annotations

import ctypes
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
#: fmi2Status values and the words the log writes for them.
STATUS_NAMES = {OK: "OK", WARNING: "warning", DISCARD: "discard", ERROR: "error",
                FATAL: "fatal", PENDING: "pending"}
_CO_SIMULATION = 1  # fmi2Type fmi2CoSimulation


class ContainerError(RuntimeError):
    """A component failed, or the host called the container out of its contract."""


# -- the FMI 2.0 binding ---------------------------------------------------------------

_LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                           ctypes.c_char_p, ctypes.c_char_p)
_ALLOCATE = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t)
_FREE = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
_STEP_FINISHED = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int)


class _Callbacks(ctypes.Structure):
    _fields_ = [("logger", _LOGGER), ("allocateMemory", _ALLOCATE),
                ("freeMemory", _FREE), ("stepFinished", _STEP_FINISHED),
                ("componentEnvironment", ctypes.c_void_p)]


_CTYPES = {"Real": ctypes.c_double, "Integer": ctypes.c_int, "Enumeration": ctypes.c_int,
           "Boolean": ctypes.c_int}


def _c_library() -> Any:
    """The C runtime whose calloc/free the components may use."""
    if sys.platform.startswith("win"):
        return ctypes.cdll.msvcrt
    return ctypes.CDLL(None)


def binary_platform() -> tuple[str, str]:
    """(FMI 2.0 platform folder, library suffix) of this interpreter."""
    bits = "64" if sys.maxsize > 2**32 else "32"
    if sys.platform.startswith("win"):
        return f"win{bits}", ".dll"
    if sys.platform == "darwin":
        return f"darwin{bits}", ".dylib"
    return f"linux{bits}", ".so"


class Library:
    """One component FMU's binary, loaded once for all its instances.

    Parameters
    ----------
    folder : Path
        The unpacked FMU (``binaries/<platform>/<model identifier><suffix>`` inside).
    model_identifier : str
    """

    def __init__(self, folder: Path, model_identifier: str) -> None:
        platform, suffix = binary_platform()
        self.path = folder / "binaries" / platform / f"{model_identifier}{suffix}"
        if not self.path.is_file():
            raise ContainerError(f"component FMU '{folder.name}' has no binary for this "
                                 f"platform: {self.path} is missing")
        if hasattr(os, "add_dll_directory"):  # Windows: dependent DLLs beside the binary
            os.add_dll_directory(str(self.path.parent))
        # CDLL, not PyDLL: the GIL is released while the component runs, and a component
        # written in Python takes it again itself.
        self.dll = ctypes.CDLL(str(self.path))
        self.users = 0
        vp, ci, cd = ctypes.c_void_p, ctypes.c_int, ctypes.c_double
        size, vrs = ctypes.c_size_t, ctypes.POINTER(ctypes.c_uint)
        prototypes: dict[str, tuple[Any, list[Any]]] = {
            "fmi2Instantiate": (vp, [ctypes.c_char_p, ci, ctypes.c_char_p, ctypes.c_char_p,
                                     ctypes.POINTER(_Callbacks), ci, ci]),
            "fmi2FreeInstance": (None, [vp]),
            "fmi2SetupExperiment": (ci, [vp, ci, cd, cd, ci, cd]),
            "fmi2EnterInitializationMode": (ci, [vp]),
            "fmi2ExitInitializationMode": (ci, [vp]),
            "fmi2Terminate": (ci, [vp]),
            "fmi2DoStep": (ci, [vp, cd, cd, ci]),
            "fmi2GetReal": (ci, [vp, vrs, size, ctypes.POINTER(cd)]),
            "fmi2SetReal": (ci, [vp, vrs, size, ctypes.POINTER(cd)]),
            "fmi2GetInteger": (ci, [vp, vrs, size, ctypes.POINTER(ci)]),
            "fmi2SetInteger": (ci, [vp, vrs, size, ctypes.POINTER(ci)]),
            "fmi2GetBoolean": (ci, [vp, vrs, size, ctypes.POINTER(ci)]),
            "fmi2SetBoolean": (ci, [vp, vrs, size, ctypes.POINTER(ci)]),
            "fmi2GetString": (ci, [vp, vrs, size, ctypes.POINTER(ctypes.c_char_p)]),
            "fmi2SetString": (ci, [vp, vrs, size, ctypes.POINTER(ctypes.c_char_p)]),
        }
        self.functions: dict[str, Any] = {}
        for name, (restype, argtypes) in prototypes.items():
            function = getattr(self.dll, name)
            function.restype, function.argtypes = restype, argtypes
            self.functions[name] = function

    def close(self) -> None:
        """Unload the library (every instance freed): a PythonFMU library left loaded
        until the process exits can release its state twice there."""
        handle = getattr(self.dll, "_handle", None)
        self.dll = None
        self.functions = {}
        if handle is None:
            return
        try:
            import _ctypes

            if sys.platform.startswith("win"):
                _ctypes.FreeLibrary(handle)  # type: ignore[attr-defined]
            else:
                _ctypes.dlclose(handle)
        except (OSError, AttributeError):
            pass


class _Buffer:
    """Value references and values of one type, allocated once."""

    def __init__(self, var_type: str, vrs: list[int]) -> None:
        self.type = var_type
        self.size = len(vrs)
        self.vrs = (ctypes.c_uint * self.size)(*vrs)
        if var_type == "String":
            self.values: Any = [""] * self.size
        else:
            self.values = (_CTYPES[var_type] * self.size)()


class Component:
    """A running instance of one component FMU.

    Parameters
    ----------
    spec : dict
        The component's entry of ``container.json``.
    library : Library
    folder : Path
        The unpacked FMU (its ``resources/`` is handed to the instance).
    emit : callable
        ``emit(status, category, message)`` forwards a message to the container's log.
    """

    def __init__(self, spec: dict[str, Any], library: Library, folder: Path,
                 emit: Callable[[int, str | None, str], None]) -> None:
        self.name: str = spec["name"]
        self.spec = spec
        self.library = library
        self.resources_uri = (folder / "resources").as_uri()
        self.time = 0.0
        self.handle: int | None = None
        self.initialized = False
        self.fatal = False
        self.messages: list[str] = []
        self.read = {t: _Buffer(t, vrs) for t, vrs in spec["read"].items() if vrs}
        self.read_names = {t: names for t, names in spec["read_names"].items() if names}
        self.write = {t: _Buffer(t, vrs) for t, vrs in spec["write"].items() if vrs}
        for var_type, values in spec["initial_inputs"].items():
            buffer = self.write.get(var_type)
            if buffer is not None:
                buffer.values[:] = list(values)
        self._emit = emit
        name = self.name

        def logger(env: Any, instance: bytes | None, status: int, category: bytes | None,
                   message: bytes | None) -> None:
            text = message.decode("utf-8", "replace") if message else ""
            kind = category.decode("utf-8", "replace") if category else None
            self.messages.append(f"[{STATUS_NAMES.get(status, status)}] {text}")
            if len(self.messages) > 200:  # a chatty FMU must not grow memory without bound
                del self.messages[:-50]
            emit(status, kind, f"{name}: {text}")

        callbacks = _Callbacks()
        callbacks.logger = _LOGGER(logger)
        libc = _c_library()
        callbacks.allocateMemory = ctypes.cast(libc.calloc, _ALLOCATE)
        callbacks.freeMemory = ctypes.cast(libc.free, _FREE)
        callbacks.stepFinished = _STEP_FINISHED()
        callbacks.componentEnvironment = None
        self._callbacks = callbacks  # kept alive as long as the instance
        self._bind()

    def _bind(self) -> None:
        f = self.library.functions
        getters = {"Real": f["fmi2GetReal"], "Integer": f["fmi2GetInteger"],
                   "Enumeration": f["fmi2GetInteger"], "Boolean": f["fmi2GetBoolean"]}
        setters = {"Real": f["fmi2SetReal"], "Integer": f["fmi2SetInteger"],
                   "Enumeration": f["fmi2SetInteger"], "Boolean": f["fmi2SetBoolean"]}
        self._gets = [(getters[t], b) for t, b in self.read.items() if t != "String"]
        self._sets = [(setters[t], b) for t, b in self.write.items() if t != "String"]
        self._get_strings = [b for t, b in self.read.items() if t == "String"]
        self._set_strings = [b for t, b in self.write.items() if t == "String"]
        self._step = f["fmi2DoStep"]

    # -- failures ----------------------------------------------------------------
    def _problem(self, since: int) -> str:
        """The first non-OK message the FMU logged since ``since``, else its last."""
        recent = self.messages[since:]
        for message in recent:
            if not message.startswith("[OK]"):
                return " ".join(message.split())
        return " ".join(recent[-1].split()) if recent else ""

    def _check(self, status: int, call: str, since: int) -> None:
        if status in (OK, WARNING):
            return
        if status == FATAL:
            self.fatal = True
        detail = self._problem(since)
        raise ContainerError(f"component '{self.name}' failed at t = {self.time:.9g} s: "
                             f"{call} returned {STATUS_NAMES.get(status, status)}"
                             + (f": {detail}" if detail else ""))

    # -- life cycle ----------------------------------------------------------------
    def instantiate(self, start: float, stop: float | None) -> None:
        """fmi2Instantiate (logging on) and fmi2SetupExperiment."""
        self.time = start
        since = len(self.messages)
        # A component written in Python imports its sources from its unpacked folder
        # here: no bytecode is written into it.
        writes_bytecode = sys.dont_write_bytecode
        sys.dont_write_bytecode = True
        try:
            handle = self.library.functions["fmi2Instantiate"](
                self.name.encode("utf-8"), _CO_SIMULATION, self.spec["guid"].encode("utf-8"),
                self.resources_uri.encode("utf-8"), ctypes.byref(self._callbacks), 0, 1)
        finally:
            sys.dont_write_bytecode = writes_bytecode
        if not handle:
            detail = self._problem(since)
            raise ContainerError(f"component '{self.name}': fmi2Instantiate failed"
                                 + (f": {detail}" if detail else ""))
        self.handle = handle
        self.library.users += 1
        status = self.library.functions["fmi2SetupExperiment"](
            handle, 0, 0.0, start, 0 if stop is None else 1, 0.0 if stop is None else stop)
        self._check(status, "fmi2SetupExperiment", since)

    def set_start_values(self, values: list[tuple[str, int, Any]]) -> None:
        """Set (type, value reference, value) triples, batched per type."""
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        for var_type, vr, value in values:
            vrs, vals = by_type.setdefault(var_type, ([], []))
            vrs.append(vr)
            vals.append(value)
        f = self.library.functions
        for var_type, (vrs, vals) in by_type.items():
            since = len(self.messages)
            refs = (ctypes.c_uint * len(vrs))(*vrs)
            if var_type == "String":
                array: Any = (ctypes.c_char_p * len(vals))(*[str(v).encode("utf-8")
                                                             for v in vals])
                function = f["fmi2SetString"]
            else:
                array = (_CTYPES[var_type] * len(vals))(*vals)
                function = {"Real": f["fmi2SetReal"], "Boolean": f["fmi2SetBoolean"]}.get(
                    var_type, f["fmi2SetInteger"])
            self._check(function(self.handle, refs, len(vrs), array), f"fmi2Set{var_type}",
                        since)

    def enter_initialization(self) -> None:
        since = len(self.messages)
        self._check(self.library.functions["fmi2EnterInitializationMode"](self.handle),
                    "fmi2EnterInitializationMode", since)

    def exit_initialization(self) -> None:
        since = len(self.messages)
        self._check(self.library.functions["fmi2ExitInitializationMode"](self.handle),
                    "fmi2ExitInitializationMode", since)
        self.initialized = True

    # -- exchange ----------------------------------------------------------------------
    def get_values(self) -> None:
        """Read every variable of the read set into its buffer."""
        since = len(self.messages)
        handle = self.handle
        for function, buffer in self._gets:
            status = function(handle, buffer.vrs, buffer.size, buffer.values)
            if status:
                self._check(status, "fmi2Get", since)
        for buffer in self._get_strings:
            texts = (ctypes.c_char_p * buffer.size)()
            self._check(self.library.functions["fmi2GetString"](
                handle, buffer.vrs, buffer.size, texts), "fmi2GetString", since)
            buffer.values[:] = [t.decode("utf-8", "replace") if t is not None else ""
                                for t in texts]

    def set_values(self) -> None:
        """Write the input buffers to the FMU."""
        if not self.write:
            return
        since = len(self.messages)
        handle = self.handle
        for function, buffer in self._sets:
            status = function(handle, buffer.vrs, buffer.size, buffer.values)
            if status:
                self._check(status, "fmi2Set", since)
        for buffer in self._set_strings:
            texts = (ctypes.c_char_p * buffer.size)(*[str(v).encode("utf-8")
                                                      for v in buffer.values])
            self._check(self.library.functions["fmi2SetString"](
                handle, buffer.vrs, buffer.size, texts), "fmi2SetString", since)

    def do_step(self, current_time: float, step_size: float) -> None:
        self.time = current_time
        since = len(self.messages)
        status = self._step(self.handle, current_time, step_size, 1)
        if status:
            self._check(status, f"fmi2DoStep(h = {step_size:.9g} s)", since)
        self.time = current_time + step_size

    def close(self) -> None:
        """fmi2Terminate (if initialized) and fmi2FreeInstance; never raises. After a
        fatal status nothing is called (FMI 2.0)."""
        handle, self.handle = self.handle, None
        if handle is None or self.fatal:
            return
        functions = self.library.functions
        try:
            if self.initialized:
                functions["fmi2Terminate"](handle)
        finally:
            functions["fmi2FreeInstance"](handle)
            self.library.users -= 1


# -- the coupling: the master's stepping semantics ----------------------------------------
