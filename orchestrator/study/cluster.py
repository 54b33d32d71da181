"""Where a sweep runs: the dask cluster (a LocalCluster or a scheduler, checked
before use), the signals that end a sweep, the progress bar."""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import Interrupted, UsageError, one_line

if TYPE_CHECKING:  # pragma: no cover

    pass



class StopOnSignal:
    """SIGINT/SIGTERM/SIGHUP end the sweep: the first one raises :class:`Interrupted`
    (exit 128 + signal) in the main thread — at once while it waits for cases, after
    the row being recorded when it arrives then (no half-written table or record)."""

    def __init__(self) -> None:
        self.signum = 0
        self.holding = 0
        self.raised = False

    def handler(self, signum: int, frame: Any) -> None:
        if self.signum:  # the first signal ends the sweep; cleanup is not cut short
            return
        self.signum = signum
        if not self.holding:
            self._raise()

    def _raise(self) -> None:
        self.raised = True
        raise Interrupted(self.signum)

    @contextlib.contextmanager
    def hold(self) -> Iterator[None]:
        """Defer a signal until the block is done."""
        self.holding += 1
        try:
            yield
        finally:
            self.holding -= 1
        if not self.holding and self.signum and not self.raised:
            self._raise()


@contextlib.contextmanager
def stop_on_signals() -> Iterator[StopOnSignal]:
    """Install :class:`StopOnSignal`'s handler (main thread only; elsewhere it never fires)."""
    from ..interrupts import SIGNALS

    stop = StopOnSignal()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = {s: signal.signal(s, stop.handler) for s in SIGNALS}
    try:
        yield stop
    finally:
        for s, old in previous.items():
            signal.signal(s, old)


LOG_LENGTH_KEY = "distributed.admin.low-level-log-length"


DASK_LOG_LENGTH = 1000
"""dask's default of :data:`LOG_LENGTH_KEY`."""


SWEEP_LOG_LENGTH = 10
"""The length the embedded LocalCluster's workers keep, unless the user set one: with it
a worker's RSS is flat over 800 cases (91.2 MiB after 300, 91.7 after 800)."""


def worker_log_length() -> int:
    """The developer-log length for a sweep's LocalCluster: the user's, if set (dask
    configuration file or ``DASK_DISTRIBUTED__ADMIN__LOW_LEVEL_LOG_LENGTH``), else
    :data:`SWEEP_LOG_LENGTH`."""
    import dask

    configured = dask.config.get(LOG_LENGTH_KEY, DASK_LOG_LENGTH)
    return SWEEP_LOG_LENGTH if configured == DASK_LOG_LENGTH else int(configured)


#: Seconds a scheduler has to greet a new connection before it is taken for no scheduler.
SCHEDULER_GREETING_TIMEOUT = 10.0


#: Bytes [B] a dask scheduler's greeting (its handshake: versions, compression, a few
#: hundred bytes) may announce; a larger length means a server of another protocol.
MAX_GREETING_BYTES = 1 << 20


SCHEDULER_FILE_BYTES = 1 << 20  # a scheduler file is a small JSON object


def scheduler_address(scheduler: str) -> str:
    """The address of ``--scheduler``: the address itself, or the ``address`` of a
    scheduler file (the JSON object dask writes with ``--scheduler-file``).

    Raises
    ------
    UsageError
        A file that is not such an object, read within :data:`SCHEDULER_FILE_BYTES`.
    """
    from ..values import read_text_within

    path = Path(scheduler)
    if not path.is_file():
        return scheduler
    where = f"--scheduler {scheduler}"
    try:
        info = json.loads(read_text_within(path, SCHEDULER_FILE_BYTES, where))
    except (OSError, UnicodeDecodeError) as err:
        raise UsageError(f"{where}: cannot read the scheduler file: {one_line(err)}") \
            from None
    except ValueError as err:  # not JSON, or larger than the limit
        raise UsageError(f"{where}: not a dask scheduler file ({one_line(err)})") from None
    address = info.get("address") if isinstance(info, dict) else None
    if not isinstance(address, str) or not address.strip():
        raise UsageError(f"{where}: not a dask scheduler file (expected a JSON object "
                         "with an 'address' such as \"tcp://host:8786\")")
    return address.strip()


def check_scheduler(address: str, timeout: float = SCHEDULER_GREETING_TIMEOUT) -> None:
    """Refuse a TCP ``address`` that no dask scheduler answers, before dask connects.

    A dask scheduler greets every new connection with its handshake, framed by its
    8-byte little-endian length. dask's own client waits for that greeting without a
    time limit and allocates whatever length arrives, so a server of another protocol
    hangs it (an HTTP server says nothing first) or makes it allocate exabytes (one that
    does speak first). Only ``tcp://`` and bare ``host:port`` addresses are probed: TLS
    and the other transports are left to dask.

    Raises
    ------
    UsageError
        Nothing listens, nothing is said within ``timeout`` [s], or the first 8 bytes
        announce more than :data:`MAX_GREETING_BYTES`.
    """
    import socket
    import struct

    from distributed.comm.addressing import parse_address, parse_host_port

    where = f"--scheduler {address}"
    try:
        protocol, location = parse_address(address)
        if protocol != "tcp":
            return
        host, port = parse_host_port(location)
    except (ValueError, TypeError) as err:
        raise UsageError(f"{where}: not a scheduler address ({one_line(err)}); expected "
                         "tcp://HOST:PORT or a scheduler file") from None
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            greeting = b""
            while len(greeting) < 8:
                chunk = sock.recv(8 - len(greeting))
                if not chunk:
                    break
                greeting += chunk
    except TimeoutError:
        raise UsageError(f"{where}: no dask scheduler answered within {timeout:g} s (is it "
                         "a server of another kind?)") from None
    except OSError as err:
        raise UsageError(f"{where}: cannot connect: {one_line(err)}") from None
    if len(greeting) < 8:
        raise UsageError(f"{where}: the server closed the connection without the greeting "
                         "of a dask scheduler")
    (length,) = struct.unpack("<Q", greeting)
    if length > MAX_GREETING_BYTES:
        raise UsageError(f"{where}: not a dask scheduler (its first bytes "
                         f"{greeting!r} are no dask greeting)")


GUARD = 'if __name__ == "__main__":'


def refuse_worker_import() -> None:
    """End a worker process that is importing the user's script and has reached a call of
    :func:`sweep` in its top level: a script that starts a LocalCluster without
    :data:`GUARD` is imported again by every worker it starts (the ``spawn`` start
    method), which would start a cluster of its own. One line on stderr, then the worker
    leaves; the sweeping process reports it (:func:`dask_client`)."""
    import multiprocessing

    if getattr(multiprocessing.current_process(), "_inheriting", False):
        # One write of the whole line (atomic on a pipe): print() may write the text and
        # its newline apart, and another process's lines then run into this one.
        line = (f"orchestrate: error: sweep() called while a worker process imports this "
                f"script; put the script's top level under {GUARD}\n")
        sys.stderr.flush()
        os.write(2, line.encode("utf-8", "backslashreplace"))
        os._exit(2)


@contextlib.contextmanager
def dask_client(workers: int | None, scheduler: str | None, cases: int) -> Iterator[Any]:
    """A dask Client: on the cluster at ``scheduler`` (an address or a scheduler file),
    else on a LocalCluster of ``workers`` processes with one thread each."""
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None:
        address = scheduler_address(scheduler)
        check_scheduler(address)
        try:
            client = Client(address, timeout="30s")
        except (OSError, TimeoutError, ValueError) as err:
            raise UsageError(f"--scheduler {scheduler}: cannot connect: {one_line(err)}") \
                from None
        try:
            yield client
        finally:
            client.close()
        return
    count = workers if workers is not None else (os.cpu_count() or 1)
    if count < 1:
        raise UsageError(f"--workers {count}: must be at least 1")
    # The worker processes are started with SIGINT ignored (inherited): a terminal's
    # Ctrl-C reaches the whole process group, and only this process must act on it (it
    # cancels the cases and closes the cluster, which ends the workers).
    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        # dask's developer logs (a worker's stimulus and transition logs) keep
        # ``low-level-log-length`` entries each; at dask's default of 1000 they grow a
        # worker by ~2 MiB per 100 cases for many hundreds of cases (docs/benchmarks.md).
        # A user's own setting of it is kept.
        with dask.config.set({LOG_LENGTH_KEY: worker_log_length()}):
            cluster = LocalCluster(n_workers=max(1, min(count, cases)), threads_per_worker=1,
                                   processes=True, dashboard_address=None,
                                   # no dashboard; its HTTP server (health, metrics) on a
                                   # free port rather than a warning when 8787 is taken
                                   scheduler_kwargs={"dashboard_address": ":0"},
                                   # a worker crash is the case's row, not a log on stderr
                                   silence_logs=logging.CRITICAL)
    except RuntimeError as err:  # "Nanny failed to start": its process ended at once
        raise UsageError(f"the sweep's worker processes did not start ({one_line(err)}); "
                         f"a script that calls sweep must run it under {GUARD} (the workers "
                         "import the script again)") from None
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


class Progress:
    """A tqdm bar over cases (with ETA and the count of failed cases), on a terminal
    only (as the run command's bar)."""

    def __init__(self, total: int, enabled: bool | None, stream: Any = None) -> None:
        self.bar = None
        self.failed = 0
        stream = stream or sys.stderr
        if enabled is None:
            enabled = stream.isatty()
        if enabled and total:
            from tqdm import tqdm

            self.bar = tqdm(total=total, file=stream, unit="case", desc="cases",
                            mininterval=0.25, dynamic_ncols=True)

    def update(self, failed: bool) -> None:
        if self.bar is not None:
            if failed:
                self.failed += 1
                self.bar.set_postfix_str(f"{self.failed} failed", refresh=False)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
