"""The co-simulation master: time grid, events, stepping policies, observers.

Time is an integer count of ticks (:data:`TICKS_PER_SECOND` = 1e9, i.e. 1 ns, as
libcosim does); the time handed to an FMU is ``ticks / 1e9``, correctly rounded, so
no rounding drift accumulates and a communication point lands exactly on every
event time and on the stop time.

Communication points are the union of
* the grid ``start + n·h`` (h = the communication step),
* the event times from the SSD or the command line,
* the values of every component's ``next_event_time`` outputs (read at each
  communication point; see docs/orchestrator.md), and
* the stop time.
A step never crosses one of them; after an off-grid event the grid resumes.

Stepping policies (:class:`GaussSeidel`, :class:`Jacobi`) decide the order of
``set inputs → doStep → get outputs`` within one communication step; both finish
with the same *settle* pass that re-reads direct-feedthrough outputs in dependency
order, so every recorded row is consistent at its time stamp. A policy may choose its
own step instead of the grid (:class:`orchestrator.adaptive.ErrorControlled`,
``--tolerance``): it then lands on the events and the stop time only, and the master
records the steps it accepts. Results go to
observers only (:mod:`orchestrator.observers`); nothing here knows about files.

At every communication point the master also checks that every Real output it read is
finite (one sum per component; the culprit is located only when a sum is not finite:
:class:`~orchestrator.errors.NonFiniteError`), folds the FMU-declared summary values
(:class:`~orchestrator.diagnostics.SummaryValue`) and, at the end, gathers every
component's warnings and states the run's verdict.
"""

from __future__ import annotations

import contextlib
import datetime
import heapq
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from . import interrupts
from .diagnostics import LimitSpec, LogEntry, SummaryValue, WarningLog, limit_specs
from .errors import (
    Interrupted,
    NonFiniteError,
    OrchestratorError,
    TerminationRequest,
    UsageError,
)
from .policies import SteppingPolicy, reread_by_settle
from .ssp.reader import MAX_TIME
from .system import EVENT_OUTPUT, Component, System, declared_bounds, is_event_output

TICKS_PER_SECOND = 1_000_000_000


def to_ticks(seconds: float) -> int:
    """Nearest tick of a time in seconds."""
    return round(seconds * TICKS_PER_SECOND)


def to_seconds(ticks: int) -> float:
    """Correctly rounded seconds of a tick count."""
    return ticks / TICKS_PER_SECOND


class Buffer(Protocol):
    """Values of one type exchanged with a component (``values`` is indexable)."""

    values: Any


class Port(Protocol):
    """What the master needs of a running component (an FMU or a test fake).

    ``read``/``write`` map a type name to the buffer of the variables named, in the same
    order, by ``read_names``/``write_names``. ``get_values`` fills the read buffers from
    the component, ``set_values`` sends the write buffers to it.
    """

    name: str
    seconds: float
    log: WarningLog  # optional: a port without one reports no warnings
    read: dict[str, Buffer]
    write: dict[str, Buffer]
    read_names: dict[str, list[str]]
    write_names: dict[str, list[str]]

    def get_values(self) -> None: ...
    def set_values(self) -> None: ...
    def exit_initialization(self) -> None: ...
    def do_step(self, current_time: float, step_size: float) -> None: ...


class Observer(Protocol):
    """Watches a run; never changes it."""

    def start(self, columns: Sequence[str], info: RunInfo) -> None: ...
    def record(self, time: float, values: Sequence[float]) -> None: ...
    def finish(self, summary: RunSummary) -> None: ...
    def fail(self, error: Exception, summary: RunSummary) -> None: ...


def utc_now() -> str:
    """The current time as ISO 8601 UTC, e.g. ``2026-12-15T01:02:03.456789Z``."""
    return datetime.datetime.now(datetime.UTC).isoformat().replace("+00:00", "Z")


@dataclass(frozen=True)
class ColumnInfo:
    """What one result column holds.

    Attributes
    ----------
    name : str
        Column name, ``instance.variable``.
    component, variable : str
        Where the values come from.
    type : str
        FMI type (``Real``, ``Integer``, ``Boolean``, ``String``, ``Enumeration``).
    unit : str or None
        The variable's unit (its own or its declared type's); None when it has none.
    display_unit : str or None
        The FMU's preferred display unit, if it declares one (values stay in ``unit``).
    limits : tuple of LimitSpec
        The bounds the FMU declares for the variable, in ``unit``: its FMI ``min`` and
        ``max`` (Real and Integer), then those of the vendor annotation
        :data:`~orchestrator.diagnostics.LIMITS_TOOL` (a parameter's value in the run).
        ``--plot`` draws them; the run record's ``columns`` do not list them.
    """

    name: str
    component: str
    variable: str
    type: str
    unit: str | None = None
    display_unit: str | None = None
    limits: tuple[LimitSpec, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "component": self.component, "variable": self.variable,
                "type": self.type, "unit": self.unit, "display_unit": self.display_unit}


@dataclass(frozen=True)
class RunInfo:
    """What a run is about to do.

    ``columns`` describes each result column in order (units included); ``strict``
    makes any FMU warning fail the verdict; ``provenance`` is what produced the run
    (input files and hashes, parameters, FMUs, versions), opaque to the master and
    passed on to observers.
    """

    start_time: float
    stop_time: float
    step_size: float
    step_size_origin: str
    algorithm: str
    algorithm_origin: str = ""
    columns: tuple[ColumnInfo, ...] = ()
    strict: bool = False
    provenance: Mapping[str, Any] = field(default_factory=dict, compare=False)
    tolerance: float | None = None  # error-controlled stepping; step_size is the first step


@dataclass
class RunSummary:
    """Statistics of a run (complete or failed)."""

    info: RunInfo
    steps: int = 0
    end_time: float = 0.0
    wall_seconds: float = 0.0
    event_times: list[float] = field(default_factory=list)
    component_seconds: dict[str, float] = field(default_factory=dict)
    error: str | None = None
    started_at: str = ""
    finished_at: str = ""
    warnings: dict[str, list[LogEntry]] = field(default_factory=dict)
    warnings_dropped: dict[str, int] = field(default_factory=dict)
    values: list[SummaryValue] = field(default_factory=list)
    check_warnings: list[str] = field(default_factory=list)
    verdict: str = ""
    verdict_reasons: list[str] = field(default_factory=list)
    terminated_by: str | None = None  # the component that asked to end the run
    terminated_at: float | None = None  # its fmi2LastSuccessfulTime [s]
    interrupted_by: str | None = None  # the signal that ended the run (SIGINT, ...)
    # Error-controlled stepping (None for a fixed step): the tolerance, step limits and
    # accepted/rejected counts of :class:`orchestrator.adaptive.ErrorControlled`.
    adaptive: dict[str, Any] | None = None

    @property
    def status(self) -> str:
        """``completed`` (reached the stop time), ``terminated`` (a component asked to
        end the run), ``interrupted`` (a signal ended it) or ``failed``."""
        if self.interrupted_by is not None:
            return "interrupted"
        if self.error is not None:
            return "failed"
        return "terminated" if self.terminated_by is not None else "completed"

    @property
    def warning_count(self) -> int:
        """Every warning logged by every component, kept or dropped."""
        return (sum(len(v) for v in self.warnings.values())
                + sum(self.warnings_dropped.values()))

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        simulated = self.end_time - self.info.start_time
        return simulated / self.wall_seconds if self.wall_seconds > 0 else math.inf

    def shares(self) -> dict[str, float]:
        """Fraction of the FMI-call time spent in each component."""
        total = sum(self.component_seconds.values()) or 1.0
        return {k: v / total for k, v in self.component_seconds.items()}


# -- the exchange layer: connections as array copies --------------------------------

class Exchange:
    """Connections of a system compiled to index copies between slave buffers.

    Buffers live as long as the slaves, so each connection is bound once to its source
    and target arrays: ``target[t] = scale * source[s] + offset``, and a plain copy when
    there is no unit conversion or transformation (or the target is not Real).
    """

    def __init__(self, system: System, slaves: dict[str, Port]) -> None:
        self.slaves = slaves
        self._copies: dict[str, list[tuple[Any, int, Any, int]]] = {n: [] for n in slaves}
        self._affine: dict[str, list[tuple[Any, int, Any, int, float, float]]] = {
            n: [] for n in slaves}
        for conn in system.connections:
            src, dst = slaves[conn.source], slaves[conn.target]
            s_type = system.components[conn.source].variables[conn.source_var].type
            t_type = conn.type
            s_index = src.read_names[s_type].index(conn.source_var)
            t_index = dst.write_names[t_type].index(conn.target_var)
            s_values, t_values = src.read[s_type].values, dst.write[t_type].values
            if t_type != "Real" or (conn.scale == 1.0 and conn.offset == 0.0):
                self._copies[conn.source].append((s_values, s_index, t_values, t_index))
            else:
                self._affine[conn.source].append(
                    (s_values, s_index, t_values, t_index, conn.scale, conn.offset))

    def propagate(self, source: str) -> None:
        """Push the outputs of ``source`` into its consumers' input buffers."""
        for s_values, s_index, t_values, t_index in self._copies[source]:
            t_values[t_index] = s_values[s_index]
        for s_values, s_index, t_values, t_index, scale, offset in self._affine[source]:
            t_values[t_index] = scale * s_values[s_index] + offset


# -- stepping policies ---------------------------------------------------------------

class EventSchedule:
    """The event times of a run as ticks: the fixed ones (SSD annotation, command line)
    and those the components announce (their event outputs), each scheduled once.

    What a stepping policy needs of the master's events: the earliest pending one
    (:meth:`earliest`) and, after a trial step, the announcements read then
    (:meth:`collect`).

    Parameters
    ----------
    start, stop : int
        The run's span [ticks]; only events strictly inside it are kept.
    sources : sequence of (slave, variable type, index)
        Where each component's event announcement (next event time [s]) is read.
    """

    def __init__(self, start: int, stop: int, sources: Sequence[tuple[Any, str, int]]
                 ) -> None:
        self.stop = stop
        self._pending: list[int] = []
        self._seen: set[int] = set()
        self._sources = list(sources)

    def add_seconds(self, seconds: float, now: int) -> None:
        """Schedule an event if it lies in (now, stop); anything else means no event
        (NaN, ±inf, a huge "never" sentinel, a time already passed)."""
        if not (math.isfinite(seconds) and to_seconds(now) < seconds + 1e-9
                and seconds < to_seconds(self.stop)):
            return
        tick = to_ticks(seconds)
        if now < tick < self.stop and tick not in self._seen:
            self._seen.add(tick)
            heapq.heappush(self._pending, tick)

    def collect(self, now: int) -> None:
        """Schedule the events the components announce in their outputs read last."""
        for slave, var_type, index in self._sources:
            self.add_seconds(slave.read[var_type].values[index], now)

    def drop_through(self, now: int) -> None:
        """Forget the pending events at or before ``now`` [ticks]."""
        pending = self._pending
        while pending and pending[0] <= now:
            heapq.heappop(pending)

    def earliest(self) -> int | None:
        """The earliest pending event [ticks], or None."""
        return self._pending[0] if self._pending else None

    def seen(self, tick: int) -> bool:
        """Whether ``tick`` was ever scheduled as an event."""
        return tick in self._seen


class Master:
    """Runs a checked :class:`~orchestrator.system.System` on running slaves.

    Parameters
    ----------
    system : System
    slaves : dict
        Instance name -> running slave with read/write buffers (see :mod:`.slave`).
    columns : sequence of (instance, variable)
        What observers receive per row; each must be in its slave's read set.
    policy : SteppingPolicy
    start_time, stop_time, step_size : float
        [s]; step_size is the communication step h.
    event_times : sequence of float
        Fixed event times [s] (SSD annotation, command line).
    summary_values : sequence of SummaryValue
        Values to reduce over the run (each variable must be in its slave's read set);
        they end up, reduced, in ``RunSummary.values``.
    strict : bool
        Any FMU warning makes the verdict ``failed`` (the run itself completes).
    provenance : mapping, optional
        Handed to observers in ``RunInfo.provenance``.
    judges : sequence, optional
        User verdicts (:class:`orchestrator.judges.FailIf`): observers whose
        ``verdict_reasons(summary)`` fail the verdict of a completed run.
    """

    def __init__(self, system: System, slaves: dict[str, Port],
                 columns: Sequence[tuple[str, str]], policy: SteppingPolicy,
                 start_time: float, stop_time: float, step_size: float,
                 step_size_origin: str = "", event_times: Sequence[float] = (),
                 observers: Sequence[Observer] = (), algorithm_origin: str = "",
                 summary_values: Sequence[SummaryValue] = (), strict: bool = False,
                 provenance: Mapping[str, Any] | None = None,
                 judges: Sequence[Any] = ()) -> None:
        for what, value in (("step size", step_size), ("start time", start_time),
                            ("stop time", stop_time), *(("event time", t) for t in event_times)):
            # The tick grid is exact integers; beyond MAX_TIME a float time has no
            # meaningful nanosecond and the conversion would overflow at inf.
            if not (math.isfinite(value) and abs(value) <= MAX_TIME):
                raise UsageError(f"{what} {value!r} must be a finite number of seconds of "
                                 f"magnitude at most {MAX_TIME:g}")
        if not step_size > 0:
            raise UsageError(f"step size {step_size!r} must be a positive number of seconds")
        if not to_ticks(stop_time) > to_ticks(start_time):
            raise UsageError(f"stop time {stop_time!r} must be after the start time "
                             f"{start_time!r} (resolution 1/{TICKS_PER_SECOND} s)")
        self.system = system
        self.slaves = slaves
        self.policy = policy
        # A policy choosing its own step lands only on events and the stop time.
        self._uses_grid = getattr(policy, "uses_grid", True)
        self._advance = getattr(policy, "advance", None)
        # Judges watch first, so that their reasons are in the verdict every observer's
        # finish sees.
        self.judges = list(judges)
        self.observers = [*self.judges, *observers]
        self.exchange = Exchange(system, slaves)
        #: Components whose outputs a Jacobi step reads (the rest settle re-reads first).
        reread = reread_by_settle(system)
        self.step_reads = [name for name in system.order if name not in reread]
        self.start = to_ticks(start_time)
        self.stop = to_ticks(stop_time)
        self.h = to_ticks(step_size)
        if self.h <= 0:
            raise UsageError(f"step size {step_size!r} s is below the time resolution "
                             f"1/{TICKS_PER_SECOND} s")
        self.info = RunInfo(start_time, stop_time, to_seconds(self.h), step_size_origin,
                            policy.name, algorithm_origin,
                            tuple(column_info(system, c, v) for c, v in columns), strict,
                            dict(provenance or {}), getattr(policy, "tolerance", None))
        self.summary = RunSummary(self.info)
        self._hit_events: list[int] = []
        try:
            self._columns = [(slaves[c], *self._locate(slaves[c], v)) for c, v in columns]
        except KeyError as err:
            raise UsageError(f"result column {err.args[0]}") from None
        self.column_names = [f"{c}.{v}" for c, v in columns]
        self._cells = [(slave.read[var_type].values, index)
                       for slave, var_type, index in self._columns]
        self._last_row: list[Any] | None = None  # the row last handed to the observers
        event_sources = [
            (slaves[name], *self._locate(slaves[name], var))
            for name in system.order for var in system.components[name].event_outputs]
        #: The event times the stepping policies need (fixed and announced ones).
        self.events = EventSchedule(self.start, self.stop, event_sources)
        for t in event_times:
            self.events.add_seconds(t, self.start)
        try:
            # A Boolean buffer holds fmi2Boolean integers: reduce it as bool (True/False).
            self._reducers = [(item, slaves[item.component].read[var_type].values, index,
                               var_type == "Boolean")
                              for item in summary_values
                              for var_type, index in [self._locate(slaves[item.component],
                                                                   item.variable)]]
        except KeyError as err:
            raise UsageError(f"summary value {err.args[0]}") from None
        self.summary.values = list(summary_values)
        # Warnings of the system check (e.g. a unit dropped across a connection).
        self.summary.check_warnings = list(getattr(system, "warnings", None) or [])
        self._finite_ranges = self._finite_checks()

    def _finite_checks(self) -> list[tuple[Any, int, int]]:
        """(Real read buffer, lo, hi) ranges checked for finiteness at every point:
        every Real output read except event announcements (where +inf means "no
        event")."""
        ranges: list[tuple[Any, int, int]] = []
        for slave in self.slaves.values():
            names = slave.read_names.get("Real", [])
            if not names:
                continue
            values = slave.read["Real"].values
            lo = 0
            for index, name in enumerate([*names, EVENT_OUTPUT]):
                is_event = index == len(names) or is_event_output(name)
                if is_event:
                    if index > lo:
                        ranges.append((values, lo, index))
                    lo = index + 1
        return ranges

    @staticmethod
    def _locate(slave: Port, variable: str) -> tuple[str, int]:
        for var_type, names in slave.read_names.items():
            if variable in names:
                return var_type, names.index(variable)
        raise KeyError(f"'{slave.name}.{variable}' is not read by the master")

    # -- events --------------------------------------------------------------------
    def next_point(self, now: int) -> int:
        """The next communication point after ``now`` [ticks]."""
        self.events.drop_through(now)
        candidate = self.stop
        if self._uses_grid:
            candidate = min(self.start + ((now - self.start) // self.h + 1) * self.h,
                            self.stop)
        earliest = self.events.earliest()
        if earliest is not None and earliest < candidate:
            candidate = earliest
        return candidate

    # -- the run --------------------------------------------------------------------
    def settle(self) -> None:
        """Re-read direct-feedthrough outputs in dependency order and propagate them."""
        for name in self.system.settle_order:
            slave = self.slaves[name]
            slave.set_values()
            slave.get_values()
            self.exchange.propagate(name)

    def initialize(self) -> None:
        """Outputs to inputs in dependency order, then exit initialization one by one."""
        order = self.system.order
        for name in order:
            slave = self.slaves[name]
            slave.set_values()
            slave.get_values()
            self.exchange.propagate(name)
        for name in order:
            slave = self.slaves[name]
            slave.set_values()
            slave.exit_initialization()
            slave.get_values()
            self.exchange.propagate(name)
        self.settle()

    def _row(self) -> list[float]:
        return [values[index] for values, index in self._cells]

    def _check_finite(self, tick: int) -> None:
        """Raise NonFiniteError if a Real output read is NaN or ±inf. One sum per
        buffer range; a non-finite sum of finite values (overflow) is not an error."""
        isfinite = math.isfinite
        for values, lo, hi in self._finite_ranges:
            if not isfinite(sum(values[lo:hi])):
                self._locate_non_finite(tick)

    def _locate_non_finite(self, tick: int) -> None:
        for slave in self.slaves.values():
            values = slave.read["Real"].values if "Real" in slave.read else ()
            for index, name in enumerate(slave.read_names.get("Real", [])):
                value = values[index]
                if not math.isfinite(value) and not is_event_output(name):
                    raise NonFiniteError(slave.name, name, to_seconds(tick), value)

    def _notify_record(self, tick: int) -> None:
        """Reduce, hand the row at ``tick`` to every observer, then check it: a row
        with a non-finite value is recorded (it shows what went wrong) and ends the run."""
        t = to_seconds(tick)
        for item, values, index, boolean in self._reducers:
            item.update(t, bool(values[index]) if boolean else values[index])
        if self.observers:
            row = self._last_row = self._row()
            for observer in self.observers:
                observer.record(t, row)
        self._check_finite(tick)

    def run(self, prepare: Callable[[], None] | None = None) -> RunSummary:
        """Initialize and step to the stop time.

        ``prepare`` (instantiate, set parameters, enter initialization mode) runs after
        the observers have started, so a failure there is recorded like any other.
        """
        summary = self.summary
        summary.started_at = utc_now()
        for observer in self.observers:
            observer.start(self.column_names, self.info)
        wall = self._wall = time.perf_counter()
        interrupts.started(self)  # from here a signal is acted on between FMI calls
        now = self.start
        try:
            if prepare is not None:
                prepare()
            self.initialize()
            self._notify_record(now)
            self.events.collect(now)
            while now < self.stop:
                if interrupts.STATE.signum:  # a signal arrived: act on it between calls
                    interrupts.raise_pending(to_seconds(now))
                nxt = self.next_point(now)
                if self._advance is None:
                    self.policy.step(self, to_seconds(now), to_seconds(nxt - now))
                else:  # the policy picks its step, at most up to nxt (only accepted ones)
                    nxt = self._advance(self, now, nxt)
                now = nxt
                if self.events.seen(now):
                    self._hit_events.append(now)
                summary.steps += 1
                summary.end_time = to_seconds(now)
                self._notify_record(now)
                self.events.collect(now)
            if interrupts.STATE.signum:
                interrupts.raise_pending(to_seconds(now))
        except TerminationRequest as request:  # FMI 2.0: the master may end the run here
            summary.terminated_by, summary.terminated_at = request.component, request.time
            try:
                self._record_termination(now, request)
            except BaseException as err:
                self._fail(summary, wall, err)
                raise
        except BaseException as err:  # observers learn of every failure, Ctrl-C included
            self._fail(summary, wall, err)
            raise
        self._finish(summary, wall)
        for observer in self.observers:
            observer.finish(summary)
        return summary

    def abandon(self, error: OrchestratorError) -> None:
        """End the run from another thread (the watchdog, while the stepping thread is
        stuck in an FMU call or ignores a second signal): the summary records
        ``error`` and every observer is told, as :meth:`run` does on a failure. No FMU
        is called; a run already finished is left as it is."""
        summary = self.summary
        if summary.finished_at:
            return
        self._note_failure(summary, error)
        with contextlib.suppress(Exception):
            self._finish(summary, self._wall)
        for observer in self.observers:
            with contextlib.suppress(Exception):
                observer.fail(error, summary)

    @staticmethod
    def _note_failure(summary: RunSummary, err: BaseException) -> None:
        """The failure's message in ``summary``, and the signal when it is one."""
        summary.error = str(err) or type(err).__name__
        if isinstance(err, Interrupted | KeyboardInterrupt):
            summary.interrupted_by = interrupts.signal_name(err)

    def _fail(self, summary: RunSummary, wall: float, err: BaseException) -> None:
        """Record ``err`` as the run's failure and tell every observer."""
        self._note_failure(summary, err)
        self._finish(summary, wall)
        for observer in self.observers:
            observer.fail(err, summary)

    def _record_termination(self, now: int, request: TerminationRequest) -> None:
        """The last row of a run a component ended: at its fmi2LastSuccessfulTime when
        that lies after the last communication point ``now`` (as fmpy records a single
        FMU's end). The terminating component's outputs are read there (FMI 2.0 allows
        fmi2Get after a discarded step); every other column holds its value of the last
        communication point, as the master holds every signal between points (their
        FMUs are at that point or the next, neither at this time)."""
        slave = self.slaves.get(request.component)
        if (slave is None or self._last_row is None or not math.isfinite(request.time)
                or not to_seconds(now) < request.time <= to_seconds(self.stop)):
            return
        tick = to_ticks(request.time)
        if tick <= now:  # closer to the last point than the tick grid resolves
            return
        slave.get_values()
        for (owner, _, _), (values, index), held in zip(self._columns, self._cells,
                                                        self._last_row, strict=True):
            if owner is not slave:
                values[index] = held
        self.summary.end_time = to_seconds(tick)
        self._notify_record(tick)

    def _finish(self, summary: RunSummary, wall: float) -> None:
        summary.wall_seconds = time.perf_counter() - wall
        summary.finished_at = utc_now()
        summary.event_times = [to_seconds(t) for t in self._hit_events]
        summary.component_seconds = {name: s.seconds for name, s in self.slaves.items()}
        if summary.end_time == 0.0 and summary.steps == 0:
            summary.end_time = self.info.start_time
        logs = {name: log for name, s in self.slaves.items()
                if (log := getattr(s, "log", None)) is not None}  # a Port without a log
        summary.warnings = {name: list(log.entries) for name, log in logs.items() if log.count}
        summary.warnings_dropped = {name: log.dropped for name, log in logs.items()
                                    if log.dropped}
        statistics = getattr(self.policy, "statistics", None)
        if statistics is not None:
            summary.adaptive = statistics()
        summary.verdict, summary.verdict_reasons = run_verdict(summary)
        judged = [reason for judge in self.judges for reason in judge.verdict_reasons(summary)]
        if judged:
            summary.verdict = "failed"
            summary.verdict_reasons = [*judged, *summary.verdict_reasons]  # the user's first


def run_verdict(summary: RunSummary) -> tuple[str, list[str]]:
    """``passed``, ``warnings`` (completed; FMUs or the system check warned; not strict)
    or ``failed`` (the run failed, or there were warnings in strict mode), with the
    reasons."""
    reasons: list[str] = []
    count = summary.warning_count
    checks = len(summary.check_warnings)
    strict = " in strict mode" if summary.info.strict else ""
    if summary.error is not None:
        reasons.append(f"run failed: {summary.error}")
    elif summary.terminated_by is not None:
        reasons.append(f"terminated by {summary.terminated_by} at t = "
                       f"{summary.terminated_at:.9g} s")
    if count:
        where = ", ".join(sorted(set(summary.warnings) | set(summary.warnings_dropped)))
        reasons.append(f"{count} FMU warning{'s' if count != 1 else ''} ({where}){strict}")
    if checks:
        reasons.append(f"{checks} system check warning{'s' if checks != 1 else ''}{strict}")
    if summary.error is not None or ((count or checks) and summary.info.strict):
        return "failed", reasons
    return ("warnings" if count or checks else "passed"), reasons


def column_info(system: System, component: str, variable: str) -> ColumnInfo:
    """Name, source, type and unit of the result column ``component.variable``."""
    comp = system.components.get(component)
    var = comp.variables.get(variable) if comp is not None else None
    if var is None:
        return ColumnInfo(f"{component}.{variable}", component, variable, "Real")
    declared = var.declaredType
    unit = var.unit or (declared.unit if declared is not None else None) or None
    display = var.displayUnit or (declared.displayUnit if declared is not None else None)
    return ColumnInfo(f"{component}.{variable}", component, variable, var.type, unit,
                      display or None, declared_limits(comp, variable))


def declared_limits(comp: Component, variable: str) -> tuple[LimitSpec, ...]:
    """The bounds of ``variable`` its FMU declares: the FMI ``min``/``max`` of a Real or
    Integer variable (its own or its declaredType's), then the entries of the vendor
    annotation :data:`~orchestrator.diagnostics.LIMITS_TOOL` for it (checked by
    :func:`orchestrator.run.check_limits`); none of the annotation for a component
    without an FMU file (a test double)."""
    var = comp.variables[variable]
    found: list[LimitSpec] = []
    if var.type in ("Real", "Integer"):
        for side, value in zip(("min", "max"), declared_bounds(var), strict=True):
            if value is not None and math.isfinite(value):
                found.append(LimitSpec(variable, side, value=value))
    fmu = getattr(comp, "fmu", None)
    if fmu is not None and fmu.is_file():
        found += [spec for spec in limit_specs(fmu) if spec.variable == variable]
    return tuple(found)
