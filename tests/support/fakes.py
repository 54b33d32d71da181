"""In-process fake slaves and a minimal System builder for testing the master alone.

A :class:`FakeSlave` offers what :class:`orchestrator.master.Master` and
:class:`orchestrator.master.Exchange` use of a running component:

* ``name``, ``seconds``;
* ``read`` / ``write``: type -> buffer with a list ``values``, and ``read_names`` /
  ``write_names``: type -> variable names (the layout of ``slave.ValueBatch``);
* ``set_values()`` (input buffers -> the "FMU"), ``get_values()`` (the "FMU" -> output
  buffers), ``do_step(t, h)`` and ``exit_initialization()``.

Each fake also checks the FMI call contract it sees (no ``doStep`` before leaving
initialization, ``h > 0``, ``t`` equal to the end of the previous step) and records
every ``doStep`` as ``(t, h)`` in ``steps`` together with the input values it held at
that call in ``seen``; ``calls`` logs every call as ``(name, call)`` (a list may be
shared between fakes to see the interleaving).

Behaviours (subclasses): :class:`Constant`, :class:`Counter` (number of completed
steps), :class:`Delay` (output at t + h = the input held during the step from t),
:class:`Feedthrough` (``y = gain * u + bias``, declared as direct feedthrough),
:class:`Integrator` (explicit Euler), :class:`TimeRecorder`, :class:`EventSource` (a
``next_event_time`` output announcing configured times), :class:`Failing`,
:class:`Warner` (logs warnings at configured times, like an FMU's logger would) and
:class:`Scripted` (outputs a given value per step, e.g. a NaN).

Every fake has a ``log`` (:class:`orchestrator.diagnostics.WarningLog`), as
``FmuSlave`` has.
"""

from __future__ import annotations

import contextlib
import math
import socket
import threading
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from fmpy.model_description import ModelDescription, ModelVariable

from orchestrator.diagnostics import LogEntry, WarningLog
from orchestrator.errors import SimulationError
from orchestrator.master import TICKS_PER_SECOND, RunInfo, RunSummary
from orchestrator.system import EVENT_OUTPUT, Component, Connection, System

Names = Sequence[str] | Mapping[str, Sequence[str]]

# Slack when a fake compares the time it is handed with its own clock (t + h in floats).
TIME_SLACK = 1e-9


def _typed(names: Names) -> dict[str, list[str]]:
    """Plain names are Real variables; a mapping gives type -> names."""
    if isinstance(names, Mapping):
        return {t: list(n) for t, n in names.items() if n}
    return {"Real": list(names)} if names else {}


def _zero(var_type: str) -> Any:
    return 0.0 if var_type == "Real" else 0


class Buffer:
    """Stand-in for ``slave.ValueBatch``: the master only touches ``values``."""

    def __init__(self, var_type: str, size: int) -> None:
        self.type = var_type
        self.size = size
        self.values: list[Any] = [_zero(var_type)] * size


class FakeSlave:
    """A component with no behaviour of its own: outputs hold ``self.out``.

    Parameters
    ----------
    name : str
    inputs, outputs : names (Real) or mapping type -> names
    feedthrough : dict
        Output -> inputs it depends on directly (copied into the Component).
    start : float
        The fake's clock before the first step [s] (the run's start time).
    fail_at : float, optional
        ``do_step`` from a time >= ``fail_at`` raises :class:`SimulationError`.
    fail_in : str
        ``"step"`` (default) or ``"init"`` (``exit_initialization`` raises).
    calls : list, optional
        Where calls are logged; pass one list to several fakes to see the order.
    """

    def __init__(self, name: str, inputs: Names = (), outputs: Names = ("y",), *,
                 feedthrough: Mapping[str, Sequence[str]] | None = None, start: float = 0.0,
                 fail_at: float | None = None, fail_in: str = "step",
                 calls: list[tuple[str, str]] | None = None) -> None:
        self.name = name
        self.seconds = 0.0
        self.time = start
        self.log = WarningLog()
        self.write_names = _typed(inputs)
        self.read_names = _typed(outputs)
        self.write = {t: Buffer(t, len(n)) for t, n in self.write_names.items()}
        self.read = {t: Buffer(t, len(n)) for t, n in self.read_names.items()}
        self.feedthrough = {k: list(v) for k, v in (feedthrough or {}).items()}
        self.inputs: dict[str, Any] = {n: _zero(t) for t, names in self.write_names.items()
                                       for n in names}
        self.out: dict[str, Any] = {n: _zero(t) for t, names in self.read_names.items()
                                    for n in names}
        self.fail_at = fail_at
        self.fail_in = fail_in
        self.calls = calls if calls is not None else []
        self.steps: list[tuple[float, float]] = []
        self.seen: list[dict[str, Any]] = []
        self.initialized = False

    # -- behaviour hooks (subclasses) ------------------------------------------------
    def advance(self, t: float, h: float) -> None:
        """Integrate the internal state over [t, t + h] with the inputs held."""

    def compute(self) -> None:
        """Update ``self.out`` from the state and the current inputs."""

    # -- what the master calls -----------------------------------------------------
    def set_values(self) -> None:
        self.calls.append((self.name, "set"))
        for var_type, names in self.write_names.items():
            values = self.write[var_type].values
            for index, name in enumerate(names):
                self.inputs[name] = values[index]

    def get_values(self) -> None:
        self.calls.append((self.name, "get"))
        self.compute()
        for var_type, names in self.read_names.items():
            values = self.read[var_type].values
            for index, name in enumerate(names):
                values[index] = self.out[name]

    def exit_initialization(self) -> None:
        self.calls.append((self.name, "exit_init"))
        if self.fail_in == "init" and self.fail_at is not None:
            raise SimulationError(self.name, self.time, "fmi2ExitInitializationMode failed")
        assert not self.initialized, f"{self.name}: exit_initialization called twice"
        self.initialized = True

    def do_step(self, current_time: float, step_size: float) -> None:
        self.calls.append((self.name, "step"))
        assert self.initialized, f"{self.name}: doStep before exitInitializationMode"
        assert step_size > 0, f"{self.name}: doStep with h = {step_size!r}"
        assert abs(current_time - self.time) <= TIME_SLACK * max(1.0, abs(current_time)), (
            f"{self.name}: doStep from t = {current_time!r}, but the last step ended at "
            f"{self.time!r}")
        if (self.fail_in == "step" and self.fail_at is not None
                and current_time >= self.fail_at - TIME_SLACK):
            raise SimulationError(self.name, current_time, "fmi2DoStep returned error")
        self.steps.append((current_time, step_size))
        self.seen.append(dict(self.inputs))
        self.advance(current_time, step_size)
        self.time = current_time + step_size


class Constant(FakeSlave):
    """``output = value`` for ever (with ``output=EVENT_OUTPUT``, a fixed announcement)."""

    def __init__(self, name: str, value: float, output: str = "y", **kwargs: Any) -> None:
        super().__init__(name, (), (output,), **kwargs)
        self.out[output] = value


class Counter(FakeSlave):
    """``y`` = number of completed steps (0 in initialization)."""

    def advance(self, t: float, h: float) -> None:
        self.out["y"] += 1.0


class Delay(FakeSlave):
    """Pass-through with one step of delay: ``y(t + h)`` = the ``u`` held during the step
    from t; ``y`` starts at ``initial``. No direct feedthrough."""

    def __init__(self, name: str, initial: float = 0.0, **kwargs: Any) -> None:
        super().__init__(name, ("u",), ("y",), **kwargs)
        self.out["y"] = initial

    def advance(self, t: float, h: float) -> None:
        self.out["y"] = self.inputs["u"]


class Feedthrough(FakeSlave):
    """Direct feedthrough ``y = gain * u + bias``, evaluated at every ``get_values``."""

    def __init__(self, name: str, gain: float = 1.0, bias: float = 0.0,
                 **kwargs: Any) -> None:
        super().__init__(name, ("u",), ("y",), feedthrough={"y": ["u"]}, **kwargs)
        self.gain, self.bias = gain, bias

    def compute(self) -> None:
        self.out["y"] = self.gain * self.inputs["u"] + self.bias


class Integrator(FakeSlave):
    """``x' = u`` by explicit Euler with ``u`` held over the step; output ``x``."""

    def __init__(self, name: str, x0: float = 0.0, **kwargs: Any) -> None:
        super().__init__(name, ("u",), ("x",), **kwargs)
        self.out["x"] = x0

    def advance(self, t: float, h: float) -> None:
        self.out["x"] += h * self.inputs["u"]


class TimeRecorder(FakeSlave):
    """Records every ``(t, h)`` and the inputs it held (as every fake does); outputs its
    own clock as ``time``."""

    def __init__(self, name: str, inputs: Names = (), **kwargs: Any) -> None:
        super().__init__(name, inputs, ("time",), **kwargs)

    def compute(self) -> None:
        self.out["time"] = self.time


class EventSource(FakeSlave):
    """Announces, on its ``next_event_time`` output, the first of ``times`` after its own
    clock that lies within ``lookahead`` of it; +inf when there is none.

    The clock is ``t + h`` in floats, which may sit an ulp before the communication
    point; comparisons therefore allow half a nanosecond (the master's resolution), or
    an event just reached would be announced again instead of the next one.
    """

    def __init__(self, name: str, times: Iterable[float], lookahead: float = math.inf,
                 output: str = EVENT_OUTPUT, **kwargs: Any) -> None:
        super().__init__(name, (), (output,), **kwargs)
        self.times = sorted(times)
        self.lookahead = lookahead
        self.output = output

    def compute(self) -> None:
        now, eps = self.time, 0.5 / TICKS_PER_SECOND
        self.out[self.output] = next(
            (t for t in self.times if now + eps < t <= now + self.lookahead + eps), math.inf)


class Warner(FakeSlave):
    """Logs one warning in each step that starts at one of ``times`` (as an FMU's logger
    callback would reach ``FmuSlave.log``); output ``y`` counts them."""

    def __init__(self, name: str, times: Iterable[float], limit: int | None = None,
                 **kwargs: Any) -> None:
        super().__init__(name, (), ("y",), **kwargs)
        self.times = list(times)
        if limit is not None:
            self.log = WarningLog(limit)

    def advance(self, t: float, h: float) -> None:
        if any(abs(t - w) <= TIME_SLACK for w in self.times):
            self.log.add(LogEntry(t, "warning", "logStatusWarning", f"warned at {t:g}"))
            self.out["y"] += 1.0


class Scripted(FakeSlave):
    """Outputs ``values[n]`` on ``output`` after step n (``values[0]`` in
    initialization), then the last one."""

    def __init__(self, name: str, values: Sequence[float], outputs: Names = ("a", "y"),
                 output: str = "y", **kwargs: Any) -> None:
        super().__init__(name, (), outputs, **kwargs)
        self.values = list(values)
        self.output = output
        self.n = 0
        self.out[output] = self.values[0]

    def advance(self, t: float, h: float) -> None:
        self.n += 1
        self.out[self.output] = self.values[min(self.n, len(self.values) - 1)]


class Failing(FakeSlave):
    """Raises :class:`SimulationError` in the step from ``at`` (or, with
    ``fail_in="init"``, when leaving initialization)."""

    def __init__(self, name: str, at: float, inputs: Names = ("u",), **kwargs: Any) -> None:
        super().__init__(name, inputs, ("y",), fail_at=at, **kwargs)


# -- systems -----------------------------------------------------------------------------

def connect(source: str, target: str, scale: float = 1.0, offset: float = 0.0,
            var_type: str = "Real") -> Connection:
    """``connect("a.y", "b.u", scale, offset)``: ``b.u = scale * a.y + offset``."""
    s_comp, s_var = source.split(".", 1)
    t_comp, t_var = target.split(".", 1)
    return Connection(s_comp, s_var, t_comp, t_var, var_type, scale, offset,
                      f"{source} -> {target}")


def component_of(slave: FakeSlave) -> Component:
    """A Component whose model description declares the fake's inputs and outputs."""
    variables: list[ModelVariable] = []
    for causality, table in (("input", slave.write_names), ("output", slave.read_names)):
        for var_type, names in table.items():
            for name in names:
                variability = "continuous" if var_type == "Real" else "discrete"
                variables.append(ModelVariable(
                    name=name, valueReference=len(variables), type=var_type,
                    causality=causality, variability=variability))
    model = ModelDescription(fmiVersion="2.0", modelName=type(slave).__name__,
                             modelVariables=variables)
    return Component(slave.name, Path(f"{slave.name}.fmu"), model,
                     {v.name: v for v in variables}, {}, dict(slave.feedthrough))


def build_system(slaves: Sequence[FakeSlave], connections: Iterable[Connection] = (), *,
                 order: Sequence[str] | None = None,
                 settle_order: Sequence[str] | None = None) -> System:
    """A System over fakes, as :func:`orchestrator.system.assemble` would shape it.

    ``order`` defaults to the order of ``slaves``; ``settle_order`` to the components
    (in ``order``) with an output depending directly on a connected input.
    """
    components = {s.name: component_of(s) for s in slaves}
    connections = list(connections)
    order = list(order) if order is not None else [s.name for s in slaves]
    if settle_order is None:
        fed = {(c.target, c.target_var) for c in connections}
        settle_order = [name for name in order
                        if any((name, i) in fed for deps in components[name].feedthrough.values()
                               for i in deps)]
    return System(None, components, connections, [], order, list(settle_order))  # type: ignore[arg-type]


# -- an observer that logs everything -------------------------------------------------------

class LogObserver:
    """Logs every observer call; ``rows`` holds (time, *values) of each ``record``."""

    def __init__(self) -> None:
        self.calls: list[tuple[Any, ...]] = []
        self.columns: list[str] = []
        self.info: RunInfo | None = None
        self.rows: list[tuple[float, ...]] = []
        self.summary: RunSummary | None = None
        self.error: Exception | None = None

    def start(self, columns: Sequence[str], info: RunInfo) -> None:
        self.calls.append(("start",))
        self.columns, self.info = list(columns), info

    def record(self, time: float, values: Sequence[float]) -> None:
        self.calls.append(("record", time))
        self.rows.append((time, *values))

    def finish(self, summary: RunSummary) -> None:
        self.calls.append(("finish",))
        self.summary = summary

    def fail(self, error: Exception, summary: RunSummary) -> None:
        self.calls.append(("fail",))
        self.summary, self.error = summary, error

    @property
    def times(self) -> list[float]:
        return [row[0] for row in self.rows]

    def column(self, name: str) -> list[float]:
        index = self.columns.index(name) + 1
        return [row[index] for row in self.rows]


@contextlib.contextmanager
def greeting_server(greeting: bytes | None, hold: bool = True) -> Iterator[int]:
    """A TCP server on a free port of 127.0.0.1 (its port yielded) that sends ``greeting``
    (None: nothing, as an HTTP server waiting for a request) to each connection, then
    holds it open until the client leaves (``hold=False``: closes it at once)."""
    listener = socket.create_server(("127.0.0.1", 0))

    def serve() -> None:
        while True:
            try:
                conn, _ = listener.accept()
            except OSError:
                return
            with conn, contextlib.suppress(OSError):
                if greeting is not None:
                    conn.sendall(greeting)
                if hold:
                    conn.recv(1)

    threading.Thread(target=serve, daemon=True).start()
    try:
        yield listener.getsockname()[1]
    finally:
        listener.close()
