r"""Wall time per communication step of the orchestrator against the bare FMU calls and
two third-party masters (fmpy.ssp, libcosim).

Systems: ``arm2`` (the project's SSP archive, built from ssp/arm2 into a temporary
folder) and ``chain`` (ramp -> gain -> integrator from the test FMUs in tests/support/fmus,
no parameters, so every tool runs it with the same values).

Per system, interleaved round-robin ``--repeats`` times (default 5), at h =
``--step-size`` (default 1 ms) up to each of ``--stop-times`` (default: ``--stop-time``,
15 s), the runs of the selected ``--tools`` (default all four; a tool that is not
installed is skipped with a line saying so):

orchestrate
    ``orchestrator.run.run_ssp`` with a clock observer only (and, unless
    ``--main-only``, once more with the in-memory :class:`~orchestrator.observers.Recorder`);
    the figure is the stepping loop (first to last ``record``) divided by the number of
    steps; the run's total wall time (extraction, instantiation, initialization
    included) is reported too. ``master logic only`` drives
    :class:`orchestrator.master.Master` with no-op slaves.
bare
    A hand-written loop over the same FMU instances (fmpy ``FMU2Slave``, instantiated
    the same way, the orchestrator's parameter assignments set the same way) doing
    exactly the orchestrator's calls per step in the system's algorithm (the SSD's:
    Jacobi for arm2, Gauss-Seidel for chain), fmi2SetReal /
    fmi2DoStep / fmi2GetReal batches with the same value references on preallocated
    ctypes arrays through fmpy's ``fmu.fmi2*`` wrappers, plus the settle pass and the
    connection copies; no master logic. Its final values are checked to be identical
    to the orchestrator's. ``bare (pointers)`` calls the ctypes function pointers fmpy
    loaded directly, skipping fmpy's status-check wrapper.
fmpy-ssp
    ``fmpy.ssp.simulation.simulate_ssp`` (fmpy 0.3.32) on the same archive and step;
    its loop is timed between its last ``instantiate_fmu`` and first ``free_fmu``.
    ``fmpy.ssp.ssd.read_ssd`` reads every SSV parameter binding, but ``simulate_ssp``
    never applies them: it applies only its ``parameter_set`` argument. ``+ parameter_set``
    therefore hands it the SSD's own bindings as read by fmpy (names prefixed with the
    component; Strings, which fmpy's ``set_value`` cannot set, left out and checked to
    equal the FMU defaults; Booleans passed as 0/1, which fmpy compares with 0.0), checked
    against the orchestrator's resolved assignments. Without it (not with
    ``--main-only``) every FMU runs with its defaults.
libcosim
    ``libcosimpy`` (optional extra ``bench``: ``pip install -e ".[bench]"``):
    ``CosimExecution.from_ssp_file(archive, step_size=h in ns)``, which applies the
    SSD's parameter bindings itself, with a buffered time-series observer on every Real
    and Integer output (what the orchestrator reads each step for its result columns);
    the loop is ``simulate_until(stop)`` after a first ``step()`` (initialization).

For every run the process CPU time (all threads) over the loop's wall time and the
context switches per step are kept (``getrusage``), and the value of the system's
check outputs (``body.tilt``, ``rotation.q``; chain: ``integrator.x``) at the stop time
is compared between the tools. The values (get) and FMI calls per step that each tool
makes are counted once on short runs, by wrapping pythonfmu's ``Fmi2Slave`` getters and
setters, which every pythonfmu FMU loaded in this process calls.

Then the orchestrator's overhead (orchestrator − bare) is broken down: the master
logic alone (:class:`orchestrator.master.Master` driving no-op slaves with the same
buffers), the adapter cost per call (``FmuSlave.get_values`` / ``set_values`` /
``do_step`` against the same bare call on one instance), and cProfile runs of the
orchestrator's and of fmpy.ssp's stepping loops.

Run from the repository root::

    python -m benchmarks.bench_orchestrator [--json out.json] [--profile-out arm2.prof]
    python -m benchmarks.bench_orchestrator --systems arm2 --stop-times 5,15,45 \
        --tools orchestrate,bare,fmpy-ssp,libcosim --main-only --no-profile
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import ctypes
import io
import pstats
import resource
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks.common import (
    best,
    fmt,
    interleaved,
    machine_facts,
    median,
    ratio,
    table,
    write_json,
)

H = 1e-3  # communication step [s]; --step-size sets it
TICKS = 1_000_000_000  # the orchestrator's time resolution (orchestrator.master), = libcosim's
TOOLS = ("orchestrate", "bare", "fmpy-ssp", "libcosim")
CHECKED = ("body.tilt", "rotation.q", "integrator.x")  # compared between the tools


class Usage:
    """Process CPU time (every thread) and context switches over a stretch of wall time."""

    def __init__(self) -> None:
        self.wall = time.perf_counter()
        self.rusage = resource.getrusage(resource.RUSAGE_SELF)

    def since(self, start: Usage, steps: int) -> tuple[float, float, float]:
        """(CPU seconds / wall seconds, kernel CPU µs per step, context switches per
        step) from ``start`` to this."""
        kernel = self.rusage.ru_stime - start.rusage.ru_stime
        cpu = self.rusage.ru_utime - start.rusage.ru_utime + kernel
        switches = (self.rusage.ru_nvcsw + self.rusage.ru_nivcsw
                    - start.rusage.ru_nvcsw - start.rusage.ru_nivcsw)
        steps = max(steps, 1)
        return cpu / max(self.wall - start.wall, 1e-9), 1e6 * kernel / steps, switches / steps


# -- systems ----------------------------------------------------------------------------

def build_arm2(dest: Path) -> Path:
    from arm2.build import build_ssp

    return build_ssp(dest / "arm2.ssp")


def build_chain(dest: Path) -> Path:
    """ramp.y -> gain.u, gain.y -> integrator.u; connectors declared (fmpy.ssp needs
    them), no parameter bindings; packed as chain.ssp."""
    from tests.support.ssp_helpers import build_test_fmus, component, connection, write_ssd

    folder = dest / "chain"
    build_test_fmus(folder / "resources")

    def connectors(*specs: tuple[str, str]) -> str:
        return "".join(f'<ssd:Connector name="{n}" kind="{k}"><ssc:Real/></ssd:Connector>'
                       for n, k in specs)

    elements = [
        component("ramp", "CoRamp", connectors(("y", "output"))),
        component("gain", "CoGain", connectors(("u", "input"), ("y", "output"))),
        component("integrator", "CoIntegrator", connectors(("u", "input"), ("x", "output"))),
    ]
    write_ssd(folder, elements, [connection("ramp.y", "gain.u"),
                                 connection("gain.y", "integrator.u")],
              stop_time=15.0, name="chain")
    archive = dest / "chain.ssp"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        for path in sorted(folder.rglob("*")):
            if path.is_file():
                zf.write(path, path.relative_to(folder).as_posix())
    return archive


# -- (a) the orchestrator ------------------------------------------------------------------

class Clock:
    """Observer that only notes the time of the first and the last ``record``."""

    def __init__(self) -> None:
        self.first = self.last = 0.0
        self.rows = 0
        self.loop_start: Usage | None = None
        self.loop_end: Usage | None = None

    def start(self, columns: Sequence[str], info: Any) -> None:
        self.rows = 0

    def record(self, t: float, values: Sequence[float]) -> None:
        now = time.perf_counter()
        if not self.rows:
            self.first = now
            self.loop_start = Usage()
        self.last = now
        self.rows += 1

    def finish(self, summary: Any) -> None:
        self.loop_end = Usage()

    def fail(self, error: Exception, summary: Any) -> None:
        pass


def run_orchestrator(path: Path, stop: float, recorder: bool = False,
                     usage: list[tuple[float, float, float]] | None = None
                     ) -> tuple[float, float, Any, Any]:
    """(µs per step of the loop, µs per step of the whole call, summary, recorder);
    :meth:`Usage.since` of the loop (CPU/wall, kernel CPU, context switches) appended
    to ``usage``."""
    from orchestrator.observers import Recorder
    from orchestrator.run import run_ssp
    from orchestrator.settings import RunSettings

    clock = Clock()
    observers: list[Any] = [clock]
    rec = None
    if recorder:
        rec = Recorder()
        observers.append(rec)
    t0 = time.perf_counter()
    summary = run_ssp(path, RunSettings(stop_time=stop, step_size=H), observers)
    total = time.perf_counter() - t0
    steps = summary.steps
    if usage is not None and clock.loop_start and clock.loop_end:
        usage.append(clock.loop_end.since(clock.loop_start, steps))
    return 1e6 * (clock.last - clock.first) / steps, 1e6 * total / steps, summary, rec


# -- (b) the bare loop ---------------------------------------------------------------------

def io_sets(system: Any) -> tuple[dict[str, dict[str, list[str]]],
                                  dict[str, dict[str, list[str]]]]:
    """What the orchestrator reads and writes per component and type, in its order
    (every output as the default CSV columns): the bare loop makes exactly its calls."""
    from orchestrator.run import io_sets as orchestrator_io_sets

    return orchestrator_io_sets(system, system.columns())


_TYPES = ("Real", "Integer", "Enumeration", "Boolean")


@contextlib.contextmanager
def opened(path: Path) -> Iterator[tuple[Any, Any, dict[Path, str]]]:
    """(description, system, FMU -> extracted folder) with the FMUs kept on disk."""
    import fmpy

    from orchestrator.ssp.reader import open_ssp
    from orchestrator.system import assemble

    with open_ssp(path) as desc, tempfile.TemporaryDirectory(prefix="bench_bare_") as tmp:
        system = assemble(desc)
        folders: dict[Path, str] = {}
        for comp in system.components.values():
            if comp.fmu not in folders:
                target = str(Path(tmp) / f"{len(folders)}_{comp.fmu.stem}")
                fmpy.extract(str(comp.fmu), target)
                folders[comp.fmu] = target
        yield desc, system, folders


class BareSystem:
    """The orchestrator's FMU calls, hand-compiled into flat lists of ctypes calls."""

    def __init__(self, system: Any, folders: dict[Path, str], pointers: bool) -> None:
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

        ctype = {"Real": fmi2Real, "Integer": fmi2Integer, "Enumeration": fmi2Integer,
                 "Boolean": fmi2Boolean}
        fname = {"Real": "Real", "Integer": "Integer", "Enumeration": "Integer",
                 "Boolean": "Boolean"}
        libc = ctypes.CDLL(None)
        libc.calloc.restype = ctypes.c_void_p
        libc.calloc.argtypes = [ctypes.c_size_t, ctypes.c_size_t]
        libc.free.argtypes = [ctypes.c_void_p]
        self.messages: list[bytes] = []

        def logger(env: Any, instance: Any, status: int, category: Any, message: Any) -> None:
            self.messages.append(message)

        self.system = system
        self.read, self.write = io_sets(system)
        self.fmus: dict[str, Any] = {}
        self.callbacks = []
        self.rbuf: dict[str, dict[str, Any]] = {}
        self.wbuf: dict[str, dict[str, Any]] = {}
        self.gets: dict[str, list[tuple[Any, ...]]] = {}
        self.sets: dict[str, list[tuple[Any, ...]]] = {}
        self.steps: dict[str, tuple[Any, Any]] = {}
        for name in system.order:
            comp = system.components[name]
            md = comp.model
            fmu = FMU2Slave(guid=md.guid, unzipDirectory=folders[comp.fmu],
                            modelIdentifier=md.coSimulation.modelIdentifier,
                            instanceName=name)
            self.fmus[name] = fmu
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(logger)
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(libc.calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(libc.free)
            self.callbacks.append(callbacks)
            self.rbuf[name], self.wbuf[name] = {}, {}
            for buffers, table_ in ((self.rbuf[name], self.read[name]),
                                    (self.wbuf[name], self.write[name])):
                for var_type, names in table_.items():
                    if var_type not in _TYPES:
                        raise NotImplementedError(f"{name}: {var_type} exchange")
                    vrs = [comp.variables[n].valueReference for n in names]
                    buffers[var_type] = ((fmi2ValueReference * len(vrs))(*vrs),
                                         (ctype[var_type] * len(vrs))())
        self.pointers = pointers
        self._fname = fname

    def _function(self, fmu: Any, name: str) -> Callable[..., int]:
        return fmu._functions[name] if self.pointers else getattr(fmu, name)

    def prepare(self, start: float, stop: float) -> None:
        """As orchestrator.run.run_ssp: instantiate all, set the assignments, enter
        initialization, then Master.initialize's set/get/exit sequence."""
        system = self.system
        for fmu, callbacks in zip(self.fmus.values(), self.callbacks):
            fmu.instantiate(callbacks=callbacks, loggingOn=True)
            fmu.setupExperiment(startTime=start, stopTime=stop)
        for name, fmu in self.fmus.items():
            by_type: dict[str, tuple[list[int], list[Any]]] = {}
            for a in system.assignments:
                if a.component == name:
                    vrs, vals = by_type.setdefault(a.type, ([], []))
                    vrs.append(system.components[name].variables[a.variable].valueReference)
                    vals.append(a.value)
            for var_type, (vrs, vals) in by_type.items():
                setter = {"Real": fmu.setReal, "Integer": fmu.setInteger,
                          "Enumeration": fmu.setInteger, "Boolean": fmu.setBoolean,
                          "String": fmu.setString}[var_type]
                setter(vrs, vals)
        for fmu in self.fmus.values():
            fmu.enterInitializationMode()
        # initial input buffers: assignments, else start values, else 0
        for name in system.order:
            comp = system.components[name]
            assigned = {a.variable: a.value for a in system.assignments if a.component == name}
            for var_type, names in self.write[name].items():
                values = self.wbuf[name][var_type][1]
                for i, n in enumerate(names):
                    value = assigned.get(n, comp.variables[n].start)
                    value = 0 if value is None else value
                    if var_type == "Real":
                        values[i] = float(value)
                    elif var_type == "Boolean":
                        values[i] = str(value).lower() in ("true", "1")
                    else:
                        values[i] = int(value)
        # the flat call lists
        for name, fmu in self.fmus.items():
            c = fmu.component
            self.gets[name] = [(self._function(fmu, f"fmi2Get{self._fname[t]}"), c, vrs,
                                len(vrs), vals) for t, (vrs, vals) in self.rbuf[name].items()]
            self.sets[name] = [(self._function(fmu, f"fmi2Set{self._fname[t]}"), c, vrs,
                                len(vrs), vals) for t, (vrs, vals) in self.wbuf[name].items()]
            self.steps[name] = (self._function(fmu, "fmi2DoStep"), c)
        self.copies: dict[str, list[tuple[Any, int, Any, int, float, float]]] = {
            n: [] for n in self.fmus}
        for conn in system.connections:
            s_type = system.components[conn.source].variables[conn.source_var].type
            s_vals = self.rbuf[conn.source][s_type][1]
            t_vals = self.wbuf[conn.target][conn.type][1]
            self.copies[conn.source].append(
                (s_vals, self.read[conn.source][s_type].index(conn.source_var),
                 t_vals, self.write[conn.target][conn.type].index(conn.target_var),
                 conn.scale, conn.offset))
        self.identity = all(c.scale == 1.0 and c.offset == 0.0 for c in system.connections)
        order = system.order
        self.init_calls(order, exit_=False)
        self.init_calls(order, exit_=True)
        self.init_calls(system.settle_order, exit_=False)

    def _propagate(self, name: str) -> None:
        for s_vals, si, t_vals, ti, scale, offset in self.copies[name]:
            t_vals[ti] = scale * s_vals[si] + offset

    def init_calls(self, names: Sequence[str], exit_: bool) -> None:
        for name in names:
            for f, c, vrs, n, vals in self.sets[name]:
                if f(c, vrs, n, vals) > 1:
                    raise RuntimeError(f"{name}: set failed")
            if exit_:
                self.fmus[name].exitInitializationMode()
            for f, c, vrs, n, vals in self.gets[name]:
                if f(c, vrs, n, vals) > 1:
                    raise RuntimeError(f"{name}: get failed")
            self._propagate(name)

    def _plain_copies(self, name: str) -> list[tuple[Any, int, Any, int]]:
        """The connection copies out of ``name`` without their (identity) scale and
        offset: (source values, index, target values, index)."""
        return [(s, si, t, ti) for s, si, t, ti, _, _ in self.copies[name]]

    def _settle_calls(self, settle_pass: bool) -> list[tuple[Any, ...]]:
        """Per component of the settle pass (none without ``settle_pass``): its set
        calls, get calls and copies."""
        if not settle_pass:
            return []
        return [(self.sets[n], self.gets[n], self._plain_copies(n))
                for n in self.system.settle_order]

    def _jacobi_calls(self) -> tuple[list[Any], list[Any], list[Any], list[Any]]:
        """Every component's set calls, then doSteps, then get calls, then copies, each
        flattened in the system's order."""
        order = self.system.order
        return ([call for n in order for call in self.sets[n]],
                [self.steps[n] for n in order],
                [call for n in order for call in self.gets[n]],
                [copy for n in order for copy in self._plain_copies(n)])

    def _gauss_seidel_calls(self) -> list[tuple[Any, ...]]:
        """Per component in the system's order: set calls, doStep function and
        component, get calls, copies."""
        return [(self.sets[n], *self.steps[n], self.gets[n], self._plain_copies(n))
                for n in self.system.order]

    @staticmethod
    def _step_jacobi(times: Sequence[float], h: float,
                     calls: tuple[list[Any], list[Any], list[Any], list[Any]],
                     settle: list[tuple[Any, ...]]) -> None:
        """The Jacobi loop over ``times`` [s] at step ``h`` [s], then the settle pass
        each step; every call list is a local before the first step."""
        j_sets, j_steps, j_gets, j_copies = calls
        for t in times:
            for f, cc, vrs, n, vals in j_sets:
                if f(cc, vrs, n, vals) > 1:
                    raise RuntimeError("set failed")
            for do_step, c in j_steps:
                if do_step(c, t, h, 1) > 1:
                    raise RuntimeError("doStep failed")
            for f, cc, vrs, n, vals in j_gets:
                if f(cc, vrs, n, vals) > 1:
                    raise RuntimeError("get failed")
            for s_vals, si, t_vals, ti in j_copies:
                t_vals[ti] = s_vals[si]
            for sets, gets, copies in settle:
                for f, cc, vrs, n, vals in sets:
                    if f(cc, vrs, n, vals) > 1:
                        raise RuntimeError("set failed")
                for f, cc, vrs, n, vals in gets:
                    if f(cc, vrs, n, vals) > 1:
                        raise RuntimeError("get failed")
                for s_vals, si, t_vals, ti in copies:
                    t_vals[ti] = s_vals[si]

    @staticmethod
    def _step_gauss_seidel(times: Sequence[float], h: float, gs: list[tuple[Any, ...]],
                           settle: list[tuple[Any, ...]]) -> None:
        """The Gauss-Seidel loop over ``times`` [s] at step ``h`` [s], then the settle
        pass each step; every call list is a local before the first step."""
        for t in times:
            for sets, do_step, c, gets, copies in gs:
                for f, cc, vrs, n, vals in sets:
                    if f(cc, vrs, n, vals) > 1:
                        raise RuntimeError("set failed")
                if do_step(c, t, h, 1) > 1:
                    raise RuntimeError("doStep failed")
                for f, cc, vrs, n, vals in gets:
                    if f(cc, vrs, n, vals) > 1:
                        raise RuntimeError("get failed")
                for s_vals, si, t_vals, ti in copies:
                    t_vals[ti] = s_vals[si]
            for sets, gets, copies in settle:
                for f, cc, vrs, n, vals in sets:
                    if f(cc, vrs, n, vals) > 1:
                        raise RuntimeError("set failed")
                for f, cc, vrs, n, vals in gets:
                    if f(cc, vrs, n, vals) > 1:
                        raise RuntimeError("get failed")
                for s_vals, si, t_vals, ti in copies:
                    t_vals[ti] = s_vals[si]

    def run(self, times: Sequence[float], h: float, algorithm: str,
            settle_pass: bool = True, usage: list[tuple[float, float, float]] | None = None
            ) -> float:
        """Step over ``times`` with the orchestrator's policy (``gauss-seidel`` or
        ``jacobi``), then its settle pass; returns the loop's wall time [s]."""
        if not self.identity:
            raise NotImplementedError("connections with a unit transformation")
        settle = self._settle_calls(settle_pass)
        if algorithm == "jacobi":
            loop, calls = self._step_jacobi, self._jacobi_calls()
        elif algorithm == "gauss-seidel":
            loop, calls = self._step_gauss_seidel, self._gauss_seidel_calls()
        else:
            raise NotImplementedError(f"algorithm {algorithm!r}")
        start = Usage()
        t0 = time.perf_counter()
        loop(times, h, calls, settle)
        seconds = time.perf_counter() - t0
        if usage is not None:
            usage.append(Usage().since(start, len(times)))
        return seconds

    def values(self) -> dict[str, float]:
        out = {}
        for name, table_ in self.read.items():
            for var_type, names in table_.items():
                vals = self.rbuf[name][var_type][1]
                out.update({f"{name}.{n}": vals[i] for i, n in enumerate(names)})
        return out

    def close(self) -> None:
        for fmu in self.fmus.values():
            with contextlib.suppress(Exception):
                fmu.terminate()
            with contextlib.suppress(Exception):
                fmu.freeInstance()


def grid(desc: Any, stop: float) -> tuple[list[float], float]:
    """The orchestrator's communication times for a uniform grid (events on it)."""
    start = round((desc.start_time or 0.0) * TICKS)
    h = round(H * TICKS)
    stop_ticks = round(stop * TICKS)
    for event in desc.event_times:
        if round(event * TICKS) % h:
            raise NotImplementedError("event time off the 1 ms grid")
    n = (stop_ticks - start) // h
    if start + n * h != stop_ticks:
        raise NotImplementedError("stop time off the grid")
    return [(start + k * h) / TICKS for k in range(n)], h / TICKS


def run_bare(path: Path, stop: float, pointers: bool = False, settle_pass: bool = True,
             usage: list[tuple[float, float, float]] | None = None
             ) -> tuple[float, int, dict[str, float]]:
    """(µs per step of the loop, steps, final values)."""
    with opened(path) as (desc, system, folders):
        bare = BareSystem(system, folders, pointers)
        try:
            bare.prepare(desc.start_time or 0.0, stop)
            times, h = grid(desc, stop)
            seconds = bare.run(times, h, desc.algorithm or "gauss-seidel", settle_pass,
                               usage)
            return 1e6 * seconds / len(times), len(times), bare.values()
        finally:
            bare.close()


# -- (c) fmpy.ssp ---------------------------------------------------------------------------

def ssd_parameter_set(path: Path) -> tuple[Any, list[str], list[str]]:
    """The SSD's parameter bindings, as fmpy itself reads them, in the one form that
    ``simulate_ssp`` applies: its ``parameter_set`` argument, names
    ``<component>.<variable>``.

    ``fmpy.ssp.ssd.read_ssd`` stores every binding (``Component.parameterBindings``,
    ``.parameterValues``: the referenced .ssv or the inline set) but ``simulate_ssp``
    never looks at them. Its ``set_value`` cannot set a String (it raises) and sets a
    Boolean to ``value != 0.0``, which is True for the SSV text "false": Strings are
    left out (and checked against the FMU's start value), Booleans passed as 0.0/1.0.

    Returns
    -------
    (ParameterSet, skipped Strings with "= FMU default" or "DIFFERS", differences from
    the orchestrator's resolved assignments: none when both read the same values)
    """
    from fmpy import read_model_description
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, read_ssd

    from orchestrator.run import check

    ssd = read_ssd(str(path))
    bound: dict[str, Any] = {}  # name -> fmpy Parameter
    for binding in ssd.system.parameterBindings:  # system level: names are instance.var
        for values in binding.parameterValues:
            for parameter in values.parameters:
                bound[parameter.name] = parameter
    for comp in find_components(ssd.system):
        for binding in comp.parameterBindings:
            if binding.prefix or binding.parameterMapping:
                raise NotImplementedError(f"{comp.name}: binding prefix or parameter mapping")
            for values in binding.parameterValues:
                for parameter in values.parameters:
                    bound[f"{comp.name}.{parameter.name}"] = parameter
    components = {comp.name: comp for comp in find_components(ssd.system)}
    starts: dict[str, dict[str, Any]] = {}
    parameters, skipped = [], []
    with tempfile.TemporaryDirectory(prefix="bench_fmpy_md_") as tmp, \
            zipfile.ZipFile(path) as archive:
        for name, parameter in sorted(bound.items()):
            instance, variable = name.split(".", 1)
            if parameter.type == "String":
                source = components[instance].source
                if source not in starts:
                    fmu = archive.extract(source, tmp)
                    starts[source] = {v.name: v.start for v in
                                      read_model_description(fmu).modelVariables}
                same = starts[source].get(variable) == parameter.value
                skipped.append(f"{name} ({'= FMU default' if same else 'DIFFERS'})")
                continue
            value = parameter.value
            if parameter.type == "Boolean":
                value = 1.0 if str(value).strip().lower() in ("true", "1") else 0.0
            parameters.append(Parameter(name=name, type=parameter.type, value=value))
    # the orchestrator resolves the same bindings: the two must agree value for value
    resolved = {f"{a.component}.{a.variable}": a.value for a in check(path).assignments}
    differences = [f"{n}: fmpy reads {p.value!r}, orchestrator {resolved.get(n)!r}"
                   for n, p in sorted(bound.items())
                   if n not in resolved or not _same_value(p.value, resolved[n])]
    differences += [f"{n}: only the orchestrator assigns it" for n in sorted(resolved)
                    if n not in bound]
    return ParameterSet(name="SSD bindings", parameters=parameters), skipped, differences


def _same_value(text: Any, value: Any) -> bool:
    if isinstance(value, bool):
        return str(text).strip().lower() in (("true", "1") if value else ("false", "0"))
    if isinstance(value, int | float):
        return float(text) == float(value)
    return str(text) == str(value)


def run_fmpy_ssp(path: Path, stop: float, parameter_set: Any = None,
                 usage: list[tuple[float, float, float]] | None = None,
                 initial_exchange: bool = False, profiler: cProfile.Profile | None = None
                 ) -> tuple[float, int, Any]:
    """(µs per step of simulate_ssp's loop, steps, result array); ``profiler``, if
    given, runs over the loop only.

    ``simulate_ssp`` initializes every FMU with its inputs at their start values and
    steps the first step with every input at 0.0 (its connectors start at 0.0 and it
    exchanges nothing before the loop): arm2's drives then start at q = 0, not at the
    plan's first pose. ``initial_exchange`` does the exchange a master does at
    initialization through fmpy's own hooks, before the loop (the loop is untouched):
    the outputs of each FMU, once initialized, become start values (``parameter_set``
    entries) of the connected inputs of the FMUs initialized after it, and after the
    last one every connector takes its source's initialized output.
    """
    import fmpy.ssp.simulation as fs
    from fmpy.ssp.ssd import Parameter, ParameterSet

    marks: dict[str, Any] = {}
    inst, free, read = fs.instantiate_fmu, fs.free_fmu, fs.read_ssd
    seen: dict[str, Any] = {}
    if initial_exchange:  # a copy: the hook adds the inputs' start values to it
        parameter_set = ParameterSet(name="SSD bindings and initial inputs", parameters=list(
            parameter_set.parameters if parameter_set is not None else []))

    def reading(*args: Any, **kwargs: Any) -> Any:
        seen["ssd"] = ssd = read(*args, **kwargs)
        seen["connections"] = fs.get_connections(ssd.system)
        seen["initialized"] = set()
        return ssd

    def timed_instantiate(component: Any, *args: Any, **kwargs: Any) -> Any:
        if profiler is not None:
            profiler.disable()
        result = inst(component, *args, **kwargs)
        if initial_exchange:
            seen["initialized"].add(component.name)
            for source, target in seen["connections"]:
                if source.parent is component:
                    value = fs.get_value(component, source.name)
                    target.value = value  # the input of the first step
                    if target.parent.name not in seen["initialized"]:
                        parameter_set.parameters.append(Parameter(
                            name=f"{target.parent.name}.{target.name}", type="Real",
                            value=value))
        marks["start"] = Usage()
        if profiler is not None:
            profiler.enable()
        return result

    def timed_free(component: Any) -> Any:
        if profiler is not None:
            profiler.disable()
        marks.setdefault("end", Usage())
        return free(component)

    fs.instantiate_fmu, fs.free_fmu, fs.read_ssd = timed_instantiate, timed_free, reading
    try:
        result = fs.simulate_ssp(str(path), stop_time=stop, step_size=H,
                                 parameter_set=parameter_set)
    finally:
        fs.instantiate_fmu, fs.free_fmu, fs.read_ssd = inst, free, read
    steps = len(result)
    if usage is not None:
        usage.append(marks["end"].since(marks["start"], steps))
    return 1e6 * (marks["end"].wall - marks["start"].wall) / steps, steps, result


def fmpy_finals(result: Any, stop: float) -> tuple[dict[str, float], float]:
    """(values, time) after the fmpy.ssp step that ends nearest ``stop``: its rows are
    stamped with the step's start, and its float time may take one step more (15 s at
    1 ms: 15 001 steps, the last one ending at 15.001 s)."""
    ends = [float(t) + H for t in result["time"]]
    row = min(range(len(ends)), key=lambda i: abs(ends[i] - stop))
    return {k: float(result[k][row]) for k in CHECKED if k in result.dtype.names}, ends[row]


# -- (d) libcosim ---------------------------------------------------------------------------

def libcosim_version() -> str | None:
    """libcosimpy's version, None when it is not installed."""
    from importlib import metadata

    try:
        return metadata.version("libcosimpy")
    except metadata.PackageNotFoundError:
        return None


def run_libcosim(path: Path, stop: float, usage: list[tuple[float, float, float]] | None = None,
                 observe: bool = True, parameters: Sequence[str] = ()
                 ) -> tuple[float, int, dict[str, float]]:
    """(µs per step of libcosim's loop, steps, the check outputs at the stop time).

    ``from_ssp_file`` with the step given (libcosim would take the SSD's
    ``com.opensimulationplatform`` base step otherwise), the bindings applied by
    libcosim itself; a buffered time-series observer on every Real and Integer output
    (``observe``; without it libcosim reads only the connected outputs and nothing is
    returned). ``parameters`` (``instance.variable``, Real or Integer) are observed too
    and returned, to check that libcosim applied the bindings.
    """
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)  # its default (debug) prints FMI Library chatter
    execution = CosimExecution.from_ssp_file(str(path), step_size=round(H * TICKS))
    observer = CosimObserver.create_time_series(buffer_size=4)
    checked: dict[str, tuple[int, int, int]] = {}
    if observe:
        execution.add_observer(observer)
    for info in execution.slave_infos() if observe else ():
        for var in execution.slave_variables(info.index):
            name = f"{info.name.decode()}.{var.name.decode()}"
            if var.type not in (CosimVariableType.REAL.value, CosimVariableType.INTEGER.value
                                ) or (var.causality != CosimVariableCausality.OUTPUT.value
                                      and name not in parameters):
                continue
            if not observer.start_time_series(info.index, var.reference,
                                              CosimVariableType(var.type)):
                raise RuntimeError(f"libcosim: cannot observe {name}")
            if name in CHECKED or name in parameters:
                checked[name] = (info.index, var.reference, var.type)
    steps = round(stop * TICKS) // round(H * TICKS)
    if not execution.step(1):  # initialization and the first step
        raise RuntimeError(f"libcosim: first step failed: {_libcosim_error()}")
    start = Usage()
    if not execution.simulate_until(round(stop * TICKS)):
        raise RuntimeError(f"libcosim: simulate_until failed: {_libcosim_error()}")
    end = Usage()
    reached = execution.status().current_time
    if reached != round(stop * TICKS):
        raise RuntimeError(f"libcosim stopped at {reached} ns, not {round(stop * TICKS)}")
    if usage is not None:
        usage.append(end.since(start, steps - 1))
    finals = {}
    for name, (index, reference, var_type) in checked.items():
        samples = (observer.time_series_real_samples if var_type == CosimVariableType.REAL.value
                   else observer.time_series_integer_samples)
        times, _steps, values = samples(index, reference, from_step=max(steps - 2, 0),
                                        sample_count=4)
        at_stop = [v for t, v in zip(times, values) if t == reached]
        if not at_stop:
            raise RuntimeError(f"libcosim: no sample of {name} at the stop time")
        finals[name] = at_stop[-1]
    return 1e6 * (end.wall - start.wall) / (steps - 1), steps, finals


def _libcosim_error() -> str:
    from libcosimpy._internal import get_last_error_message

    return get_last_error_message()


# -- values and FMI calls per step ---------------------------------------------------------

_COUNTED = ("get_real", "get_integer", "get_boolean", "get_string",
            "set_real", "set_integer", "set_boolean", "set_string")


@contextlib.contextmanager
def counted_fmu_calls() -> Iterator[dict[str, list[int]]]:
    """Count pythonfmu's getter/setter calls (and values) of every FMU in this process.

    A pythonfmu FMU loaded into a Python host runs the host's ``pythonfmu`` package, so
    wrapping ``Fmi2Slave``'s methods sees the calls of every tool alike (libcosim's
    worker thread included); the methods a slave class overrides (the arm2 FMUs'
    ``ConformingSlave.get_real``/``set_real``) are wrapped too, in the classes loaded
    so far and in those loaded inside the block, and a call is counted once however
    many of the wrapped methods it passes through. Yields ``{method: [calls, values]}``.
    """
    import threading

    from pythonfmu.fmi2slave import Fmi2Slave

    counts = {name: [0, 0] for name in _COUNTED}
    inside = threading.local()
    restore: list[tuple[type, str, Any]] = []

    def wrap(name: str, method: Callable[..., Any]) -> Callable[..., Any]:
        def counting(self: Any, vrs: Any, *args: Any) -> Any:
            if getattr(inside, "depth", 0):  # an override calling its base: counted
                return method(self, vrs, *args)
            entry = counts[name]
            entry[0] += 1
            entry[1] += len(vrs)
            inside.depth = 1
            try:
                return method(self, vrs, *args)
            finally:
                inside.depth = 0
        return counting

    def wrap_class(cls: type) -> None:
        for name in _COUNTED:
            method = cls.__dict__.get(name)
            if method is not None:
                restore.append((cls, name, method))
                setattr(cls, name, wrap(name, method))

    def every_subclass(cls: type) -> Iterator[type]:
        for sub in cls.__subclasses__():
            yield sub
            yield from every_subclass(sub)

    wrap_class(Fmi2Slave)
    for sub in list(every_subclass(Fmi2Slave)):
        wrap_class(sub)
    previous = Fmi2Slave.__dict__.get("__init_subclass__")

    def init_subclass(cls: type, **kwargs: Any) -> None:
        super(Fmi2Slave, cls).__init_subclass__(**kwargs)
        wrap_class(cls)

    Fmi2Slave.__init_subclass__ = classmethod(init_subclass)  # type: ignore[assignment]
    try:
        yield counts
    finally:
        if previous is None:
            del Fmi2Slave.__init_subclass__
        else:
            Fmi2Slave.__init_subclass__ = previous  # type: ignore[assignment]
        for cls, name, method in reversed(restore):
            setattr(cls, name, method)


def calls_per_step(path: Path, tools: Sequence[str], pset: Any = None,
                   short: float = 0.1, long: float = 0.3) -> dict[str, dict[str, float]]:
    """Getter/setter calls and values per step of each tool: the difference of a short
    and a long run over the difference of their steps (initialization cancels)."""
    def orchestrate(stop: float) -> int:
        return run_orchestrator(path, stop)[2].steps

    def bare(stop: float) -> int:
        return run_bare(path, stop)[1]

    def fmpy_ssp(stop: float) -> int:
        return run_fmpy_ssp(path, stop, pset, initial_exchange=True)[1]

    def libcosim(stop: float) -> int:
        return run_libcosim(path, stop)[1]

    runners = {"orchestrate": orchestrate, "bare": bare, "fmpy-ssp": fmpy_ssp,
               "libcosim": libcosim}
    out: dict[str, dict[str, float]] = {}
    for tool in tools:
        totals = []
        for stop in (short, long):
            with counted_fmu_calls() as counts:
                steps = runners[tool](stop)
            totals.append((steps, {k: list(v) for k, v in counts.items()}))
        (s0, c0), (s1, c1) = totals
        per_step = {}
        for kind in _COUNTED:
            calls = (c1[kind][0] - c0[kind][0]) / (s1 - s0)
            values = (c1[kind][1] - c0[kind][1]) / (s1 - s0)
            if calls or values:
                per_step[f"{kind} calls"] = calls
                per_step[f"{kind} values"] = values
        out[tool] = per_step
    return out


# -- overhead breakdown -----------------------------------------------------------------------

class _Batch:
    def __init__(self, vrs: Any, values: Any) -> None:
        self.vrs, self.values, self.size = vrs, values, len(vrs)


class NoopSlave:
    """The orchestrator's view of a slave (buffers, names) with no FMU behind it."""

    def __init__(self, name: str, read: dict[str, list[str]], write: dict[str, list[str]]
                 ) -> None:
        from fmpy.fmi2 import fmi2Real, fmi2ValueReference

        self.name = name
        self.seconds = 0.0
        self.read_names = {t: list(v) for t, v in read.items() if v}
        self.write_names = {t: list(v) for t, v in write.items() if v}
        self.read = {t: _Batch((fmi2ValueReference * len(v))(), (fmi2Real * len(v))())
                     for t, v in self.read_names.items()}
        self.write = {t: _Batch((fmi2ValueReference * len(v))(), (fmi2Real * len(v))())
                      for t, v in self.write_names.items()}

    def get_values(self) -> None:
        pass

    def set_values(self) -> None:
        pass

    def do_step(self, current_time: float, step_size: float) -> None:
        pass

    def exit_initialization(self) -> None:
        pass


def run_master_only(path: Path, stop: float) -> float:
    """µs per step of orchestrator.master.Master driving no-op slaves."""
    from orchestrator.master import Master
    from orchestrator.policies import POLICIES

    with opened(path) as (desc, system, _folders):
        read, write = io_sets(system)
        slaves = {n: NoopSlave(n, read[n], write[n]) for n in system.order}
        for name, comp in system.components.items():  # a finite next-event value, which
            for var in comp.event_outputs:           # costs what a real one does
                slaves[name].read["Real"].values[read[name]["Real"].index(var)] = stop
        clock = Clock()
        policy = POLICIES[desc.algorithm or "gauss-seidel"]()
        master = Master(system, slaves, system.columns(), policy,
                        desc.start_time or 0.0, stop, H, "bench", desc.event_times, [clock])
        summary = master.run()
        return 1e6 * (clock.last - clock.first) / summary.steps


def _timeit(fn: Callable[[], Any], calls: int = 3000) -> float:
    samples = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        samples.append(1e6 * (time.perf_counter() - t0) / calls)
    return best(samples)


def master_breakdown(path: Path) -> dict[str, float]:
    """µs per step of the pieces of the master's loop, on no-op slaves (best of 5)."""
    from orchestrator.master import Master
    from orchestrator.policies import POLICIES

    with opened(path) as (desc, system, _folders):
        read, write = io_sets(system)
        slaves = {n: NoopSlave(n, read[n], write[n]) for n in system.order}
        policy = POLICIES[desc.algorithm or "gauss-seidel"]()
        master = Master(system, slaves, system.columns(), policy, desc.start_time or 0.0,
                        1e6, H, "bench", desc.event_times, [])
        now = master.start + master.h
        names = list(system.order)
        out = {
            f"policy.step ({policy.name}, settle pass and propagation included)":
                _timeit(lambda: policy.step(master, 0.001, 0.001)),
            "  of which: Exchange.propagate for every component once":
                _timeit(lambda: [master.exchange.propagate(n) for n in names]),
            "  of which: settle()": _timeit(master.settle),
            "  of which: the no-op slave method calls alone":
                _timeit(lambda: [(s.set_values(), s.do_step(0.0, 0.001), s.get_values())
                                 for s in slaves.values()]),
            "_row() (built every step, even with no observer)": _timeit(master._row),
            "events.collect + next_point": _timeit(
                lambda: (master.events.collect(now), master.next_point(now))),
        }
        return out


def call_counts(path: Path) -> dict[str, int]:
    """FMI calls and FmuSlave guard entries per communication step."""
    with opened(path) as (desc, system, _folders):
        read, write = io_sets(system)
        order, settle = system.order, system.settle_order

        def n_sets(n: str) -> int:
            return sum(1 for v in write[n].values() if v)

        def n_gets(n: str) -> int:
            return sum(1 for v in read[n].values() if v)

        fmi = sum(n_sets(n) + 1 + n_gets(n) for n in order) + \
            sum(n_sets(n) + n_gets(n) for n in settle)
        return {"fmi_calls": fmi, "guards": 3 * len(order) + 2 * len(settle),
                "settle_fmi_calls": sum(n_sets(n) + n_gets(n) for n in settle),
                "components": len(order), "settle_components": len(settle),
                "links": len(system.connections)}


@contextlib.contextmanager
def initialized_slave(path: Path, component: str) -> Iterator[Any]:
    """An :class:`orchestrator.slave.FmuSlave` of ``component`` of the archive ``path``,
    instantiated, its assignments set, out of initialization; closed on exit."""
    from orchestrator.slave import FmuSlave

    with opened(path) as (desc, system, folders):
        read, write = io_sets(system)
        comp = system.components[component]
        slave = FmuSlave(comp, Path(folders[comp.fmu]), read[component], write[component])
        try:
            slave.instantiate(0.0, 1e9)
            values = [(a.variable, a.type, a.value) for a in system.assignments
                      if a.component == component]
            if values:
                slave.set_start_values(values)
            slave.enter_initialization()
            slave.exit_initialization()
            yield slave
        finally:
            slave.close()


def _per_call_us(fn: Callable[[], None], calls: int) -> float:
    """µs per call of ``fn``, a loop of ``calls`` calls, timed as one."""
    t0 = time.perf_counter()
    fn()
    return 1e6 * (time.perf_counter() - t0) / calls


def _adapter_step_loops(slave: Any, calls: int
                        ) -> tuple[Callable[[], None], Callable[[], None]]:
    """(FmuSlave.do_step loop, bare fmi2DoStep loop) of ``calls`` steps of H each; each
    call takes the next of 6 fresh windows of simulated time."""
    from fmpy.fmi2 import fmi2Boolean

    fmu, c = slave.fmu, slave.fmu.component
    t_list = [k * H for k in range(6 * calls)]
    chunks = iter(range(0, 6 * calls, calls))

    def orch_step() -> None:
        k = next(chunks)
        for t in t_list[k:k + calls]:
            slave.do_step(t, H)

    def bare_step() -> None:
        k = next(chunks)
        for t in t_list[k:k + calls]:
            fmu.fmi2DoStep(c, t, H, fmi2Boolean(1))

    return orch_step, bare_step


def _adapter_io_loops(slave: Any, calls: int
                      ) -> dict[str, tuple[Callable[[], None], Callable[[], None]]]:
    """``{"get_values": (FmuSlave loop, bare loop), "set_values": (…)}``, ``calls``
    calls each; the bare loops call fmi2GetReal/fmi2SetReal on the slave's own Real
    buffers (no set loop when the slave writes no Real)."""
    fmu, c = slave.fmu, slave.fmu.component
    rb, wb = slave.read["Real"], slave.write.get("Real")

    def orch_get() -> None:
        for _ in range(calls):
            slave.get_values()

    def bare_get() -> None:
        for _ in range(calls):
            fmu.fmi2GetReal(c, rb.vrs, rb.size, rb.values)

    def orch_set() -> None:
        for _ in range(calls):
            slave.set_values()

    def bare_set() -> None:
        if wb is None:
            return
        for _ in range(calls):
            fmu.fmi2SetReal(c, wb.vrs, wb.size, wb.values)

    return {"get_values": (orch_get, bare_get), "set_values": (orch_set, bare_set)}


def adapter_costs(path: Path, component: str, calls: int = 5000) -> dict[str, dict[str, float]]:
    """µs per call: FmuSlave.get_values/set_values/do_step against the bare call on the
    same instance (best of 5)."""
    with initialized_slave(path, component) as slave:
        orch_step, bare_step = _adapter_step_loops(slave, calls)
        out: dict[str, dict[str, float]] = {}
        for what, (orch, bare) in _adapter_io_loops(slave, calls).items():
            samples = interleaved(5, {"orch": lambda f=orch: _per_call_us(f, calls),
                                      "bare": lambda f=bare: _per_call_us(f, calls)})
            out[what] = {k: best(v) for k, v in samples.items()}
        # doStep: 3 repeats each over fresh time windows (6 windows in total)
        samples = interleaved(3, {"orch": lambda: _per_call_us(orch_step, calls),
                                  "bare": lambda: _per_call_us(bare_step, calls)})
        out["do_step"] = {k: best(v) for k, v in samples.items()}
        return out


def guard_cost(calls: int = 20000) -> float:
    """µs per ``with FmuSlave._guard(...)`` around nothing."""
    from types import SimpleNamespace

    from orchestrator.slave import FmuSlave

    ns = SimpleNamespace(messages=[], seconds=0.0, name="x", time=0.0, fatal=False)
    samples = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(calls):
            with FmuSlave._guard(ns, "fmi2Get"):
                pass
        samples.append(1e6 * (time.perf_counter() - t0) / calls)
    return best(samples)


class ProfilingClock(Clock):
    """Profiles the stepping loop only: from the first ``record`` to ``finish``."""

    def __init__(self) -> None:
        super().__init__()
        self.profiler = cProfile.Profile()

    def record(self, t: float, values: Sequence[float]) -> None:
        super().record(t, values)
        if self.rows == 1:
            self.profiler.enable()

    def finish(self, summary: Any) -> None:
        self.profiler.disable()


def _area(filename: str) -> str:
    if "/orchestrator/master.py" in filename:
        return "orchestrator/master.py"
    if "/orchestrator/slave.py" in filename:
        return "orchestrator/slave.py"
    if "/orchestrator/" in filename:
        return "orchestrator (other)"
    if filename.endswith("contextlib.py"):
        return "contextlib (FmuSlave._guard's context manager)"
    if "/fmpy/" in filename:
        # cProfile does not see ctypes calls: their time (pythonfmu's C++ glue
        # included) is the own time of fmpy's _call
        return "fmpy _call (incl. ctypes + pythonfmu C++ glue)"
    if "/resources/" in filename or "pythonfmu" in filename:
        return "FMU Python code (models + pythonfmu Fmi2Slave)"
    if "/benchmarks/" in filename:
        return "benchmark observer"
    return "other"


def _shares(stats: pstats.Stats, area: Callable[[str], str]) -> dict[str, float]:
    """Share of own time per area, builtins charged to their callers."""
    areas: dict[str, float] = {}
    for (filename, _line, _func), (_cc, _nc, tt, _ct, callers) in stats.stats.items():
        if filename == "~" and callers:  # a builtin: charge it to its callers
            for (c_file, _l, _f), caller_stats in callers.items():
                areas[area(c_file)] = areas.get(area(c_file), 0.0) + caller_stats[2]
        else:
            areas[area(filename)] = areas.get(area(filename), 0.0) + tt
    total = sum(areas.values()) or 1.0
    return {k: v / total for k, v in sorted(areas.items(), key=lambda kv: -kv[1])}


def profile(path: Path, stop: float, out: str | None
            ) -> tuple[str, dict[str, float], float]:
    """cProfile of the orchestrator's stepping loop; (top functions, share of own time
    per area with builtins charged to their callers, profiled µs per step)."""
    from orchestrator.run import run_ssp
    from orchestrator.settings import RunSettings

    clock = ProfilingClock()
    summary = run_ssp(path, RunSettings(stop_time=stop, step_size=H), [clock])
    if out:
        clock.profiler.dump_stats(out)
    stats = pstats.Stats(clock.profiler)
    shares = _shares(stats, _area)
    text = io.StringIO()
    stats.stream = text
    stats.sort_stats("tottime").print_stats(30)
    return text.getvalue(), shares, 1e6 * (clock.last - clock.first) / summary.steps


def _fmpy_area(filename: str) -> str:
    if filename.endswith("/fmpy/ssp/simulation.py"):
        return "fmpy.ssp loop (simulation.py: do_step, get_value, set_value)"
    if filename.endswith("/fmpy/fmi2.py"):
        return "fmpy FMU2Slave.getReal/setReal/doStep (lists -> new ctypes arrays per call)"
    if "/fmpy/" in filename:
        return "fmpy _call (incl. ctypes + pythonfmu C++ glue)"
    if "/resources/" in filename or "pythonfmu" in filename:
        return "FMU Python code (models + pythonfmu Fmi2Slave)"
    if filename.endswith("contextlib.py") or "/benchmarks/" in filename:
        return "other"
    return "other"


def profile_fmpy_ssp(path: Path, stop: float, parameter_set: Any
                     ) -> tuple[dict[str, float], dict[str, float], float]:
    """cProfile of simulate_ssp's stepping loop (as timed: bindings, initial exchange):
    (share of own time per area, calls per step of fmpy's FMU2Slave methods, profiled
    µs per step)."""
    profiler = cProfile.Profile()
    profiled, steps, _ = run_fmpy_ssp(path, stop, parameter_set, initial_exchange=True,
                                      profiler=profiler)
    stats = pstats.Stats(profiler)
    calls = {f"FMU2Slave.{func}": nc / steps
             for (filename, _line, func), (_cc, nc, _tt, _ct, _callers) in stats.stats.items()
             if filename.endswith("/fmpy/fmi2.py") and func in ("getReal", "setReal",
                                                                 "getBoolean", "setBoolean",
                                                                 "getInteger", "doStep")}
    return _shares(stats, _fmpy_area), calls, profiled


# -- report -----------------------------------------------------------------------------------

ORCH = "orchestrator"
RECORDER = "orchestrator + Recorder"
BARE = "bare (fmpy fmi2* wrappers)"
POINTERS = "bare (ctypes pointers)"
NO_SETTLE = "bare without the settle pass"
FMPY = "fmpy.ssp + parameter_set (SSD bindings, initial exchange)"
FMPY_NO_EXCHANGE = "fmpy.ssp + parameter_set (SSD bindings only)"
FMPY_PLAIN = "fmpy.ssp, FMU defaults (bindings ignored)"
LIBCOSIM = "libcosim"
LIBCOSIM_BLIND = "libcosim without observer (connected outputs only)"
MASTER = "master logic only (no-op slaves)"


def _tools(args: argparse.Namespace) -> list[str]:
    tools = [t.strip() for t in args.tools.split(",") if t.strip()]
    unknown = [t for t in tools if t not in TOOLS]
    if unknown:
        raise SystemExit(f"unknown tool(s) {', '.join(unknown)} (known: {', '.join(TOOLS)})")
    if "orchestrate" not in tools:  # the reference of every ratio and value check
        tools.insert(0, "orchestrate")
    if args.no_fmpy_ssp and "fmpy-ssp" in tools:
        tools.remove("fmpy-ssp")
    if "libcosim" in tools and libcosim_version() is None:
        print('libcosim: not installed (pip install -e ".[bench]")\n')
        tools.remove("libcosim")
    return tools


def _checks(stop: float, finals: dict[str, dict[str, float]],
            steps: dict[str, tuple[int, float]]) -> list[list[str]]:
    """Rows: the check outputs at the stop time per tool, and their difference from
    the orchestrator's."""
    rows = []
    reference = finals[ORCH]
    for tool, values in finals.items():
        n, end = steps[tool]
        cells = [f"{stop:g}", tool, str(n), f"{end:.15g}"]
        for key in CHECKED:
            if key in reference:
                value = values.get(key)
                cells.append("—" if value is None else f"{value:.10g}")
                cells.append("—" if value is None else f"{value - reference[key]:.2e}")
        rows.append(cells)
    return rows


Runner = Callable[[list[tuple[float, float, float]]], float]  # usage list -> µs/step


class SystemRuns:
    """The runs of one system: their warm-up and value checks per stop time, the timed
    runners (registered in the order they are interleaved and reported), their
    :meth:`Usage.since` figures, and the tables printed from them.

    ``result`` collects the figures written to the JSON; ``tools`` loses a tool that
    fails (libcosim) for the stop times after.
    """

    def __init__(self, name: str, path: Path, tools: Sequence[str],
                 args: argparse.Namespace) -> None:
        self.name, self.path, self.args = name, path, args
        self.variants = not args.main_only
        self.result: dict[str, Any] = {"stops": {}}
        self.tools = list(tools)
        self.notes: list[str] = []
        self.pset = self._fmpy_parameter_set() if "fmpy-ssp" in self.tools else None
        self.runners: dict[str, Callable[[], float]] = {}
        self.usage: dict[str, list[tuple[float, float, float]]] = {}
        self.totals: dict[float, list[float]] = {}
        self.checks: dict[float, tuple[dict[str, dict[str, float]],
                                       dict[str, tuple[int, float]]]] = {}
        self.assigned: dict[str, float] = {}
        if "libcosim" in self.tools:  # what libcosim must have applied
            from orchestrator.run import check

            self.assigned = {f"{a.component}.{a.variable}": a.value
                             for a in check(path).assignments if a.type in ("Real", "Integer")}

    def _fmpy_parameter_set(self) -> Any:
        """The SSD's bindings for fmpy.ssp (:func:`ssd_parameter_set`), noted."""
        pset, skipped, differences = ssd_parameter_set(self.path)
        self.result["fmpy_parameters"] = len(pset.parameters)
        self.result["fmpy_skipped_parameters"] = skipped
        self.result["fmpy_parameter_differences"] = differences
        self.notes.append(f"fmpy.ssp + parameter_set: the SSD's {len(pset.parameters)} "
                          f"bound non-String values as read by fmpy.ssp.ssd.read_ssd "
                          f"(Strings skipped: {', '.join(skipped) or 'none'}); "
                          f"against the orchestrator's resolved assignments: "
                          f"{'; '.join(differences) or 'identical'}.")
        return pset

    def add(self, stop: float, run: str, fn: Runner) -> None:
        """Register the timed run ``run`` at ``stop`` [s]; ``fn`` gets its usage list."""
        key = f"{stop:g}|{run}"
        self.usage[key] = []
        self.runners[key] = lambda fn=fn, u=self.usage[key]: fn(u)

    def prepare(self, stop: float, first: bool) -> None:
        """Warm up and check every tool at ``stop`` [s] (``first``: the first stop
        time) and register its timed runs."""
        path = self.path
        finals: dict[str, dict[str, float]] = {}
        steps: dict[str, tuple[int, float]] = {}
        # warm-up and check: the bare loop must reproduce the orchestrator exactly
        _, _, summary, rec = run_orchestrator(path, stop, recorder=True)
        last = dict(zip(rec.columns, rec.rows[-1], strict=True))
        finals[ORCH] = {k: last[k] for k in CHECKED if k in last}
        steps[ORCH] = (summary.steps, summary.end_time)
        stop_result = self.result["stops"][f"{stop:g}"] = {"steps": summary.steps}
        self.totals[stop] = []
        self.add(stop, ORCH, lambda u, s=stop, t=self.totals[stop]: _orch(path, s, t, u))
        if self.variants:
            self.add(stop, RECORDER, lambda u, s=stop: run_orchestrator(path, s, True, u)[0])
        if "bare" in self.tools:
            self._prepare_bare(stop, last, stop_result, finals, steps)
        if "fmpy-ssp" in self.tools:
            self._prepare_fmpy(stop, finals, steps)
        if "libcosim" in self.tools:
            self._prepare_libcosim(stop, first, finals, steps)
        if self.variants:
            self.add(stop, MASTER, lambda u, s=stop: run_master_only(path, s))
        self.checks[stop] = (finals, steps)

    def _prepare_bare(self, stop: float, last: dict[str, float], stop_result: dict[str, Any],
                      finals: dict[str, dict[str, float]],
                      steps: dict[str, tuple[int, float]]) -> None:
        """The bare loop: checked against the orchestrator's final values ``last``."""
        path = self.path
        _, bare_steps, final = run_bare(path, stop)
        diffs = [abs(last[k] - v) for k, v in final.items() if k in last]
        stop_result["bare_check_max_abs_diff"] = max(diffs) if diffs else None
        stop_result["bare_check_values"] = len(diffs)
        finals["bare"] = {k: final[k] for k in CHECKED if k in final}
        steps["bare"] = (bare_steps, stop)
        self.add(stop, BARE, lambda u, s=stop: run_bare(path, s, usage=u)[0])
        if self.variants:
            self.add(stop, POINTERS, lambda u, s=stop: run_bare(path, s, True, usage=u)[0])
            self.add(stop, NO_SETTLE,
                     lambda u, s=stop: run_bare(path, s, False, False, u)[0])

    def _prepare_fmpy(self, stop: float, finals: dict[str, dict[str, float]],
                      steps: dict[str, tuple[int, float]]) -> None:
        """fmpy.ssp with the SSD's bindings and the initial exchange (timed), without
        the exchange (checked only) and, as a variant, with the FMU defaults."""
        path, pset = self.path, self.pset
        _, fmpy_steps, bound = run_fmpy_ssp(path, stop, pset, initial_exchange=True)
        finals[FMPY], end = fmpy_finals(bound, stop)
        steps[FMPY] = (fmpy_steps, end)
        self.add(stop, FMPY, lambda u, s=stop: run_fmpy_ssp(path, s, pset, u, True)[0])
        _, fmpy_steps, as_is = run_fmpy_ssp(path, stop, pset)  # checked, not timed
        finals[FMPY_NO_EXCHANGE], end = fmpy_finals(as_is, stop)
        steps[FMPY_NO_EXCHANGE] = (fmpy_steps, end)
        if self.variants:
            _, plain_steps, plain = run_fmpy_ssp(path, stop)
            finals[FMPY_PLAIN], end = fmpy_finals(plain, stop)
            steps[FMPY_PLAIN] = (plain_steps, end)
            self.add(stop, FMPY_PLAIN, lambda u, s=stop: run_fmpy_ssp(path, s, None, u)[0])

    def _prepare_libcosim(self, stop: float, first: bool,
                          finals: dict[str, dict[str, float]],
                          steps: dict[str, tuple[int, float]]) -> None:
        """libcosim; a failure is noted and drops it for this system. At the ``first``
        stop time its parameter values are checked against the assignments."""
        path, assigned = self.path, self.assigned
        try:
            _, cosim_steps, cosim_final = run_libcosim(path, stop, parameters=list(assigned))
        except Exception as err:  # report why, keep going without it
            self.notes.append(f"libcosim failed on {self.name}: {type(err).__name__}: {err}")
            self.tools.remove("libcosim")
            return
        if first:
            wrong = [f"{k} = {cosim_final.get(k)!r} (SSD: {v!r})"
                     for k, v in assigned.items() if cosim_final.get(k) != v]
            self.notes.append(f"libcosim applied the SSD's bindings: {len(assigned)} Real "
                              f"and Integer parameter values read back from it, "
                              f"{len(assigned) - len(wrong)} equal to the orchestrator's "
                              f"assignments" + (f"; differ: {'; '.join(wrong)}" if wrong
                                                else "") + ".")
        finals[LIBCOSIM] = {k: v for k, v in cosim_final.items() if k in CHECKED}
        steps[LIBCOSIM] = (cosim_steps, stop)
        self.add(stop, LIBCOSIM, lambda u, s=stop: run_libcosim(path, s, u)[0])
        if self.variants:
            self.add(stop, LIBCOSIM_BLIND,
                     lambda u, s=stop: run_libcosim(path, s, u, observe=False)[0])

    def measure(self) -> tuple[dict[str, list[float]], dict[str, float], dict[str, float]]:
        """Every registered run, interleaved ``--repeats`` times: (samples, best,
        median) [µs/step] per run, all kept in ``result``."""
        result = self.result
        samples = interleaved(self.args.repeats, self.runners)
        result["samples_us_per_step"] = samples
        result["usage"] = self.usage
        result["orchestrator_total_us_per_step"] = {f"{s:g}": v for s, v in self.totals.items()}
        result["notes"] = self.notes
        b = {k: best(v) for k, v in samples.items()}
        m = {k: median(v) for k, v in samples.items()}
        result["best"], result["median"] = b, m
        return samples, b, m

    def print_counts(self) -> None:
        """The FMI calls, guard entries and connections per orchestrator step."""
        counts = call_counts(self.path)
        self.result["call_counts"] = counts
        print(f"## {self.name}\n\nPer step (orchestrator): {counts['fmi_calls']} FMI calls "
              f"({counts['settle_fmi_calls']} of them in the settle pass over "
              f"{counts['settle_components']} components), {counts['guards']} "
              f"FmuSlave._guard entries, {counts['links']} connections.\n")

    def _stop_rows(self, stop: float, samples: dict[str, list[float]], b: dict[str, float],
                   m: dict[str, float]) -> list[list[str]]:
        """The rows of the table of ``stop`` [s]: every run, then the whole call."""
        keys = [k for k in samples if k.startswith(f"{stop:g}|")]
        orch, bare = f"{stop:g}|{ORCH}", f"{stop:g}|{BARE}"
        usage, totals = self.usage, self.totals
        rows = []
        for key in keys:
            cpu = [c for c, _, _ in usage[key]]
            kernel = [k for _, k, _ in usage[key]]
            switches = [s for _, _, s in usage[key]]
            rows.append([key.split("|", 1)[1], fmt(b[key], 1), fmt(m[key], 1),
                         ratio(b[key], b[orch]),
                         ratio(b[key], b.get(bare)) if bare in b else "—",
                         fmt(median(cpu), 2) if cpu else "—",
                         fmt(median(kernel), 1) if kernel else "—",
                         fmt(median(switches), 2) if switches else "—"])
        rows.append(["orchestrator, whole call (setup incl.)", fmt(best(totals[stop]), 1),
                     fmt(median(totals[stop]), 1), "—",
                     ratio(best(totals[stop]), b.get(bare)) if bare in b else "—",
                     "—", "—", "—"])
        return rows

    def print_stop(self, stop: float, samples: dict[str, list[float]], b: dict[str, float],
                   m: dict[str, float]) -> None:
        """The table of every run at ``stop`` [s] and the orchestrator's overhead over
        the bare loop."""
        rows = self._stop_rows(stop, samples, b, m)
        orch, bare = f"{stop:g}|{ORCH}", f"{stop:g}|{BARE}"
        stop_result = self.result["stops"][f"{stop:g}"]
        check = ""
        if "bare_check_max_abs_diff" in stop_result:
            check = (f"; bare loop final values vs orchestrator: max |Δ| = "
                     f"{stop_result['bare_check_max_abs_diff']!r} over "
                     f"{stop_result['bare_check_values']} values")
        print(f"### {self.name}, stop {stop:g} s ({stop_result['steps']} steps{check})\n")
        print(table(["run", "best µs/step", "median µs/step", "this / orchestrator (best)",
                     "this / bare (best)", "CPU / wall", "kernel CPU µs/step",
                     "context switches / step"],
                    rows))
        if bare in b:
            over = b[orch] - b[bare]
            master = b.get(f"{stop:g}|{MASTER}")
            print(f"\norchestrator − bare = {over:.1f} µs/step "
                  f"({100 * over / b[orch]:.0f}% of the orchestrator's step)"
                  + (f"; master logic alone = {master:.1f} µs/step." if master
                     else "."))
        print()

    def print_all_stops(self, stops: Sequence[float], samples: dict[str, list[float]],
                        b: dict[str, float]) -> None:
        """Every run's best [µs/step] at every stop time, side by side."""
        runs = list(dict.fromkeys(k.split("|", 1)[1] for k in samples))
        header = ["run"] + [f"{s:g} s: best µs/step (× orchestrator)" for s in stops]
        rows = [[run] + [f"{fmt(b[f'{s:g}|{run}'], 1)} "
                         f"({ratio(b[f'{s:g}|{run}'], b[f'{s:g}|{ORCH}'])})"
                         if f"{s:g}|{run}" in b else "—" for s in stops]
                for run in runs]
        print(f"### {self.name}, all stop times (best of {self.args.repeats})\n")
        print(table(header, rows) + "\n")

    def print_checks(self, stops: Sequence[float]) -> None:
        """The check outputs of every tool at every stop time, then the notes."""
        checks = self.checks
        header = ["stop [s]", "tool", "steps run", "values at [s]"]
        for key in CHECKED:
            if key in checks[stops[0]][0][ORCH]:
                header += [key, "− orchestrator"]
        rows = [row for stop in stops for row in _checks(stop, *checks[stop])]
        self.result["checks"] = {f"{s:g}": {"finals": c[0], "steps": c[1]}
                                 for s, c in checks.items()}
        print(f"### {self.name}: the same model? Check outputs at the stop time\n")
        print(table(header, rows) + "\n")
        for note in self.notes:
            print(note + "\n")

    def print_calls_per_step(self) -> None:
        """pythonfmu getter/setter calls and values per step of every tool."""
        per_step = calls_per_step(self.path, self.tools, self.pset)
        self.result["values_and_calls_per_step"] = per_step
        kinds = list(dict.fromkeys(k for v in per_step.values() for k in v))
        print(f"### {self.name}: pythonfmu getter/setter calls and values per step "
              "(doStep: one per component and step in every tool)\n")
        print(table(["tool"] + kinds,
                    [[tool] + [fmt(v.get(k, 0.0), 1) for k in kinds]
                     for tool, v in per_step.items()]) + "\n")

    def print_fmpy_profile(self) -> None:
        """cProfile of fmpy.ssp's stepping loop over ``--profile-stop-time``."""
        stop = self.args.profile_stop_time
        shares, calls, profiled = profile_fmpy_ssp(self.path, stop, self.pset)
        self.result["fmpy_profile_shares"] = shares
        self.result["fmpy_profile_calls_per_step"] = calls
        print(f"### {self.name}: cProfile of fmpy.ssp's stepping loop "
              f"({stop:g} s; {profiled:.0f} µs/step under the "
              "profiler): own time by area, builtins charged to their callers\n")
        print(table(["area", "share of own time"],
                    [[k, f"{100 * v:.1f}%"] for k, v in shares.items()]))
        print("\nfmpy calls per step: " + ", ".join(f"{k} {v:.1f}"
                                                  for k, v in calls.items()) + "\n")


def bench_system(name: str, path: Path, stops: Sequence[float], tools: Sequence[str],
                 args: argparse.Namespace) -> dict[str, Any]:
    """Every run of one system at every stop time, interleaved; prints its tables and
    returns its figures."""
    runs = SystemRuns(name, path, tools, args)
    for stop in stops:
        runs.prepare(stop, first=stop == stops[0])
    samples, b, m = runs.measure()
    runs.print_counts()
    for stop in stops:
        runs.print_stop(stop, samples, b, m)
    if len(stops) > 1:
        runs.print_all_stops(stops, samples, b)
    runs.print_checks(stops)
    if not args.no_counts:
        runs.print_calls_per_step()
    if not args.no_profile and "fmpy-ssp" in runs.tools:
        runs.print_fmpy_profile()
    return runs.result


def main(argv: list[str] | None = None) -> None:
    global H
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stop-time", type=float, default=15.0)
    parser.add_argument("--stop-times", default=None, metavar="T1,T2,...",
                        help="several stop times [s], all interleaved in one run "
                             "(overrides --stop-time)")
    parser.add_argument("--step-size", type=float, default=H, help="communication step [s]")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--systems", default="arm2,chain")
    parser.add_argument("--tools", default=",".join(TOOLS),
                        help=f"comma-separated, of {', '.join(TOOLS)} (orchestrate always runs)")
    parser.add_argument("--main-only", action="store_true",
                        help="one run per tool (no Recorder, ctypes-pointer, no-settle, "
                             "fmpy-defaults or master-only variants), no adapter breakdown")
    parser.add_argument("--ssp", type=Path, default=None,
                        help="an arm2 archive to use instead of building one")
    parser.add_argument("--no-fmpy-ssp", action="store_true")
    parser.add_argument("--no-counts", action="store_true",
                        help="do not count the values and calls per step of each tool")
    parser.add_argument("--no-profile", action="store_true")
    parser.add_argument("--profile-stop-time", type=float, default=3.0)
    parser.add_argument("--profile-out", default=None, help="write the cProfile stats here")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    H = args.step_size
    stops = ([float(t) for t in args.stop_times.split(",")] if args.stop_times
             else [args.stop_time])
    tools = _tools(args)
    variants = not args.main_only

    payload: dict[str, Any] = {"machine": machine_facts(), "settings": vars(args),
                               "tools": tools, "systems": {}}
    payload["machine"]["libcosimpy"] = libcosim_version()
    print(f"# Per-step cost (h = {H * 1e3:g} ms, stop {', '.join(f'{s:g}' for s in stops)} s, "
          f"{args.repeats} interleaved repeats: best and median)\n")
    print("machine: " + ", ".join(f"{k} {v}" for k, v in payload["machine"].items()) + "\n")

    with tempfile.TemporaryDirectory(prefix="bench_orch_") as tmp:
        tmp_path = Path(tmp)
        paths: dict[str, Path] = {}
        for name in args.systems.split(","):
            if name == "arm2":
                paths[name] = args.ssp or build_arm2(tmp_path)
            elif name == "chain":
                paths[name] = build_chain(tmp_path)
            else:
                raise SystemExit(f"unknown system {name!r}")

        for name, path in paths.items():
            payload["systems"][name] = bench_system(name, path, stops, tools, args)

        if "arm2" in paths and variants:
            path = paths["arm2"]
            costs = adapter_costs(path, "rotation")
            guard = guard_cost()
            payload["adapter_us_per_call"] = costs
            payload["guard_us"] = guard
            rows = [[what, fmt(v["orch"], 2), fmt(v["bare"], 2), fmt(v["orch"] - v["bare"], 2)]
                    for what, v in costs.items()]
            print("## FmuSlave adapter cost per call (arm2 'rotation' instance)\n")
            print(table(["FmuSlave method", "µs (FmuSlave)", "µs (same bare call)",
                         "adapter overhead µs"], rows))
            print(f"\n`with FmuSlave._guard(...)` around nothing: {guard:.2f} µs")
            pieces = master_breakdown(path)
            payload["master_breakdown_us_per_step"] = pieces
            print("\n## Master logic on no-op slaves (arm2), µs per step\n")
            print(table(["piece", "µs/step"], [[k, fmt(v, 2)] for k, v in pieces.items()]))
        if "arm2" in paths and not args.no_profile:
            path = paths["arm2"]
            text, shares, profiled = profile(path, args.profile_stop_time, args.profile_out)
            payload["profile_shares"] = shares
            payload["profiled_us_per_step"] = profiled
            print(f"\n## cProfile of the arm2 stepping loop ({args.profile_stop_time:g} s; "
                  f"{profiled:.0f} µs/step under the profiler, which inflates "
                  "Python-call-heavy code): own time by area, builtins charged to "
                  "their callers\n")
            print(table(["area", "share of own time"],
                        [[k, f"{100 * v:.1f}%"] for k, v in shares.items()]))
            lines = [ln.replace(str(Path.cwd()) + "/", "") for ln in text.strip().splitlines()]
            print("\n```\n" + "\n".join(lines[:45]) + "\n```")
    write_json(args.json, payload)


def _orch(path: Path, stop: float, totals: list[float], usage: list[tuple[float, float, float]]
          ) -> float:
    loop, total, _, _ = run_orchestrator(path, stop, usage=usage)
    totals.append(total)
    return loop


if __name__ == "__main__":
    main()
