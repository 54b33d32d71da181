"""``--isolate``: the whole run in a child process, so that an FMU that crashes the
process (a segmentation fault, ``os._exit``, an abort) fails the run instead of
killing ``orchestrate``.

The parent starts a child with :mod:`multiprocessing` (``spawn``: a fresh interpreter,
no inherited FMU state) that runs the same :func:`~orchestrator.run.run_ssp` under the
same signal handling and ``--step-timeout`` (:mod:`orchestrator.interrupts`). The child
streams everything its master tells observers through a pipe — one message per row, so
a crash loses no completed row — and the parent hands it to its own observers (CSV,
run record, progress bar, plot). Before every FMI call the child writes the calling
component's index, the call and the time into a small shared array; when the pipe
closes without a final message the parent reads it and fails the run with
:class:`~orchestrator.errors.ProcessCrashError` naming the component, the call, the
time and how the child died (exit 1, rows kept, record written).

The child runs in its own process group: a terminal's Ctrl-C reaches the parent only,
which passes the signal on once; the child then ends the run as a run in one process
does (record ``interrupted``, FMUs freed) and the parent exits with the same code. A
child that does not answer within three grace periods is killed.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import shutil
import signal
import time
import time as _time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import errors, interrupts
from .errors import Interrupted, OrchestratorError, ProcessCrashError
from .master import Observer, RunInfo, RunSummary, run_verdict

_CODES = tuple(interrupts.SLAVE_CALLS)  # FmuSlave method names, by index in the status array
_PICKLED = b"p"  # a row with non-Real values, pickled through the pipe
RING_DOUBLES = 1 << 20  # shared row buffer: 8 MiB
POLL_SECONDS = 0.005  # how often the parent collects rows


# -- the child --------------------------------------------------------------------------

class _Ring:
    """Rows of Real values in shared memory: the child writes a row, then counts it;
    the parent reads what is counted. A row written before a crash is still there."""

    def __init__(self, values: Any, counters: Any) -> None:
        self.values = values  # RawArray of doubles
        self.counters = counters  # RawArray of int64: [rows written, rows read]
        self.width = 1
        self.capacity = 1

    def shape(self, width: int) -> None:
        self.width = width
        self.capacity = len(self.values) // width

    def put(self, time: float, row: Sequence[float]) -> None:
        counters = self.counters
        written = counters[0]
        while written - counters[1] >= self.capacity:  # full: wait for the parent
            _time.sleep(1e-4)
        offset = (written % self.capacity) * self.width
        self.values[offset] = time
        self.values[offset + 1:offset + self.width] = row
        counters[0] = written + 1

    def take(self) -> list[list[float]]:
        counters = self.counters
        read, written = counters[1], counters[0]
        rows = []
        for index in range(read, written):
            offset = (index % self.capacity) * self.width
            rows.append(self.values[offset:offset + self.width])
        counters[1] = written
        return rows


class _PipeObserver:
    """In the child: forwards the master's observer calls to the parent (rows of Real
    values through the shared ring, any other row through the pipe)."""

    def __init__(self, conn: Any, names: list[str], ring: _Ring) -> None:
        self.conn = conn
        self.names = names
        self.ring = ring
        self._real = False

    def start(self, columns: Sequence[str], info: RunInfo) -> None:
        self._real = _all_real(columns, info)
        self.ring.shape(len(columns) + 1)
        self.conn.send(("start", list(columns), info, list(self.names)))

    def record(self, time: float, values: Sequence[Any]) -> None:
        if self._real:
            self.ring.put(time, values)
        else:
            self.conn.send_bytes(_PICKLED + pickle.dumps((time, list(values))))

    def finish(self, summary: RunSummary) -> None:
        self.conn.send(("finish", summary))

    def fail(self, error: BaseException, summary: RunSummary) -> None:
        self.conn.send(("fail", summary, _error_data(error)))


def _all_real(columns: Sequence[str], info: RunInfo) -> bool:
    return len(info.columns) == len(columns) and all(c.type == "Real" for c in info.columns)


def _error_data(error: BaseException) -> tuple[str, str, dict[str, Any]]:
    attributes = {k: v for k, v in vars(error).items() if _picklable(v)}
    return type(error).__name__, str(error), attributes


def _picklable(value: Any) -> bool:
    try:
        pickle.dumps(value)
    except Exception:  # noqa: BLE001 - anything unpicklable is left out
        return False
    return True


def _rebuild(data: tuple[str, str, dict[str, Any]]) -> BaseException:
    """The child's exception, as the same class from :mod:`orchestrator.errors`."""
    name, message, attributes = data
    cls = getattr(errors, name, None)
    if not (isinstance(cls, type) and issubclass(cls, OrchestratorError)):
        return RuntimeError(message)
    error = cls.__new__(cls)
    Exception.__init__(error, message)
    error.__dict__.update(attributes)
    return error


def _report_calls(status: Any, names: list[str]) -> None:
    """Make every FmuSlave FMI method write (component, call, time) to ``status``
    first (in the child only: the process is ours)."""
    from .slave import FmuSlave

    index: dict[str, int] = {}
    original_init = FmuSlave.__init__

    def init(self: Any, component: Any, *args: Any, **kwargs: Any) -> None:
        if component.name not in index:
            index[component.name] = len(names)
            names.append(component.name)
        self._isolation_index = index[component.name]
        original_init(self, component, *args, **kwargs)

    FmuSlave.__init__ = init  # type: ignore[method-assign]
    for code, method in enumerate(_CODES):
        original = getattr(FmuSlave, method)

        def reporting(self: Any, *args: Any, _original: Any = original, _code: int = code,
                      **kwargs: Any) -> Any:
            status[0] = self._isolation_index
            status[1] = _code
            status[2] = self.time
            return _original(self, *args, **kwargs)

        reporting.__name__ = f"reporting_{method}"
        setattr(FmuSlave, method, reporting)


def _child(path: str, settings: Any, conn: Any, status: Any, ring_values: Any,
           ring_counters: Any, step_timeout: float | None) -> None:
    """Entry point of the child process."""
    with contextlib.suppress(OSError):
        os.setpgid(0, 0)  # a terminal's Ctrl-C goes to the parent, which passes it on
    from .run import run_ssp

    names: list[str] = []
    _report_calls(status, names)
    interrupts.QUIET = True  # the parent prints the error
    interrupts.ON_TRACK = lambda folder: conn.send(("temp", str(folder)))
    code = 0
    try:
        with interrupts.guarded(step_timeout):
            run_ssp(path, settings, [_PipeObserver(conn, names, _Ring(ring_values,
                                                                        ring_counters))])
    except BaseException as err:  # noqa: BLE001 - everything goes to the parent
        with contextlib.suppress(Exception):
            conn.send(("error", _error_data(err)))
        code = getattr(err, "exit_code", 1)
    with contextlib.suppress(Exception):
        conn.send(("done",))
        conn.close()
    interrupts.exit_if_threads_linger(code)


# -- the parent -------------------------------------------------------------------------

def _death(exitcode: int | None) -> str:
    if exitcode is None:
        return "it did not exit"
    if exitcode < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-exitcode).name}"
        return f"killed by signal {-exitcode}"
    return f"exit status {exitcode}"


class _Relay:
    """The parent's side of an isolated run: it hands the child's rows and events to
    the observers and keeps what it needs to report the end (or the crash)."""

    def __init__(self, observers: Sequence[Observer], ring: _Ring) -> None:
        self.observers = observers
        self.ring = ring
        self.started = False
        self.info: RunInfo | None = None
        self.names: list[str] = []
        self.rows, self.last_time = 0, None
        self.final: tuple[Any, ...] | None = None
        self.temp_dirs: list[Path] = []
        self.error: BaseException | None = None

    def record(self, t: float, row: Sequence[Any]) -> None:
        self.rows, self.last_time = self.rows + 1, t
        for observer in self.observers:
            observer.record(t, row)

    def drain(self) -> None:
        """The rows the child has put in the shared ring since the last drain."""
        if self.started:
            for values in self.ring.take():
                self.record(values[0], values[1:])

    def handle(self, message: bytes) -> bool:
        """Act on one message of the child; True when the run is over."""
        if message[:1] == _PICKLED:
            self.record(*pickle.loads(message[1:]))
            return False
        item = pickle.loads(message)
        kind = item[0]
        if kind == "start":
            _, columns, self.info, self.names = item
            self.ring.shape(len(columns) + 1)
            self.started = True
            for observer in self.observers:
                observer.start(columns, self.info)
        elif kind == "temp":  # removed here too: a crashed child cannot
            self.temp_dirs.append(Path(item[1]))
        elif kind == "error":
            self.error = _rebuild(item[1])
        elif kind in ("finish", "fail"):
            self.final = item
        return kind in ("finish", "fail", "done")

    def outcome(self) -> RunSummary:
        """The child's own end: its summary, or its failure raised (observers told)."""
        assert self.final is not None
        summary: RunSummary = self.final[1]
        if self.final[0] == "finish":
            for observer in self.observers:
                observer.finish(summary)
            return summary
        failure = _rebuild(self.final[2])
        for observer in self.observers:
            observer.fail(failure, summary)  # type: ignore[arg-type]
        raise failure

    def crash(self, exitcode: int | None, status: Any) -> OrchestratorError:
        """The error of a child that died without a last word, naming what it was
        doing; the observers are told."""
        how = _death(exitcode)
        index, code, t = int(status[0]), int(status[1]), float(status[2])
        if interrupts.STATE.signum:
            crash: OrchestratorError = Interrupted(interrupts.STATE.signum, self.last_time)
        elif 0 <= index < len(self.names):
            call = interrupts.SLAVE_CALLS[_CODES[code]] if 0 <= code < len(_CODES) \
                else "an FMI call"
            crash = ProcessCrashError(self.names[index], t, f"the isolated process died "
                                      f"({how}) during {call}")
        else:
            crash = ProcessCrashError("?", t, f"the isolated process died ({how}) before "
                                      "any component was called")
        if self.info is not None:
            info = self.info
            summary = RunSummary(info, steps=max(self.rows - 1, 0),
                                 end_time=self.last_time if self.last_time is not None
                                 else info.start_time)
            summary.error = str(crash)
            if isinstance(crash, Interrupted):
                summary.interrupted_by = interrupts.signal_name(crash)
            summary.verdict, summary.verdict_reasons = run_verdict(summary)
            for observer in self.observers:
                observer.fail(crash, summary)
        return crash


def _relay_until_done(child: Any, receiver: Any, relay: _Relay) -> None:
    """Relay the child's messages and rows until it ends, dies or is killed; a signal
    to this process is passed on once, and a child that outlives its grace is killed."""
    forwarded_at: float | None = None
    while True:
        if interrupts.STATE.signum and forwarded_at is None:
            forwarded_at = time.monotonic()
            with contextlib.suppress(OSError):
                os.kill(child.pid, interrupts.STATE.signum)
        if forwarded_at is not None and (
                time.monotonic() - forwarded_at > 3 * interrupts.GRACE_SECONDS):
            child.kill()
            return
        relay.drain()
        if not receiver.poll(POLL_SECONDS):
            if not child.is_alive() and not receiver.poll(0):
                return
            continue
        try:
            message = receiver.recv_bytes()
        except EOFError:
            return
        if relay.handle(message):
            return


def simulate_isolated(path: Path | str, settings: Any, observers: Sequence[Observer] = (),
                      step_timeout: float | None = None) -> RunSummary:
    """:func:`~orchestrator.run.run_ssp` in a child process; same results and errors,
    plus :class:`~orchestrator.errors.ProcessCrashError` when the child dies."""
    context = multiprocessing.get_context("spawn")
    receiver, sender = context.Pipe(duplex=False)
    status = context.RawArray("d", [-1.0, -1.0, 0.0])
    ring = _Ring(context.RawArray("d", RING_DOUBLES), context.RawArray("q", 2))
    child = context.Process(target=_child, name="orchestrate-isolated", daemon=True,
                            args=(str(path), settings, sender, status, ring.values,
                                  ring.counters, step_timeout))
    child.start()
    sender.close()
    # The parent only relays: a signal is passed on to the child, which ends the run.
    interrupts.STATE.deferring = interrupts.STATE.relaying = True
    relay = _Relay(observers, ring)
    try:
        _relay_until_done(child, receiver, relay)
    finally:
        child.join(timeout=5 * interrupts.GRACE_SECONDS)
        if child.is_alive():
            child.kill()
            child.join()
        receiver.close()
        relay.drain()  # the rows written before the end (or the crash)
        for folder in relay.temp_dirs:
            shutil.rmtree(folder, ignore_errors=True)
    if relay.final is not None:
        return relay.outcome()
    if relay.error is not None and not relay.started:
        raise relay.error  # invalid input: nothing ran
    raise relay.crash(child.exitcode, status)
