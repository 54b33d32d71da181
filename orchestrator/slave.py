"""One adapter over fmpy's ``FMU2Slave``: batched calls on preallocated arrays.

Every FMI call goes through fmpy's wrapped functions, which raise
``FMICallException`` for a status worse than warning; :meth:`FmuSlave._guard` is the
single checkpoint that turns it into :class:`~orchestrator.errors.SimulationError`
naming the component, the call, the time and the FMU's last log message; before the
instance has left initialization mode it raises
:class:`~orchestrator.errors.InitializationError` instead (the FMU rejected the values
it was given: invalid input, exit 2).

Every message the FMU logs with status warning or worse is kept in :attr:`FmuSlave.log`
(a :class:`~orchestrator.diagnostics.WarningLog`) with the simulation time.

Per component and type, the values the master exchanges are kept in ctypes arrays
allocated once (value references and values), so a communication step costs one
``fmi2GetReal``/``fmi2SetReal`` per component and type, and no Python-side
conversion beyond the arrays themselves.
"""

from __future__ import annotations

import ast
import contextlib
import ctypes
import os
import re
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2Boolean,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Integer,
    fmi2Real,
    fmi2ValueReference,
)

from . import fmistatus, teardown
from .diagnostics import LogEntry, WarningLog
from .errors import InitializationError, InputError, SimulationError
from .system import Component

_CTYPES = {"Real": fmi2Real, "Integer": fmi2Integer, "Boolean": fmi2Boolean,
           "Enumeration": fmi2Integer}
_STATUS = {0: "OK", 1: "warning", 2: "discard", 3: "error", 4: "fatal", 5: "pending"}

_libc = ctypes.CDLL(None)
_libc.calloc.restype = ctypes.c_void_p
_libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
_libc.free.argtypes = [ctypes.c_void_p]


def _text(value: bytes | str | None) -> str:
    """A String value as ``str``: fmpy hands back UTF-8 ``bytes`` (undecodable bytes
    are replaced, a NULL pointer is the empty string)."""
    if value is None:
        return ""
    return value.decode("utf-8", "replace") if isinstance(value, bytes) else value


_PY_EXCEPTION = re.compile(r"(?P<type>[A-Za-z_][\w.]*)\((?P<text>'.*'|\".*\")\)", re.S)


def fmu_message(message: str) -> str:
    """An FMU's log message in full, on one line. pythonfmu logs an exception as a
    generic first line and the exception's ``repr`` on the next: that becomes
    ``Type: text`` with the text unescaped (never cut at its first line break)."""
    head, _, rest = message.partition("\n")
    match = _PY_EXCEPTION.fullmatch(rest.strip())
    if match:
        with contextlib.suppress(ValueError, SyntaxError):
            rest = f"{match['type']}: {ast.literal_eval(match['text'])}"
    return " ".join(f"{head} {rest}".split())


#: Held while fmpy loads an FMU's library: it changes the process's working folder into
#: the library's folder for that moment, so a relative path resolved by another thread
#: then would point into it (a result written there is lost with the FMU's files).
#: :func:`absolute_path` resolves under it; library loads are serialised by it.
WORKING_FOLDER_LOCK = threading.RLock()


def absolute_path(path: str | os.PathLike[str]) -> Path:
    """``path`` made absolute against the working folder, never while an FMU loads."""
    with WORKING_FOLDER_LOCK:
        return Path(os.path.abspath(path))


class ValueBatch:
    """Value references and a value buffer of one type, allocated once.

    Strings are held in a Python list of ``str`` (fmpy converts them per call).
    """

    def __init__(self, var_type: str, vrs: Sequence[int]) -> None:
        self.type = var_type
        self.size = len(vrs)
        self.vrs = (fmi2ValueReference * self.size)(*vrs)
        if var_type == "String":
            self.values: Any = [""] * self.size
        else:
            self.values = (_CTYPES[var_type] * self.size)()


class FmuSlave:
    """A running instance of one component.

    Parameters
    ----------
    component : Component
        The checked component (from :mod:`orchestrator.system`).
    unzip_dir : Path
        Where its FMU was extracted.
    read : dict
        Type -> variable names read after each step (outputs the master needs).
    write : dict
        Type -> input variable names the master sets before each step.

    Attributes
    ----------
    log : WarningLog
        Every message logged with status warning or worse, with the time.
    unzip_dir : Path
        The extracted FMU whose library this instance uses: after fmi2Fatal no call is
        made to any instance sharing it.
    """

    def __init__(self, component: Component, unzip_dir: Path,
                 read: dict[str, list[str]], write: dict[str, list[str]]) -> None:
        self.name = component.name
        self.component = component
        self.time = 0.0
        self.seconds = 0.0  # wall time spent in this component's FMI calls
        self.messages: list[str] = []
        self.log = WarningLog()
        self.unzip_dir = Path(unzip_dir)
        md = component.model
        # A PythonFMU library left loaded at exit frees its state twice (a glibc abort
        # after the run, docs/testing.md): release it before that, in every process
        # that loads an FMU (console, API, sweep worker, isolated child).
        teardown.install()
        # fmpy changes into the library's folder to load it and stays there when loading
        # fails (that folder is removed with the run's temporary files): the working
        # folder is restored, and no other thread resolves a path meanwhile.
        with WORKING_FOLDER_LOCK:
            cwd = os.getcwd()
            try:
                self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip_dir),
                                     modelIdentifier=md.coSimulation.modelIdentifier,
                                     instanceName=component.name)
                err = None
            except Exception as failure:  # missing platform binary, unloadable library
                os.chdir(cwd)
                err = failure
        if err is not None:
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise InputError(f"{component.fmu.name}: component '{component.name}': cannot "
                             f"load the FMU's binary: {first}") from None
        self.read = {t: ValueBatch(t, [component.variables[n].valueReference for n in names])
                     for t, names in read.items() if names}
        self.read_names = {t: list(names) for t, names in read.items() if names}
        self.write = {t: ValueBatch(t, [component.variables[n].valueReference for n in names])
                      for t, names in write.items() if names}
        self.write_names = {t: list(names) for t, names in write.items() if names}
        self._callbacks = self._make_callbacks()
        self.instantiated = False
        self.initialized = False
        self.fatal = False

    # -- logging ------------------------------------------------------------------
    def _make_callbacks(self) -> fmi2CallbackFunctions:
        def logger(env: Any, instance: bytes, status: int, category: bytes,
                   message: bytes) -> None:
            text = message.decode("utf-8", "replace") if message else ""
            name = _STATUS.get(status, str(status))
            self.messages.append(f"[{name}] {text}")
            if 1 <= status <= 4:  # warning, discard, error, fatal (pending is no problem)
                kind = category.decode("utf-8", "replace") if category else ""
                self.log.add(LogEntry(self.time, name, kind, " ".join(text.split())))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_libc.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_libc.free)
        return callbacks

    def first_problem(self, since: int = 0) -> str:
        """The first warning/error message logged since index ``since`` (the FMU's own
        explanation comes before any wrapper's generic fatal message), else the last."""
        recent = self.messages[since:]
        for message in recent:
            if not message.startswith("[OK]"):
                return fmu_message(message)
        return fmu_message(recent[-1]) if recent else ""

    @contextlib.contextmanager
    def _guard(self, what: str) -> Iterator[None]:
        """The one checkpoint for life-cycle calls: FMI status -> SimulationError."""
        start = time.perf_counter()
        logged = len(self.messages)
        try:
            yield
        except (FMICallException, OSError) as err:
            self._raise(err, what, logged)
        finally:
            self.seconds += time.perf_counter() - start

    # -- life cycle ------------------------------------------------------------
    def instantiate(self, start_time: float, stop_time: float) -> None:
        self.time = start_time
        # An FMU written in Python imports its sources from its unpacked folder here:
        # their bytecode would go into that temporary folder (or, under
        # PYTHONPYCACHEPREFIX, into a copy of its path that nothing reads again).
        writes_bytecode = sys.dont_write_bytecode
        sys.dont_write_bytecode = True
        with self._guard("fmi2Instantiate"):
            try:
                self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
            except FMICallException:
                raise
            except Exception as err:  # fmpy raises a bare Exception for a NULL instance
                raise OSError(self.first_problem() or str(err)) from None
            finally:
                sys.dont_write_bytecode = writes_bytecode
            self.instantiated = True
        self._compile()
        with self._guard("fmi2SetupExperiment"):
            self.fmu.setupExperiment(startTime=start_time, stopTime=stop_time)

    def set_start_values(self, values: Sequence[tuple[str, str, Any]]) -> None:
        """Set (name, type, value) triples, batched per type."""
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        for name, var_type, value in values:
            vrs, vals = by_type.setdefault(var_type, ([], []))
            vrs.append(self.component.variables[name].valueReference)
            vals.append(value)
        for var_type, (vrs, vals) in by_type.items():
            with self._guard(f"fmi2Set{var_type}"):
                if var_type == "Real":
                    self.fmu.setReal(vrs, vals)
                elif var_type in ("Integer", "Enumeration"):
                    self.fmu.setInteger(vrs, vals)
                elif var_type == "Boolean":
                    self.fmu.setBoolean(vrs, vals)
                else:
                    self.fmu.setString(vrs, vals)

    def enter_initialization(self) -> None:
        with self._guard("fmi2EnterInitializationMode"):
            self.fmu.enterInitializationMode()

    def exit_initialization(self) -> None:
        with self._guard("fmi2ExitInitializationMode"):
            self.fmu.exitInitializationMode()
        self.initialized = True

    # -- exchange (the hot path: no per-call allocation, one try per batch) -----------
    def _compile(self) -> None:
        """Bind the batched calls once the instance exists."""
        fmu, comp = self.fmu, self.fmu.component
        # The ctypes functions themselves (fmpy 0.3.32, pinned, keeps them in _functions;
        # its fmi2* methods add two Python calls and the status check per call, which
        # the loops below do): dozens of calls per communication step.
        raw = getattr(fmu, "_functions", None) or {}
        function = {name: raw.get(name) or getattr(fmu, name) for name in (
            "fmi2GetReal", "fmi2GetInteger", "fmi2GetBoolean", "fmi2SetReal",
            "fmi2SetInteger", "fmi2SetBoolean", "fmi2DoStep")}
        getters = {"Real": function["fmi2GetReal"], "Integer": function["fmi2GetInteger"],
                   "Enumeration": function["fmi2GetInteger"],
                   "Boolean": function["fmi2GetBoolean"]}
        setters = {"Real": function["fmi2SetReal"], "Integer": function["fmi2SetInteger"],
                   "Enumeration": function["fmi2SetInteger"],
                   "Boolean": function["fmi2SetBoolean"]}
        self._gets = [(getters[t], comp, b.vrs, b.size, b.values)
                      for t, b in self.read.items() if t != "String"]
        self._sets = [(setters[t], comp, b.vrs, b.size, b.values)
                      for t, b in self.write.items() if t != "String"]
        self._get_strings = [b for t, b in self.read.items() if t == "String"]
        self._set_strings = [b for t, b in self.write.items() if t == "String"]
        self._step = function["fmi2DoStep"]
        self._true = fmi2Boolean(1)

    def _raise(self, err: Exception, what: str, logged: int) -> None:
        if isinstance(err, FMICallException):
            if err.status == 4:
                self.fatal = True
            detail = self.first_problem(logged)
            status = _STATUS.get(err.status, err.status)
            message = f"{what} returned {status}" + (f": {detail}" if detail else "")
        else:
            message = f"{what}: {err}"
        if not self.initialized:  # the FMU rejected its parameters or start values
            raise InitializationError(self.name, message) from None
        raise SimulationError(self.name, self.time, message) from None

    def get_values(self) -> None:
        """Read every variable of the read set into its buffer."""
        start, logged, warned = time.perf_counter(), len(self.messages), self.log.count
        try:
            for function, comp, vrs, size, values in self._gets:
                status = function(comp, vrs, size, values)
                if status:
                    if status != fmistatus.WARNING:
                        raise FMICallException(function="fmi2Get", status=status)
                    fmistatus.note_warning(self, "fmi2Get", warned)
            for batch in self._get_strings:  # fmpy returns bytes (NULL: None)
                batch.values[:] = [_text(v) for v in self.fmu.getString(list(batch.vrs))]
        except (FMICallException, OSError) as err:
            self._raise(err, "fmi2Get", logged)
        finally:
            self.seconds += time.perf_counter() - start

    def set_values(self) -> None:
        """Write the input buffers to the FMU."""
        if not self.write:
            return
        start, logged, warned = time.perf_counter(), len(self.messages), self.log.count
        try:
            for function, comp, vrs, size, values in self._sets:
                status = function(comp, vrs, size, values)
                if status:
                    if status != fmistatus.WARNING:
                        raise FMICallException(function="fmi2Set", status=status)
                    fmistatus.note_warning(self, "fmi2Set", warned)
            for batch in self._set_strings:
                self.fmu.setString(list(batch.vrs), list(batch.values))
        except (FMICallException, OSError) as err:
            self._raise(err, "fmi2Set", logged)
        finally:
            self.seconds += time.perf_counter() - start

    def do_step(self, current_time: float, step_size: float) -> None:
        self.time = current_time
        if len(self.messages) > 500:  # a chatty FMU must not grow memory without bound
            del self.messages[:-100]
        start, logged, warned = time.perf_counter(), len(self.messages), self.log.count
        try:
            status = self._step(self.fmu.component, current_time, step_size, self._true)
            if status:
                if status != fmistatus.WARNING:
                    raise FMICallException(function="fmi2DoStep", status=status)
                fmistatus.note_warning(self, "fmi2DoStep", warned)
        except FMICallException as err:
            what = f"fmi2DoStep(h = {step_size:.9g} s)"
            if err.status not in (fmistatus.DISCARD, fmistatus.PENDING):
                self._raise(err, what, logged)
            # May raise TerminationRequest: the slave asks to end the run.
            problem = fmistatus.after_step(self, err.status, current_time, step_size, warned)
            if problem is fmistatus.REFUSED:
                self._raise(err, what, logged)
            if problem is not None:
                self._raise(OSError(problem), what, logged)
        except OSError as err:
            self._raise(err, f"fmi2DoStep(h = {step_size:.9g} s)", logged)
        finally:
            self.seconds += time.perf_counter() - start
        self.time = current_time + step_size

    # -- FMU state (rollback of a rejected step, orchestrator.adaptive) -----------------
    def get_state(self) -> Any:
        """A snapshot of the instance (``fmi2GetFMUstate``); free it with
        :meth:`free_state`. Only for an FMU declaring ``canGetAndSetFMUstate``."""
        with self._guard("fmi2GetFMUstate"):
            return self.fmu.getFMUstate()

    def set_state(self, state: Any) -> None:
        """Restore a snapshot of :meth:`get_state` (it stays valid for another restore)."""
        with self._guard("fmi2SetFMUstate"):
            self.fmu.setFMUstate(state)

    def free_state(self, state: Any) -> None:
        with self._guard("fmi2FreeFMUstate"):
            self.fmu.freeFMUstate(state)

    def close(self, abandon: bool = False) -> None:
        """Terminate (if initialized) and free; never raises.

        With ``abandon`` (this or another instance of the same FMU reported fmi2Fatal)
        nothing is called: the instance and its library are left to the process exit.
        """
        if abandon or self.fatal:
            self.instantiated = False
            return
        if self.instantiated:
            with contextlib.suppress(Exception):
                if self.initialized:
                    self.fmu.terminate()
            with contextlib.suppress(Exception):
                self.fmu.freeInstance()
            self.instantiated = False
        else:
            with contextlib.suppress(Exception):
                self.fmu.freeLibrary()
