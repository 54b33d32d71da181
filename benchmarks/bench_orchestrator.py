"""Wall time per communication step of the orchestrator against two baselines.

Systems: ``arm2`` (the project's SSP archive, built from ssp/arm2 into a temporary
folder) and ``chain`` (ramp -> gain -> integrator from the test FMUs in tests/fmus,
no parameters, so every tool runs it with the same values).

Per system, interleaved round-robin, ``--repeats`` times (default 5), at h = 1 ms up to
``--stop-time`` (default 15 s):

orchestrator
    ``orchestrator.run.simulate`` with a clock observer only (and once more with the
    in-memory :class:`~orchestrator.observers.Recorder`); the figure is the stepping
    loop (first to last ``record``) divided by the number of steps; the run's total
    wall time (extraction, instantiation, initialization included) is reported too.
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
fmpy.ssp
    ``fmpy.ssp.simulation.simulate_ssp`` (fmpy 0.3.32) on the same archive and step;
    its loop is timed between its last ``instantiate_fmu`` and first ``free_fmu``.
    It ignores SSV parameter bindings (so on arm2 every FMU runs with its defaults:
    all four drives with the rotation joint's data) and makes one getReal/setReal
    call per connector.

Then the orchestrator's overhead (orchestrator − bare) is broken down: the master
logic alone (:class:`orchestrator.master.Master` driving no-op slaves with the same
buffers), the adapter cost per call (``FmuSlave.get_values`` / ``set_values`` /
``do_step`` against the same bare call on one instance), and one cProfile run.

Run from the repository root::

    python -m benchmarks.bench_orchestrator [--json out.json] [--profile-out arm2.prof]
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import ctypes
import io
import pstats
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

H = 1e-3
TICKS = 1_000_000_000  # the orchestrator's time resolution (orchestrator.master)


# -- systems ----------------------------------------------------------------------------

def build_arm2(dest: Path) -> Path:
    from arm2.build import build_ssp

    return build_ssp(dest / "arm2.ssp")


def build_chain(dest: Path) -> Path:
    """ramp.y -> gain.u, gain.y -> integrator.u; connectors declared (fmpy.ssp needs
    them), no parameter bindings; packed as chain.ssp."""
    from tests.ssp_helpers import build_test_fmus, component, connection, write_ssd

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

    def start(self, columns: Sequence[str], info: Any) -> None:
        self.rows = 0

    def record(self, t: float, values: Sequence[float]) -> None:
        now = time.perf_counter()
        if not self.rows:
            self.first = now
        self.last = now
        self.rows += 1

    def finish(self, summary: Any) -> None:
        pass

    def fail(self, error: Exception, summary: Any) -> None:
        pass


def run_orchestrator(path: Path, stop: float, recorder: bool = False
                     ) -> tuple[float, float, Any, Any]:
    """(µs per step of the loop, µs per step of the whole call, summary, recorder)."""
    from orchestrator.observers import Recorder
    from orchestrator.run import RunSettings, simulate

    clock = Clock()
    observers: list[Any] = [clock]
    rec = None
    if recorder:
        rec = Recorder()
        observers.append(rec)
    t0 = time.perf_counter()
    summary = simulate(path, RunSettings(stop_time=stop, step_size=H), observers)
    total = time.perf_counter() - t0
    steps = summary.steps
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

    from orchestrator.ssp import open_ssp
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
        """As orchestrator.run.simulate: instantiate all, set the assignments, enter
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

    def run(self, times: Sequence[float], h: float, algorithm: str,
            settle_pass: bool = True) -> float:
        """Step over ``times`` with the orchestrator's policy (``gauss-seidel`` or
        ``jacobi``), then its settle pass; returns the loop's wall time [s]."""
        if not self.identity:
            raise NotImplementedError("connections with a unit transformation")

        def plain(n: str) -> list[tuple[Any, int, Any, int]]:
            return [(s, si, t, ti) for s, si, t, ti, _, _ in self.copies[n]]

        order, settle_order = self.system.order, self.system.settle_order
        gs = [(self.sets[n], *self.steps[n], self.gets[n], plain(n)) for n in order]
        settle = [(self.sets[n], self.gets[n], plain(n)) for n in settle_order] \
            if settle_pass else []
        j_sets = [call for n in order for call in self.sets[n]]
        j_steps = [self.steps[n] for n in order]
        j_gets = [call for n in order for call in self.gets[n]]
        j_copies = [copy for n in order for copy in plain(n)]
        t0 = time.perf_counter()
        if algorithm == "jacobi":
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
        elif algorithm == "gauss-seidel":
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
        else:
            raise NotImplementedError(f"algorithm {algorithm!r}")
        return time.perf_counter() - t0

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


def run_bare(path: Path, stop: float, pointers: bool = False, settle_pass: bool = True
             ) -> tuple[float, int, dict[str, float]]:
    """(µs per step of the loop, steps, final values)."""
    with opened(path) as (desc, system, folders):
        bare = BareSystem(system, folders, pointers)
        try:
            bare.prepare(desc.start_time or 0.0, stop)
            times, h = grid(desc, stop)
            seconds = bare.run(times, h, desc.algorithm or "gauss-seidel", settle_pass)
            return 1e6 * seconds / len(times), len(times), bare.values()
        finally:
            bare.close()


# -- (c) fmpy.ssp ---------------------------------------------------------------------------

def assignments_as_parameter_set(path: Path) -> tuple[Any, list[str]]:
    """The orchestrator's parameter assignments (every SSV binding, resolved) as one
    fmpy ``ParameterSet``, which ``simulate_ssp(parameter_set=...)`` does apply.
    fmpy's ``set_value`` cannot set Strings: those are left out and listed."""
    from fmpy.ssp.ssd import Parameter, ParameterSet

    from orchestrator.run import check

    system = check(path)
    parameters, skipped = [], []
    for a in system.assignments:
        name = f"{a.component}.{a.variable}"
        if a.type == "String":
            start = system.components[a.component].variables[a.variable].start
            skipped.append(f"{name} ({'= FMU default' if start == a.value else 'DIFFERS'})")
            continue
        parameters.append(Parameter(name=name, type=a.type, value=a.value))
    return ParameterSet(name="orchestrator assignments", parameters=parameters), skipped


def run_fmpy_ssp(path: Path, stop: float, parameter_set: Any = None
                 ) -> tuple[float, int, Any]:
    """(µs per step of simulate_ssp's loop, steps, result array)."""
    import fmpy.ssp.simulation as fs

    marks: dict[str, float] = {}
    inst, free = fs.instantiate_fmu, fs.free_fmu

    def timed_instantiate(*args: Any, **kwargs: Any) -> Any:
        result = inst(*args, **kwargs)
        marks["start"] = time.perf_counter()
        return result

    def timed_free(component: Any) -> Any:
        marks.setdefault("end", time.perf_counter())
        return free(component)

    fs.instantiate_fmu, fs.free_fmu = timed_instantiate, timed_free
    try:
        result = fs.simulate_ssp(str(path), stop_time=stop, step_size=H,
                                 parameter_set=parameter_set)
    finally:
        fs.instantiate_fmu, fs.free_fmu = inst, free
    steps = len(result)
    return 1e6 * (marks["end"] - marks["start"]) / steps, steps, result


def compare_finals(orchestrator: dict[str, float], plain: Any, bound: Any
                   ) -> dict[str, tuple[float, float, float]]:
    """A few final values of the three runs (fmpy.ssp names connectors without the
    instance of a dotted variable, so match on the last row by name)."""
    out = {}
    for key in ("body.tilt", "body.end.x", "body.end.z", "stretch.q", "integrator.x"):
        if key in orchestrator and key in plain.dtype.names:
            out[key] = (orchestrator[key], float(plain[key][-1]), float(bound[key][-1]))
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
    from orchestrator.master import POLICIES, Master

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
    from orchestrator.master import POLICIES, Master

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
            "_collect_events + next_point": _timeit(
                lambda: (master._collect_events(now), master.next_point(now))),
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


def adapter_costs(path: Path, component: str, calls: int = 5000) -> dict[str, dict[str, float]]:
    """µs per call: FmuSlave.get_values/set_values/do_step against the bare call on the
    same instance (best of 5)."""
    from fmpy.fmi2 import fmi2Boolean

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
            fmu, c = slave.fmu, slave.fmu.component
            rb, wb = slave.read["Real"], slave.write.get("Real")
            t_list = [k * H for k in range(6 * calls)]
            chunks = iter(range(0, 6 * calls, calls))

            def timed(fn: Callable[[], None]) -> float:
                t0 = time.perf_counter()
                fn()
                return 1e6 * (time.perf_counter() - t0) / calls

            def orch_step() -> None:
                k = next(chunks)
                for t in t_list[k:k + calls]:
                    slave.do_step(t, H)

            def bare_step() -> None:
                k = next(chunks)
                for t in t_list[k:k + calls]:
                    fmu.fmi2DoStep(c, t, H, fmi2Boolean(1))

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

            out: dict[str, dict[str, float]] = {}
            for what, (orch, bare) in {"get_values": (orch_get, bare_get),
                                       "set_values": (orch_set, bare_set)}.items():
                samples = interleaved(5, {"orch": lambda f=orch: timed(f),
                                          "bare": lambda f=bare: timed(f)})
                out[what] = {k: best(v) for k, v in samples.items()}
            # doStep: 3 repeats each over fresh time windows (6 windows in total)
            samples = interleaved(3, {"orch": lambda: timed(orch_step),
                                      "bare": lambda: timed(bare_step)})
            out["do_step"] = {k: best(v) for k, v in samples.items()}
            return out
        finally:
            slave.close()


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


def profile(path: Path, stop: float, out: str | None
            ) -> tuple[str, dict[str, float], float]:
    """cProfile of the orchestrator's stepping loop; (top functions, share of own time
    per area with builtins charged to their callers, profiled µs per step)."""
    from orchestrator.run import RunSettings, simulate

    clock = ProfilingClock()
    summary = simulate(path, RunSettings(stop_time=stop, step_size=H), [clock])
    if out:
        clock.profiler.dump_stats(out)
    stats = pstats.Stats(clock.profiler)
    areas: dict[str, float] = {}
    for (filename, _line, _func), (_cc, _nc, tt, _ct, callers) in stats.stats.items():
        if filename == "~" and callers:  # a builtin: charge it to its callers
            for (c_file, _l, _f), caller_stats in callers.items():
                areas[_area(c_file)] = areas.get(_area(c_file), 0.0) + caller_stats[2]
        else:
            areas[_area(filename)] = areas.get(_area(filename), 0.0) + tt
    total = sum(areas.values()) or 1.0
    shares = {k: v / total for k, v in sorted(areas.items(), key=lambda kv: -kv[1])}
    text = io.StringIO()
    stats.stream = text
    stats.sort_stats("tottime").print_stats(30)
    return text.getvalue(), shares, 1e6 * (clock.last - clock.first) / summary.steps


# -- report -----------------------------------------------------------------------------------

def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stop-time", type=float, default=15.0)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--systems", default="arm2,chain")
    parser.add_argument("--ssp", type=Path, default=None,
                        help="an arm2 archive to use instead of building one")
    parser.add_argument("--no-fmpy-ssp", action="store_true")
    parser.add_argument("--no-profile", action="store_true")
    parser.add_argument("--profile-stop-time", type=float, default=3.0)
    parser.add_argument("--profile-out", default=None, help="write the cProfile stats here")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    stop = args.stop_time

    payload: dict[str, Any] = {"machine": machine_facts(), "settings": vars(args),
                               "systems": {}}
    print(f"# Orchestrator per-step cost (h = {H * 1e3:g} ms, stop {stop:g} s, "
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
            payload["systems"][name] = result = {}
            # warm-up and check: the bare loop must reproduce the orchestrator exactly
            _, _, summary, rec = run_orchestrator(path, stop, recorder=True)
            _, bare_steps, final = run_bare(path, stop)
            last = dict(zip(rec.columns, rec.rows[-1], strict=True))
            diffs = [abs(last[k] - v) for k, v in final.items() if k in last]
            result["steps"] = summary.steps
            result["bare_steps"] = bare_steps
            result["check_max_abs_diff"] = max(diffs) if diffs else None
            result["check_values"] = len(diffs)
            fmpy_note = ""
            totals: list[float] = []

            def orch(p: Path = path, totals: list[float] = totals) -> float:
                loop, total, _, _ = run_orchestrator(p, stop)
                totals.append(total)
                return loop

            runners: dict[str, Callable[[], float]] = {
                "orchestrator": orch,
                "orchestrator + Recorder": lambda p=path: run_orchestrator(p, stop, True)[0],
                "bare (fmpy fmi2* wrappers)": lambda p=path: run_bare(p, stop)[0],
                "bare (ctypes pointers)": lambda p=path: run_bare(p, stop, True)[0],
                "bare without the settle pass": lambda p=path: run_bare(p, stop, False,
                                                                        False)[0],
            }
            if not args.no_fmpy_ssp:
                try:
                    _, fmpy_steps, fmpy_plain = run_fmpy_ssp(path, stop)
                    runners["fmpy.ssp.simulate_ssp"] = lambda p=path: run_fmpy_ssp(p, stop)[0]
                    pset, skipped = assignments_as_parameter_set(path)
                    result["fmpy_steps"] = fmpy_steps
                    result["fmpy_skipped_parameters"] = skipped
                    if pset.parameters:
                        _, _, fmpy_bound = run_fmpy_ssp(path, stop, pset)
                        runners["fmpy.ssp + parameter_set"] = \
                            lambda p=path, ps=pset: run_fmpy_ssp(p, stop, ps)[0]
                    else:
                        fmpy_bound = fmpy_plain
                    result["final_values"] = compare_finals(last, fmpy_plain, fmpy_bound)
                    fmpy_note = (f"fmpy.ssp ran {fmpy_steps} steps (its float time "
                                 f"accumulation; the orchestrator {summary.steps}).")
                    if pset.parameters:
                        fmpy_note += (f" Plain simulate_ssp ignores the SSV bindings (FMU "
                                      f"defaults); '+ parameter_set' passes the "
                                      f"orchestrator's {len(pset.parameters)} resolved "
                                      f"assignments (Strings skipped: "
                                      f"{', '.join(skipped) or 'none'}).")
                except Exception as err:  # report why, keep going
                    fmpy_note = f"fmpy.ssp failed on {name}: {type(err).__name__}: {err}"
            runners["master logic only (no-op slaves)"] = \
                lambda p=path: run_master_only(p, stop)
            samples = interleaved(args.repeats, runners)
            result["samples_us_per_step"] = samples
            result["orchestrator_total_us_per_step"] = totals
            result["fmpy_note"] = fmpy_note
            b = {k: best(v) for k, v in samples.items()}
            m = {k: median(v) for k, v in samples.items()}
            base = "bare (fmpy fmi2* wrappers)"
            rows = []
            for key in samples:
                rows.append([key, fmt(b[key], 1), fmt(m[key], 1),
                             ratio(b["orchestrator"], b[key]) if key != "orchestrator" else "1",
                             ratio(b[key], b[base])])
            rows.append(["orchestrator, whole call (setup incl.)", fmt(best(totals), 1),
                         fmt(median(totals), 1), "—", ratio(best(totals), b[base])])
            print(f"## {name} ({summary.steps} steps; bare loop final values vs "
                  f"orchestrator: max |Δ| = {result['check_max_abs_diff']!r} over "
                  f"{result['check_values']} values)\n")
            print(table(["run", "best µs/step", "median µs/step", "orchestrator / this (best)",
                         "this / bare (best)"], rows))
            if fmpy_note:
                print(f"\n{fmpy_note}")
            if result.get("final_values"):
                print("\nFinal values (orchestrator | fmpy.ssp | fmpy.ssp + parameter_set): "
                      + "; ".join(f"{k} {a:.6g} | {b:.6g} | {c:.6g}"
                                  for k, (a, b, c) in result["final_values"].items()))
            counts = call_counts(path)
            result["call_counts"] = counts
            print(f"\nPer step: {counts['fmi_calls']} FMI calls ({counts['settle_fmi_calls']} "
                  f"of them in the settle pass over {counts['settle_components']} "
                  f"components), {counts['guards']} FmuSlave._guard entries, "
                  f"{counts['links']} connections.")
            over = b["orchestrator"] - b[base]
            print(f"\norchestrator − bare = {over:.1f} µs/step "
                  f"({100 * over / b['orchestrator']:.0f}% of the orchestrator's step); "
                  f"master logic alone = {b['master logic only (no-op slaves)']:.1f} µs/step.")
            result["best"], result["median"] = b, m

        if "arm2" in paths:
            path = paths["arm2"]
            costs = adapter_costs(path, "rotation")
            guard = guard_cost()
            payload["adapter_us_per_call"] = costs
            payload["guard_us"] = guard
            rows = [[what, fmt(v["orch"], 2), fmt(v["bare"], 2), fmt(v["orch"] - v["bare"], 2)]
                    for what, v in costs.items()]
            print("\n## FmuSlave adapter cost per call (arm2 'rotation' instance)\n")
            print(table(["FmuSlave method", "µs (FmuSlave)", "µs (same bare call)",
                         "adapter overhead µs"], rows))
            print(f"\n`with FmuSlave._guard(...)` around nothing: {guard:.2f} µs")
            pieces = master_breakdown(path)
            payload["master_breakdown_us_per_step"] = pieces
            print("\n## Master logic on no-op slaves (arm2), µs per step\n")
            print(table(["piece", "µs/step"], [[k, fmt(v, 2)] for k, v in pieces.items()]))
            if not args.no_profile:
                text, shares, profiled = profile(path, args.profile_stop_time,
                                                 args.profile_out)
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


if __name__ == "__main__":
    main()
