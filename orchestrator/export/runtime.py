"""The runtime inside an FMU exported by ``orchestrate export`` (docs/export.md).

This file is copied into the exported FMU's ``resources/`` under a name of its own and
runs in the host's Python interpreter, started by pythonfmu's export library. It
therefore imports nothing but the standard library and pythonfmu (the FMU carries its
own copy of pythonfmu): no ``orchestrator``, numpy or fmpy.

It holds

* through its companion :mod:`orchestrator.export.fmi_binding` (copied beside it as
  ``<this module>_fmi.py``), the components: a small FMI 2.0 binding over
  :mod:`ctypes`;
* :class:`Coupling`, the master's stepping semantics (``orchestrator.master``) restated
  on those components: an integer tick clock (1 ns), the grid ``start + n h``, fixed
  event times and ``next_event_time`` announcements, Gauss-Seidel or Jacobi steps
  finished by the settle pass, the master's two-pass initialization, the connections'
  unit conversions as ``target = scale * source + offset``;
* :class:`SystemContainer`, the pythonfmu slave: one output per component output
  (``INSTANCE.VAR``), the chosen parameters, and ``do_step``, which advances the
  coupling to the host's communication point in steps of the system's own grid.

Every decision of the master (which outputs are read after a Jacobi step, the settle
order, the connection factors, the start values) is made when the FMU is exported and
written to ``resources/container.json``; this runtime only executes it.
"""

from __future__ import annotations

import heapq
import importlib
import json
import math
from collections.abc import Callable
from functools import partial
from operator import getitem
from pathlib import Path
from typing import Any

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.logmsg import LogMsg

# The binding: a module of this package when imported from the repository; inside an
# exported FMU this module is top-level and its companion lies beside it.
_fmi = importlib.import_module(".fmi_binding", __package__) if __package__ else \
    importlib.import_module(f"{__name__}_fmi")
Component, Library, ContainerError = _fmi.Component, _fmi.Library, _fmi.ContainerError
OK, ERROR, FATAL, STATUS_NAMES = _fmi.OK, _fmi.ERROR, _fmi.FATAL, _fmi.STATUS_NAMES

CONFIG = "container.json"
CONFIG_FORMAT = 1
TICKS_PER_SECOND = 1_000_000_000
#: How far [ticks] a host's communication point may lie from the container's time
#: (accumulated floating-point time of a host): 1 us.
TIME_SLACK = 1000


def to_ticks(seconds: float) -> int:
    """Nearest tick (1 ns) of a time in seconds."""
    return round(seconds * TICKS_PER_SECOND)


def to_seconds(ticks: int) -> float:
    """Correctly rounded seconds of a tick count."""
    return ticks / TICKS_PER_SECOND


def is_event_output(name: str) -> bool:
    """Whether output ``name`` announces event times (+inf there means no event)."""
    return name == "next_event_time" or name.endswith(".next_event_time")


class Coupling:
    """The system of ``container.json`` on running components.

    Parameters
    ----------
    config : dict
        ``container.json``.
    resources : Path
        The container's ``resources/`` folder (the component FMUs are under ``fmus/``).
    emit : callable
        ``emit(status, category, message)``: the container's log.
    """

    def __init__(self, config: dict[str, Any], resources: Path,
                 emit: Callable[[int, str | None, str], None]) -> None:
        self.config = config
        self.libraries: list[Library] = []
        self.components: dict[str, Component] = {}
        self.fatal = False
        try:
            for fmu in config["fmus"]:
                self.libraries.append(Library(resources / fmu["folder"],
                                              fmu["model_identifier"]))
            for spec in config["components"]:
                fmu = config["fmus"][spec["fmu"]]
                self.components[spec["name"]] = Component(
                    spec, self.libraries[spec["fmu"]], resources / fmu["folder"], emit)
        except BaseException:
            self.close()
            raise
        self.order: list[str] = config["order"]
        self.settle_order: list[str] = config["settle_order"]
        self.step_reads: list[str] = config["step_reads"]
        self.jacobi = config["algorithm"] == "jacobi"
        self.h = int(config["step_ticks"])
        self.start = to_ticks(float(config["start_time"]))
        self.stop: int | None = None
        self.now = self.start
        self._events: list[int] = []
        self._seen: set[int] = set()
        self.parameters: list[Any] = [p["start"] for p in config["parameters"]]
        self._parameter_set_in_initialization = False
        self.state = "instantiated"
        # connections compiled to copies between buffers, per source component
        self._copies: dict[str, list[tuple[Any, int, Any, int]]] = {n: [] for n in self.order}
        self._affine: dict[str, list[tuple[Any, int, Any, int, float, float]]] = {
            n: [] for n in self.order}
        for (source, s_type, s_index, target, t_type, t_index, scale,
             offset) in config["connections"]:
            s_values = self.components[source].read[s_type].values
            t_values = self.components[target].write[t_type].values
            if t_type != "Real" or (scale == 1.0 and offset == 0.0):
                self._copies[source].append((s_values, s_index, t_values, t_index))
            else:
                self._affine[source].append((s_values, s_index, t_values, t_index,
                                             scale, offset))
        self._event_sources = [(self.components[name].read[t].values, index)
                               for name, t, index in config["event_sources"]]
        self._finite = [(self.components[name].read["Real"].values, lo, hi, name)
                        for name, lo, hi in config["finite_ranges"]]

    # -- events and the grid --------------------------------------------------------
    def _add_event_seconds(self, seconds: float, now: int) -> None:
        """Schedule an event if it lies in (now, stop); anything else means no event
        (NaN, +-inf, a time already passed)."""
        if not (math.isfinite(seconds) and to_seconds(now) < seconds + 1e-9):
            return
        if self.stop is not None and not seconds < to_seconds(self.stop):
            return
        tick = to_ticks(seconds)
        if now < tick and (self.stop is None or tick < self.stop) and tick not in self._seen:
            self._seen.add(tick)
            heapq.heappush(self._events, tick)

    def _collect_events(self, now: int) -> None:
        for values, index in self._event_sources:
            self._add_event_seconds(values[index], now)

    def next_point(self, now: int) -> int:
        """The next communication point after ``now`` [ticks]: the grid, the next event,
        the stop time (while before it)."""
        while self._events and self._events[0] <= now:
            heapq.heappop(self._events)
        candidate = self.start + ((now - self.start) // self.h + 1) * self.h
        if self.stop is not None and now < self.stop:
            candidate = min(candidate, self.stop)
        if self._events and self._events[0] < candidate:
            candidate = self._events[0]
        return candidate

    def next_event_seconds(self) -> float:
        """The next pending event time [s] (+inf when there is none)."""
        while self._events and self._events[0] <= self.now:
            heapq.heappop(self._events)
        return to_seconds(self._events[0]) if self._events else math.inf

    # -- exchange ---------------------------------------------------------------------
    def propagate(self, source: str) -> None:
        """Push the outputs of ``source`` into its consumers' input buffers."""
        for s_values, s_index, t_values, t_index in self._copies[source]:
            t_values[t_index] = s_values[s_index]
        for s_values, s_index, t_values, t_index, scale, offset in self._affine[source]:
            t_values[t_index] = scale * s_values[s_index] + offset

    def settle(self) -> None:
        """Re-read direct-feedthrough outputs in dependency order and propagate them."""
        for name in self.settle_order:
            component = self.components[name]
            component.set_values()
            component.get_values()
            self.propagate(name)

    def _check_finite(self, tick: int) -> None:
        for values, lo, hi, name in self._finite:
            if not math.isfinite(sum(values[lo:hi])):
                names = self.components[name].read_names["Real"]
                for index in range(lo, hi):
                    if not math.isfinite(values[index]):
                        raise ContainerError(
                            f"component '{name}' failed at t = {to_seconds(tick):.9g} s: "
                            f"output '{names[index]}' is {values[index]!r} (not finite)")

    # -- life cycle ---------------------------------------------------------------------
    def start_up(self, start: float, stop: float | None) -> None:
        """Instantiate, set the start values, enter initialization mode, then the
        master's first initialization pass (outputs to inputs in dependency order)."""
        self.start = self.now = to_ticks(start)
        self.stop = None if stop is None else to_ticks(stop)
        if self.stop is not None and not self.stop > self.start:
            raise ContainerError(f"stop time {stop!r} s must be after the start time "
                                 f"{start!r} s")
        for t in self.config["event_times"]:
            self._add_event_seconds(float(t), self.start)
        start_seconds = to_seconds(self.start)
        stop_seconds = None if self.stop is None else to_seconds(self.stop)
        for name in self.order:
            self.components[name].instantiate(start_seconds, stop_seconds)
        for name in self.order:
            values = self._start_values(name)
            if values:
                self.components[name].set_start_values(values)
        for name in self.order:
            self.components[name].enter_initialization()
        self.state = "initialization"
        self._first_pass()

    def _start_values(self, name: str) -> list[tuple[str, int, Any]]:
        """The bound values of component ``name`` with the container's parameters in
        place of the values they expose."""
        values = [(t, vr, value) for t, vr, value in
                  self.config["components_by_name"][name]["start_values"]]
        where = {vr_type: i for i, vr_type in enumerate((t, vr) for t, vr, _ in values)}
        for index, parameter in enumerate(self.config["parameters"]):
            if parameter["component"] != name:
                continue
            key = (parameter["fmi_type"], parameter["vr"])
            entry = (key[0], key[1], self.parameters[index])
            if key in where:
                values[where[key]] = entry
            else:
                values.append(entry)
        return values

    def _first_pass(self) -> None:
        for name in self.order:
            component = self.components[name]
            component.set_values()
            component.get_values()
            self.propagate(name)

    def set_parameter(self, index: int, value: Any) -> None:
        """A container parameter set by the host: before initialization it is applied
        with the start values, during it at once (and the first pass is repeated)."""
        self.parameters[index] = value
        if self.state == "initialization":
            parameter = self.config["parameters"][index]
            self.components[parameter["component"]].set_start_values(
                [(parameter["fmi_type"], parameter["vr"], value)])
            self._parameter_set_in_initialization = True
        elif self.state != "instantiated":
            raise ContainerError(f"parameter '{self.config['parameters'][index]['name']}' "
                                 "can only be set before the end of initialization")

    def finish_initialization(self) -> None:
        """The master's second pass (set inputs, exit initialization, read, propagate,
        one component after the other), the settle pass, then the events at the start."""
        if self._parameter_set_in_initialization:
            self._first_pass()
        for name in self.order:
            component = self.components[name]
            component.set_values()
            component.exit_initialization()
            component.get_values()
            self.propagate(name)
        self.settle()
        self.state = "stepping"
        self._check_finite(self.now)
        self._collect_events(self.now)

    def _step(self, t: float, h: float) -> None:
        components = self.components
        if self.jacobi:
            for name in self.order:
                components[name].set_values()
            for name in self.order:
                components[name].do_step(t, h)
            for name in self.step_reads:
                components[name].get_values()
            for name in self.step_reads:
                self.propagate(name)
        else:
            for name in self.order:
                component = components[name]
                component.set_values()
                component.do_step(t, h)
                component.get_values()
                self.propagate(name)
        self.settle()

    def advance(self, current_time: float, step_size: float) -> None:
        """Advance from the host's ``current_time`` by ``step_size`` [s], landing on every
        point of the grid, every event and the stop time on the way."""
        if self.state != "stepping":
            raise ContainerError("fmi2DoStep before fmi2ExitInitializationMode")
        if not (math.isfinite(current_time) and math.isfinite(step_size) and step_size > 0):
            raise ContainerError(f"fmi2DoStep({current_time!r}, {step_size!r}): the step "
                                 "must be a positive finite number of seconds")
        if abs(to_ticks(current_time) - self.now) > TIME_SLACK:
            raise ContainerError(
                f"fmi2DoStep from t = {current_time:.12g} s, but the system is at "
                f"t = {to_seconds(self.now):.12g} s (the container cannot step back or "
                "skip time)")
        target = to_ticks(current_time + step_size)
        now = self.now
        while now < target:
            nxt = min(self.next_point(now), target)
            self._step(to_seconds(now), to_seconds(nxt - now))
            now = self.now = nxt
            self._check_finite(now)
            self._collect_events(now)

    def close(self) -> None:
        """Terminate and free every instance, then unload the libraries; never raises.
        After a fatal status no further call is made to that FMU's library."""
        self.state = "closed"
        fatal = {id(c.library) for c in self.components.values() if c.fatal}
        for component in self.components.values():
            if id(component.library) in fatal:
                component.handle = None
                continue
            try:
                component.close()
            except Exception:  # noqa: BLE001 - closing must reach every component
                pass
        for library in self.libraries:
            if id(library) not in fatal and library.users == 0:
                library.close()
        self.components = {}
        self.libraries = []


# -- the pythonfmu slave -------------------------------------------------------------------

_VARIABLES: dict[str, type] = {"Real": Real, "Integer": Integer, "Enumeration": Integer,
                               "Boolean": Boolean, "String": String}


class SystemContainer(Fmi2Slave):
    """One FMI 2.0 co-simulation slave that runs a whole system (``container.json``)."""

    description = "A co-simulation system exported by orchestrate as one FMU"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        resources = Path(self.resources)
        config = json.loads((resources / CONFIG).read_text(encoding="utf-8"))
        if config.get("format") != CONFIG_FORMAT:
            raise ContainerError(f"{CONFIG}: format {config.get('format')!r} is not "
                                 f"{CONFIG_FORMAT}")
        config["components_by_name"] = {c["name"]: c for c in config["components"]}
        queue = self.log_queue  # the closures hold the queue, never the slave itself

        def emit(status: int, category: str | None, message: str) -> None:
            status = status if 0 <= status <= FATAL else ERROR
            name = {OK: "logAll"}.get(status, f"logStatus{STATUS_NAMES[status].capitalize()}")
            # The host's logger takes a printf format: a literal % is written %%.
            queue.append(LogMsg(Fmi2Status(status), category or name,
                                message.replace("%", "%%")))

        self._coupling = Coupling(config, resources, emit)
        self._start = float(config["start_time"])
        stop = config.get("stop_time")
        self._stop: float | None = None if stop is None else float(stop)
        self._register(config)

    def _register(self, config: dict[str, Any]) -> None:
        """One pythonfmu variable per entry of ``config['variables']``, in order: the
        value references are the positions written into the model description."""
        coupling = self._coupling
        for entry in config["variables"]:
            kind = _VARIABLES[entry["type"]]
            if entry["causality"] == "output":
                if entry["name"] == "next_event_time":  # the container's own events
                    getter = coupling.next_event_seconds
                else:
                    values = coupling.components[entry["component"]].read[
                        entry["buffer"]].values
                    getter = partial(getitem, values, entry["index"])
                variable = kind(entry["name"], causality=Fmi2Causality.output,
                                variability=Fmi2Variability[entry["variability"]],
                                getter=getter)
            else:
                index = entry["parameter"]
                variable = kind(entry["name"], causality=Fmi2Causality.parameter,
                                variability=Fmi2Variability.fixed,
                                initial=Fmi2Initial.exact, start=entry["start"],
                                getter=partial(getitem, coupling.parameters, index),
                                setter=partial(coupling.set_parameter, index))
            self.register_variable(variable, nested=False)

    def setup_experiment(self, start_time: float, stop_time: float | None,
                         tolerance: float | None) -> None:
        self._start = float(start_time)
        self._stop = None if stop_time is None else float(stop_time)

    def enter_initialization_mode(self) -> None:
        self._guard(self._coupling.start_up, self._start, self._stop)

    def exit_initialization_mode(self) -> None:
        self._guard(self._coupling.finish_initialization)

    def do_step(self, current_time: float, step_size: float) -> bool:
        self._guard(self._coupling.advance, current_time, step_size)
        return True

    def terminate(self) -> None:
        # The outputs keep their last values (readable after fmi2Terminate).
        self._coupling.close()

    def _guard(self, call: Callable[..., None], *args: Any) -> None:
        """Run ``call``; a failure is logged as one line (status error) and raised, which
        pythonfmu reports as fmi2Fatal: the instances are freed first."""
        try:
            call(*args)
        except ContainerError as err:
            self.log(str(err).replace("%", "%%"), Fmi2Status.error)
            self._coupling.close()
            raise

    def __del__(self) -> None:
        coupling = getattr(self, "_coupling", None)
        if coupling is not None:
            coupling.close()

