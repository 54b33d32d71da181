"""Temporary folders that name their owner, and the reaping of those whose owner is gone.

Every temporary folder orchestrate makes (:func:`orchestrator.ssp.archive.private_tempdir`,
:func:`temporary_folder`) holds a marker file, :data:`MARKER`: one line of JSON naming
the process that made it::

    {"boot": "a680bad3-...", "host": "node7", "pid": 4242, "pidns": "pid:[4026531836]",
     "schema": 1, "start": 1234567}

``start`` is the process's start time in clock ticks after boot (field 22 of
``/proc/<pid>/stat``), so a pid that the kernel gave to another process since is not
taken for the owner; ``boot`` (``/proc/sys/kernel/random/boot_id``) tells a folder
left from before a reboot (``/var/tmp`` survives one); ``host`` and ``pidns`` (the pid
namespace) tell a folder made on another machine or in another container sharing the
file system, whose owner cannot be seen from here.

A folder whose owner is gone (a process killed by SIGKILL, an FMU that crashed the
process or called ``_exit``, a dask worker killed mid-case) is removed by the next
orchestrate process that starts (:func:`reap_at_start`: the command line, the first
temporary folder of a Python API run, a sweep worker). :func:`reap` only looks at the
names in the temporary bases orchestrate uses (:func:`reap_bases`) and opens the marker
of each folder named ``orchestrate_*``; a folder is removed only when

* it is a folder, not a symbolic link (nothing is followed: the folder is opened with
  ``O_NOFOLLOW``, its marker read relative to it with ``O_NOFOLLOW``), owned by this
  user;
* its marker is readable and names a process of this machine, boot and pid namespace
  that has ended (no such pid, a zombie, or a pid with another start time);
* this process holds the folder's lock (``flock`` on the folder itself, not waiting):
  two reapers never work on one folder, and a reaper that dies lets go of its lock.

The folder is then renamed (atomically, in its base) to ``orchestrate_reaping_*``,
emptied with its marker last and removed; a reaper that dies midway leaves a folder
that still holds its marker (or is empty), which the next reaper finishes. Nothing of
this can fail a run: every error leaves the folder for a later reaper.

A temporary *file* (:func:`orchestrator.ssp.archive.private_tempfile`, such as the
``modelDescription.xml`` read for validation) cannot hold a marker, so its name
carries its owner instead (:func:`owned_prefix`): ``orchestrate_md_o4242.1234567.
3fa85f64_<random>.xml`` is pid, start time and the first 8 hex digits of the SHA-256 of
host and pid namespace. Such a file is removed when it is a regular file of this user
(not a symbolic link), its signature is this process's (same host and namespace; any
other is kept) and its owner has ended; two reapers removing it at once is harmless.
"""

from __future__ import annotations

import contextlib
import os
import re
import stat
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import NamedTuple

from .errors import Interrupted

# json, shutil and tempfile are imported where used: every command imports this module
# at its start, and most starts find nothing to reap.

try:
    import fcntl
except ImportError:  # not POSIX: nothing to lock a folder with, so nothing is reaped
    fcntl = None  # type: ignore[assignment]

MARKER = ".orchestrate-owner"
"""Name of the owner marker file inside each temporary folder."""
PREFIX = "orchestrate_"
"""Names of the temporary folders orchestrate makes (and the only ones it reaps)."""
REAPING_PREFIX = "orchestrate_reaping_"
"""Names of the folders a reaper has claimed and is removing."""
REAP_LIMIT = 32
"""Folders one :func:`reap` removes at most (the rest waits for the next start)."""
REAP_INTERVAL = 60.0
"""Seconds [s] for which :func:`reap_at_start` does not reap again in one process."""
MARKER_BYTES = 4096
"""Bytes [B] of a marker read at most (a marker is about 150)."""
SCHEMA = 1

_OWNED_FILE = re.compile(r"orchestrate_[a-z]+_o([0-9]+)\.([0-9]+|x)\.([0-9a-f]{8})_")
"""A temporary file's name that names its owner (:func:`owned_prefix`)."""

_STAT_STATE = 0  # fields of /proc/<pid>/stat after the command name: state ...
_STAT_START = 19  # ... and starttime (field 22 of the whole line) [clock ticks]
_ENDED_STATES = (b"Z", b"X")  # zombie, dead: the process runs no code any more


class Owner(NamedTuple):
    """A process, as a marker names it.

    Attributes
    ----------
    pid : int
        Process id.
    start : int or None
        Start time of the process [clock ticks after boot]; None where ``/proc`` is
        not available.
    boot : str or None
        Boot id of the machine (None: unknown).
    host : str
        Host name.
    pidns : str or None
        The pid namespace (``pid:[inode]``; None: unknown).
    """

    pid: int
    start: int | None
    boot: str | None
    host: str
    pidns: str | None

    def to_json(self) -> str:
        """The marker's text: one line of JSON and a line break."""
        import json

        return json.dumps({"schema": SCHEMA, "pid": self.pid, "start": self.start,
                           "boot": self.boot, "host": self.host, "pidns": self.pidns},
                          sort_keys=True) + "\n"

    @classmethod
    def from_json(cls, text: str | bytes) -> Owner | None:
        """The owner a marker's text names, or None when it is no marker of this
        schema (a folder with such a marker is kept)."""
        import json

        try:
            data = json.loads(text)
        except (ValueError, UnicodeDecodeError):
            return None
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            return None
        pid, start = data.get("pid"), data.get("start")
        boot, host, pidns = data.get("boot"), data.get("host"), data.get("pidns")
        if (type(pid) is not int or pid <= 0 or not isinstance(host, str)
                or not (start is None or type(start) is int)
                or not all(v is None or isinstance(v, str) for v in (boot, pidns))):
            return None
        return cls(pid, start, boot, host, pidns)


def _read_text(path: str) -> str | None:
    try:
        with open(path, encoding="ascii") as handle:
            return handle.read(256).strip() or None
    except (OSError, ValueError):
        return None


def _pidns() -> str | None:
    try:
        return os.readlink("/proc/self/ns/pid")
    except OSError:
        return None


def process_stat(pid: int) -> tuple[bytes, int] | None:
    """(state, start time [clock ticks after boot]) of process ``pid`` from
    ``/proc/<pid>/stat``; None when there is no such process.

    Raises
    ------
    OSError
        ``/proc`` exists but the file cannot be read (the process may exist).
    """
    try:
        with open(f"/proc/{pid}/stat", "rb") as handle:
            line = handle.read()
    except (FileNotFoundError, ProcessLookupError):
        return None
    # The command name (field 2) is in parentheses and may hold spaces and ')'.
    fields = line[line.rindex(b")") + 2:].split()
    return fields[_STAT_STATE], int(fields[_STAT_START])


_SELF: Owner | None = None


def this_process() -> Owner:
    """This process as a marker names it (computed once per process id)."""
    global _SELF
    pid = os.getpid()
    if _SELF is None or _SELF.pid != pid:
        try:
            found = process_stat(pid)
        except (OSError, ValueError, IndexError):
            found = None
        _SELF = Owner(pid, found[1] if found else None,
                      _read_text("/proc/sys/kernel/random/boot_id"), os.uname().nodename,
                      _pidns())
    return _SELF


def owner_alive(owner: Owner) -> bool:
    """False only when ``owner`` has certainly ended; True when it runs or cannot be
    seen from this process (another host, boot id unknown, another pid namespace)."""
    me = this_process()
    if owner.host != me.host or owner.pidns != me.pidns:
        return True  # its processes are not ours to see
    if owner.boot is not None and me.boot is not None and owner.boot != me.boot:
        return False  # made before the machine last started
    if os.path.isdir("/proc/self"):
        try:
            found = process_stat(owner.pid)
        except (OSError, ValueError, IndexError):
            return True  # there, but unreadable
        if found is None:
            return False
        state, start = found
        if state in _ENDED_STATES:
            return False
        return owner.start is None or start == owner.start  # else: the pid was reused
    try:  # no /proc: only whether the pid exists
        os.kill(owner.pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _signature(owner: Owner) -> str:
    """8 hex digits of the SHA-256 of the owner's host and pid namespace."""
    import hashlib

    seen = f"{owner.host}\n{owner.pidns}".encode("utf-8", "surrogateescape")
    return hashlib.sha256(seen).hexdigest()[:8]


def owned_prefix(prefix: str, owner: Owner | None = None) -> str:
    """``prefix`` (``orchestrate_<word>_``) with the owner's tag appended, for a
    temporary file: ``orchestrate_md_o4242.1234567.3fa85f64_`` (pid, start time or
    ``x``, signature; see the module's description)."""
    who = owner or this_process()
    start = "x" if who.start is None else str(who.start)
    return f"{prefix}o{who.pid}.{start}.{_signature(who)}_"


def mark(folder: Path | str, owner: Owner | None = None) -> None:
    """Write the marker naming ``owner`` (default: this process) into new folder
    ``folder``. A marker that cannot be written leaves the folder unmarked (never
    reaped) rather than failing the run."""
    text = (owner or this_process()).to_json().encode()
    try:  # O_EXCL: never through a symbolic link, never over an existing file
        handle = os.open(os.path.join(folder, MARKER), os.O_WRONLY | os.O_CREAT | os.O_EXCL,
                         0o600)
    except OSError:
        return
    try:
        os.write(handle, text)
    except OSError:
        pass
    finally:
        os.close(handle)


def read_owner(folder: int | Path | str) -> Owner | None:
    """The owner the marker of ``folder`` (a path, or an open folder descriptor) names;
    None when it has no readable marker (a symbolic link is not followed)."""
    flags = os.O_RDONLY | os.O_NOFOLLOW
    try:
        if isinstance(folder, int):
            handle = os.open(MARKER, flags, dir_fd=folder)
        else:
            handle = os.open(os.path.join(folder, MARKER), flags)
    except OSError:
        return None
    try:
        if not stat.S_ISREG(os.fstat(handle).st_mode):
            return None
        return Owner.from_json(os.read(handle, MARKER_BYTES))
    except OSError:
        return None
    finally:
        os.close(handle)


def reap_bases() -> list[str]:
    """The folders orchestrate makes temporary folders in: those of
    :func:`orchestrator.ssp.archive.private_tempdir` (plain ones first, then the usual
    temporary folder), each once."""
    import tempfile

    from .ssp import archive

    bases: list[str] = []
    seen: set[str] = set()
    for base in [*archive.plain_temp_bases(), tempfile.gettempdir()]:
        real = os.path.realpath(base)
        if real not in seen:
            seen.add(real)
            bases.append(base)
    return bases


def reap(bases: Iterable[str] | None = None, limit: int | None = None) -> list[Path]:
    """Remove up to ``limit`` (default :data:`REAP_LIMIT`) temporary folders of
    orchestrate in ``bases`` (default: :func:`reap_bases`) whose owner has ended (see
    the module's description); never raises (but for
    :class:`~orchestrator.errors.Interrupted`).

    Returns
    -------
    list of Path
        The folders removed, by the names they had.
    """
    removed: list[Path] = []
    if fcntl is None:
        return removed
    limit = REAP_LIMIT if limit is None else limit
    try:
        for base in reap_bases() if bases is None else bases:
            if len(removed) >= limit:
                break
            removed += _reap_base(str(base), limit - len(removed))
    except Interrupted:
        raise
    except Exception:  # reaping is a courtesy: the run goes on regardless
        pass
    return removed


def _reap_base(base: str, limit: int) -> list[Path]:
    """Reap in one base: its names only (no stat), then each ``orchestrate_*`` entry."""
    try:
        with os.scandir(base) as entries:
            names = [e.name for e in entries if e.name.startswith(PREFIX)]
    except OSError:
        return []
    removed: list[Path] = []
    for name in names:
        if len(removed) >= limit:
            break
        try:
            owned = _OWNED_FILE.match(name)
            if owned is not None:
                if _reap_file(base, name, owned):
                    removed.append(Path(base, name))
            elif _reap_one(base, name):
                removed.append(Path(base, name))
        except OSError:
            continue  # gone, renamed or locked meanwhile, or not removable: left alone
    return removed


def _reap_file(base: str, name: str, owned: re.Match[str]) -> bool:
    """Remove temporary file ``base/name`` (its name matched as ``owned``) if it is
    this user's regular file and its owner, seen from here, has ended."""
    path = os.path.join(base, name)
    found = os.lstat(path)
    if not stat.S_ISREG(found.st_mode) or found.st_uid != os.getuid():
        return False
    me = this_process()
    if owned[3] != _signature(me):
        return False  # another host or pid namespace: not ours to judge
    start = None if owned[2] == "x" else int(owned[2])
    if owner_alive(me._replace(pid=int(owned[1]), start=start, boot=None)):
        return False
    os.unlink(path)  # a name is unlinked, never followed
    return True


def _reap_one(base: str, name: str) -> bool:
    """Remove ``base/name`` if its owner has ended and no other reaper holds it."""
    path = os.path.join(base, name)
    # Only a folder, never a symbolic link (even one made since the listing): a file or a
    # link named like one of ours fails to open here.
    handle = os.open(path, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW)
    try:
        held = os.fstat(handle)
        if held.st_uid != os.getuid():
            return False
        try:  # the lock is held until `handle` is closed (or this process ends)
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return False  # another reaper works on it
        owner = read_owner(handle)
        if owner is None:
            # Only a claimed folder that a dead reaper emptied up to its marker.
            if not (name.startswith(REAPING_PREFIX) and not os.listdir(handle)):
                return False
        elif owner_alive(owner):
            return False
        target = path
        if not name.startswith(REAPING_PREFIX):
            target = os.path.join(base, f"{REAPING_PREFIX}{os.urandom(8).hex()}")
            os.rename(path, target)
            moved = os.lstat(target)
            if (moved.st_dev, moved.st_ino) != (held.st_dev, held.st_ino):
                return False  # not the folder checked: left alone
        return _empty_and_remove(handle, target)
    finally:
        os.close(handle)


def _empty_and_remove(handle: int, target: str) -> bool:
    """Remove claimed folder ``target`` (open as ``handle``), its marker last, so that a
    reaper ending midway leaves a folder the next one recognizes."""
    import shutil

    with os.scandir(handle) as entries:
        children = [(e.name, e.is_dir(follow_symlinks=False)) for e in entries]
    for child, is_dir in children:
        if child == MARKER:
            continue
        # An error leaves the rest, and the marker, for a later reaper (OSError is
        # caught by the caller); this process holds the lock, so nothing else removes.
        if is_dir:
            shutil.rmtree(os.path.join(target, child))
        else:
            os.unlink(child, dir_fd=handle)
    if [n for n in os.listdir(handle) if n != MARKER]:
        return False  # something was not removed: the marker stays for a retry
    with contextlib.suppress(FileNotFoundError):
        os.unlink(MARKER, dir_fd=handle)
    os.rmdir(target)
    return True


_LAST_REAP: tuple[int, float] | None = None  # (pid, time.monotonic()) of the last reap


def reap_at_start() -> list[Path]:
    """:func:`reap`, unless this process reaped less than :data:`REAP_INTERVAL` ago:
    called where a command, an API run or a sweep worker starts (and by every
    :func:`~orchestrator.ssp.archive.private_tempdir`), so a long-lived process reaps now
    and then, not at every temporary folder."""
    global _LAST_REAP
    now, pid = time.monotonic(), os.getpid()
    if _LAST_REAP is not None and _LAST_REAP[0] == pid and now - _LAST_REAP[1] < REAP_INTERVAL:
        return []
    _LAST_REAP = (pid, now)
    return reap()


@contextlib.contextmanager
def temporary_folder(prefix: str) -> Iterator[Path]:
    """A marked private temporary folder
    (:func:`~orchestrator.ssp.archive.private_tempdir`) for the duration of the context,
    removed on every way out (a crash leaves it to the reaper)."""
    import shutil

    from .ssp.archive import private_tempdir

    folder = private_tempdir(prefix)
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


DASK_TEMPORARY = "temporary-directory"
"""The dask setting under which workers make their ``dask-scratch-space`` folder."""


@contextlib.contextmanager
def dask_scratch(local: bool = True) -> Iterator[Path | None]:
    """Point dask's scratch space (``temporary-directory``) into a marked temporary
    folder for the duration of the context (the folder is yielded), removed at its end:
    a LocalCluster's workers and nannies then leave no ``dask-scratch-space`` behind,
    and one whose sweep crashed is reaped like any other folder.

    Does nothing (yields None) for an external cluster (``local`` False: its workers
    have their own settings) or when the user configured ``temporary-directory``
    (dask's own purging of stale worker folders applies there).
    """
    import dask

    if not local or dask.config.get(DASK_TEMPORARY, None):
        yield None
        return
    with temporary_folder(f"{PREFIX}dask_") as folder, \
            dask.config.set({DASK_TEMPORARY: str(folder)}):
        yield folder
