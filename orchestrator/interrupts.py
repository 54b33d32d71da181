"""Signals, hung FMI calls and lingering FMU threads: how a run ends from outside.

A run under :func:`guarded` handles SIGINT, SIGTERM and SIGHUP:

* Before the master starts (loading, unpacking) the first signal raises
  :class:`~orchestrator.errors.Interrupted` at once; nothing of an FMU runs yet.
* Once the master runs, FMU code runs in this process (pythonfmu FMUs run their
  Python code in this interpreter, and an exception raised inside it would come
  back as fmi2Fatal and blame the component). The handler therefore only notes the
  signal; the master acts on it at the next communication point
  (:func:`raise_pending`), so every FMU is terminated and freed, every row computed
  is kept and the run record says ``interrupted`` with the time reached.
* A watchdog thread (woken through :func:`signal.set_wakeup_fd`, so it sees a signal
  even while the main thread is stuck in C code) ends the run itself when the main
  thread does not reach a communication point within :data:`GRACE_SECONDS` of the
  signal (an FMU that hangs), or at once on a second signal: it hands the failure to
  the observers (rows flushed, record written), removes the run's temporary folders
  and leaves with ``os._exit`` — the hung call is abandoned, its FMU not freed.
* With ``step_timeout`` the watchdog also samples which :class:`~.slave.FmuSlave`
  call the main thread is in (from its stack, so the stepping loop pays nothing) and
  ends the run the same way, as :class:`~orchestrator.errors.StepTimeoutError` (exit
  1, component named), when one call lasts longer than ``step_timeout`` seconds.

Exit codes: 128 + the signal number (SIGINT 130, SIGTERM 143, SIGHUP 129).
"""

from __future__ import annotations

import contextlib
import os
import select
import shutil
import signal
import socket
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from types import FrameType
from typing import Any

from .errors import Interrupted, OrchestratorError, StepTimeoutError

SIGNALS = tuple(s for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None))
                if s is not None)
GRACE_SECONDS = 2.0  # after a signal, how long the main thread may take to reach a check
# One FMI call of a sound FMU lasts milliseconds (a Python FMU's instantiation under a
# second): a call still running after ten minutes is hung, and a run or sweep case that
# would otherwise never end fails, naming the call. ``--step-timeout 0`` removes it.
DEFAULT_STEP_TIMEOUT = 600.0
QUIET = False  # an --isolate child: the parent prints the error
ON_TRACK: Any = None  # an --isolate child: tells the parent each temporary folder
#: FmuSlave method -> the FMI call it makes (what a hung call is reported as).
SLAVE_CALLS = {"do_step": "fmi2DoStep", "get_values": "fmi2Get", "set_values": "fmi2Set",
          "instantiate": "fmi2Instantiate", "set_start_values": "fmi2Set (start values)",
          "enter_initialization": "fmi2EnterInitializationMode",
          "exit_initialization": "fmi2ExitInitializationMode",
          "close": "fmi2Terminate/fmi2FreeInstance"}


class _State:
    """What the handlers, the master and the watchdog share (one run at a time)."""

    def __init__(self) -> None:
        self.signum = 0  # the first signal received, 0 = none
        self.deferring = False  # True once FMU code may be running: never raise then
        self.raised = False
        self.master: Any = None  # the running Master (set by Master.run)
        self.temp_dirs: list[Path] = []
        self.active = False
        self.relaying = False  # --isolate parent: the child acts on signals

    def reset(self) -> None:
        self.__init__()  # type: ignore[misc]


STATE = _State()


def raise_pending(time_reached: float | None = None) -> None:
    """Raise Interrupted for the signal received (called between FMI calls)."""
    STATE.raised = True
    raise Interrupted(STATE.signum, time_reached)


def signal_name(err: BaseException) -> str:
    """``SIGINT``... of an Interrupted (a bare KeyboardInterrupt is SIGINT)."""
    signum = getattr(err, "signum", signal.SIGINT)
    return signal.Signals(signum).name


def started(master: Any) -> None:
    """The master starts: FMU code may run from now on, so signals are only noted."""
    if STATE.active:
        STATE.master = master
        STATE.deferring = True


def track_temp(path: Path) -> None:
    """Remove ``path`` too if the watchdog has to end the run."""
    if STATE.active:
        STATE.temp_dirs.append(Path(path))
        if ON_TRACK is not None:
            ON_TRACK(Path(path))


def track_unpacked(source: Path | str, ssd: Path) -> None:
    """Track the folder an ``.ssp`` archive ``source`` was unpacked to (the
    ``orchestrate_*`` ancestor of its SSD)."""
    source = Path(source)
    if STATE.active and source.is_file() and source.suffix.lower() != ".ssd":
        for folder in Path(ssd).parents:
            if folder.name.startswith("orchestrate_"):
                track_temp(folder)
                return


def _on_signal(signum: int, frame: FrameType | None) -> None:
    if not STATE.signum:
        STATE.signum = signum
    if not STATE.deferring and not STATE.raised:
        raise_pending(None)


def slave_call_on(frame: FrameType | None) -> tuple[FrameType, Any, str] | None:
    """The innermost FmuSlave method on a stack: (frame, slave, FMI call name)."""
    from .slave import FmuSlave

    while frame is not None:
        name = frame.f_code.co_name
        if name in SLAVE_CALLS:
            owner = frame.f_locals.get("self")
            if isinstance(owner, FmuSlave):
                return frame, owner, SLAVE_CALLS[name]
        frame = frame.f_back
    return None


class _Watchdog(threading.Thread):
    def __init__(self, wakeup: socket.socket, step_timeout: float | None,
                 main: threading.Thread, state: _State) -> None:
        super().__init__(name="orchestrate-watchdog", daemon=True)
        self.state = state  # what it acts on: the running master, the signal, the folders
        self.wakeup = wakeup
        self.step_timeout = step_timeout
        self.main = main
        self.stopping = False
        self._call: tuple[FrameType, Any, str] | None = None
        self._call_since = 0.0

    def run(self) -> None:
        poll = None if self.step_timeout is None else max(min(self.step_timeout / 4, 0.5), 0.01)
        state = self.state
        deadline: float | None = None
        extended = False
        while not self.stopping:
            timeout = poll
            if deadline is not None:
                left = max(deadline - time.monotonic(), 0.0)
                timeout = left if timeout is None else min(timeout, left)
            ready, _, _ = select.select([self.wakeup], [], [], timeout)
            if self.stopping:
                return
            if ready:
                try:
                    data = self.wakeup.recv(64)
                except BlockingIOError:
                    data = b""
                for signum in data:
                    if not signum or state.relaying:
                        continue
                    if not state.signum:
                        state.signum = signum
                    if deadline is None:
                        deadline = time.monotonic() + GRACE_SECONDS
                    else:  # a second signal: end now
                        self._end(Interrupted(state.signum, _time_reached(state)))
            if deadline is not None and time.monotonic() >= deadline:
                in_fmu = slave_call_on(sys._current_frames().get(self.main.ident)) is not None
                if in_fmu or extended or state.master is None:
                    self._end(Interrupted(state.signum, _time_reached(state)))
                extended, deadline = True, time.monotonic() + GRACE_SECONDS
            if self.step_timeout is not None:
                self._check_call()

    def _check_call(self) -> None:
        current = slave_call_on(sys._current_frames().get(self.main.ident))
        now = time.monotonic()
        if current is None or self._call is None or current[0] is not self._call[0]:
            self._call, self._call_since = current, now
            return
        if now - self._call_since > self.step_timeout:  # type: ignore[operator]
            _, slave, call = current
            self._end(StepTimeoutError(slave.name, slave.time, f"{call} did not return "
                                       f"within --step-timeout {self.step_timeout:g} s"))

    def _end(self, error: OrchestratorError) -> None:
        """End the run from this thread: observers told, temporary folders removed,
        process left with the error's exit code (the main thread is stuck)."""
        state = self.state
        if state.master is not None:
            state.master.abandon(error)
        for folder in state.temp_dirs:
            shutil.rmtree(folder, ignore_errors=True)
        prefix = "orchestrate: " if isinstance(error, Interrupted) else "orchestrate: error: "
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            if not QUIET:
                print(f"{prefix}{error}", file=sys.stderr, flush=True)
        os._exit(error.exit_code)


def _time_reached(state: _State) -> float | None:
    master = state.master
    return master.summary.end_time if master is not None else None


def step_timeout_argument(value: float | None) -> float | None:
    """``--step-timeout`` [s] as the watchdog takes it: :data:`DEFAULT_STEP_TIMEOUT` when
    not given, None (no limit) for 0; negative or non-finite values are a UsageError."""
    import math

    from .errors import UsageError

    if value is None:
        return DEFAULT_STEP_TIMEOUT
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value < 0:
        raise UsageError(f"--step-timeout {value!r} must be a number of seconds, at least 0 "
                         "(0: no limit)")
    return None if value == 0 else float(value)


@contextlib.contextmanager
def guarded(step_timeout: float | None = None) -> Iterator[None]:
    """Handle SIGINT/SIGTERM/SIGHUP and bound FMI calls for the run inside.

    Only the main thread can install signal handlers; elsewhere this does nothing.
    """
    main = threading.current_thread()
    if main is not threading.main_thread() or STATE.active:
        yield
        return
    STATE.reset()
    STATE.active = True
    reader, writer = socket.socketpair()
    reader.setblocking(False)
    writer.setblocking(False)
    previous = {s: signal.signal(s, _on_signal) for s in SIGNALS}
    old_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
    watchdog = _Watchdog(reader, step_timeout, main, STATE)
    watchdog.start()
    try:
        yield
    finally:
        watchdog.stopping = True
        with contextlib.suppress(OSError):
            writer.send(b"\0")
        watchdog.join(timeout=1.0)
        signal.set_wakeup_fd(old_fd)
        for s, handler in previous.items():
            signal.signal(s, handler)
        reader.close()
        writer.close()
        STATE.reset()


def exit_if_threads_linger(code: int) -> None:
    """Leave with ``code`` now if a non-daemon thread (started by an FMU) is still
    running, instead of waiting for it forever at interpreter exit."""
    others = [t for t in threading.enumerate()
              if t is not threading.main_thread() and not t.daemon and t.is_alive()]
    if others:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)
